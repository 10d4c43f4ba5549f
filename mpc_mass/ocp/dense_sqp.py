"""SQP on the null-space-reduced OCP (`NullspaceOCP`): one compiled linearisation, a dense QP in N controls.

Each iteration linearises the OCP along the current (θ, z) in one call of the mapped, compiled
knot function, condenses it to a dense QP in δz (N variables; `NullspaceOCP.linearise`) and
solves that with DAQP (dual active set, CasADi's `daqp` conic plugin). `max_iter = 1` is the
real-time iteration (RTI); more iterations run until ‖δz‖∞ ≤ tol and the states close their
gaps (‖F_k − θ_{k+1}‖∞ ≤ tol). The step is full (no line search): the Gauss–Newton proximal
weight ρ_q (by default the robot's, as the full MPC's) keeps it short where m_u bends.

Soft kinematic rows (`soft_kinematics` > 0): the joint velocity rows and the joint acceleration rows each get
one non-negative slack shared by the whole horizon, |V_k| ≤ v_max + σ_v and |ΔV_k / dt| ≤ a_max + σ_a,
priced W (σ_v + σ_a) + ½ (σ_v² + σ_a²) in the QP's cost (an exact L1 penalty: where the hard rows are
feasible and W exceeds their multipliers the answer is the hard one). A linearisation whose rows no step can
meet (a preview near a singular posture, a far first guess) then still gets a step instead of an infeasible
QP; the slacks of the last QP are reported (`DenseSQPResult.slack`), and the shared QP keeps the robot's hard
limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from mpc_mass.model.buffered import BufferedCall
from mpc_mass.ocp.nullspace import NullspaceOCP
from mpc_mass.ocp.regularization import RULES, is_q_regularization, resolve_q_regularization

QP_FEASIBILITY = 1e-6  # largest violation of a QP row by its solution that counts as solved


@dataclass(frozen=True)
class DenseSQPSettings:
    """Iterations per solve (1 = RTI), tolerance, Gauss–Newton proximal weight and the dense QP solver."""

    max_iter: int = 1
    tol: float = 1e-8  # rad/s on δz, rad on the gaps
    # kg/rad², ρ_q; "robot" / "minima": the robot file's `[ocp] q_regularization`, else measured
    # (`mpc_mass.ocp.regularization`)
    q_regularization: float | Literal["robot", "minima"] = "robot"
    qpsol: Literal["daqp", "qrqp"] = "daqp"
    # W, the L1 price of the velocity slack (cost per rad/s) and of the acceleration slack (per rad/s²); 0: hard rows
    soft_kinematics: float = 0.0

    def __post_init__(self):
        if (self.max_iter < 1 or not self.tol > 0 or not is_q_regularization(self.q_regularization)
                or not self.soft_kinematics >= 0):
            raise ValueError(f"max_iter must be >= 1, tol > 0, q_regularization a number >= 0 or one of "
                             f"{list(RULES)} and "
                             f"soft_kinematics >= 0, got {self.max_iter}, {self.tol}, {self.q_regularization!r}, "
                             f"{self.soft_kinematics}")
        if self.qpsol not in ("daqp", "qrqp"):
            raise ValueError(f"unknown dense QP solver {self.qpsol!r}; choose one of ['daqp', 'qrqp']")


@dataclass(frozen=True)
class DenseSQPResult:
    """One solve: controls z (N, rad/s), states θ ((N+1)×nv, rad), interval velocities V (N×nv, rad/s),
    the model cost at the last linearisation, success, status, iterations, wall time (s), last step ‖δz‖∞, and the
    last QP's slacks (σ_v rad/s, σ_a rad/s²; zeros with hard rows)."""

    z: np.ndarray
    theta: np.ndarray
    V: np.ndarray
    cost: float
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    step: float
    slack: np.ndarray


