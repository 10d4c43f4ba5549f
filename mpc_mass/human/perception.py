"""Perception: the closest robot-human pair (u, signed distance d, theta, body region) from capsules or a cloud.

`perceive` returns the closest pair between the human's world capsules and a
robot point (the end effector, the seed paper's case), several points, or robot
capsules (whole arm). d is the signed surface distance: axis-to-axis distance
minus both radii, so negative when penetrating (exact for capsules). u is the
unit vector from the robot point toward the human point; it is defined by the
two closest axis points whenever they differ, so it stays valid for d <= 0.
Only when the axes meet (deep penetration) is u taken perpendicular to both
axes (else to the human axis, horizontal) and oriented away from the robot
base. theta = arccos(u . [0, 1, 0]) in [0, pi]. The analytic backend (default)
is an exact vectorised segment-segment closest-point routine (Ericson,
*Real-Time Collision Detection*, 2005, sec. 5.1.9); ``backend="coal"`` asks
coal (``coal.distance`` on capsule/sphere primitives) for each pair instead.
`perceive_points` does the same against a point cloud (region "unknown" unless
the human's capsules are given). `PerceivedHuman` is what a `Sensor` delivers:
world capsules or a point cloud, and `closest_to` perceives it.

World frame, SI units (m, rad); see `mpc_mass.human`. The closest-point
routines are in `mpc_mass.model.capsules`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from mpc_mass.model.capsules import TINY, Capsule, CapsuleSet, point_to_segments, points_to_segments, segment_pairs

UNKNOWN_REGION = "unknown"
BACKENDS: tuple[str, ...] = ("analytic", "coal")
_EX = np.array([1.0, 0.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])
_ZERO3 = np.zeros(3)


@dataclass(frozen=True, eq=False)
class Perception:
    """Closest robot-human pair: u (3,) unit world vector robot -> human, signed distance d (m), theta (rad).

    robot_point and human_point are the closest surface points (m, world); robot_link names the robot capsule.
    """

    u: np.ndarray
    d: float
    theta: float
    region: str
    robot_point: np.ndarray
    human_point: np.ndarray
    robot_link: str | int


# What the robot is for perception (world, m): a point (3,), points (M, 3), or capsules.
RobotShape = npt.ArrayLike | CapsuleSet | Sequence[Capsule | tuple]


def _robot_set(robot: RobotShape) -> CapsuleSet:
    """Return the robot shape as a CapsuleSet: a CapsuleSet, Capsules / (name, p0, p1, radius) tuples, (M, 3) points."""
    if isinstance(robot, CapsuleSet):
        return robot
    if not isinstance(robot, np.ndarray) and len(robot) and (
        isinstance(robot[0], Capsule) or (isinstance(robot[0], (tuple, list)) and isinstance(robot[0][0], str))
    ):
        return CapsuleSet.of(robot)
    pts = np.asarray(robot, dtype=float)
    if pts.ndim not in (1, 2) or pts.shape[-1] != 3 or pts.size == 0:
        raise ValueError(f"robot geometry must be a point (3,), points (M, 3) or capsules; got shape {pts.shape}")
    return CapsuleSet.points(pts)


def _fallback_u(robot_axis: np.ndarray, human_axis: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Return a unit u for coincident closest axis points: normal to both axes (else the human's), away from base."""
    away = np.array([q[0], q[1], 0.0])
    candidates = [np.cross(robot_axis, human_axis)]
    if float(human_axis @ human_axis) > TINY:
        hz = human_axis / math.sqrt(float(human_axis @ human_axis))
        candidates += [away - (away @ hz) * hz, np.cross(hz, _EZ), np.cross(hz, _EX)]
    else:
        candidates += [away]
    candidates.append(_EX)
    for v in candidates:
        n = math.sqrt(float(v @ v))
        if n > 1e-9:
            v = v / n
            return -v if float(v @ away) < 0.0 else v
    return _EX.copy()  # pragma: no cover - _EX is always a candidate


def _region(human: CapsuleSet, k: int, u: np.ndarray) -> str:
    """Return capsule k's region, or its back region if u points along the owner's forward axis (robot behind)."""
    back = human.back_regions[k]
    if back is not None and float(u @ human.forward) > 0.0:
        return back
    return human.regions[k]


