"""The true human at time t: `body_at` (its capsules, world frame) and `end_velocities` (their end points' velocities).

Rigid motions (`Circle`, `Approach`, `RandomWalk`, pose and point-cloud recordings) move the whole body:
``body_at(body, motion, t)`` is exactly ``body.in_world(motion.pose(t))``. Articulated motions (see
`is_articulated`: `StandAndReach`, `WalkPast` with ``swing > 0``, keypoint recordings) pose the limbs too, through
``body.skeleton`` (`mpc_mass.human.skeleton`).

Velocities (world frame, m/s) of the two end points of every capsule: for a rigid motion analytic,
v = v_o + omega z x (p - o), with o the body-frame origin, v_o = ``motion.velocity(t)`` and omega the yaw rate
(``motion.yaw_rate(t)`` where the motion has it, else a central difference of the wrapped yaw over +-1e-6 s).
For an articulated motion (`Skeleton.end_velocities`): the same rigid part plus the limbs' motion in the body
frame, a central difference of the limb kinematics over +-`FD_STEP` s for scripted motions (at a kink, e.g. the
end of a reach, it averages the two sides); for a keypoint recording the keypoints' interpolation slope
(analytic, zero outside the recording). A point on a capsule at segment
parameter lambda moves at (1 - lambda) v_a + lambda v_b (the segment moves affinely).
"""

from __future__ import annotations

import math

import numpy as np

from mpc_mass.human.body import HumanBody
from mpc_mass.human.common import wrap
from mpc_mass.human.motions import Motion
from mpc_mass.model.capsules import CapsuleSet, point_to_segments

FD_STEP = 1e-5  # s, the half step of the central differences of articulated motions
_YAW_STEP = 1e-6  # s, the half step of the yaw-rate central difference of rigid motions without yaw_rate


def is_articulated(motion: Motion) -> bool:
    """Return whether `motion` poses the limbs: its ``articulated`` is true (limb angles or keypoints over time)."""
    return bool(getattr(motion, "articulated", False))


def body_at(body: HumanBody, motion: Motion, t: float) -> CapsuleSet:
    """Return the true human's capsules (world frame, m) at time t (s): rigid motions exactly body.in_world(pose(t))."""
    if is_articulated(motion):
        return body.skeleton.posed(motion, t)
    return body.in_world(motion.pose(t))


def yaw_rate(motion: Motion, t: float) -> float:
    """Return the yaw rate (rad/s) of the body frame at t (s): motion.yaw_rate(t), else a central difference."""
    rate = getattr(motion, "yaw_rate", None)
    if callable(rate):
        return float(rate(t))
    return wrap(motion.pose(t + _YAW_STEP)[2] - motion.pose(t - _YAW_STEP)[2]) / (2.0 * _YAW_STEP)


def end_velocities(body: HumanBody, motion: Motion, t: float, caps: CapsuleSet | None = None) -> np.ndarray:
    """Return (n_capsules, 2, 3): the world velocity (m/s) of each capsule's p0 and p1 at t (s) (module docstring);
    `caps`: a rigid motion's `body_at(body, motion, t)` when the caller has it."""
    if is_articulated(motion):
        return body.skeleton.end_velocities(motion, t, FD_STEP)
    pose = motion.pose(t)
    x, y, _ = pose
    vx, vy = motion.velocity(t)
    w = yaw_rate(motion, t)
    caps = body.in_world(pose) if caps is None else caps
    ends = np.stack((caps.p0, caps.p1), axis=1)  # (K, 2, 3)
    out = np.empty_like(ends)
    out[..., 0] = vx - w * (ends[..., 1] - y)  # omega z x (p - o) = omega (-(p_y - o_y), p_x - o_x, 0)
    out[..., 1] = vy + w * (ends[..., 0] - x)
    out[..., 2] = 0.0
    return out


def body_and_velocities(body: HumanBody, motion: Motion, t: float) -> tuple[CapsuleSet, np.ndarray]:
    """Return (`body_at`, `end_velocities`) at t (s): the capsules (world, m) and their (K, 2, 3) end velocities
    (m/s, world), an articulated motion's from one pass of its limb kinematics."""
    if is_articulated(motion):
        return body.skeleton.posed_and_velocities(motion, t, FD_STEP)
    return body.in_world(motion.pose(t)), end_velocities(body, motion, t)


def human_point_velocity(caps: CapsuleSet, v_ends: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, int, float]:
    """Return (velocity (3,) m/s, capsule k, lambda) of the body at a world point on or near its surface.

    k is the capsule whose surface is nearest `point` (m, world), lambda the segment parameter of the point's
    projection on its axis, and the velocity that of that axis point, (1 - lambda) v_a + lambda v_b. The surface
    point itself moves by that plus omega x (point - axis point), with omega the axis's turn rate; that term is
    perpendicular to point - axis point, the contact normal, so the closing speed along the normal
    (u . v for u parallel to it, as `mpc_mass.human.perceive` returns) is the same for both.
    """
    lam, dist = point_to_segments(np.asarray(point, dtype=float), caps)
    k = int(np.argmin(dist - caps.radius))
    return point_velocity(v_ends, k, float(lam[k])), k, float(lam[k])


def point_velocity(v_ends: np.ndarray, k: int, lam: float) -> np.ndarray:
    """Return the world velocity (3,) (m/s) of the point at segment parameter lam of capsule k, from end_velocities."""
    if not (math.isfinite(lam) and 0.0 <= lam <= 1.0):
        raise ValueError(f"segment parameter must be in [0, 1], got {lam!r}")
    return (1.0 - lam) * v_ends[k, 0] + lam * v_ends[k, 1]
