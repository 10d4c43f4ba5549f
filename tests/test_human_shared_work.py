"""Tests for mpc_mass.human.shared_work: stand_and_reach and walk_past against hand-calculated geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from human_reference import FOREARM_TILT, R_HAND, H, arm_lengths, shoulder

from mpc_mass.human import (
    HumanBody,
    Sensor,
    StandAndReach,
    WalkPast,
    body_at,
    end_velocities,
    human_point_velocity,
    make_motion,
    perceive,
    reach_toward,
)
from mpc_mass.model.capsules import point_to_segments

BODY = HumanBody.adult()


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _reach_fraction(tau: float, T: float, hold: float) -> float:
    if tau < T:
        return 0.5 * (1 - math.cos(math.pi * tau / T))
    if tau < T + hold:
        return 1.0
    if tau < 2 * T + hold:
        return 0.5 * (1 + math.cos(math.pi * (tau - T - hold) / T))
    return 0.0


def _forward_reach_hand(m: StandAndReach, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (wrist, hand axis end) in the world by hand: a forward reach (azimuth = elevation = 0).

    The whole arm pitches forward by f = r pi/2 about the shoulder and the elbow straightens from its rest bend of
    10 deg: the upper arm points at angle f from straight down, the forearm and hand at f + 10 deg (1 - r).
    """
    r = _reach_fraction((t + m.phase) % m.period, m.reach_time, m.hold)
    lu, lf, lh = arm_lengths()
    f = r * math.pi / 2
    g = f + FOREARM_TILT * (1 - r)
    s = np.array(shoulder(m.arm))
    wrist = s + lu * np.array([math.sin(f), 0, -math.cos(f)]) + lf * np.array([math.sin(g), 0, -math.cos(g)])
    tip = wrist + lh * np.array([math.sin(g), 0, -math.cos(g)])
    x, y, yaw = m.pose(t)
    o, rot = np.array([x, y, 0.0]), _rot(yaw)
    return o + rot @ wrist, o + rot @ tip


def test_the_reach_profile_and_the_hand_follow_the_hand_calculation():
    m = make_motion("stand_and_reach", x=1.1, y=0.3, arm="right", reach_time=0.8, hold=0.4, period=3.0, phase=0.1)
    assert m.pose(0.0)[2] == pytest.approx(math.atan2(-0.3, -1.1))  # faces the base by default
    for tau, r in ((0.0, 0.0), (0.4, 0.5), (0.8, 1.0), (1.0, 1.0), (1.6, 0.5), (2.0, 0.0), (2.9, 0.0), (3.4, 0.5)):
        assert m.reach(tau - 0.1) == pytest.approx(r, abs=1e-12)
    for t in np.linspace(0.0, 3.0, 31):
        caps = {c.name: c for c in body_at(BODY, m, t)}
        wrist, tip = _forward_reach_hand(m, t)
        np.testing.assert_allclose(caps["right_hand"].p0, wrist, atol=1e-12)
        np.testing.assert_allclose(caps["right_hand"].p1, tip, atol=1e-12)
        rest = {c.name: c for c in BODY.in_world(m.pose(t))}
        for name in ("head", "chest", "left_hand", "left_lower_leg", "right_thigh"):
            assert np.array_equal(caps[name].p0, rest[name].p0) and np.array_equal(caps[name].p1, rest[name].p1)


def test_an_arm_hanging_between_reaches_is_the_rest_body_bit_for_bit():
    m = StandAndReach(x=0.9, y=-0.4, yaw=2.0, arm="left", period=3.0)
    got, want = body_at(BODY, m, 2.5), BODY.in_world(m.pose(2.5))
    assert np.array_equal(got.p0, want.p0) and np.array_equal(got.p1, want.p1)


def test_a_full_reach_points_the_straight_arm_along_azimuth_and_elevation():
    m = StandAndReach(x=1.0, y=0.0, yaw=math.pi, arm="left", azimuth=0.4, elevation=0.25)
    caps = {c.name: c for c in body_at(BODY, m, m.reach_time + 0.1)}
    d = np.array([math.cos(0.25) * math.cos(0.4), math.cos(0.25) * math.sin(0.4), math.sin(0.25)])
    tip_body = np.array(shoulder("left")) + sum(arm_lengths()) * d
    np.testing.assert_allclose(caps["left_hand"].p1, np.array([1.0, 0.0, 0.0]) + _rot(math.pi) @ tip_body, atol=1e-12)


