"""Capsules (points within a radius of a segment) and their exact closest points, for the human and the robot.

A `Capsule` is one named capsule; a `CapsuleSet` holds K capsules as arrays in
one frame (SI units, m), the form every distance routine takes. The closest-point
routines are exact and vectorised: point-segment projection clipped to the
segment, and segment-segment closest points after Ericson, *Real-Time Collision
Detection* (2005), sec. 5.1.9. Axis distances are returned; subtract the radii
for a surface distance. `CapsuleSet.coal_objects` gives the same capsules as coal
primitives (``coal.Capsule``, or ``coal.Sphere`` for zero length) to cross-check
the analytic routines with ``coal.distance``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

Vec3 = tuple[float, float, float]

TINY = 1e-12  # lengths and squared lengths at or below this count as zero (a zero-length axis is a point)
_EX = np.array([1.0, 0.0, 0.0])


def _vec3(value: npt.ArrayLike, what: str) -> Vec3:
    """Return `value` as a tuple of three finite floats (raises ValueError naming `what`)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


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
    """Capsules as arrays in one frame: p0, p1 (K, 3) m, radius (K,) m, names/regions (K,), forward (3,) owner's x.

    `forward` is the owner's x axis (for a human, where the person faces), used for back regions.
    """

    names: tuple[Any, ...]
    regions: tuple[str, ...]
    p0: np.ndarray
    p1: np.ndarray
    radius: np.ndarray
    back_regions: tuple[str | None, ...]
    forward: np.ndarray = field(default_factory=lambda: _EX.copy())
    coal_shapes: CoalShapes | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        k = len(self.names)
        if self.p0.shape != (k, 3) or self.p1.shape != (k, 3) or self.radius.shape != (k,):
            raise ValueError(
                f"CapsuleSet: p0 {self.p0.shape}, p1 {self.p1.shape}, radius {self.radius.shape} "
                f"do not match {k} names (expected ({k}, 3), ({k}, 3), ({k},))"
            )
        if k == 0:
            raise ValueError("CapsuleSet needs at least one capsule")

    # the axes on first use: a tick builds several sets whose axes only the NumPy geometry reads
    @functools.cached_property
    def axis(self) -> np.ndarray:
        """Return p1 − p0 (K, 3), m."""
        return self.p1 - self.p0

    @functools.cached_property
    def axis_sq(self) -> np.ndarray:
        """Return |p1 − p0|² (K,), m²."""
        return np.einsum("ij,ij->i", self.axis, self.axis)

    @functools.cached_property
    def inv_axis_sq(self) -> np.ndarray:
        """Return 1 / |p1 − p0|² (K,), 0 for a zero-length axis (a sphere), m⁻²."""
        inv = np.zeros_like(self.axis_sq)
        np.divide(1.0, self.axis_sq, out=inv, where=self.axis_sq > TINY)
        return inv

    @classmethod
    def of(cls, items: CapsuleSet | Sequence[Capsule | tuple]) -> CapsuleSet:
        """Return a set from Capsules or (name, p0, p1, radius) tuples (region "robot"); a CapsuleSet as is."""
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
        finite = np.all(np.isfinite(p0)) and np.all(np.isfinite(p1)) and np.all(np.isfinite(radius))
        if not (finite and np.all(radius >= 0)):
            raise ValueError(f"capsules {names}: endpoints must be finite and radii finite and >= 0")
        return cls(names, regions, p0, p1, radius, back)

    @classmethod
    def points(cls, points: npt.ArrayLike, radius: float = 0.0) -> CapsuleSet:
        """Return the (M, 3) points (m) as zero-length capsules named 0..M-1 (spheres of `radius`)."""
        pts = np.array(points, dtype=float).reshape(-1, 3)
        m = len(pts)
        return cls(tuple(range(m)), ("robot",) * m, pts, pts.copy(), np.full(m, float(radius)), (None,) * m)

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, i: int) -> Capsule:
        """Return capsule i as a `Capsule` (same frame)."""
        return Capsule(
            self.names[i], self.regions[i], self.p0[i], self.p1[i], float(self.radius[i]), self.back_regions[i]
        )

    def __iter__(self) -> Iterator[Capsule]:
        return (self[i] for i in range(len(self)))

    def transformed(self, rotation: np.ndarray, translation: npt.ArrayLike) -> CapsuleSet:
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

        shapes = (self.coal_shapes or CoalShapes(self.radius, np.sqrt(self.axis_sq))).get()
        out = []
        for k, shape in enumerate(shapes):
            centre = 0.5 * (self.p0[k] + self.p1[k])
            out.append((shape, coal.Transform3s(_rotation_z_to(self.axis[k]), centre)))
        return tuple(out)


class CoalShapes:
    """Coal geometries of capsules of given radii and lengths (m), built on first use, shared by moved copies."""

    def __init__(self, radius: np.ndarray, length: np.ndarray) -> None:
        self._sizes = tuple(zip(radius.tolist(), length.tolist()))
        self._shapes: tuple[Any, ...] | None = None

    def get(self) -> tuple[Any, ...]:
        """Return one coal geometry per capsule: coal.Capsule(radius, length), or coal.Sphere(radius) if length is 0."""
        if self._shapes is None:
            import coal

            self._shapes = tuple(
                coal.Capsule(r, length) if length > 1e-9 else coal.Sphere(r) for r, length in self._sizes
            )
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


def _unit_clip(x: np.ndarray) -> np.ndarray:
    """Return x clipped to [0, 1] (faster than np.clip on small arrays)."""
    return np.minimum(np.maximum(x, 0.0), 1.0)


def point_to_segments(x: np.ndarray, segs: CapsuleSet) -> tuple[np.ndarray, np.ndarray]:
    """Return (segment parameters t (K,) in [0, 1], axis distances (K,) m) from point x to every segment of `segs`."""
    w = x - segs.p0
    t = _unit_clip((w * segs.axis).sum(1) * segs.inv_axis_sq)
    diff = w - t[:, None] * segs.axis
    return t, np.sqrt((diff * diff).sum(1))


def segment_pairs(a: CapsuleSet, b: CapsuleSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def points_to_segments(points: np.ndarray, segs: CapsuleSet) -> tuple[np.ndarray, np.ndarray]:
    """Return (segment parameters t (N, K) in [0, 1], squared axis distances (N, K) m^2) of N points to K segments."""
    p0, d1 = segs.p0, segs.axis
    proj = points @ d1.T - np.einsum("ij,ij->i", d1, p0)[None, :]  # d1 . (x - p0)
    t = _unit_clip(proj * segs.inv_axis_sq)
    dist2 = (np.einsum("ij,ij->i", points, points)[:, None] + np.einsum("ij,ij->i", p0, p0)[None, :]
             - 2.0 * (points @ p0.T) - 2.0 * t * proj + t * t * segs.axis_sq[None, :])
    return t, dist2


__all__ = ["Capsule", "CapsuleSet", "CoalShapes", "TINY", "Vec3", "point_to_segments", "points_to_segments",
           "segment_pairs"]
