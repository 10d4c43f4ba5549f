"""The human: a capsule body per ISO/TS 15066 region, scripted and recorded motions, perception.

Frames and units
----------------
SI units, radians. The world frame has the robot base at its origin, z up; the
floor is z = 0. A human's *body frame* has its origin on the floor between the
feet, z up, x forward (where the person faces), y to the person's left. A human
*pose* is ``(x, y, yaw)``: the body-frame origin in world coordinates and the
angle (rad) of the body x axis from the world x axis about z; yaw is reported
wrapped to [-pi, pi). All motion distances (circle radius, approach distances,
random-walk bounds) are horizontal distances of the body-frame origin from the
world origin.

Body (`HumanBody.adult`)
------------------------
Sixteen capsules (fifteen with ``face=False``), standing, arms hanging at the
sides with the forearms and hands tilted 10 deg forward. Heights and widths are
ratios of body height H from Drillis & Contini (1966) as tabulated by Winter,
*Biomechanics and Motor Control of Human Movement* (4th ed., 2009, Fig. 4.1):
head top 1.000 H, chin 0.870 H, shoulder 0.818 H, elbow 0.630 H, hip (greater
trochanter) 0.530 H, wrist 0.485 H, knee 0.285 H, ankle 0.039 H, hand length
0.108 H, shoulder width 0.259 H, hip width 0.191 H. This module's own
assumptions (not in that table): the chest/abdomen boundary (lower ribs) at
elbow height 0.630 H, the abdomen/pelvis boundary (iliac crest) at 0.580 H, the
face covering the lower 40 % of the head from the chin and standing 0.0114 H
(2 cm at 1.75 m) proud of the skull, face radius 0.75 x head radius.

Radii are r = C / (2 pi) from typical adult circumferences C at H = 1.75 m
(rounded values of the order of adult survey means, e.g. ANSUR II; an
assumption, not a measured table): head 0.57 m, neck 0.38, chest 0.96, waist
0.84, hips 0.98, upper arm 0.31, forearm 0.26, hand 0.21, thigh 0.56, calf
0.37. Every length, radii included, scales with H / 1.75, so
``HumanBody.adult(2 * h)`` is ``HumanBody.adult(h)`` scaled by two.

Vertical capsules that end at the top of the head, the top of the shoulders or
the chin are inset by their radius so that their surface, not their axis, ends
at the landmark; limb capsules run joint centre to joint centre. Feet are not
modelled (ISO/TS 15066 lists no foot region). Where capsules overlap, the
nearest surface wins. The chest and abdomen capsules carry
``back_region="back_shoulders"``: a closest point on their back half (the robot
is behind the person, ``u . forward > 0``) is reported as back_shoulders.

Motions
-------
Every motion is a frozen dataclass with ``pose(t) -> (x, y, yaw)`` and
``velocity(t) -> (vx, vy)`` (world, m, rad, m/s), a pure function of t and the
parameters (and seed). `Circle` and `Approach` face the robot base;
`RandomWalk` faces its walking direction; `Recorded` uses the recorded yaw.

Recording files (`Recorded.from_file`, `save_recording`)
--------------------------------------------------------
Timestamps ``t`` are seconds, finite, strictly increasing (one per frame).
Positions are metres and yaw radians, world frame.

``.npz`` (``numpy.savez``), one of three kinds, chosen by the keys present:

* poses:      ``t`` (T,), ``pose`` (T, 3) rows ``x, y, yaw``;
* keypoints:  ``t`` (T,), ``keypoints`` (T, K, 3), ``keypoint_names`` (K,) str;
* point cloud: ``t`` (T,), ``points`` (P, 3) all frames concatenated in time
  order, ``counts`` (T,) int >= 1 points per frame, ``sum(counts) == P``.

``.csv`` (comma separated, first non-blank, non-``#`` line is the header,
columns in any order, extra columns ignored, ``#`` lines and blank lines skipped):

* poses:       ``t,x,y,yaw``, one row per frame;
* point cloud: ``t,x,y,z``, one row per point; consecutive rows with the same
  t form one frame; t never decreases from row to row;
* keypoints:   ``t,<name>_x,<name>_y,<name>_z,...`` for every keypoint name.

A bad file raises `RecordingError` naming the file and the npz key or csv line
at fault (missing key or column, non-increasing t, wrong shape or field count,
non-finite or unparsable number).

Sampling: poses and keypoints are interpolated linearly in t (yaw unwrapped
first, so it turns the short way); a point cloud is sample-and-hold (the latest
frame at or before t). Before the first timestamp the first sample is used,
after the last the last one (velocity zero outside). A keypoint recording's
pose is the mid-hip point (``left_hip``/``right_hip``, else the mean of all
keypoints) with yaw from the hip (else shoulder) line, else facing the robot
base; a point-cloud recording's pose is the held frame's centroid, facing the
robot base, with velocity the centroid's finite difference to the previous frame.

Perception
----------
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
the human's capsules are given). `Sensor` wraps a motion and a body and returns
what is perceived at t: the state at t - latency, optionally with seeded noise.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Protocol, Sequence, Union

import numpy as np
import numpy.typing as npt

# ISO/TS 15066 body-region names (the same as mpc_mass/data/iso_ts_15066_body_regions.toml).
REGIONS: tuple[str, ...] = (
    "skull_forehead", "face", "neck", "back_shoulders", "chest", "abdomen", "pelvis",
    "upper_arms_elbows", "lower_arms_wrists", "hands_fingers", "thighs_knees", "lower_legs",
)
UNKNOWN_REGION = "unknown"
REFERENCE_HEIGHT = 1.75  # m, the height the circumferences below are for
BACKENDS: tuple[str, ...] = ("analytic", "coal")

# Drillis & Contini (1966) / Winter Fig. 4.1, fractions of body height H.
_TOP, _CHIN, _SHOULDER, _ELBOW, _HIP, _WRIST, _KNEE, _ANKLE = 1.000, 0.870, 0.818, 0.630, 0.530, 0.485, 0.285, 0.039
_HAND_LENGTH, _SHOULDER_WIDTH, _HIP_WIDTH = 0.108, 0.259, 0.191
# This module's assumptions (see the module docstring).
_RIBS, _ILIAC = 0.630, 0.580
_FACE_SPAN, _FACE_PROUD, _FACE_RADIUS = 0.40, 0.0114, 0.75
_FOREARM_TILT = math.radians(10.0)
# Circumferences (m) at REFERENCE_HEIGHT.
_CIRCUMFERENCE = {
    "head": 0.57, "neck": 0.38, "chest": 0.96, "waist": 0.84, "hips": 0.98,
    "upper_arm": 0.31, "forearm": 0.26, "hand": 0.21, "thigh": 0.56, "calf": 0.37,
}

_TINY = 1e-12
_EX = np.array([1.0, 0.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])
_ZERO3 = np.zeros(3)

Pose = tuple[float, float, float]
Vec3 = tuple[float, float, float]


class RecordingError(ValueError):
    """A recording file or array that cannot be used (the message names the file and the key or line)."""


def _wrap(angle: float) -> float:
    """Return the angle (rad) wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _vec3(value: npt.ArrayLike, what: str) -> Vec3:
    """Return `value` as a tuple of three finite floats (raises ValueError naming `what`)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _check_positive(obj: object, *names: str, allow_zero: bool = False) -> None:
    """Raise ValueError unless the named attributes of `obj` are finite and > 0 (>= 0 with allow_zero)."""
    for name in names:
        value = getattr(obj, name)
        ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
        if not ok:
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{type(obj).__name__}.{name} must be finite and {bound}, got {value!r}")


def _check_seed(obj: object) -> None:
    """Raise ValueError unless `obj.seed` is a non-negative int."""
    if not isinstance(obj.seed, (int, np.integer)) or isinstance(obj.seed, bool) or obj.seed < 0:
        raise ValueError(f"{type(obj).__name__}.seed must be a non-negative int, got {obj.seed!r}")


def _rot_z(yaw: float) -> np.ndarray:
    """Return the 3x3 rotation about world z by `yaw` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# --------------------------------------------------------------------------- body


