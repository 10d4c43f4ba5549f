"""The expected wall time of a `mpc-mass compare` run, from its plan alone: a table of wall s per simulated s per
formulation (measured on a two-core machine), scaled by a short calibration run of `fixed` on this machine, plus the
compilation of solvers into an empty cache. `compare` orders its formulations by it (longest first) and prints it."""

from __future__ import annotations

import os
import time

# rough wall s per simulated s of one worker process on this 2-core machine (the episodes of the README's 20 s run,
# both cores busy, 2026-12-25 10:20 UTC: 189 s of wall time in all, its calibration 0.49 ms), per formulation name or
# else generator, per oracle instant (one search per formulation and instant: 9.7-10.3 s for 41 instants) and a
# local cluster's start (worker imports, the robot's, the oracle's and the solvers' builds; a 2 s run of two
# formulations took 9.4 s in all): the estimate `compare` prints first
WALL_PER_SIM_S = {"fixed": 0.74, "fixed_best": 0.72, "nullspace_gradient": 0.78, "nullspace_gradient_tuned": 0.94,
                  "nullspace_gradient_motion": 0.93, "oracle_tracking": 0.91, "mpc": 1.93, "mpc_fast": 1.78,
                  "mpc_rti": 1.61, "mpc_rti_fast": 0.99, "mpc_fatrop": 1.12, "mpc_reduced": 1.78}
WALL_PER_ORACLE_INSTANT_S = 0.24
# on a path the safety layer pairs every robot body with every human capsule each tick: `fixed` on pick-place, and per
# generator where a path costs more (the README's pick-place run, 2026-12-25 10:30 UTC, two episodes at a time, its
# calibration 0.75 ms, scaled to the table's 0.5: fixed 8.6 s, nullspace_gradient_motion 12.6 s, mpc_path 18.8 s for
# 9 s; mpc_progress and nullspace_progress by their earlier ratios to mpc_path and to fixed_best, 1.86 and 1.35)
WALL_PER_SIM_S_PATH = 0.64
WALL_PER_SIM_S_PATH_BY_GENERATOR = {"nullspace_gradient": 0.94, "mpc_reduced": 1.40, "mpc_progress": 2.6,
                                    "nullspace_progress": 0.86}
CLUSTER_START_S = 5.0
# the calibration: `fixed`'s tick on paper-circle the table above is stated at (the calibration of the runs it was
# measured from, 0.49 and 0.75 ms, scaled to it), the ticks timed here to scale it, and the compilation of every
# solver a default run needs on an empty cache
REFERENCE_FIXED_TICK_MS = 0.5
CALIBRATION_S = 0.3
COMPILE_S = 60.0


def machine_speed() -> tuple[float, float]:
    """Return (this machine's cost now relative to the table's, `fixed`'s measured tick in ms): 0.3 s of `fixed` on
    paper-circle in this process, its second half timed (the first ticks build and, on an empty cache, compile)."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import load_formulation

    scenario = get_scenario("paper-circle").with_overrides(duration_s=CALIBRATION_S)
    stamps: list[tuple[float, float]] = []  # (fraction done, wall s): the second half's ticks are the ones timed
    run_episode(scenario, load_formulation("fixed"), SimSettings(progress=False),
                on_progress=lambda fraction: stamps.append((fraction, time.perf_counter())))
    (f0, t0), (f1, t1) = next(s for s in stamps if s[0] >= 0.5), stamps[-1]
    tick_ms = 1e3 * (t1 - t0) / max((f1 - f0) * round(CALIBRATION_S / SimSettings().dt), 1)
    return tick_ms / REFERENCE_FIXED_TICK_MS, tick_ms


def compile_estimate_s() -> float:
    """Return the wall time (s) to add for compiling solvers: `COMPILE_S` when the compile cache holds no library."""
    from mpc_mass.model.compile import cache_dir

    return 0.0 if any(cache_dir().glob("*.so")) else COMPILE_S


def estimate_line(request) -> str:
    """Return the line `compare` prints first: the expected wall time and its basis (a calibration run here)."""
    speed, tick_ms = machine_speed()
    compile_s = compile_estimate_s()
    wall = expected_duration_s(request, speed) + compile_s
    amount = f"{wall / 60:.1f} min" if wall > 120 else f"{wall:.0f} s" if wall >= 10 else f"{wall:.1f} s"
    basis = (f"the table of wall s per simulated s x {speed:.2f}: `fixed` ticks here in {tick_ms:.2f} ms, in"
             f" {REFERENCE_FIXED_TICK_MS:.2f} ms when the table was measured")
    if compile_s:
        basis += f"; + {compile_s:.0f} s to compile solvers into an empty cache"
    return f"expected duration: roughly {amount} ({basis})"


def expected_duration_s(request, speed: float = 1.0) -> float:
    """Return a rough estimate of a compare request's wall time (s) on a 2-core machine, from its plan alone: the
    formulations' episodes and oracle searches shared by the worker processes (`request.workers`), plus the
    cluster's start when there are several, all times `speed` (this machine's cost relative to the table's)."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.formulations import load_formulation, shipped_formulations

    files = request.formulations or tuple(str(p) for p in shipped_formulations())
    scenario = get_scenario(request.scenario).with_overrides(duration_s=request.duration_s, robot=request.robot)
    scenario.load_robot()  # a bad robot fails here, before anything is printed
    kind = scenario.task.kind
    every = request.oracle_every_s if request.oracle else None
    costs = [formulation_wall_s(f, kind, scenario.duration_s, every)
             for f in (load_formulation(f) for f in files) if f.applies_to(kind)]  # compare skips the others
    parallel = max(1, min(request.workers or os.cpu_count() or 1, len(costs)))
    return speed * (sum(costs) / parallel + (CLUSTER_START_S if parallel > 1 else 0.0))


def formulation_wall_s(formulation, kind: str, duration_s: float, oracle_every_s: float | None) -> float:
    """Return the table's rough wall time (s, at its calibration) of one formulation's episode of `duration_s` s on
    a `kind` task and, on a hold task with `oracle_every_s`, of its oracle scoring (compare skips it on a path)."""
    if kind == "path":
        return duration_s * WALL_PER_SIM_S_PATH_BY_GENERATOR.get(formulation.generator, WALL_PER_SIM_S_PATH)
    wall = duration_s * WALL_PER_SIM_S.get(formulation.name, WALL_PER_SIM_S.get(formulation.generator, 1.0))
    if oracle_every_s is not None:
        wall += (int(duration_s / oracle_every_s) + 1) * WALL_PER_ORACLE_INSTANT_S
    return wall
