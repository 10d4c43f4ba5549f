"""Tests for mpc_mass.human.body: the adult capsule body against the anthropometric ratios; the re-exports."""

from __future__ import annotations

import math

import numpy as np
import pytest
from human_reference import R_PELVIS, H, caps_by_name

import mpc_mass.human
from mpc_mass.human import REGIONS, Capsule, HumanBody
from mpc_mass.safety import iso15066


def test_regions_are_the_iso_data_file_regions():
    assert set(REGIONS) == set(iso15066.body_regions())
    body = HumanBody.adult()
    assert {c.region for c in body.capsules} == set(REGIONS) - {"back_shoulders"}
    assert {c.back_region for c in body.capsules} == {None, "back_shoulders"}


def test_adult_landmarks_follow_the_anthropometric_ratios():
    c = caps_by_name(HumanBody.adult(H))
    assert c["head"].p1[2] + c["head"].radius == pytest.approx(1.0 * H)  # head top
    assert c["head"].p0[2] - c["head"].radius == pytest.approx(0.870 * H)  # chin
    assert c["chest"].p1[2] + c["chest"].radius == pytest.approx(0.818 * H)  # shoulder top
    assert c["left_upper_arm"].p1[2] == pytest.approx(0.630 * H)  # elbow
    assert c["left_lower_arm"].p1[2] == pytest.approx(0.485 * H)  # wrist
    assert c["left_thigh"].p0[2] == pytest.approx(0.530 * H)  # hip
    assert c["left_thigh"].p1[2] == pytest.approx(0.285 * H)  # knee
    assert c["left_lower_leg"].p1[2] == pytest.approx(0.039 * H)  # ankle
    # outer surface of the arms at half the shoulder width, of the thighs at half the hip width
    assert c["left_upper_arm"].p0[1] + c["left_upper_arm"].radius == pytest.approx(0.259 * H / 2)
    assert c["right_upper_arm"].p0[1] - c["right_upper_arm"].radius == pytest.approx(-0.259 * H / 2)
    assert c["left_thigh"].p0[1] + c["left_thigh"].radius == pytest.approx(0.191 * H / 2)
    # hand: wrist to fingertip surface = 0.108 H
    hand = c["left_hand"]
    assert np.linalg.norm(np.subtract(hand.p1, hand.p0)) + hand.radius == pytest.approx(0.108 * H)
    assert c["pelvis"].radius == pytest.approx(R_PELVIS)
    assert min(cap.p1[2] - cap.radius for cap in c.values()) >= 0.0  # nothing below the floor
    assert len(c) == 16 and len(caps_by_name(HumanBody.adult(face=False))) == 15


def test_height_scaling_scales_every_length():
    small, big = HumanBody.adult(1.6), HumanBody.adult(3.2)
    assert [c.name for c in small.capsules] == [c.name for c in big.capsules]
    for a, b in zip(small.capsules, big.capsules):
        np.testing.assert_allclose(b.p0, 2 * np.array(a.p0), atol=1e-12)
        np.testing.assert_allclose(b.p1, 2 * np.array(a.p1), atol=1e-12)
        assert b.radius == pytest.approx(2 * a.radius, abs=1e-12)


def test_in_world_places_and_turns_the_body():
    body = HumanBody.adult()
    w = body.in_world((1.2, -0.5, math.pi / 2))  # facing +y: body x -> world y, body y (left) -> world -x
    arm = w[w.names.index("left_upper_arm")]
    local = caps_by_name(body)["left_upper_arm"]
    np.testing.assert_allclose(arm.p0, (1.2 - local.p0[1], -0.5 + local.p0[0], local.p0[2]), atol=1e-12)
    np.testing.assert_allclose(w.forward, (0.0, 1.0, 0.0), atol=1e-12)
    assert [c.region for c in w] == [c.region for c in body.capsules]


def test_bad_body_inputs_are_rejected():
    with pytest.raises(ValueError, match="unknown body region 'elbow'"):
        HumanBody((Capsule("a", "elbow", (0, 0, 0), (0, 0, 1), 0.1),))
    with pytest.raises(ValueError, match="radius"):
        Capsule("a", "chest", (0, 0, 0), (0, 0, 1), -0.1)
    with pytest.raises(ValueError, match="height"):
        HumanBody.adult(0.0)


def test_the_package_re_exports_every_public_name_of_the_old_module():
    old = [
        "Approach", "BACKENDS", "Capsule", "CapsuleSet", "Circle", "HumanBody", "Motion", "PerceivedHuman",
        "Perception", "REGIONS", "RandomWalk", "Recorded", "RecordingError", "Sensor", "make_motion", "perceive",
        "perceive_points", "save_recording", "UNKNOWN_REGION", "REFERENCE_HEIGHT", "Pose", "Vec3",
    ]
    assert set(old) <= set(mpc_mass.human.__all__)
    import importlib

    for name in mpc_mass.human.__all__:  # each name is the object its defining module holds
        value = getattr(mpc_mass.human, name)
        home = getattr(value, "__module__", None)
        if home and home.startswith("mpc_mass.") and hasattr(importlib.import_module(home), name):
            assert getattr(importlib.import_module(home), name) is value, name
    from mpc_mass.model import capsules

    assert mpc_mass.human.CapsuleSet is capsules.CapsuleSet and mpc_mass.human.Capsule is capsules.Capsule