@dataclass(frozen=True)
class Capsule:
    """Points within `radius` (m) of the segment p0-p1 (m, owner's frame); `region` an ISO/TS 15066 name for a human."""

    name: str
    region: str
    p0: Vec3
    p1: Vec3
    radius: float
    back_region: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "p0", _vec3(self.p0, f"capsule {self.name!r} p0"))
        object.__setattr__(self, "p1", _vec3(self.p1, f"capsule {self.name!r} p1"))
        radius = float(self.radius)
        if not (math.isfinite(radius) and radius >= 0.0):
            raise ValueError(f"capsule {self.name!r} radius must be finite and >= 0, got {self.radius!r}")
        object.__setattr__(self, "radius", radius)


@dataclass(frozen=True, eq=False)
class CapsuleSet:
    """Capsules as arrays in one frame: p0, p1 (K, 3) m, radius (K,) m, names/regions (K,), forward (3,) owner's x axis."""

    names: tuple[Any, ...]
    regions: tuple[str, ...]
    p0: np.ndarray
    p1: np.ndarray
    radius: np.ndarray
    back_regions: tuple[str | None, ...]
    forward: np.ndarray = field(default_factory=lambda: _EX.copy())
    coal_shapes: "_CoalShapes | None" = field(default=None, repr=False)
    axis: np.ndarray = field(init=False, repr=False)
    axis_sq: np.ndarray = field(init=False, repr=False)
    inv_axis_sq: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        k = len(self.names)
        if self.p0.shape != (k, 3) or self.p1.shape != (k, 3) or self.radius.shape != (k,):
            raise ValueError(
                f"CapsuleSet: p0 {self.p0.shape}, p1 {self.p1.shape}, radius {self.radius.shape} "
                f"do not match {k} names (expected ({k}, 3), ({k}, 3), ({k},))"
            )
        if k == 0:
            raise ValueError("CapsuleSet needs at least one capsule")
        axis = self.p1 - self.p0
        axis_sq = np.einsum("ij,ij->i", axis, axis)
        inv = np.zeros_like(axis_sq)
        np.divide(1.0, axis_sq, out=inv, where=axis_sq > _TINY)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "axis_sq", axis_sq)
        object.__setattr__(self, "inv_axis_sq", inv)

    @classmethod
    def of(cls, items: "CapsuleSet | Sequence[Capsule | tuple]") -> "CapsuleSet":
        """Return a set from Capsules or (name, p0, p1, radius) tuples (region "robot"); a CapsuleSet is returned as is."""
        if isinstance(items, CapsuleSet):
            return items
        rows = [
            (c.name, c.region, c.p0, c.p1, c.radius, c.back_region) if isinstance(c, Capsule)
            else (c[0], "robot", c[1], c[2], c[3], None)
            for c in items
        ]
        if not rows:
            raise ValueError("need at least one capsule")
        names, regions, p0, p1, radius, back = zip(*rows)
        try:
            p0, p1, radius = (np.array(v, dtype=float) for v in (p0, p1, radius))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"capsules {names}: endpoints must be 3 numbers and radii numbers ({exc})") from None
        if p0.shape != (len(rows), 3) or p1.shape != (len(rows), 3) or radius.shape != (len(rows),):
            raise ValueError(f"capsules {names}: each needs p0 and p1 of 3 numbers and one radius")
        if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(p1)) and np.all(np.isfinite(radius)) and np.all(radius >= 0)):
            raise ValueError(f"capsules {names}: endpoints must be finite and radii finite and >= 0")
        return cls(names, regions, p0, p1, radius, back)

    @classmethod
    def points(cls, points: npt.ArrayLike, radius: float = 0.0) -> "CapsuleSet":
        """Return the (M, 3) points (m) as zero-length capsules named 0..M-1 (spheres of `radius`)."""
        pts = np.array(points, dtype=float).reshape(-1, 3)
        m = len(pts)
        return cls(tuple(range(m)), ("robot",) * m, pts, pts.copy(), np.full(m, float(radius)), (None,) * m)

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, i: int) -> Capsule:
        """Return capsule i as a `Capsule` (same frame)."""
        return Capsule(self.names[i], self.regions[i], self.p0[i], self.p1[i], float(self.radius[i]), self.back_regions[i])

    def __iter__(self) -> Iterator[Capsule]:
        return (self[i] for i in range(len(self)))

    def transformed(self, rotation: np.ndarray, translation: npt.ArrayLike) -> "CapsuleSet":
        """Return the set moved by x -> rotation @ x + translation (same names, radii, coal shapes)."""
        t = np.asarray(translation, dtype=float)
        return CapsuleSet(
            self.names, self.regions, self.p0 @ rotation.T + t, self.p1 @ rotation.T + t,
            self.radius, self.back_regions, rotation @ self.forward, self.coal_shapes,
        )

    @functools.cached_property
    def coal_objects(self) -> tuple[tuple[Any, Any], ...]:
        """Return (coal geometry, coal.Transform3s) per capsule, in this set's frame (built once per set)."""
        import coal

        shapes = (self.coal_shapes or _CoalShapes(self.radius, np.sqrt(self.axis_sq))).get()
        out = []
        for k, shape in enumerate(shapes):
            centre = 0.5 * (self.p0[k] + self.p1[k])
            out.append((shape, coal.Transform3s(_rotation_z_to(self.axis[k]), centre)))
        return tuple(out)


