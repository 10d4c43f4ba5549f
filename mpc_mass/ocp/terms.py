"""The OCP's building blocks: weighted cost terms and constraint blocks, each stated at one knot.

A cost term gives its per-knot value (MX) and, when it is a sum of squares, its
residual r (value = ‖r‖²): the Gauss–Newton Hessian is then assembled from the
residuals' Jacobians (2 w JᵀJ), with no hand-written Hessian per term. A term
that is not a sum of squares (the reflected mass) names the variables whose
curvature the Gauss–Newton Hessian replaces by the proximal ρ_q I (`proximal`).

A constraint block gives its per-knot expression and bounds (so the constraint
count is derived); `JointBounds` bounds the variables themselves (not in g).

Terms and blocks that need the robot's kinematics or dynamics contribute one
output of the knot function (`output`, `knot_expr`), built once in SX from the
symbolic robot and compiled together; the transcription hands each knot its
column of that output in `Knot.out`.

Spans (the knots a term or block lives on, N intervals):
`controls` k < N, `states` k ≥ 1, `interior` 1 ≤ k < N, `terminal` k = N.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import casadi as ca
import numpy as np

from mpc_mass.model.symbolic import MIN_DENOMINATOR, SymbolicRobot

Span = Literal["controls", "states", "interior", "terminal"]


def knots_of(span: Span, N: int) -> range:
    """Return the knot indices k of a span over N intervals."""
    spans = {"controls": range(0, N), "states": range(1, N + 1), "interior": range(1, N), "terminal": range(N, N + 1)}
    if span not in spans:
        raise ValueError(f"unknown span {span!r}; choose one of {list(spans)}")
    return spans[span]


@dataclass(frozen=True)
class Knot:
    """The NLP's variables at knot k (MX): θ (rad), v (rad/s), a (rad/s², None at k = N), pose slack, x_{k+1}.

    `out` maps each knot-function output name to its value at this knot (e.g. "m_u" in kg).
    """

    k: int
    theta: ca.MX
    v: ca.MX
    a: ca.MX | None
    slack: ca.MX | None
    x_next: ca.MX | None
    out: dict
    theta_measured: ca.MX | None = None  # θ of the measured state (rad), a parameter


@dataclass(frozen=True)
class KnotSymbols:
    """The SX symbols a knot-function output is written in: the symbolic robot (q, v, a) and the knot's parameters.

    direction: unit direction of the human from the mass point (3); point_directions: 3×npts, one column per
    energy point; energy_max: ISO/TS 15066 limits (J, npts); human_inv_mass: 1/m_H of the body region each point
    faces (1/kg, npts; 0 for a clamped part, μ = m_R); human_closing: the person's closing speed toward each point
    (m/s, npts); p_T (m), R_T (3×3): the task pose.
    """

    sym: SymbolicRobot
    definition: str
    points: tuple[str, ...]
    direction: ca.SX
    point_directions: ca.SX
    energy_max: ca.SX
    human_inv_mass: ca.SX
    human_closing: ca.SX
    p_T: ca.SX
    R_T: ca.SX


# ------------------------------------------------------------------------------------------------ cost terms
@dataclass(frozen=True)
class CostTerm:
    """A cost term: its per-knot value on its span; a sum of squares when `residual` is given."""

    span: Span = "states"
    output: ClassVar[str | None] = None  # the knot-function output this term needs, if any

    def residual(self, knot: Knot) -> ca.MX | None:
        """Return the residual r with value ‖r‖², or None when the term is not a sum of squares."""
        return None

    def value(self, knot: Knot) -> ca.MX:
        """Return the term's unweighted value at this knot."""
        return ca.sumsqr(self.residual(knot))

    def proximal(self, knot: Knot) -> ca.MX | None:
        """Return the variables on which Gauss–Newton puts ρ_q I for this term's curvature (non-least-squares terms)."""
        return None

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        """Return this term's knot-function output (SX in the symbolic robot's q, v, a and the knot parameters)."""
        raise NotImplementedError


