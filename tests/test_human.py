"""Tests for mpc_mass.human: body geometry, motions, recordings, perception (hand-computed references)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mpc_mass import iso15066
from mpc_mass.human import (
    REGIONS,
    Approach,
    Capsule,
    Circle,
    HumanBody,
    RandomWalk,
    Recorded,
    RecordingError,
    Sensor,
    make_motion,
    perceive,
    perceive_points,
    save_recording,
)

DATA = Path(__file__).parent / "data"
H = 1.75
# Radii documented in the module: r = circumference / (2 pi) at H = 1.75 m.
R_PELVIS = 0.98 / (2 * math.pi)
R_CHEST = 0.96 / (2 * math.pi)
R_HEAD = 0.57 / (2 * math.pi)
R_UPPER_ARM = 0.31 / (2 * math.pi)
FACING_ORIGIN_FROM_PLUS_X = (1.2, 0.0, math.pi)  # standing at (1.2, 0), facing the robot base


def caps_by_name(body: HumanBody) -> dict[str, Capsule]:
    return {c.name: c for c in body.capsules}


# --------------------------------------------------------------------------- body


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


# --------------------------------------------------------------------------- perception, hand-computed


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


def test_skew_capsules_and_several_points():
    human = [Capsule("bar", "chest", (0, -1, 1), (0, 1, 1), 0.2)]
    p = perceive(human, [("r", (-1, 0, 0), (1, 0, 0), 0.1)])
    assert p.d == pytest.approx(0.7)
    np.testing.assert_allclose(p.u, (0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(p.robot_point, (0, 0, 0.1), atol=1e-12)
    np.testing.assert_allclose(p.human_point, (0, 0, 0.8), atol=1e-12)
    p = perceive(human, np.array([[0.0, 0.0, -3.0], [0.5, 0.3, 1.6], [0.0, 0.0, 0.0]]))  # d: 3.8, 0.581, 0.8
    assert p.robot_link == 1 and p.d == pytest.approx(math.hypot(0.5, 0.6) - 0.2)
    np.testing.assert_allclose(p.human_point, np.array([0.0, 0.3, 1.0]) + 0.2 * np.array([0.5, 0, 0.6]) / math.hypot(0.5, 0.6))


def test_penetration_gives_negative_distance_and_a_unit_u():
    human = [Capsule("post", "chest", (1.0, 0, 0), (1.0, 0, 1), 0.2)]
    p = perceive(human, np.array([1.1, 0.0, 0.5]))  # 0.1 inside the surface
    assert p.d == pytest.approx(-0.1)
    np.testing.assert_allclose(p.u, (-1, 0, 0), atol=1e-12)  # robot point -> axis
    np.testing.assert_allclose(p.human_point, (1.2, 0, 0.5), atol=1e-12)  # nearest surface point
    assert perceive(human, np.array([1.1, 0.0, 0.5]), backend="coal").d == pytest.approx(-0.1, abs=1e-9)
    p = perceive(human, np.array([1.0, 0.0, 0.5]))  # on the axis: u horizontal, away from the base
    assert p.d == pytest.approx(-0.2)
    np.testing.assert_allclose(p.u, (1, 0, 0), atol=1e-12)
    p = perceive(human, [("r", (1.0, -1.0, 0.5), (1.0, 1.0, 0.5), 0.05)])  # axes cross: u normal to both
    assert p.d == pytest.approx(-0.25)
    np.testing.assert_allclose(p.u, (1, 0, 0), atol=1e-12)
    assert np.all(np.isfinite(p.robot_point)) and p.theta == pytest.approx(math.pi / 2)


def _brute_force_distance(p0, p1, q0, q1, n=801):
    """Axis distance by dense sampling of both segments (an upper bound within ~(L/n) of the true one)."""
    s = np.linspace(0.0, 1.0, n)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    return float(np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)).min())


def test_analytic_matches_coal_and_brute_force_on_random_pairs():
    rng = np.random.default_rng(12345)
    for i in range(60):
        p0, p1, q0, q1 = rng.uniform(-1, 1, (4, 3))
        if i % 10 == 0:
            q1 = q0 + (p1 - p0) * rng.uniform(0.2, 2.0)  # parallel
        if i % 10 == 1:
            p1 = p0.copy()  # a point
        rr, rh = rng.uniform(0.0, 0.2, 2)
        human = [Capsule("h", "chest", q0, q1, rh)]
        robot = [("r", p0, p1, rr)]
        a = perceive(human, robot)
        c = perceive(human, robot, backend="coal")
        assert a.d == pytest.approx(c.d, abs=1e-6)
        if a.d > 1e-3 and i % 10 != 0:  # closest points unique (not parallel)
            np.testing.assert_allclose(a.robot_point, c.robot_point, atol=1e-6)
            np.testing.assert_allclose(a.human_point, c.human_point, atol=1e-6)
            np.testing.assert_allclose(a.u, c.u, atol=1e-6)
        brute = _brute_force_distance(p0, p1, q0, q1) - rr - rh
        assert a.d <= brute + 1e-12
        assert brute - a.d < 5e-3
        # the reported points realise the reported distance
        assert np.linalg.norm(a.human_point - a.robot_point) == pytest.approx(abs(a.d), abs=1e-9)


def test_analytic_matches_coal_on_the_whole_body():
    rng = np.random.default_rng(7)
    body = HumanBody.adult(1.8)
    for _ in range(25):
        world = body.in_world((*rng.uniform(-1.5, 1.5, 2), rng.uniform(-math.pi, math.pi)))
        x = rng.uniform([-1, -1, 0], [1, 1, 1.8])
        a, c = perceive(world, x), perceive(world, x, backend="coal")
        assert a.d == pytest.approx(c.d, abs=1e-6) and a.region == c.region
        np.testing.assert_allclose(a.human_point, c.human_point, atol=1e-6)
        links = [(f"l{j}", *rng.uniform([-1, -1, 0], [1, 1, 1.8], (2, 3)), 0.06) for j in range(8)]
        a, c = perceive(world, links), perceive(world, links, backend="coal")
        assert a.d == pytest.approx(c.d, abs=1e-6) and a.robot_link == c.robot_link


def test_unknown_backend_is_rejected():
    with pytest.raises(ValueError, match="analytic, coal"):
        perceive(HumanBody.adult().in_world((1, 0, 0)), np.zeros(3), backend="fcl")


# --------------------------------------------------------------------------- motions


def test_circle_keeps_its_radius_and_angular_speed():
    m = Circle(radius=1.2, speed=0.3, phase0=0.4)
    times = np.linspace(-3.0, 40.0, 97)
    poses = np.array([m.pose(t) for t in times])
    np.testing.assert_allclose(np.hypot(poses[:, 0], poses[:, 1]), 1.2, atol=1e-12)
    phi = np.unwrap(np.arctan2(poses[:, 1], poses[:, 0]))
    np.testing.assert_allclose(np.diff(phi) / np.diff(times), 0.3 / 1.2, atol=1e-12)
    assert phi[0] == pytest.approx(0.4 - 0.25 * 3.0)
    np.testing.assert_allclose(np.cos(poses[:, 2]), -poses[:, 0] / 1.2, atol=1e-12)  # faces the base
    np.testing.assert_allclose(np.sin(poses[:, 2]), -poses[:, 1] / 1.2, atol=1e-12)
    v = np.array(m.velocity(2.0))
    assert np.linalg.norm(v) == pytest.approx(0.3)
    fd = (np.array(m.pose(2.0 + 1e-6)[:2]) - np.array(m.pose(2.0 - 1e-6)[:2])) / 2e-6
    np.testing.assert_allclose(v, fd, atol=1e-8)
    cw = Circle(clockwise=True)
    assert cw.angular_speed == pytest.approx(-0.25) and cw.pose(1.0)[1] < 0.0


def test_approach_stops_at_stop_distance_and_repeats():
    m = Approach(start_distance=2.0, stop_distance=0.6, speed=0.5, dwell=2.0, bearing=math.pi / 3)
    b = np.array([math.cos(math.pi / 3), math.sin(math.pi / 3)])
    walk = 1.4 / 0.5  # 2.8 s in, 2 s dwell, 2.8 s out: period 7.6 s
    assert m.period == pytest.approx(7.6)
    for t, dist, radial in [(0.0, 2.0, -0.5), (1.0, 1.5, -0.5), (walk, 0.6, 0.0), (walk + 1.9, 0.6, 0.0),
                            (walk + 2.0 + 1.4, 1.3, 0.5), (7.6 + 1.0, 1.5, -0.5)]:
        x, y, yaw = m.pose(t)
        np.testing.assert_allclose((x, y), dist * b, atol=1e-12)
        np.testing.assert_allclose(m.velocity(t), radial * b, atol=1e-12)
        assert math.cos(yaw - (math.pi / 3 + math.pi)) == pytest.approx(1.0)  # faces the base
    dists = [math.hypot(*m.pose(t)[:2]) for t in np.linspace(0, 30, 3001)]
    assert min(dists) == pytest.approx(0.6) and max(dists) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="start_distance"):
        Approach(start_distance=0.5, stop_distance=0.6)


def test_random_walk_is_bounded_smooth_and_seeded():
    times = np.arange(0.0, 200.0, 0.01)
    a, b, c = (RandomWalk(seed=s, duration=200.0) for s in (3, 3, 4))
    pa, pb, pc = (np.array([m.pose(t) for t in times]) for m in (a, b, c))
    assert np.array_equal(pa, pb) and a == b and a != c
    assert np.abs(pa[:, :2] - pc[:, :2]).max() > 0.1
    r = np.hypot(pa[:, 0], pa[:, 1])
    assert r.min() >= 0.6 - 1e-12 and r.max() <= 2.0 + 1e-12
    assert r.max() - r.min() > 0.5  # it does wander
    narrow = RandomWalk(seed=1, r_min=1.0, r_max=1.1, duration=60.0)  # a tight annulus still holds
    rn = [math.hypot(*narrow.pose(t)[:2]) for t in np.arange(0.0, 60.0, 0.01)]
    assert min(rn) >= 1.0 - 1e-12 and max(rn) <= 1.1 + 1e-12
    steps = np.hypot(*np.diff(pa[:, :2], axis=0).T)
    assert steps.sum() / times[-1] == pytest.approx(0.4, rel=0.02)  # speed ~ 0.4 m/s
    assert steps.max() < 0.01 * 0.4 * 1.05
    yaw_steps = np.abs(np.angle(np.exp(1j * np.diff(pa[:, 2]))))
    assert yaw_steps.max() < 0.01 * 5.0  # yaw continuous, turn rate < 5 rad/s
    vel = np.array([a.velocity(t) for t in times])
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    assert np.abs(np.angle(np.exp(1j * (pa[:, 2] - heading)))).max() < 0.2  # faces where it walks
    fd = (np.array(a.pose(50.013 + 1e-7)[:2]) - np.array(a.pose(50.013 - 1e-7)[:2])) / 2e-7
    np.testing.assert_allclose(a.velocity(50.013), fd, atol=1e-6)
    assert a.pose(-5.0) == a.pose(0.0) and a.velocity(500.0) == (0.0, 0.0)


def test_make_motion_factory(tmp_path):
    assert make_motion("circle", radius=2.0) == Circle(radius=2.0)
    assert make_motion("random_walk", seed=5) == RandomWalk(seed=5)
    path = save_recording(tmp_path / "p.npz", [0.0, 1.0], pose=[[1, 0, 0], [2, 0, 0]])
    assert make_motion("recorded", path=path).pose(0.5) == pytest.approx((1.5, 0.0, 0.0))
    with pytest.raises(ValueError, match="valid kinds: circle, approach, random_walk, recorded"):
        make_motion("spiral")
    with pytest.raises(ValueError, match="no parameter.*radius.*its parameters: start_distance"):
        make_motion("approach", radius=1.0)


# --------------------------------------------------------------------------- recordings


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_recorded_poses_interpolate_linearly(tmp_path, suffix):
    t = [0.0, 1.0, 3.0]
    pose = [[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [3.0, 2.0, -0.5]]
    rec = Recorded.from_file(save_recording(tmp_path / f"poses{suffix}", t, pose=pose))
    assert rec.kind == "pose"
    np.testing.assert_array_equal(rec.poses, pose)  # exact round trip
    assert rec.pose(0.5) == pytest.approx((0.5, 1.0, 0.25))
    assert rec.pose(2.0) == pytest.approx((2.0, 2.0, 0.0))
    assert rec.velocity(0.5) == pytest.approx((1.0, 2.0)) and rec.velocity(2.0) == pytest.approx((1.0, 0.0))
    assert rec.pose(-1.0) == pytest.approx((0.0, 0.0, 0.0)) and rec.pose(9.0) == pytest.approx((3.0, 2.0, -0.5))
    assert rec.velocity(9.0) == (0.0, 0.0)


def test_recorded_yaw_turns_the_short_way():
    rec = Recorded(t=[0.0, 1.0], poses=[[0, 0, 3.0], [0, 0, -3.0]])
    assert abs(rec.pose(0.5)[2]) == pytest.approx(math.pi)
    assert rec.pose(0.25)[2] == pytest.approx(3.0 + 0.25 * (2 * math.pi - 6.0))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_recorded_keypoints(tmp_path, suffix):
    names = ["left_hip", "right_hip", "head"]
    # person at (1.0, 0.5) facing -x (yaw pi): their left (+y body) is world -y
    kp0 = [[1.0, 0.4, 0.9], [1.0, 0.6, 0.9], [1.0, 0.5, 1.7]]
    kp1 = [[2.0, 0.4, 0.9], [2.0, 0.6, 0.9], [2.0, 0.5, 1.7]]
    rec = Recorded.from_file(save_recording(tmp_path / f"kp{suffix}", [0.0, 2.0], keypoints=[kp0, kp1], keypoint_names=names))
    assert rec.kind == "keypoints" and rec.keypoint_names == tuple(names)
    x, y, yaw = rec.pose(1.0)
    assert (x, y, abs(yaw)) == pytest.approx((1.5, 0.5, math.pi))
    np.testing.assert_allclose(rec.keypoints_at(1.0)[2], (1.5, 0.5, 1.7))
    assert rec.velocity(1.0) == pytest.approx((0.5, 0.0))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_recorded_point_cloud_holds_frames_and_drives_perceive_points(tmp_path, suffix):
    frames = [
        [[1.0, 0.0, 1.0], [1.2, 0.1, 1.3]],
        [[0.8, 0.0, 1.0], [0.9, -0.1, 1.1], [0.6, 0.0, 0.4]],
        [[2.0, 2.0, 1.0]],
    ]
    rec = Recorded.from_file(save_recording(tmp_path / f"cloud{suffix}", [0.0, 0.1, 0.2], points=frames))
    assert rec.kind == "points" and list(rec.counts) == [2, 3, 1]
    np.testing.assert_array_equal(rec.points_at(0.15), frames[1])
    np.testing.assert_array_equal(rec.points_at(0.1), frames[1])  # at or before t
    np.testing.assert_array_equal(rec.points_at(0.0999), frames[0])
    np.testing.assert_array_equal(rec.points_at(-1.0), frames[0])
    np.testing.assert_array_equal(rec.points_at(5.0), frames[2])
    assert rec.pose(0.15)[:2] == pytest.approx((np.mean([0.8, 0.9, 0.6]), np.mean([0.0, -0.1, 0.0])))
    # nearest point of frame 1 to the end effector (0, 0, 1): (0.8, 0, 1), 0.8 m along +x
    p = perceive_points(rec.points_at(0.15), np.array([0.0, 0.0, 1.0]))
    assert (p.d, p.region, p.theta) == (pytest.approx(0.8), "unknown", pytest.approx(math.pi / 2))
    np.testing.assert_allclose(p.human_point, (0.8, 0.0, 1.0))
    np.testing.assert_allclose(p.u, (1.0, 0.0, 0.0))
    # against a robot capsule lying along z at the origin, radius 0.1: the low point (0.6, 0, 0.4) wins
    p = perceive_points(rec.points_at(0.15), [("link1", (0, 0, 0), (0, 0, 0.5), 0.1)])
    assert p.robot_link == "link1" and p.d == pytest.approx(0.5)
    np.testing.assert_allclose(p.robot_point, (0.1, 0.0, 0.4))
    # with a body placed there, the region is that of the nearest body capsule
    body = HumanBody.adult().in_world((1.0, 0.0, math.pi))
    assert perceive_points(rec.points_at(0.15), np.array([0.0, 0.0, 1.0]), body).region == "pelvis"


def test_example_files_in_tests_data():
    poses = Recorded.from_file(DATA / "human_poses.csv")
    assert poses.pose(0.5)[:2] == pytest.approx((1.35, 0.15))
    cloud = Recorded.from_file(DATA / "human_cloud.csv")
    assert list(cloud.counts) == [2, 3] and cloud.points_at(0.7).shape == (3, 3)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("t,x,yaw\n0,1,0\n", r"line 1: missing column\(s\) 'y' for a pose file"),
        ("t,x,y,yaw\n0,1,0,0\n1,1,0,0\n0.5,1,0,0\n", r"line 4: t=0.5 after t=1.0 on line 3"),
        ("t,x,y,yaw\n0,1,0,0\n1,1,0,0\n1,1,0,0\n", r"line 4: .*strictly increasing"),
        ("t,x,y,yaw\n0,1,0,0\n1,nan,0,0\n", r"line 3, column 'x': non-finite value 'nan'"),
        ("t,x,y,yaw\n0,1,0,0\n1,abc,0,0\n", r"line 3, column 'x': cannot parse 'abc'"),
        ("t,x,y,yaw\n0,1,0,0\n1,1,0\n", r"line 3: expected 4 fields"),
        ("# comment\nt,x,y,z\n0,1,0,0\n0,1,1,0\n-1,1,0,0\n", r"line 5: t=-1.0 after t=0.0 on line 4 \(point rows"),
        ("t,a_x,a_y\n0,1,0\n", r"line 1: missing column\(s\) 'a_z' for a keypoints file"),
        ("time,x,y\n0,1,0\n", r"line 1: missing column\(s\) 't', 'yaw or z'"),
        ("t,x,y,yaw\n", r"no data rows"),
    ],
)
def test_bad_csv_files_name_the_line(tmp_path, text, pattern):
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(RecordingError, match=pattern) as err:
        Recorded.from_file(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    "arrays, pattern",
    [
        ({"pose": np.zeros((2, 3))}, r"missing key 't'"),
        ({"t": [0.0, 1.0]}, r"missing key 'pose'"),
        ({"t": [0.0, 1.0], "pose": np.zeros((2, 2))}, r"key 'pose' has shape \(2, 2\), expected \(2, 3\)"),
        ({"t": [0.0, 1.0, 0.5], "pose": np.zeros((3, 3))}, r"key 't' must be strictly increasing: t\[2\]=0.5"),
        ({"t": [0.0, 1.0], "pose": [[0, 0, 0], [0, np.inf, 0]]}, r"key 'pose' has a non-finite value inf at index \(1, 1\)"),
        ({"t": [0.0, np.nan], "pose": np.zeros((2, 3))}, r"key 't' has a non-finite value nan"),
        ({"t": [0.0, 1.0], "points": np.zeros((3, 3)), "counts": [1, 1]}, r"key 'counts' must be >= 1 per frame and sum"),
        ({"t": [0.0, 1.0], "points": np.zeros((3, 3))}, r"missing key 'counts'"),
        ({"t": [0.0, 1.0], "points": np.zeros((3, 2)), "counts": [1, 2]}, r"key 'points' has shape \(3, 2\)"),
        ({"t": [0.0], "keypoints": np.zeros((1, 2, 3)), "keypoint_names": ["a"]}, r"key 'keypoint_names' must hold 2"),
    ],
)
def test_bad_npz_files_name_the_key(tmp_path, arrays, pattern):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(RecordingError, match=pattern) as err:
        Recorded.from_file(path)
    assert str(path) in str(err.value)


def test_unknown_recording_suffix(tmp_path):
    with pytest.raises(RecordingError, match="use .npz or .csv"):
        Recorded.from_file(tmp_path / "x.json")


# --------------------------------------------------------------------------- sensor


def test_sensor_latency_returns_the_delayed_pose():
    m = Circle()
    s = Sensor(m, latency=0.2)
    assert s.pose(1.0) == pytest.approx(m.pose(0.8), abs=1e-15)
    np.testing.assert_array_equal(s.capsules(1.0).p0, s.body.in_world(s.pose(1.0)).p0)
    assert Sensor(m).pose(1.0) == m.pose(1.0)  # noise and latency off by default


def test_sensor_noise_is_seeded_and_reproducible():
    m = Approach()
    times = np.arange(0.0, 2.0, 1e-3)
    a = np.array([Sensor(m, noise_std=0.01, yaw_noise_std=0.05, seed=1).pose(t) for t in times])
    b = np.array([Sensor(m, noise_std=0.01, yaw_noise_std=0.05, seed=1).pose(t) for t in times])
    c = np.array([Sensor(m, noise_std=0.01, yaw_noise_std=0.05, seed=2).pose(t) for t in times])
    true = np.array([m.pose(t) for t in times])
    assert np.array_equal(a, b) and not np.allclose(a, c)
    err = a - true
    assert np.std(err[:, 0]) == pytest.approx(0.01, rel=0.1)
    assert np.std(err[:, 1]) == pytest.approx(0.01, rel=0.1)
    assert np.std(np.angle(np.exp(1j * err[:, 2]))) == pytest.approx(0.05, rel=0.1)
    # delayed noisy perception is the undelayed one of the earlier time
    late = Sensor(m, latency=0.05, noise_std=0.01, seed=1)
    assert late.pose(1.0) == Sensor(m, noise_std=0.01, seed=1).pose(1.0 - 0.05)


def test_sensor_on_a_recorded_point_cloud():
    rec = Recorded(t=[0.0, 0.1], points=np.array([[1.0, 0, 1], [2.0, 0, 1], [3.0, 0, 1]]), counts=[1, 2])
    assert Sensor(rec, latency=0.05).points(0.12).tolist() == [[1.0, 0, 1]]
    noisy = Sensor(rec, noise_std=0.01, seed=3)
    np.testing.assert_array_equal(noisy.points(0.2), noisy.points(0.2))
    assert 0 < np.abs(noisy.points(0.2) - rec.points_at(0.2)).max() < 0.1