def test_the_closest_point_to_a_fixed_robot_point_follows_the_moving_hand():
    m = StandAndReach(x=1.0, y=0.2, arm="right", reach_time=0.8, hold=0.4, period=3.0)
    yaw = m.pose(0.0)[2]
    s = np.array([1.0, 0.2, 0.0]) + _rot(yaw) @ np.array(shoulder("right"))
    forward = _rot(yaw) @ np.array([1.0, 0.0, 0.0])
    robot = s + (sum(arm_lengths()) + 0.2) * forward  # 20 cm beyond the full reach, at shoulder height
    seen = []
    for t in (0.5, 0.6, 0.7, 0.8, 1.0, 1.2, 1.35):
        p = perceive(body_at(BODY, m, t), robot)
        wrist, tip = _forward_reach_hand(m, t)
        axis = tip - wrist
        lam = min(max((robot - wrist) @ axis / (axis @ axis), 0.0), 1.0)
        q = wrist + lam * axis
        want = q + R_HAND * (robot - q) / np.linalg.norm(robot - q)
        assert p.region == "hands_fingers", t
        np.testing.assert_allclose(p.human_point, want, atol=1e-9)
        assert p.d == pytest.approx(np.linalg.norm(robot - q) - R_HAND, abs=1e-9)
        seen.append(p.d)
    assert seen[0] > seen[3] + 0.1 and seen[3] == pytest.approx(0.2 - R_HAND, abs=1e-9)  # axis end 20 cm away


@pytest.mark.parametrize("bearing", [0.0, 0.7, -2.0])
def test_walk_past_comes_to_its_closest_distance_at_mid_line(bearing):
    m = make_motion("walk_past", closest_distance=0.9, bearing=bearing, half_length=2.0, speed=1.2, turn_time=1.0)
    walk = 4.0 / 1.2
    assert m.period == pytest.approx(2 * (walk + 1.0))
    x, y, yaw = m.pose(walk / 2)
    np.testing.assert_allclose((x, y), 0.9 * np.array([math.cos(bearing), math.sin(bearing)]), atol=1e-12)
    heading = np.array([-math.sin(bearing), math.cos(bearing)])
    np.testing.assert_allclose(m.velocity(walk / 2), 1.2 * heading, atol=1e-12)
    assert math.cos(yaw - math.atan2(heading[1], heading[0])) == pytest.approx(1.0)  # faces where it walks
    times = np.linspace(0.0, 2 * m.period, 40001)
    dist = np.array([math.hypot(*m.pose(t)[:2]) for t in times])
    assert dist.min() == pytest.approx(0.9, abs=1e-6) and dist.max() == pytest.approx(math.hypot(0.9, 2.0))
    # turning round at the far end: standing, half turned half way through, then walking back
    np.testing.assert_allclose(m.velocity(walk + 0.5), (0.0, 0.0))
    assert math.cos(m.pose(walk + 0.5)[2] - yaw - math.pi / 2) == pytest.approx(1.0)
    assert m.yaw_rate(walk + 0.5) == pytest.approx(math.pi)
    np.testing.assert_allclose(m.velocity(walk + 1.0 + walk / 2), -1.2 * heading, atol=1e-12)


def test_walk_past_repeat_restarts_the_line():
    m = WalkPast(closest_distance=1.0, half_length=1.5, speed=1.0, mode="repeat")
    assert m.period == pytest.approx(3.0)
    np.testing.assert_allclose(m.pose(2.999)[:2], (1.0, 1.499), atol=1e-12)
    np.testing.assert_allclose(m.pose(3.0)[:2], (1.0, -1.5), atol=1e-12)