@dataclass(frozen=True)
class ReflectedMassCost(CostTerm):
    """m_u (kg) at the mass point (the end-effector) along the human's direction; indefinite, not least squares."""

    output: ClassVar[str] = "m_u"

    def value(self, knot: Knot) -> ca.MX:
        return knot.out["m_u"]

    def proximal(self, knot: Knot) -> ca.MX:
        return knot.theta

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        sym = ks.sym
        return ca.substitute(sym.reflected_mass_expr(sym.u, None, ks.definition), sym.u, ks.direction)


@dataclass(frozen=True)
class VelocityCost(CostTerm):
    """‖v_k‖² (rad²/s²); on `terminal` the terminal velocity."""

    def residual(self, knot: Knot) -> ca.MX:
        return knot.v


@dataclass(frozen=True)
class AccelerationCost(CostTerm):
    """‖a_k‖² (rad²/s⁴)."""

    span: Span = "controls"

    def residual(self, knot: Knot) -> ca.MX:
        return knot.a


@dataclass(frozen=True)
class PostureCost(CostTerm):
    """‖θ_k − θ_measured‖² (rad²): stay near the measured posture (not in the default problem)."""

    def residual(self, knot: Knot) -> ca.MX:
        return knot.theta - knot.theta_measured


@dataclass(frozen=True)
class PoseSlackCost(CostTerm):
    """‖s_k‖² of the pose slack (m², rad²)."""

    span: Span = "interior"

    def residual(self, knot: Knot) -> ca.MX:
        return knot.slack


# ------------------------------------------------------------------------------------------------ constraint blocks
@dataclass(frozen=True)
class ConstraintBlock:
    """lower ≤ expr(knot) ≤ upper at every knot of the span (rows: len(lower))."""

    span: Span
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    equality: bool = False
    output: ClassVar[str | None] = None

    @property
    def size(self) -> int:
        """Return the block's rows per knot."""
        return len(self.lower)

    def expr(self, knot: Knot) -> ca.MX:
        """Return the constrained expression at this knot."""
        return knot.out[self.output]

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        """Return this block's knot-function output (SX)."""
        raise NotImplementedError


@dataclass(frozen=True)
class ContinuityBlock(ConstraintBlock):
    """x_{k+1} − F(x_k, a_k) = 0: the exact double integrator over dt (s)."""

    dt: float = 0.0

    @classmethod
    def of(cls, nv: int, dt: float) -> ContinuityBlock:
        """Return the block for nv joints and interval dt (s)."""
        return cls("controls", (0.0,) * (2 * nv), (0.0,) * (2 * nv), True, dt)

    def expr(self, knot: Knot) -> ca.MX:
        th, vk, ak, dt = knot.theta, knot.v, knot.a, self.dt
        return knot.x_next - ca.vertcat(th + vk * dt + 0.5 * ak * dt**2, vk + ak * dt)


@dataclass(frozen=True)
class PoseBlock(ConstraintBlock):
    """Task-pose error (m, rad) at k ≥ 1, minus the pose slack where there is one: a band, or zero."""

    output: ClassVar[str] = "pose"

    @classmethod
    def of(cls, mode: Literal["band", "equality", "slack"], position_tol: float, orientation_tol: float) -> PoseBlock:
        """Return the block: ±(position_tol (m), orientation_tol (rad)), or an equality."""
        tol = np.r_[np.full(3, position_tol), np.full(3, orientation_tol)]
        lo, hi = (np.zeros(6), np.zeros(6)) if mode == "equality" else (-tol, tol)
        return cls("states", tuple(lo), tuple(hi), mode == "equality")

    def expr(self, knot: Knot) -> ca.MX:
        pose = knot.out["pose"]
        return pose - knot.slack if knot.slack is not None else pose

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        R, p = ks.sym.frame_placement_expr()
        E = ks.R_T.T @ R
        return ca.vertcat(p - ks.p_T, 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]))


