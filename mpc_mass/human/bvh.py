"""BVH motion capture as a keypoint recording: `read_bvh` (file → `Recorded` with the skeleton's keypoints).

Format
------
A BVH file (Biovision Hierarchy) has a HIERARCHY part (ROOT and JOINT blocks, each with its OFFSET from its parent
and its CHANNELS, End Site blocks at the tips) and a MOTION part (``Frames:``, ``Frame Time:`` in s, then one line
of channel values per frame: positions in the file's length unit, rotations in degrees, each joint's Euler angles
applied in the order its CHANNELS line lists them). Forward kinematics: a joint's world position is its parent's
plus the parent's world rotation times its OFFSET; the root's position is its position channels. The file is read
by `pybvh` (PyPI, MIT licence, pure Python on numpy; chosen over writing a parser: it reads the hierarchy and
motion with channel-order-aware Euler angles, its forward kinematics agree with a by-hand chain to 1e-12 in
tests/test_bvh.py, and its errors name the file and line; ``bvhio`` pins exact versions of two further packages,
``bvh`` has no forward kinematics). As pybvh reads it: the root has 3 position then 3 rotation channels (any
order in the file), every other joint 3 rotation channels (a file with position channels on other joints is
refused with pybvh's message); an End Site is the node ``EndSite<joint>``; a ``Frame Time`` within 0.01 % of 1/N s
is taken as exactly 1/N s (the usual 6-digit truncation of 1/30 or 1/120). ``first_frame`` (default 0) drops the
frames before it: the CMU database's BVH conversions start with a reference pose (whole-degree angles, most of them
0), not the actor's, from which the limbs jump to the recorded pose within one frame; ``first_frame = 1`` skips it.
The kept frame k is at t = k * frame time, and the scale and the centre below are taken from the first kept frame.

Mapping
-------
Each keypoint of `mpc_mass.human.skeleton` (world positions, m) is the mean of one or more named BVH nodes (joints
or End Sites). `DEFAULT_JOINT_MAP` is for CMU-style skeletons (the CMU database's BVH conversions): neck ``Neck``,
head the middle of ``Head`` and its End Site (``Head`` alone without one), shoulder ``<Side>Arm``, elbow
``<Side>ForeArm``, wrist ``<Side>Hand``, hip ``<Side>UpLeg``, knee ``<Side>Leg``, ankle ``<Side>Foot``; pelvis and
hands are left to their skeleton defaults. ``joint_map`` entries (keypoint → node name or list of names) replace or
add to it. A node name also matches a file's namespaced name (``mixamorig:LeftArm``) when only one has that tail.

Units and transform
-------------------
p_world = Rz(yaw) (s A p_bvh - c) + (x, y, 0): s is metres per file unit (``units``: ``m``, ``cm``, ``mm``,
``inch`` or ``cmu`` = 0.0254 / 0.45 m, the CMU skeletons' length unit; or a number), or with ``height_m`` the
scale that makes the first frame's head keypoint stand as high above its mean ankle as `HumanBody.adult`'s of that
height. A is the axis change: for ``up = "y"`` (BVH's usual convention: Y up, the actor facing +Z, its left +X)
A maps (x, y, z)_bvh to (z, x, y)_world, A = [[0, 0, 1], [1, 0, 0], [0, 1, 0]] (a proper rotation, 120 deg about
(1, 1, 1)): up becomes world +z, an actor facing +Z faces world +x with its left on +y, as the project's body
frame; ``up = "z"`` takes the file's axes as the world's (A = I). c is, with ``center`` (default), the first frame's
mid-hip point in the horizontal plane (c_z = 0), so (x, y) is where the person starts; heights are kept (the
file's floor at 0 stays the world floor). Then ``yaw`` (rad) turns it about world z and (x, y) (m) places it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from mpc_mass.human.common import KEYPOINTS, rot_z
from mpc_mass.human.recordings import Recorded, RecordingError

_SIDES = {"left": "Left", "right": "Right"}
DEFAULT_JOINT_MAP: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "neck": ("Neck",), "head": ("Head", "EndSiteHead"),
    **{f"{s}_{kp}": (f"{S}{j}",) for s, S in _SIDES.items() for kp, j in (
        ("shoulder", "Arm"), ("elbow", "ForeArm"), ("wrist", "Hand"),
        ("hip", "UpLeg"), ("knee", "Leg"), ("ankle", "Foot"))},
})
UNITS: Mapping[str, float] = MappingProxyType({"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254,
                                               "cmu": 0.0254 / 0.45})
AXES: Mapping[str, np.ndarray] = MappingProxyType({
    "y": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
    "z": np.eye(3),
})
BVH_OPTIONS: tuple[str, ...] = ("joint_map", "units", "height_m", "up", "x", "y", "yaw", "center", "first_frame")


def read_bvh(
    path: str | Path,
    *,
    joint_map: Mapping[str, str | list[str]] | None = None,
    units: str | float = "cm",
    height_m: float | None = None,
    up: str = "y",
    x: float = 0.0,
    y: float = 0.0,
    yaw: float = 0.0,
    center: bool = True,
    first_frame: int = 0,
) -> Recorded:
    """Return the keypoint recording of a .bvh file (mapping, units and transform in the module docstring)."""
    p = Path(path)
    scale = _scale(p, units)
    if up not in AXES:
        raise RecordingError(f"{p}: key 'up': unknown up axis {up!r}; valid choices: {', '.join(map(repr, AXES))}")
    for key, value in (("x", x), ("y", y), ("yaw", yaw)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise RecordingError(f"{p}: key {key!r}: expected a finite number, got {value!r}")
    if height_m is not None and (isinstance(height_m, bool) or not isinstance(height_m, (int, float))
                                 or not (math.isfinite(height_m) and height_m > 0)):
        raise RecordingError(f"{p}: key 'height_m': expected a finite number > 0 (m), got {height_m!r}")
    if not isinstance(center, bool):
        raise RecordingError(f"{p}: key 'center': expected true or false, got {center!r}")
    if isinstance(first_frame, bool) or not isinstance(first_frame, int) or first_frame < 0:
        raise RecordingError(f"{p}: key 'first_frame': expected an integer >= 0 (a frame index), got {first_frame!r}")
    mapping = _mapping(p, joint_map)
    stat = _stat(p)
    frozen = tuple(sorted((k, tuple(v)) for k, v in mapping.items()))
    return _read(str(p.resolve()), stat, frozen, scale, height_m, up, float(x), float(y), float(yaw), center,
                 first_frame, str(p))


def _stat(p: Path) -> tuple[int, int]:
    """Return (mtime ns, size) of the file (the cache key's version), or raise RecordingError naming it."""
    try:
        st = p.stat()
    except OSError as exc:
        raise RecordingError(f"{p}: cannot open ({exc.strerror or exc})") from None
    if not p.is_file():
        raise RecordingError(f"{p}: not a file")
    return st.st_mtime_ns, st.st_size


def _scale(p: Path, units: str | float) -> float:
    """Return metres per file unit for `units` (a name of `UNITS` or a positive number)."""
    if isinstance(units, str):
        if units not in UNITS:
            raise RecordingError(f"{p}: key 'units': unknown unit {units!r}; valid choices: "
                                 f"{', '.join(map(repr, UNITS))} or a number (metres per file unit)")
        return UNITS[units]
    if isinstance(units, bool) or not isinstance(units, (int, float)) or not (math.isfinite(units) and units > 0):
        raise RecordingError(f"{p}: key 'units': expected one of {', '.join(map(repr, UNITS))} or a number > 0 "
                             f"(metres per file unit), got {units!r}")
    return float(units)


def _mapping(p: Path, joint_map: Mapping[str, Any] | None) -> dict[str, list[str]]:
    """Return keypoint → node names: the default map with `joint_map`'s entries over it (checked)."""
    out = {k: list(v) for k, v in DEFAULT_JOINT_MAP.items()}
    if joint_map is None:
        return out
    if not isinstance(joint_map, Mapping):
        raise RecordingError(f"{p}: key 'joint_map': expected a table keypoint = joint name(s), got {joint_map!r}")
    for key, value in joint_map.items():
        if key not in KEYPOINTS:
            raise RecordingError(f"{p}: key 'joint_map.{key}': unknown keypoint {key!r}; valid keypoints: "
                                 f"{', '.join(KEYPOINTS)}")
        names = [value] if isinstance(value, str) else value
        if not isinstance(names, (list, tuple)) or not names or not all(isinstance(n, str) and n for n in names):
            raise RecordingError(f"{p}: key 'joint_map.{key}': expected a joint name or a non-empty list of "
                                 f"names, got {value!r}")
        out[key] = list(names)
    return out


@lru_cache(maxsize=8)
def _read(resolved: str, stat: tuple[int, int], mapping: tuple[tuple[str, tuple[str, ...]], ...], scale: float,
          height_m: float | None, up: str, x: float, y: float, yaw: float, center: bool, first_frame: int,
          shown: str) -> Recorded:
    """Return the recording (cached per file version and options; a `Recorded` is immutable)."""
    import warnings

    import pybvh  # imports matplotlib: kept off the package's import

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            bvh = pybvh.read_bvh_file(resolved, world_up="+y" if up == "y" else "+z")
            positions = np.asarray(bvh.node_positions(), dtype=float)  # (F, N, 3), file units, file axes
    except (ValueError, IndexError, KeyError, TypeError, OSError) as exc:
        raise RecordingError(f"{shown}: cannot read as BVH ({exc})") from None
    if positions.ndim == 2:
        positions = positions[None]
    if first_frame >= len(positions):
        raise RecordingError(f"{shown}: key 'first_frame': {first_frame} is not below the file's "
                             f"{len(positions)} frame(s)")
    positions = positions[first_frame:]
    nodes = [n.name for n in bvh.nodes]
    index = _node_index(nodes)
    explicit = dict(mapping)
    names, columns = [], []
    for kp in KEYPOINTS:
        want = list(explicit.get(kp, ()))
        if kp == "head" and tuple(want) == DEFAULT_JOINT_MAP["head"] and "EndSiteHead" not in index:
            want = ["Head"]  # no End Site above the head: the Head joint itself
        if not want:
            continue
        missing = [n for n in want if n not in index]
        if missing:
            how = "joint_map" if kp in explicit and tuple(want) != DEFAULT_JOINT_MAP.get(kp) else "the default map"
            raise RecordingError(
                f"{shown}: key 'joint_map.{kp}': no joint {missing[0]!r} in the file (keypoint {kp!r} from {want},"
                f" {how}); the file's joints: {', '.join(nodes)}")
        names.append(kp)
        columns.append([index[n] for n in want])
    kp_file = np.stack([positions[:, c].mean(axis=1) for c in columns], axis=1)  # (F, K, 3)
    world = kp_file @ AXES[up].T
    if height_m is not None:
        scale = _height_scale(shown, names, world[0], height_m)
    world = world * scale
    if center:
        hips = world[0, [names.index("left_hip"), names.index("right_hip")]].mean(axis=0)
        world = world - np.array([hips[0], hips[1], 0.0])
    world = world @ rot_z(yaw).T + np.array([x, y, 0.0])
    t = np.arange(len(world)) * float(bvh.frame_time)
    return Recorded(t=t, keypoints=world, keypoint_names=tuple(names), source=shown)


def _node_index(nodes: list[str]) -> dict[str, int]:
    """Return node name → index, also by the tail after the last ':' where that tail is unique and not a name."""
    index = {n: i for i, n in enumerate(nodes)}
    tails: dict[str, list[int]] = {}
    for i, n in enumerate(nodes):
        if ":" in n:  # an End Site of a namespaced joint is EndSite<ns:joint>: its tail is EndSite<joint>
            tail = n.rsplit(":", 1)[1]
            tails.setdefault("EndSite" + tail if n.startswith("EndSite") else tail, []).append(i)
    for tail, found in tails.items():
        if len(found) == 1 and tail not in index:
            index[tail] = found[0]
    return index


def _height_scale(shown: str, names: list[str], frame: np.ndarray, height_m: float) -> float:
    """Return the scale making the frame's head-above-mean-ankle rise that of `HumanBody.adult(height_m)`."""
    from mpc_mass.human.body import HumanBody

    rest = HumanBody.adult(height_m).skeleton.rest_keypoints
    want = rest[KEYPOINTS.index("head"), 2] - 0.5 * (rest[KEYPOINTS.index("left_ankle"), 2]
                                                       + rest[KEYPOINTS.index("right_ankle"), 2])
    k = {n: i for i, n in enumerate(names)}
    got = frame[k["head"], 2] - 0.5 * (frame[k["left_ankle"], 2] + frame[k["right_ankle"], 2])
    if not got > 0:
        raise RecordingError(f"{shown}: key 'height_m': the first frame's head is not above its ankles "
                             f"(rise {got!r} in file units after the axis change): check 'up'")
    return float(want / got)


__all__ = ["AXES", "BVH_OPTIONS", "DEFAULT_JOINT_MAP", "UNITS", "read_bvh"]