def test_walk_past_swings_the_legs_by_its_amplitude():
    m = WalkPast(closest_distance=1.0, bearing=0.0, half_length=2.1, speed=1.0, swing=0.3, step_length=0.7)
    t = 0.35  # a quarter stride (6 steps of 0.7 m per leg): the left leg fully forward
    caps = {c.name: c for c in body_at(BODY, m, t)}
    x, y, yaw = m.pose(t)
    leg = (0.530 - 0.039) * H  # hip to ankle
    hip = np.array(caps["left_thigh"].p0)
    fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    ankle = np.array(caps["left_lower_leg"].p1)
    np.testing.assert_allclose(ankle - hip, leg * (math.sin(0.3) * fwd - math.cos(0.3) * np.array([0, 0, 1.0])),
                               atol=1e-12)
    right = np.array(caps["right_lower_leg"].p1) - np.array(caps["right_thigh"].p0)
    assert right @ fwd == pytest.approx(-leg * math.sin(0.3))  # the other leg back
    rigid = WalkPast(swing=0.0)
    assert np.array_equal(body_at(BODY, rigid, 1.3).p0, BODY.in_world(rigid.pose(1.3)).p0)


@pytest.mark.parametrize("step_length", [0.7, 0.65])
def test_walk_past_limbs_are_continuous_where_the_walker_turns(step_length):
    # 2 x 1.5 m legs: 0.7 m steps do not divide them (4.29 steps); the stride is rounded to 3.0 / 4 = 0.75 m
    m = WalkPast(closest_distance=1.0, half_length=1.5, speed=1.0, swing=0.3, step_length=step_length)
    assert m.stride == pytest.approx(3.0 / round(3.0 / step_length))
    walk = 3.0
    for t in (walk, 2 * walk + m.turn_time):  # the two turns of a cycle
        before, after = body_at(BODY, m, t - 1e-7), body_at(BODY, m, t + 1e-7)
        assert np.max(np.abs(after.p0 - before.p0)) < 1e-5 and np.max(np.abs(after.p1 - before.p1)) < 1e-5
        assert np.max(np.abs(end_velocities(BODY, m, t))) < 5.0  # m/s: a walker's limbs, not a jump over 2e-5 s


def test_walk_past_torso_moves_at_the_walking_velocity():
    m = WalkPast(closest_distance=1.0, bearing=0.5, speed=1.3)
    v = end_velocities(BODY, m, 1.1)
    names = body_at(BODY, m, 1.1).names
    want = np.array(list(m.velocity(1.1)) + [0.0])
    assert np.linalg.norm(want) == pytest.approx(1.3)
    for name in ("head", "neck", "chest", "abdomen", "pelvis"):
        np.testing.assert_allclose(v[names.index(name)], [want, want], atol=1e-9)


def _five_point(motion, t: float, h: float = 1e-3) -> np.ndarray:
    """Return the (K, 2, 3) end velocities by a five-point stencil of body_at (m/s)."""
    def ends(tk):
        c = body_at(BODY, motion, tk)
        return np.stack((c.p0, c.p1), axis=1)
    return (-ends(t + 2 * h) + 8 * ends(t + h) - 8 * ends(t - h) + ends(t - 2 * h)) / (12 * h)


@pytest.mark.parametrize("motion,t", [
    (StandAndReach(x=1.0, y=0.3, arm="left", azimuth=-0.3, elevation=0.2), 0.33),
    (StandAndReach(x=1.0, y=0.3, arm="right"), 1.5),
    (WalkPast(closest_distance=0.8, bearing=1.0, swing=0.4), 0.77),
    (WalkPast(closest_distance=0.8, mode="repeat"), 2.1),
    (WalkPast(closest_distance=0.8, swing=0.4), 4.37),  # turning round at the far end
])
def test_end_velocities_match_a_five_point_stencil_of_body_at(motion, t):
    np.testing.assert_allclose(end_velocities(BODY, motion, t), _five_point(motion, t), atol=1e-6)


def test_the_reaching_hand_tip_speed_is_the_hand_calculation():
    # forward reach: the tip moves in the sagittal plane; its velocity is the derivative of _forward_reach_hand
    m = StandAndReach(x=1.0, y=0.0, yaw=math.pi, arm="right", reach_time=0.8)
    t, T = 0.3, 0.8
    r_dot = math.pi / (2 * T) * math.sin(math.pi * t / T)
    r = 0.5 * (1 - math.cos(math.pi * t / T))
    lu, lf, lh = arm_lengths()
    f, g = r * math.pi / 2, r * math.pi / 2 + FOREARM_TILT * (1 - r)
    f_dot, g_dot = r_dot * math.pi / 2, r_dot * (math.pi / 2 - FOREARM_TILT)
    v_body = lu * f_dot * np.array([math.cos(f), 0, math.sin(f)]) + (lf + lh) * g_dot * np.array(
        [math.cos(g), 0, math.sin(g)])
    k = body_at(BODY, m, t).names.index("right_hand")
    np.testing.assert_allclose(end_velocities(BODY, m, t)[k, 1], _rot(math.pi) @ v_body, atol=1e-6)