def _perception(p: np.ndarray, rr: float, q: np.ndarray, rh: float, robot_axis: np.ndarray,
                human_axis: np.ndarray, human: CapsuleSet | None, k: int, link: Any) -> Perception:
    """Return the Perception for robot axis point p (radius rr) and human axis point q (radius rh), world frame.

    The region is that of capsule k of `human` ("unknown" if human is None).
    """
    w = q - p
    n = math.sqrt(float(w @ w))
    u = w / n if n > TINY else _fallback_u(robot_axis, human_axis, q)
    region = _region(human, k, u) if human is not None else UNKNOWN_REGION
    return Perception(u, n - rr - rh, math.acos(min(1.0, max(-1.0, float(u[1])))), region, p + rr * u, q - rh * u, link)


def _perceive_coal(human: CapsuleSet, robot: CapsuleSet) -> Perception:
    """Return the closest pair found by coal.distance over every robot/human capsule pair (world frame)."""
    import coal

    req = coal.DistanceRequest()
    best = None
    for i, (g1, t1) in enumerate(robot.coal_objects):
        for k, (g2, t2) in enumerate(human.coal_objects):
            res = coal.DistanceResult()
            d = coal.distance(g1, t1, g2, t2, req, res)
            if best is None or d < best[0]:
                best = (d, i, k, res)
    d, i, k, res = best
    u = np.array(res.normal, dtype=float)
    u /= np.linalg.norm(u)
    return Perception(u, float(d), math.acos(min(1.0, max(-1.0, float(u[1])))), _region(human, k, u),
                      np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()), robot.names[i])


def perceive(human: CapsuleSet | Sequence[Capsule], robot: RobotShape, *, backend: str = "analytic") -> Perception:
    """Return the closest pair of world human capsules and a robot point (3,), points (M, 3) or capsules (world, m).

    A single point is robot_link 0, points are their index, capsules their name.
    Pass the human as the CapsuleSet from `HumanBody.in_world` and the robot as a
    (3,) ndarray or a CapsuleSet: lists are converted on every call (slower).
    """
    h = human if isinstance(human, CapsuleSet) else CapsuleSet.of(human)
    if backend == "coal":
        return _perceive_coal(h, _robot_set(robot))
    if backend != "analytic":
        raise ValueError(f"unknown perception backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if isinstance(robot, np.ndarray) and robot.shape == (3,):
        t, dist = point_to_segments(robot, h)
        k = int(np.argmin(dist - h.radius))
        q = h.p0[k] + t[k] * h.axis[k]
        return _perception(robot, 0.0, q, float(h.radius[k]), _ZERO3, h.axis[k], h, k, 0)
    r = _robot_set(robot)
    s, t, dist2 = segment_pairs(r, h)
    score = np.sqrt(np.maximum(dist2, 0.0)) - r.radius[:, None] - h.radius[None, :]
    i, k = divmod(int(np.argmin(score)), len(h))
    p = r.p0[i] + s[i, k] * r.axis[i]
    q = h.p0[k] + t[i, k] * h.axis[k]
    return _perception(p, float(r.radius[i]), q, float(h.radius[k]), r.axis[i], h.axis[k], h, k, r.names[i])


def perceive_points(points: npt.ArrayLike, robot: RobotShape, body: CapsuleSet | None = None) -> Perception:
    """Return the closest pair between a point cloud (N, 3) and a robot point / points / capsules (world, m, rad).

    region is "unknown", or, if the human's world capsules `body` are given, the
    region of the body capsule nearest to the closest cloud point.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"point cloud must be a non-empty (N, 3) array, got shape {pts.shape}")
    r = _robot_set(robot)
    p0, d1 = r.p0, r.axis
    t, dist2 = points_to_segments(pts, r)
    score = np.sqrt(np.maximum(dist2, 0.0)) - r.radius[None, :]
    n, i = divmod(int(np.argmin(score)), len(r))
    q = pts[n]
    k = int(np.argmin(point_to_segments(q, body)[1] - body.radius)) if body is not None else 0
    return _perception(p0[i] + t[n, i] * d1[i], float(r.radius[i]), q, 0.0, d1[i], _ZERO3, body, k, r.names[i])


@dataclass(frozen=True, eq=False)
class PerceivedHuman:
    """The human as the sensor delivers it at one instant: world capsules (m), or a point cloud (N, 3) (m, world);
    with capsules, the (K, 2, 3) velocities of their end points (m/s, world) where the sensor gives them."""

    capsules: CapsuleSet | None = None
    points: np.ndarray | None = None
    end_velocities: np.ndarray | None = None

    def __post_init__(self) -> None:
        if (self.capsules is None) == (self.points is None):
            raise ValueError("PerceivedHuman needs exactly one of capsules and points")

    def closest_to(self, robot: RobotShape) -> Perception:
        """Return the closest human–robot pair to a robot point, points or capsules (world, m)."""
        if self.capsules is not None:
            return perceive(self.capsules, robot)
        return perceive_points(self.points, robot)
