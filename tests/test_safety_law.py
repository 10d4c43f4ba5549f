"""The safety layer's law against hand calculations and `safety_reference`'s independent recomputation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from safety_reference import (
    allowed_speed_bruteforce,
    coal_pairs,
    contact_speed,
    iso_table,
    point_jacobian,
    ray_hits_box,
)

from mpc_mass.control import ControlState
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import Episode
from mpc_mass.formulations import load_formulation
from mpc_mass.human import body_at
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.robots import load_robot
from mpc_mass.safety.contact import Surface, clamping, pair_limits
from mpc_mass.safety.layer import (
    Actuation,
    PairContext,
    Pairs,
    RobotBodies,
    SafetySettings,
    contact_pairs,
    qp_rows,
    robot_bodies,
    speed_cap,
)
from mpc_mass.safety.ssm import allowed_closing_speed


def test_pair_limits_by_hand():
    # chest, m_R = 4 kg. Free: F = 2 · 140 N, K = 25 N/mm: E = 280² / 50 000 = 1.568 J, μ = (1/40 + 1/4)⁻¹ = 3.636 kg.
    # Clamping: F = 140 N: E = 0.392 J, μ = m_R = 4 kg (no recoil).
    lim = pair_limits(("chest", "chest"), np.array([False, True]), np.array([4.0, 4.0]), np.full(2, np.inf))
    np.testing.assert_allclose(lim.e_max, [1.568, 0.392], rtol=1e-12)
    np.testing.assert_allclose(lim.mu, [1 / (1 / 40 + 1 / 4), 4.0], rtol=1e-12)
    np.testing.assert_allclose(lim.v_contact, [math.sqrt(2 * 1.568 / (1 / (1 / 40 + 1 / 4))), math.sqrt(0.392 / 2)],
                               rtol=1e-12)
    # a 0.5 cm² tool edge on a hand, clamped: F = min(140 N, 190 N/cm² · 0.5 cm² = 95 N) = 95 N; K = 75 N/mm
    lim = pair_limits(("hands_fingers",), np.array([True]), np.array([2.0]), np.array([0.5e-4]))
    assert lim.e_max[0] == pytest.approx(95.0**2 / 150000.0, rel=1e-12)
    assert lim.v_contact[0] == pytest.approx(95.0 / math.sqrt(2.0 * 75000.0), rel=1e-12)


@pytest.mark.parametrize("clamped", [False, True])
def test_an_unknown_region_gets_the_strictest_one_by_brute_force(clamped):
    m_r = np.logspace(-1, 3, 60)
    lim = pair_limits(("unknown",) * m_r.size, np.full(m_r.size, clamped), m_r, np.full(m_r.size, np.inf))
    lowest = [min(contact_speed(r, clamped, m)[2] for r in iso_table()) for m in m_r]
    np.testing.assert_allclose(lim.v_contact, lowest, rtol=1e-12)


def test_clamping_needs_a_surface_behind_the_human_point_within_its_thickness():
    bench = Surface("bench", (0.0, 0.0, 0.725), (0.5, 0.5, 0.025))
    lo, hi = np.array([-0.5, -0.5, 0.70]), np.array([0.5, 0.5, 0.75])
    rng = np.random.default_rng(4)
    points = np.column_stack([rng.uniform(-0.7, 0.7, 400), rng.uniform(-0.7, 0.7, 400), rng.uniform(0.6, 1.0, 400)])
    u = rng.normal(size=(400, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    thickness = rng.uniform(0.02, 0.2, 400)
    got = clamping(points, u, thickness, (bench,))
    want = [ray_hits_box(p, d, t, lo, hi) for p, d, t in zip(points, u, thickness)]
    assert got.tolist() == want
    assert 20 < sum(want) < 380  # both kinds occur
    # by hand: a hand 3 cm above the bench pushed down is clamped; pushed sideways or up it is free
    hand = np.array([[0.0, 0.0, 0.78]] * 3)
    dirs = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert clamping(hand, dirs, np.full(3, 0.08), (bench,)).tolist() == [True, False, False]
    assert not clamping(hand[:1], dirs[:1], np.array([0.02]), (bench,))[0]  # thinner than the gap: free


def test_the_closed_form_law_matches_a_brute_force_time_march():
    rng = np.random.default_rng(7)
    for _ in range(25):
        d, c0, v_c, b = rng.uniform(0.0, 0.6), rng.uniform(-0.5, 1.2), rng.uniform(0.1, 1.5), rng.uniform(0.5, 20.0)
        tau, a_max = rng.choice([0.0, 0.03, 0.1]), rng.choice([5.0, 11.5, math.inf])
        got, _, _ = allowed_closing_speed(np.array([d]), np.array([c0]), np.array([v_c]), np.array([b]),
                                          reaction_s=1e-3, age_s=tau, uncertainty_m=0.01, human_speed_max=1.6,
                                          human_accel_max=a_max)
        want = allowed_speed_bruteforce(d, max(c0, 0.0), v_c, b, T=1e-3, tau=tau, Z=0.01, v_max=1.6, a_max=a_max)
        assert got[0] == pytest.approx(want, abs=2e-3), (d, c0, v_c, b, tau, a_max)


def test_far_pairs_impose_nothing_close_pairs_bind():
    d = np.array([0.01, 0.1, 0.3, 1.0])
    v, pfl, stop = allowed_closing_speed(d, np.zeros(4), np.full(4, 0.5), np.full(4, 5.0), reaction_s=1e-3,
                                         age_s=0.0, uncertainty_m=0.0, human_speed_max=1.6, human_accel_max=11.5)
    assert np.all(np.diff(v) > 0) and v[-1] > 2.0  # 1 m away: far above any path speed
    assert v[0] == pytest.approx(0.5 - 11.5e-3, abs=0.02)  # in reach: the contact limit less the person's start


def _robot_state(q_deg):
    robot = load_robot("lwr4plus")
    model, data = robot.model, robot.model.createData()
    q = robot.q_from_angles(np.radians(q_deg))
    v = np.random.default_rng(3).normal(scale=0.4, size=robot.nv)
    pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return robot, model, data, q, v, M


def test_a_tool_pair_by_hand_and_against_pinocchio():
    robot, model, data, q, v, M = _robot_state([10, 40, -20, -80, 30, 50, 0])
    x = data.oMf[robot.ee_frame_id].translation.copy()
    centre = x + np.array([0.3, 0.0, 0.0])  # a vertical chest capsule 0.3 m along +x, closing at 0.2 m/s
    human = CapsuleSet(("c",), ("chest",), np.array([centre - [0, 0, 0.2]]), np.array([centre + [0, 0, 0.2]]),
                       np.array([0.15]), (None,))
    vh = np.tile([-0.2, 0.0, 0.0], (1, 2, 1))
    h = pin.rnea(model, data, q, v, np.zeros(robot.nv))
    act = Actuation(M, h, robot.tau_max)
    pairs = contact_pairs(robot_bodies(model, data, v, robot.ee_frame_id), np.linalg.cholesky(M), v, human, vh,
                          SafetySettings(), PairContext(actuation=act, age_s=0.02, uncertainty_m=0.01))
    u = np.array([1.0, 0.0, 0.0])
    J = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    w = u @ J
    m_r = 1.0 / (w @ np.linalg.solve(M, w))
    e_max, mu, v_c = contact_speed("chest", False, m_r)
    c = np.linalg.solve(M, w)  # the deceleration capability by hand: the torque-box vertex
    b = 0.5 * -(c @ (-np.sign(c) * robot.tau_max - h))
    want = allowed_speed_bruteforce(0.15, 0.2, v_c, b, T=1e-3, tau=0.02, Z=0.01, v_max=1.6, a_max=11.5)
    assert pairs.d[0] == pytest.approx(0.15) and pairs.m_robot[0] == pytest.approx(m_r, rel=1e-10)
    assert pairs.mu[0] == pytest.approx(mu, rel=1e-10) and pairs.e_max[0] == pytest.approx(e_max, rel=1e-12)
    assert not pairs.clamping[0] and pairs.brake[0] == pytest.approx(b, rel=1e-9)
    assert pairs.v_robot[0] == pytest.approx(w @ v, rel=1e-10)
    assert pairs.v_rel[0] == pytest.approx(w @ v + 0.2, rel=1e-10)
    assert pairs.energy[0] == pytest.approx(0.5 * mu * max(w @ v + 0.2, 0.0) ** 2, rel=1e-10)
    assert pairs.v_allowed[0] == pytest.approx(want, abs=2e-3)
    # a layer blind to the person's velocity would allow more: the test above would see it
    blind = contact_pairs(robot_bodies(model, data, v, robot.ee_frame_id), np.linalg.cholesky(M), v, human,
                          np.zeros_like(vh), SafetySettings(), PairContext(actuation=act, age_s=0.02,
                                                                           uncertainty_m=0.01))
    assert blind.v_allowed[0] > pairs.v_allowed[0] + 0.05


def test_a_tool_sphere_moves_the_contact_point_onto_its_surface():
    # the payload as a 5 cm sphere about the tool point: the gap is 5 cm shorter, and m_R is Khatib's mass at the
    # sphere's surface point toward the chest (the tool frame's rotation moves it), by Pinocchio
    robot, model, data, q, v, M = _robot_state([10, 40, -20, -80, 30, 50, 0])
    x = data.oMf[robot.ee_frame_id].translation.copy()
    centre = x + np.array([0.3, 0.0, 0.0])
    human = CapsuleSet(("c",), ("chest",), np.array([centre - [0, 0, 0.2]]), np.array([centre + [0, 0, 0.2]]),
                       np.array([0.15]), (None,))
    act = Actuation(M, pin.rnea(model, data, q, v, np.zeros(robot.nv)), robot.tau_max)
    settings = SafetySettings(tool_radius_m=0.05)
    pairs = contact_pairs(robot_bodies(model, data, v, robot.ee_frame_id, tool_radius_m=0.05),
                          np.linalg.cholesky(M), v, human, np.zeros((1, 2, 3)), settings, PairContext(actuation=act))
    u = np.array([1.0, 0.0, 0.0])
    w = u @ point_jacobian(model, data, robot.ee_frame_id, x + 0.05 * u)
    assert pairs.d[0] == pytest.approx(0.10, abs=1e-12)
    assert pairs.m_robot[0] == pytest.approx(1.0 / (w @ np.linalg.solve(M, w)), rel=1e-10)
    assert pairs.v_robot[0] == pytest.approx(w @ v, rel=1e-10)
    with pytest.raises(ValueError, match="tool_radius_m"):
        SafetySettings(tool_radius_m=-0.01)


def _pairs(W, v_allowed, v_robot=0.0, d=0.3, vh=(0.0, 0.0, 0.0), mu=3.0, e_max=1.0, v_c=0.8) -> Pairs:
    W = np.atleast_2d(np.asarray(W, float))
    n = len(W)
    one = np.ones(n)
    return Pairs(np.zeros(n, int), np.arange(n), np.tile([1.0, 0, 0], (n, 1)), one * d, np.zeros((n, 3)),
                 np.zeros((n, 3)), np.tile(vh, (n, 1)), W, np.zeros(n), one * 4.0, one * 40.0, one * mu, one * e_max,
                 np.zeros(n, bool), one * v_c, one * 5.0, np.asarray(v_allowed, float) * one, one, ("chest",) * n,
                 one * v_robot - np.tile(vh, (n, 1))[:, 0], one * v_robot)


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 60.0])
def test_the_speed_cap_by_hand(angle_deg):
    # J = I (6 DoF): the tangent ξ = x is the task velocity per ṡ; the pair's w is at `angle` from x. At rest the
    # robot point's closing speed one tick ahead is cos(angle) ṡ⁺: the cap is 0.98 v_allowed / cos(angle)
    a = math.radians(angle_deg)
    pairs = _pairs([math.cos(a), math.sin(a), 0, 0, 0, 0], 0.5)
    cap = speed_cap(pairs, np.eye(6), np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0]), SafetySettings(), damping=0.0)
    assert cap == pytest.approx(0.98 * 0.5 / math.cos(a), rel=1e-12)
    # a 7th joint's velocity is null-space motion: its 0.05 m/s along u stays and takes that much from the cap
    J = np.hstack([np.eye(6), np.zeros((6, 1))])
    pairs7 = _pairs([1.0, 0, 0, 0, 0, 0, 0.5], 0.5)
    v = np.array([0.3, 0, 0, 0, 0, 0, 0.1])
    cap7 = speed_cap(pairs7, J, v, np.array([1.0, 0, 0, 0, 0, 0]), SafetySettings(margin=0.0), damping=0.0)
    assert cap7 == pytest.approx(0.5 - 0.05, rel=1e-12)


def test_qp_rows_pick_the_least_slack_and_divide_by_dt():
    pairs = _pairs(np.eye(3), [0.5, 0.4, 0.9])
    pairs = dataclasses.replace(pairs, v_robot=np.array([0.1, 0.3, 0.2]))
    rows = qp_rows(pairs, np.zeros(3), 1e-3, SafetySettings(rows=2, qp_margin=0.0))
    np.testing.assert_allclose(rows.G_a, np.eye(3)[[1, 0]])  # slack 0.1 and 0.4 (the third: 0.7)
    np.testing.assert_allclose(rows.h, [(0.4 - 0.3) / 1e-3, (0.5 - 0.1) / 1e-3])
    # a row no torque meets asks for 0.9 of the strongest deceleration (M = 4 I: −τ_max / 4 along u)
    fast = dataclasses.replace(_pairs([1.0, 0, 0], 0.0), v_robot=np.array([1.0]))
    act = Actuation(4.0 * np.eye(3), np.zeros(3), np.full(3, 2.0))
    np.testing.assert_allclose(qp_rows(fast, np.zeros(3), 1e-3, SafetySettings(qp_margin=0.0), act).h, [-0.45])


def test_contact_violations_and_who_drove_them_by_hand():
    # in contact (d = 2 mm), μ = 3 kg, E_max = 1 J: v_rel above sqrt(2/3) = 0.816 m/s violates
    robot_fast = _pairs([1.0, 0, 0], 0.5, v_robot=0.9, d=0.002, vh=(0.0, 0, 0), v_c=0.816)
    assert robot_fast.in_contact_violations(0.005).tolist() == [True]
    assert robot_fast.robot_share_exceeded().tolist() == [True]
    # the person runs at 1 m/s into a stopped robot point: a violation, the person's doing (share max(0.816 − 1, 0))
    person = _pairs([1.0, 0, 0], 0.5, v_robot=0.0, d=0.002, vh=(-1.0, 0, 0), v_c=0.816)
    assert person.in_contact_violations(0.005).tolist() == [True]
    assert person.robot_share_exceeded().tolist() == [False]
    moving = _pairs([1.0, 0, 0], 0.5, v_robot=0.05, d=0.002, vh=(-1.0, 0, 0), v_c=0.816)  # it still closed: robot's
    assert moving.robot_share_exceeded().tolist() == [True]
    far = _pairs([1.0, 0, 0], 0.5, v_robot=0.9, d=0.05, v_c=0.816)
    assert far.in_contact_violations(0.005).tolist() == [False]


def _near_axis_clamped_hand(v_joint: float, clamped_approach: str) -> Pairs:
    """One robot point whose only joint moves it along u = −z by 1e-4 m per rad (M = 1 kg m²: m_R = 1e8 kg), 0.38 m
    above a still hand that lies on a box (clamped), no stop credit: a link point near its joint axis, as at the
    pick_place_pfl sweep's SSM violation ticks."""
    tool = np.array([[0.0, 0.0, 0.5]])
    bodies = RobotBodies(CapsuleSet.points(tool, 0.0), tool, np.array([[[0.0], [0.0], [-1e-4]]]), np.zeros((1, 3, 1)),
                         np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    hand = CapsuleSet(("hand",), ("hands_fingers",), np.array([[0.0, 0.0, 0.1]]), np.array([[0.0, 0.0, 0.1]]),
                      np.array([0.02]), (None,))
    bench = Surface("bench", (0.0, 0.0, 0.045), (0.5, 0.5, 0.045))  # its top 1 cm into the hand's thickness
    settings = SafetySettings(braking_fraction=0.0, braking_decel_m_s2=0.0, clamped_approach=clamped_approach)
    return contact_pairs(bodies, np.eye(1), np.array([v_joint]), hand, np.zeros((1, 2, 3)), settings,
                         PairContext(surfaces=(bench,)))


def test_a_clamped_pair_near_a_joint_axis_by_hand_under_both_clamped_approaches():
    # by hand: m_R = 1 / (1e-4)² = 1e8 kg; the hand's quasi-static limit E = 140² / (2 · 75 000) J, clamped
    # v_c = sqrt(2 E / m_R) = 5.1e-5 m/s; the approach margin h(T) = 11.5 m/s² · 1 ms = 0.0115 m/s is larger, so
    # "added" (the default) allows 0 m/s and a creep of 1e-6 m/s (0.01 rad/s) breaks it; "free_contact" holds the
    # robot alone to the clamped v_c and the robot plus h(T) to the free contact's (transient: twice the force,
    # μ = (1/0.6 + 1/m_R)⁻¹ kg), so it allows the clamped v_c, which the creep is within
    e_qs, _, v_clamped = contact_speed("hands_fingers", True, 1e8)
    _, _, v_free = contact_speed("hands_fingers", False, 1e8)
    assert e_qs == pytest.approx(140.0**2 / (2 * 75_000.0)) and v_clamped == pytest.approx(5.1e-5, rel=0.01)
    h_T = 11.5 * 1e-3
    for mode, allowed in (("added", max(v_clamped - h_T, 0.0)), ("free_contact", min(v_clamped, v_free - h_T))):
        pairs = _near_axis_clamped_hand(0.01, mode)
        assert bool(pairs.clamping[0]) and pairs.m_robot[0] == pytest.approx(1e8, rel=1e-9)
        assert pairs.v_contact[0] == pytest.approx(v_clamped, rel=1e-9)  # the logged v_c is the clamped one
        assert pairs.v_robot[0] == pytest.approx(1e-6, rel=1e-9)
        assert pairs.v_allowed[0] == pytest.approx(allowed, rel=1e-9, abs=1e-15), mode
    assert _near_axis_clamped_hand(0.01, "added").speed_ratio[0] == math.inf
    assert _near_axis_clamped_hand(0.01, "free_contact").speed_ratio[0] == pytest.approx(1e-6 / v_clamped)
    with pytest.raises(ValueError, match="clamped_approach.*'added', 'free_contact'"):
        SafetySettings(clamped_approach="robot")


@pytest.mark.slow
@pytest.mark.parametrize("name, duration, ticks", [("pick-place-walk", 3.0, 15), ("pick-place", 2.0, 10),
                                                   ("pick-place-panda", 2.0, 10), ("pick-place-pfl", 2.0, 10)])
def test_the_logged_pairs_match_an_independent_recompute(name, duration, ticks):
    # a short episode of each moving scenario, fixed posture: at sampled ticks, every robot body (the tool as its
    # declared sphere) × every human capsule by coal, m_R (rotor inertia on) from Pinocchio at coal's witness point,
    # the contact type by a sampled ray against the scenario's surfaces, the law by brute force; the log's largest
    # v_robot / v_allowed over all pairs, the closest distance and the contact-violation flag must agree (a layer
    # blind to the person's speed would not: the walker closes on the arm)
    scenario = get_scenario(name).with_overrides(duration_s=duration)
    episode = Episode(scenario, load_formulation("fixed"))
    log = episode.run()
    robot, model = episode.robot, episode.robot.model
    assert np.all(model.armature > 0)
    data = model.createData()
    motion, body = episode.motion, episode.sensor.body
    settings = episode.safety
    frames = (robot.ee_frame_id,) + tuple(model.getFrameId(s.joint) for s in episode.geometry.segments)
    boxes = [(np.subtract(b.center_m, b.half_extents_m), np.add(b.center_m, b.half_extents_m))
             for b in scenario.surfaces]
    for k in np.linspace(100, log.n - 100, ticks).astype(int):  # off the walk's start and turn (velocity kinks)
        t = log["t"][k]
        q, v = robot.q_from_angles(log["q"][k]), log["v"][k]
        state = ControlState.compute(robot, data, q, v)
        pin.updateFramePlacements(model, data)
        act = episode._actuation(state)
        caps = body_at(body, motion, t)
        before, after = body_at(body, motion, t - 1e-5), body_at(body, motion, t + 1e-5)
        tool = data.oMf[robot.ee_frame_id].translation[None, :].copy()
        links = episode.geometry.capsules(data)
        robot_caps = CapsuleSet(("tool",) + links.names, ("robot",) * len(frames), np.vstack([tool, links.p0]),
                                np.vstack([tool, links.p1]), np.concatenate([[settings.tool_radius_m], links.radius]),
                                (None,) * len(frames))
        ratios, dists, hits = [], [], []
        for i, j, dist, p_robot, p_human in coal_pairs(robot_caps, caps):
            u = (p_human - p_robot) / np.linalg.norm(p_human - p_robot)
            w = u @ point_jacobian(model, data, frames[i], p_robot)
            if np.linalg.norm(w) < 1e-9:
                continue
            m_r = 1.0 / (w @ np.linalg.solve(state.M, w))
            ab = caps.p1[j] - caps.p0[j]
            s = float(np.clip((p_human - caps.p0[j]) @ ab / (ab @ ab), 0, 1)) if ab @ ab > 1e-18 else 0.0
            vel = ((1 - s) * (after.p0[j] - before.p0[j]) + s * (after.p1[j] - before.p1[j])) / 2e-5
            region = caps.back_regions[j] if caps.back_regions[j] is not None and u @ caps.forward > 0 \
                else caps.regions[j]
            clamped = any(ray_hits_box(p_human, u, 2.0 * caps.radius[j], lo, hi) for lo, hi in boxes)
            e_max, mu, v_c = contact_speed(region, clamped, m_r)
            dists.append(dist)
            hits.append(dist <= settings.contact_tolerance_m and 0.5 * mu * max(w @ v - u @ vel, 0.0) ** 2 > e_max)
            if w @ v <= 0:  # a receding robot point has ratio 0 whatever the law allows: no brute force needed
                ratios.append(0.0)
                continue
            c = np.linalg.solve(state.M, w)
            a_star = np.linalg.solve(state.M, -np.sign(c) * robot.tau_max - state.h)
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(a_star > 0, act.a_hi / a_star, np.where(a_star < 0, act.a_lo / a_star, np.inf))
            b = -settings.braking_fraction * min(1.0, room.min()) * min(w @ a_star, 0.0)
            allowed = allowed_speed_bruteforce(dist, max(-u @ vel, 0.0), v_c, b, T=1e-3, tau=0.0, Z=0.0, v_max=1.6,
                                               a_max=settings.human_accel_max_m_s2)
            ratios.append(w @ v / allowed)
        assert log["d_contact"][k] == pytest.approx(min(dists), abs=1e-6)
        assert log["speed_ratio_true"][k] == pytest.approx(max(ratios), rel=5e-3, abs=1e-4)
        assert bool(log["contact_violation"][k]) == any(hits)
    assert np.max(log["speed_ratio_true"]) > 0.05  # the check is not vacuous: the arm closes on a person
