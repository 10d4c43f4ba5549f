"""The shared torque-level QP controller (1 kHz): end-effector pose task + posture regularisation, under limits.

Every formulation uses this same controller; only the posture reference
(q_des, v_des) differs. One QP per control tick, over x = [a; τ]
(joint accelerations a in rad/s², joint torques τ in N m, both nv long):

    minimise    Σ_k ‖A_k y_k − b_k‖²       y_k = a or τ: the block of x task k acts on
    subject to  M(q) a + h(q, v) = τ        (rigid-body dynamics)
                lo ≤ a ≤ hi, lo ≤ τ ≤ hi     (the box limits of each block, intersected)
                G_l x ≤ h_l                  (any other limit: the energy rows)

Pink-style pieces, each a small class reading a `ControlState` (the kinematics
and dynamics of one tick, computed once with Pinocchio):

- tasks return the rows (A, b) of their weighted least-squares term:
  `PoseTask` (6D end-effector pose, velocities LOCAL_WORLD_ALIGNED),
  `PostureTask` (joint-space PD reference: the seed's posture torque),
  `TorqueRegularisation` (tiny ‖τ‖²);
- limits return (G, h) of G x ≤ h: `TorqueLimit`, `JointPositionLimit`,
  `JointVelocityLimit` (box limits: also (lo, hi), which is what the QP uses,
  so the solver sees no duplicate rows) and, with
  `QPSettings.energy_constraint`, `EnergyLimit` (ISO/TS 15066 transferred
  energy at a robot point).

The QP is stated once, as a DPP `cvxpy.Problem` whose data are fixed-shape
`cp.Parameter`s (`QPProblem`). `QPSettings.solver` picks who solves it:

- "cvxpygen": C code generated from that problem by CVXPYgen (OSQP inside),
  compiled once into the cache folder (`$MPC_MASS_CACHE`, default
  `~/.cache/mpc_mass`) as `qp_<hash>/`, the hash covering the problem's
  structure, the robot and weights its sample data come from (OSQP's scaling)
  and the cvxpy / cvxpygen versions; later runs import it. Measured on
  lwr4plus (1000 closed-loop ticks): QP 0.06-0.15 ms, 0.2-0.3 ms while the
  energy bound binds; a whole `solve` call 0.2-0.6 ms;
- "osqp" / "clarabel": plain `problem.solve` (OSQP warm-started): 1.6-3.5 ms;
- "auto" (default): "cvxpygen" when generation works, otherwise "osqp" with a
  `RuntimeWarning` saying why. `TorqueQP.backend` names the one in use.

The solver sees every limit tightened by `constraint_margin` (relative) and its
answer is re-checked against the untightened limits; τ is reported as M a + h
from the solver's a, so the dynamics hold to rounding. A QP that fails, is
infeasible, returns non-finite values or misses a limit gives instead the
fallback torque, gravity compensation plus joint damping τ = g(q) − K_d v
saturated to ±tau_max, with status "fallback": `TorqueQP.solve` never raises
for numerical reasons.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import ClassVar, Sequence

import cvxpy as cp
import numpy as np
import pinocchio as pin

from mpc_mass.compile import cache_dir
from mpc_mass.robots import Robot

SOLVERS = ("auto", "cvxpygen", "osqp", "clarabel")
BIG = 1e6  # stands for an absent bound (continuous joints, no energy bound this tick), in the row's units
CODEGEN_FORMAT = 7  # bump when the generated code must change without the problem's structure changing
_SOLVED = {"optimal", "optimal_inaccurate", "solved", "solved inaccurate"}  # then the limits are re-checked


class QPError(RuntimeError):
    """A QP backend that was asked for explicitly but cannot be built (the message says why)."""


@dataclass(frozen=True)
class QPSettings:
    """Gains, weights, limit handling and solver of the torque QP (SI units)."""

    kp_pos: float = 400.0  # 1/s², end-effector position stiffness
    kd_pos: float = 40.0  # 1/s, position damping (2√kp_pos: critically damped)
    kp_rot: float = 400.0  # 1/s², orientation stiffness
    kd_rot: float = 40.0  # 1/s, orientation damping (2√kp_rot)
    weight_pose: float = 1.0  # pose residual weight, 1/(m/s²)² and 1/(rad/s²)²: high
    kp_posture: float = 100.0  # 1/s², joint posture stiffness
    kd_posture: float = 20.0  # 1/s, posture damping (2√kp_posture)
    weight_posture: float = 1e-3  # posture residual weight, 1/(rad/s²)²: low, so the pose task wins
    weight_torque: float = 1e-8  # torque regularisation weight, 1/(N m)²: tiny
    dt: float = 1e-3  # s, control period: turns joint position / velocity limits into acceleration bounds
    limit_horizon_steps: int = 10  # position-limit look-ahead T = limit_horizon_steps · dt
    energy_constraint: bool = False  # add the ISO/TS 15066 energy rows (then pass `energy=` to solve)
    solver: str = "auto"  # "auto" | "cvxpygen" | "osqp" | "clarabel"
    tolerance: float = 1e-8  # OSQP eps_abs = eps_rel (generated and plain)
    max_iter: int = 10000  # OSQP iteration cap (~10 ms generated, reached only near saturation; then fallback)
    constraint_margin: float = 1e-4  # the solver sees h − margin·(1 + |h|); its answer is checked against h
    fallback_damping: float = 10.0  # N m s/rad, joint damping K_d of the fallback torque g(q) − K_d v

    def __post_init__(self) -> None:
        for name in ("kp_pos", "kd_pos", "kp_rot", "kd_rot", "kp_posture", "kd_posture",
                     "weight_posture", "weight_torque", "fallback_damping", "constraint_margin"):
            _check_number(name, getattr(self, name), positive=False)
        for name in ("weight_pose", "dt", "tolerance"):
            _check_number(name, getattr(self, name), positive=True)
        for name in ("limit_horizon_steps", "max_iter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"QPSettings.{name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.energy_constraint, bool):
            raise ValueError(f"QPSettings.energy_constraint must be True or False, got {self.energy_constraint!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"QPSettings.solver must be one of {SOLVERS}, got {self.solver!r}")


def _check_number(name: str, value, positive: bool) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (positive and value == 0):
        raise ValueError(f"QPSettings.{name} must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")


@dataclass(frozen=True, eq=False)
class EnergyBound:
    """ISO/TS 15066 transferred-energy bound at one robot point for one tick (world frame, SI)."""

    J_p: np.ndarray  # (3, nv) point Jacobian, LOCAL_WORLD_ALIGNED (point velocity in world axes)
    drift: np.ndarray  # (3,) m/s², J̇_p v: the point's classical acceleration at a = 0
    u: np.ndarray  # (3,) unit vector, world, from the robot point toward the human
    m_u: float  # kg, reflected mass at that point along u
    e_max: float  # J, energy limit of the body region

    def __post_init__(self) -> None:
        if np.ndim(self.J_p) != 2 or np.shape(self.J_p)[0] != 3:
            raise ValueError(f"EnergyBound.J_p must be 3 x nv, got shape {np.shape(self.J_p)}")
        if np.shape(self.drift) != (3,) or np.shape(self.u) != (3,):
            raise ValueError("EnergyBound.drift and EnergyBound.u must have 3 entries each")
        if not self.m_u > 0 or not self.e_max >= 0:
            raise ValueError(f"EnergyBound needs m_u > 0 and e_max >= 0, got m_u={self.m_u}, e_max={self.e_max}")

    @property
    def speed_limit(self) -> float:
        """Return sqrt(2 E_max / m_u), m/s: the speed along u whose energy ½ m_u s² is E_max."""
        return math.sqrt(2.0 * self.e_max / self.m_u)

    def predicted_speed(self, v: np.ndarray, a: np.ndarray, dt: float) -> float:
        """Return uᵀ v_p⁺, m/s, with v_p⁺ = J_p (v + a dt) + J̇_p v dt the point velocity one tick ahead."""
        return float(self.u @ (self.J_p @ (v + a * dt) + self.drift * dt))

    def predicted_energy(self, v: np.ndarray, a: np.ndarray, dt: float) -> float:
        """Return ½ m_u (uᵀ v_p⁺)², J: the kinetic energy along u one tick ahead."""
        return 0.5 * self.m_u * self.predicted_speed(v, a, dt) ** 2


@dataclass(frozen=True, eq=False)
class QPResult:
    """One tick's torque command and how it was obtained."""

    tau: np.ndarray  # (nv,) N m, the command
    a: np.ndarray  # (nv,) rad/s², accelerations the QP planned (fallback: M⁻¹ (τ − h), or 0)
    status: str  # "optimal" or "fallback"
    solve_time_s: float  # s, wall time of the whole `TorqueQP.solve` call (kinematics + QP + checks)
    backend: str  # "cvxpygen-osqp", "cvxpy-osqp" or "cvxpy-clarabel"
    solver_status: str = ""  # the solver's own status word, or why the fallback was used


