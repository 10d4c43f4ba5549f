"""Tests for the capsule closest points (mpc_mass.model.capsules, via perceive): hand calculations, coal, brute
force."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.human import Capsule, HumanBody, perceive
from mpc_mass.model.link_capsules import LinkCapsules, offset_in_frame
from mpc_mass.model.robots import load_robot


def test_skew_capsules_and_several_points():
    human = [Capsule("bar", "chest", (0, -1, 1), (0, 1, 1), 0.2)]
    p = perceive(human, [("r", (-1, 0, 0), (1, 0, 0), 0.1)])
    assert p.d == pytest.approx(0.7)
    np.testing.assert_allclose(p.u, (0, 0, 1), atol=1e-12)
    np.testing.assert_allclose(p.robot_point, (0, 0, 0.1), atol=1e-12)
    np.testing.assert_allclose(p.human_point, (0, 0, 0.8), atol=1e-12)
    p = perceive(human, np.array([[0.0, 0.0, -3.0], [0.5, 0.3, 1.6], [0.0, 0.0, 0.0]]))  # d: 3.8, 0.581, 0.8
    assert p.robot_link == 1 and p.d == pytest.approx(math.hypot(0.5, 0.6) - 0.2)
    expected = np.array([0.0, 0.3, 1.0]) + 0.2 * np.array([0.5, 0, 0.6]) / math.hypot(0.5, 0.6)
    np.testing.assert_allclose(p.human_point, expected)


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


@pytest.mark.slow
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


def test_offset_in_frame_inverts_the_placement():
    rng = np.random.default_rng(3)
    placement = pin.SE3.Random()
    offset = rng.uniform(-1, 1, 3)
    world = placement.act(offset)
    np.testing.assert_allclose(offset_in_frame(placement, world), offset, atol=1e-12)
    np.testing.assert_allclose(offset_in_frame(placement, list(world)), placement.actInv(world), atol=1e-12)


def test_link_capsules_run_joint_origin_to_joint_origin():
    robot = load_robot("lwr4plus")
    links = LinkCapsules(robot)
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model) + 0.3
    pin.framesForwardKinematics(model, data, q)
    caps = links.capsules(data)
    assert len(caps) == len(links.segments) and set(caps.regions) == {"robot"}
    np.testing.assert_allclose(caps.radius, 0.06)
    last = links.segments[-1]
    assert last.end_frame == robot.ee_frame_id
    np.testing.assert_allclose(caps.p1[-1], data.oMf[robot.ee_frame_id].translation)
    for seg, p0 in zip(links.segments, caps.p0):
        np.testing.assert_allclose(p0, data.oMf[model.getFrameId(seg.joint)].translation)
    # the offset of the capsule's far end, in the carrying joint's frame, maps back to the world point
    frame, offset = links.frame_and_offset(data, last.joint, caps.p1[-1])
    assert frame == last.joint
    np.testing.assert_allclose(data.oMf[model.getFrameId(frame)].act(offset), caps.p1[-1], atol=1e-12)
