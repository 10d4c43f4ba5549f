"""The articulated body: `HumanBody.adult`'s capsules posed from named keypoints, or from limb angles.

Keypoints (body frame at rest: the capsule ends of `HumanBody.adult`; m)
-----------------------------------------------------------------------
Required (`REQUIRED_KEYPOINTS`):

* ``neck``: the base of the neck on the body axis at shoulder height (the neck capsule's lower end);
* ``head``: the centre of the head (the middle of the head capsule's axis);
* ``left_/right_shoulder``, ``_elbow``, ``_wrist``: the arm joint centres (upper arm: shoulder-elbow,
  lower arm: elbow-wrist);
* ``left_/right_hip``, ``_knee``, ``_ankle``: the leg joint centres (thigh: hip-knee, lower leg: knee-ankle).

Optional (`OPTIONAL_KEYPOINTS`):

* ``pelvis``: the mid-hip point (the pelvis capsule's lower end); default the mean of the two hips;
* ``left_/right_hand``: the end of the hand capsule's axis (a hand radius short of the fingertips); default the
  wrist plus the forearm vector (elbow to wrist) times the rest ratio hand / forearm length (the hand in line
  with the forearm, as at rest).

How the capsules follow the keypoints
-------------------------------------
Every capsule end is linear in the keypoints, with weights fixed from the rest body:

* limbs (upper arm, lower arm, hand, thigh, lower leg) span their two keypoints exactly;
* ``neck`` runs from ``neck`` toward ``head`` and ``head`` is centred on ``head``, both on the neck-head line at
  their rest fractions of it (so they stretch with it);
* ``chest``, ``abdomen``, ``pelvis`` lie on the pelvis-neck line at their rest fractions;
* ``face`` keeps its rest offset from ``head`` in the body frame (it turns with the body yaw only).

Posing is done in the body frame as ``rest_end + W (K - K_rest)`` (one matrix product), then moved to the world
like `HumanBody.in_world`; so the rest keypoints give the rest body bit for bit. Keypoints given in the world
(recordings) are first taken into the body frame of the recording's pose (x, y, yaw).

Limb angles (scripted motions)
------------------------------
A `(4, 3)` array, rows `CHAINS` (left_arm, right_arm, left_leg, right_leg), columns (azimuth, flexion, bend),
rad, zero at rest. Each chain turns about its root joint (shoulder / hip): by ``flexion`` about the body's
lateral axis (positive swings the limb forward and up), then by ``azimuth`` about the vertical (positive turns
it to the person's left). Its distal part (forearm and hand / lower leg) turns by a further ``bend`` about the
lateral axis of the turned limb: positive forward for an arm (elbow flexion; -`FOREARM_TILT` straightens the
rest elbow), and for a leg positive bends the knee backward (knee flexion).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from mpc_mass.human.common import KEYPOINTS, OPTIONAL_KEYPOINTS, REQUIRED_KEYPOINTS, Pose, rot_z
from mpc_mass.model.capsules import CapsuleSet

if TYPE_CHECKING:
    from mpc_mass.human.body import HumanBody

CHAINS: tuple[str, ...] = ("left_arm", "right_arm", "left_leg", "right_leg")
_CHAIN_POINTS = (
    ("left_shoulder", "left_elbow", "left_wrist", "left_hand"),
    ("right_shoulder", "right_elbow", "right_wrist", "right_hand"),
    ("left_hip", "left_knee", "left_ankle", "left_ankle"),  # no foot: the tip is the ankle
    ("right_hip", "right_knee", "right_ankle", "right_ankle"),
)
_BEND_SIGN = np.array([1.0, 1.0, -1.0, -1.0])  # knee flexion bends backward
_KP = {n: i for i, n in enumerate(KEYPOINTS)}
_CHAIN_INDEX = np.array([[_KP[n] for n in chain] for chain in _CHAIN_POINTS])
_LIMBS = {
    "upper_arm": ("shoulder", "elbow"), "lower_arm": ("elbow", "wrist"), "hand": ("wrist", "hand"),
    "thigh": ("hip", "knee"), "lower_leg": ("knee", "ankle"),
}
_ON_LINE = {"neck": ("neck", "head"), "head": ("neck", "head"),
            "chest": ("pelvis", "neck"), "abdomen": ("pelvis", "neck"), "pelvis": ("pelvis", "neck")}


def _rest_keypoints(caps: dict[str, Any]) -> np.ndarray:
    """Return the (n_kp, 3) rest keypoints (body frame, m) read off the rest capsules (module docstring)."""
    k = np.empty((len(KEYPOINTS), 3))
    k[_KP["neck"]] = caps["neck"].p0
    k[_KP["head"]] = 0.5 * (np.array(caps["head"].p0) + np.array(caps["head"].p1))
    k[_KP["pelvis"]] = caps["pelvis"].p0
    for side in ("left", "right"):
        for name, (a, b) in _LIMBS.items():
            k[_KP[f"{side}_{a}"]] = caps[f"{side}_{name}"].p0
            k[_KP[f"{side}_{b}"]] = caps[f"{side}_{name}"].p1
    return k


def _line_weights(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Return the weights (w_a, w_b) of the point on line a-b nearest p (p is on it for the adult body)."""
    f = float((p - a) @ (b - a) / ((b - a) @ (b - a)))
    return 1.0 - f, f