class _CoalShapes:
    """Coal geometries of capsules of given radii and lengths (m), built on first use, shared by moved copies of a set."""

    def __init__(self, radius: np.ndarray, length: np.ndarray) -> None:
        self._sizes = tuple(zip(radius.tolist(), length.tolist()))
        self._shapes: tuple[Any, ...] | None = None

    def get(self) -> tuple[Any, ...]:
        """Return one coal geometry per capsule: coal.Capsule(radius, length), or coal.Sphere(radius) if length is 0."""
        if self._shapes is None:
            import coal

            self._shapes = tuple(coal.Capsule(r, l) if l > 1e-9 else coal.Sphere(r) for r, l in self._sizes)
        return self._shapes


def _rotation_z_to(v: np.ndarray) -> np.ndarray:
    """Return a rotation taking the unit z axis to the direction of v (identity if v is ~0)."""
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        return np.eye(3)
    z = v / n
    c = z[2]
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.array([[0.0, 0.0, z[0]], [0.0, 0.0, z[1]], [-z[0], -z[1], 0.0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


@dataclass(frozen=True)
class HumanBody:
    """A human as capsules in its body frame (m; origin on the floor between the feet, z up, x forward)."""

    capsules: tuple[Capsule, ...]
    height: float = REFERENCE_HEIGHT

    def __post_init__(self) -> None:
        object.__setattr__(self, "capsules", tuple(self.capsules))
        names = [c.name for c in self.capsules]
        if len(set(names)) != len(names):
            raise ValueError(f"HumanBody capsule names must be unique, got {names}")
        for c in self.capsules:
            for region in (c.region, c.back_region):
                if region is not None and region not in REGIONS:
                    raise ValueError(f"capsule {c.name!r}: unknown body region {region!r}; valid: {', '.join(REGIONS)}")
        _check_positive(self, "height")

    @classmethod
    def adult(cls, height: float = REFERENCE_HEIGHT, face: bool = True) -> "HumanBody":
        """Return a standing adult of `height` (m), body frame, from Drillis & Contini / Winter ratios (see module doc)."""
        h = float(height)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"height must be finite and > 0, got {height!r}")
        s = h / REFERENCE_HEIGHT
        r = {k: c / (2.0 * math.pi) * s for k, c in _CIRCUMFERENCE.items()}
        head_lo, head_hi = _CHIN * h + r["head"], _TOP * h - r["head"]
        caps = [Capsule("head", "skull_forehead", (0, 0, head_lo), (0, 0, head_hi), r["head"])]
        if face:
            rf = _FACE_RADIUS * r["head"]
            xf = r["head"] - rf + _FACE_PROUD * h
            caps.append(Capsule("face", "face", (xf, 0, _CHIN * h + rf), (xf, 0, (_CHIN + _FACE_SPAN * (_TOP - _CHIN)) * h), rf))
        caps += [
            Capsule("neck", "neck", (0, 0, _SHOULDER * h), (0, 0, _CHIN * h), r["neck"]),
            Capsule("chest", "chest", (0, 0, _RIBS * h), (0, 0, _SHOULDER * h - r["chest"]), r["chest"], "back_shoulders"),
            Capsule("abdomen", "abdomen", (0, 0, _ILIAC * h), (0, 0, _RIBS * h), r["waist"], "back_shoulders"),
            Capsule("pelvis", "pelvis", (0, 0, _HIP * h), (0, 0, _ILIAC * h), r["hips"]),
        ]
        tilt = np.array([math.sin(_FOREARM_TILT), 0.0, -math.cos(_FOREARM_TILT)])
        for side, sign in (("left", 1.0), ("right", -1.0)):
            ya = sign * (0.5 * _SHOULDER_WIDTH * h - r["upper_arm"])
            yl = sign * (0.5 * _HIP_WIDTH * h - r["thigh"])
            elbow = np.array([0.0, ya, _ELBOW * h])
            wrist = elbow + tilt * ((_ELBOW - _WRIST) * h / math.cos(_FOREARM_TILT))
            hand_end = wrist + tilt * (_HAND_LENGTH * h - r["hand"])
            caps += [
                Capsule(f"{side}_upper_arm", "upper_arms_elbows", (0, ya, _SHOULDER * h - r["upper_arm"]), elbow, r["upper_arm"]),
                Capsule(f"{side}_lower_arm", "lower_arms_wrists", elbow, wrist, r["forearm"]),
                Capsule(f"{side}_hand", "hands_fingers", wrist, hand_end, r["hand"]),
                Capsule(f"{side}_thigh", "thighs_knees", (0, yl, _HIP * h), (0, yl, _KNEE * h), r["thigh"]),
                Capsule(f"{side}_lower_leg", "lower_legs", (0, yl, _KNEE * h), (0, yl, _ANKLE * h), r["calf"]),
            ]
        return cls(tuple(caps), h)

    @functools.cached_property
    def local(self) -> CapsuleSet:
        """Return the capsules in the body frame as a CapsuleSet (m), with coal shapes built on first use."""
        base = CapsuleSet.of(self.capsules)
        return dataclasses.replace(base, coal_shapes=_CoalShapes(base.radius, np.sqrt(base.axis_sq)))

    def in_world(self, pose: Pose) -> CapsuleSet:
        """Return the capsules in the world frame (m) for a body pose (x m, y m, yaw rad) on the floor z = 0."""
        x, y, yaw = pose
        return self.local.transformed(_rot_z(float(yaw)), (float(x), float(y), 0.0))


# --------------------------------------------------------------------------- motions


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
        _check_positive(self, "radius")
        _check_positive(self, "speed", allow_zero=True)

    @property
    def angular_speed(self) -> float:
        """Return the signed angular speed about world z (rad/s): speed / radius, negative if clockwise."""
        return (-1.0 if self.clockwise else 1.0) * self.speed / self.radius

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s)."""
        phi = self.phase0 + self.angular_speed * t
        return (self.radius * math.cos(phi), self.radius * math.sin(phi), _wrap(phi + math.pi))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at time t (s)."""
        phi = self.phase0 + self.angular_speed * t
        w = self.angular_speed * self.radius
        return (-w * math.sin(phi), w * math.cos(phi))


@dataclass(frozen=True)
class Approach:
    """Walk toward the base along `bearing` (rad) from start_distance to stop_distance (m), dwell (s), walk back; repeat.

    The person faces the base throughout (walks back facing it). Periodic in t with
    period 2 (start - stop) / speed + dwell; the cycle starts at start_distance at t = 0.
    """

    start_distance: float = 2.0
    stop_distance: float = 0.6
    speed: float = 0.5
    dwell: float = 2.0
    bearing: float = 0.0

    def __post_init__(self) -> None:
        _check_positive(self, "stop_distance", "speed")
        _check_positive(self, "dwell", allow_zero=True)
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
        return (r * math.cos(self.bearing), r * math.sin(self.bearing), _wrap(self.bearing + math.pi))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at time t (s)."""
        _, v = self._radial(t)
        return (v * math.cos(self.bearing), v * math.sin(self.bearing))


@dataclass(frozen=True)
class RandomWalk:
    """Smooth seeded random walk in the annulus r_min <= r <= r_max (m) around the base at `speed` (m/s), facing where it walks.

    A unicycle walker: constant speed, heading driven by an Ornstein-Uhlenbeck turn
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
        _check_seed(self)
        _check_positive(self, "r_min", "speed", "duration", "turn_time", "dt")
        _check_positive(self, "turn_std", allow_zero=True)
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
        return (float(x), float(y), _wrap(float(yaw)))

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
            target = tangent + 0.5 * closeness * _wrap(away - tangent)
            steer = gain * closeness * _wrap(target - yaw)
        omega += -decay * omega + noise[k]
        yaw += (omega + steer) * w.dt
        x, y = r * math.cos(phi) + step * math.cos(yaw), r * math.sin(phi) + step * math.sin(yaw)
        r = min(max(math.hypot(x, y), w.r_min), w.r_max)
        phi += _wrap(math.atan2(y, x) - phi)
    out[n] = r, phi, yaw
    return out


# --------------------------------------------------------------------------- recordings


def _keypoint_pose(names: tuple[str, ...], kp: np.ndarray) -> np.ndarray:
    """Return (T, 3) poses (x, y, yaw unwrapped) from (T, K, 3) keypoints (rules in the module docstring)."""
    idx = {n: i for i, n in enumerate(names)}
    if "left_hip" in idx and "right_hip" in idx:
        xy = 0.5 * (kp[:, idx["left_hip"], :2] + kp[:, idx["right_hip"], :2])
    else:
        xy = kp[:, :, :2].mean(axis=1)
    for left, right in (("left_hip", "right_hip"), ("left_shoulder", "right_shoulder")):
        if left in idx and right in idx:
            lat = kp[:, idx[left], :2] - kp[:, idx[right], :2]  # body +y in world
            yaw = np.arctan2(-lat[:, 0], lat[:, 1])  # body +x = y_axis x z
            break
    else:
        yaw = np.arctan2(-xy[:, 1], -xy[:, 0])
    return np.column_stack((xy, np.unwrap(yaw)))


@dataclass(frozen=True, eq=False)
class Recorded:
    """A recorded human over time t (s): poses (T, 3), keypoints (T, K, 3) or point clouds (m, rad, world frame).

    Exactly one of `poses` (npz key ``pose``), `keypoints` (+ `keypoint_names`) or
    `points` (+ `counts`) is given; the other field names are the npz keys. See the
    module docstring for formats and sampling.
    """

    t: np.ndarray
    poses: np.ndarray | None = None
    keypoints: np.ndarray | None = None
    keypoint_names: tuple[str, ...] | None = None
    points: np.ndarray | None = None
    counts: np.ndarray | None = None
    source: str = "<arrays>"
    track: np.ndarray = field(init=False, repr=False)
    offsets: np.ndarray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        src = self.source
        t = _checked_array(src, "t", self.t, (None,))
        bad = np.flatnonzero(np.diff(t) <= 0.0)
        if len(t) == 0:
            raise RecordingError(f"{src}: key 't' is empty")
        if len(bad):
            i = int(bad[0]) + 1
            raise RecordingError(f"{src}: key 't' must be strictly increasing: t[{i}]={float(t[i])!r} <= t[{i - 1}]={float(t[i - 1])!r}")
        given = [k for k, v in (("pose", self.poses), ("keypoints", self.keypoints), ("points", self.points)) if v is not None]
        if len(given) != 1:
            raise RecordingError(f"{src}: need exactly one of keys 'pose', 'keypoints', 'points'; got {given or 'none'}")
        T = len(t)
        offsets = None
        if self.poses is not None:
            poses = _checked_array(src, "pose", self.poses, (T, 3))
            track = np.column_stack((poses[:, :2], np.unwrap(poses[:, 2])))
            object.__setattr__(self, "poses", poses)
        elif self.keypoints is not None:
            kp = _checked_array(src, "keypoints", self.keypoints, (T, None, 3))
            if self.keypoint_names is None:
                raise RecordingError(f"{src}: missing key 'keypoint_names' (one name per keypoint)")
            names = tuple(str(n) for n in np.asarray(self.keypoint_names).reshape(-1))
            if len(names) != kp.shape[1] or len(set(names)) != len(names) or kp.shape[1] == 0:
                raise RecordingError(
                    f"{src}: key 'keypoint_names' must hold {kp.shape[1]} unique names (keypoints is {kp.shape}), got {names}"
                )
            track = _keypoint_pose(names, kp)
            object.__setattr__(self, "keypoints", kp)
            object.__setattr__(self, "keypoint_names", names)
        else:
            pts = _checked_array(src, "points", self.points, (None, 3))
            if self.counts is None:
                raise RecordingError(f"{src}: missing key 'counts' (points per frame, shape ({T},))")
            counts = np.asarray(self.counts)
            if counts.shape != (T,) or not np.issubdtype(counts.dtype, np.number) or np.any(counts != np.round(counts)):
                raise RecordingError(f"{src}: key 'counts' must be {T} integers (one per t), got shape {counts.shape}")
            counts = counts.astype(np.int64)
            if np.any(counts < 1) or counts.sum() != len(pts):
                raise RecordingError(
                    f"{src}: key 'counts' must be >= 1 per frame and sum to len(points)={len(pts)}, got sum {counts.sum()}"
                    f" and min {counts.min()}"
                )
            offsets = np.concatenate(([0], np.cumsum(counts)))
            centroid = np.add.reduceat(pts[:, :2], offsets[:-1], axis=0) / counts[:, None]
            track = np.column_stack((centroid, np.arctan2(-centroid[:, 1], -centroid[:, 0])))
            object.__setattr__(self, "points", pts)
            object.__setattr__(self, "counts", counts)
        for arr in (t, track, offsets, self.poses, self.keypoints, self.points, self.counts):
            if arr is not None:
                arr.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "track", track)
        object.__setattr__(self, "offsets", offsets)

    @property
    def kind(self) -> str:
        """Return "pose", "keypoints" or "points"."""
        return "pose" if self.poses is not None else "keypoints" if self.keypoints is not None else "points"

    @classmethod
    def from_file(cls, path: str | Path) -> "Recorded":
        """Return the recording read from a .npz or .csv file (formats in the module docstring)."""
        p = Path(path)
        if p.suffix.lower() == ".npz":
            return _read_npz(p)
        if p.suffix.lower() == ".csv":
            return _read_csv(p)
        raise RecordingError(f"{p}: unknown recording format {p.suffix!r}; use .npz or .csv")

    def _frame(self, t: float) -> int:
        """Return the index of the latest frame at or before t (0 before the first)."""
        return max(int(np.searchsorted(self.t, t, side="right")) - 1, 0)

    def _blend(self, t: float) -> tuple[int, float]:
        """Return (k, alpha) with t between frames k and k+1 (alpha in [0, 1], clamped outside the recording)."""
        if len(self.t) == 1 or t <= self.t[0]:
            return 0, 0.0
        if t >= self.t[-1]:
            return len(self.t) - 2, 1.0
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        return k, float((t - self.t[k]) / (self.t[k + 1] - self.t[k]))

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s): interpolated, or held for point clouds."""
        if self.kind == "points":
            x, y, yaw = self.track[self._frame(t)]
        else:
            k, a = self._blend(t)
            x, y, yaw = self.track[k] if a == 0.0 else (1.0 - a) * self.track[k] + a * self.track[k + 1]
        return (float(x), float(y), _wrap(float(yaw)))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at t: slope of the interpolation (held frames: finite difference)."""
        T = len(self.t)
        if T == 1:
            return (0.0, 0.0)
        if self.kind == "points":
            k = self._frame(t)
            if k == 0 or t < self.t[0]:
                return (0.0, 0.0)
            j = k - 1
        else:
            if t < self.t[0] or t > self.t[-1]:
                return (0.0, 0.0)
            j = min(int(np.searchsorted(self.t, t, side="right")) - 1, T - 2)
        v = (self.track[j + 1, :2] - self.track[j, :2]) / (self.t[j + 1] - self.t[j])
        return (float(v[0]), float(v[1]))

    def keypoints_at(self, t: float) -> np.ndarray:
        """Return the (K, 3) keypoints (m, world) interpolated at t (s)."""
        if self.keypoints is None:
            raise RecordingError(f"{self.source}: a {self.kind} recording has no keypoints")
        k, a = self._blend(t)
        return self.keypoints[k] if a == 0.0 else (1.0 - a) * self.keypoints[k] + a * self.keypoints[k + 1]

    def points_at(self, t: float) -> np.ndarray:
        """Return the (N, 3) point cloud (m, world) of the latest frame at or before t (the first before it)."""
        if self.offsets is None:
            raise RecordingError(f"{self.source}: a {self.kind} recording has no point cloud")
        k = self._frame(t)
        return self.points[self.offsets[k]:self.offsets[k + 1]]

    def save(self, path: str | Path) -> Path:
        """Write the recording to a .npz or .csv file (formats in the module docstring); return the path."""
        p = Path(path)
        if p.suffix.lower() == ".npz":
            keys = {"t": self.t}
            if self.kind == "pose":
                keys["pose"] = self.poses
            elif self.kind == "keypoints":
                keys.update(keypoints=self.keypoints, keypoint_names=np.array(self.keypoint_names))
            else:
                keys.update(points=self.points, counts=self.counts)
            np.savez(p, **keys)
        elif p.suffix.lower() == ".csv":
            _write_csv(self, p)
        else:
            raise RecordingError(f"{p}: unknown recording format {p.suffix!r}; use .npz or .csv")
        return p


