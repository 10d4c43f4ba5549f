"""Instruction counts of the closed-loop tick, the bare dynamics and the floor, under valgrind's callgrind.

Wall times on a shared two-core machine move by 3x within a day, and two runs side by side by half
(`mpc-mass bench sim`). Callgrind counts the instructions a process executes instead: the same count for the
same code and inputs to within 1 %, whatever else the machine is doing (tests/test_bench_counts.py).

One process per scenario (`_probe`) does, after a warm-up, an episode of each of `COUNT_LENGTHS` ticks, the bare
dynamics and the floor for each as many random states; callgrind dumps its counters at every call of
`os.getppid()` (`--dump-before=getppid`), which the probe makes between the pieces, so each piece is counted
alone. The count per unit is the difference of the two lengths' counts over the difference of the lengths: an
episode's construction and first calls cancel. Counts are not times (an instruction of NumPy's dispatch and one
of a compiled kernel cost differently): the ratios say how much work a tick does per unit of bare dynamics,
repeatably, not how long it takes.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

COUNT_LENGTHS = (50, 250)  # ticks (and dynamics calls) of the two counted pieces of each kind
PIECES = ("tick", "bare", "floor")  # in the probe's order, each at both lengths
_WARM = 20  # ticks and calls of the warm-up before the first counted piece
_TOTALS = re.compile(r"^totals:\s*(\d+)", re.MULTILINE)


def valgrind() -> str:
    """Return the path of `valgrind`, or raise FileNotFoundError saying how to get it."""
    path = shutil.which("valgrind")
    if path is None:
        raise FileNotFoundError("bench counts needs valgrind's callgrind on PATH (Debian: apt-get install valgrind)")
    return path


def dump_totals(text: str) -> int:
    """Return the instruction count of one callgrind dump file's text ('totals: N'); ValueError if absent."""
    found = _TOTALS.findall(text)
    if not found:
        raise ValueError("no 'totals: N' line in the callgrind dump")
    return int(found[-1])


def per_unit(counts: tuple[int, int], lengths: tuple[int, int] = COUNT_LENGTHS) -> float:
    """Return the instructions per unit of work from the counts of two lengths: their difference over the lengths'."""
    if lengths[1] <= lengths[0]:
        raise ValueError(f"lengths must increase, got {lengths}")
    return (counts[1] - counts[0]) / (lengths[1] - lengths[0])


def piece_counts(scenario: str, formulation: str, lengths: tuple[int, int] = COUNT_LENGTHS) -> dict[str, tuple]:
    """Return {piece: (count at lengths[0], count at lengths[1])} of one probe process under callgrind."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "callgrind.out"
        cmd = [valgrind(), "--tool=callgrind", "--dump-before=getppid", f"--callgrind-out-file={out}",
               sys.executable, "-m", "mpc_mass.bench.counts", scenario, formulation, *map(str, lengths)]
        env = {**os.environ, "PYTHONHASHSEED": "0"}  # str hashes and set orders as in every other count
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"the count probe {' '.join(cmd[6:])} failed under callgrind (exit {done.returncode})"
                               f":\n{done.stderr[-2000:]}")
        # dump k + 1 holds what ran between the probe's markers k and k + 1 (dump 1: everything before the first)
        counts = [dump_totals(Path(f"{out}.{k}").read_text()) for k in range(2, 2 + 2 * len(PIECES))]
    return {piece: (counts[2 * i], counts[2 * i + 1]) for i, piece in enumerate(PIECES)}


def bench_counts(formulation: str = "fixed", scenarios: tuple[str, ...] | None = None,
                 lengths: tuple[int, int] = COUNT_LENGTHS) -> dict:
    """Return per scenario the instructions per tick of `formulation`'s episode, per call of the bare dynamics
    (`bench.bare_dynamics_calls`) and per state of the floor (`bench.floor_calls`) on its robot, and the tick over
    both, with the machine's description (the counts hardly depend on it; the package versions do)."""
    from mpc_mass.bench import SIM_SCENARIOS, machine
    from mpc_mass.episode.scenarios import get_scenario

    rows = []
    for name in scenarios or SIM_SCENARIOS:
        per = {piece: per_unit(c, lengths) for piece, c in piece_counts(name, formulation, lengths).items()}
        rows.append({"scenario": name, "task": get_scenario(name).task.kind, "formulation": formulation,
                     "lengths": list(lengths),
                     "tick_instructions": round(per["tick"]), "bare_dynamics_instructions": round(per["bare"]),
                     "floor_instructions": round(per["floor"]),
                     "tick_over_bare_dynamics": round(per["tick"] / per["bare"], 2),
                     "tick_over_floor": round(per["tick"] / per["floor"], 2)})
    return {"machine": machine(), "counter": "valgrind --tool=callgrind, instructions executed", "rows": rows}


def _probe(scenario: str, formulation: str, lengths: tuple[int, ...]) -> None:
    """Warm up, then do each `PIECES` piece at each length, with a counter dump (`os.getppid()`) before each."""
    from mpc_mass.bench import bare_dynamics_calls, floor_calls, pair_count, random_states
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import load_formulation

    sc, chosen, settings = get_scenario(scenario), load_formulation(formulation), SimSettings(progress=False)
    robot = sc.load_robot()
    states, bodies = random_states(robot, max(*lengths, _WARM)), pair_count(sc, robot)[0]
    work = {
        "tick": lambda n: run_episode(sc.with_overrides(duration_s=n * settings.dt), chosen, settings, robot),
        "bare": lambda n: bare_dynamics_calls(robot, [q for q, _ in states[:n]]),
        "floor": lambda n: floor_calls(robot, states[:n], bodies),
    }
    for piece in PIECES:
        work[piece](_WARM)
    for piece in PIECES:
        for n in lengths:
            os.getppid()
            work[piece](n)
    os.getppid()


if __name__ == "__main__":
    _probe(sys.argv[1], sys.argv[2], tuple(int(a) for a in sys.argv[3:]))
