"""The null-space-reduced OCP: one self-motion control per stage, the task pose kept by construction.

For a 7-DoF arm holding a 6-D pose the joint motion that keeps the pose is one-dimensional.
The control of interval k is the self-motion speed z_k (rad/s along a unit joint direction),
and the step over dt is

    θ_{k+1} = F(θ_k, z_k) = θ_k + dt z_k n(θ_k) − J_e⁺(θ_k) e(θ_k),

with e the task-pose error of `PoseBlock` (m, rad) against the pose in knot k's parameters (the generator puts
knot k+1's pose there, so θ_{k+1} lands on a moving target), J_e = ∂e/∂θ, J_e⁺ = J_eᵀ (J_e J_eᵀ + λ² I)⁻¹,
and n(θ) = N(θ) n̄ / ‖N(θ) n̄‖ the self-motion direction: the null-space projection
N = I − J_e⁺ J_e of the reference direction n̄ (the null vector at the measured posture, a
parameter, so that n keeps its sign along the horizon). The last term is a Gauss–Newton
step back onto the pose, so the states stay on the task to second order.

The joint velocity of interval k is V_k = (θ_{k+1} − θ_k) / dt; the cost and constraints are
those of `reflected_mass_problem`, restated on (θ_k, V_k):

    Σ_{k=1..N} w_m m_u(θ_k) + Σ_{k<N} w_v ‖V_k‖² + w_a ‖(V_k − V_{k−1}) / dt‖² + w_vN ‖V_{N−1}‖²

(V_{−1} the measured velocity; the plan is at rest after the horizon), subject to the joint
position bounds at k ≥ 1, |V_k| ≤ v_max, |V_k − V_{k−1}| ≤ a_max dt, the ISO/TS 15066 energy
rows of `EnergyBlock` at 1 ≤ k < N with V_k, and the gravity torques |g(θ_k)| ≤ τ_max at
k ≥ 1 (the plan is slow: the velocity and acceleration parts of τ are left to the shared QP).

`NullspaceOCP.knot_sx` is the function of a knot returning F, its Jacobians and every cost
and constraint value with its first derivatives, compiled to C once per robot and dt;
`linearisation` maps it over the N + 1 knots (one call) and condenses the result into a dense
QP in the N controls (a few large matrix operations in CasADi's MX virtual machine).
`nlp` states the same problem by single shooting for a reference solver (IPOPT).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from mpc_mass.model.compile import maybe_compile
from mpc_mass.model.robots import Robot
from mpc_mass.ocp.problem import OCPSettings, reflected_mass_problem
from mpc_mass.ocp.terms import EnergyBlock, PoseBlock, ReflectedMassCost, TorqueBlock

TASK_DIM = 6
DAMPING = 1e-6  # λ of J_e⁺ (m or rad): only keeps the solve defined at a singular pose


@dataclass(frozen=True)
class Linearisation:
    """The OCP linearised along (θ̄, z̄) and condensed to a dense QP in δz (N): ½ δzᵀ H δz + gᵀ δz, lb ≤ A δz ≤ ub.

    theta: (N+1)×nv states as a function of δz are theta + S δz (S: (N+1)×nv×N, rad per rad/s);
    cost: the objective's value at δz = 0 (the model's, with the gaps closed); gap: the largest |F_k − θ̄_{k+1}| (rad).
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    theta: np.ndarray
    S: np.ndarray
    cost: float
    gap: float


