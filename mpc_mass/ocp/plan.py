"""A planned joint trajectory: what an OCP's solution hands a posture generator to follow."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Plan:
    """A planned joint trajectory from time t0 (s): per-DoF angles θ and v at N+1 knots dt apart, a on N intervals."""

    t0: float
    dt: float
    theta: np.ndarray  # (N+1)×nv, rad
    v: np.ndarray  # (N+1)×nv, rad/s
    a: np.ndarray  # N×nv, rad/s²

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (θ rad, v rad/s) at time t (s), exact for the double integrator inside the horizon, at rest beyond."""
        s = t - self.t0
        n = len(self.a)
        if s >= n * self.dt:
            return self.theta[-1], np.zeros_like(self.v[-1])
        k = max(0, min(n - 1, int(s // self.dt)))
        r = s - k * self.dt
        return (self.theta[k] + self.v[k] * r + 0.5 * self.a[k] * r * r, self.v[k] + self.a[k] * r)
