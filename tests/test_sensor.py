"""Tests for mpc_mass.human.sensor: latency and seeded noise."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_mass.human import Approach, Circle, Recorded, Sensor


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
