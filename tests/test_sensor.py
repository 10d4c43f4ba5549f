"""Tests for mpc_mass.human.sensor: latency, seeded noise, dropouts."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_mass.human import (
    REQUIRED_KEYPOINTS,
    Approach,
    Circle,
    HumanBody,
    Recorded,
    Sensor,
    StandAndReach,
    WalkPast,
    body_at,
    end_velocities,
    save_recording,
)


def test_sensor_latency_returns_the_delayed_pose():
    m = Circle()
    s = Sensor(m, latency=0.2)
    assert s.pose(1.0) == pytest.approx(m.pose(0.8), abs=1e-15)
    np.testing.assert_array_equal(s.capsules(1.0).p0, s.body.in_world(s.pose(1.0)).p0)
    assert Sensor(m).pose(1.0) == m.pose(1.0)  # noise and latency off by default


@pytest.mark.slow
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
    np.testing.assert_array_equal(noisy.points(0.2), Sensor(rec, noise_std=0.01, seed=3).points(0.2))  # seeded
    assert not np.array_equal(noisy.points(0.2), Sensor(rec, noise_std=0.01, seed=4).points(0.2))
    assert 0 < np.abs(noisy.points(0.2) - rec.points_at(0.2)).max() < 0.1


def test_a_scripted_dropout_holds_the_frame_of_its_start_then_resumes():
    m = Circle()
    s = Sensor(m, latency=0.05, noise_std=0.01, yaw_noise_std=0.02, seed=4, dropout_gaps=((0.3, 0.5),))
    live = Sensor(m, latency=0.05, noise_std=0.01, yaw_noise_std=0.02, seed=4)  # the same sensor, no dropout
    held = Sensor(m, noise_std=0.01, yaw_noise_std=0.02, seed=4).pose(0.3)  # the frame of sensed time 0.3
    assert held == live.pose(0.35) and held != live.pose(0.45)  # the human moves
    for t in np.arange(0.35, 0.55 - 1e-9, 1e-3):  # sensed times [0.3, 0.5)
        assert s.pose(t) == held
        assert s.velocity(t).tolist() == [*m.velocity(0.3), 0.0]
        np.testing.assert_array_equal(s.capsules(t).p0, live.capsules(0.35).p0)
    for t in (0.0, 0.2, 0.3499, 0.55, 0.6, 1.0):  # before and after the gap: the live frame
        assert s.pose(t) == live.pose(t)
        np.testing.assert_array_equal(s.velocity(t), live.velocity(t))
    assert s.pose(0.55) != held  # it resumed
    assert s.dropouts(0.0, 2.0) == [(0.3, 0.5)]


def test_overlapping_dropouts_make_one_gap_held_from_its_first_start():
    s = Sensor(Approach(), dropout_gaps=((0.4, 0.6), (0.1, 0.3), (0.25, 0.45)))
    assert s.dropouts(0.0, 1.0) == [(0.1, 0.6)]
    assert {s.sensed_time(t) for t in np.arange(0.1, 0.6, 1e-3)} == {0.1}
    assert s.sensed_time(0.6) == 0.6 and s.sensed_time(0.0999) == 0.0999


def test_dropouts_on_a_recorded_point_cloud_hold_the_cloud():
    rec = Recorded(t=[0.0, 0.1, 0.2], points=np.array([[1.0, 0, 1], [2.0, 0, 1], [3.0, 0, 1]]), counts=[1, 1, 1])
    s = Sensor(rec, dropout_gaps=((0.05, 0.25),))
    assert s.points(0.22).tolist() == rec.points_at(0.05).tolist() == [[1.0, 0, 1]]
    assert s.points(0.25).tolist() == rec.points_at(0.25).tolist()


def test_random_dropouts_are_seeded_bounded_and_held():
    m = Circle()
    s = Sensor(m, dropout_rate_hz=2.0, dropout_max_s=0.3, seed=1)
    gaps = s.dropouts(0.0, 60.0)
    assert gaps == Sensor(m, dropout_rate_hz=2.0, dropout_max_s=0.3, seed=1).dropouts(0.0, 60.0)
    assert gaps != Sensor(m, dropout_rate_hz=2.0, dropout_max_s=0.3, seed=2).dropouts(0.0, 60.0)
    assert 60 < len(gaps) < 180  # about 2 Hz · 60 s, fewer once overlapping ones merge
    starts, ends = np.array(gaps).T
    assert np.all(ends > starts) and np.all(starts[1:] >= ends[:-1])
    # the schedule is a pure function of sensed time: a window's gaps are those of the long listing
    assert s.dropouts(10.0, 12.0) == [g for g in gaps if g[1] > 10.0 and g[0] < 12.0]
    a, b = gaps[3]
    for t in np.linspace(a, b, 20, endpoint=False):
        assert s.pose(t) == m.pose(a) and s.velocity(t).tolist() == [*m.velocity(a), 0.0]
    assert s.pose(b) == m.pose(b)
    # held time never runs ahead: sensed_time(t) <= t, and at most the longest gap behind
    times = np.arange(0.0, 20.0, 1e-3)
    lag = times - np.array([s.sensed_time(t) for t in times])
    assert lag.min() >= 0.0 and lag.max() < max(e - s0 for s0, e in gaps) + 1e-12
    assert 0.05 < np.mean(lag > 0) < 0.6  # a share of the ticks is held


def test_dropouts_off_by_default_change_nothing():
    m = Approach()
    times = np.arange(0.0, 2.0, 1e-3)
    on = Sensor(m, noise_std=0.01, seed=1)
    off = Sensor(m, noise_std=0.01, seed=1, dropout_rate_hz=0.0, dropout_max_s=0.4)  # rate 0: off
    assert [on.pose(t) for t in times] == [off.pose(t) for t in times] and on.perfect is off.perfect is False
    assert Sensor(m).perfect and not Sensor(m, dropout_gaps=((0.1, 0.2),)).perfect
    assert Sensor(m).dropouts(0.0, 10.0) == []


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"dropout_rate_hz": -1.0, "dropout_max_s": 0.1}, "dropout_rate_hz must be finite and >= 0"),
    ({"dropout_rate_hz": float("inf"), "dropout_max_s": 0.1}, "dropout_rate_hz must be finite"),
    ({"dropout_rate_hz": 1.0, "dropout_max_s": 0.6}, "dropout_max_s must be at most 0.5"),
    ({"dropout_rate_hz": 1.0, "dropout_max_s": -0.1}, "dropout_max_s must be finite and >= 0"),
    ({"dropout_rate_hz": 1.0}, "dropout_max_s is 0"),
    ({"dropout_gaps": ((0.2, 0.1),)}, "end > start"),
])
def test_dropout_settings_are_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Sensor(Circle(), **kwargs)


def test_the_sensor_reports_the_end_velocities_of_the_frame_it_delivers():
    body = HumanBody.adult()
    m = StandAndReach(x=1.0, y=0.0, arm="left", reach_time=0.6)
    late = Sensor(m, body, latency=0.05, dropout_gaps=((0.3, 0.4),))
    np.testing.assert_array_equal(late.end_velocities(0.25), end_velocities(body, m, 0.2))
    np.testing.assert_array_equal(late.end_velocities(0.42), end_velocities(body, m, 0.3))  # held from 0.3 s
    assert np.abs(late.end_velocities(0.25)).max() > 0.1


def _keypoint_recording(tmp_path) -> Recorded:
    """Return a two-frame keypoint recording: a person stepping 1 m along x while raising the head 0.1 m."""
    others = [n for n in REQUIRED_KEYPOINTS if n not in ("left_hip", "right_hip", "head")]
    names = ["left_hip", "right_hip", "head"] + others
    kp0 = [[1.0, 0.4, 0.9], [1.0, 0.6, 0.9], [1.0, 0.5, 1.7]] + [[1.0, 0.5, 1.0]] * len(others)
    kp1 = [[2.0, 0.4, 0.9], [2.0, 0.6, 0.9], [2.0, 0.5, 1.8]] + [[2.0, 0.5, 1.1]] * len(others)
    return Recorded.from_file(save_recording(tmp_path / "kp.npz", [0.0, 2.0], keypoints=[kp0, kp1],
                                             keypoint_names=names))


def test_the_perceived_frame_carries_the_capsules_and_end_velocities_of_the_separate_calls(tmp_path):
    # perceived(t) computes the posture and its velocities in one pass; the references are the separate calls
    # (body_at and end_velocities, each posing the limbs on its own), with latency, a dropout and seeded noise
    body = HumanBody.adult(1.7)
    motions = [StandAndReach(x=1.0, y=0.2, arm="right", reach_time=0.8, hold=0.4, period=3.0),
               WalkPast(closest_distance=1.0, bearing=0.0, half_length=2.1, speed=1.0, swing=0.3, step_length=0.7),
               _keypoint_recording(tmp_path), Circle(radius=1.3, speed=0.4, phase0=0.3)]
    for m in motions:
        for sensor in (Sensor(m, body), Sensor(m, body, latency=0.05, noise_std=0.01, yaw_noise_std=0.02, seed=3,
                                               dropout_gaps=((0.9, 1.1),))):
            for t in (0.13, 0.47, 1.0, 1.61, 2.9):
                got = sensor.perceived(t)
                want = sensor.capsules(t)
                for name in ("p0", "p1", "radius", "forward"):
                    np.testing.assert_allclose(getattr(got.capsules, name), getattr(want, name), rtol=0, atol=1e-12)
                np.testing.assert_allclose(got.end_velocities, sensor.end_velocities(t), rtol=0, atol=1e-12)
            ts = 0.47
            np.testing.assert_allclose(Sensor(m, body).perceived(ts).capsules.p0, body_at(body, m, ts).p0, atol=1e-12)
    # the reaching arm moves: the comparison is not between zeros
    assert np.abs(Sensor(motions[0], body).perceived(0.47).end_velocities).max() > 0.1
