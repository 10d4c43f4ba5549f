"""SQP on the null-space-reduced OCP (`NullspaceOCP`): one compiled linearisation, a dense QP in N controls.

Each iteration linearises the OCP along the current (θ, z) in one call of the mapped, compiled
knot function, condenses it to a dense QP in δz (N variables; `NullspaceOCP.linearise`) and
solves that with DAQP (dual active set, CasADi's `daqp` conic plugin). `max_iter = 1` is the
real-time iteration (RTI); more iterations run until ‖δz‖∞ ≤ tol and the states close their
gaps (‖F_k − θ_{k+1}‖∞ ≤ tol). The step is full (no line search): the Gauss–Newton proximal
weight ρ_q (by default the robot's, as the full MPC's) keeps it short where m_u bends.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from mpc_mass.ocp.buffered import BufferedCall
from mpc_mass.ocp.nullspace import NullspaceOCP
from mpc_mass.ocp.regularization import resolve_q_regularization

QP_FEASIBILITY = 1e-6  # largest violation of a QP row by its solution that counts as solved


@dataclass(frozen=True)
class DenseSQPSettings:
    """Iterations per solve (1 = RTI), tolerance, Gauss–Newton proximal weight and the dense QP solver."""

    max_iter: int = 1
    tol: float = 1e-8  # rad/s on δz, rad on the gaps
    # kg/rad², ρ_q; "robot": the robot file's `[ocp] q_regularization`, else measured (`mpc_mass.ocp.regularization`)
    q_regularization: float | Literal["robot"] = "robot"
    qpsol: Literal["daqp", "qrqp"] = "daqp"

    def __post_init__(self):
        rho_ok = self.q_regularization == "robot" or (not isinstance(self.q_regularization, str)
                                                      and self.q_regularization >= 0)
        if self.max_iter < 1 or not self.tol > 0 or not rho_ok:
            raise ValueError("max_iter must be >= 1, tol > 0 and q_regularization a number >= 0 or 'robot', got "
                             f"{self.max_iter}, {self.tol}, {self.q_regularization!r}")
        if self.qpsol not in ("daqp", "qrqp"):
            raise ValueError(f"unknown dense QP solver {self.qpsol!r}; choose one of ['daqp', 'qrqp']")


@dataclass(frozen=True)
class DenseSQPResult:
    """One solve: controls z (N, rad/s), states θ ((N+1)×nv, rad), interval velocities V (N×nv, rad/s),
    the model cost at the last linearisation, success, status, iterations, wall time (s), last step ‖δz‖∞."""

    z: np.ndarray
    theta: np.ndarray
    V: np.ndarray
    cost: float
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    step: float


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
        """Return one SQP step (θ̄ nv×(N+1), z̄, params, n̄, lo, hi) → (z, θ, ‖δz‖∞, gap, model cost, QP violation).

        The compiled linearisation and the QP solver in one CasADi function: one call from Python per iteration.
        The QP's own violation of its rows is returned (an infeasible or failed QP shows there).
        """
        ocp, N, nv = self.ocp, self.ocp.N, self.ocp.nv
        opts: dict = {"error_on_fail": False}
        if self.settings.qpsol == "qrqp":
            opts.update({"print_iter": False, "print_header": False})
        qp = ca.conic("dense_qp", self.settings.qpsol, {"h": ca.Sparsity.dense(N, N),
                                                        "a": ca.Sparsity.dense(ocp.n_rows, N)}, opts)
        lin = ocp.linearisation
        ins = [ca.MX.sym(lin.name_in(i), *lin.size_in(i)) for i in range(lin.n_in())]
        H, g, A, lb, ub, theta, S, cost, gap = lin(*ins[:6], self.q_regularization)
        dz = qp(h=H, g=g, a=A, lba=lb, uba=ub)["x"]
        Adz = A @ dz
        viol = ca.fmax(0, ca.fmax(ca.mmax(lb - Adz), ca.mmax(Adz - ub)))
        theta_new = theta + ca.reshape(S @ dz, nv, N + 1)
        return ca.Function("dense_sqp_step", ins[:6], [ins[1] + dz, theta_new, ca.mmax(ca.fabs(dz)), gap, cost, viol],
                           [lin.name_in(i) for i in range(6)], ["z", "theta", "step", "gap", "cost", "violation"])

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
        lo, hi = ocp.joint_box(theta[0])
        for it in range(1, st.max_iter + 1):
            iterations = it
            z_new, th_new, dz, gap, cost, viol = self._step(theta.T, z, params, nbar, lo, hi)
            z_new, th_new = z_new.ravel(), th_new.T
            step, cost = float(dz), float(cost)
            if not (float(viol) <= QP_FEASIBILITY and np.all(np.isfinite(z_new)) and np.all(np.isfinite(th_new))):
                status, success = f"QP failed (row violation {float(viol):.2g})", False
                break
            z, theta, success = z_new, th_new, True
            if step <= st.tol and float(gap) <= st.tol:
                status = "Solve_Succeeded"
                break
        V = np.diff(theta, axis=0) / dt
        return DenseSQPResult(z, theta, V, cost, success, status, iterations, time.perf_counter() - t0, step)
