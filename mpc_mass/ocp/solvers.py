"""Solvers for a transcribed OCP (`MultipleShooting`), chosen apart from the problem: IPOPT, fatrop, SQP-RTI.

* `ipopt`: interior point; warm start from the shifted previous solution
  (`warm_start_init_point`, a lowered `mu_init`), iteration cap for real time.
* `fatrop`: structure-exploiting interior point; the NLP is already stage-wise
  (x₀, u₀, x₁, …; per stage the dynamics x_{k+1} − F(x_k, u_k) first, then its
  path constraints), `structure_detection: auto`.
* `sqp_rti`: CasADi's `sqpmethod` with hpipm as the QP solver, one iteration
  per call (real-time iteration) from the shifted previous solution.

Hessian: `exact` (CasADi AD, second derivatives: the knot function runs in
the CasADi VM), `gauss-newton` (a constant PSD matrix: the quadratic terms
exactly, ρ_q I on the joint angles for the reflected mass, constraint
curvature dropped — works with the compiled first-order knot), or
`limited-memory` (IPOPT's L-BFGS).
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from mpc_mass.ocp.regularization import RULES, is_q_regularization, resolve_q_regularization
from mpc_mass.ocp.transcription import MultipleShooting

SOLVERS = ("ipopt", "fatrop", "sqp_rti")
_IPOPT_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}


@dataclass(frozen=True)
class SolverSettings:
    """Which NLP solver, its Hessian, iteration caps and tolerances."""

    solver: Literal["ipopt", "fatrop", "sqp_rti"] = "ipopt"
    hessian: Literal["exact", "gauss-newton", "limited-memory"] = "gauss-newton"
    # kg/rad², ρ_q of the Gauss–Newton Hessian; "robot": the robot file's `[ocp] q_regularization`, else measured
    # at the episode's start (`mpc_mass.ocp.regularization`); "minima": the same, measured at m_u's minima
    q_regularization: float | Literal["robot", "minima"] = "robot"
    max_iter: int = 30  # per solve (sqp_rti: iterations per call, 1 = RTI)
    tol: float = 1e-6
    mu_init: float = 1e-4  # interior-point barrier at a warm start
    compiled: bool = True  # compiled C for the knot function and its Jacobian (first-order Hessians only)
    qpsol: Literal["hpipm", "qrqp", "osqp"] = "hpipm"
    accept_violation: float = 1e-3  # sqp_rti: a step whose constraint violation exceeds this is a failure

    def __post_init__(self):
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown OCP solver {self.solver!r}; choose one of {SOLVERS}")
        if self.hessian == "limited-memory" and self.solver != "ipopt":
            raise ValueError("hessian='limited-memory' is IPOPT's; use 'gauss-newton' or 'exact' with fatrop, sqp_rti")
        if self.hessian == "exact" and self.compiled:
            raise ValueError("hessian='exact' needs second derivatives: set compiled=false (the CasADi VM)")
        if self.solver == "fatrop" and self.hessian != "exact":
            raise ValueError("fatrop computes its own Hessian: use hessian='exact' (with compiled=false)")
        if not is_q_regularization(self.q_regularization):
            raise ValueError(f"q_regularization must be a number >= 0 (kg/rad²) or one of {list(RULES)}, "
                             f"got {self.q_regularization!r}")
        if self.max_iter < 1 or not self.tol > 0:
            raise ValueError("max_iter must be >= 1 and tol > 0")


@dataclass(frozen=True)
class OCPResult:
    """One solve: primal w, multipliers, objective, success, status, iterations, wall time (s), its share in
    function evaluations (s), and every cost term's weighted value at w (`costs`, name → value; they sum to f)."""

    w: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    f: float
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    eval_time_s: float
    costs: dict[str, float] = field(default_factory=dict)