def test_the_sensor_perceives_the_posed_limbs_late_and_noisy():
    m = StandAndReach(x=1.0, y=0.0, arm="right")
    late = Sensor(m, BODY, latency=0.1)
    assert np.array_equal(late.capsules(0.5).p1, body_at(BODY, m, 0.4).p1)
    noisy = Sensor(m, BODY, noise_std=0.02, yaw_noise_std=0.05, seed=3)
    a, b = noisy.capsules(0.5), body_at(BODY, m, 0.5)
    # a rigid perturbation: every distance between capsule ends is kept
    np.testing.assert_allclose(np.linalg.norm(a.p1 - a.p0, axis=1), np.linalg.norm(b.p1 - b.p0, axis=1), atol=1e-12)
    assert np.abs(a.p1 - b.p1).max() > 1e-3
    assert np.array_equal(noisy.capsules(0.5).p0, a.p0)  # seeded
    _, dist = point_to_segments(np.zeros(3), a)
    assert np.all(np.isfinite(dist))


def test_bad_shared_work_parameters_name_the_parameter_and_the_choices():
    with pytest.raises(ValueError, match="arm must be one of left, right, got 'middle'"):
        make_motion("stand_and_reach", arm="middle")
    with pytest.raises(ValueError, match="period=1.0 must be >= 2 reach_time \\+ hold"):
        make_motion("stand_and_reach", period=1.0)
    with pytest.raises(ValueError, match="mode must be one of back_and_forth, repeat"):
        make_motion("walk_past", mode="loop")
    with pytest.raises(ValueError, match="no parameter.*speed.*its parameters: x, y, yaw, arm"):
        make_motion("stand_and_reach", speed=1.0)


def test_reach_toward_aims_the_straight_arm_at_a_target():
    target = (0.45, -0.25, 1.1)
    az, el = reach_toward(target, x=1.0, y=0.1, arm="left", height=1.75)
    m = StandAndReach(x=1.0, y=0.1, arm="left", azimuth=az, elevation=el)
    caps = {c.name: c for c in body_at(BODY, m, m.reach_time + 0.1)}
    s = np.array(caps["left_upper_arm"].p0)
    tip = np.array(caps["left_hand"].p1)
    to_target = np.array(target) - s
    # the full reach lies on the shoulder-target line, toward the target, an arm's length out
    np.testing.assert_allclose(np.cross(tip - s, to_target), 0.0, atol=1e-12)
    assert (tip - s) @ to_target > 0 and np.linalg.norm(tip - s) == pytest.approx(sum(arm_lengths()))
    with pytest.raises(ValueError, match="arm must be one of left, right"):
        reach_toward(target, 1.0, 0.0, arm="both")


def test_the_closing_speed_of_the_reaching_hand_is_the_rate_of_change_of_the_distance():
    # a fixed robot point: d(t) = |P - q(t)| - r, so dd/dt = u . v_q by the envelope theorem (u: robot -> human)
    m = StandAndReach(x=1.0, y=0.2, arm="right", azimuth=0.2, elevation=0.1, reach_time=0.6)
    robot = np.array([0.35, 0.25, 1.3])
    h = 1e-5
    for t in (0.2, 0.3, 0.45, 1.2, 1.4):  # out and back (held from 0.6 to 1.0 s)
        caps = body_at(BODY, m, t)
        p = perceive(caps, robot)
        vel, k, _ = human_point_velocity(caps, end_velocities(BODY, m, t), p.human_point)
        rate = (perceive(body_at(BODY, m, t + h), robot).d - perceive(body_at(BODY, m, t - h), robot).d) / (2 * h)
        assert p.u @ vel == pytest.approx(rate, abs=1e-6), t
        assert abs(rate) > 0.05 and caps.regions[k] == p.region
