"""Recorded humans: `Recorded` (poses, keypoints or point clouds over time), its .npz/.csv files, `RecordingError`.

Timestamps ``t`` are seconds, finite, strictly increasing (one per frame).
Positions are metres and yaw radians, world frame.

``.npz`` (``numpy.savez``), one of three kinds, chosen by the keys present:

* poses:      ``t`` (T,), ``pose`` (T, 3) rows ``x, y, yaw``;
* keypoints:  ``t`` (T,), ``keypoints`` (T, K, 3), ``keypoint_names`` (K,) str: every required name of
  `mpc_mass.human.skeleton` (neck, head, left/right shoulder, elbow, wrist, hip, knee, ankle), optionally
  pelvis, left_hand, right_hand, no other;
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
non-finite or unparsable number, a missing or unknown keypoint name: the message lists the valid names).

Sampling: poses and keypoints follow a cubic spline through the frames (`scipy.interpolate.CubicSpline`, built once
per recording, yaw unwrapped first so it turns the short way): the position is the sample at every frame time and
the velocity is the spline's derivative, continuous across frames (and so is the acceleration), so a one-tick-ahead
speed cap sees the person's velocity change smoothly instead of jumping at every frame, as linear interpolation made
it do. Why this spline: it is C2 and fourth-order accurate (a 30 Hz sample of smooth human motion is reproduced to
well under a millimetre between frames); a monotone `PchipInterpolator` would not overshoot a sudden stop, but its
slope is only C1, flattened at every sample near a local extremum of each coordinate (a velocity error of the order
of the frame step there), and its acceleration jumps at every frame; at 30 Hz and above a person's motion is smooth
on the frame scale, and a cubic spline overshoots a sudden stop by under a tenth of one frame's step (3 mm after a
stop from 1 m/s at 30 Hz). Its ends are "not-a-knot" (the first and last two intervals share one cubic): the
velocity at the first and last frame is the motion's own, not forced to zero; a clamped end (zero velocity there,
continuous with the hold) would invent an acceleration of about 3.5 v / frame step (100 m/s^2 for 1 m/s at 30 Hz)
and over a third more speed inside the first and last interval. Two frames give a straight line, three a parabola.
Before the first timestamp the first sample is held, after the last the last one, with velocity (and yaw rate) zero
outside; inside the closed interval the velocity is the spline's (it drops to zero right after the last frame, as
the recording stops). A point cloud is sample-and-hold (the latest frame at or before t; clouds are not
interpolated: their points do not correspond from frame to frame).
A keypoint recording's pose is the mid-hip point (``left_hip``/``right_hip``, else the mean of all
keypoints) with yaw from the hip (else shoulder) line, else facing the robot
base. A keypoint recording is articulated: `mpc_mass.human.body_at` poses every limb capsule between its
keypoints (`mpc_mass.human.skeleton`); a point-cloud recording's pose is the held frame's centroid, facing the
robot base, with velocity the centroid's finite difference to the previous frame.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline

from mpc_mass.human.common import KEYPOINTS, OPTIONAL_KEYPOINTS, REQUIRED_KEYPOINTS, Pose, wrap


class RecordingError(ValueError):
    """A recording file or array that cannot be used (the message names the file and the key or line)."""


def _check_keypoint_names(where: str, names: tuple[str, ...]) -> None:
    """Raise RecordingError at `where` unless `names` has every required keypoint and only known ones."""
    missing = [n for n in REQUIRED_KEYPOINTS if n not in names]
    unknown = [n for n in names if n not in KEYPOINTS]
    if missing or unknown:
        found = "; ".join(
            part for part in (f"missing {', '.join(missing)}" if missing else "",
                              f"unknown {', '.join(unknown)}" if unknown else "") if part
        )
        raise RecordingError(
            f"{where}: {found}; valid keypoint names: required {', '.join(REQUIRED_KEYPOINTS)}; "
            f"optional {', '.join(OPTIONAL_KEYPOINTS)}"
        )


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
    splines: tuple[CubicSpline | None, CubicSpline | None] = field(init=False, repr=False)  # track, keypoints

    def __post_init__(self) -> None:
        src = self.source
        t = _checked_array(src, "t", self.t, (None,))
        bad = np.flatnonzero(np.diff(t) <= 0.0)
        if len(t) == 0:
            raise RecordingError(f"{src}: key 't' is empty")
        if len(bad):
            i = int(bad[0]) + 1
            raise RecordingError(
                f"{src}: key 't' must be strictly increasing: t[{i}]={float(t[i])!r} <= t[{i - 1}]={float(t[i - 1])!r}"
            )
        candidates = (("pose", self.poses), ("keypoints", self.keypoints), ("points", self.points))
        given = [k for k, v in candidates if v is not None]
        if len(given) != 1:
            raise RecordingError(
                f"{src}: need exactly one of keys 'pose', 'keypoints', 'points'; got {given or 'none'}"
            )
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
                    f"{src}: key 'keypoint_names' must hold {kp.shape[1]} unique names (keypoints is {kp.shape}),"
                    f" got {names}"
                )
            _check_keypoint_names(f"{src}: key 'keypoint_names'", names)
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
                    f"{src}: key 'counts' must be >= 1 per frame and sum to len(points)={len(pts)},"
                    f" got sum {counts.sum()} and min {counts.min()}"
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
        smooth = self.kind != "points" and T > 1
        object.__setattr__(self, "splines", (
            CubicSpline(t, track, axis=0, bc_type="not-a-knot", extrapolate=False) if smooth else None,
            CubicSpline(t, self.keypoints, axis=0, bc_type="not-a-knot", extrapolate=False)
            if smooth and self.keypoints is not None else None,
        ))

    @property
    def articulated(self) -> bool:
        """Return whether the recording poses the limbs (a keypoint recording; see `mpc_mass.human.skeleton`)."""
        return self.keypoints is not None

    @property
    def kind(self) -> str:
        """Return "pose", "keypoints" or "points"."""
        return "pose" if self.poses is not None else "keypoints" if self.keypoints is not None else "points"

    @classmethod
    def from_file(cls, path: str | Path) -> Recorded:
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

    def _sample(self, which: int, samples: np.ndarray, t: float) -> np.ndarray:
        """Return spline `which` (0 track, 1 keypoints) at t: the first / last sample held outside the recording."""
        if t <= self.t[0] or len(self.t) == 1:
            return samples[0]
        if t >= self.t[-1]:
            return samples[-1]
        return self.splines[which](t)

    def _slope(self, which: int, samples: np.ndarray, t: float) -> np.ndarray:
        """Return spline `which`'s derivative at t (per s), zero outside [t[0], t[-1]] (the samples held there)."""
        if len(self.t) == 1 or t < self.t[0] or t > self.t[-1]:
            return np.zeros(samples.shape[1:])
        return self.splines[which](t, 1)

    def pose(self, t: float) -> Pose:
        """Return the world pose (x m, y m, yaw rad) at time t (s): the spline's, or held for point clouds."""
        x, y, yaw = self.track[self._frame(t)] if self.kind == "points" else self._sample(0, self.track, t)
        return (float(x), float(y), wrap(float(yaw)))

    def velocity(self, t: float) -> tuple[float, float]:
        """Return the world velocity (vx, vy) in m/s at t: the spline's derivative (held frames: a difference)."""
        if self.kind != "points":
            v = self._slope(0, self.track, t)
            return (float(v[0]), float(v[1]))
        k = self._frame(t)
        if len(self.t) == 1 or k == 0 or t < self.t[0]:
            return (0.0, 0.0)
        v = (self.track[k, :2] - self.track[k - 1, :2]) / (self.t[k] - self.t[k - 1])
        return (float(v[0]), float(v[1]))

    def yaw_rate(self, t: float) -> float:
        """Return the yaw rate (rad/s) at t: the spline's derivative (0 for point clouds, outside the recording)."""
        return 0.0 if self.kind == "points" else float(self._slope(0, self.track, t)[2])

    def keypoint_velocities(self, t: float) -> np.ndarray:
        """Return the (K, 3) keypoint velocities (m/s, world) at t (s): the spline's derivative, 0 outside."""
        if self.keypoints is None:
            raise RecordingError(f"{self.source}: a {self.kind} recording has no keypoints")
        return self._slope(1, self.keypoints, t)

    def keypoints_at(self, t: float) -> np.ndarray:
        """Return the (K, 3) keypoints (m, world) at t (s) on the spline (held outside the recording)."""
        if self.keypoints is None:
            raise RecordingError(f"{self.source}: a {self.kind} recording has no keypoints")
        return self._sample(1, self.keypoints, t)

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
                if kind == "keypoints":
                    stems = tuple(need[i][:-2] for i in range(1, len(need), 3))
                    _check_keypoint_names(f"{path}: line {line} (header) keypoint columns", stems)
                index = [header.index(c) for c in need]
                continue
            if len(row) != len(header):
                raise RecordingError(
                    f"{path}: line {line}: expected {len(header)} fields ({','.join(header)}), got {len(row)}"
                )
            values = []
            for c, i in zip(need, index):
                try:
                    v = float(row[i])
                except ValueError:
                    raise RecordingError(
                        f"{path}: line {line}, column {c!r}: cannot parse {row[i]!r} as a number"
                    ) from None
                if not math.isfinite(v):
                    raise RecordingError(f"{path}: line {line}, column {c!r}: non-finite value {row[i].strip()!r}")
                values.append(v)
            if rows:
                prev, now = rows[-1][0], values[0]
                if now < prev or (now == prev and kind != "points"):
                    if kind == "points":
                        rule = "point rows must not go back in time"
                    else:
                        rule = "t must be strictly increasing"
                    raise RecordingError(
                        f"{path}: line {line}: t={now!r} after t={prev!r} on line {lines[-1]} ({rule})"
                    )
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
    keypoints = data[:, 1:].reshape(len(data), -1, 3)
    return Recorded(t=data[:, 0], keypoints=keypoints, keypoint_names=names, source=str(path))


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
    """Write a recording to .npz/.csv and return the path.

    Give poses (T, 3), keypoints (T, K, 3) with their names, or one (N_i, 3) point cloud per t (m, rad, world).
    """
    if points is not None:
        frames = [np.asarray(f, dtype=float).reshape(-1, 3) for f in points]
        rec = Recorded(t=t, points=np.concatenate(frames), counts=np.array([len(f) for f in frames]), source=str(path))
    else:
        rec = Recorded(t=t, poses=pose, keypoints=keypoints, keypoint_names=keypoint_names, source=str(path))
    return rec.save(path)
