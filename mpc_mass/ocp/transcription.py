"""Multiple-shooting transcription of an `OCPProblem`: layout, NLP, bounds, guesses, warm start, trajectory.

The variables are stage-wise, w = (x₀, c₀, x₁, c₁, …, x_N), x_k = (θ_k, v_k) and the control
c_k = (a_k, pose slack s_k); the constraints per stage come in block order (the dynamics
first, then that stage's path constraints: the layout fatrop's structure detection
needs; IPOPT and sqpmethod take the same NLP). The knot function runs once per knot
through `Function.map`.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import casadi as ca
import numpy as np

from mpc_mass.model.robots import Robot
from mpc_mass.ocp.plan import Plan
from mpc_mass.ocp.problem import OCPProblem, OCPSettings, reflected_mass_problem
from mpc_mass.ocp.terms import Knot, knots_of


@dataclass(frozen=True)
class Layout:
    """Index bookkeeping of the stage-wise NLP: nv joints, N intervals, nslack slacks per control."""

    nv: int
    N: int
    nslack: int  # per stage k < N

    @property
    def nx(self) -> int:
        """Return the state size (θ, v)."""
        return 2 * self.nv

    @property
    def nu(self) -> int:
        """Return the control size (a, slack)."""
        return self.nv + self.nslack

    @property
    def stage(self) -> int:
        """Return the variables per stage k < N."""
        return self.nx + self.nu

    @property
    def n_w(self) -> int:
        """Return the number of NLP variables."""
        return self.N * self.stage + self.nx

    def x(self, k: int) -> slice:
        """Return the slice of state x_k in w."""
        return slice(k * self.stage, k * self.stage + self.nx)

    def control(self, k: int) -> slice:
        """Return the slice of control c_k = (a_k, s_k) in w, k < N."""
        return slice(k * self.stage + self.nx, (k + 1) * self.stage)


def _refuse_constant_rows(g: ca.MX, w: ca.MX, owner: list[tuple[str, int]]) -> None:
    """Raise ValueError naming the block and knot of any constraint row that depends on no variable.

    Such a row constrains nothing, and it breaks structure detection (HPIPM assigns it to the wrong stage).
    """
    nnz = np.bincount(np.array(ca.jacobian_sparsity(g, w).row(), dtype=int), minlength=g.numel())
    empty = [owner[i] for i in np.flatnonzero(nnz == 0)]
    if empty:
        name, k = empty[0]
        raise ValueError(f"constraint {name!r} at knot {k}: {len(empty)} row(s) depend on no variable "
                         f"(e.g. an energy point that never moves); choose points that move with q")


class MultipleShooting:
    """The NLP of an `OCPProblem` by multiple shooting, with its bounds, guesses and solution read-out."""

    def __init__(self, problem: OCPProblem):
        self.problem, self.robot, self.sym = problem, problem.robot, problem.sym
        self.layout = Layout(problem.robot.nv, problem.horizon, problem.n_slack)

    @property
    def points(self) -> tuple[str, ...]:
        """Return the energy points' frame names."""
        return self.problem.points

    @property
    def n_params(self) -> int:
        """Return the parameter vector's length."""
        return self.problem.n_params

    def pack_params(self, *args, **kwargs) -> np.ndarray:
        """Return the parameter vector (see `OCPProblem.pack_params`)."""
        return self.problem.pack_params(*args, **kwargs)

    @property
    def n_g(self) -> int:
        """Return the number of constraint rows, derived from the blocks' sizes and spans."""
        N = self.layout.N
        return sum(len(knots_of(b.span, N)) * b.size for b in self.problem.constraints.values())

    # ---------------------------------------------------------------- the NLP
    def _mapped(self, w: ca.MX, P: ca.MX, compiled: bool) -> dict[str, ca.MX]:
        """Return the knot function's outputs over all knots (one column per knot), mapped once."""
        L, nv, N = self.layout, self.robot.nv, self.layout.N
        knot = self.problem.knot_function(compiled)
        if not knot.n_out():
            return {}
        Z = ca.horzcat(*[ca.vertcat(w[L.x(k)], w[L.control(k)][:nv] if k < N else ca.MX.zeros(nv))
                         for k in range(N + 1)])
        PK = ca.reshape(P[2 * nv:], self.problem.n_knot_params, N + 1)
        mapped = knot.map(N + 1)(Z, PK)
        return dict(zip(knot.name_out(), [mapped] if knot.n_out() == 1 else mapped))

    def _knots(self, w: ca.MX, P: ca.MX, outs: dict[str, ca.MX]) -> list[Knot]:
        """Return per-knot views of w and of the mapped outputs (fresh slices: each term reads its own)."""
        L, nv, N = self.layout, self.robot.nv, self.layout.N
        knots = []
        for k in range(N + 1):
            xk = w[L.x(k)]
            ck = w[L.control(k)] if k < N else None
            knots.append(Knot(k, xk[:nv], xk[nv:], ck[:nv] if k < N else None,
                              ck[nv:] if k < N and L.nslack else None, w[L.x(k + 1)] if k < N else None,
                              {name: out[:, k] for name, out in outs.items()}, P[:nv]))
        return knots

    def build_nlp(self, compiled: bool = False) -> dict:
        """Return the NLP {x, p, f, g} (MX), lbg, ubg, equality flags, and each cost term's total (`costs`, names)."""
        L, problem = self.layout, self.problem
        w, P = ca.MX.sym("w", L.n_w), ca.MX.sym("P", problem.n_params)
        outs = self._mapped(w, P, compiled)
        knots = self._knots(w, P, outs)
        # each term reads its own slices of w, as the hand-written cost did (the MX gradient's summation order)
        parts = {}
        for c in problem.costs:
            views = self._knots(w, P, outs)
            parts[c.name] = {k: c.weight * c.term.value(views[k]) for k in knots_of(c.term.span, L.N)}
        # terms sharing a span are summed before joining f: the hand-written cost's order, kept bit for bit
        groups = [[c.name for c in g] for _, g in itertools.groupby(problem.costs, key=lambda c: c.term.span)]
        f = 0
        g, lbg, ubg, eq, owner = [], [], [], [], []
        for k in range(L.N + 1):
            for name, block in problem.constraints.items():
                if k in knots_of(block.span, L.N):
                    expr = block.expr(knots[k])
                    if expr.numel() != block.size:
                        raise ValueError(f"constraint {name!r}: {expr.numel()} rows at knot {k}, "
                                         f"its bounds {block.size}")
                    g.append(expr)
                    lbg.extend(block.lower)
                    ubg.extend(block.upper)
                    eq.extend([block.equality] * block.size)
                    owner.extend([(name, k)] * block.size)
            for group in groups:
                active = [parts[name][k] for name in group if k in parts[name]]
                if active:
                    f = f + sum(active[1:], active[0])
        f = f if isinstance(f, ca.MX) else ca.MX(f)  # no cost term at all
        _refuse_constant_rows(ca.vertcat(*g), w, owner)
        costs = [sum(list(p.values())[1:], list(p.values())[0]) if p else ca.MX(0) for p in parts.values()]
        return {"x": w, "p": P, "f": f, "g": ca.vertcat(*g), "lbg": np.array(lbg), "ubg": np.array(ubg),
                "equality": eq, "costs": ca.vertcat(*costs), "cost_names": [c.name for c in problem.costs]}

    def gauss_newton_hessian(self, q_regularization: float) -> ca.Function:
        """Return a PSD Hessian of the Lagrangian: Σ 2 w JᵣᵀJᵣ over the residual terms, ρ_q I on proximal variables.

        The reflected mass's own curvature is indefinite and the constraints' curvature is dropped
        (Gauss–Newton): the step is a proximal gradient step on m_u, bounded by ρ_q (kg/rad²). With linear
        residuals (all terms today) the matrix is constant.
        """
        L, problem = self.layout, self.problem
        w, P = ca.MX.sym("x", L.n_w), ca.MX.sym("p", problem.n_params)
        knots = self._knots(w, P, self._mapped(w, P, compiled=False))
        residuals, weights, proximal = [], [], []
        for c in problem.costs:
            for k in knots_of(c.term.span, L.N):
                r, prox = c.term.residual(knots[k]), c.term.proximal(knots[k])
                if r is not None:
                    residuals.append(r)
                    weights.extend([2 * c.weight] * r.numel())
                if prox is not None:
                    proximal.append(prox)
        J = ca.jacobian(ca.vertcat(*residuals), w) if residuals else ca.MX(0, L.n_w)
        Jp = ca.jacobian(ca.vertcat(*proximal), w) if proximal else ca.MX(0, L.n_w)
        x0, p0 = np.zeros(L.n_w), np.zeros(problem.n_params)
        prox_diag = q_regularization * (np.abs(np.array(ca.Function("jp", [w, P], [Jp])(x0, p0))).sum(axis=0) > 0)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.n_g)
        W = np.array(weights)
        if ca.depends_on(J, ca.vertcat(w, P)):
            H = J.T @ ca.diag(W) @ J + ca.DM(ca.diag(np.maximum(prox_diag, 1e-9)))
        else:
            Jn = np.array(ca.Function("jr", [w, P], [J])(x0, p0))
            Hn = Jn.T @ (W[:, None] * Jn)
            Hn[np.diag_indices(L.n_w)] = np.maximum(np.diag(Hn) + prox_diag, 1e-9)
            H = ca.DM(ca.sparsify(ca.DM(Hn)))
        return ca.Function("gauss_newton_hess", [w, P, lam_f, lam_g], [lam_f * H], ["x", "p", "lam_f", "lam_g"],
                           ["hess_gamma_x_x"])

    # ---------------------------------------------------------------- bounds, guesses, read-out
    def bounds(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (lbw, ubw): the variable bounds on every knot (rad, rad/s, rad/s²), x₀ fixed to the measured state."""
        L = self.layout
        theta0 = self.robot.angles(q)
        lbw, ubw = np.full(L.n_w, -np.inf), np.full(L.n_w, np.inf)
        for b in self.problem.variable_bounds.values():
            x_lo, x_hi = b.state(theta0)
            a_lo, a_hi = b.acceleration()
            for k in range(L.N + 1):
                lbw[L.x(k)], ubw[L.x(k)] = np.maximum(lbw[L.x(k)], x_lo), np.minimum(ubw[L.x(k)], x_hi)
                if k < L.N:
                    a = slice(L.control(k).start, L.control(k).start + L.nv)
                    lbw[a], ubw[a] = np.maximum(lbw[a], a_lo), np.minimum(ubw[a], a_hi)
        x0 = np.r_[theta0, v]
        lbw[L.x(0)] = x0
        ubw[L.x(0)] = x0
        return lbw, ubw

    def initial_guess(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return a cold-start guess: every knot at the measured state, zero accelerations."""
        L = self.layout
        w0 = np.zeros(L.n_w)
        for k in range(L.N + 1):
            w0[L.x(k)] = np.r_[self.robot.angles(q), v]
        return w0

    def pack_trajectory(self, theta: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Return the solution vector of a trajectory (θ rad, v rad/s: (N+1)×nv; a rad/s²: N×nv); slacks zero."""
        L = self.layout
        w = np.zeros(L.n_w)
        for k in range(L.N + 1):
            w[L.x(k)] = np.r_[theta[k], v[k]]
            if k < L.N:
                w[L.control(k)][: self.robot.nv] = a[k]
        return w

    def time_shift(self, w: np.ndarray, shift_s: float) -> np.ndarray:
        """Return a solution moved `shift_s` seconds ahead along its own plan (any shift, not only whole stages)."""
        theta, v, a = self.trajectory(w)
        dt, N = self.problem.dt, self.layout.N
        plan = Plan(0.0, dt, theta, v, a)
        states = [plan.at(shift_s + k * dt) for k in range(N + 1)]
        acc = np.array([a[min(N - 1, int((shift_s + k * dt) // dt))] if shift_s + k * dt < N * dt
                        else np.zeros(self.robot.nv) for k in range(N)])
        return self.pack_trajectory(np.array([s[0] for s in states]), np.array([s[1] for s in states]), acc)

    def trajectory(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (θ (N+1)×nv rad, v (N+1)×nv rad/s, a N×nv rad/s²) of a solution vector."""
        L, nv = self.layout, self.robot.nv
        X = np.array([w[L.x(k)] for k in range(L.N + 1)])
        A = np.array([w[L.control(k)][:nv] for k in range(L.N)])
        return X[:, :nv], X[:, nv:], A


class ReflectedMassOCP(MultipleShooting):
    """The default problem of `OCPSettings` (`reflected_mass_problem`), transcribed by multiple shooting."""

    def __init__(self, robot: Robot, settings: OCPSettings = OCPSettings()):
        self.settings = settings
        super().__init__(reflected_mass_problem(robot, settings))
