"""Tests for mpc_mass.human.motions: circle, approach, random walk, make_motion (hand-computed references)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc_mass.human import Approach, Circle, RandomWalk, make_motion, save_recording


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
    valid = "valid kinds: circle, approach, random_walk, stand_and_reach, walk_past, recorded"
    with pytest.raises(ValueError, match=valid):
        make_motion("spiral")
    with pytest.raises(ValueError, match="no parameter.*radius.*its parameters: start_distance"):
        make_motion("approach", radius=1.0)