class OCPSolver:
    """An `nlpsol` over the OCP, built once; `solve` takes parameters, bounds and a warm start.

    `q_start` (nq) is the posture a "robot" ρ_q is measured at when the robot file states none (default: home);
    the ρ_q used is `q_regularization` (kg/rad²).
    """

    def __init__(self, ocp: MultipleShooting, settings: SolverSettings = SolverSettings(),
                 q_start: np.ndarray | None = None):
        self.ocp, self.settings = ocp, settings
        self.q_regularization = (resolve_q_regularization(settings.q_regularization, ocp.robot, q_start,
                                                          ocp.problem.definition)
                                 if settings.hessian == "gauss-newton" else None)
        self.nlp = ocp.build_nlp(compiled=settings.compiled)
        name, problem = f"{ocp.robot.name}_{settings.solver}", {k: self.nlp[k] for k in "xpfg"}
        self.solver = ca.nlpsol(name, self._plugin, problem, self._options())

    @property
    def _plugin(self) -> str:
        return {"ipopt": "ipopt", "fatrop": "fatrop", "sqp_rti": "sqpmethod"}[self.settings.solver]

    def _options(self) -> dict:
        s = self.settings
        # the VM path expands the MX graph (mapped knots) to one SX graph: ~4x faster derivatives
        opts: dict = {"print_time": False, "error_on_fail": False, "expand": not s.compiled}
        if s.hessian == "gauss-newton":
            opts["hess_lag"] = self.ocp.gauss_newton_hessian(self.q_regularization)
        if s.solver == "ipopt":
            opts.update({
                "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": s.tol, "ipopt.max_iter": s.max_iter,
                "ipopt.constr_viol_tol": s.tol,
                "ipopt.acceptable_tol": 10 * s.tol, "ipopt.acceptable_iter": 3,
                "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": s.mu_init,
                "ipopt.warm_start_bound_push": 1e-8, "ipopt.warm_start_mult_bound_push": 1e-8,
                "ipopt.warm_start_slack_bound_push": 1e-8, "ipopt.bound_push": 1e-8, "ipopt.mu_strategy": "monotone",
            })
            if s.hessian == "limited-memory":
                opts["ipopt.hessian_approximation"] = "limited-memory"
        elif s.solver == "fatrop":
            opts.update({"structure_detection": "auto", "equality": list(self.nlp["equality"]),
                         "fatrop": {"print_level": 0, "tol": s.tol, "max_iter": s.max_iter, "mu_init": s.mu_init,
                                    "bound_push": 1e-8}})
        else:
            qp_opts = {"error_on_fail": False}
            if s.qpsol == "hpipm":
                qp_opts["hpipm"] = {"iter_max": 100, "res_g_max": 1e-8, "res_b_max": 1e-8, "res_d_max": 1e-8,
                                    "res_m_max": 1e-8}
            elif s.qpsol == "qrqp":
                qp_opts.update({"print_iter": False, "print_header": False})
            else:
                qp_opts["osqp"] = {"verbose": False, "eps_abs": 1e-8, "eps_rel": 1e-8}
            opts.update({"qpsol": s.qpsol, "qpsol_options": qp_opts, "max_iter": s.max_iter, "max_iter_ls": 0,
                         "tol_pr": s.tol, "tol_du": s.tol, "print_header": False, "print_iteration": False,
                         "print_status": False})
        return opts

    def solve(self, params: np.ndarray, lbw: np.ndarray, ubw: np.ndarray, w0: np.ndarray,
              lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None) -> OCPResult:
        """Return the solution from initial guess w0 (and multipliers, if given); never raises on solver failure."""
        args = dict(x0=w0, p=params, lbx=lbw, ubx=ubw, lbg=self.nlp["lbg"], ubg=self.nlp["ubg"])
        if lam_g0 is not None:
            args["lam_g0"] = lam_g0
        if lam_x0 is not None:
            args["lam_x0"] = lam_x0
        t0 = time.perf_counter()
        try:
            sol = self.solver(**args)
        except RuntimeError as exc:  # an evaluation error inside the solver: a failed solve, not a crash
            return OCPResult(np.asarray(w0), np.zeros(len(self.nlp["lbg"])), np.zeros(len(w0)), float("nan"), False,
                             f"exception: {exc}"[:200], 0, time.perf_counter() - t0, 0.0,
                             dict.fromkeys(self.nlp["cost_names"], float("nan")))
        elapsed = time.perf_counter() - t0
        stats = self.solver.stats()
        w = np.array(sol["x"]).ravel()
        status = str(stats.get("return_status", stats.get("success")))
        iterations = int(stats.get("iter_count", 0))
        if self.settings.solver == "sqp_rti":
            # a real-time iteration always "fails" by its iteration cap: judge the step by its feasibility
            success = status == "Solve_Succeeded" or (np.all(np.isfinite(w)) and self.constraint_violation(
                w, params, lbw, ubw) <= self.settings.accept_violation)
        else:
            success = bool(stats.get("success", False)) or status in _IPOPT_OK
        success = bool(success and np.all(np.isfinite(w)))
        evals = sum(v for k, v in stats.items()
                    if k.startswith("t_wall_nlp_") or k.startswith("t_wall_hess") or k == "t_wall_convexify")
        return OCPResult(w, np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel(), float(sol["f"]), success,
                         status, iterations, elapsed, float(evals), self.cost_values(w, params))

    @functools.cached_property
    def _costs(self) -> ca.Function:
        return ca.Function("costs", [self.nlp["x"], self.nlp["p"]], [self.nlp["costs"]])

    def cost_values(self, w: np.ndarray, params: np.ndarray) -> dict[str, float]:
        """Return every cost term's weighted value at w (name → value, in the objective's units)."""
        values = np.array(self._costs(w, params)).ravel()
        return {name: float(v) for name, v in zip(self.nlp["cost_names"], values)}

    @functools.cached_property
    def _g(self) -> ca.Function:
        return ca.Function("g", [self.nlp["x"], self.nlp["p"]], [self.nlp["g"]])

    def constraint_violation(self, w: np.ndarray, params: np.ndarray, lbw: np.ndarray, ubw: np.ndarray) -> float:
        """Return the largest violation of bounds and constraints at w (units of each row)."""
        g = np.array(self._g(w, params)).ravel()
        return float(max(np.max(np.maximum(self.nlp["lbg"] - g, 0)), np.max(np.maximum(g - self.nlp["ubg"], 0)),
                         np.max(np.maximum(lbw - w, 0)), np.max(np.maximum(w - ubw, 0))))
