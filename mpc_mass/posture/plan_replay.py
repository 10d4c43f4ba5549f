"""`plan_replay`: a path clairvoyant plan's posture schedule replayed in the loop (`mpc-mass path-clairvoyant --json`).

The plan (`mpc_mass.bounds.path_clairvoyant`) gives the joint angles θ_i at path arclengths L_i (m, over the whole
task). Each call reads where the path is (`Observation.path_state`: the finished segments' length plus s) and returns
θ interpolated linearly in L there, with the velocity dθ/dL · ṡ; the safety layer, the QP and the path's speed are
the loop's, not the plan's. It is the plan re-simulated closed loop: what the clairvoyant posture schedule buys
when the loop, not the NLP's grid, sets the speed. It knows the future (the plan was solved knowing the person's
motion): an upper reference, not an online method.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context, Observation, PostureGenerator, PostureReference

START = "fixed_best"  # the plan's branch starts there; its free posture is pulled to from the first tick on


@dataclass(frozen=True)
class Settings:
    """The plan file (a `mpc-mass path-clairvoyant --json` record) and which of its plans to replay."""

    plan_file: str = ""
    plan: str = "free"  # "free" (the clairvoyant posture) or "branch" (fixed_best's branch: a check of the replay)


@dataclass(frozen=True, eq=False)
class ArclengthSchedule:
    """Joint angles θ_i (n, nv) rad at path arclengths L_i (n,) m over a whole path task, linear in between."""

    arclength: np.ndarray
    theta: np.ndarray

    def reference(self, robot: Robot, obs: Observation) -> PostureReference:
        """Return (q(θ(L)), dθ/dL ṡ) at the observed path's arclength L (m; clipped to the schedule)."""
        state, L_i = obs.path_state, self.arclength
        L = float(np.clip(state.done_length + state.s, L_i[0], L_i[-1]))
        i = int(np.clip(np.searchsorted(L_i, L, side="right") - 1, 0, len(L_i) - 2))
        w = (L - L_i[i]) / (L_i[i + 1] - L_i[i])
        theta = (1.0 - w) * self.theta[i] + w * self.theta[i + 1]
        slope = (self.theta[i + 1] - self.theta[i]) / (L_i[i + 1] - L_i[i])
        return PostureReference(robot.q_from_angles(theta), slope * state.sdot, info={"schedule_arclength_m": L})


class PlanReplay(PostureGenerator):
    """Returns the plan's angles at the path's arclength, and their rate along the path times ṡ."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        if context.task_kind != "path":
            raise ValueError("formulation generator 'plan_replay' needs a path task (task.kind = 'path'), got "
                             f"{context.task_kind!r}")
        path = Path(settings.plan_file)
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
            self._schedule = ArclengthSchedule(np.asarray(record["arclength_m"], dtype=float),
                                               np.asarray(record[settings.plan]["theta"], dtype=float))
        except (OSError, KeyError, ValueError) as exc:
            raise ValueError(f"plan_replay: settings.plan_file = {settings.plan_file!r}: not a path-clairvoyant "
                             f"record with plan {settings.plan!r} ('free' or 'branch') and arclength_m ({exc})"
                             ) from None
        self._robot = robot

    def make_step(self, obs: Observation) -> PostureReference:
        """Return (q(θ(L)), dθ/dL ṡ) at the path's arclength L (m) now."""
        return self._schedule.reference(self._robot, obs)


def make_generator(robot: Robot, settings: Settings, context: Context) -> PlanReplay:
    """Return the `plan_replay` generator."""
    return PlanReplay(robot, settings, context)