@dataclass(frozen=True, eq=False)
class Skeleton:
    """The adult body's capsules as linear functions of keypoints (body frame, m): rest ends, weights, rest keypoints.

    ``weights`` (2K, n_kp): row 2k gives capsule k's p0, row 2k+1 its p1. ``hand_ratio``: the rest hand length
    over the forearm length (the default hand keypoint).
    """

    names: tuple[Any, ...]
    regions: tuple[str, ...]
    back_regions: tuple[str | None, ...]
    radius: np.ndarray
    rest_ends: np.ndarray  # (2K, 3)
    rest_keypoints: np.ndarray  # (n_kp, 3)
    weights: np.ndarray  # (2K, n_kp)
    hand_ratio: float
    chain_rest: np.ndarray = field(init=False, repr=False)  # (4, 4, 3): each chain's root, mid, end, tip at rest
    chain_segments: np.ndarray = field(init=False, repr=False)  # (4, 3, 3): root-mid, mid-end, end-tip vectors

    def __post_init__(self) -> None:
        rest = self.rest_keypoints[_CHAIN_INDEX]
        seg = rest[:, 1:] - rest[:, :-1]
        for arr in (rest, seg):
            arr.setflags(write=False)
        object.__setattr__(self, "chain_rest", rest)
        object.__setattr__(self, "chain_segments", seg)

    @classmethod
    def from_body(cls, body: HumanBody) -> Skeleton:
        """Return the skeleton of a `HumanBody.adult` body (ValueError for a body without its capsule names)."""
        caps = {c.name: c for c in body.capsules}
        need = ["head", "neck", "chest", "abdomen", "pelvis"] + [
            f"{s}_{n}" for s in ("left", "right") for n in _LIMBS]
        missing = [n for n in need if n not in caps]
        extra = [n for n in caps if n not in need and n != "face"]
        if missing or extra:
            raise ValueError(
                f"articulated motions need a HumanBody.adult body (capsules {', '.join(need)}, optional face); "
                f"missing {missing}, unknown {extra}"
            )
        rest = _rest_keypoints(caps)
        local = body.local
        ends = np.empty((2 * len(local), 3))
        ends[0::2], ends[1::2] = local.p0, local.p1
        w = np.zeros((len(ends), len(KEYPOINTS)))
        for k, name in enumerate(local.names):
            limb = name.split("_", 1)[1] if name.startswith(("left_", "right_")) else None
            if limb in _LIMBS:
                side = name.split("_", 1)[0]
                a, b = _LIMBS[limb]
                w[2 * k, _KP[f"{side}_{a}"]] = w[2 * k + 1, _KP[f"{side}_{b}"]] = 1.0
            elif name in _ON_LINE:
                ia, ib = (_KP[n] for n in _ON_LINE[name])
                for j in (2 * k, 2 * k + 1):
                    w[j, ia], w[j, ib] = _line_weights(ends[j], rest[ia], rest[ib])
            else:  # face: rigid with the head
                w[2 * k, _KP["head"]] = w[2 * k + 1, _KP["head"]] = 1.0
        forearm = rest[_KP["left_wrist"]] - rest[_KP["left_elbow"]]
        hand = rest[_KP["left_hand"]] - rest[_KP["left_wrist"]]
        for arr in (rest, ends, w):
            arr.setflags(write=False)
        return cls(local.names, local.regions, local.back_regions, local.radius, ends, rest, w,
                   float(np.linalg.norm(hand) / np.linalg.norm(forearm)))

    def chain_keypoints(self, angles: np.ndarray) -> np.ndarray:
        """Return the (n_kp, 3) keypoints (body frame, m) for (4, 3) limb angles (rad; module docstring)."""
        return self.chain_keypoints_many(np.asarray(angles, dtype=float)[None])[0]

    def chain_keypoints_many(self, angles: np.ndarray) -> np.ndarray:
        """Return (n, n_kp, 3) keypoints (body frame, m) for n sets of (4, 3) limb angles (n, 4, 3) (rad), each as
        `chain_keypoints` gives it."""
        a = np.asarray(angles, dtype=float)
        out = np.broadcast_to(self.rest_keypoints, (len(a),) + self.rest_keypoints.shape).copy()
        moved = a.reshape(len(a), -1).any(axis=1)  # at rest (a hanging arm between reaches): nothing to turn
        if not moved.any():
            return out
        a = a[moved]
        c, s = np.cos(a), np.sin(a)  # (m, 4, 3): azimuth, flexion, bend
        ca, sa, cf, sf = c[..., 0], s[..., 0], c[..., 1], s[..., 1]
        cb, sb = c[..., 2], s[..., 2] * _BEND_SIGN
        # R1 = Rz(az) Ry(-fl) and R2 = R1 Ry(-bend), minus the identity: exactly zero at rest
        d1 = np.empty(a.shape[:2] + (3, 3))
        d1[..., 0, 0], d1[..., 0, 1], d1[..., 0, 2] = ca * cf - 1.0, -sa, -ca * sf
        d1[..., 1, 0], d1[..., 1, 1], d1[..., 1, 2] = sa * cf, ca - 1.0, -sa * sf
        d1[..., 2, 0], d1[..., 2, 1], d1[..., 2, 2] = sf, 0.0, cf - 1.0
        r1 = d1 + _EYE
        # R1 Ry(-b): columns 0 and 2 mix, column 1 is kept
        d2 = np.empty_like(d1)
        d2[..., 0] = r1[..., 0] * cb[..., None] + r1[..., 2] * sb[..., None]
        d2[..., 1] = r1[..., 1]
        d2[..., 2] = r1[..., 2] * cb[..., None] - r1[..., 0] * sb[..., None]
        d2 -= _EYE
        rest, seg = self.chain_rest, self.chain_segments
        mid = rest[:, 1] + (d1 @ seg[:, 0, :, None])[..., 0]
        turned = np.swapaxes(d2 @ np.swapaxes(seg[:, 1:], -1, -2), -1, -2)  # (m, 4, 2, 3)
        end = rest[:, 2] + (mid - rest[:, 1]) + turned[..., 0, :]
        tip = rest[:, 3] + (end - rest[:, 2]) + turned[..., 1, :]
        posed = out[moved]
        posed[:, _CHAIN_INDEX[:, 1]], posed[:, _CHAIN_INDEX[:2, 2]] = mid, end[:, :2]
        posed[:, _CHAIN_INDEX[:2, 3]], posed[:, _CHAIN_INDEX[2:, 2]] = tip[:, :2], end[:, 2:]
        out[moved] = posed
        return out

    def complete(self, names: tuple[str, ...], keypoints: np.ndarray) -> np.ndarray:
        """Return all (n_kp, 3) keypoints in `KEYPOINTS` order from named ones (defaults for the optional ones)."""
        idx = {n: i for i, n in enumerate(names)}
        out = np.empty((len(KEYPOINTS), 3))
        for n in REQUIRED_KEYPOINTS:
            out[_KP[n]] = keypoints[idx[n]]
        out[_KP["pelvis"]] = keypoints[idx["pelvis"]] if "pelvis" in idx else 0.5 * (
            out[_KP["left_hip"]] + out[_KP["right_hip"]])
        for side in ("left", "right"):
            hand = f"{side}_hand"
            if hand in idx:
                out[_KP[hand]] = keypoints[idx[hand]]
            else:
                wrist = out[_KP[f"{side}_wrist"]]
                out[_KP[hand]] = wrist + self.hand_ratio * (wrist - out[_KP[f"{side}_elbow"]])
        return out

    def in_world(self, pose: Pose, local_keypoints: np.ndarray) -> CapsuleSet:
        """Return the capsules (world frame, m) for keypoints in the body frame of `pose` (x m, y m, yaw rad)."""
        ends = self.rest_ends + self.weights @ (local_keypoints - self.rest_keypoints)
        rot, t = rot_z(float(pose[2])), np.array((float(pose[0]), float(pose[1]), 0.0))
        p0, p1 = ends[0::2] @ rot.T + t, ends[1::2] @ rot.T + t  # as CapsuleSet.transformed
        return CapsuleSet(self.names, self.regions, p0, p1, self.radius, self.back_regions, rot @ _EX)

    def from_world(self, pose: Pose, names: tuple[str, ...], keypoints: np.ndarray) -> CapsuleSet:
        """Return the capsules (world frame, m) for named world keypoints (m), the body frame at `pose`."""
        full = self.complete(names, keypoints)
        rot, t = rot_z(float(pose[2])), np.array((float(pose[0]), float(pose[1]), 0.0))
        return self.in_world(pose, (full - t) @ rot)

    def end_velocities(self, motion: Any, t: float, step: float) -> np.ndarray:
        """Return (K, 2, 3): world velocities (m/s) of the capsule ends of an articulated motion at t (s).

        The ends are W K + R(yaw) c + o in the world (c: the rest offsets not carried by keypoints, the face's), so
        v = W dK/dt + omega z x (R c) for world keypoints (a recording's interpolation slope, analytic), and
        v = v_o + R W dK_local/dt + omega z x (R e_local) for limb angles, with dK_local/dt a central difference
        of the limb kinematics over +-`step` s and the body-frame motion (v_o, omega) the motion's own.
        """
        return self.posed_and_velocities(motion, t, step)[1]

    def posed_and_velocities(self, motion: Any, t: float, step: float) -> tuple[CapsuleSet, np.ndarray]:
        """Return (`posed(motion, t)`, `end_velocities(motion, t, step)`): the capsules (world, m) and their (K, 2, 3)
        end velocities (m/s, world) from one pass of the limb kinematics (the posture and its two neighbours)."""
        pose = motion.pose(t)
        vx, vy = motion.velocity(t)
        w = float(motion.yaw_rate(t))
        rot = rot_z(float(pose[2]))
        if callable(getattr(motion, "limb_angles", None)):
            ahead, behind, now = self.chain_keypoints_many(
                np.stack([motion.limb_angles(t + step), motion.limb_angles(t - step), motion.limb_angles(t)]))
            caps = self.in_world(pose, now)
            k_dot = (ahead - behind) / (2.0 * step)
            local = self.rest_ends + self.weights @ (now - self.rest_keypoints)
            v, arm = (self.weights @ k_dot) @ rot.T, local @ rot.T
            v[:, 0] += vx
            v[:, 1] += vy
        else:
            caps = self.from_world(pose, motion.keypoint_names, motion.keypoints_at(t))
            v = self.weights @ self.complete(motion.keypoint_names, motion.keypoint_velocities(t))
            arm = (self.rest_ends - self.weights @ self.rest_keypoints) @ rot.T
        v[:, 0] -= w * arm[:, 1]
        v[:, 1] += w * arm[:, 0]
        return caps, v.reshape(-1, 2, 3)

    def posed(self, motion: Any, t: float) -> CapsuleSet:
        """Return the capsules (world frame, m) of an articulated motion at t (s): limb angles or world keypoints."""
        pose = motion.pose(t)
        if callable(getattr(motion, "limb_angles", None)):
            return self.in_world(pose, self.chain_keypoints(motion.limb_angles(t)))
        return self.from_world(pose, motion.keypoint_names, motion.keypoints_at(t))


_EX = np.array([1.0, 0.0, 0.0])
_EYE = np.eye(3)


__all__ = ["CHAINS", "KEYPOINTS", "OPTIONAL_KEYPOINTS", "REQUIRED_KEYPOINTS", "Skeleton"]