class NullspaceOCP:
    """The reduced OCP of a 7-DoF robot (module docstring): knot function, condensing, reference NLP."""

    def __init__(self, robot: Robot, settings: OCPSettings = OCPSettings()):
        if robot.nv != TASK_DIM + 1:
            raise ValueError(f"the null-space-reduced MPC needs a robot with {TASK_DIM + 1} DoF (one self-motion "
                             f"for a 6-D pose); {robot.name} has {robot.nv}")
        if settings.pose != "band":
            raise ValueError(f"the null-space-reduced MPC keeps the pose by construction: pose must be 'band', "
                             f"got {settings.pose!r}")
        self.robot, self.settings = robot, settings
        self.problem = reflected_mass_problem(robot, settings)
        self.N, self.dt, self.nv = settings.horizon, settings.dt, robot.nv
        bounds = self.problem.variable_bounds["joints"]
        self._joint_bounds = bounds

    @property
    def points(self) -> tuple[str, ...]:
        """Return the energy points' frame names."""
        return self.problem.points

    def pack_params(self, *args, **kwargs) -> np.ndarray:
        """Return the parameter vector (the layout of `OCPProblem.pack_params`)."""
        return self.problem.pack_params(*args, **kwargs)

    # ---------------------------------------------------------------- the knot function
    @cached_property
    def knot_sx(self) -> ca.Function:
        """Return (θ (nv), z, p_knot, n̄ (nv)) → F, ∂F/∂θ, ∂F/∂z, m_u, ∇m_u, energy rows and Jacobians, g(θ), ∂g/∂θ."""
        problem, sym, nv, dt = self.problem, self.problem.sym, self.nv, self.dt
        theta, z = ca.SX.sym("theta", nv), ca.SX.sym("z")
        pk, nbar = ca.SX.sym("p_knot", problem.n_knot_params), ca.SX.sym("nbar", nv)
        ks = problem.knot_symbols(pk)
        q = sym.q_of_angles(theta)

        def at(expr: ca.SX, v: ca.SX | None = None) -> ca.SX:
            expr = ca.substitute(expr, sym.q, q)
            zero = ca.SX.zeros(nv)
            return ca.substitute(ca.substitute(expr, sym.v, zero if v is None else v), sym.a, zero)

        e = at(PoseBlock.of("band", 0, 0).knot_expr(ks))
        Je = ca.jacobian(e, theta)
        X = ca.solve(Je @ Je.T + DAMPING**2 * ca.SX.eye(TASK_DIM), ca.horzcat(Je @ nbar, e))
        d = nbar - Je.T @ X[:, 0]
        n = d / ca.norm_2(d)
        F = theta + dt * z * n - Je.T @ X[:, 1]
        V = (F - theta) / dt
        m = at(ReflectedMassCost().knot_expr(ks))
        F_theta, F_z = ca.jacobian(F, theta), ca.jacobian(F, z)
        # the energy rows as a function of (θ, V), chained through V = (F − θ)/dt: one reverse sweep per row
        # for the explicit θ-dependence instead of forward sweeps through F
        Vs = ca.SX.sym("V", nv)
        energy = at(EnergyBlock.of(len(problem.points)).knot_expr(ks), Vs) if problem.points else ca.SX(0, 1)
        e_V = ca.jacobian(energy, Vs)
        energy_theta = ca.jacobian(energy, theta) + e_V @ (F_theta - ca.SX.eye(nv)) / dt
        energy_z = e_V @ F_z / dt
        energy, energy_theta, energy_z = (ca.substitute(x, Vs, V) for x in (energy, energy_theta, energy_z))
        tau_g = at(TorqueBlock.of(self.robot.tau_max).knot_expr(ks))
        outs = [F, F_theta, F_z, m, ca.gradient(m, theta), energy, energy_theta, energy_z, tau_g,
                ca.jacobian(tau_g, theta)]
        names = ["F", "F_theta", "F_z", "m_u", "m_u_theta", "energy", "energy_theta", "energy_z", "tau_g",
                 "tau_g_theta"]
        return ca.Function(f"{self.robot.name}_nullspace_knot", [theta, z, pk, nbar], outs,
                           ["theta", "z", "p_knot", "nbar"], names, {"cse": True})

    # ---------------------------------------------------------------- parameters and bounds
    def reference_direction(self, theta: np.ndarray) -> np.ndarray:
        """Return n̄: the unit self-motion direction at θ (rad), signed so that its largest entry is positive."""
        pk = np.zeros(self.problem.n_knot_params)
        f = self._pose_jacobian
        Je = np.array(f(theta, pk))
        n = np.linalg.svd(Je)[2][-1]
        return n if n[np.argmax(np.abs(n))] > 0 else -n

    @cached_property
    def _pose_jacobian(self) -> ca.Function:
        problem, sym = self.problem, self.problem.sym
        theta, pk = ca.SX.sym("theta", self.nv), ca.SX.sym("p_knot", problem.n_knot_params)
        e = ca.substitute(PoseBlock.of("band", 0, 0).knot_expr(problem.knot_symbols(pk)), sym.q,
                          sym.q_of_angles(theta))
        return ca.Function("pose_jacobian", [theta, pk], [ca.jacobian(e, theta)])

    def knot_params(self, params: np.ndarray) -> np.ndarray:
        """Return the per-knot parameters (n_knot_params × (N+1)) of a parameter vector."""
        return params[2 * self.nv:].reshape(self.N + 1, self.problem.n_knot_params).T

    def joint_box(self, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the joint position bounds (rad) of the plan's states given the measured θ₀ (`JointBounds`)."""
        lo, hi = self._joint_bounds.state(theta0)
        return lo[:self.nv], hi[:self.nv]

    # ---------------------------------------------------------------- linearisation
    def _weights(self) -> tuple[float, float, float, float]:
        st = self.settings
        return st.w_mass, st.w_velocity, st.w_acceleration, st.w_terminal_velocity

    @property
    def n_rows(self) -> int:
        """Return the rows of the condensed QP: joints, velocities, accelerations, torques, energy."""
        return self.row_slices["energy"].stop

    @property
    def row_slices(self) -> dict[str, slice]:
        """Return each row group's rows of the condensed QP (`n_rows`, in this order): joints (rad), velocity
        (rad/s), acceleration (rad/s²), torque (N m, when on), energy (J, when there are points)."""
        N, nv = self.N, self.nv
        sizes = {"joints": N * nv, "velocity": N * nv, "acceleration": N * nv,
                 "torque": N * nv if self.settings.torque_limits else 0,
                 "energy": len(self.points) * (N - 1) if self.points and N > 1 else 0}
        out, start = {}, 0
        for name, size in sizes.items():
            out[name], start = slice(start, start + size), start + size
        return out

    def _condense(self, outs: list, TB: ca.MX, P: ca.MX, lo: ca.MX, hi: ca.MX, rho: ca.MX) -> list:
        """Return [H, g, A, lb, ub, θ (nv×(N+1)), S ((N+1)nv×N), cost, gap] of the mapped knot outputs (MX).

        Few matrix-level operations on stacked blocks (the C is small; the flops are the condensing's own).
        """
        N, nv, dt = self.N, self.nv, self.dt
        F, F_th, F_z, m, gm, en, en_th, en_z, tau, tau_th = outs
        theta_m, v_m = P[:nv], P[nv:2 * nv]
        # structural zeros (ca.MX(n, m), not MX.zeros): S stays block lower-triangular (state k depends on z_0..z_{k-1})
        # and every product below skips the zeros: same values, about a sixth less time per SQP step (measured)
        S, s, gaps = [ca.MX(nv, N)], [theta_m - TB[:, 0]], F[:, :N] - TB[:, 1:]
        for k in range(N):
            Ak = F_th[:, k * nv:(k + 1) * nv]
            unit = ca.MX(1, N)
            unit[k] = 1
            S.append(Ak @ S[k] + F_z[:, k] @ unit)
            s.append(Ak @ s[k] + gaps[:, k])
        Sall, sall = ca.vertcat(*S), ca.vertcat(*s)
        Sf, sf = Sall[nv:, :], sall[nv:]
        th = ca.vec(TB) + sall  # θ_k at δz = 0, stacked
        thf = th[nv:]
        VG = (Sf - Sall[:-nv, :]) / dt
        Vc = (thf - th[:-nv]) / dt
        AG = (VG - ca.vertcat(ca.MX(nv, N), VG[:-nv, :])) / dt
        Ac = (Vc - ca.vertcat(v_m, Vc[:-nv])) / dt
        w_m, w_v, w_a, w_vN = self._weights()
        # ½ δzᵀ H δz + gᵀ δz of the least-squares terms = ½ ‖Z δz + r‖² (+ ½ ρ ‖S δz‖², the proximal term)
        a_v, a_a, a_N = np.sqrt(2 * w_v), np.sqrt(2 * w_a), np.sqrt(2 * w_vN)
        Z = ca.vertcat(a_v * VG, a_a * AG, a_N * VG[-nv:, :], ca.sqrt(rho) * Sf)
        r = ca.vertcat(a_v * Vc, a_a * Ac, a_N * Vc[-nv:])
        H = Z.T @ Z + 1e-9 * ca.MX.eye(N)
        gmf = ca.vec(gm[:, 1:])
        g = w_m * (Sf.T @ gmf) + Z[:r.numel(), :].T @ r
        cost = w_m * (ca.sum2(m[:, 1:]) + ca.dot(gmf, sf)) + 0.5 * ca.sumsqr(r)
        v_max, a_max = ca.DM(self.robot.v_max), self.settings.a_max
        rows = [(Sf, ca.repmat(lo, N, 1) - thf, ca.repmat(hi, N, 1) - thf),
                (VG, ca.repmat(-v_max, N, 1) - Vc, ca.repmat(v_max, N, 1) - Vc),
                (AG, -a_max - Ac, a_max - Ac)]
        if self.settings.torque_limits:
            # g(θ̄_k) + ∂g/∂θ (s_k + S_k δz) within ±τ_max at k ≥ 1
            tmax = ca.DM(self.robot.tau_max)
            G = ca.diagcat(*[tau_th[:, k * nv:(k + 1) * nv] for k in range(1, N + 1)])
            tc = ca.vec(tau[:, 1:]) + G @ sf
            rows.append((G @ Sf, ca.repmat(-tmax, N, 1) - tc, ca.repmat(tmax, N, 1) - tc))
        npts = len(self.points)
        if npts and N > 1:
            E = ca.diagcat(*[en_th[:, k * nv:(k + 1) * nv] for k in range(1, N)])
            Ez = ca.horzcat(ca.MX.zeros((N - 1) * npts, 1), ca.diagcat(*[en_z[:, k] for k in range(1, N)]))
            ec = ca.vec(en[:, 1:N]) + E @ sf[:(N - 1) * nv]
            rows.append((E @ Sf[:(N - 1) * nv, :] + Ez, -np.inf * ca.DM.ones(ec.shape), -ec))
        A = ca.vertcat(*[r_[0] for r_ in rows])
        return [H, g, A, ca.vertcat(*[r_[1] for r_ in rows]), ca.vertcat(*[r_[2] for r_ in rows]),
                ca.reshape(th, nv, N + 1), Sall, cost, ca.mmax(ca.fabs(gaps))]

    @cached_property
    def linearisation_mx(self) -> ca.Function:
        """Return the linearisation of the horizon (θ̄ nv×(N+1), z̄ (N), params, n̄, joint box lo/hi, ρ) → the dense QP.

        Outputs: H, g, A, lb, ub (½ δzᵀ H δz + gᵀ δz, lb ≤ A δz ≤ ub), θ (nv×(N+1), the states at δz = 0 with
        the gaps carried forward), S ((N+1)nv × N: ∂θ/∂δz), the model cost and the largest gap |F_k − θ̄_{k+1}|.
        """
        N, nv = self.N, self.nv
        # matrix-level MX for the condensing, evaluated in the MX VM (its operations are few and large: measured
        # as fast as compiled); the knots are one compiled SX function, shared by every horizon and weight
        TBm, Zm = ca.MX.sym("theta_bar", nv, N + 1), ca.MX.sym("z_bar", N)
        Pm, nbm = ca.MX.sym("params", self.problem.n_params), ca.MX.sym("nbar", nv)
        lom, him, rhom = ca.MX.sym("lo", nv), ca.MX.sym("hi", nv), ca.MX.sym("rho")
        PK = ca.reshape(Pm[2 * nv:], self.problem.n_knot_params, N + 1)
        outs = self.knot.map(N + 1)(TBm, ca.horzcat(Zm.T, 0), PK, ca.repmat(nbm, 1, N + 1))
        res = self._condense(outs, TBm, Pm, lom, him, rhom)
        return ca.Function(f"{self.robot.name}_nullspace_lin_{N}", [TBm, Zm, Pm, nbm, lom, him, rhom], res,
                           ["theta_bar", "z_bar", "params", "nbar", "lo", "hi", "rho"],
                           ["H", "g", "A", "lb", "ub", "theta", "S", "cost", "gap"])

    @cached_property
    def knot(self) -> ca.Function:
        """Return `knot_sx` compiled to C (the CasADi VM without a compiler)."""
        return maybe_compile(self.knot_sx)

    @property
    def linearisation(self) -> ca.Function:
        """Return the linearisation (`linearisation_mx`)."""
        return self.linearisation_mx

    def linearise(self, theta_bar: np.ndarray, z_bar: np.ndarray, params: np.ndarray, nbar: np.ndarray,
                  rho: float) -> Linearisation:
        """Return the dense QP in δz of the OCP linearised along θ̄ ((N+1)×nv, θ̄₀ the measured θ) and z̄ (N).

        ρ (kg/rad²) is the Gauss–Newton proximal weight replacing m_u's curvature: ½ ρ Σ_{k≥1} ‖δθ_k‖².
        """
        lo, hi = self.joint_box(params[:self.nv])
        H, g, A, lb, ub, th, S, cost, gap = (np.array(o) for o in self.linearisation(
            theta_bar.T, z_bar, params, nbar, lo, hi, rho))
        N, nv = self.N, self.nv
        return Linearisation(H, g.ravel(), A, lb.ravel(), ub.ravel(), th.T, S.reshape(N + 1, nv, N), cost.item(),
                             gap.item())

    # ---------------------------------------------------------------- the reference NLP
    def nlp(self) -> dict:
        """Return the same OCP by single shooting in z (N): {x, p, f, g, lbg/ubg as functions of θ₀}, for IPOPT.

        p = (params, n̄). The constraint bounds depend on the measured θ₀ (joint box): `nlp_bounds(params)`.
        """
        N, nv, dt = self.N, self.nv, self.dt
        z = ca.MX.sym("z", N)
        P = ca.MX.sym("P", self.problem.n_params)
        nbar = ca.MX.sym("nbar", nv)
        PK = ca.reshape(P[2 * nv:], self.problem.n_knot_params, N + 1)
        knot = self.knot_sx
        theta, Vs, masses, energies, taus = [P[:nv]], [], [], [], []
        for k in range(N):
            o = knot(theta[k], z[k], PK[:, k], nbar)
            theta.append(o[0])
            Vs.append((o[0] - theta[k]) / dt)
            if 1 <= k:
                energies.append(o[5])
        for k in range(1, N + 1):
            o = knot(theta[k], 0, PK[:, k], nbar)
            masses.append(o[3])
            taus.append(o[8])
        w_m, w_v, w_a, w_vN = self._weights()
        accs = [(Vs[0] - P[nv:2 * nv]) / dt] + [(Vs[k] - Vs[k - 1]) / dt for k in range(1, N)]
        f = (w_m * sum(masses[1:], masses[0]) + w_v * sum(ca.sumsqr(v) for v in Vs)
             + w_a * sum(ca.sumsqr(a) for a in accs) + w_vN * ca.sumsqr(Vs[-1]))
        g = [ca.vertcat(*theta[1:]), ca.vertcat(*Vs), ca.vertcat(*accs) * dt]
        if self.settings.torque_limits:
            g.append(ca.vertcat(*taus))
        if energies and self.points:
            g.append(ca.vertcat(*energies))
        return {"x": z, "p": ca.vertcat(P, nbar), "f": f, "g": ca.vertcat(*g)}

    def nlp_bounds(self, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (lbg, ubg) of `nlp` for these parameters (rad, rad/s, rad/s per interval, N m, dimensionless)."""
        N = self.N
        lo, hi = self.joint_box(params[:self.nv])
        v_max, adt = self.robot.v_max, self.settings.a_max * self.dt
        lb = [np.tile(lo, N), np.tile(-v_max, N), np.full(N * self.nv, -adt)]
        ub = [np.tile(hi, N), np.tile(v_max, N), np.full(N * self.nv, adt)]
        if self.settings.torque_limits:
            lb.append(np.tile(-self.robot.tau_max, N))
            ub.append(np.tile(self.robot.tau_max, N))
        if self.points and N > 1:
            lb.append(np.full((N - 1) * len(self.points), -np.inf))
            ub.append(np.zeros((N - 1) * len(self.points)))
        return np.concatenate(lb), np.concatenate(ub)
