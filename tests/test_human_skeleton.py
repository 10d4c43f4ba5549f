"""Tests for mpc_mass.human.skeleton and keypoint recordings: the rest body bit for bit, limbs on their keypoints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from human_reference import R_HAND, arm_lengths, shoulder

from mpc_mass.human import (
    KEYPOINTS,
    OPTIONAL_KEYPOINTS,
    REQUIRED_KEYPOINTS,
    HumanBody,
    Recorded,
    RecordingError,
    body_at,
    end_velocities,
    perceive,
    save_recording,
)

LIMBS = {"upper_arm": ("shoulder", "elbow"), "lower_arm": ("elbow", "wrist"), "hand": ("wrist", "hand"),
         "thigh": ("hip", "knee"), "lower_leg": ("knee", "ankle")}


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("height,face", [(1.75, True), (1.62, False), (1.93, True)])
def test_the_rest_skeleton_is_the_adult_body_bit_for_bit(height, face):
    body = HumanBody.adult(height, face=face)
    sk = body.skeleton
    for pose in [(0.0, 0.0, 0.0), (1.2, 0.0, math.pi), (0.37, -1.9, 2.1), (-0.8, 0.6, -0.4)]:
        got, want = sk.in_world(pose, sk.chain_keypoints(np.zeros((4, 3)))), body.in_world(pose)
        assert got.names == want.names and got.regions == want.regions and got.back_regions == want.back_regions
        for name in ("p0", "p1", "radius", "forward"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), name


def _rest_world_keypoints(body: HumanBody, pose) -> np.ndarray:
    """Return the rest keypoints (KEYPOINTS order) in the world at pose, from the body's own capsules."""
    caps = {c.name: c for c in body.in_world(pose)}
    kp = {"neck": caps["neck"].p0, "pelvis": caps["pelvis"].p0,
          "head": 0.5 * (np.array(caps["head"].p0) + np.array(caps["head"].p1))}
    for side in ("left", "right"):
        for limb, (a, b) in LIMBS.items():
            kp[f"{side}_{a}"], kp[f"{side}_{b}"] = caps[f"{side}_{limb}"].p0, caps[f"{side}_{limb}"].p1
    return np.array([kp[n] for n in KEYPOINTS])


