"""`mpc_reduced`: the receding-horizon MPC on the null-space-reduced OCP (`mpc_mass.ocp.nullspace`).

The same prediction, parameters and plan hand-over as `mpc`; the controls are the
self-motion speeds z_k of a 7-DoF arm holding its 6-D task pose (one per interval), and
the solver is the dense SQP (`mpc_mass.ocp.dense_sqp`: compiled linearisation + DAQP),
one iteration per call (RTI, `max_iter = 1`) or several (until the step and the gaps are below `tol`, or
`max_iter`: a solve stopped there still gives its last iterate, counted as `mpc_iteration_caps`).

Warm start: the previous plan moved one generator period ahead along itself (states by the
plan's interpolation, controls held per interval, at rest after its horizon). The reference
self-motion direction n̄ is the null vector at the measured posture, signed like the previous
one, so that z keeps its meaning from call to call.

On a path the knots carry the predicted targets (`mpc.MPC.knot_targets`), each knot's pose in the slot of the
knot before it (`pose_slots`).

Failure is never fatal: a failed solve keeps the previous plan (counted, `mpc_failures`).
The plan is piecewise linear in θ (the interval velocities V_k, no acceleration), at rest
after the horizon; the shared QP follows it and keeps the task.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from mpc_mass.model.robots import Robot
from mpc_mass.ocp.dense_sqp import DenseSQP, DenseSQPSettings
from mpc_mass.ocp.nullspace import TASK_DIM, NullspaceOCP
from mpc_mass.posture import Context, Observation, Plan, PostureReference, mpc

free_axes_refusal = mpc.free_axes_refusal  # its OCP holds the 6-D pose too (`mpc.MPC`)


@dataclass(frozen=True)
class Settings(mpc.Settings):
    """As `mpc.Settings`, with the dense SQP's settings as `[settings.solver]`."""

    solver: DenseSQPSettings = field(default_factory=DenseSQPSettings)

    def __post_init__(self):
        super().__post_init__()
        if self.warm_start_gap != float("inf"):  # its warm start is the previous plan's self-motion (`_warm_start`)
            raise ValueError("warm_start_gap is the full-OCP MPC's (generator 'mpc'); the reduced MPC takes none")


class ReducedMPC(mpc.MPC):
    """Receding-horizon planner on the reduced OCP; `make_step` runs the dense SQP once and returns its plan."""

    ocp_class = NullspaceOCP
    solver_class = DenseSQP

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        super().__init__(robot, settings, context)
        self._plan: Plan | None = None
        self._z = np.zeros(self.ocp.N)
        self._nbar: np.ndarray | None = None
        self.iteration_caps = 0

    def counters(self) -> dict[str, int]:
        """Return the failed solves and, when iterating (max_iter > 1), the solves stopped at max_iter before their
        step and gaps reached tol (their last iterate is the plan)."""
        out = super().counters()
        if self.settings.solver.max_iter > 1:
            out["mpc_iteration_caps"] = self.iteration_caps
        return out

    def pose_slots(self, targets: list[pin.SE3]) -> list[pin.SE3]:
        """Return knot k+1's pose in knot k's slot (the last knot keeps its own): the step F of interval k pulls
        θ_{k+1} onto the pose of knot k+1 (`mpc_mass.ocp.nullspace`), which matters when the target moves."""
        return targets[1:] + targets[-1:]

    def _warm_start(self, t: float, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (θ̄ (N+1)×nv rad, z̄ (N) rad/s): the previous plan from time t on, or rest at θ₀."""
        N, dt = self.ocp.N, self.ocp.dt
        if self._plan is None:
            return np.tile(theta0, (N + 1, 1)), np.zeros(N)
        shift = t - self._plan.t0
        theta = np.array([self._plan.at(t + k * dt)[0] for k in range(N + 1)])
        idx = np.floor((shift + np.arange(N) * dt) / dt + 1e-9).astype(int)
        z = np.where(idx < N, self._z[np.minimum(idx, N - 1)], 0.0)
        return theta, z

    def make_step(self, obs: Observation) -> PostureReference:
        """Solve the reduced OCP from the measured state; return the plan (or keep the previous one, counted)."""
        params = self.parameters(obs)
        theta0 = self.robot.angles(obs.q)
        nbar = self.ocp.reference_direction(theta0)
        if self._nbar is not None and nbar @ self._nbar < 0:
            nbar = -nbar
        theta_bar, z_bar = self._warm_start(obs.t, theta0)
        result = self.solver.solve(params, theta_bar, z_bar, nbar)
        self.solves += 1
        self.failures += not result.success
        self.iteration_caps += result.success and result.status == "max_iter"
        if result.success:
            self._nbar, self._z = nbar, result.z
            nv = self.robot.nv
            plan = Plan(obs.t, self.ocp.dt, result.theta, np.vstack([result.V, np.zeros(nv)]),
                        np.zeros((self.ocp.N, nv)))
            self._plan = plan
            self._reference = PostureReference(self.robot.q_from_angles(result.theta[0]), result.V[0], plan=plan)
        info = {"mpc_failures": self.failures, "mpc_iterations": result.iterations,
                "mpc_solve_ms": result.solve_time_s * 1e3, "mpc_cost": result.cost, "mpc_step": result.step}
        if self.settings.solver.soft_kinematics > 0:
            info |= {"mpc_velocity_slack": float(result.slack[0]), "mpc_acceleration_slack": float(result.slack[1])}
        return dataclasses.replace(self._reference, info=info)


def unsupported(robot: Robot) -> str | None:
    """Return why this generator cannot run on `robot` (None when it can): it plans one self-motion, so 7 DoF."""
    if robot.nv < TASK_DIM + 1:
        return (f"{robot.name} has {robot.nv} DoF: holding the 6-D pose leaves no self-motion to plan (the "
                f"null-space-reduced MPC would have no control)")
    if robot.nv != TASK_DIM + 1:
        return (f"the null-space-reduced MPC plans one self-motion coordinate (7 DoF); {robot.name} has "
                f"{robot.nv} DoF")
    return None


def make_generator(robot: Robot, settings: Settings, context: Context) -> ReducedMPC:
    """Return the null-space-reduced MPC posture generator."""
    return ReducedMPC(robot, settings, context)
