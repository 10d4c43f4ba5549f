"""The sensor: what the robot perceives of a moving human at time t (the state at t - latency, seeded noise).

World frame, SI units (m, rad, s); see `mpc_mass.human`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mpc_mass.capsules import CapsuleSet
from mpc_mass.human.body import HumanBody
from mpc_mass.human.common import Pose, check_positive, check_seed, wrap
from mpc_mass.human.motions import Motion
from mpc_mass.human.perception import PerceivedHuman
from mpc_mass.human.recordings import Recorded


def _standard_normal(seed: int, tick: int, size: int | tuple[int, ...]) -> np.ndarray:
    """Return standard normal samples, a pure function of (seed, tick)."""
    key = 2 * tick if tick >= 0 else -2 * tick - 1
    return np.random.default_rng((int(seed), key)).standard_normal(size)


@dataclass(frozen=True)
class Sensor:
    """What the robot perceives of a moving human at time t: the state at t - latency (s), plus seeded noise.

    Noise (off by default): Gaussian, std `noise_std` (m) on x and y and
    `yaw_noise_std` (rad) on yaw of the pose, or `noise_std` (m) per coordinate of
    every point of a recorded cloud. It is drawn afresh every `period` (s) of
    sensed time t - latency, as a pure function of (seed, that sample index):
    ``Sensor(latency=L).pose(t) == Sensor(latency=0).pose(t - L)``.
    """

    motion: Motion
    body: HumanBody = field(default_factory=HumanBody.adult)
    latency: float = 0.0
    noise_std: float = 0.0
    yaw_noise_std: float = 0.0
    seed: int = 0
    period: float = 1e-3

    def __post_init__(self) -> None:
        check_positive(self, "latency", "noise_std", "yaw_noise_std", allow_zero=True)
        check_positive(self, "period")
        check_seed(self)

    def _tick(self, t_sensed: float) -> int:
        """Return the noise sample index of sensed time t_sensed (s)."""
        return math.floor(t_sensed / self.period + 1e-9)

    def pose(self, t: float) -> Pose:
        """Return the perceived world pose (x m, y m, yaw rad) at time t (s)."""
        ts = t - self.latency
        x, y, yaw = self.motion.pose(ts)
        if self.noise_std > 0.0 or self.yaw_noise_std > 0.0:
            n = _standard_normal(self.seed, self._tick(ts), 3)
            x, y, yaw = x + self.noise_std * n[0], y + self.noise_std * n[1], wrap(yaw + self.yaw_noise_std * n[2])
        return (float(x), float(y), float(yaw))

    def capsules(self, t: float) -> CapsuleSet:
        """Return the perceived human capsules (world frame, m) at time t (s)."""
        return self.body.in_world(self.pose(t))

    def velocity(self, t: float) -> np.ndarray:
        """Return the perceived body velocity (3,) (m/s, world, horizontal) at time t (s), without noise."""
        vx, vy = self.motion.velocity(t - self.latency)
        return np.array([vx, vy, 0.0])

    def perceived(self, t: float) -> PerceivedHuman:
        """Return what the robot perceives at time t (s): a point-cloud recording's cloud, else the capsules."""
        if isinstance(self.motion, Recorded) and self.motion.kind == "points":
            return PerceivedHuman(points=self.points(t))
        return PerceivedHuman(capsules=self.capsules(t))

    def points(self, t: float) -> np.ndarray:
        """Return the perceived point cloud (N, 3) (m, world) at time t (s) for a point-cloud `Recorded` motion."""
        ts = t - self.latency
        pts = self.motion.points_at(ts)
        if self.noise_std > 0.0:
            pts = pts + self.noise_std * _standard_normal(self.seed, self._tick(ts), pts.shape)
        return pts