@dataclass(frozen=True, eq=False)
class ControlState:
    """Kinematics and dynamics of one tick, computed once with Pinocchio (world frame, LOCAL_WORLD_ALIGNED)."""

    q: np.ndarray  # (nq,) Pinocchio configuration
    v: np.ndarray  # (nv,) rad/s
    theta: np.ndarray  # (nv,) per-DoF joint coordinates (atan2 for continuous joints), rad
    M: np.ndarray  # (nv, nv) joint-space mass matrix, kg m²
    h: np.ndarray  # (nv,) N m, Coriolis, centrifugal and gravity torques h(q, v)
    placement: pin.SE3  # end-effector pose in the world
    J: np.ndarray  # (6, nv) end-effector Jacobian [linear; angular], LOCAL_WORLD_ALIGNED
    drift: np.ndarray  # (6,) J̇ v: classical end-effector acceleration at a = 0, m/s² and rad/s², world axes

    @classmethod
    def compute(cls, robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray) -> ControlState:
        """Return the state of configuration q (nq) and velocity v (nv, rad/s), using `data` as scratch."""
        model, frame = robot.model, robot.ee_frame_id
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).vector.copy()
        placement = pin.updateFramePlacement(model, data, frame).copy()
        M = pin.crba(model, data, q)
        if M[-1, 0] == 0.0 and M[0, -1] != 0.0:  # only the upper triangle filled (older bindings)
            M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(model, data, q, v).copy()
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        theta = q if model.nq == model.nv else robot.angles(q)
        return cls(q=q, v=v, theta=theta, M=M, h=h, placement=placement, J=J, drift=drift)

    @property
    def twist(self) -> np.ndarray:
        """Return the end-effector twist J v (6,): m/s and rad/s, world axes."""
        return self.J @ self.v


