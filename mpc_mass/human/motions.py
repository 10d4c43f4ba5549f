"""Scripted human motions (`Circle`, `Approach`, `RandomWalk`) and `make_motion`, which also builds the
shared-work motions (`StandAndReach`, `WalkPast`, articulated: `mpc_mass.human.shared_work`) and `Recorded`.

Every motion is a frozen dataclass with ``pose(t) -> (x, y, yaw)`` and
``velocity(t) -> (vx, vy)`` (world, m, rad, m/s), a pure function of t and the
parameters (and seed). `Circle` and `Approach` face the robot base;
`RandomWalk` faces its walking direction; `Recorded` uses the recorded yaw.

Poses are ``(x, y, yaw)`` of the body frame in the world (m, rad; see
`mpc_mass.human`); distances are horizontal, from the world origin (the robot base).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np

from mpc_mass.human.bvh import BVH_OPTIONS, read_bvh
from mpc_mass.human.common import Pose, check_positive, check_seed, wrap
from mpc_mass.human.recordings import Recorded, RecordingError
from mpc_mass.human.shared_work import StandAndReach, WalkPast


class Motion(Protocol):
    """Anything with a world pose (x, y, yaw) and horizontal velocity (vx, vy) as functions of time (s)."""

    def pose(self, t: float) -> Pose: ...

    def velocity(self, t: float) -> tuple[float, float]: ...


@dataclass(frozen=True)
class Circle:
    """Walk around the robot base on a circle of `radius` (m) at `speed` (m/s), facing the base; phase0 in rad."""

    radius: float = 1.2
    speed: float = 0.3
    phase0: float = 0.0
    clockwise: bool = False

    def __post_init__(self) -> None:
        check_positive(self, "radius")
        check_positive(self, "speed", allow_zero=True)

    @property
    def angular_speed(self) -> float:
        """Return the signed angular speed about world z (rad/s): speed / radius, negative if clockwise."""
        return (-1.0 if self.clockwise else 1.0) * self.speed / self.radius

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s)."""
        phi = self.phase0 + self.angular_speed * t
        return (self.radius * math.cos(phi), self.radius * math.sin(phi), wrap(phi + math.pi))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at time t (s)."""
        phi = self.phase0 + self.angular_speed * t
        w = self.angular_speed * self.radius
        return (-w * math.sin(phi), w * math.cos(phi))

    def yaw_rate(self, t: float) -> float:
        """Return the yaw rate (rad/s) about world z at time t (s): the angular speed (it faces the base)."""
        return self.angular_speed


@dataclass(frozen=True)
class Approach:
    """Walk toward the base along `bearing` (rad) from start_ to stop_distance (m), dwell (s), walk back; repeat.

    The person faces the base throughout (walks back facing it). Periodic in t with
    period 2 (start - stop) / speed + dwell; the cycle starts at start_distance at t = 0.
    """

    start_distance: float = 2.0
    stop_distance: float = 0.6
    speed: float = 0.5
    dwell: float = 2.0
    bearing: float = 0.0

    def __post_init__(self) -> None:
        check_positive(self, "stop_distance", "speed")
        check_positive(self, "dwell", allow_zero=True)
        if not (math.isfinite(self.start_distance) and self.start_distance > self.stop_distance):
            raise ValueError(
                f"Approach.start_distance must exceed stop_distance={self.stop_distance}, got {self.start_distance!r}"
            )

    @property
    def period(self) -> float:
        """Return the duration (s) of one walk-in, dwell, walk-out cycle."""
        return 2.0 * (self.start_distance - self.stop_distance) / self.speed + self.dwell

    def _radial(self, t: float) -> tuple[float, float]:
        """Return (distance m, radial speed m/s) of the body origin from the base at time t (s)."""
        walk = (self.start_distance - self.stop_distance) / self.speed
        tau = t % self.period
        if tau < walk:
            return self.start_distance - self.speed * tau, -self.speed
        if tau < walk + self.dwell:
            return self.stop_distance, 0.0
        return self.stop_distance + self.speed * (tau - walk - self.dwell), self.speed

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s)."""
        r, _ = self._radial(t)
        return (r * math.cos(self.bearing), r * math.sin(self.bearing), wrap(self.bearing + math.pi))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at time t (s)."""
        _, v = self._radial(t)
        return (v * math.cos(self.bearing), v * math.sin(self.bearing))

    def yaw_rate(self, t: float) -> float:
        """Return the yaw rate (rad/s) at time t (s): 0, it always faces the base along its bearing."""
        return 0.0


@dataclass(frozen=True)
class RandomWalk:
    """Smooth seeded random walk in the annulus r_min <= r <= r_max (m) around the base at `speed` (m/s).

    It faces where it walks. A unicycle walker: constant speed, heading driven by an Ornstein-Uhlenbeck turn
    rate (stationary std `turn_std` rad/s, correlation time `turn_time` s) plus a
    steering term that, within `margin` = min(0.3 m, a quarter of the annulus width)
    of a bound, turns the walker toward the wall tangent and away from the wall; a
    step that would still leave the annulus is projected back onto it. The path is
    integrated once at `dt` (s) from `seed` over [0, duration] and sampled by linear
    interpolation of (r, phi, yaw) in polar coordinates, so r stays within the bounds
    at every t; yaw is the heading (continuous), velocity the derivative of the
    interpolated path. Before t = 0 / after `duration` the first / last pose is held
    (velocity zero).
    """

    seed: int = 0
    r_min: float = 0.6
    r_max: float = 2.0
    speed: float = 0.4
    duration: float = 600.0
    turn_std: float = 0.5
    turn_time: float = 2.0
    dt: float = 0.05
    samples: np.ndarray = field(init=False, repr=False, compare=False)  # (N, 3): r, phi, yaw (unwrapped)

    def __post_init__(self) -> None:
        check_seed(self)
        check_positive(self, "r_min", "speed", "duration", "turn_time", "dt")
        check_positive(self, "turn_std", allow_zero=True)
        if not (math.isfinite(self.r_max) and self.r_max > self.r_min):
            raise ValueError(f"RandomWalk.r_max must exceed r_min={self.r_min}, got {self.r_max!r}")
        samples = _unicycle_walk(self)
        samples.setflags(write=False)
        object.__setattr__(self, "samples", samples)

    def _state(self, t: float) -> tuple[float, float, float, float, float]:
        """Return (x, y, yaw, vx, vy) at time t (s), world frame, m, rad (unwrapped) and m/s."""
        last = len(self.samples) - 1
        u = min(max(t / self.dt, 0.0), float(last))
        k = min(int(u), last - 1)
        a = u - k
        (r0, p0, y0), (r1, p1, y1) = self.samples[k], self.samples[k + 1]
        r, phi, yaw = r0 + a * (r1 - r0), p0 + a * (p1 - p0), y0 + a * (y1 - y0)
        c, s = math.cos(phi), math.sin(phi)
        if t < 0.0 or t > last * self.dt:
            return r * c, r * s, yaw, 0.0, 0.0
        dr, dphi = (r1 - r0) / self.dt, (p1 - p0) / self.dt
        return r * c, r * s, yaw, dr * c - r * dphi * s, dr * s + r * dphi * c

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s)."""
        x, y, yaw, _, _ = self._state(t)
        return (float(x), float(y), wrap(float(yaw)))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at time t (s)."""
        _, _, _, vx, vy = self._state(t)
        return (float(vx), float(vy))


def _unicycle_walk(w: RandomWalk) -> np.ndarray:
    """Return the (N, 3) samples (r m, phi rad, yaw rad; phi and yaw unwrapped) of `w`'s walk every w.dt s."""
    n = int(math.ceil(w.duration / w.dt))
    rng = np.random.default_rng(w.seed)
    margin = min(0.3, 0.25 * (w.r_max - w.r_min))
    r = rng.uniform(w.r_min + margin, w.r_max - margin)
    phi, yaw = rng.uniform(-math.pi, math.pi, 2)
    noise = (w.turn_std * math.sqrt(2.0 * w.dt / w.turn_time)) * rng.standard_normal(n)
    decay, gain, step = w.dt / w.turn_time, 4.0, w.speed * w.dt
    omega = 0.0
    out = np.empty((n + 1, 3))
    for k in range(n):
        out[k] = r, phi, yaw
        outer, inner = r - (w.r_max - margin), (w.r_min + margin) - r
        steer = 0.0
        if outer > 0.0 or inner > 0.0:
            closeness = min(max(outer, inner) / margin, 1.0)
            tangent = phi + (math.pi / 2 if math.cos(yaw - phi - math.pi / 2) >= 0.0 else -math.pi / 2)
            away = phi + math.pi if outer > 0.0 else phi
            target = tangent + 0.5 * closeness * wrap(away - tangent)
            steer = gain * closeness * wrap(target - yaw)
        omega += -decay * omega + noise[k]
        yaw += (omega + steer) * w.dt
        x, y = r * math.cos(phi) + step * math.cos(yaw), r * math.sin(phi) + step * math.sin(yaw)
        r = min(max(math.hypot(x, y), w.r_min), w.r_max)
        phi += wrap(math.atan2(y, x) - phi)
    out[n] = r, phi, yaw
    return out


