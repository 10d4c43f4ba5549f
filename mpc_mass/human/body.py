"""The human body: sixteen capsules, one or more per ISO/TS 15066 body region, in the body frame.

`HumanBody.adult`: sixteen capsules (fifteen with ``face=False``), standing, arms hanging at the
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

`HumanBody.skeleton` is the same body articulated (`mpc_mass.human.skeleton`): its capsules posed from named
keypoints or limb angles, the rest posture giving exactly these capsules.

Frames: the body frame has its origin on the floor between the feet, z up,
x forward (where the person faces), y to the person's left (see `mpc_mass.human`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mpc_mass.human.common import Pose, check_positive, rot_z
from mpc_mass.model.capsules import Capsule, CapsuleSet, CoalShapes

if TYPE_CHECKING:
    from mpc_mass.human.skeleton import Skeleton

# ISO/TS 15066 body-region names (the same as mpc_mass/data/iso_ts_15066_body_regions.toml).
REGIONS: tuple[str, ...] = (
    "skull_forehead", "face", "neck", "back_shoulders", "chest", "abdomen", "pelvis",
    "upper_arms_elbows", "lower_arms_wrists", "hands_fingers", "thighs_knees", "lower_legs",
)
REFERENCE_HEIGHT = 1.75  # m, the height the circumferences below are for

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
        check_positive(self, "height")

    @classmethod
    def adult(cls, height: float = REFERENCE_HEIGHT, face: bool = True) -> HumanBody:
        """Return a standing adult of `height` (m), body frame, from Drillis & Contini / Winter ratios (module doc)."""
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
            face_top = (_CHIN + _FACE_SPAN * (_TOP - _CHIN)) * h
            caps.append(Capsule("face", "face", (xf, 0, _CHIN * h + rf), (xf, 0, face_top), rf))
        caps += [
            Capsule("neck", "neck", (0, 0, _SHOULDER * h), (0, 0, _CHIN * h), r["neck"]),
            Capsule(
                "chest", "chest", (0, 0, _RIBS * h), (0, 0, _SHOULDER * h - r["chest"]), r["chest"], "back_shoulders"
            ),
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
                Capsule(
                    f"{side}_upper_arm", "upper_arms_elbows", (0, ya, _SHOULDER * h - r["upper_arm"]), elbow,
                    r["upper_arm"],
                ),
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
        return dataclasses.replace(base, coal_shapes=CoalShapes(base.radius, np.sqrt(base.axis_sq)))

    @functools.cached_property
    def skeleton(self) -> Skeleton:
        """Return the articulated form of this body (`mpc_mass.human.skeleton`; built on first use)."""
        from mpc_mass.human.skeleton import Skeleton

        return Skeleton.from_body(self)

    def in_world(self, pose: Pose) -> CapsuleSet:
        """Return the capsules in the world frame (m) for a body pose (x m, y m, yaw rad) on the floor z = 0."""
        x, y, yaw = pose
        return self.local.transformed(rot_z(float(yaw)), (float(x), float(y), 0.0))
