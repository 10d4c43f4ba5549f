"""`branch_following`: the start posture's IK branch along the path, followed — a baseline with no strategy.

At construction it computes, from the episode's start posture (`fixed_best`'s for the shipped formulation), the
posture inverse kinematics reaches by continuation at `samples` points of every segment of the whole task (each
solve from the previous one: `mpc_mass.model.kinematics.solve_ik`, the full pose of the path's placement), and
each call returns that branch at the path's arclength with its velocity along the path times ṡ
(`plan_replay.ArclengthSchedule`). It uses the path alone, not the person: what `fixed_best`'s scan evaluates (its
bound ranks postures by their branch), where holding a constant posture reference lets the QP's posture task pick
another self-motion. On a hold task (no path) it holds the start posture, as `fixed` does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc_mass.model.kinematics import solve_ik
from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context, Observation, PostureGenerator, PostureReference
from mpc_mass.posture.plan_replay import ArclengthSchedule

START = "fixed_best"


@dataclass(frozen=True)
class Settings:
    """The branch's samples per path segment."""

    samples: int = 20

    def __post_init__(self) -> None:
        if self.samples < 1:
            raise ValueError(f"settings.samples must be at least 1, got {self.samples}")


def ik_branch(robot: Robot, segments, q0: np.ndarray, samples: int) -> ArclengthSchedule:
    """Return the IK continuation from q0 over `segments` (each with `length` m and `placement(s)`), `samples`
    points per segment, as angles at the arclength (m) from the path's start; ValueError where IK fails."""
    q, L, thetas = np.asarray(q0, dtype=float).copy(), [0.0], [robot.angles(q0)]
    done = 0.0
    for seg in segments:
        for k in range(1, samples + 1):
            q = solve_ik(robot, seg.placement(seg.length * k / samples), q, tol=1e-12, max_iter=200)
            L.append(done + seg.length * k / samples)
            thetas.append(robot.angles(q))
        done += seg.length
    return ArclengthSchedule(np.array(L), np.array(thetas))


class BranchFollowing(PostureGenerator):
    """Returns the start posture's IK branch at the path's arclength, with its rate along the path times ṡ."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        self._robot, self._schedule = robot, None
        self._hold = PostureReference(np.asarray(context.q0, dtype=float).copy(), np.zeros(robot.nv))
        if context.task_kind == "path":
            path = context.path
            segments = [path.cycle[i % len(path.cycle)] for i in range(path.n_segments)]
            self._schedule = ik_branch(robot, segments, context.q0, settings.samples)

    def make_step(self, obs: Observation) -> PostureReference:
        """Return (q(θ(L)), dθ/dL ṡ) on the branch at the path's arclength L (m) now; on a hold task (q0, 0)."""
        return self._hold if self._schedule is None else self._schedule.reference(self._robot, obs)


def make_generator(robot: Robot, settings: Settings, context: Context) -> BranchFollowing:
    """Return the `branch_following` generator."""
    return BranchFollowing(robot, settings, context)
