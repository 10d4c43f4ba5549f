"""A scenario's `[baselines]`: what the baseline formulations need, computed offline and stored in the file.

`fixed_best_q_deg` (deg, per DoF): the `fixed_best` posture (`mpc_mass.bounds.posture_scan`), the constant posture
of the task pose's self-motion at t = 0 with the shortest time-optimal bound; written by
`mpc-mass fixed-best SCENARIO --write`, read by `Scenario.task_and_start(robot, "fixed_best")`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc_mass.model.kinematics import solve_ik

BASELINE_KEYS = ("fixed_best_q_deg",)


class BaselineError(ValueError):
    """A scenario's `[baselines]` cannot serve (missing, another robot's, stale): the message says how to fix it."""


@dataclass(frozen=True)
class Baselines:
    """A scenario's `[baselines]` (module docstring); None: not computed for this scenario."""

    fixed_best_q_deg: tuple[float, ...] | None = None


def fixed_best_start(scenario, robot):
    """Return the task pose at t = 0 of `scenario` and its stored `fixed_best` posture holding it (polished by IK).

    Raises BaselineError (the scenario's `ScenarioError` then) naming the file, the key and the command that writes
    it when the scenario has no `[baselines] fixed_best_q_deg`, or when the stored posture no longer holds the pose
    (the task changed).
    """
    where = f"scenario {scenario.name!r} ({scenario.source or 'no file'})"
    fix = f"run `mpc-mass fixed-best {scenario.source or scenario.name} --write`"
    stored = scenario.baselines.fixed_best_q_deg
    if stored is None:
        raise BaselineError(f"{where}: a formulation with start = 'fixed_best' needs [baselines] fixed_best_q_deg, "
                            f"which the scenario lacks; {fix} to compute and store it")
    if len(stored) != robot.nv:
        raise BaselineError(f"{where}: baselines.fixed_best_q_deg has {len(stored)} angles, {robot.name} has "
                            f"{robot.nv} DoF; {fix}")
    target, _ = scenario.task_and_start(robot)
    q = robot.q_from_angles(np.radians(stored))
    try:
        polished = solve_ik(robot, target, q)
    except ValueError:
        polished = None
    if polished is None or np.max(np.abs(robot.angles(polished) - robot.angles(q))) > 1e-4:
        raise BaselineError(f"{where}: baselines.fixed_best_q_deg does not hold the task pose at t = 0 (the task "
                            f"changed since it was written?); {fix} to recompute it")
    return target, polished


__all__ = ["BASELINE_KEYS", "BaselineError", "Baselines", "fixed_best_start"]
