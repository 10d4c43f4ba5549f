"""Reference values shared by the human tests: documented body dimensions and a standard placement."""

from __future__ import annotations

import math
from pathlib import Path

from mpc_mass.human import Capsule, HumanBody

DATA = Path(__file__).parent / "data"
H = 1.75
# Radii documented in the module: r = circumference / (2 pi) at H = 1.75 m.
R_PELVIS = 0.98 / (2 * math.pi)
R_CHEST = 0.96 / (2 * math.pi)
R_HEAD = 0.57 / (2 * math.pi)
R_UPPER_ARM = 0.31 / (2 * math.pi)
FACING_ORIGIN_FROM_PLUS_X = (1.2, 0.0, math.pi)  # standing at (1.2, 0), facing the robot base


def caps_by_name(body: HumanBody) -> dict[str, Capsule]:
    """Return the body's capsules by name (body frame)."""
    return {c.name: c for c in body.capsules}
R_FOREARM = 0.26 / (2 * math.pi)
R_HAND = 0.21 / (2 * math.pi)
FOREARM_TILT = math.radians(10.0)


def arm_lengths(h: float = H) -> tuple[float, float, float]:
    """Return the documented (upper arm, forearm, hand) capsule axis lengths (m) of HumanBody.adult(h)."""
    s = h / H
    return (0.188 * h - R_UPPER_ARM * s, (0.630 - 0.485) * h / math.cos(FOREARM_TILT), 0.108 * h - R_HAND * s)


def shoulder(side: str, h: float = H) -> tuple[float, float, float]:
    """Return the documented shoulder joint centre (body frame, m): the upper arm capsule's top end."""
    s = h / H
    y = 0.5 * 0.259 * h - R_UPPER_ARM * s
    return (0.0, y if side == "left" else -y, 0.818 * h - R_UPPER_ARM * s)
