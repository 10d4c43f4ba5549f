"""The receding-horizon OCP: minimise the human-facing reflected mass while holding the task pose.

Stated once (`ReflectedMassOCP`), transcribed by multiple shooting with the
variables stage-wise, w = (x₀, a₀, x₁, a₁, …, x_N), x_k = (q_k, v_k), and the
constraints per stage: the dynamics first, then that stage's path constraints
(the layout fatrop's structure detection needs; IPOPT and sqpmethod take the
same NLP). Solvers are chosen separately (`mpc_mass.ocp_solvers`).

Dynamics: the exact discretisation of the double integrator,
q⁺ = q + v dt + ½ a dt², v⁺ = v + a dt (per-DoF coordinates θ; continuous joints
go through (cos θ, sin θ) inside the kinematics).

Cost: Σ_{k=1..N} w_m m_u(q_k, u_k) + w_v ‖v_k‖² + Σ_{k<N} w_a ‖a_k‖² + w_vN ‖v_N‖²
(+ a penalised pose slack when asked). With w_m = 0 the optimum keeps the
current posture at rest.

Constraints: the task pose at every knot k ≥ 1 (a band: |p − p_T|∞ ≤ position_tol,
|vee(R_Tᵀ R − Rᵀ R_T)/2|∞ ≤ orientation_tol; or equality; or the band with a
penalised slack), joint position / velocity / acceleration bounds, torque
limits through the symbolic RNEA at k < N, and ISO/TS 15066 at every knot
k ≥ 1 and every energy point j (the end-effector and the elbow by default):
½ m_u (u_jᵀ J_j v)² ≤ E_j, written dimensionless as
(u_jᵀ J_j v)² / (2 E_j uⱼᵀ Λ_j⁻¹ u_j) − 1 ≤ 0 for the Khatib definition (Λ⁻¹ from the
Lᵀ D L factors, no inverse; the point velocity J_j v from the frame Jacobian).

Parameters (changing every tick, no rebuild): measured q, v; task pose; the
direction u_k of the human from the mass point at every knot; per energy point
its directions u_jk and its limit E_j.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np
import pinocchio as pin

from mpc_mass.compile import maybe_compile
from mpc_mass.robots import Robot
from mpc_mass.symbolic import MIN_DENOMINATOR, SymbolicRobot


@dataclass(frozen=True)
class OCPSettings:
    """The OCP's horizon, weights and constraint options (SI units)."""

    horizon: int = 20  # N, intervals
    dt: float = 0.01  # s, interval length
    w_mass: float = 1.0  # 1/kg, weight on Σ m_u
    w_velocity: float = 0.02  # s²/rad², on Σ ‖v_k‖²
    w_acceleration: float = 1e-4  # s⁴/rad², on Σ ‖a_k‖²
    w_terminal_velocity: float = 0.2  # s²/rad², on ‖v_N‖²
    pose: Literal["band", "equality", "slack"] = "band"
    position_tol: float = 5e-4  # m
    orientation_tol: float = 5e-3  # rad
    slack_weight: float = 1e5  # per m (or rad) of pose slack, squared
    a_max: float = 20.0  # rad/s², joint acceleration bound
    joint_margin_deg: float = 5.0  # the plan keeps this far inside the joint position limits (deg)
    torque_limits: bool = True
    energy_limits: bool = True
    energy_points: tuple[str, ...] = ("ee", "elbow")  # "ee", "elbow" (auto-detected) or frame names
    definition: Literal["khatib", "projected"] = "khatib"

    def __post_init__(self):
        if self.horizon < 1 or not self.dt > 0:
            raise ValueError(f"horizon must be >= 1 and dt > 0, got {self.horizon}, {self.dt}")
        for name in ("w_mass", "w_velocity", "w_acceleration", "w_terminal_velocity", "slack_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not (self.position_tol >= 0 and self.orientation_tol >= 0 and self.a_max > 0):
            raise ValueError("position_tol, orientation_tol must be >= 0 and a_max > 0")


def elbow_frame(robot: Robot) -> str:
    """Return the joint frame whose origin moves most along the self-motion at home (the elbow)."""
    model, data = robot.model, robot.model.createData()
    q = robot.q_home
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    n = np.linalg.svd(J)[2][-1] if robot.nv > 6 else np.linalg.svd(J[:3])[2][-1]
    best, speed = robot.ee_frame, -1.0
    for jid in range(1, model.njoints):
        fid = model.getFrameId(model.names[jid])
        v = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3] @ n
        if np.linalg.norm(v) > speed + 1e-9:
            best, speed = model.names[jid], float(np.linalg.norm(v))
    return best