def _moving_recording(body: HumanBody, names: tuple[str, ...], seed: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Return (t, keypoints (T, K, 3)): the rest body walking and turning, every keypoint jittered by up to 8 cm."""
    rng = np.random.default_rng(seed)
    t = np.array([0.0, 0.4, 1.0, 1.7])
    frames = []
    for tk in t:
        pose = (1.0 + 0.3 * tk, -0.5 + 0.2 * tk, 2.5 + 0.4 * tk)
        kp = _rest_world_keypoints(body, pose) + rng.uniform(-0.08, 0.08, (len(KEYPOINTS), 3))
        frames.append(kp[[KEYPOINTS.index(n) for n in names]])
    return t, np.array(frames)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
@pytest.mark.parametrize("names", [KEYPOINTS, REQUIRED_KEYPOINTS[::-1]], ids=["all", "required-reversed"])
def test_a_keypoint_recording_puts_every_limb_capsule_on_its_keypoints(tmp_path, suffix, names):
    body = HumanBody.adult(1.8)
    t, kp = _moving_recording(body, names)
    rec = Recorded.from_file(save_recording(tmp_path / f"kp{suffix}", t, keypoints=kp, keypoint_names=names))
    assert rec.articulated
    idx = {n: i for i, n in enumerate(names)}
    for tq in (0.0, 0.4, 0.73, 1.31, 1.7):
        want = CubicSpline(t, kp, axis=0)(tq)  # the recording's spline (not-a-knot), built independently
        caps = {c.name: c for c in body_at(body, rec, tq)}
        for side in ("left", "right"):
            if f"{side}_hand" not in idx:  # the documented default: in line with the forearm, rest proportion
                wr, el = want[idx[f"{side}_wrist"]], want[idx[f"{side}_elbow"]]
                _, lf, lh = arm_lengths(1.8)
                want_hand = wr + (lh / lf) * (wr - el)
            else:
                want_hand = want[idx[f"{side}_hand"]]
            for limb, (ka, kb) in LIMBS.items():
                c = caps[f"{side}_{limb}"]
                pa = want[idx[f"{side}_{ka}"]]
                pb = want_hand if kb == "hand" else want[idx[f"{side}_{kb}"]]
                np.testing.assert_allclose(c.p0, pa, atol=1e-9, rtol=0)
                np.testing.assert_allclose(c.p1, pb, atol=1e-9, rtol=0)
        # torso on the pelvis-neck line (pelvis: mid-hip unless given), the head centred on its keypoint
        neck = want[idx["neck"]]
        pelvis = want[idx["pelvis"]] if "pelvis" in idx else 0.5 * (want[idx["left_hip"]] + want[idx["right_hip"]])
        np.testing.assert_allclose(caps["pelvis"].p0, pelvis, atol=1e-9, rtol=0)
        axis = (neck - pelvis) / np.linalg.norm(neck - pelvis)
        for name in ("chest", "abdomen"):
            for p in (caps[name].p0, caps[name].p1):
                off = np.asarray(p) - pelvis
                np.testing.assert_allclose(off, (off @ axis) * axis, atol=1e-9, rtol=0)
        mid = 0.5 * (np.array(caps["head"].p0) + np.array(caps["head"].p1))
        np.testing.assert_allclose(mid, want[idx["head"]], atol=1e-9, rtol=0)
        np.testing.assert_allclose(caps["neck"].p0, neck, atol=1e-9, rtol=0)


def test_the_closest_point_follows_a_recorded_hand_moving_toward_a_robot_point():
    # frame 0: the rest body at (1, 0) facing the base (-x); frame 1: the right arm straight out toward the base
    body = HumanBody.adult()
    pose = (1.0, 0.0, math.pi)
    rest = _rest_world_keypoints(body, pose)
    lu, lf, lh = arm_lengths()
    s = np.array(pose[:2] + (0.0,)) + _rot(math.pi) @ np.array(shoulder("right"))
    reached = rest.copy()
    for name, length in (("right_elbow", lu), ("right_wrist", lu + lf), ("right_hand", lu + lf + lh)):
        reached[KEYPOINTS.index(name)] = s + length * np.array([-1.0, 0.0, 0.0])
    rec = Recorded(t=[0.0, 1.0], keypoints=[rest, reached], keypoint_names=KEYPOINTS)
    robot = s + (lu + lf + lh + 0.25) * np.array([-1.0, 0.0, 0.0])  # 25 cm beyond the reached hand's axis end
    p = perceive(body_at(body, rec, 1.0), robot)
    tip = s + (lu + lf + lh) * np.array([-1.0, 0.0, 0.0])
    assert p.region == "hands_fingers"
    np.testing.assert_allclose(p.human_point, tip + R_HAND * np.array([-1.0, 0.0, 0.0]), atol=1e-9)
    assert p.d == pytest.approx(0.25 - R_HAND, abs=1e-9)
    # half way, the hand keypoints are half way: the closest point is still the hand, nearer the body
    half = perceive(body_at(body, rec, 0.5), robot)
    assert half.region == "hands_fingers" and half.d > p.d + 0.05


def test_a_keypoint_recording_missing_or_misnaming_a_keypoint_is_refused(tmp_path):
    body = HumanBody.adult()
    names = tuple(n for n in KEYPOINTS if n != "left_knee")
    t, kp = _moving_recording(body, names)
    np.savez(tmp_path / "bad.npz", t=t, keypoints=kp, keypoint_names=np.array(names))
    with pytest.raises(RecordingError, match=r"bad\.npz: key 'keypoint_names': missing left_knee; valid keypoint "
                                             r"names: required neck, head, .*; optional pelvis, left_hand"):
        Recorded.from_file(tmp_path / "bad.npz")
    typo = ("left_knee_cap",) + names
    t, kp = _moving_recording(body, names)
    kp = np.concatenate((kp[:, :1], kp), axis=1)
    header = "t," + ",".join(f"{n}_{a}" for n in typo for a in "xyz")
    rows = "\n".join(",".join(str(v) for v in [tk] + list(f.ravel())) for tk, f in zip(t, kp))
    (tmp_path / "bad.csv").write_text("# a comment\n" + header + "\n" + rows + "\n")
    with pytest.raises(RecordingError, match=r"bad\.csv: line 2 \(header\) keypoint columns: missing left_knee; "
                                             r"unknown left_knee_cap; valid keypoint names: required"):
        Recorded.from_file(tmp_path / "bad.csv")
    assert set(OPTIONAL_KEYPOINTS) | set(REQUIRED_KEYPOINTS) == set(KEYPOINTS)


def test_articulation_needs_the_adult_capsules():
    from mpc_mass.human import Capsule

    odd = HumanBody((Capsule("blob", "chest", (0, 0, 0.5), (0, 0, 1.5), 0.2),))
    with pytest.raises(ValueError, match="need a HumanBody.adult body.*missing"):
        _ = odd.skeleton


def test_keypoint_recording_end_velocities_match_a_five_point_stencil_of_body_at():
    body = HumanBody.adult(1.8)
    t, kp = _moving_recording(body, KEYPOINTS[:-1])  # right_hand from its default
    rec = Recorded(t=t, keypoints=kp, keypoint_names=KEYPOINTS[:-1])
    h = 1e-4

    def ends(tk):
        c = body_at(body, rec, tk)
        return np.stack((c.p0, c.p1), axis=1)

    for tq in (0.2, 0.81, 1.5):  # inside frames (between frames: the spline's derivative)
        fd = (-ends(tq + 2 * h) + 8 * ends(tq + h) - 8 * ends(tq - h) + ends(tq - 2 * h)) / (12 * h)
        np.testing.assert_allclose(end_velocities(body, rec, tq), fd, atol=1e-6)
    assert not end_velocities(body, rec, 5.0).any()  # held after the last frame
