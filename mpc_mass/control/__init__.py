"""The shared torque-level QP controller (1 kHz): end-effector pose task + posture regularisation, under limits.

Every formulation uses this same controller; only the posture reference
(q_des, v_des) differs. One QP per control tick, over x = [a; τ]
(joint accelerations a in rad/s², joint torques τ in N m, both nv long):

    minimise    Σ_k ‖A_k y_k − b_k‖²       y_k = a or τ: the block of x task k acts on
    subject to  M(q) a + h(q, v) = τ        (rigid-body dynamics)
                lo ≤ a ≤ hi, lo ≤ τ ≤ hi     (the box limits of each block, intersected)
                G_l x ≤ h_l                  (any other limit: the energy rows)

Pink-style pieces, one concern per module:

- `state`: what a tick feeds the QP: `ControlState` (kinematics and dynamics,
  computed once with Pinocchio, read by every task and limit), `TaskReference`
  (pose target, posture, optional target twist / feed-forward) and
  `EnergyBound`;
- `tasks`: each returns the rows (A, b) of its weighted least-squares term:
  `PoseTask` (6D end-effector pose, velocities LOCAL_WORLD_ALIGNED; or 5D with the tool's yaw free,
  `TaskAxes`),
  `PostureTask` (joint-space PD reference: the seed's posture torque),
  `TorqueRegularisation` (tiny ‖τ‖²);
- `limits`: box limits return (lo, hi) on a block, `TorqueLimit`,
  `JointPositionLimit`, `JointVelocityLimit`; with
  `QPSettings.energy_constraint`, `EnergyLimit` returns (G, h) of G x ≤ h
  (ISO/TS 15066 transferred energy at a robot point);
- `problem`: `QPProblem`, the QP stated once as a DPP `cvxpy.Problem` whose
  data are fixed-shape `cp.Parameter`s;
- `backends` / `codegen`: who solves it, picked by `QPSettings.solver`:
  "cvxpygen": C code generated from that problem by CVXPYgen (OSQP inside),
  compiled once into the cache and imported later (lwr4plus, 1000
  closed-loop ticks: QP 0.06-0.15 ms, 0.2-0.3 ms while the energy bound
  binds; a whole `solve` call 0.2-0.6 ms); "osqp" / "clarabel": plain
  `problem.solve` (OSQP warm-started): 1.6-3.5 ms; "auto" (default):
  "cvxpygen" when generation works, otherwise "osqp" with a `RuntimeWarning`
  saying why. `TorqueQP.backend` names the one in use;
- `controller`: `QPSettings`, `TorqueQP` and its `QPResult`.

The solver sees every limit tightened by `constraint_margin` (relative) and its
answer is re-checked against the untightened limits; τ is reported as M a + h
from the solver's a, so the dynamics hold to rounding. A QP that fails, is
infeasible, returns non-finite values or misses a limit gives instead the
fallback torque, gravity compensation plus joint damping τ = g(q) − K_d v
saturated to ±tau_max, with status "fallback": `TorqueQP.solve` never raises
for numerical reasons.
"""

from mpc_mass.control.backends import QPError
from mpc_mass.control.controller import QP_BACKENDS, QPResult, QPSettings, TorqueQP
from mpc_mass.control.limits import EnergyLimit, EnergyRows, JointPositionLimit, JointVelocityLimit, TorqueLimit
from mpc_mass.control.state import ControlState, EnergyBound, TaskReference
from mpc_mass.control.tasks import FREE_AXES, PoseTask, PostureTask, TaskAxes, TorqueRegularisation, check_free_axes

__all__ = [
    "FREE_AXES", "QP_BACKENDS", "ControlState", "EnergyBound", "EnergyLimit", "EnergyRows", "JointPositionLimit",
    "JointVelocityLimit", "PoseTask", "PostureTask", "QPError", "QPResult", "QPSettings", "TaskAxes", "TaskReference",
    "TorqueLimit", "TorqueQP", "TorqueRegularisation", "check_free_axes",
]