def _checked_array(src: str, key: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Return `value` as a float array of `shape` (None = any size), finite (RecordingError naming `key` otherwise)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise RecordingError(f"{src}: key {key!r} is not a numeric array ({exc})") from None
    want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise RecordingError(f"{src}: key {key!r} has shape {arr.shape}, expected {want}")
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise RecordingError(f"{src}: key {key!r} has a non-finite value {float(arr[idx])!r} at index {idx}")
    return arr


def _read_npz(path: Path) -> Recorded:
    """Return the recording in an .npz file (keys in the module docstring)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read as .npz ({exc})") from None
    if "t" not in arrays:
        raise RecordingError(f"{path}: missing key 't'; keys present: {sorted(arrays)}")
    if not any(k in arrays for k in ("pose", "keypoints", "points")):
        raise RecordingError(
            f"{path}: missing key 'pose' (or 'keypoints' + 'keypoint_names', or 'points' + 'counts'); "
            f"keys present: {sorted(arrays)}"
        )
    fields = {k: arrays[k] for k in ("keypoints", "keypoint_names", "points", "counts") if k in arrays}
    return Recorded(t=arrays["t"], poses=arrays.get("pose"), source=str(path), **fields)


def _csv_kind(header: list[str]) -> tuple[str, list[str]]:
    """Return (kind, value columns) for a csv header, or raise RecordingError saying which column is missing."""
    cols = set(header)
    if "yaw" in cols:
        kind, need = "pose", ["t", "x", "y", "yaw"]
    elif "z" in cols:
        kind, need = "points", ["t", "x", "y", "z"]
    else:
        stems = list(dict.fromkeys(c[:-2] for c in header if c[-2:] in ("_x", "_y", "_z") and len(c) > 2))
        if not stems:
            missing = [c for c in ("t", "x", "y") if c not in cols] + ["yaw or z"]
            raise RecordingError(
                f"missing column(s) {', '.join(map(repr, missing))}: expected t,x,y,yaw (poses), "
                f"t,x,y,z (point cloud) or t,<name>_x,<name>_y,<name>_z (keypoints); header is {header}"
            )
        kind, need = "keypoints", ["t"] + [f"{s}_{a}" for s in stems for a in "xyz"]
    missing = [c for c in need if c not in cols]
    if missing:
        raise RecordingError(f"missing column(s) {', '.join(map(repr, missing))} for a {kind} file; header is {header}")
    return kind, need


def _read_csv(path: Path) -> Recorded:
    """Return the recording in a .csv file (columns in the module docstring)."""
    try:
        fh = open(path, newline="", encoding="utf-8")
    except OSError as exc:
        raise RecordingError(f"{path}: cannot open ({exc})") from None
    with fh:
        reader = csv.reader(fh)
        header, kind, need, rows, lines = None, "", [], [], []
        for row in reader:
            line = reader.line_num
            if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
                continue
            if header is None:
                header = [c.strip() for c in row]
                try:
                    kind, need = _csv_kind(header)
                except RecordingError as exc:
                    raise RecordingError(f"{path}: line {line}: {exc}") from None
                index = [header.index(c) for c in need]
                continue
            if len(row) != len(header):
                raise RecordingError(f"{path}: line {line}: expected {len(header)} fields ({','.join(header)}), got {len(row)}")
            values = []
            for c, i in zip(need, index):
                try:
                    v = float(row[i])
                except ValueError:
                    raise RecordingError(f"{path}: line {line}, column {c!r}: cannot parse {row[i]!r} as a number") from None
                if not math.isfinite(v):
                    raise RecordingError(f"{path}: line {line}, column {c!r}: non-finite value {row[i].strip()!r}")
                values.append(v)
            if rows:
                prev, now = rows[-1][0], values[0]
                if now < prev or (now == prev and kind != "points"):
                    rule = "point rows must not go back in time" if kind == "points" else "t must be strictly increasing"
                    raise RecordingError(f"{path}: line {line}: t={now!r} after t={prev!r} on line {lines[-1]} ({rule})")
            rows.append(values)
            lines.append(line)
    if header is None:
        raise RecordingError(f"{path}: empty file (no header line)")
    if not rows:
        raise RecordingError(f"{path}: no data rows after the header")
    data = np.array(rows)
    if kind == "pose":
        return Recorded(t=data[:, 0], poses=data[:, 1:4], source=str(path))
    if kind == "points":
        t, counts = np.unique(data[:, 0], return_counts=True)
        return Recorded(t=t, points=data[:, 1:4], counts=counts, source=str(path))
    names = tuple(need[i][:-2] for i in range(1, len(need), 3))
    return Recorded(t=data[:, 0], keypoints=data[:, 1:].reshape(len(data), -1, 3), keypoint_names=names, source=str(path))


def _write_csv(rec: Recorded, path: Path) -> None:
    """Write `rec` as csv with shortest round-trip float text (formats in the module docstring)."""
    if rec.kind == "pose":
        header, rows = ["t", "x", "y", "yaw"], np.column_stack((rec.t, rec.poses))
    elif rec.kind == "points":
        header, rows = ["t", "x", "y", "z"], np.column_stack((np.repeat(rec.t, rec.counts), rec.points))
    else:
        header = ["t"] + [f"{n}_{a}" for n in rec.keypoint_names for a in "xyz"]
        rows = np.column_stack((rec.t, rec.keypoints.reshape(len(rec.t), -1)))
    with open(path, "w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows([repr(float(v)) for v in row] for row in rows)


def save_recording(
    path: str | Path,
    t: npt.ArrayLike,
    *,
    pose: npt.ArrayLike | None = None,
    keypoints: npt.ArrayLike | None = None,
    keypoint_names: Sequence[str] | None = None,
    points: Sequence[npt.ArrayLike] | None = None,
) -> Path:
    """Write a recording (poses (T, 3), keypoints (T, K, 3) + names, or one (N_i, 3) cloud per t) to .npz/.csv; return the path."""
    if points is not None:
        frames = [np.asarray(f, dtype=float).reshape(-1, 3) for f in points]
        rec = Recorded(t=t, points=np.concatenate(frames), counts=np.array([len(f) for f in frames]), source=str(path))
    else:
        rec = Recorded(t=t, poses=pose, keypoints=keypoints, keypoint_names=keypoint_names, source=str(path))
    return rec.save(path)


_MOTIONS: dict[str, Any] = {
    "circle": Circle,
    "approach": Approach,
    "random_walk": RandomWalk,
    "recorded": Recorded.from_file,
}


def make_motion(kind: str, **params: Any) -> Motion:
    """Return the motion of `kind` (circle, approach, random_walk, recorded(path=...)) built from `params`."""
    if kind not in _MOTIONS:
        raise ValueError(f"unknown motion kind {kind!r}; valid kinds: {', '.join(_MOTIONS)}")
    factory = _MOTIONS[kind]
    valid = [f.name for f in dataclasses.fields(factory) if f.init] if dataclasses.is_dataclass(factory) else ["path"]
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(f"motion {kind!r} has no parameter(s) {', '.join(unknown)}; its parameters: {', '.join(valid)}")
    return factory(**params)


# --------------------------------------------------------------------------- perception


@dataclass(frozen=True, eq=False)
class Perception:
    """Closest robot-human pair: u (3,) unit world vector robot -> human, signed distance d (m), theta (rad), points (m, world)."""

    u: np.ndarray
    d: float
    theta: float
    region: str
    robot_point: np.ndarray
    human_point: np.ndarray
    robot_link: str | int


RobotGeometry = Union[npt.ArrayLike, CapsuleSet, Sequence[Union[Capsule, tuple]]]


def _robot_set(robot: RobotGeometry) -> CapsuleSet:
    """Return the robot geometry as a CapsuleSet: a CapsuleSet, Capsules / (name, p0, p1, radius) tuples, or (M, 3) points."""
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
    """Return a unit u when the closest axis points coincide: perpendicular to both axes, else to the human one, away from the base."""
    away = np.array([q[0], q[1], 0.0])
    candidates = [np.cross(robot_axis, human_axis)]
    if float(human_axis @ human_axis) > _TINY:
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
    u = w / n if n > _TINY else _fallback_u(robot_axis, human_axis, q)
    region = _region(human, k, u) if human is not None else UNKNOWN_REGION
    return Perception(u, n - rr - rh, math.acos(min(1.0, max(-1.0, float(u[1])))), region, p + rr * u, q - rh * u, link)


def _unit_clip(x: np.ndarray) -> np.ndarray:
    """Return x clipped to [0, 1] (faster than np.clip on small arrays)."""
    return np.minimum(np.maximum(x, 0.0), 1.0)


def _point_to_segments(x: np.ndarray, segs: CapsuleSet) -> tuple[np.ndarray, np.ndarray]:
    """Return (segment parameters t (K,) in [0, 1], axis distances (K,) m) from point x to every segment of `segs`."""
    w = x - segs.p0
    t = _unit_clip((w * segs.axis).sum(1) * segs.inv_axis_sq)
    diff = w - t[:, None] * segs.axis
    return t, np.sqrt((diff * diff).sum(1))


def _segment_pairs(a: CapsuleSet, b: CapsuleSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return (s, t, dist^2) (M, K): closest-point parameters and squared axis distance of every segment pair.

    Ericson, Real-Time Collision Detection (2005) 5.1.9, vectorised: s from the
    unconstrained optimum (its denominator floored, which for (near-)parallel
    pairs only picks another starting s), then t = best t for that s, then
    s = best s for that t, each clipped to [0, 1]; zero-length segments (points)
    have inv_axis_sq = 0 and so s or t = 0.
    """
    d1, d2, p0, q0 = a.axis, b.axis, a.p0, b.p0
    aa, ee = a.axis_sq[:, None], b.axis_sq
    bb = d1 @ d2.T
    c = (d1 * p0).sum(1)[:, None] - d1 @ q0.T  # d1 . (p0 - q0)
    f = p0 @ d2.T - (d2 * q0).sum(1)  # d2 . (p0 - q0)
    s = _unit_clip((bb * f - c * ee) / np.maximum(aa * ee - bb * bb, 1e-18))
    t = _unit_clip((bb * s + f) * b.inv_axis_sq)
    s = _unit_clip((bb * t - c) * a.inv_axis_sq[:, None])
    pq2 = (p0 * p0).sum(1)[:, None] + (q0 * q0).sum(1) - 2.0 * (p0 @ q0.T)  # |p0 - q0|^2
    dist2 = pq2 + s * (s * aa + 2.0 * (c - t * bb)) + t * (t * ee - 2.0 * f)
    return s, t, dist2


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


def perceive(human: CapsuleSet | Sequence[Capsule], robot: RobotGeometry, *, backend: str = "analytic") -> Perception:
    """Return the closest pair between world human capsules and a robot point (3,), points (M, 3) or capsules (world, m, rad).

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
        t, dist = _point_to_segments(robot, h)
        k = int(np.argmin(dist - h.radius))
        q = h.p0[k] + t[k] * h.axis[k]
        return _perception(robot, 0.0, q, float(h.radius[k]), _ZERO3, h.axis[k], h, k, 0)
    r = _robot_set(robot)
    s, t, dist2 = _segment_pairs(r, h)
    score = np.sqrt(np.maximum(dist2, 0.0)) - r.radius[:, None] - h.radius[None, :]
    i, k = divmod(int(np.argmin(score)), len(h))
    p = r.p0[i] + s[i, k] * r.axis[i]
    q = h.p0[k] + t[i, k] * h.axis[k]
    return _perception(p, float(r.radius[i]), q, float(h.radius[k]), r.axis[i], h.axis[k], h, k, r.names[i])


def perceive_points(points: npt.ArrayLike, robot: RobotGeometry, body: CapsuleSet | None = None) -> Perception:
    """Return the closest pair between a point cloud (N, 3) and a robot point / points / capsules (world, m, rad).

    region is "unknown", or, if the human's world capsules `body` are given, the
    region of the body capsule nearest to the closest cloud point.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ValueError(f"point cloud must be a non-empty (N, 3) array, got shape {pts.shape}")
    r = _robot_set(robot)
    p0, d1 = r.p0, r.axis
    proj = pts @ d1.T - np.einsum("ij,ij->i", d1, p0)[None, :]  # d1 . (x - p0)
    t = _unit_clip(proj * r.inv_axis_sq)
    dist2 = (np.einsum("ij,ij->i", pts, pts)[:, None] + np.einsum("ij,ij->i", p0, p0)[None, :]
             - 2.0 * (pts @ p0.T) - 2.0 * t * proj + t * t * r.axis_sq[None, :])
    score = np.sqrt(np.maximum(dist2, 0.0)) - r.radius[None, :]
    n, i = divmod(int(np.argmin(score)), len(r))
    q = pts[n]
    k = int(np.argmin(_point_to_segments(q, body)[1] - body.radius)) if body is not None else 0
    return _perception(p0[i] + t[n, i] * d1[i], float(r.radius[i]), q, 0.0, d1[i], _ZERO3, body, k, r.names[i])


# --------------------------------------------------------------------------- sensor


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
        _check_positive(self, "latency", "noise_std", "yaw_noise_std", allow_zero=True)
        _check_positive(self, "period")
        _check_seed(self)

    def _tick(self, t_sensed: float) -> int:
        """Return the noise sample index of sensed time t_sensed (s)."""
        return math.floor(t_sensed / self.period + 1e-9)

    def pose(self, t: float) -> Pose:
        """Return the perceived world pose (x m, y m, yaw rad) at time t (s)."""
        ts = t - self.latency
        x, y, yaw = self.motion.pose(ts)
        if self.noise_std > 0.0 or self.yaw_noise_std > 0.0:
            n = _standard_normal(self.seed, self._tick(ts), 3)
            x, y, yaw = x + self.noise_std * n[0], y + self.noise_std * n[1], _wrap(yaw + self.yaw_noise_std * n[2])
        return (float(x), float(y), float(yaw))

    def capsules(self, t: float) -> CapsuleSet:
        """Return the perceived human capsules (world frame, m) at time t (s)."""
        return self.body.in_world(self.pose(t))

    def velocity(self, t: float) -> np.ndarray:
        """Return the perceived body velocity (3,) (m/s, world, horizontal) at time t (s), without noise."""
        vx, vy = self.motion.velocity(t - self.latency)
        return np.array([vx, vy, 0.0])

    def perceived(self, t: float) -> PerceivedHuman:
        """Return what the robot perceives at time t (s): the point cloud of a point-cloud recording, else the capsules."""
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


@dataclass(frozen=True, eq=False)
class PerceivedHuman:
    """The human as the sensor delivers it at one instant: world capsules (m), or a point cloud (N, 3) (m, world)."""

    capsules: CapsuleSet | None = None
    points: np.ndarray | None = None

    def __post_init__(self) -> None:
        if (self.capsules is None) == (self.points is None):
            raise ValueError("PerceivedHuman needs exactly one of capsules and points")

    def closest_to(self, robot: RobotGeometry) -> Perception:
        """Return the closest human–robot pair to a robot point, points or capsules (world, m)."""
        if self.capsules is not None:
            return perceive(self.capsules, robot)
        return perceive_points(self.points, robot)


__all__ = [
    "Approach", "BACKENDS", "Capsule", "CapsuleSet", "Circle", "HumanBody", "Motion", "PerceivedHuman", "Perception",
    "REGIONS", "RandomWalk", "Recorded", "RecordingError", "Sensor", "make_motion", "perceive",
    "perceive_points", "save_recording",
]