def load_recording(path: str | Path, **options: Any) -> Recorded:
    """Return the recording in a .npz/.csv file (no options) or a .bvh file (the options of `read_bvh`)."""
    p = Path(path)
    if p.suffix.lower() == ".bvh":
        return read_bvh(p, **options)
    if options:
        raise RecordingError(f"{p}: key(s) {', '.join(map(repr, sorted(options)))} apply to .bvh recordings only "
                             f"({', '.join(BVH_OPTIONS)}); a {p.suffix or 'suffix-less'} file takes 'path' alone")
    return Recorded.from_file(p)


_MOTIONS: Mapping[str, Any] = MappingProxyType({
    "circle": Circle,
    "approach": Approach,
    "random_walk": RandomWalk,
    "stand_and_reach": StandAndReach,
    "walk_past": WalkPast,
    "recorded": load_recording,
})


def make_motion(kind: str, **params: Any) -> Motion:
    """Return the motion of `kind` (circle, approach, random_walk, stand_and_reach, walk_past, recorded(path=...)).

    ``recorded`` takes ``path`` (.npz, .csv or .bvh) and, for a .bvh file, the options of `read_bvh`.
    """
    if kind not in _MOTIONS:
        raise ValueError(f"unknown motion kind {kind!r}; valid kinds: {', '.join(_MOTIONS)}")
    factory = _MOTIONS[kind]
    valid = [f.name for f in dataclasses.fields(factory) if f.init] if dataclasses.is_dataclass(factory) else [
        "path", *BVH_OPTIONS]
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(
            f"motion {kind!r} has no parameter(s) {', '.join(unknown)}; its parameters: {', '.join(valid)}"
        )
    return factory(**params)
