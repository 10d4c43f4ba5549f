"""`mpc_progress`: the null-space-reduced path MPC that plans the path progress of its horizon with the posture.

`mpc_reduced` on a path puts each knot where the path's own profile would take the target (`PathProgress.preview`
without a cap). On a leg toward the person, where the safety layer cuts the speed, those knots run ahead of the
target, and near the leg's end the later ones are already on the way back: m_u is then minimised along a motion
the arm is not making yet. This generator plans the progress as well. Before each solve it predicts the safety
layer's own path-speed cap (`mpc_mass.safety.layer.contact_pairs` and `speed_cap`: the tool point against every human
capsule, its reduced mass μ, closing speed and E_max with the braking credit) at every knot, at the posture and
joint velocity the previous plan has there. The progress of the horizon is then the fastest profile under
those caps within the path's acceleration limit, braking ahead of a lower cap (`PathProgress.preview_states`),
and the knots' task poses and directions of motion follow it. Each knot's cap needs the tangent of where the
knot is, which the progress decides: `progress_passes` alternations of cap and profile, the first from the
uncapped profile.

Conservative or simplified choices, stated: the person is held as last perceived over the horizon (prediction
`perfect`: the scenario's true future), so a reaching arm's motion is not extrapolated; only the tool point is
checked (the safety layer also checks the arm's links under whole-arm perception); the previous plan's joint
velocity stands for the self-motion at each knot (the first solve: the measured posture at rest).

Decoupled, not one NLP: the posture step minimises m_u along the planned motion at the planned places (its mass
term is what raises the caps), the progress step maximises progress under the caps of the planned postures, and
the receding horizon alternates them. The path speed applied stays the safety layer's one-tick cap: a planned
speed is a prediction, and the safety layer, which sees the state of every tick, decides.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.control import ControlState
from mpc_mass.human.posing import body_and_velocities
from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context, Observation, mpc_reduced
from mpc_mass.safety import layer as iso_safety

free_axes_refusal = mpc_reduced.free_axes_refusal  # its OCP holds the 6-D pose too (`mpc.MPC`)


@dataclass(frozen=True)
class Settings(mpc_reduced.Settings):
    """As `mpc_reduced.Settings`, with how many times cap and progress alternate before each solve."""

    progress_passes: int = 2

    def __post_init__(self):
        super().__post_init__()
        if self.progress_passes < 1:
            raise ValueError(f"progress_passes must be >= 1, got {self.progress_passes}")


class ProgressMPC(mpc_reduced.ReducedMPC):
    """The reduced path MPC whose knots follow a planned progress under the predicted ISO/TS 15066 cap."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        super().__init__(robot, settings, context)
        self._cap_data = robot.model.createData()
        self.planned: list = []  # the last solve's planned path states (PathState, N + 1)
        self.caps = np.zeros(0)  # the last solve's predicted caps (m/s, N)

    def _knot_motion(self, obs: Observation) -> list[tuple[np.ndarray, np.ndarray]]:
        """Return per knot (N+1) the configuration q (nq) and joint velocity v (nv, rad/s) the previous plan has
        there (the first solve: the measured posture at rest)."""
        N, dt = self.ocp.N, self.ocp.dt
        if self._plan is None:
            return [(obs.q, np.zeros(self.robot.nv))] * (N + 1)
        out = []
        for k in range(N + 1):
            theta, v = self._plan.at(obs.t + k * dt)
            out.append((self.robot.q_from_angles(theta), v))
        return out

    def _human_at(self, obs: Observation, t: float):
        """Return the predicted human capsules (world, m) and their end velocities ((K, 2, 3), m/s) at time t (s)."""
        ctx = self.context
        if self.settings.prediction == "perfect" and ctx.human_motion is not None and ctx.human_body is not None:
            return body_and_velocities(ctx.human_body, ctx.human_motion, t)
        caps = obs.human.capsules
        return caps, np.zeros((len(caps), 2, 3))

    def knot_cap(self, q: np.ndarray, v: np.ndarray, tangent: np.ndarray, human, human_ends: np.ndarray) -> float:
        """Return the safety layer's path-speed cap (m/s, inf if no pair closes) at configuration q, joint velocity
        v (rad/s) and path tangent ξ (6,), the tool point against the human capsules
        (`mpc_mass.safety.layer.speed_cap`)."""
        st = ControlState.compute(self.robot, self._cap_data, q, v)  # the kinematics of a simulator tick
        bodies = iso_safety.robot_bodies(self.robot.model, self._cap_data, v, self.robot.ee_frame_id)
        pairs = iso_safety.contact_pairs(bodies, np.linalg.cholesky(st.M), v, human, human_ends, self.context.safety)
        return iso_safety.speed_cap(pairs, st.J, v, tangent, self.context.safety)

    def knot_targets(self, obs: Observation) -> list[tuple[pin.SE3, np.ndarray | None]]:
        """Return per knot (N+1) the task pose (world) and path tangent ξ (6,) of the planned progress (module doc);
        a hold task, an unknown safety layer or a point-cloud human: `mpc.MPC.knot_targets`."""
        path, ctx = self.context.path, self.context
        self.planned, self.caps = [], np.zeros(0)
        if (path is None or obs.path_state is None or ctx.safety is None or obs.human is None
                or obs.human.capsules is None):
            return super().knot_targets(obs)
        N, dt = self.ocp.N, self.ocp.dt
        motion = self._knot_motion(obs)
        humans = [self._human_at(obs, obs.t + k * dt) for k in range(N)]
        states = path.preview_states(obs.path_state, dt, N)
        caps = np.full(N, np.inf)
        for _ in range(self.settings.progress_passes):
            caps = np.array([np.inf if path.finished(st) else
                             self.knot_cap(q, v, path.segment(st).tangent, *human)
                             for st, (q, v), human in zip(states[:N], motion, humans)])
            states = path.preview_states(obs.path_state, dt, N, caps)
        self.planned, self.caps = states, caps
        return [path.pose(st) for st in states]

    def make_step(self, obs: Observation):
        """Plan progress and posture (module docstring); the reference and info of `ReducedMPC.make_step`, with the
        planned path speed of the first interval and the lowest predicted cap of the horizon (m/s)."""
        ref = super().make_step(obs)
        if not self.planned:
            return ref
        info = dict(ref.info, mpc_planned_sdot=float(self.planned[1].sdot),
                    mpc_cap_min=float(min(np.min(self.caps), 1e9)))
        return dataclasses.replace(ref, info=info)


def unsupported(robot: Robot) -> str | None:
    """Return why this generator cannot run on `robot` (None when it can): `mpc_reduced`'s reasons."""
    return mpc_reduced.unsupported(robot)


def make_generator(robot: Robot, settings: Settings, context: Context) -> ProgressMPC:
    """Return the progress-planning reduced path MPC."""
    return ProgressMPC(robot, settings, context)
