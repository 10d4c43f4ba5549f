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
