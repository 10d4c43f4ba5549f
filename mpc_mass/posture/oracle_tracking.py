"""`oracle_tracking`: the oracle posture for the current u, fed to the QP as the posture reference.

At its (low) rate, the generator minimises m_u over the self-motion manifold
of the task pose (`context.target`) along the perceived u
(`mpc_mass.model.oracle.Oracle`: IPOPT from the previous optimum, the measured
posture and seeded random starts on the manifold) and returns the best
posture as q_des with v_des = 0. It knows nothing of the dynamics nor of the
transition between two optima (the optimum may jump to another branch of the
manifold when u turns): the QP's posture task has to get there. Comparing it
with the other formulations shows what ignoring dynamics and transitions costs.

With `component = true` (hold tasks, one redundant DoF) the search stays on
the connected component of the self-motion manifold through the starting
posture (`mpc_mass.model.oracle.scan_self_motion`): its starts are `n_starts`
postures spread along that component, and an optimum off it is rejected. The
whole manifold may hold other components the arm cannot reach while holding
the pose (on `panda` at home, the shoulder-flipped branch q₁ + π, −q₂, q₃ + π
has the same m_u): a q_des there leaves the QP's posture task pulling against
the pose task (measured: 2.8 mm pose error and m_u above `fixed`).

With the task's yaw free (`Context.free_axes`), the manifold is that of the 5 constrained coordinates (position
and tool axis; `Oracle(free_axis=...)`), two-dimensional on a 7-DoF arm: `component` (a 1-D trace) then raises.

If no start converges on the manifold, the previous q_des is kept and `info`
says so (`oracle_failed` = 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from mpc_mass.control import TaskAxes
from mpc_mass.model.oracle import Oracle, scan_self_motion
from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context, Observation, PostureGenerator, PostureReference

WARMUP_U = np.array([1.0, 0.0, 0.0])  # any direction: the warm-up only builds the NLPs and the manifold starts
SCAN_STEP = 0.02  # rad, continuation step tracing the component
ON_COMPONENT_RAD = 0.1  # a posture this close (joint space, rad) to a traced point is on the component


@dataclass(frozen=True)
class Settings:
    """Parameters of the oracle posture search."""

    n_starts: int = 6  # random starts on the manifold, besides the previous optimum and the measured posture
    definition: Literal["context", "khatib", "projected"] = "context"  # "context": the episode's definition
    seed: int = 0  # seed of the random starts
    component: bool = False  # only the connected self-motion component of the starting posture (module docstring)

    def __post_init__(self):
        if self.n_starts < 0:
            raise ValueError(f"n_starts must be >= 0, got {self.n_starts}")


class OracleTracking(PostureGenerator):
    """q_des ← argmin of m_u along u on the task pose's self-motion manifold; the previous q_des if the search fails."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        definition = context.resolve_definition(settings.definition)
        self.robot, self.target = robot, context.target
        self._component, self._starts = None, []
        axes = TaskAxes(context.free_axes)
        if settings.component and axes.free_axes:
            raise ValueError("oracle_tracking: component = true traces a 1-D self-motion (a 6-D task); the task "
                             f"frees {list(axes.free_axes)}: set component = false or free_axes = []")
        if settings.component and context.task_kind == "hold" and robot.nv == 7:
            traced = scan_self_motion(robot, context.q0, step=SCAN_STEP)
            self._component = np.array([robot.angles(q) for q in traced])
            picks = np.linspace(0, len(traced) - 1, settings.n_starts + 2)[1:-1].round().astype(int)
            self._starts = [traced[i] for i in picks]
        n_random = 0 if self._component is not None else settings.n_starts
        self.oracle = Oracle(robot, definition=definition, n_starts=n_random, seed=settings.seed,
                             free_axis=axes.free_index)
        self.oracle.minimize(self.target, WARMUP_U, [context.q0])  # build the NLP and the starts outside the loop
        self._q_des = np.asarray(context.q0, dtype=float).copy()
        self._optimum: list[np.ndarray] = []
        self._zero = np.zeros(robot.nv)
        self.failures = 0

    def counters(self) -> dict[str, int]:
        """Return the calls where no start converged on the manifold (the previous q_des was kept)."""
        return {"oracle_search_failures": self.failures}

    def make_step(self, obs: Observation) -> PostureReference:
        """Return the oracle posture for obs.u (v_des = 0), or the previous q_des if no start converged."""
        target = self.target if obs.target is None else obs.target  # a path task's current target
        hints = self._optimum + [np.asarray(obs.q, dtype=float)] + self._starts
        on_component = {} if self._component is None else {"accept": self._on_component}
        result = self.oracle.minimize(target, obs.u, hints, **on_component)
        info = {"converged": result.converged, "starts": result.starts, "oracle_failed": int(not result.success)}
        if result.success:
            self._q_des, self._optimum = result.q.copy(), [result.q.copy()]
            info["m_u_ref"] = result.m_u
        else:
            self.failures += 1
            info["status"] = "no start converged on the manifold: kept the previous q_des"
        return PostureReference(self._q_des.copy(), self._zero, info)


    def _on_component(self, q: np.ndarray) -> bool:
        """Return whether q lies on the traced component of the starting posture (within ON_COMPONENT_RAD)."""
        return bool(np.min(np.linalg.norm(self._component - self.robot.angles(q), axis=1)) < ON_COMPONENT_RAD)


def free_axes_refusal(settings: Settings) -> str | None:
    """Return why a formulation with these settings refuses a task that frees a tool axis (None: it runs one)."""
    return "component = true traces a 1-D self-motion (a 6-D task)" if settings.component else None


def make_generator(robot: Robot, settings: Settings, context: Context) -> OracleTracking:
    """Return the oracle-tracking generator."""
    return OracleTracking(robot, settings, context)
