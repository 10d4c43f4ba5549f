"""The QP's limits: box limits return bounds (lo, hi) on one block of x = [a; τ], the others rows G x ≤ h.

The QP intersects the box limits of a block into one pair of bound rows (no
duplicate rows for the solver); each limit is still re-checked on its own
(`excess`) against the solver's answer. Every limit has `evaluate(state,
energy)`, returning this tick's untightened data: (lo, hi) or (G, h).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mpc_mass.control.state import ControlState, EnergyBound

# A finite stand-in for "no bound" (continuous joints, no energy bound this tick), in the row's units:
# the generated solver's parameters must be finite, and OSQP's scaling stays sane with 1e6 (not with inf or 1e20).
QP_NO_BOUND = 1e6


def _as_floats(limit, *names: str) -> None:
    for name in names:
        object.__setattr__(limit, name, np.asarray(getattr(limit, name), dtype=float))


class BoxLimit:
    """Bounds lo ≤ y ≤ hi on one block y (a or τ, nv entries) of x."""

    name: ClassVar[str]
    block: ClassVar[str]  # "a" or "tau"
    nv: int

    @property
    def unbounded(self) -> bool:
        """Return True when some bound may be ±inf (then `evaluate` replaces it by ±QP_NO_BOUND)."""
        return False

    @property
    def cols(self) -> slice:
        """Return the columns of x this limit bounds."""
        return slice(0, self.nv) if self.block == "a" else slice(self.nv, 2 * self.nv)

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return (lo, hi), each (nv,), in the block's units (±inf where there is no bound)."""
        raise NotImplementedError

    def evaluate(self, state: ControlState, energy: EnergyBound | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return this tick's (lo, hi), infinite bounds replaced by ±QP_NO_BOUND."""
        lo, hi = self.bounds(state)
        if not self.unbounded:
            return lo, hi
        return np.clip(lo, -QP_NO_BOUND, QP_NO_BOUND), np.clip(hi, -QP_NO_BOUND, QP_NO_BOUND)

    def excess(self, evaluated: tuple[np.ndarray, np.ndarray], x: np.ndarray) -> float:
        """Return the largest violation of the bounds by x (≤ 0 when they hold), in the block's units."""
        lo, hi = evaluated
        y = x[self.cols]
        return float(max((lo - y).max(), (y - hi).max()))


@dataclass(frozen=True, eq=False)
class TorqueLimit(BoxLimit):
    """Actuator limits |τ| ≤ tau_max, N m."""

    name: ClassVar[str] = "torque_limit"
    block: ClassVar[str] = "tau"
    tau_max: np.ndarray  # (nv,) N m

    def __post_init__(self) -> None:
        _as_floats(self, "tau_max")

    @property
    def nv(self) -> int:
        return self.tau_max.size

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return (−tau_max, tau_max), N m."""
        return -self.tau_max, self.tau_max


@dataclass(frozen=True, eq=False)
class JointPositionLimit(BoxLimit):
    """Joint range as acceleration bounds, rad/s²: q_min ≤ θ + v T + ½ a T² ≤ q_max over a horizon T, and a
    joint that can still stop before its limit.

    Holding a constant over T = limit_horizon_steps · dt gives
    2 (q_min − θ − v T) / T² ≤ a ≤ 2 (q_max − θ − v T) / T². A horizon of a few
    ticks (default 10 ms) starts braking before the limit rather than in its
    last tick. With `tau_max` and `dt` given, the joint's next speed must also let it stop before the limit at
    b = brake_fraction · (tau_max − |h|) / M_jj (rad/s², the joint's own torque-limited deceleration at this
    state, its coupling left to the fraction): v + a dt ≤ sqrt(2 b (q_max − θ − v dt)), and the mirror below
    (Del Prete 2018's viability bound). Without it a fast joint near its limit asks for more deceleration than
    its torque gives (with rotor inertia a heavy last joint does) and the QP is infeasible. Continuous joints
    (±inf limits) get ±QP_NO_BOUND.
    """

    name: ClassVar[str] = "position_limit"
    block: ClassVar[str] = "a"
    q_min: np.ndarray  # (nv,) rad, −inf for a continuous joint
    q_max: np.ndarray  # (nv,) rad, +inf for a continuous joint
    horizon: float  # s, T
    tau_max: np.ndarray | None = None  # (nv,) N m: with dt, the viability bound is on
    dt: float = 0.0  # s, control period
    brake_fraction: float = 0.5

    def __post_init__(self) -> None:
        _as_floats(self, "q_min", "q_max")
        if self.tau_max is not None:
            _as_floats(self, "tau_max")

    @property
    def nv(self) -> int:
        return self.q_min.size

    @functools.cached_property
    def unbounded(self) -> bool:
        return not bool((np.isfinite(self.q_min) & np.isfinite(self.q_max)).all())

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return the acceleration bounds (rad/s²) keeping θ inside [q_min, q_max] over the horizon."""
        T = self.horizon
        free = state.theta + state.v * T
        lo, hi = 2.0 * (self.q_min - free) / T**2, 2.0 * (self.q_max - free) / T**2
        if self.tau_max is None or not self.dt > 0:
            return lo, hi
        dt, v = self.dt, state.v
        capability = np.maximum(self.tau_max - np.abs(state.h), 0.0) / np.diag(state.M)
        b = self.brake_fraction * capability
        nxt = state.theta + v * dt
        with np.errstate(invalid="ignore"):  # continuous joints: inf − inf
            up = np.sqrt(2.0 * b * np.maximum(self.q_max - nxt, 0.0))
            down = np.sqrt(2.0 * b * np.maximum(nxt - self.q_min, 0.0))
        hi = np.minimum(hi, np.where(np.isfinite(self.q_max), (up - v) / dt, np.inf))
        lo = np.maximum(lo, np.where(np.isfinite(self.q_min), (-down - v) / dt, -np.inf))
        # never ask a joint for more than its torque can do: past viability (coupling) it brakes at full capability
        # and may overshoot its range, which the episode counts (`joint_limit_violations`)
        return np.minimum(lo, capability), np.maximum(hi, -capability)


@dataclass(frozen=True, eq=False)
class JointVelocityLimit(BoxLimit):
    """Joint speed at the next tick, |v + a dt| ≤ v_max: (−v_max − v)/dt ≤ a ≤ (v_max − v)/dt, rad/s²."""

    name: ClassVar[str] = "velocity_limit"
    block: ClassVar[str] = "a"
    v_max: np.ndarray  # (nv,) rad/s
    dt: float  # s, control period

    def __post_init__(self) -> None:
        _as_floats(self, "v_max")

    @property
    def nv(self) -> int:
        return self.v_max.size

    def bounds(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return the acceleration bounds, rad/s²."""
        return (-self.v_max - state.v) / self.dt, (self.v_max - state.v) / self.dt


@dataclass(frozen=True)
class EnergyLimit:
    """ISO/TS 15066 energy at a robot point: ½ m_u (uᵀ v_p⁺)² ≤ E_max one tick ahead.

    With v_p⁺ = J_p (v + a dt) + J̇_p v dt (the point velocity one tick ahead,
    first order), the quadratic bound on the scalar s = uᵀ v_p⁺ is exactly the
    two linear bounds |s| ≤ sqrt(2 E_max / m_u): no linearisation error beyond
    the one-tick prediction. Rows, in m/s:
    ±dt uᵀJ_p a ≤ sqrt(2 E_max / m_u) ∓ uᵀ(J_p v + J̇_p v dt).
    Without a bound this tick the rows read 0 ≤ QP_NO_BOUND.
    """

    name: ClassVar[str] = "energy_limit"
    rows: ClassVar[int] = 2
    nv: int
    dt: float  # s, control period

    def evaluate(self, state: ControlState, energy: EnergyBound | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return this tick's (G, h) of G x ≤ h (2 × 2nv, 2), m/s."""
        G = np.zeros((2, 2 * self.nv))
        if not isinstance(energy, EnergyBound):
            return G, np.full(2, QP_NO_BOUND)
        row = self.dt * (energy.u @ energy.J_p)
        G[0, : self.nv], G[1, : self.nv] = row, -row
        free = float(energy.u @ (energy.J_p @ state.v + energy.drift * self.dt))
        s = energy.speed_limit
        return G, np.array([s - free, s + free])

    @staticmethod
    def excess(evaluated: tuple[np.ndarray, np.ndarray], x: np.ndarray) -> float:
        """Return the largest violation max(G x − h) (≤ 0 when the rows hold), m/s²."""
        G, h = evaluated
        return float((G @ x - h).max())


@dataclass(frozen=True)
class EnergyRows:
    """ISO/TS 15066 energy at the worst contact pairs of a moving task: `rows` one-sided rows G_a a ≤ h, m/s².

    Row i is w_i a ≤ h_i with w_i = u_iᵀ J_p,i: the predicted closing speed of pair i one tick ahead stays
    within its allowed speed (`mpc_mass.safety.layer.qp_rows` builds them; the rows are divided by dt so that their
    scale is the other rows' one). Unused rows read 0 ≤ QP_NO_BOUND.
    The bound is passed as `energy` (an object with `G_a` (r, nv) and `h` (r,), r ≤ rows).
    """

    name: ClassVar[str] = "energy_rows"
    nv: int
    rows: int

    def evaluate(self, state: ControlState, energy=None) -> tuple[np.ndarray, np.ndarray]:
        """Return this tick's (G, h) of G x ≤ h (rows × 2nv, rows), m/s²."""
        G, h = np.zeros((self.rows, 2 * self.nv)), np.full(self.rows, QP_NO_BOUND)
        if energy is None or not hasattr(energy, "G_a"):
            return G, h
        n = len(energy.h)
        G[:n, : self.nv], h[:n] = energy.G_a, energy.h
        return G, h

    @staticmethod
    def excess(evaluated: tuple[np.ndarray, np.ndarray], x: np.ndarray) -> float:
        """Return the largest violation max(G x − h) (≤ 0 when the rows hold), m/s²."""
        G, h = evaluated
        return float((G @ x - h).max())
