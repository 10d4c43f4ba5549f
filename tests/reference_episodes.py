"""Reference values of a short episode of every shipped formulation on every shipped scenario it applies to.

`tests/data/reference_episodes.json` holds them, with the machine and package versions that produced them;
`tests/test_reference_episodes.py` reruns each episode and compares. A result that moves with the CPU, the compiler
or a dependency then fails a test instead of silently disagreeing with the README. A deliberate change of the
physics or of a formulation rewrites the file:

    python tests/reference_episodes.py --write   # then review `git diff tests/data/reference_episodes.json`
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

DURATION_S = 0.5  # s of every reference episode: a few replannings of the slowest formulation (fatrop, 1 Hz: one)
MASS_RTOL = 1e-6  # relative tolerance of the masses
PATH_ATOL_M = 1e-6  # m, of the path progress (moving tasks)
FILE = Path(__file__).resolve().parent / "data" / "reference_episodes.json"
KEYS = ("m_u_min", "m_u_max", "m_u_mean")


def cases() -> list[tuple[str, str]]:
    """Return (scenario, formulation) for every shipped scenario and every shipped formulation that applies to it."""
    from mpc_mass.episode.scenarios import get_scenario, shipped_scenarios
    from mpc_mass.formulations import load_formulation, shipped_formulations
    from mpc_mass.posture import free_axes_refusal

    def runs(formulation, scenario) -> bool:  # applies to the task, and takes its free tool axes if it frees any
        free_ok = not scenario.task.free_axes or free_axes_refusal(formulation.generator, formulation.settings) is None
        return formulation.applies_to(scenario.task.kind) and free_ok

    out = []
    for scenario_path in shipped_scenarios():
        scenario = get_scenario(str(scenario_path))
        out += [(scenario_path.stem, f.stem) for f in shipped_formulations() if runs(load_formulation(f), scenario)]
    return out


def values(scenario_name: str, formulation_name: str) -> dict[str, float]:
    """Return the reference values of one short episode: the summary's masses (kg) and, on a path, the progress (m)."""
    from mpc_mass.episode.metrics import summarize
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import load_formulation

    scenario = get_scenario(scenario_name).with_overrides(duration_s=DURATION_S)
    formulation = load_formulation(formulation_name)
    robot = scenario.load_robot()
    log = run_episode(scenario, formulation, SimSettings(progress=False), robot)
    row = summarize(log, robot, formulation=formulation.name, scenario=scenario.name, definition="khatib",
                    seed=scenario.seed)
    out = {k: float(row[k]) for k in KEYS}
    if "path_s" in log.columns:
        out["path_s_end"] = float(log["path_s"][-1])
    return out


def main(argv: list[str]) -> int:
    """Write the reference file (`--write`), or print the values that differ from it."""
    from mpc_mass.episode.provenance import package_versions
    from mpc_mass.model.compile import cpu_description

    table = {f"{s}/{f}": values(s, f) for s, f in cases()}
    if "--write" in argv:
        cpu = next((ln.split(":", 1)[1].strip() for ln in cpu_description().splitlines() if "model name" in ln), "")
        record = {"duration_s": DURATION_S, "cpu": cpu, "versions": package_versions(), "values": table}
        FILE.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(table)} cases to {FILE}")
    else:
        print(json.dumps(table, indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