@dataclass(frozen=True)
class Layout:
    """Index bookkeeping of the stage-wise NLP."""

    nv: int
    N: int
    nslack: int  # per stage k < N

    @property
    def nx(self) -> int:
        return 2 * self.nv

    @property
    def nu(self) -> int:
        return self.nv + self.nslack

    @property
    def stage(self) -> int:
        return self.nx + self.nu

    @property
    def n_w(self) -> int:
        return self.N * self.stage + self.nx

    def x(self, k: int) -> slice:
        return slice(k * self.stage, k * self.stage + self.nx)

    def u(self, k: int) -> slice:
        return slice(k * self.stage + self.nx, (k + 1) * self.stage)


class ReflectedMassOCP:
    """The NLP of the module docstring, built once per robot and settings."""

    def __init__(self, robot: Robot, settings: OCPSettings = OCPSettings()):
        self.robot, self.settings = robot, settings
        self.sym = SymbolicRobot(robot)
        self.points = tuple(elbow_frame(robot) if p == "elbow" else robot.ee_frame if p == "ee" else p for p in settings.energy_points) if settings.energy_limits else ()
        for p in self.points:
            robot.frame_id(p)  # clear error on an unknown frame
        self.layout = Layout(robot.nv, settings.horizon, 6 if settings.pose == "slack" else 0)

    # ---------------------------------------------------------------- knot functions
    @cached_property
    def n_knot_params(self) -> int:
        """Per-knot parameters: u (3), U_pts (3·npts), E_pts (npts), p_T (3), R_T (9, column-major)."""
        return 3 + 4 * len(self.points) + 12

    @cached_property
    def knot(self) -> ca.Function:
        """(z = [θ; v; a] (3nv), p_knot) → (m_u kg, pose error (6: m, rad), τ (nv, N m), energy margins (npts)) at one knot."""
        sym, st, nv = self.sym, self.settings, self.robot.nv
        npts = len(self.points)
        z, pk = ca.SX.sym("z", 3 * nv), ca.SX.sym("p_knot", self.n_knot_params)
        theta, v, a = z[:nv], z[nv:2 * nv], z[2 * nv:]
        u, U = pk[:3], ca.reshape(pk[3:3 + 3 * npts], 3, npts)
        E = pk[3 + 3 * npts:3 + 4 * npts]
        p_T, R_T = pk[3 + 4 * npts:6 + 4 * npts], ca.reshape(pk[6 + 4 * npts:], 3, 3)
        m = sym.reflected_mass_expr(sym.u, None, st.definition)
        R, p = sym.frame_placement_expr()
        Ecur = R_T.T @ R
        pose_err = ca.vertcat(p - p_T, 0.5 * ca.vertcat(Ecur[2, 1] - Ecur[1, 2], Ecur[0, 2] - Ecur[2, 0], Ecur[1, 0] - Ecur[0, 1]))
        tau = sym.rnea_expr(sym.a, sym.v)
        margins = []
        for j, frame in enumerate(self.points):
            uj = U[:, j]
            vel = ca.dot(uj, sym.frame_jacobian_expr(frame)[:3, :] @ sym.v)
            # dimensionless: (½ m_u (uᵀ J v)²) / E_max − 1 ≤ 0, well scaled whatever E_max is
            if st.definition == "khatib":
                inv_m = ca.fmax(ca.dot(uj, sym.inverse_apparent_mass_expr(frame) @ uj), MIN_DENOMINATOR)
                margins.append(vel**2 / (2 * E[j] * inv_m) - 1)
            else:
                mj = ca.substitute(sym.reflected_mass_expr(sym.u, frame, "projected"), sym.u, uj)
                margins.append(0.5 * mj * vel**2 / E[j] - 1)
        outs = [ca.substitute(m, sym.u, u), pose_err, tau, ca.vertcat(*margins) if margins else ca.SX(0, 1)]
        outs = [ca.substitute(o, ca.vertcat(sym.q, sym.v, sym.a), ca.vertcat(sym.q_of_angles(theta), v, a)) for o in outs]
        return ca.Function(f"{self.robot.name}_ocp_knot", [z, pk], outs, ["z", "p_knot"], ["m_u", "pose", "tau", "energy"])

    def knot_function(self, compiled: bool) -> ca.Function:
        """Return the knot function: SX in the CasADi VM, or compiled C carrying its Jacobian (first derivatives).

        The compiled library holds the knot and a `jac_<name>` with the Jacobian blocks with respect to z
        (those with respect to the parameters are structural zeros: the NLP never differentiates them),
        which is all that first-order AD (gradients, constraint Jacobians) needs through `Function.map`.
        """
        knot = self.knot
        if not compiled:
            return knot
        z, pk = ca.SX.sym("z", knot.size1_in(0)), ca.SX.sym("p_knot", knot.size1_in(1))
        outs = knot(z, pk)
        dummies = [ca.SX.sym(f"out_{n}", *knot.size_out(i)) for i, n in enumerate(knot.name_out())]
        blocks, names = [], []
        for o, name in zip(outs, knot.name_out()):
            blocks += [ca.jacobian(o, z), ca.SX(o.numel(), pk.numel())]
            names += [f"jac_{name}_z", f"jac_{name}_p_knot"]
        jac = ca.Function(f"jac_{knot.name()}", [z, pk] + dummies, blocks,
                          ["z", "p_knot"] + [f"out_{n}" for n in knot.name_out()], names)
        return maybe_compile(knot, (jac,))

    # ---------------------------------------------------------------- the NLP
    @cached_property
    def n_params(self) -> int:
        N, nv = self.settings.horizon, self.robot.nv
        return 2 * nv + (N + 1) * self.n_knot_params

    def pack_params(self, q: np.ndarray, v: np.ndarray, target: pin.SE3, U_mass: np.ndarray, U_points: np.ndarray, E_points: np.ndarray) -> np.ndarray:
        """Return the parameter vector: θ, v (measured), then per knot k: u_k, U_pts,k, E, p_T, R_T.

        U_mass: (N+1)×3 unit directions at the mass point; U_points: npts×(N+1)×3; E_points: npts (J).
        """
        N, npts = self.settings.horizon, len(self.points)
        U_mass = np.asarray(U_mass, dtype=float).reshape(N + 1, 3)
        U_points = np.asarray(U_points, dtype=float).reshape(npts, N + 1, 3)
        E = np.asarray(E_points, dtype=float).reshape(npts)
        pose = np.r_[target.translation, target.rotation.reshape(-1, order="F")]
        knots = [np.r_[U_mass[k], U_points[:, k, :].T.reshape(-1, order="F"), E, pose] for k in range(N + 1)]
        return np.concatenate([self.robot.angles(q), np.asarray(v, dtype=float)] + knots)

    def build_nlp(self, compiled: bool = False) -> dict:
        """Return the NLP {x, p, f, g} (MX; knots through a mapped knot function) with lbg, ubg, equality flags."""
        st, L, nv = self.settings, self.layout, self.robot.nv
        N, dt, npts = st.horizon, st.dt, len(self.points)
        w, P = ca.MX.sym("w", L.n_w), ca.MX.sym("P", self.n_params)
        Z = ca.horzcat(*[ca.vertcat(w[L.x(k)], w[L.u(k)][:nv] if k < N else ca.MX.zeros(nv)) for k in range(N + 1)])
        PK = ca.reshape(P[2 * nv:], self.n_knot_params, N + 1)
        M, POSE, TAU, EN = self.knot_function(compiled).map(N + 1)(Z, PK)
        f, g, lbg, ubg, eq = 0, [], [], [], []
        tol = np.r_[np.full(3, st.position_tol), np.full(3, st.orientation_tol)]
        pose_bounds = (np.zeros(6), np.zeros(6)) if st.pose == "equality" else (-tol, tol)

        def add(expr, lo, hi, equality):
            g.append(expr)
            lbg.extend(lo)
            ubg.extend(hi)
            eq.extend([equality] * len(lo))

        for k in range(N + 1):
            xk = w[L.x(k)]
            th, vk = xk[:nv], xk[nv:]
            if k < N:  # the dynamics first (fatrop and hpipm read the stage structure from this order)
                ak = w[L.u(k)][:nv]
                add(w[L.x(k + 1)] - ca.vertcat(th + vk * dt + 0.5 * ak * dt**2, vk + ak * dt), [0.0] * L.nx, [0.0] * L.nx, True)
                f += st.w_acceleration * ca.sumsqr(ak)
            if k >= 1:
                f += st.w_mass * M[k] + st.w_velocity * ca.sumsqr(vk)
                pose = POSE[:, k]
                if st.pose == "slack" and k < N:
                    s = w[L.u(k)][nv:]
                    pose = pose - s
                    f += st.slack_weight * ca.sumsqr(s)
                add(pose, pose_bounds[0], pose_bounds[1], st.pose == "equality")
            if k < N and st.torque_limits:
                add(TAU[:, k], -self.robot.tau_max, self.robot.tau_max, False)
            if k >= 1 and npts:
                add(EN[:, k], [-np.inf] * npts, [0.0] * npts, False)
        f += st.w_terminal_velocity * ca.sumsqr(w[L.x(N)][nv:])
        return {"x": w, "p": P, "f": f, "g": ca.vertcat(*g), "lbg": np.array(lbg), "ubg": np.array(ubg), "equality": eq}

    def gauss_newton_hessian(self, q_regularization: float) -> ca.Function:
        """Return a constant PSD Hessian of the Lagrangian: the quadratic terms exactly, ρ_q I on every θ_k.

        The reflected mass's own curvature is indefinite and the constraints' curvature is dropped
        (Gauss–Newton): the step is a proximal gradient step on m_u, bounded by ρ_q (kg/rad²).
        """
        st, L, nv = self.settings, self.layout, self.robot.nv
        diag = np.zeros(L.n_w)
        for k in range(L.N + 1):
            x = L.x(k)
            diag[x.start:x.start + nv] = q_regularization if k >= 1 else 0.0
            diag[x.start + nv:x.stop] = 2 * st.w_velocity * (k >= 1) + (2 * st.w_terminal_velocity if k == L.N else 0.0)
            if k < L.N:
                u = L.u(k)
                diag[u.start:u.start + nv] = 2 * st.w_acceleration
                diag[u.start + nv:u.stop] = 2 * st.slack_weight
        diag = np.maximum(diag, 1e-9)
        x, p = ca.MX.sym("x", L.n_w), ca.MX.sym("p", self.n_params)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self._n_g)
        H = lam_f * ca.DM(ca.diag(diag))
        return ca.Function("gauss_newton_hess", [x, p, lam_f, lam_g], [H], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

    @cached_property
    def _n_g(self) -> int:
        st, nv, npts = self.settings, self.robot.nv, len(self.points)
        N = st.horizon
        return N * 2 * nv + N * 6 + (N * nv if st.torque_limits else 0) + N * npts

    def bounds(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (lbw, ubw): joint limits on every knot, x₀ fixed to the measured state."""
        L, robot, st = self.layout, self.robot, self.settings
        big = 1e20
        margin = np.radians(st.joint_margin_deg)
        q_lo = np.where(np.isfinite(robot.q_min), robot.q_min + margin, -big)
        q_hi = np.where(np.isfinite(robot.q_max), robot.q_max - margin, big)
        theta0 = robot.angles(q)
        # a state already inside the margin stays feasible, but the relaxed bound never passes the real
        # limit less a hair (relaxing all the way would let tracking overshoot ratchet the posture outward)
        hair = np.radians(0.5)
        q_lo = np.minimum(q_lo, np.maximum(theta0, np.where(np.isfinite(robot.q_min), robot.q_min + hair, -big)))
        q_hi = np.maximum(q_hi, np.minimum(theta0, np.where(np.isfinite(robot.q_max), robot.q_max - hair, big)))
        lbw, ubw = np.empty(L.n_w), np.empty(L.n_w)
        for k in range(L.N + 1):
            lbw[L.x(k)] = np.r_[q_lo, -robot.v_max]
            ubw[L.x(k)] = np.r_[q_hi, robot.v_max]
            if k < L.N:
                lbw[L.u(k)] = np.r_[np.full(robot.nv, -st.a_max), np.full(L.nslack, -np.inf)]
                ubw[L.u(k)] = np.r_[np.full(robot.nv, st.a_max), np.full(L.nslack, np.inf)]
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
        """Return the solution vector of a trajectory (θ, v: (N+1)×nv; a: N×nv); slacks zero."""
        L = self.layout
        w = np.zeros(L.n_w)
        for k in range(L.N + 1):
            w[L.x(k)] = np.r_[theta[k], v[k]]
            if k < L.N:
                w[L.u(k)][: self.robot.nv] = a[k]
        return w

    def time_shift(self, w: np.ndarray, shift_s: float) -> np.ndarray:
        """Return a solution moved `shift_s` seconds ahead along its own plan (any shift, not only whole stages)."""
        from mpc_mass.posture import Plan

        theta, v, a = self.trajectory(w)
        plan, dt, N = Plan(0.0, self.settings.dt, theta, v, a), self.settings.dt, self.layout.N
        states = [plan.at(shift_s + k * dt) for k in range(N + 1)]
        acc = np.array([a[min(N - 1, int((shift_s + k * dt) // dt))] if shift_s + k * dt < N * dt else np.zeros(self.robot.nv)
                        for k in range(N)])
        return self.pack_trajectory(np.array([s[0] for s in states]), np.array([s[1] for s in states]), acc)

    def trajectory(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return (θ (N+1)×nv, v (N+1)×nv, a N×nv) of a solution vector."""
        L, nv = self.layout, self.robot.nv
        X = np.array([w[L.x(k)] for k in range(L.N + 1)])
        A = np.array([w[L.u(k)][:nv] for k in range(L.N)])
        return X[:, :nv], X[:, nv:], A
