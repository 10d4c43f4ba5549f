"""Shared-work motions on the articulated body: `StandAndReach` (one arm reaches in, periodically), `WalkPast`.

Both are frozen dataclasses with ``pose(t)``, ``velocity(t)``, ``yaw_rate(t)`` (the body frame: world m, rad,
m/s, rad/s) and ``limb_angles(t)``, the (4, 3) limb angles of `mpc_mass.human.skeleton` (rad; rows left_arm,
right_arm, left_leg, right_leg; columns azimuth, flexion, bend), pure functions of t and the parameters.
`mpc_mass.human.body_at` poses the body from them. Angles in rad, lengths in m, times in s. `reach_toward`
gives the (azimuth, elevation) that aim a reach at a world point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpc_mass.human.body import _FOREARM_TILT, REFERENCE_HEIGHT, HumanBody
from mpc_mass.human.common import KEYPOINTS, Pose, check_positive, wrap

_ARMS = {"left": 0, "right": 1}
MODES = ("back_and_forth", "repeat")


@dataclass(frozen=True)
class StandAndReach:
    """Stand at (x, y) facing `yaw` and reach into the shared space with one arm, every `period` s.

    Parameters: `x`, `y` (m), `yaw` (rad; None: face the robot base), `arm` ("left" or "right"),
    `azimuth` (rad, the reach direction about the vertical from straight ahead, positive to the person's left),
    `elevation` (rad, above the horizontal), `reach_time` (s, hanging to fully reached, and the same back),
    `hold` (s at full reach), `period` (s, >= 2 reach_time + hold; the arm hangs for the rest), `phase` (s: the
    motion at t is the cycle's at t + phase; a cycle starts reaching out at time 0).

    The reach: a fraction r(t) rising 0 -> 1 as (1 - cos(pi tau / reach_time)) / 2 over the reach-out, 1 while
    held, falling the same way back. The reaching arm's angles are r times (azimuth, pi/2 + elevation,
    -FOREARM_TILT): at full reach the arm is straight (elbow extended) and points from the shoulder along
    (azimuth, elevation); at r = 0 it hangs as `HumanBody.adult` (the rest body). The rest of the body stands.
    """

    x: float = 1.0
    y: float = 0.0
    yaw: float | None = None
    arm: str = "right"
    azimuth: float = 0.0
    elevation: float = 0.0
    reach_time: float = 0.8
    hold: float = 0.4
    period: float = 4.0
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.arm not in _ARMS:
            raise ValueError(f"StandAndReach.arm must be one of {', '.join(_ARMS)}, got {self.arm!r}")
        check_positive(self, "reach_time", "period")
        check_positive(self, "hold", allow_zero=True)
        for name in ("x", "y", "azimuth", "elevation", "phase"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"StandAndReach.{name} must be finite, got {getattr(self, name)!r}")
        if not abs(self.elevation) < math.pi / 2:
            raise ValueError(f"StandAndReach.elevation must be in (-pi/2, pi/2) rad, got {self.elevation!r}")
        if self.period < 2.0 * self.reach_time + self.hold:
            raise ValueError(
                f"StandAndReach.period={self.period!r} must be >= 2 reach_time + hold = "
                f"{2.0 * self.reach_time + self.hold!r}"
            )
        if self.yaw is not None and not math.isfinite(self.yaw):
            raise ValueError(f"StandAndReach.yaw must be finite or omitted, got {self.yaw!r}")

    @property
    def articulated(self) -> bool:
        """Return True: this motion poses the limbs."""
        return True

    def reach(self, t: float) -> float:
        """Return the reach fraction r in [0, 1] at time t (s) (class docstring)."""
        tau = (t + self.phase) % self.period
        out, back = self.reach_time, self.reach_time + self.hold
        if tau < out:
            return 0.5 * (1.0 - math.cos(math.pi * tau / self.reach_time))
        if tau < back:
            return 1.0
        if tau < back + self.reach_time:
            return 0.5 * (1.0 + math.cos(math.pi * (tau - back) / self.reach_time))
        return 0.0

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s): fixed."""
        yaw = math.atan2(-self.y, -self.x) if self.yaw is None else self.yaw
        return (float(self.x), float(self.y), wrap(float(yaw)))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the body-frame origin's world velocity (vx, vy) in m/s: zero (it stands)."""
        return (0.0, 0.0)

    def yaw_rate(self, t: float) -> float:
        """Return the yaw rate (rad/s): zero."""
        return 0.0

    def limb_angles(self, t: float) -> np.ndarray:
        """Return the (4, 3) limb angles (rad) at time t (s): the reaching arm's, zero elsewhere."""
        r = self.reach(t)
        angles = np.zeros((4, 3))
        angles[_ARMS[self.arm]] = (r * self.azimuth, r * (0.5 * math.pi + self.elevation), -r * _FOREARM_TILT)
        return angles


def reach_toward(target: tuple[float, float, float], x: float, y: float, yaw: float | None = None,
                 arm: str = "right", height: float = REFERENCE_HEIGHT) -> tuple[float, float]:
    """Return (azimuth, elevation) (rad) that point a `StandAndReach` arm from its shoulder at a world `target` (m).

    The shoulder is `HumanBody.adult(height)`'s, the person standing at (x, y) facing `yaw` (None: the base). At
    full reach the straight arm points along the returned direction; the hand reaches the target only if it is
    within the arm's length (about 0.40 height from the shoulder to the hand capsule's axis end).
    """
    if arm not in _ARMS:
        raise ValueError(f"arm must be one of {', '.join(_ARMS)}, got {arm!r}")
    heading = math.atan2(-y, -x) if yaw is None else yaw
    c, s = math.cos(heading), math.sin(heading)
    sk = HumanBody.adult(height).skeleton
    sh = sk.rest_keypoints[KEYPOINTS.index(f"{arm}_shoulder")]
    dx, dy = float(target[0]) - x, float(target[1]) - y  # to the body frame
    d = np.array([c * dx + s * dy, -s * dx + c * dy, float(target[2])]) - sh
    if float(np.hypot(d[0], d[1])) < 1e-9:
        raise ValueError(f"target {tuple(target)} is straight above or below the shoulder: no reach direction")
    return math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1]))