class DenseSQP:
    """The SQP of the module docstring over one `NullspaceOCP`; `solve` takes parameters and a warm start.

    `q_start` (nq) is the posture a "robot" ρ_q is measured at when the robot file states none (default: home);
    the ρ_q used is `q_regularization` (kg/rad²).
    """

    def __init__(self, ocp: NullspaceOCP, settings: DenseSQPSettings = DenseSQPSettings(),
                 q_start: np.ndarray | None = None):
        self.ocp, self.settings = ocp, settings
        self.q_regularization = resolve_q_regularization(settings.q_regularization, ocp.robot, q_start,
                                                         ocp.problem.definition)
        self._step = BufferedCall(self.step_function)  # build (and compile) now, not inside the first solve

    @cached_property
    def step_function(self) -> ca.Function:
        """Return one SQP step (θ̄ nv×(N+1), z̄, params, n̄, lo, hi) → (z, θ, ‖δz‖∞, gap, model cost, QP violation,
        slacks).

        The compiled linearisation and the QP solver in one CasADi function: one call from Python per iteration.
        The QP's own violation of its rows is returned (an infeasible or failed QP shows there).
        """
        ocp, N, nv = self.ocp, self.ocp.N, self.ocp.nv
        lin = ocp.linearisation
        ins = [ca.MX.sym(lin.name_in(i), *lin.size_in(i)) for i in range(lin.n_in())]
        H, g, A, lb, ub, theta, S, cost, gap = lin(*ins[:6], self.q_regularization)
        lbx = -np.inf * ca.DM.ones(N)
        if self.settings.soft_kinematics > 0:
            H, g, A, lb, ub, lbx = self._soften(H, g, A, lb, ub, lbx)
        opts: dict = {"error_on_fail": False}
        if self.settings.qpsol == "qrqp":
            opts.update({"print_iter": False, "print_header": False})
        nx = H.shape[0]
        qp = ca.conic("dense_qp", self.settings.qpsol, {"h": ca.Sparsity.dense(nx, nx),
                                                        "a": ca.Sparsity.dense(A.shape[0], nx)}, opts)
        x = qp(h=H, g=g, a=A, lba=lb, uba=ub, lbx=lbx)["x"]
        Ax = A @ x
        viol = ca.fmax(0, ca.fmax(ca.fmax(ca.mmax(lb - Ax), ca.mmax(Ax - ub)), ca.mmax(lbx - x)))
        dz, slack = x[:N], ca.vertcat(x[N:], ca.DM.zeros(N + 2 - nx))
        theta_new = theta + ca.reshape(S @ dz, nv, N + 1)
        return ca.Function("dense_sqp_step", ins[:6],
                           [ins[1] + dz, theta_new, ca.mmax(ca.fabs(dz)), gap, cost, viol, slack],
                           [lin.name_in(i) for i in range(6)],
                           ["z", "theta", "step", "gap", "cost", "violation", "slack"])

    def _soften(self, H: ca.MX, g: ca.MX, A: ca.MX, lb: ca.MX, ub: ca.MX, lbx: ca.DM) -> tuple:
        """Return the QP (H, g, A, lb, ub, lbx) in (δz, σ_v, σ_a) with the velocity and acceleration rows soft.

        Each soft row lb ≤ a δz ≤ ub becomes a δz + σ ≥ lb and a δz − σ ≤ ub (two one-sided rows), σ ≥ 0 priced W.
        """
        rows, W = self.ocp.row_slices, self.settings.soft_kinematics
        blocks, lows, highs = [], [], []
        for name, sl in rows.items():
            n = sl.stop - sl.start
            if not n:
                continue
            a, lo, hi = A[sl, :], lb[sl], ub[sl]
            soft = ("velocity", "acceleration").index(name) if name in ("velocity", "acceleration") else None
            if soft is None:
                blocks.append(ca.horzcat(a, ca.MX(n, 2)))
                lows.append(lo)
                highs.append(hi)
                continue
            col = ca.DM.zeros(n, 2)
            col[:, soft] = 1
            inf = np.inf * ca.DM.ones(n)
            blocks += [ca.horzcat(a, col), ca.horzcat(a, -col)]
            lows += [lo, -inf]
            highs += [inf, hi]
        # a unit curvature on σ (½ σ²): DAQP needs a positive definite Hessian, and with 1e-6 its answers broke the
        # soft rows by up to 8e-4 (measured on pick-place)
        return (ca.diagcat(H, ca.MX.eye(2)), ca.vertcat(g, W, W), ca.vertcat(*blocks), ca.vertcat(*lows),
                ca.vertcat(*highs), ca.vertcat(lbx, 0, 0))

    def solve(self, params: np.ndarray, theta0: np.ndarray, z0: np.ndarray, nbar: np.ndarray) -> DenseSQPResult:
        """Return the solution from the guess (θ ((N+1)×nv, rad), z (N)); θ₀ is replaced by the measured θ.

        Never raises on a solver failure: a failed QP ends the solve with success False and the last iterate.
        """
        st, ocp, dt = self.settings, self.ocp, self.ocp.dt
        t0 = time.perf_counter()
        theta = np.array(theta0, dtype=float)
        theta[0] = params[:ocp.nv]
        z = np.array(z0, dtype=float)
        status, success, step, cost, iterations = "max_iter", False, float("inf"), float("nan"), 0
        slack = np.zeros(2)
        lo, hi = ocp.joint_box(theta[0])
        for it in range(1, st.max_iter + 1):
            iterations = it
            z_new, th_new, dz, gap, cost, viol, sl = self._step(theta.T, z, params, nbar, lo, hi)
            z_new, th_new = z_new.ravel(), th_new.T
            step, cost = float(dz), float(cost)
            if not (float(viol) <= QP_FEASIBILITY and np.all(np.isfinite(z_new)) and np.all(np.isfinite(th_new))):
                status, success = f"QP failed (row violation {float(viol):.2g})", False
                break
            z, theta, success, slack = z_new, th_new, True, np.asarray(sl, dtype=float).ravel()
            if step <= st.tol and float(gap) <= st.tol:
                status = "Solve_Succeeded"
                break
        V = np.diff(theta, axis=0) / dt
        return DenseSQPResult(z, theta, V, cost, success, status, iterations, time.perf_counter() - t0, step, slack)
