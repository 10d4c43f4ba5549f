"""Tests for mpc_mass.human.perception: closest pairs against the body, hand-computed (analytic and coal)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from human_reference import FACING_ORIGIN_FROM_PLUS_X, R_CHEST, R_HEAD, R_PELVIS, H

from mpc_mass.human import HumanBody, perceive


def test_end_effector_in_front_of_the_hips_sees_the_pelvis():
    # Human at (1.2, 0), yaw pi (facing the base); robot point at (0, 0, 1.0).
    # z = 1.0 lies within the pelvis axis (0.530 H = 0.9275 .. 0.580 H = 1.015), axis at x = 1.2:
    #   pelvis  1.2 - 0.98/2pi            = 1.04403
    #   abdomen hypot(1.2, 0.015) - 0.84/2pi = 1.06640   (axis starts at 1.015)
    #   chest   hypot(1.2, 0.1025) - 0.96/2pi = 1.05158  (axis starts at 0.630 H = 1.1025)
    #   thighs  hypot(1.2, 0.078, 0.0725) - 0.56/2pi = 1.1156, arms > 1.15
    world = HumanBody.adult().in_world(FACING_ORIGIN_FROM_PLUS_X)
    for backend in ("analytic", "coal"):
        p = perceive(world, np.array([0.0, 0.0, 1.0]), backend=backend)
        assert p.region == "pelvis"
        assert p.d == pytest.approx(1.2 - R_PELVIS, abs=1e-9)
        np.testing.assert_allclose(p.u, (1, 0, 0), atol=1e-9)
        assert p.theta == pytest.approx(math.pi / 2)
        np.testing.assert_allclose(p.human_point, (1.2 - R_PELVIS, 0, 1.0), atol=1e-9)
        np.testing.assert_allclose(p.robot_point, (0, 0, 1.0), atol=1e-12)
        assert p.robot_link == 0


def test_point_above_the_head_sees_the_skull():
    world = HumanBody.adult().in_world(FACING_ORIGIN_FROM_PLUS_X)
    p = perceive(world, np.array([1.2, 0.0, 2.0]))
    assert (p.region, p.d) == ("skull_forehead", pytest.approx(2.0 - H))
    np.testing.assert_allclose(p.u, (0, 0, -1), atol=1e-12)
    assert p.theta == pytest.approx(math.pi / 2)


def test_point_at_eye_level_sees_the_face_or_the_skull_without_face():
    # Robot point 0.5 m in front of the body axis at z = 1.60, within the face axis (1.5905 .. 1.6135)
    # at body x = r_head - r_face + 0.0114 H: face d = 0.5 - (r_head + 0.0114 H) = 0.3894. Others:
    #   skull hypot(0.5, 1.6132 - 1.60) - r_head = 0.4095, chest hypot(0.5, 1.60 - 1.2787) - r_chest = 0.4415,
    #   neck hypot(0.5, 1.60 - 1.5225) - r_neck = 0.4455.
    # (From 1.2 m away the chest's shoulder cap, 1.0895, beats the skull, 1.1094: capsules are round.)
    x = np.array([0.7, 0.0, 1.60])
    p = perceive(HumanBody.adult().in_world(FACING_ORIGIN_FROM_PLUS_X), x)
    assert p.region == "face"
    assert p.d == pytest.approx(0.5 - R_HEAD - 0.0114 * H)
    p = perceive(HumanBody.adult(face=False).in_world(FACING_ORIGIN_FROM_PLUS_X), x)
    head_axis_bottom = 0.870 * H + R_HEAD
    assert p.region == "skull_forehead"
    assert p.d == pytest.approx(math.hypot(0.5, head_axis_bottom - 1.60) - R_HEAD)


@pytest.mark.parametrize(
    "xy, theta",
    [((0.0, 1.5), 0.0), ((0.0, -1.5), math.pi), ((1.5, 1.5), math.pi / 4), ((-1.5, 0.0), math.pi / 2)],
)
def test_theta_is_the_angle_to_world_y(xy, theta):
    x, y = xy
    world = HumanBody.adult().in_world((x, y, math.atan2(-y, -x)))
    p = perceive(world, np.array([0.0, 0.0, 1.0]))
    assert p.theta == pytest.approx(theta, abs=1e-9)
    np.testing.assert_allclose(p.u, np.array([x, y, 0.0]) / math.hypot(x, y), atol=1e-9)
    assert p.d == pytest.approx(math.hypot(x, y) - R_PELVIS)


def test_robot_behind_the_person_sees_the_back():
    x = np.array([0.0, 0.0, 1.2])  # chest height: chest axis 1.1025 .. 1.2787
    facing = perceive(HumanBody.adult().in_world(FACING_ORIGIN_FROM_PLUS_X), x)
    away = perceive(HumanBody.adult().in_world((1.2, 0.0, 0.0)), x)
    assert (facing.region, away.region) == ("chest", "back_shoulders")
    assert facing.d == pytest.approx(1.2 - R_CHEST) and away.d == pytest.approx(1.2 - R_CHEST)


def test_robot_capsule_against_the_body():
    # Forearm-like capsule along world x at chest height, ending 0.4 m from the chest axis:
    # chest d = 0.4 - 0.05 - r_chest = 0.2972; the nearest arm is hypot(0.4, 0.1773) - 0.0493 - 0.05 = 0.3382.
    world = HumanBody.adult().in_world(FACING_ORIGIN_FROM_PLUS_X)
    robot = [("link6", (0.0, 0.0, 1.2), (0.8, 0.0, 1.2), 0.05), ("link2", (0.0, 0.0, 0.3), (0.0, 0.0, 0.6), 0.06)]
    for backend in ("analytic", "coal"):
        p = perceive(world, robot, backend=backend)
        assert (p.robot_link, p.region) == ("link6", "chest")
        assert p.d == pytest.approx(0.4 - 0.05 - R_CHEST, abs=1e-9)
        np.testing.assert_allclose(p.robot_point, (0.85, 0, 1.2), atol=1e-9)
        np.testing.assert_allclose(p.human_point, (1.2 - R_CHEST, 0, 1.2), atol=1e-9)
        np.testing.assert_allclose(p.u, (1, 0, 0), atol=1e-9)


def test_unknown_backend_is_rejected():
    with pytest.raises(ValueError, match="analytic, coal"):
        perceive(HumanBody.adult().in_world((1, 0, 0)), np.zeros(3), backend="fcl")