# ----------------------------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class PoseTask:
    """End-effector pose: residual √w (J a + J̇v − ẍ*), ẍ* = ẍ_ff + kp e + kd (ẋ_des − ẋ), world axes."""

    name: ClassVar[str] = "pose"
    block: ClassVar[str] = "a"
    kp_pos: float
    kd_pos: float
    kp_rot: float
    kd_rot: float
    weight: float
    rows: int = 6

    def __post_init__(self) -> None:
        object.__setattr__(self, "_kp", np.repeat([self.kp_pos, self.kp_rot], 3))
        object.__setattr__(self, "_kd", np.repeat([self.kd_pos, self.kd_rot], 3))

    @staticmethod
    def error(state: ControlState, target: pin.SE3) -> np.ndarray:
        """Return e (6,): p_des − p (m) and log3(R_des Rᵀ) (rad), both in world axes."""
        pose = state.placement
        return np.concatenate([target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)])

    def commanded_acceleration(
        self, state: ControlState, target: pin.SE3,
        target_twist: np.ndarray | None = None, target_acceleration: np.ndarray | None = None,
    ) -> np.ndarray:
        """Return ẍ* (6,): m/s² and rad/s², world axes (target twist and feed-forward default to zero)."""
        twist_error = -state.twist if target_twist is None else np.asarray(target_twist, dtype=float) - state.twist
        acc = self._kp * self.error(state, target) + self._kd * twist_error
        return acc if target_acceleration is None else acc + np.asarray(target_acceleration, dtype=float)

    def objective(self, state: ControlState, commanded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (6 × nv, 6) on a: √w J a − √w (ẍ* − J̇v)."""
        s = math.sqrt(self.weight)
        return s * state.J, s * (commanded - state.drift)


@dataclass(frozen=True)
class PostureTask:
    """Posture regularisation: residual √w (a − a*), a* = kp (q_des ⊖ q) + kd (v_des − v), rad/s².

    This is the acceleration form of the seed's posture torque
    τ = kp (q_des − q) − kd v (there v_des = 0): a joint PD whose torque is
    M a*, i.e. the seed's law with its gains shaped by the mass matrix
    (K_p = M kp, K_d = M kd). The weight is low, so the QP realises a* only in
    the pose task's null space, which is where the seed applies it.
    """

    name: ClassVar[str] = "posture"
    block: ClassVar[str] = "a"
    model: pin.Model
    kp: float
    kd: float
    weight: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "_A", math.sqrt(self.weight) * np.eye(self.model.nv))

    @property
    def rows(self) -> int:
        return self.model.nv

    def reference_acceleration(self, state: ControlState, q_des: np.ndarray, v_des: np.ndarray) -> np.ndarray:
        """Return a* (nv,), rad/s²; q_des ⊖ q is Pinocchio's `difference` (continuous joints wrap)."""
        return self.kp * pin.difference(self.model, state.q, q_des) + self.kd * (v_des - state.v)

    def objective(self, state: ControlState, q_des: np.ndarray, v_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (nv × nv, nv) on a: √w a − √w a*."""
        return self._A, math.sqrt(self.weight) * self.reference_acceleration(state, q_des, v_des)


@dataclass(frozen=True)
class TorqueRegularisation:
    """Torque regularisation: residual √w τ, N m (keeps the problem strictly convex in τ)."""

    name: ClassVar[str] = "torque"
    block: ClassVar[str] = "tau"
    nv: int
    weight: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rows", (math.sqrt(self.weight) * np.eye(self.nv), np.zeros(self.nv)))

    @property
    def rows(self) -> int:
        return self.nv

    def objective(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (nv × nv, nv) on τ: √w τ − 0."""
        return self._rows


# ---------------------------------------------------------------------------------------------- limits


class BoxLimit:
    """Bounds lo ≤ y ≤ hi on one block y (a or τ) of x; as inequalities G x ≤ h, G = [[S], [−S]], h = [hi; −lo].

    The QP intersects the box limits of a block into one pair of bound rows
    (no duplicate rows for the solver); each limit is still checked on its own.
    """

    name: ClassVar[str]
    block: ClassVar[str]  # "a" or "tau"

    def __init__(self, nv: int, unbounded: bool = False) -> None:
        self.rows, self.unbounded = 2 * nv, unbounded  # unbounded: some bound may be ±inf
        self.cols = slice(0, nv) if self.block == "a" else slice(nv, 2 * nv)
        self.matrix = np.zeros((2 * nv, 2 * nv))
        self.matrix[:, self.cols] = np.vstack([np.eye(nv), -np.eye(nv)])

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return (lo, hi), each (nv,), in the block's units (±inf where there is no bound)."""
        raise NotImplementedError

    def evaluate(self, state: ControlState, energy: EnergyBound | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return this tick's (lo, hi), infinite bounds replaced by ±BIG."""
        lo, hi = self.bounds(state)
        return (np.clip(lo, -BIG, BIG), np.clip(hi, -BIG, BIG)) if self.unbounded else (lo, hi)

    def inequalities(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return (G, h) of G x ≤ h (2nv × 2nv, 2nv)."""
        lo, hi = self.evaluate(state)
        return self.matrix, np.concatenate([hi, -lo])

    def excess(self, evaluated: tuple[np.ndarray, np.ndarray], x: np.ndarray) -> float:
        """Return the largest violation of the bounds by x (≤ 0 when they hold), in the block's units."""
        lo, hi = evaluated
        y = x[self.cols]
        return float(max(np.max(lo - y), np.max(y - hi)))


class TorqueLimit(BoxLimit):
    """Actuator limits |τ| ≤ tau_max, N m."""

    name = "torque_limit"
    block = "tau"

    def __init__(self, robot: Robot) -> None:
        super().__init__(robot.nv)
        self.tau_max = np.asarray(robot.tau_max, dtype=float)

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return (−tau_max, tau_max), N m."""
        return -self.tau_max, self.tau_max


class JointPositionLimit(BoxLimit):
    """Joint range as acceleration bounds, rad/s²: q_min ≤ θ + v T + ½ a T² ≤ q_max over a horizon T.

    Holding a constant over T = limit_horizon_steps · dt gives
    2 (q_min − θ − v T) / T² ≤ a ≤ 2 (q_max − θ − v T) / T². A horizon of a few
    ticks (default 10 ms) starts braking before the limit rather than in its
    last tick. Continuous joints (±inf limits) get ±BIG.
    """

    name = "position_limit"
    block = "a"

    def __init__(self, robot: Robot, horizon: float) -> None:
        self.q_min, self.q_max = np.asarray(robot.q_min, dtype=float), np.asarray(robot.q_max, dtype=float)
        super().__init__(robot.nv, unbounded=not np.all(np.isfinite(self.q_min) & np.isfinite(self.q_max)))
        self.horizon = horizon

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return the acceleration bounds (rad/s²) keeping θ inside [q_min, q_max] over the horizon."""
        T = self.horizon
        free = state.theta + state.v * T
        return 2.0 * (self.q_min - free) / T**2, 2.0 * (self.q_max - free) / T**2


class JointVelocityLimit(BoxLimit):
    """Joint speed at the next tick, |v + a dt| ≤ v_max, as (−v_max − v)/dt ≤ a ≤ (v_max − v)/dt (rad/s²)."""

    name = "velocity_limit"
    block = "a"

    def __init__(self, robot: Robot, dt: float) -> None:
        super().__init__(robot.nv)
        self.v_max, self.dt = np.asarray(robot.v_max, dtype=float), dt

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return the acceleration bounds, rad/s²."""
        return (-self.v_max - state.v) / self.dt, (self.v_max - state.v) / self.dt


class EnergyLimit:
    """ISO/TS 15066 energy at a robot point: ½ m_u (uᵀ v_p⁺)² ≤ E_max one tick ahead.

    With v_p⁺ = J_p (v + a dt) + J̇_p v dt (the point velocity one tick ahead,
    first order), the quadratic bound on the scalar s = uᵀ v_p⁺ is exactly the
    two linear bounds |s| ≤ sqrt(2 E_max / m_u): no linearisation error beyond
    the one-tick prediction. Rows, in m/s:
    ±dt uᵀJ_p a ≤ sqrt(2 E_max / m_u) ∓ uᵀ(J_p v + J̇_p v dt).
    Without a bound this tick the rows read 0 ≤ BIG.
    """

    name: ClassVar[str] = "energy_limit"

    def __init__(self, nv: int, dt: float) -> None:
        self.nv, self.dt, self.rows = nv, dt, 2

    def evaluate(self, state: ControlState, energy: EnergyBound | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return this tick's (G, h)."""
        return self.inequalities(state, energy)

    @staticmethod
    def excess(evaluated: tuple[np.ndarray, np.ndarray], x: np.ndarray) -> float:
        """Return the largest violation max(G x − h) (≤ 0 when the rows hold), m/s."""
        G, h = evaluated
        return float(np.max(G @ x - h))

    def inequalities(self, state: ControlState, bound: EnergyBound | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return (G, h) of G x ≤ h (2 × 2nv, 2), m/s."""
        G = np.zeros((2, 2 * self.nv))
        if bound is None:
            return G, np.full(2, BIG)
        row = self.dt * (bound.u @ bound.J_p)
        G[0, : self.nv], G[1, : self.nv] = row, -row
        free = float(bound.u @ (bound.J_p @ state.v + bound.drift * self.dt))
        s = bound.speed_limit
        return G, np.array([s - free, s + free])


# ------------------------------------------------------------------------------------------ the problem


class QPProblem:
    """The one statement of the QP: a DPP `cvxpy.Problem` over x = [a; τ] with fixed-shape parameters.

    Parameters (C identifiers, also the generated solver's): `A_<task>`,
    `b_<task>` per task (A acts on the task's block, a or τ); `M`, `nle` of the
    dynamics; `lo_<block>`, `hi_<block>` for the intersected box limits of a
    block (a, tau); `G_<limit>`, `h_<limit>` for any other limit.
    """

    def __init__(self, nv: int, tasks: Sequence, limits: Sequence) -> None:
        self.nv = nv
        self.x = cp.Variable(2 * nv, name="x")
        blocks = {"a": self.x[:nv], "tau": self.x[nv:]}
        p: dict[str, cp.Parameter] = {}
        terms = []
        for task in tasks:
            A = p[f"A_{task.name}"] = cp.Parameter((task.rows, nv), name=f"A_{task.name}")
            b = p[f"b_{task.name}"] = cp.Parameter(task.rows, name=f"b_{task.name}")
            terms.append(cp.sum_squares(A @ blocks[task.block] - b))
        M = p["M"] = cp.Parameter((nv, nv), name="M")
        nle = p["nle"] = cp.Parameter(nv, name="nle")
        constraints = [M @ blocks["a"] + nle == blocks["tau"]]
        for block in dict.fromkeys(limit.block for limit in limits if isinstance(limit, BoxLimit)):
            lo = p[f"lo_{block}"] = cp.Parameter(nv, name=f"lo_{block}")
            hi = p[f"hi_{block}"] = cp.Parameter(nv, name=f"hi_{block}")
            constraints += [lo <= blocks[block], blocks[block] <= hi]
        for limit in limits:
            if not isinstance(limit, BoxLimit):
                G = p[f"G_{limit.name}"] = cp.Parameter((limit.rows, 2 * nv), name=f"G_{limit.name}")
                h = p[f"h_{limit.name}"] = cp.Parameter(limit.rows, name=f"h_{limit.name}")
                constraints.append(G @ self.x <= h)
        self.parameters = p
        self.problem = cp.Problem(cp.Minimize(cp.sum(terms)), constraints)

    def assign(self, values: dict[str, np.ndarray]) -> None:
        """Set every parameter from `values` (name → array of the parameter's shape)."""
        for name, param in self.parameters.items():
            param.value = values[name]

    def structure_key(self, *extra) -> str:
        """Return a hex digest of the problem's structure and constants, the tool versions and `extra`."""
        digest = hashlib.sha256()
        meta = {
            "format": CODEGEN_FORMAT, "cvxpy": cp.__version__, "cvxpygen": _version("cvxpygen"),
            "python": list(sys.version_info[:2]), "problem": str(self.problem), "extra": [str(e) for e in extra],
            "parameters": [(name, list(par.shape)) for name, par in self.parameters.items()],
        }
        digest.update(json.dumps(meta, sort_keys=True).encode())
        for const in self.problem.constants():
            digest.update(np.ascontiguousarray(const.value, dtype=float).tobytes())
        return digest.hexdigest()[:20]


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


# ------------------------------------------------------------------------------------------- backends


class CvxpyBackend:
    """Plain `problem.solve`: OSQP (warm-started, polished) or Clarabel."""

    def __init__(self, qp: QPProblem, solver: str, settings: QPSettings) -> None:
        self.qp, self.name = qp, f"cvxpy-{solver}"
        if solver == "osqp":
            self.options = dict(solver=cp.OSQP, warm_start=True, polishing=True, eps_abs=settings.tolerance,
                                eps_rel=settings.tolerance, max_iter=settings.max_iter)
        else:
            self.options = dict(solver=cp.CLARABEL)

    def solve(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Return (x, solver status) for the parameter `values`."""
        self.qp.assign(values)
        self.qp.problem.solve(**self.options)
        return self.qp.x.value, self.qp.problem.status


class CodegenBackend:
    """The CVXPYgen solver generated from the same problem (OSQP in C), called directly.

    `solve` passes the parameter values straight to the generated
    `cpg_module.solve` (no cvxpy bookkeeping per tick) and keeps the solver's
    settings between ticks, so OSQP's adapted step size ρ and its warm start
    carry over; after a failed solve (infeasible, iteration cap) the next one
    starts cold, since the failed iterates are no guide. The documented route
    `problem.solve(method="CPG")` (registered here; `solve_documented`) runs
    the same C code but resets the settings, ρ included, on every call, and
    is several times slower. The module has one static workspace: TorqueQPs
    of the same key share it; every call sets every parameter, so answers do
    not depend on that, only warm starts do.
    """

    name = "cvxpygen-osqp"

    def __init__(self, qp: QPProblem, settings: QPSettings, sample: dict[str, np.ndarray], key: str) -> None:
        self.qp = qp
        self.options = dict(eps_abs=settings.tolerance, eps_rel=settings.tolerance, max_iter=settings.max_iter)
        solver_module = load_generated(qp, sample, key)
        self.folder = Path(solver_module.__file__).parent  # the cached qp_<key>/ folder
        self.module = solver_module.cpg_module
        qp.problem.register_solve("CPG", solver_module.cpg_solve)
        self._params = getattr(self.module, f"{_prefix(key)}cpg_params")()
        self._updated = getattr(self.module, f"{_prefix(key)}cpg_updated")()
        for name in qp.parameters:
            setattr(self._updated, name, True)
        self._sample = sample
        self.reset()

    def reset(self) -> None:
        """Start the next solve cold: a new episode owes nothing to the last one's iterates.

        OSQP adapts ρ within a run and keeps it in the generated module's static workspace;
        restoring the initial ρ (which refactors the KKT system) and starting cold makes every
        episode reproducible within one process. (`set_solver_default_settings` would restore
        OSQP's library defaults, not the generated settings: never called.)
        """
        self._cold = True
        self.solve(self._sample)
        self._cold = True

    def solve(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Return (x, solver status) for the parameter `values` (flattened column-major, as cvxpygen expects)."""
        for name, value in values.items():
            setattr(self._params, name, np.ravel(value, order="F").tolist())
        self.module.set_solver_eps_abs(self.options["eps_abs"])
        self.module.set_solver_eps_rel(self.options["eps_rel"])
        self.module.set_solver_max_iter(self.options["max_iter"])
        self.module.set_solver_warm_starting(0 if self._cold else 1)
        result = self.module.solve(self._updated, self._params)
        self._cold = result.cpg_info.status not in _SOLVED
        return np.array(result.cpg_prim.x), result.cpg_info.status

    def solve_documented(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Return (x, status) via cvxpygen's documented `problem.solve(method="CPG")`."""
        self.qp.assign(values)
        self.qp.problem.solve(method="CPG", **self.options)
        return self.qp.x.value, self.qp.problem.status


def _prefix(key: str) -> str:
    """Return the prefix of the generated solver's names (unique per key: pybind11 types are process-global)."""
    return f"qp{key}_"


def load_generated(qp: QPProblem, sample: dict[str, np.ndarray], key: str) -> ModuleType:
    """Return the generated `cpg_solver` module for `key`, generating it from `qp` at `sample` if not cached."""
    name, root = f"qp_{key}", cache_dir()
    if not (root / name / "cpg_solver.py").is_file() or not list((root / name).glob("cpg_module*")):
        qp.assign(sample)  # OSQP's scaling is computed from these values
        _generate(qp, root, name, _prefix(key))
    return _import_package_module(root, name, "cpg_solver")


def _generate(qp: QPProblem, root: Path, name: str, prefix: str) -> None:
    """Generate C for `qp` with cvxpygen, build its Python extension, then move it to `root/name` atomically."""
    from cvxpygen import cpg  # optional dependency: ImportError means "not possible here"

    build_parent = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        # cvxpygen derives the module's import path from code_dir: it must be a bare relative name
        with contextlib.chdir(build_parent), contextlib.redirect_stdout(io.StringIO()):
            cpg.generate_code(qp.problem, code_dir=name, solver="OSQP", solver_opts={"verbose": False, "adaptive_rho": False},
                              prefix=prefix.rstrip("_"), wrapper=False)
        build = subprocess.run(
            [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps", "--no-compile",
             "--quiet", "--target", ".", "."],
            cwd=build_parent / name, capture_output=True, text=True,
        )
        if build.returncode != 0:
            raise QPError(f"compiling the generated QP solver failed:\n{(build.stdout + build.stderr)[-3000:]}")
        shutil.rmtree(build_parent / name / "c" / "build", ignore_errors=True)
        try:
            os.rename(build_parent / name, root / name)  # fails if a concurrent build got there first: use theirs
        except OSError:
            if not (root / name / "cpg_solver.py").is_file():
                raise
    finally:
        shutil.rmtree(build_parent, ignore_errors=True)


def _import_package_module(root: Path, package: str, module: str) -> ModuleType:
    """Import `package.module` from the folder `root` without adding `root` to sys.path."""
    if package not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            package, root / package / "__init__.py", submodule_search_locations=[str(root / package)]
        )
        pkg = importlib.util.module_from_spec(spec)
        sys.modules[package] = pkg
        try:
            spec.loader.exec_module(pkg)
        except BaseException:
            del sys.modules[package]
            raise
    return importlib.import_module(f"{package}.{module}")


# ------------------------------------------------------------------------------------------ controller


@dataclass(frozen=True, eq=False)
class TickData:
    """Everything one tick feeds the QP: the state, each limit's untightened data and the parameter values."""

    state: ControlState
    limits: tuple  # per limit, in `TorqueQP.limits` order: (lo, hi) of a box limit, (G, h) of another
    values: dict[str, np.ndarray]  # QP parameter values (limits tightened by constraint_margin)


class TorqueQP:
    """The shared torque controller of one robot: build once, call `solve` every tick."""

    def __init__(self, robot: Robot, settings: QPSettings = QPSettings()) -> None:
        self.robot, self.settings = robot, settings
        s, nv = settings, robot.nv
        self._data = robot.model.createData()
        self.pose_task = PoseTask(s.kp_pos, s.kd_pos, s.kp_rot, s.kd_rot, s.weight_pose)
        self.posture_task = PostureTask(robot.model, s.kp_posture, s.kd_posture, s.weight_posture)
        self.torque_task = TorqueRegularisation(nv, s.weight_torque)
        self.torque_limit = TorqueLimit(robot)
        self.energy_limit = EnergyLimit(nv, s.dt) if s.energy_constraint else None
        self.limits = (self.torque_limit, JointPositionLimit(robot, s.limit_horizon_steps * s.dt),
                       JointVelocityLimit(robot, s.dt)) + ((self.energy_limit,) if self.energy_limit else ())
        self.qp = QPProblem(nv, (self.pose_task, self.posture_task, self.torque_task), self.limits)
        self._backend = self._make_backend()

    def _make_backend(self) -> CvxpyBackend | CodegenBackend:
        """Return the backend the settings ask for ("auto": generated if possible, else OSQP with a warning)."""
        s = self.settings
        if s.solver in ("osqp", "clarabel"):
            return CvxpyBackend(self.qp, s.solver, s)
        # the generated solver's scaling comes from this sample: key it by robot and weights too
        key = self.qp.structure_key("OSQP", self.robot.name, s.weight_pose, s.weight_posture, s.weight_torque, s.dt)
        home = self.robot.q_home
        try:
            sample = self.prepare(home, np.zeros(self.robot.nv), self.state(home, np.zeros(self.robot.nv)).placement,
                                  home, np.zeros(self.robot.nv)).values
            return CodegenBackend(self.qp, s, sample, key)
        except Exception as exc:  # no cvxpygen, no compiler, build or import failure: all mean "not here"
            if s.solver == "cvxpygen":
                raise QPError(f"cannot generate the QP solver with cvxpygen: {type(exc).__name__}: {exc}") from exc
            warnings.warn(
                f"mpc_mass.control: generated QP solver unavailable ({type(exc).__name__}: {exc}); "
                "using plain cvxpy + OSQP (about 10x slower per tick)", RuntimeWarning, stacklevel=3,
            )
            return CvxpyBackend(self.qp, "osqp", s)

    @property
    def backend(self) -> str:
        """Return the name of the solver in use ("cvxpygen-osqp", "cvxpy-osqp" or "cvxpy-clarabel")."""
        return self._backend.name

    def state(self, q: np.ndarray, v: np.ndarray) -> ControlState:
        """Return the `ControlState` of configuration q (nq) and velocity v (nv, rad/s)."""
        return ControlState.compute(self.robot, self._data, q, v)

    def prepare(
        self, q: np.ndarray, v: np.ndarray, target_pose: pin.SE3, q_des: np.ndarray, v_des: np.ndarray,
        energy: EnergyBound | None = None, *, target_twist: np.ndarray | None = None,
        target_acceleration: np.ndarray | None = None, state: ControlState | None = None,
    ) -> TickData:
        """Return this tick's state, limit rows and QP parameter values (arguments as in `solve`)."""
        state = self.state(q, v) if state is None else state
        commanded = self.pose_task.commanded_acceleration(state, target_pose, target_twist, target_acceleration)
        values: dict[str, np.ndarray] = {}
        for task, (A, b) in (
            (self.pose_task, self.pose_task.objective(state, commanded)),
            (self.posture_task, self.posture_task.objective(state, q_des, v_des)),
            (self.torque_task, self.torque_task.objective(state)),
        ):
            values[f"A_{task.name}"], values[f"b_{task.name}"] = A, b
        values["M"], values["nle"] = state.M, state.h
        evaluated = tuple(limit.evaluate(state, energy) for limit in self.limits)
        margin = self.settings.constraint_margin
        boxes: dict[str, list] = {}
        for limit, data in zip(self.limits, evaluated):
            if isinstance(limit, BoxLimit):
                lo, hi = data
                boxes.setdefault(limit.block, []).append((lo + margin * (1.0 + np.abs(lo)),
                                                          hi - margin * (1.0 + np.abs(hi))))
            else:
                G, h = data
                values[f"G_{limit.name}"], values[f"h_{limit.name}"] = G, h - margin * (1.0 + np.abs(h))
        for block, pairs in boxes.items():
            values[f"lo_{block}"] = np.max([lo for lo, _ in pairs], axis=0)
            values[f"hi_{block}"] = np.min([hi for _, hi in pairs], axis=0)
        return TickData(state=state, limits=evaluated, values=values)

    def solve(
        self, q: np.ndarray, v: np.ndarray, target_pose: pin.SE3, q_des: np.ndarray, v_des: np.ndarray,
        energy: EnergyBound | None = None, *, target_twist: np.ndarray | None = None,
        target_acceleration: np.ndarray | None = None, state: ControlState | None = None,
    ) -> QPResult:
        """Return this tick's torque (N m) holding `target_pose` (world) and tracking (q_des, v_des).

        q, q_des: Pinocchio configurations (nq); v, v_des: rad/s (nv). `energy`
        needs `QPSettings.energy_constraint`. `target_twist` (6: m/s, rad/s,
        world axes) and `target_acceleration` (6, feed-forward) track a moving
        pose. `state`: this tick's `ControlState` when the caller computed it
        already (the simulator does), so the kinematics run once per tick. Wrong shapes raise ValueError; numerical failures never raise.
        """
        start = time.perf_counter()
        q, v, q_des, v_des = (np.asarray(x, dtype=float) for x in (q, v, q_des, v_des))
        self._check_inputs(q, v, q_des, v_des, energy)
        tick = None
        try:
            tick = self.prepare(q, v, target_pose, q_des, v_des, energy, target_twist=target_twist,
                                target_acceleration=target_acceleration, state=state)
            x, status = self._backend.solve(tick.values)
            reason = self._reject(tick, x, status)
        except Exception as exc:  # a solver or numerical failure must not stop a 1 kHz loop
            x, reason = None, f"{type(exc).__name__}: {exc}"
        backend = self.backend
        if reason is not None and tick is not None and isinstance(self._backend, CodegenBackend):
            # the generated first-order solver gave up (hard, saturated states): the same QP, by interior point
            try:
                x, status = self._rescue.solve(tick.values)
                reason, backend = self._reject(tick, x, status), self._rescue.name
            except Exception as exc:  # noqa: BLE001
                reason = f"{reason}; rescue {type(exc).__name__}: {exc}"
        if reason is None:
            a = x[: self.robot.nv]
            tau, status_out, solver_status = tick.state.M @ a + tick.state.h, "optimal", status
        else:
            tau = self.fallback_torque(q, v)
            a, status_out, solver_status = self._fallback_acceleration(tick, tau), "fallback", reason
        return QPResult(tau=tau, a=a, status=status_out, solve_time_s=time.perf_counter() - start,
                        backend=backend, solver_status=solver_status)

    @functools.cached_property
    def _rescue(self) -> CvxpyBackend:
        """Plain cvxpy + Clarabel on the same problem, for the ticks the generated solver cannot finish."""
        return CvxpyBackend(self.qp, "clarabel", self.settings)

    def _check_inputs(self, q, v, q_des, v_des, energy) -> None:
        nq, nv = self.robot.nq, self.robot.nv
        for name, x, n in (("q", q, nq), ("v", v, nv), ("q_des", q_des, nq), ("v_des", v_des, nv)):
            if x.shape != (n,):
                raise ValueError(f"TorqueQP.solve: {name} must have shape ({n},), got {x.shape}")
        if energy is not None:
            if self.energy_limit is None:
                raise ValueError("TorqueQP.solve: an energy bound needs QPSettings(energy_constraint=True)")
            if np.shape(energy.J_p) != (3, nv):
                raise ValueError(f"EnergyBound.J_p must be 3 x {nv}, got {np.shape(energy.J_p)}")

    def _reject(self, tick: TickData, x: np.ndarray | None, status: str) -> str | None:
        """Return why the solver's x cannot be used (None when it can): status, finiteness, limits."""
        if status not in _SOLVED:
            return f"solver status {status!r}"
        if x is None or not np.all(np.isfinite(x)):
            return "non-finite solution"
        a = x[: self.robot.nv]
        full = np.concatenate([a, tick.state.M @ a + tick.state.h])
        for limit, data in zip(self.limits, tick.limits):
            excess = limit.excess(data, full)
            if excess > 0.0:
                return f"{limit.name} violated by {excess:.3g}"
        return None

    def fallback_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return g(q) − K_d v saturated to ±tau_max (N m); non-finite entries become 0."""
        model = self.robot.model
        with np.errstate(all="ignore"):
            g = pin.computeGeneralizedGravity(model, self._data, q) if np.all(np.isfinite(q)) else np.zeros(model.nv)
            tau = np.nan_to_num(g - self.settings.fallback_damping * v, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(tau, -self.torque_limit.tau_max, self.torque_limit.tau_max)

    def _fallback_acceleration(self, tick: TickData | None, tau: np.ndarray) -> np.ndarray:
        """Return M⁻¹ (τ − h) when the state is known and finite, else zeros (rad/s²)."""
        zeros = np.zeros(self.robot.nv)
        if tick is None:
            return zeros
        with np.errstate(all="ignore"):
            try:
                a = np.linalg.solve(tick.state.M, tau - tick.state.h)
            except np.linalg.LinAlgError:
                return zeros
        return a if np.all(np.isfinite(a)) else zeros