@dataclass(frozen=True)
class TorqueBlock(ConstraintBlock):
    """|τ_k| ≤ τ_max (N m) through the symbolic RNEA, k < N."""

    output: ClassVar[str] = "tau"

    @classmethod
    def of(cls, tau_max: np.ndarray) -> TorqueBlock:
        """Return the block for the joint torque limits tau_max (N m)."""
        return cls("controls", tuple(-np.asarray(tau_max, dtype=float)), tuple(np.asarray(tau_max, dtype=float)))

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        return ks.sym.rnea_expr(ks.sym.a, ks.sym.v)


@dataclass(frozen=True)
class EnergyBlock(ConstraintBlock):
    """ISO/TS 15066 at every energy point, k ≥ 1: ½ μ (uⱼᵀ Jⱼ v + c_j)² / E_j − 1 ≤ 0 (dimensionless), the safety
    layer's contact law without its stopping credit: μ = (1/m_H + 1/m_u)⁻¹ (m_u for a clamped part), c_j the
    person's closing speed; two-sided, so a retreat faster than the contact speed is refused too."""

    output: ClassVar[str] = "energy"

    @classmethod
    def of(cls, n_points: int) -> EnergyBlock:
        """Return the block for n_points energy points."""
        return cls("states", (-np.inf,) * n_points, (0.0,) * n_points)

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        sym, margins = ks.sym, []
        for j, frame in enumerate(ks.points):
            uj = ks.point_directions[:, j]
            vel = ca.dot(uj, sym.frame_jacobian_expr(frame)[:3, :] @ sym.v) + ks.human_closing[j]
            # dimensionless: (½ μ v_rel²) / E_max − 1 ≤ 0, well scaled whatever E_max is
            if ks.definition == "khatib":
                inv_m = ca.fmax(sym.inverse_reflected_mass_expr(uj, frame), MIN_DENOMINATOR)
            else:
                inv_m = 1 / ca.substitute(sym.reflected_mass_expr(sym.u, frame, "projected"), sym.u, uj)
            margins.append(vel**2 / (2 * ks.energy_max[j] * (inv_m + ks.human_inv_mass[j])) - 1)
        return ca.vertcat(*margins) if margins else ca.SX(0, 1)


@dataclass(frozen=True)
class JointBounds:
    """Bounds on the variables themselves (not rows of g): θ inside the limits less a margin, |v| ≤ v_max, |a| ≤ a_max.

    A measured θ already inside the margin keeps a feasible bound, relaxed toward the real limit but never past it
    less a hair (relaxing all the way would let tracking overshoot ratchet the posture outward).
    """

    q_min: tuple[float, ...]  # rad
    q_max: tuple[float, ...]
    v_max: tuple[float, ...]  # rad/s
    a_max: float  # rad/s²
    margin_deg: float = 5.0
    hair_deg: float = 0.5

    def state(self, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (lower, upper) of x_k = (θ (rad), v (rad/s)) given the measured θ₀."""
        big = 1e20
        q_min, q_max, v_max = np.array(self.q_min), np.array(self.q_max), np.array(self.v_max)
        margin, hair = np.radians(self.margin_deg), np.radians(self.hair_deg)
        q_lo = np.where(np.isfinite(q_min), q_min + margin, -big)
        q_hi = np.where(np.isfinite(q_max), q_max - margin, big)
        q_lo = np.minimum(q_lo, np.maximum(theta0, np.where(np.isfinite(q_min), q_min + hair, -big)))
        q_hi = np.maximum(q_hi, np.minimum(theta0, np.where(np.isfinite(q_max), q_max - hair, big)))
        return np.r_[q_lo, -v_max], np.r_[q_hi, v_max]

    def acceleration(self) -> tuple[np.ndarray, np.ndarray]:
        """Return (lower, upper) of a_k (rad/s²)."""
        n = len(self.q_min)
        return np.full(n, -self.a_max), np.full(n, self.a_max)
