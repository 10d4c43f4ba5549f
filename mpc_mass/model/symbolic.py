"""The project's transcription of a `pinocchio.Model` into CasADi SX expressions.

The PyPI `pin` wheel has no `pinocchio.casadi`, so the kinematics and dynamics
are written here, once, in world-frame spatial algebra, and checked against
Pinocchio's numeric algorithms by the tests:

* forward kinematics: oMi = oMλ(i) · jointPlacement_i · motion_i(q);
* motion subspaces S_i = (v_O, ω) at the world origin, world axes;
* M(q) by CRBA on world-frame composite inertias (no Jᵀ I J sums);
* RNEA by the recursive Newton–Euler algorithm in world coordinates;
* M = Lᵀ D L by the branch-sparse factorisation of Featherstone (RBDA §6.5),
  used for M⁻¹, forward dynamics and Λ⁻¹, so that no generic symbolic inverse
  ever appears in an expression;
* the Khatib reflected mass by one tip-to-base articulated-body pass in joint
  frames (constant body inertias): 1/m_u = Σ_i u_i² / D_i, the same sum as
  zᵀ D⁻¹ z of the Lᵀ D L route, at about half its operations.

Configuration layout follows Pinocchio (nq): a continuous joint contributes
(cos θ, sin θ), taken as given (no normalisation, as in Pinocchio). Gradients
with respect to q are returned in the tangent space (nv): for a continuous
joint, the derivative with respect to θ.
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from mpc_mass.model.compile import maybe_compile
from mpc_mass.model.robots import Robot, check_frame
from mpc_mass.model.spatial import (
    cofactor,
    congruence,
    force_transform,
    joint_table,
    placement_rotation,
    rotation,
    se3,
)

DEFINITIONS = ("khatib", "projected")

# The Khatib value 1/(uᵀ Λ⁻¹ u) is finite for every u where Jᵀu ≠ 0; where the
# denominator vanishes (u along a singular direction) we return 1/MIN_DENOMINATOR.
MIN_DENOMINATOR = 1e-12  # 1/(kg): m_u is capped at 1e12 kg


class SymbolicRobot:
    """CasADi functions of a `Robot`'s kinematics and dynamics (SX; compiled C one switch away).

    Every method returns a `casadi.Function` with named inputs and outputs,
    built once per argument set and cached on the instance. With
    `compiled=True`, each function is generated as C, compiled with the system
    compiler and cached on disk by expression hash (`mpc_mass.model.compile`); when
    no compiler is available the CasADi virtual machine is used instead.
    """

    def __init__(self, robot: Robot, *, compiled: bool = False):
        self.robot = robot
        self.model = robot.model
        self.compiled = compiled
        self._joints = joint_table(self.model)
        self._functions: dict[tuple, ca.Function] = {}
        self.q = ca.SX.sym("q", self.model.nq)
        self.v = ca.SX.sym("v", self.model.nv)
        self.a = ca.SX.sym("a", self.model.nv)
        self.tau = ca.SX.sym("tau", self.model.nv)
        self.u = ca.SX.sym("u", 3)

    # ------------------------------------------------------------------ expressions
    @cached_property
    def _kinematics(self) -> tuple[list, list, list]:
        """World placements (R_i, p_i) of every joint frame and motion subspaces S_i = (v_O, ω)."""
        q = self.q
        Rs, ps, Ss = [ca.SX.eye(3)], [ca.SX.zeros(3)], [None]
        for jid in range(1, self.model.njoints):
            jt = self._joints[jid]
            Rj, pj = se3(self.model.jointPlacements[jid])
            R = Rs[jt.parent] @ Rj
            p = ps[jt.parent] + Rs[jt.parent] @ pj
            if jt.kind == "revolute":
                R = R @ rotation(jt.axis, ca.cos(q[jt.idx_q]), ca.sin(q[jt.idx_q]), jt.aligned)
            elif jt.kind == "continuous":
                R = R @ rotation(jt.axis, q[jt.idx_q], q[jt.idx_q + 1], jt.aligned)
            w = R @ ca.DM(jt.axis)  # joint axis in world axes (invariant under its own motion)
            if jt.kind == "prismatic":
                p = p + w * q[jt.idx_q]
                S = (w, ca.SX.zeros(3))
            else:
                S = (ca.cross(p, w), w)
            Rs.append(R)
            ps.append(p)
            Ss.append(S)
        return Rs, ps, Ss

    def _support(self, jid: int) -> list[int]:
        """Joint ids from `jid` up to the root (`jid` first)."""
        out = []
        while jid > 0:
            out.append(jid)
            jid = self.model.parents[jid]
        return out

    def _body_inertias(self) -> list[tuple]:
        """World-frame spatial inertia of each joint's body: (m, h = m c, I_O about the origin)."""
        Rs, ps, _ = self._kinematics
        out = [None]
        for jid in range(1, self.model.njoints):
            Y = self.model.inertias[jid]
            m = float(Y.mass)
            c = ps[jid] + Rs[jid] @ ca.DM(np.array(Y.lever))
            Ibar = Rs[jid] @ ca.DM(np.array(Y.inertia)) @ Rs[jid].T
            I_O = Ibar + m * (ca.dot(c, c) * ca.SX.eye(3) - c @ c.T)
            out.append((m, m * c, I_O))
        return out

    @staticmethod
    def _inertia_times(Y: tuple, V: tuple) -> tuple:
        """Spatial momentum (p, L_O) of inertia Y = (m, h, I_O) moving with V = (v_O, ω)."""
        m, h, I_O = Y
        v, w = V
        return m * v + ca.cross(w, h), ca.cross(h, v) + I_O @ w

    def frame_placement_expr(self, frame: str | None = None, offset=None) -> tuple[ca.SX, ca.SX]:
        """World rotation (3×3) and position (3, m) of a frame, or of a point at `offset` in it."""
        return self.frame_id_placement_expr(self.robot.frame_id(frame), offset)

    def frame_id_placement_expr(self, frame_id: int, offset=None) -> tuple[ca.SX, ca.SX]:
        """World rotation (3×3) and position (3, m) of the frame of Pinocchio id `frame_id` (or a point in it)."""
        fr = self.model.frames[frame_id]
        Rs, ps, _ = self._kinematics
        Rf, pf = se3(fr.placement)
        R = Rs[fr.parentJoint] @ Rf
        p = ps[fr.parentJoint] + Rs[fr.parentJoint] @ pf
        if offset is not None:
            p = p + R @ (offset if isinstance(offset, ca.SX) else ca.DM(np.asarray(offset, dtype=float)))
        return R, p

    def frame_jacobian_expr(self, frame: str | None = None, offset=None) -> ca.SX:
        """6×nv Jacobian, LOCAL_WORLD_ALIGNED, rows [linear; angular], of a frame (or attached point)."""
        return self.frame_id_jacobian_expr(self.robot.frame_id(frame), offset)

    def frame_id_jacobian_expr(self, frame_id: int, offset=None) -> ca.SX:
        """6×nv Jacobian, LOCAL_WORLD_ALIGNED, of the frame of Pinocchio id `frame_id` (or a point in it)."""
        fr = self.model.frames[frame_id]
        _, p = self.frame_id_placement_expr(frame_id, offset)
        _, _, Ss = self._kinematics
        J = ca.SX.zeros(6, self.model.nv)
        for jid in self._support(fr.parentJoint):
            vO, w = Ss[jid]
            col = self._joints[jid].idx_v
            J[:3, col] = vO + ca.cross(w, p)  # velocity of the point p
            J[3:, col] = w
        return J

    def mass_matrix_expr(self) -> ca.SX:
        """Return M(q) (nv×nv, kg m²) as an SX expression of `q` (CRBA, armature on the diagonal)."""
        return self._mass_matrix_expr

    @cached_property
    def _mass_matrix_expr(self) -> ca.SX:
        """M(q) by CRBA on world-frame composite inertias, armature on the diagonal."""
        model, nv = self.model, self.model.nv
        _, _, Ss = self._kinematics
        Ic = self._body_inertias()
        for jid in range(model.njoints - 1, 0, -1):  # composite inertias, leaves first
            par = model.parents[jid]
            if par > 0:
                Ic[par] = tuple(a + b for a, b in zip(Ic[par], Ic[jid]))
        M = ca.SX.zeros(nv, nv)
        for jid in range(1, model.njoints):
            i = self._joints[jid].idx_v
            p, L = self._inertia_times(Ic[jid], Ss[jid])
            for kid in self._support(jid):
                k = self._joints[kid].idx_v
                vO, w = Ss[kid]
                M[k, i] = ca.dot(vO, p) + ca.dot(w, L)
                M[i, k] = M[k, i]
        for i in range(nv):
            M[i, i] += float(model.armature[i])
        return M

    @cached_property
    def _dof_parent(self) -> list[int]:
        """Parent DoF of each DoF (-1 at a root): the sparsity of the Lᵀ D L factors."""
        par = [-1] * self.model.nv
        for jid in range(1, self.model.njoints):
            pj = self.model.parents[jid]
            par[self._joints[jid].idx_v] = self._joints[pj].idx_v if pj > 0 else -1
        return par

    @cached_property
    def _ltdl(self) -> tuple[ca.SX, list[ca.SX]]:
        """Branch-sparse factorisation M = Lᵀ D L (Featherstone RBDA Table 6.3): (L strict part, D)."""
        H = ca.SX(self._mass_matrix_expr)
        lam = self._dof_parent
        for k in range(self.model.nv - 1, -1, -1):
            i = lam[k]
            while i >= 0:
                a = H[k, i] / H[k, k]
                j = i
                while j >= 0:
                    H[i, j] = H[i, j] - a * H[k, j]
                    j = lam[j]
                H[k, i] = a
                i = lam[i]
        D = [H[k, k] for k in range(self.model.nv)]
        return H, D

    def _solve_Lt(self, B: ca.SX) -> ca.SX:
        """Z with Lᵀ Z = B (columns of B at once)."""
        L, _ = self._ltdl
        lam = self._dof_parent
        Z = [B[i, :] for i in range(B.shape[0])]
        for i in range(self.model.nv - 1, -1, -1):
            j = lam[i]
            while j >= 0:
                Z[j] = Z[j] - L[i, j] * Z[i]
                j = lam[j]
        return ca.vertcat(*Z)

    def _solve_L(self, B: ca.SX) -> ca.SX:
        """X with L X = B."""
        L, _ = self._ltdl
        lam = self._dof_parent
        X = [B[i, :] for i in range(B.shape[0])]
        for i in range(self.model.nv):
            j = lam[i]
            while j >= 0:
                X[i] = X[i] - L[i, j] * X[j]
                j = lam[j]
        return ca.vertcat(*X)

    def solve_mass_expr(self, B: ca.SX) -> ca.SX:
        """M(q)⁻¹ B through the Lᵀ D L factors (no symbolic inverse)."""
        _, D = self._ltdl
        Z = self._solve_Lt(B)
        Z = ca.vertcat(*[Z[i, :] / D[i] for i in range(self.model.nv)])
        return self._solve_L(Z)

    def rnea_expr(self, q_ddot: ca.SX, v: ca.SX, gravity: bool = True) -> ca.SX:
        """Joint torques τ = M a + C v + g (N m) by world-frame recursive Newton–Euler."""
        model = self.model
        _, _, Ss = self._kinematics
        Y = self._body_inertias()
        g = np.array(model.gravity.linear) if gravity else np.zeros(3)
        zero = ca.SX.zeros(3)
        Vs, As, Fs = [(zero, zero)], [(ca.SX(-g), zero)], [None]
        for jid in range(1, model.njoints):
            jt = self._joints[jid]
            par = jt.parent
            Sv, Sw = Ss[jid]
            qd, qdd = v[jt.idx_v], q_ddot[jt.idx_v]
            V = (Vs[par][0] + Sv * qd, Vs[par][1] + Sw * qd)
            # Ṡ_i = V_i × S_i (spatial motion cross product, (v, ω) ordering)
            Sdot = (ca.cross(V[1], Sv) + ca.cross(V[0], Sw), ca.cross(V[1], Sw))
            A = (As[par][0] + Sv * qdd + Sdot[0] * qd, As[par][1] + Sw * qdd + Sdot[1] * qd)
            pI, LI = self._inertia_times(Y[jid], V)
            pA, LA = self._inertia_times(Y[jid], A)
            # f = I A + V ×* (I V), with (v, ω) ×* (f, n) = (ω × f, ω × n + v × f)
            F = (pA + ca.cross(V[1], pI), LA + ca.cross(V[1], LI) + ca.cross(V[0], pI))
            Vs.append(V)
            As.append(A)
            Fs.append(F)
        tau = ca.SX.zeros(model.nv)
        for jid in range(model.njoints - 1, 0, -1):
            jt = self._joints[jid]
            Sv, Sw = Ss[jid]
            tau[jt.idx_v] = (
                ca.dot(Sv, Fs[jid][0]) + ca.dot(Sw, Fs[jid][1]) + float(model.armature[jt.idx_v]) * q_ddot[jt.idx_v]
            )
            if jt.parent > 0:
                Fs[jt.parent] = (Fs[jt.parent][0] + Fs[jid][0], Fs[jt.parent][1] + Fs[jid][1])
        return tau

    def inverse_apparent_mass_expr(self, frame: str | None = None, offset=None) -> ca.SX:
        """Λ⁻¹ = J_v M⁻¹ J_vᵀ (3×3, 1/kg) at a frame or an attached point, via the Lᵀ D L factors."""
        Jv = self.frame_jacobian_expr(frame, offset)[:3, :]
        _, D = self._ltdl
        Y = self._solve_Lt(Jv.T)  # nv×3
        Dinv = ca.diag(ca.vertcat(*[1 / d for d in D]))
        return Y.T @ Dinv @ Y

    @cached_property
    def _local_motions(self) -> list:
        """Per joint, the force transforms (joint motion X(q), constant placement) from its frame to its parent's."""
        q, out = self.q, [None]
        for jid in range(1, self.model.njoints):
            jt = self._joints[jid]
            Rq, pq = ca.SX.eye(3), ca.SX.zeros(3)
            if jt.kind == "revolute":
                Rq = rotation(jt.axis, ca.cos(q[jt.idx_q]), ca.sin(q[jt.idx_q]), jt.aligned)
            elif jt.kind == "continuous":
                Rq = rotation(jt.axis, q[jt.idx_q], q[jt.idx_q + 1], jt.aligned)
            else:
                pq = ca.SX(ca.DM(jt.axis)) * q[jt.idx_q]
            pl = self.model.jointPlacements[jid]
            Rj, pj = placement_rotation(np.array(pl.rotation)), ca.DM(np.array(pl.translation))
            out.append((force_transform(Rq, pq), force_transform(ca.SX(Rj), ca.SX(pj))))
        return out

    def inverse_reflected_mass_expr(self, u: ca.SX, frame: str | None = None, offset=None) -> ca.SX:
        """uᵀ Λ⁻¹ u (1/kg) at a frame or attached point, by one tip-to-base articulated-body pass.

        A unit force along u at the point, with the arm at rest and no gravity, gives joint
        accelerations M⁻¹ Jᵀu; ABA's tip-to-base pass computes the articulated inertias I^A_i
        (D_i = S_iᵀ I^A_i S_i + armature) and the propagated force b_i (u_i = S_iᵀ b_i), and
        Jᵀu · M⁻¹ Jᵀu = Σ_i u_i² / D_i (ABA's pivots are those of M = Lᵀ D L, tip first).
        Everything is in joint frames, where the body inertias are constants.
        """
        model = self.model
        fr = model.frames[self.robot.frame_id(frame)]
        loc = self._local_motions
        ul = u  # u in the point's joint frame: rotate it down the support, base first
        for jid in reversed(self._support(fr.parentJoint)):
            Xq, Xc = loc[jid]
            ul = Xq[:3, :3].T @ (Xc[:3, :3].T @ ul)
        Rf, pf = se3(fr.placement)
        if offset is not None:
            pf = pf + Rf @ (offset if isinstance(offset, ca.SX) else ca.DM(np.asarray(offset, dtype=float)))
        force = [None] * model.njoints
        force[fr.parentJoint] = ca.vertcat(ul, ca.cross(pf, ul))
        IA = [None] + [ca.SX(ca.DM(np.array(model.inertias[j].matrix()))) for j in range(1, model.njoints)]
        total = 0
        for jid in range(model.njoints - 1, 0, -1):
            jt, I = self._joints[jid], IA[jid]
            S = np.zeros(6)
            if jt.kind == "prismatic":
                S[:3] = jt.axis
            else:
                S[3:] = jt.axis
            k = None if jt.aligned is None else jt.aligned + (0 if jt.kind == "prismatic" else 3)
            U = I[:, k] if k is not None else I @ ca.DM(S)
            arm = float(model.armature[jt.idx_v])
            D_inv = 1 / ((U[k] if k is not None else ca.dot(ca.DM(S), U)) + arm)
            W = U * D_inv
            Ia = ca.SX.zeros(6, 6)
            for a in range(6):
                for c in range(a, 6):
                    # without armature, row and column k are exactly 0 (Ia S = 0); with it, Ia S = U arm / D
                    if k is None or arm != 0 or k not in (a, c):
                        Ia[a, c] = Ia[c, a] = I[a, c] - W[a] * U[c]
            f = force[jid]
            if f is not None:
                u_i = f[k] if k is not None else ca.dot(ca.DM(S), f)
                total = total + u_i * u_i * D_inv
                f = f - W * u_i
            if jt.parent == 0:
                continue
            Xq, Xc = loc[jid]
            IA[jt.parent] = IA[jt.parent] + congruence(Xc, congruence(Xq, Ia))
            if f is not None:
                fp = Xc @ (Xq @ f)
                force[jt.parent] = fp if force[jt.parent] is None else force[jt.parent] + fp
        return total

    def reflected_mass_expr(self, u: ca.SX, frame: str | None = None, definition: str = "khatib", offset=None) -> ca.SX:
        """Reflected mass m_u (kg) along the world unit vector u, `khatib` or `projected` definition."""
        if definition not in DEFINITIONS:
            raise ValueError(f"unknown reflected-mass definition {definition!r}; choose one of {DEFINITIONS}")
        if definition == "khatib":
            return 1 / ca.fmax(self.inverse_reflected_mass_expr(u, frame, offset), MIN_DENOMINATOR)
        A = self.inverse_apparent_mass_expr(frame, offset)
        adj = ca.vertcat(*[ca.horzcat(*[cofactor(A, j, i) for j in range(3)]) for i in range(3)])
        det = A[0, 0] * adj[0, 0] + A[0, 1] * adj[1, 0] + A[0, 2] * adj[2, 0]
        projected = ca.dot(u, adj @ u) / ca.fmax(det, MIN_DENOMINATOR**3)
        # where Λ⁻¹ is rank deficient the projected value is unbounded; never report it below the Khatib cap
        return ca.fmax(projected, 1 / ca.fmax(ca.dot(u, A @ u), MIN_DENOMINATOR))

    @cached_property
    def _tangent_map(self) -> ca.SX:
        """dq/dv (nq×nv): identity, with (−sin θ, cos θ) for continuous joints."""
        T = ca.SX.zeros(self.model.nq, self.model.nv)
        for jt in self._joints[1:]:
            if jt.kind == "continuous":
                T[jt.idx_q, jt.idx_v] = -self.q[jt.idx_q + 1]
                T[jt.idx_q + 1, jt.idx_v] = self.q[jt.idx_q]
            else:
                T[jt.idx_q, jt.idx_v] = 1
        return T

    def q_of_angles(self, theta: ca.SX) -> ca.SX:
        """Configuration (nq) of per-DoF coordinates θ (nv): (cos θ, sin θ) for continuous joints."""
        parts = []
        for jt in self._joints[1:]:
            th = theta[jt.idx_v]
            parts += [ca.cos(th), ca.sin(th)] if jt.kind == "continuous" else [th]
        return ca.vertcat(*parts)

    def rate_at_rest_expr(self, expr: ca.SX) -> ca.SX:
        """Return d/dt of an expression of (q, v) at zero joint acceleration: ∂expr/∂q · q̇, q̇ = T(q) v."""
        return ca.jtimes(expr, self.q, self._tangent_map @ self.v)

    def tangent_gradient_expr(self, expr: ca.SX) -> ca.SX:
        """Gradient (nv) of a scalar expression with respect to q, in the tangent space."""
        return (ca.jacobian(expr, self.q) @ self._tangent_map).T

    # ------------------------------------------------------------------ functions
    def _function(self, key: tuple, build) -> ca.Function:
        if key not in self._functions:
            f = build()
            self._functions[key] = maybe_compile(f) if self.compiled else f
        return self._functions[key]

    def _name(self, base: str, frame: str | None) -> str:
        fr = check_frame(self.model, frame or self.robot.ee_frame)
        return f"{self.robot.name}_{base}_{fr}".replace("-", "_")

    def frame_placement(self, frame: str | None = None) -> ca.Function:
        """Function q → (R 3×3, p 3×1 m): world placement of `frame` (default: end-effector)."""

        def build():
            R, p = self.frame_placement_expr(frame)
            return ca.Function(self._name("placement", frame), [self.q], [R, p], ["q"], ["R", "p"])

        return self._function(("placement", frame), build)

    def frame_jacobian(self, frame: str | None = None) -> ca.Function:
        """Function q → J (6×nv), LOCAL_WORLD_ALIGNED, rows [linear m/s; angular rad/s]."""

        def build():
            J = self.frame_jacobian_expr(frame)
            return ca.Function(self._name("jacobian", frame), [self.q], [J], ["q"], ["J"])

        return self._function(("jacobian", frame), build)

    def mass_matrix(self) -> ca.Function:
        """Function q → M(q) (nv×nv, kg m²), joint-space inertia by CRBA."""
        return self._function(
            ("M",), lambda: ca.Function(f"{self.robot.name}_M", [self.q], [self._mass_matrix_expr], ["q"], ["M"])
        )

    def mass_matrix_inverse(self) -> ca.Function:
        """Function q → M(q)⁻¹ (nv×nv) through the Lᵀ D L factors."""
        return self._function(("Minv",), lambda: ca.Function(
            f"{self.robot.name}_Minv", [self.q], [self.solve_mass_expr(ca.SX.eye(self.model.nv))], ["q"], ["Minv"]))

    def rnea(self) -> ca.Function:
        """Function (q, v, a) → τ (N m): inverse dynamics with gravity."""
        return self._function(("rnea",), lambda: ca.Function(
            f"{self.robot.name}_rnea", [self.q, self.v, self.a], [self.rnea_expr(self.a, self.v)], ["q", "v", "a"],
            ["tau"]))

    def aba(self) -> ca.Function:
        """Function (q, v, τ) → a (rad/s²): forward dynamics, M⁻¹ (τ − h(q, v)) with the Lᵀ D L factors."""

        def build():
            h = self.rnea_expr(ca.SX.zeros(self.model.nv), self.v)
            acc = self.solve_mass_expr(self.tau - h)
            return ca.Function(f"{self.robot.name}_aba", [self.q, self.v, self.tau], [acc], ["q", "v", "tau"], ["a"])

        return self._function(("aba",), build)

    def reflected_mass(self, frame: str | None = None, definition: str = "khatib", offset=None) -> ca.Function:
        """Function (q, u) → m_u (kg) at `frame` (default end-effector; or a point at `offset` m in it) along unit u."""
        key = None if offset is None else tuple(float(x) for x in offset)

        def build():
            m = self.reflected_mass_expr(self.u, frame, definition, offset)
            return ca.Function(self._name(f"mu_{definition}", frame), [self.q, self.u], [m], ["q", "u"], ["m_u"])

        return self._function(("mu", frame, definition, key), build)

    def reflected_mass_gradient(self, frame: str | None = None, definition: str = "khatib", offset=None) -> ca.Function:
        """Function (q, u) → (m_u kg, ∇_q m_u kg/rad in the tangent space, nv) by CasADi AD."""
        key = None if offset is None else tuple(float(x) for x in offset)

        def build():
            m = self.reflected_mass_expr(self.u, frame, definition, offset)
            g = self.tangent_gradient_expr(m)
            return ca.Function(
                self._name(f"mu_grad_{definition}", frame), [self.q, self.u], [m, g], ["q", "u"], ["m_u", "grad"]
            )

        return self._function(("mu_grad", frame, definition, key), build)

    def reflected_mass_gradient_at_point(self, frame: str, definition: str = "khatib") -> ca.Function:
        """Function (q, u, offset) → (m_u kg, ∇_q m_u kg/rad) at the point `offset` (m, `frame` axes) of a link."""

        def build():
            offset = ca.SX.sym("offset", 3)
            m = self.reflected_mass_expr(self.u, frame, definition, offset)
            return ca.Function(
                self._name(f"mu_grad_point_{definition}", frame),
                [self.q, self.u, offset],
                [m, self.tangent_gradient_expr(m)],
                ["q", "u", "offset"],
                ["m_u", "grad"],
            )

        return self._function(("mu_grad_point", frame, definition), build)