@dataclass(frozen=True)
class WalkPast:
    """Walk along a straight line past the robot base at `speed` (m/s), the line `closest_distance` m from the base.

    Parameters: `closest_distance` (m, horizontal, from the base to the line of the body-frame origin; reached
    mid-line), `bearing` (rad, the direction from the base to that closest point), `half_length` (m, the walk
    runs from -half_length to +half_length along the line, measured from the closest point; the direction of
    travel is the bearing plus pi/2 on the way out), `speed` (m/s), `mode` ("back_and_forth": turns round on the
    spot at each end, yaw turning by +pi at a constant rate over `turn_time` s; "repeat": walks the line again
    from its start, jumping back), `phase` (s: the motion at t is the cycle's at t + phase; a cycle starts at the
    line's start, walking out), `swing` (rad, the amplitude of the arm and leg swing; 0 walks rigidly),
    `step_length` (m per step; rounded so that each leg of the walk is a whole number of steps, which keeps the
    limbs continuous where the walker turns round).

    The walker faces where it walks. Gait: hip flexion +-swing sin(pi s / step_length) with s the distance walked
    in this leg of the walk (left leg forward first), the arms swinging opposite to the legs with the same
    amplitude, and the elbows and knees as at rest; the limbs hold still while turning.
    """

    closest_distance: float = 1.0
    bearing: float = 0.0
    half_length: float = 2.0
    speed: float = 1.0
    mode: str = "back_and_forth"
    turn_time: float = 1.0
    phase: float = 0.0
    swing: float = 0.3
    step_length: float = 0.7

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"WalkPast.mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        check_positive(self, "closest_distance", "half_length", "speed", "turn_time", "step_length")
        check_positive(self, "swing", allow_zero=True)
        for name in ("bearing", "phase"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"WalkPast.{name} must be finite, got {getattr(self, name)!r}")

    @property
    def articulated(self) -> bool:
        """Return True: this motion poses the limbs."""
        return bool(self.swing > 0.0)

    @property
    def period(self) -> float:
        """Return the duration (s) of one cycle: out and back with two turns, or one walk of the line."""
        walk = 2.0 * self.half_length / self.speed
        return 2.0 * (walk + self.turn_time) if self.mode == "back_and_forth" else walk

    @property
    def stride(self) -> float:
        """Return the step length used (m): `step_length` rounded to a whole number of steps per leg of the walk."""
        leg = 2.0 * self.half_length
        return leg / max(1, round(leg / self.step_length))

    def _state(self, t: float) -> tuple[float, float, float, float, float]:
        """Return (s m along the line, ds/dt m/s, yaw rad, yaw rate rad/s, distance walked in this leg m) at t."""
        walk = 2.0 * self.half_length / self.speed
        tau = (t + self.phase) % self.period
        heading = self.bearing + 0.5 * math.pi
        if self.mode == "repeat":
            return -self.half_length + self.speed * tau, self.speed, heading, 0.0, self.speed * tau
        if tau < walk:
            return -self.half_length + self.speed * tau, self.speed, heading, 0.0, self.speed * tau
        turn = math.pi / self.turn_time
        if tau < walk + self.turn_time:
            return self.half_length, 0.0, heading + turn * (tau - walk), turn, 0.0
        tau2 = tau - walk - self.turn_time
        if tau2 < walk:
            return self.half_length - self.speed * tau2, -self.speed, heading + math.pi, 0.0, self.speed * tau2
        return -self.half_length, 0.0, heading + math.pi + turn * (tau2 - walk), turn, 0.0

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s)."""
        s, _, yaw, _, _ = self._state(t)
        c, e = math.cos(self.bearing), math.sin(self.bearing)
        return (self.closest_distance * c - s * e, self.closest_distance * e + s * c, wrap(yaw))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s of the body-frame origin at time t (s)."""
        _, ds, _, _, _ = self._state(t)
        return (-ds * math.sin(self.bearing), ds * math.cos(self.bearing))

    def yaw_rate(self, t: float) -> float:
        """Return the yaw rate (rad/s) at time t (s): pi / turn_time while turning round, else zero."""
        return self._state(t)[3]

    def limb_angles(self, t: float) -> np.ndarray:
        """Return the (4, 3) limb angles (rad) at time t (s): the gait's hip and shoulder flexion."""
        walked = self._state(t)[4]
        a = self.swing * math.sin(math.pi * walked / self.stride)
        angles = np.zeros((4, 3))
        angles[:, 1] = (-a, a, a, -a)  # left arm, right arm, left leg, right leg
        return angles


__all__ = ["MODES", "StandAndReach", "WalkPast", "reach_toward"]
