"""Helpers shared by the human modules: the pose type, angle wrapping, parameter checks."""

from __future__ import annotations

import math

import numpy as np

Pose = tuple[float, float, float]  # world x (m), y (m), yaw (rad) of a body frame


def wrap(angle: float) -> float:
    """Return the angle (rad) wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def check_positive(obj: object, *names: str, allow_zero: bool = False) -> None:
    """Raise ValueError unless the named attributes of `obj` are finite and > 0 (>= 0 with allow_zero)."""
    for name in names:
        value = getattr(obj, name)
        ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
        if not ok:
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{type(obj).__name__}.{name} must be finite and {bound}, got {value!r}")


def check_seed(obj: object) -> None:
    """Raise ValueError unless `obj.seed` is a non-negative int."""
    if not isinstance(obj.seed, (int, np.integer)) or isinstance(obj.seed, bool) or obj.seed < 0:
        raise ValueError(f"{type(obj).__name__}.seed must be a non-negative int, got {obj.seed!r}")

# Keypoint names of the articulated body (`mpc_mass.human.skeleton`), in the skeleton's order.
REQUIRED_KEYPOINTS: tuple[str, ...] = (
    "neck", "head",
    "left_shoulder", "left_elbow", "left_wrist", "right_shoulder", "right_elbow", "right_wrist",
    "left_hip", "left_knee", "left_ankle", "right_hip", "right_knee", "right_ankle",
)
OPTIONAL_KEYPOINTS: tuple[str, ...] = ("pelvis", "left_hand", "right_hand")
KEYPOINTS: tuple[str, ...] = REQUIRED_KEYPOINTS + OPTIONAL_KEYPOINTS


def rot_z(yaw: float) -> np.ndarray:
    """Return the 3x3 rotation about world z by `yaw` (rad)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
