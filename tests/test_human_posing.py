"""Tests for mpc_mass.human.posing: body_at and end_velocities (rigid motions: bit-identity, hand calculations)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mpc_mass.human import (
    Approach,
    Circle,
    HumanBody,
    RandomWalk,
    Recorded,
    body_at,
    end_velocities,
    make_motion,
    point_velocity,
)

BODY = HumanBody.adult(1.8)
RIGID = [
    Circle(radius=1.3, speed=0.4, phase0=0.3),
    Approach(start_distance=2.0, stop_distance=0.7, speed=0.5, bearing=1.0),
    RandomWalk(seed=2, duration=20.0),
    Recorded(t=[0.0, 1.0, 3.0], poses=[[1.0, 0.0, 0.0], [1.5, 0.5, 1.0], [0.5, 1.0, -2.5]]),
]


@pytest.mark.parametrize("motion", RIGID, ids=lambda m: type(m).__name__)
def test_body_at_of_a_rigid_motion_is_in_world_of_its_pose_bit_for_bit(motion):
    for t in (0.0, 0.37, 1.9, 7.25):
        got, want = body_at(BODY, motion, t), BODY.in_world(motion.pose(t))
        assert got.names == want.names and got.regions == want.regions
        for name in ("p0", "p1", "radius", "forward"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), name


def test_circle_end_velocities_are_a_rotation_about_the_base():
    # the circle walker faces the base: the whole body turns rigidly about world z at speed/radius rad/s
    m = Circle(radius=1.3, speed=0.4, phase0=0.3)
    w = 0.4 / 1.3
    for t in (0.0, 2.3, 11.0):
        caps = body_at(BODY, m, t)
        v = end_velocities(BODY, m, t)
        for k, end in enumerate((caps.p0, caps.p1)):
            want = w * np.column_stack((-end[:, 1], end[:, 0], np.zeros(len(end))))
            np.testing.assert_allclose(v[:, k], want, atol=1e-12)


@pytest.mark.parametrize("motion", RIGID, ids=lambda m: type(m).__name__)
def test_end_velocities_match_finite_differences_of_body_at(motion):
    h = 1e-6
    for t in (0.41, 1.73, 2.27):  # off the recordings' and random walk's sample times
        v = end_velocities(BODY, motion, t)
        assert v.shape == (len(BODY.capsules), 2, 3)
        a, b = body_at(BODY, motion, t - h), body_at(BODY, motion, t + h)
        fd = np.stack(((b.p0 - a.p0) / (2 * h), (b.p1 - a.p1) / (2 * h)), axis=1)
        np.testing.assert_allclose(v, fd, atol=1e-6)


def test_point_velocity_interpolates_the_end_velocities():
    m = make_motion("circle", radius=1.0, speed=0.5)
    v = end_velocities(BODY, m, 1.0)
    caps = body_at(BODY, m, 1.0)
    k = caps.names.index("left_thigh")
    lam = 0.25
    point = (1 - lam) * caps.p0[k] + lam * caps.p1[k]
    w = 0.5 / 1.0
    np.testing.assert_allclose(point_velocity(v, k, lam), w * np.array([-point[1], point[0], 0.0]), atol=1e-12)
    with pytest.raises(ValueError, match="segment parameter"):
        point_velocity(v, k, 1.5)
    assert math.isfinite(float(v.sum()))
