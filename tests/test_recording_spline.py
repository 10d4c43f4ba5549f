"""Tests for the smooth sampling of recorded poses and keypoints (mpc_mass.human.recordings: a cubic spline).

References are by hand (a sinusoid sampled at 30 Hz, linear interpolation written out) or scipy's own spline built
independently of the recording; the person's velocity must not jump at the frames as linear interpolation made it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import mpc_mass.human.recordings as recordings
from mpc_mass.human import KEYPOINTS, Recorded

RNG = np.random.default_rng(7)
T_FRAMES = np.cumsum(np.r_[0.1, RNG.uniform(0.02, 0.05, 11)])  # irregular frame times, 12 frames
POSES = np.column_stack((np.cumsum(RNG.uniform(-0.05, 0.1, 12)), np.cumsum(RNG.uniform(-0.05, 0.1, 12)),
                         np.cumsum(RNG.uniform(-0.2, 0.2, 12))))
KPS = (
    RNG.uniform(-0.5, 1.5, (1, len(KEYPOINTS), 3)) + np.cumsum(RNG.uniform(-0.04, 0.04, (12, len(KEYPOINTS), 3)), 0)
)
A, F, H = 0.3, 1.0, 1.0 / 30.0  # the sinusoid: amplitude (m), frequency (Hz), frame step (s)
W = 2.0 * math.pi * F


def _pose_rec() -> Recorded:
    return Recorded(t=T_FRAMES, poses=POSES)


def _kp_rec() -> Recorded:
    return Recorded(t=T_FRAMES, keypoints=KPS, keypoint_names=KEYPOINTS)


def _linear_slope(t: np.ndarray, y: np.ndarray, tq: float) -> np.ndarray:
    """Return the slope of linear interpolation of y at tq (the segment starting at or before tq), by hand."""
    k = min(int(np.searchsorted(t, tq, side="right")) - 1, len(t) - 2)
    return (y[k + 1] - y[k]) / (t[k + 1] - t[k])


def test_positions_are_the_samples_at_the_frame_times():
    rec, kp = _pose_rec(), _kp_rec()
    for k, tk in enumerate(T_FRAMES):
        assert rec.pose(float(tk))[:2] == pytest.approx(tuple(POSES[k, :2]), abs=1e-12)
        assert math.remainder(rec.pose(float(tk))[2] - POSES[k, 2], 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(kp.keypoints_at(float(tk)), KPS[k], atol=1e-12, rtol=0)


def test_samples_between_frames_are_scipys_not_a_knot_spline():
    rec, kp = _pose_rec(), _kp_rec()
    ref_kp = CubicSpline(T_FRAMES, KPS, axis=0, bc_type="not-a-knot")
    ref_xy = CubicSpline(T_FRAMES, POSES[:, :2], axis=0, bc_type="not-a-knot")
    for tq in np.linspace(T_FRAMES[0], T_FRAMES[-1], 37)[1:-1]:
        np.testing.assert_allclose(kp.keypoints_at(tq), ref_kp(tq), atol=1e-12, rtol=0)
        np.testing.assert_allclose(kp.keypoint_velocities(tq), ref_kp(tq, 1), atol=1e-9, rtol=0)
        np.testing.assert_allclose(rec.pose(tq)[:2], ref_xy(tq), atol=1e-12, rtol=0)
        np.testing.assert_allclose(rec.velocity(tq), ref_xy(tq, 1), atol=1e-9, rtol=0)


def test_velocity_is_continuous_at_the_frames_where_linear_interpolation_jumps():
    rec, kp = _pose_rec(), _kp_rec()
    h = 1e-6
    for tk in T_FRAMES[1:-1]:
        # one-sided differences of the position on either side of the frame agree to O(h) ...
        left = (np.array(rec.pose(tk)[:2]) - np.array(rec.pose(tk - h)[:2])) / h
        right = (np.array(rec.pose(tk + h)[:2]) - np.array(rec.pose(tk)[:2])) / h
        np.testing.assert_allclose(left, right, atol=1e-3, rtol=0)
        kl = (kp.keypoints_at(tk) - kp.keypoints_at(tk - h)) / h
        kr = (kp.keypoints_at(tk + h) - kp.keypoints_at(tk)) / h
        np.testing.assert_allclose(kl, kr, atol=1e-3, rtol=0)
        # ... and so does the reported velocity just before and after it
        np.testing.assert_allclose(rec.velocity(tk - h), rec.velocity(tk + h), atol=1e-3, rtol=0)
        np.testing.assert_allclose(kp.keypoint_velocities(tk - h), kp.keypoint_velocities(tk + h), atol=1e-3, rtol=0)
        assert rec.yaw_rate(tk - h) == pytest.approx(rec.yaw_rate(tk + h), abs=1e-3)
        # where linear interpolation's slope jumps by far more
        jump = _linear_slope(T_FRAMES, POSES[:, :2], tk + h) - _linear_slope(T_FRAMES, POSES[:, :2], tk - h)
        assert np.abs(jump).max() > 0.1
        jump = _linear_slope(T_FRAMES, KPS, tk + h) - _linear_slope(T_FRAMES, KPS, tk - h)
        assert np.abs(jump).max() > 0.1


def test_velocity_is_the_derivative_of_the_position_between_frames():
    rec, kp = _pose_rec(), _kp_rec()
    h = 1e-6
    for tq in (T_FRAMES[0] + 1e-3, 0.173, 0.2561, 0.3333, T_FRAMES[-1] - 1e-3):
        fd = (np.array(rec.pose(tq + h)) - np.array(rec.pose(tq - h))) / (2 * h)
        np.testing.assert_allclose(rec.velocity(tq), fd[:2], atol=1e-6, rtol=0)
        assert rec.yaw_rate(tq) == pytest.approx(fd[2], abs=1e-6)
        fd = (kp.keypoints_at(tq + h) - kp.keypoints_at(tq - h)) / (2 * h)
        np.testing.assert_allclose(kp.keypoint_velocities(tq), fd, atol=1e-6, rtol=0)


def _sinusoid_rec() -> tuple[Recorded, np.ndarray]:
    t = np.arange(61) * H  # 2 s at 30 Hz
    poses = np.column_stack((1.0 + A * np.sin(W * t), -0.5 + A * np.cos(W * t), 0.4 * np.sin(W * t)))
    return Recorded(t=t, poses=poses), t


def test_a_30_hz_sinusoid_is_reproduced_between_frames_far_better_than_linearly():
    rec, t = _sinusoid_rec()
    mid = t[:-1] + 0.5 * H
    got = np.array([rec.pose(tm)[0] for tm in mid])
    err = np.abs(got - (1.0 + A * np.sin(W * mid)))
    # linear interpolation at a midpoint gives A sin(w t_m) cos(w H / 2): its error reaches A (1 - cos(w H / 2))
    linear_max = A * (1.0 - math.cos(W * H / 2))
    assert linear_max == pytest.approx(1.644e-3, rel=1e-3)  # 1.6 mm at 30 Hz, by hand
    lin = np.abs(0.5 * (rec.poses[:-1, 0] + rec.poses[1:, 0]) - (1.0 + A * np.sin(W * mid)))
    assert lin.max() == pytest.approx(linear_max, rel=2e-3)
    # the spline's error is of the order (5/384) A w^4 H^4 ~ 8 um inside, somewhat more next to the ends
    assert err[5:-5].max() < 1.5 * 5 / 384 * A * W**4 * H**4
    assert err.max() < 5e-5 and err.max() < linear_max / 30
    vel = np.array([rec.velocity(tm) for tm in mid])
    want = np.column_stack((A * W * np.cos(W * mid), -A * W * np.sin(W * mid)))
    assert np.abs(vel - want).max() < 2e-3  # m/s; linear's chord slope misses by up to A w (w H / 2) ~ 0.2 m/s
    assert np.array([rec.yaw_rate(tm) for tm in mid]) == pytest.approx(0.4 * W * np.cos(W * mid), abs=3e-3)


def test_the_ends_keep_the_motions_velocity_and_outside_hold_still():
    rec, t = _sinusoid_rec()
    # not-a-knot ends: at the first and last frame the velocity is the motion's own (not forced to zero)
    for tq in (t[0], t[-1]):
        want = (A * W * math.cos(W * tq), -A * W * math.sin(W * tq))
        assert rec.velocity(float(tq)) == pytest.approx(want, abs=5e-3)
    # outside the recording: the first / last sample, velocity and yaw rate zero
    assert rec.pose(-1.0) == pytest.approx(rec.pose(0.0), abs=1e-15)
    assert rec.pose(t[-1] + 1.0) == pytest.approx(tuple(rec.track[-1, :2]) + (rec.pose(t[-1])[2],), abs=1e-12)
    assert rec.velocity(-1e-9) == (0.0, 0.0) and rec.velocity(t[-1] + 1e-9) == (0.0, 0.0)
    assert rec.yaw_rate(-1.0) == 0.0 and rec.yaw_rate(t[-1] + 1.0) == 0.0


def test_the_splines_are_built_once_per_recording(monkeypatch):
    built = []

    class Counting(CubicSpline):
        def __init__(self, *args, **kwargs):
            built.append(1)
            super().__init__(*args, **kwargs)

    monkeypatch.setattr(recordings, "CubicSpline", Counting)
    kp = _kp_rec()
    assert len(built) == 2  # the pose track and the keypoints
    for tq in np.linspace(0.0, 0.6, 50):
        kp.pose(tq), kp.velocity(tq), kp.keypoints_at(tq), kp.keypoint_velocities(tq), kp.yaw_rate(tq)
    assert len(built) == 2


def test_yaw_is_unwrapped_before_the_spline_and_point_clouds_stay_held():
    # yaw crosses +-pi each frame the short way: the spline runs through the unwrapped 3.0, 3.2, 3.4, 3.6
    yaw = np.array([3.0, 3.2, 3.4, 3.6])
    wrapped = np.angle(np.exp(1j * yaw))  # 3.0, 3.2 - 2 pi, ...
    rec = Recorded(t=[0.0, 0.1, 0.2, 0.3], poses=np.column_stack((np.zeros(4), np.zeros(4), wrapped)))
    assert math.remainder(rec.pose(0.15)[2] - 3.3, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    assert rec.yaw_rate(0.15) == pytest.approx(2.0, abs=1e-12)
    cloud = Recorded(t=[0.0, 0.1, 0.2], points=[[1.0, 0, 1], [2.0, 0, 1], [4.0, 0, 1]], counts=[1, 1, 1])
    assert cloud.pose(0.19)[:2] == (2.0, 0.0) and cloud.velocity(0.19) == pytest.approx((10.0, 0.0))
