"""The sensor: what the robot perceives of a moving human at time t (the state at t - latency, seeded noise, dropouts).

World frame, SI units (m, rad, s); see `mpc_mass.human`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from mpc_mass.human.body import HumanBody
from mpc_mass.human.common import Pose, check_positive, check_seed, wrap
from mpc_mass.human.motions import Motion
from mpc_mass.human.perception import PerceivedHuman
from mpc_mass.human.posing import body_and_velocities, body_at, end_velocities, is_articulated
from mpc_mass.human.recordings import Recorded
from mpc_mass.model.capsules import CapsuleSet


def _standard_normal(seed: int, tick: int, size: int | tuple[int, ...]) -> np.ndarray:
    """Return standard normal samples, a pure function of (seed, tick)."""
    key = 2 * tick if tick >= 0 else -2 * tick - 1
    return np.random.default_rng((int(seed), key)).standard_normal(size)


DROPOUT_MAX_S = 0.5  # s, the longest dropout a `Sensor` accepts
DROPOUT_WINDOW_S = 1.0  # s of sensed time per independent draw of dropouts (> DROPOUT_MAX_S)


@lru_cache(maxsize=64)
def _window_dropouts(seed: int, window: int, rate_hz: float, max_s: float) -> tuple[tuple[float, float], ...]:
    """Return the dropouts (start s, end s) starting in sensed-time window `window`, a pure function of its arguments.

    Their count is Poisson(rate_hz · DROPOUT_WINDOW_S), their starts uniform in the window, their durations
    uniform in (0, max_s]; sorted by start.
    """
    key = 2 * window if window >= 0 else -2 * window - 1
    rng = np.random.default_rng((int(seed), key, 0xD809))  # a stream of its own: not the noise's (seed, tick)
    n = int(rng.poisson(rate_hz * DROPOUT_WINDOW_S))
    starts = (window + rng.uniform(0.0, 1.0, n)) * DROPOUT_WINDOW_S
    durations = max_s * (1.0 - rng.uniform(0.0, 1.0, n))  # (0, max_s]
    order = np.argsort(starts, kind="stable")
    return tuple((float(starts[i]), float(starts[i] + durations[i])) for i in order)


@dataclass(frozen=True)
class Sensor:
    """What the robot perceives of a moving human at time t: the state at t - latency (s), plus seeded noise.

    Noise (off by default): Gaussian, std `noise_std` (m) on x and y and
    `yaw_noise_std` (rad) on yaw of the pose, or `noise_std` (m) per coordinate of
    every point of a recorded cloud. It is drawn afresh every `period` (s) of
    sensed time t - latency, as a pure function of (seed, that sample index):
    ``Sensor(latency=L).pose(t) == Sensor(latency=0).pose(t - L)``.

    Dropouts (off by default): on average `dropout_rate_hz` dropouts per second of sensed time, each lasting a
    duration drawn uniformly in (0, `dropout_max_s`] (at most `DROPOUT_MAX_S`), seeded, a pure function of
    (seed, sensed time) like the noise (their own stream, windows of `DROPOUT_WINDOW_S`); `dropout_gaps` adds
    scripted ones, (start, end) in sensed time (s). During a dropout [start, end) no new frame arrives: the frame
    of sensed time `start` is held, pose, noise, capsules, point cloud and velocity alike; overlapping dropouts
    make one gap, held from its first start. `dropouts(t0, t1)` lists the gaps.
    """

    motion: Motion
    body: HumanBody = field(default_factory=HumanBody.adult)
    latency: float = 0.0
    noise_std: float = 0.0
    yaw_noise_std: float = 0.0
    seed: int = 0
    period: float = 1e-3
    dropout_rate_hz: float = 0.0
    dropout_max_s: float = 0.0
    dropout_gaps: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        check_positive(self, "latency", "noise_std", "yaw_noise_std", "dropout_rate_hz", "dropout_max_s",
                       allow_zero=True)
        check_positive(self, "period")
        check_seed(self)
        if self.dropout_max_s > DROPOUT_MAX_S:
            raise ValueError(f"Sensor.dropout_max_s must be at most {DROPOUT_MAX_S} s, got {self.dropout_max_s!r}")
        if self.dropout_rate_hz > 0.0 and self.dropout_max_s == 0.0:
            raise ValueError(f"Sensor.dropout_rate_hz is {self.dropout_rate_hz!r} Hz but dropout_max_s is 0: "
                             f"give the longest dropout (0, {DROPOUT_MAX_S}] s, or set the rate to 0")
        gaps = tuple((float(a), float(b)) for a, b in self.dropout_gaps)
        for a, b in gaps:
            if not (math.isfinite(a) and math.isfinite(b) and b > a):
                raise ValueError(f"Sensor.dropout_gaps: each gap must be finite (start, end) with end > start, "
                                 f"got {(a, b)!r}")
        object.__setattr__(self, "dropout_gaps", tuple(sorted(gaps)))
        # how far back a dropout holding a given sensed time may start (s)
        object.__setattr__(self, "_longest", max([DROPOUT_MAX_S] + [b - a for a, b in gaps]))

    @property
    def perfect(self) -> bool:
        """Return whether this sensor perceives the true human: no latency, noise or dropouts."""
        return self.latency == 0.0 and self.noise_std == 0.0 and self.yaw_noise_std == 0.0 and not self.drops

    @property
    def drops(self) -> bool:
        """Return whether this sensor has dropouts (random or scripted)."""
        return self.dropout_rate_hz > 0.0 or bool(self.dropout_gaps)

    def _gaps_starting_in(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """Return the dropouts (start, end) (s, sensed time) whose start is in [t0, t1], unmerged, sorted."""
        gaps = [g for g in self.dropout_gaps if t0 <= g[0] <= t1]
        if self.dropout_rate_hz > 0.0:
            w0, w1 = math.floor(t0 / DROPOUT_WINDOW_S), math.floor(t1 / DROPOUT_WINDOW_S)
            for w in range(w0, w1 + 1):
                gaps += [g for g in _window_dropouts(self.seed, w, self.dropout_rate_hz, self.dropout_max_s)
                         if t0 <= g[0] <= t1]
        return sorted(gaps)

    def _held(self, ts: float) -> float:
        """Return the sensed time (s) of the frame delivered at sensed time ts: ts, or the start of its gap."""
        if not self.drops:
            return ts
        held = ts
        while True:  # back through overlapping dropouts to the first start of the gap that holds `held`
            earlier = [a for a, b in self._gaps_starting_in(held - self._longest, held) if a < held < b]
            if not earlier:
                return held
            held = min(earlier)

    def dropouts(self, t0: float, t1: float) -> list[tuple[float, float]]:
        """Return the gaps (start, end) (s, sensed time) meeting [t0, t1), overlapping dropouts merged, sorted."""
        merged: list[list[float]] = []
        # a dropout starting before the gap holding t0 ends before it (else it would be part of it)
        for a, b in self._gaps_starting_in(self._held(t0), t1):
            if merged and a < merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        return [(a, b) for a, b in merged if b > t0 and a < t1]

    def sensed_time(self, t: float) -> float:
        """Return the sensed time (s) of the frame perceived at time t: t - latency, or its dropout's start."""
        return self._held(t - self.latency)

    def _tick(self, t_sensed: float) -> int:
        """Return the noise sample index of sensed time t_sensed (s)."""
        return math.floor(t_sensed / self.period + 1e-9)

    def pose(self, t: float) -> Pose:
        """Return the perceived world pose (x m, y m, yaw rad) at time t (s)."""
        ts = self.sensed_time(t)
        x, y, yaw = self.motion.pose(ts)
        if self.noise_std > 0.0 or self.yaw_noise_std > 0.0:
            n = _standard_normal(self.seed, self._tick(ts), 3)
            x, y, yaw = x + self.noise_std * n[0], y + self.noise_std * n[1], wrap(yaw + self.yaw_noise_std * n[2])
        return (float(x), float(y), float(yaw))

    def capsules(self, t: float) -> CapsuleSet:
        """Return the perceived human capsules (world frame, m) at time t (s): `body_at` the sensed time, noisy.

        Rigid motions: exactly ``body.in_world(self.pose(t))``. Articulated motions: the posed body at the sensed
        time, moved rigidly by the pose noise (turned by the yaw noise about the body-frame origin, then shifted).
        """
        if not is_articulated(self.motion):
            return self.body.in_world(self.pose(t))
        ts = self.sensed_time(t)
        return self._moved_by_noise(body_at(self.body, self.motion, ts), ts)

    def _moved_by_noise(self, caps: CapsuleSet, ts: float) -> CapsuleSet:
        """Return an articulated body's capsules at sensed time ts (s) moved rigidly by that frame's pose noise."""
        if self.noise_std > 0.0 or self.yaw_noise_std > 0.0:
            n = _standard_normal(self.seed, self._tick(ts), 3)
            x, y, _ = self.motion.pose(ts)
            c, s = math.cos(self.yaw_noise_std * n[2]), math.sin(self.yaw_noise_std * n[2])
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            origin = np.array([x, y, 0.0])
            caps = caps.transformed(rot, origin + self.noise_std * np.array([n[0], n[1], 0.0]) - rot @ origin)
        return caps

    def velocity(self, t: float) -> np.ndarray:
        """Return the perceived body velocity (3,) (m/s, world, horizontal) at time t (s), without noise (held in a
        dropout: the held frame's)."""
        vx, vy = self.motion.velocity(self.sensed_time(t))
        return np.array([vx, vy, 0.0])

    def end_velocities(self, t: float) -> np.ndarray:
        """Return the perceived (K, 2, 3) capsule end velocities (m/s, world) at t (s): `end_velocities` of the
        frame at the sensed time, without noise (held in a dropout: the held frame's)."""
        return end_velocities(self.body, self.motion, self.sensed_time(t))

    def perceived(self, t: float) -> PerceivedHuman:
        """Return what the robot perceives at time t (s): a point-cloud recording's cloud, else the capsules
        (`capsules`) with their end velocities (`end_velocities`)."""
        if isinstance(self.motion, Recorded) and self.motion.kind == "points":
            return PerceivedHuman(points=self.points(t))
        if not is_articulated(self.motion):
            ts = self.sensed_time(t)
            clean = self.body.in_world(self.motion.pose(ts))  # the velocities' frame: the sensed pose without noise
            noisy = self.noise_std > 0.0 or self.yaw_noise_std > 0.0
            caps = self.capsules(t) if noisy else clean
            return PerceivedHuman(capsules=caps, end_velocities=end_velocities(self.body, self.motion, ts, clean))
        ts = self.sensed_time(t)
        caps, velocities = body_and_velocities(self.body, self.motion, ts)
        return PerceivedHuman(capsules=self._moved_by_noise(caps, ts), end_velocities=velocities)

    def points(self, t: float) -> np.ndarray:
        """Return the perceived point cloud (N, 3) (m, world) at time t (s) for a point-cloud `Recorded` motion."""
        ts = self.sensed_time(t)
        pts = self.motion.points_at(ts)
        if self.noise_std > 0.0:
            pts = pts + self.noise_std * _standard_normal(self.seed, self._tick(ts), pts.shape)
        return pts
