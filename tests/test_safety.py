"""The ISO/TS 15066 safety layer against hand calculations and Pinocchio: μ, E_max, v_rel, the path-speed cap."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.control import TaskReference
from mpc_mass.episode.scenarios import ScenarioError, get_scenario
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.robots import load_robot
from mpc_mass.safety.layer import (
    Actuation,
    Pairs,
    SafetySettings,
    cloud_capsules,
    contact_pairs,
    qp_rows,
    region_data,
    robot_bodies,
    speed_cap,
    strictest_region_data,
)


def test_region_limits_by_hand():
    # chest, quasi-static: F = 140 N, K = 25 N/mm: E = F² / 2K = 140² / (2 · 25 000) = 0.392 J; m_H = 40 kg
    assert region_data("chest", "quasi_static") == pytest.approx((40.0, 0.392))
    # transient doubles the force: 280² / 50 000 = 1.568 J; hands: (2·140)² / (2·75 000) = 0.52267 J, m_H 0.6 kg
    assert region_data("chest", "transient") == pytest.approx((40.0, 1.568))
    assert region_data("hands_fingers", "transient") == pytest.approx((0.6, 280.0**2 / 150000.0))


def _iso_table() -> list[dict]:
    """The ISO table as the data file states it (N, N/mm, kg), read here without `mpc_mass.safety`."""
    import importlib.resources
    import tomllib

    text = importlib.resources.files("mpc_mass").joinpath("data", "iso_ts_15066_body_regions.toml").read_text()
    return tomllib.loads(text)["region"]


def test_a_point_cloud_gets_the_strictest_region_by_brute_force():
    # by hand from the data file: the largest m_H is 75 kg (thighs_knees, lower_legs), the smallest E_max the
    # face's, F² / 2K = 65² / (2 · 75 000 N/m) = 0.028 J quasi-static, (2 · 65)² / 150 000 transient
    assert region_data("unknown", "quasi_static") == pytest.approx((75.0, 65.0**2 / 150000.0), rel=1e-12)
    assert region_data("unknown", "transient") == pytest.approx((75.0, 130.0**2 / 150000.0), rel=1e-12)
    m_r = np.logspace(-1, 3, 200)  # 0.1 kg to 1 t
    for contact, factor in (("quasi_static", 1.0), ("transient", 2.0)):
        # every region's allowed closing speed v = F / sqrt(μ K) (Annex A), from the file's numbers
        speeds = np.array([factor * r["force_quasi_static_N"] / np.sqrt(
            r["spring_constant_N_per_mm"] * 1000.0 / (1.0 / r["effective_mass_kg"] + 1.0 / m_r)) for r in _iso_table()])
        lowest = speeds.min(axis=0)
        m_h, e_max = region_data("unknown", contact)  # the bound without m_R: at most every region's speed
        assert np.all(np.sqrt(2.0 * e_max * (1.0 / m_h + 1.0 / m_r)) <= lowest * (1 + 1e-12))
        m_h, e_max = strictest_region_data(m_r, contact)  # per m_R: exactly the strictest region's speed
        np.testing.assert_allclose(np.sqrt(2.0 * e_max * (1.0 / m_h + 1.0 / m_r)), lowest, rtol=1e-12)
    # which region is strictest depends on m_R: the face for a light robot, the lower legs for a heavy one
    assert strictest_region_data(np.array([4.0, 100.0]), "quasi_static")[0].tolist() == [4.4, 75.0]


def test_every_cloud_point_is_a_candidate_contact_with_its_strictest_region():
    robot = load_robot("lwr4plus")
    model, data = robot.model, robot.model.createData()
    q = robot.q_from_angles(np.radians([10, 40, -20, -80, 30, 50, 0]))
    v = np.random.default_rng(1).normal(scale=0.3, size=robot.nv)
    pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    x = data.oMf[robot.ee_frame_id].translation.copy()
    points = x + np.array([[0.5, 0.0, 0.0], [0.0, 0.6, 0.1], [0.0, 0.0, -0.7]])
    vh = np.array([-0.1, 0.05, 0.0])
    pairs = contact_pairs(robot_bodies(model, data, v, robot.ee_frame_id), np.linalg.cholesky(M), v,
                          cloud_capsules(points), np.broadcast_to(vh, (3, 2, 3)), SafetySettings())
    J = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    d = np.linalg.norm(points - x, axis=1)
    np.testing.assert_allclose(pairs.d, d, rtol=1e-12)
    table = _iso_table()
    for i, p in enumerate(points):
        u = (p - x) / d[i]
        m_r = 1.0 / (u @ J @ np.linalg.solve(M, J.T @ u))
        # brute force over the file's regions: the lowest allowed speed² 2 E_max / μ + 2 a_b Δd (a_b = 1 m/s²)
        lowest = min(r["force_quasi_static_N"] ** 2 / (r["spring_constant_N_per_mm"] * 1000.0)
                     * (1.0 / r["effective_mass_kg"] + 1.0 / m_r) for r in table) + 2.0 * (d[i] - d.min())
        assert pairs.m_robot[i] == pytest.approx(m_r, rel=1e-10)
        assert pairs.allowed_speed[i] == pytest.approx(math.sqrt(lowest), rel=1e-10)
        assert pairs.v_rel[i] == pytest.approx(u @ (J @ v) - u @ vh, rel=1e-10)
    assert pairs.region == ("unknown",) * 3


def _one_capsule(p0, p1, radius: float, region: str) -> CapsuleSet:
    return CapsuleSet(("c",), (region,), np.array([p0], float), np.array([p1], float), np.array([radius]), (None,))


def test_a_tool_pair_by_hand_and_against_pinocchio():
    robot = load_robot("lwr4plus")
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(3)
    q = robot.q_from_angles(np.radians([10, 40, -20, -80, 30, 50, 0]))
    v = rng.normal(scale=0.4, size=robot.nv)
    pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    L = np.linalg.cholesky(M)
    x = data.oMf[robot.ee_frame_id].translation.copy()
    # a vertical chest capsule 0.5 m away along +x of the tool point, moving toward the robot at 0.2 m/s
    centre = x + np.array([0.5, 0.0, 0.0])
    human = _one_capsule(centre - [0, 0, 0.2], centre + [0, 0, 0.2], 0.15, "chest")
    vh = np.tile([-0.2, 0.0, 0.0], (1, 2, 1))
    settings = SafetySettings()
    pairs = contact_pairs(robot_bodies(model, data, v, robot.ee_frame_id), L, v, human, vh, settings)
    u = np.array([1.0, 0.0, 0.0])
    J = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    m_r = 1.0 / (u @ J @ np.linalg.inv(M) @ J.T @ u)  # Khatib, from Pinocchio's M and Jacobian
    mu = 1.0 / (1.0 / 40.0 + 1.0 / m_r)
    v_rel = u @ (J @ v) + 0.2
    np.testing.assert_allclose(pairs.u[0], u, atol=1e-12)
    assert pairs.d[0] == pytest.approx(0.5 - 0.15)
    assert pairs.m_robot[0] == pytest.approx(m_r, rel=1e-10)
    assert pairs.mu[0] == pytest.approx(mu, rel=1e-10)
    assert pairs.v_rel[0] == pytest.approx(v_rel, rel=1e-10)
    assert pairs.energy[0] == pytest.approx(0.5 * mu * max(v_rel, 0.0) ** 2, rel=1e-10)
    assert pairs.e_allowed[0] == pytest.approx(0.392)  # the closest pair: no braking credit
    assert pairs.region == ("chest",)


def test_behind_the_person_is_the_back_region():
    robot = load_robot("lwr4plus")
    model, data = robot.model, robot.model.createData()
    q, v = robot.q_home, np.zeros(robot.nv)
    pin.forwardKinematics(model, data, q, v, v)
    pin.updateFramePlacements(model, data)
    pin.computeJointJacobians(model, data, q)
    x = data.oMf[robot.ee_frame_id].translation
    c = x + [0.6, 0, 0]
    human = CapsuleSet(("chest",), ("chest",), np.array([c - [0, 0, .2]]), np.array([c + [0, 0, .2]]),
                       np.array([0.15]), ("back_shoulders",), forward=np.array([1.0, 0.0, 0.0]))  # facing away
    L = np.linalg.cholesky(np.triu(pin.crba(model, data, q)) + np.triu(pin.crba(model, data, q), 1).T)
    pairs = contact_pairs(robot_bodies(model, data, v, robot.ee_frame_id), L, v, human, np.zeros((1, 2, 3)),
                          SafetySettings())
    assert pairs.region == ("back_shoulders",)
    assert pairs.e_max[0] == pytest.approx(210.0**2 / (2 * 35000.0))


def _pairs(W: np.ndarray, m_robot: float, region: str, vh=(0.0, 0.0, 0.0), u=(1.0, 0.0, 0.0)) -> Pairs:
    m_h, e_max = region_data(region, "quasi_static")
    one = np.ones(1)
    return Pairs(body=np.zeros(1, int), capsule=np.zeros(1, int), u=np.array([u], float), d=one * 0.3,
                 robot_point=np.zeros((1, 3)), human_point=np.zeros((1, 3)), human_velocity=np.array([vh], float),
                 W=np.atleast_2d(W), drift_u=np.zeros(1), m_robot=one * m_robot, m_human=one * m_h,
                 e_max=one * e_max, e_allowed=one * e_max, region=(region,), v_rel=np.zeros(1))


@pytest.mark.parametrize("angle_deg", [0.0, 30.0, 60.0])
def test_the_speed_cap_by_hand(angle_deg):
    # a 6-DoF robot whose Jacobian is the identity: the path tangent ξ = x is the task velocity per unit ṡ, the pair
    # faces u at `angle` from x. At rest, the predicted closing speed is cos(angle) ṡ⁺: the cap is v_allowed / cos.
    a = math.radians(angle_deg)
    W = np.array([math.cos(a), math.sin(a), 0.0, 0.0, 0.0, 0.0])
    pairs = _pairs(W, 4.0, "chest")
    settings = SafetySettings(margin=0.02)
    mu = 1.0 / (1.0 / 40.0 + 1.0 / 4.0)
    v_allowed = math.sqrt(2 * 0.392 / mu)
    cap = speed_cap(pairs, np.eye(6), np.zeros(6), np.array([1.0, 0, 0, 0, 0, 0]), settings, damping=0.0)
    assert cap == pytest.approx(0.98 * v_allowed / math.cos(a), rel=1e-12)


def test_the_cap_counts_the_humans_closing_speed_and_the_null_space_motion():
    W = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    # the human comes toward the robot at 0.1 m/s (u·v_h = −0.1): 0.1 m/s less for the robot
    pairs = _pairs(W, 4.0, "chest", vh=(-0.1, 0.0, 0.0))
    mu = 1.0 / (1.0 / 40.0 + 1.0 / 4.0)
    v_allowed = math.sqrt(2 * 0.392 / mu)
    tangent = np.array([1.0, 0, 0, 0, 0, 0])
    cap = speed_cap(pairs, np.eye(6), np.zeros(6), tangent, SafetySettings(margin=0.0), damping=0.0)
    assert cap == pytest.approx(v_allowed - 0.1, rel=1e-12)
    # a 7-DoF robot J = [I 0]: velocity of the 7th joint is null-space motion, its 0.05 m/s along u is kept
    J = np.hstack([np.eye(6), np.zeros((6, 1))])
    W7 = np.array([[1.0, 0, 0, 0, 0, 0, 0.5]])
    pairs7 = _pairs(W7, 4.0, "chest")
    v = np.array([0.3, 0, 0, 0, 0, 0, 0.1])  # the task part (0.3) is replaced by ṡ⁺ ξ, the null part stays
    cap7 = speed_cap(pairs7, J, v, tangent, SafetySettings(margin=0.0), damping=0.0)
    assert cap7 == pytest.approx(v_allowed - 0.05, rel=1e-12)


def test_qp_rows_pick_the_least_slack_and_divide_by_dt():
    W = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    pairs = _pairs(W[0], 4.0, "chest")
    pairs3 = Pairs(**{**pairs.__dict__, "W": W, "u": np.eye(3), "human_velocity": np.zeros((3, 3)),
                      "body": np.zeros(3, int), "capsule": np.arange(3), "d": np.ones(3), "drift_u": np.zeros(3),
                      "m_robot": np.full(3, 4.0), "m_human": np.full(3, 40.0), "e_max": np.full(3, 0.392),
                      "e_allowed": np.array([0.392, 0.392, 0.392]), "region": ("chest",) * 3,
                      "robot_point": np.zeros((3, 3)), "human_point": np.zeros((3, 3)), "v_rel": np.zeros(3)})
    v = np.array([0.1, 0.3, 0.2])
    rows = qp_rows(pairs3, v, 1e-3, SafetySettings(rows=2, qp_margin=0.0))
    v_allowed = math.sqrt(2 * 0.392 / (1 / (1 / 40 + 1 / 4)))
    np.testing.assert_allclose(rows.G_a, W[[1, 2]])
    np.testing.assert_allclose(rows.h, (v_allowed - v[[1, 2]]) / 1e-3)


def _hand_actuation(tau_max: float) -> Actuation:
    # a 3-DoF point robot of 4 kg along each axis: M = 4 I, no gravity; W = [1, 0, 0] has m_R = 4 kg (Khatib)
    return Actuation(4.0 * np.eye(3), np.zeros(3), np.full(3, tau_max))


@pytest.mark.parametrize("robot_closing, person, tau_max, case", [
    (-0.2, 0.6, 2.0, "ordinary"),  # the review's case: a person at 0.6 m/s, the robot already retreating at 0.2
    (0.2, 1.0, 4000.0, "ordinary"),  # a hard retreat, but within the robot's 1000 m/s²
    (0.2, 1.0, 2000.0, "strongest"),  # 760 m/s² needed, 500 m/s² possible: ask for 0.9 of it
    (0.2, 1.0, 2.0, "strongest"),  # a weak robot: 0.5 m/s² possible, 0.45 asked
    (0.2, 0.1, 2.0, "ordinary"),  # a slow person leaves 0.34 m/s to the robot: the ordinary row
])
def test_the_row_is_the_ordinary_one_whenever_the_robot_can_meet_it(robot_closing, person, tau_max, case):
    # by hand: a chest pair at m_R = 4 kg allows sqrt(2 · 0.392 / μ) = 0.4397 m/s (μ = 3.636 kg). The ordinary row
    # asks w a ≤ (v_allowed − person − robot_closing) / dt; the robot can reach w a = −τ_max / 4 kg at most
    # (M = 4 I: the whole torque along u). Where the ordinary row asks more than that, the row asks for 0.9 of it.
    dt = 1e-3
    v_allowed = math.sqrt(2 * 0.392 / (1 / (1 / 40 + 1 / 4)))
    ordinary = (v_allowed - person - robot_closing) / dt
    reach = -tau_max / 4.0
    expected = ordinary if case == "ordinary" else 0.9 * reach
    assert (ordinary >= reach) == (case == "ordinary")
    pairs = _pairs(np.array([1.0, 0, 0]), 4.0, "chest", vh=(-person, 0.0, 0.0))
    rows = qp_rows(pairs, np.array([robot_closing, 0.0, 0.0]), dt, SafetySettings(qp_margin=0.0),
                   _hand_actuation(tau_max))
    np.testing.assert_allclose(rows.h, [expected], rtol=1e-12)
    # without the robot's capability the row is the ordinary one
    plain = qp_rows(pairs, np.array([robot_closing, 0.0, 0.0]), dt, SafetySettings(qp_margin=0.0))
    np.testing.assert_allclose(plain.h, [ordinary], rtol=1e-12)


def _qp_box(qp, state) -> tuple[np.ndarray, np.ndarray]:
    """The QP's acceleration box (joint speed and range limits) at a state, from its own limit objects."""
    from mpc_mass.control.limits import BoxLimit

    lo, hi = np.full(state.v.size, -np.inf), np.full(state.v.size, np.inf)
    for limit in qp.limits:
        if isinstance(limit, BoxLimit) and limit.block == "a":
            a, b = limit.evaluate(state)
            lo, hi = np.maximum(lo, a), np.minimum(hi, b)
    return lo, hi


def _lp_min(w, state, tau_max, lo, hi) -> float:
    """min w a over |M a + h| ≤ τ_max and lo ≤ a ≤ hi, by cvxpy + Clarabel (not the layer's solver)."""
    import cvxpy as cp

    a = cp.Variable(w.size)
    tau = state.M @ a + state.h
    problem = cp.Problem(cp.Minimize(w @ a), [tau <= tau_max, tau >= -tau_max, a >= lo, a <= hi])
    problem.solve(solver="CLARABEL")
    return float(problem.value)


def test_the_strongest_retreat_is_the_linear_programs_optimum():
    from scipy.optimize import linprog

    from mpc_mass.control import QPSettings, TorqueQP

    robot = get_scenario("pick-place").load_robot()
    qp = TorqueQP(robot, QPSettings(energy_rows=4))
    rng = np.random.default_rng(0)
    base = np.radians([-15.0, -69.0, -97.0, 98.0, 68.0, -94.0, 65.0])
    for trial in range(8):
        q = robot.q_from_angles(base + rng.normal(scale=0.3, size=robot.nv))
        v = rng.normal(scale=0.5, size=robot.nv) if trial < 4 else 0.999 * np.sign(rng.normal(size=7)) * robot.v_max
        state = qp.state(q, v)
        lo, hi = _qp_box(qp, state)
        u = rng.normal(size=3)
        w = (u / np.linalg.norm(u)) @ state.J[:3]
        actuation = Actuation(state.M, state.h, robot.tau_max, lo, hi)
        cheap, exact = actuation.strongest_retreat(w[None])[0], actuation.strongest_retreat(w[None], exact=True)[0]
        # the torque box alone, by scipy's HiGHS: the closed form is its optimum
        tau_only = linprog(w, A_ub=np.vstack([state.M, -state.M]),
                           b_ub=np.concatenate([robot.tau_max - state.h, robot.tau_max + state.h]),
                           bounds=[(None, None)] * robot.nv, method="highs").fun
        reference = _lp_min(w, state, robot.tau_max, lo, hi)
        assert cheap >= reference - 1e-6 * abs(reference)  # never more than the robot can do
        assert exact == pytest.approx(reference, rel=1e-5)
        if trial < 4:  # joints far from their speed limits: the acceleration box does not cut, the closed form is exact
            assert cheap == pytest.approx(tau_only, rel=1e-9) and cheap == pytest.approx(reference, rel=1e-5)
        else:  # a joint at 0.999 of its speed limit cuts the segment: the linear program is needed
            assert cheap > 0.5 * reference


def _tool_case(person: float, robot_closing: float):
    """The pick-place robot at its start, its tool point moving at `robot_closing` m/s along u = +x (no rotation),
    a chest capsule 0.3 m away along u walking into it at `person` m/s."""
    from mpc_mass.control import QPSettings, TorqueQP

    robot = get_scenario("pick-place").load_robot()
    model, fid = robot.model, robot.ee_frame_id
    q = robot.q_from_angles(np.radians([-15.0, -69.0, -97.0, 98.0, 68.0, -94.0, 65.0]))
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    u = np.array([1.0, 0.0, 0.0])
    v = np.linalg.pinv(J) @ np.concatenate([robot_closing * u, np.zeros(3)])
    pin.framesForwardKinematics(model, data, q)
    centre = data.oMf[fid].translation + 0.3 * u
    return robot, TorqueQP(robot, QPSettings(energy_rows=4)), q, v, u, centre, -person * u


def _chest(centre: np.ndarray) -> CapsuleSet:
    return _one_capsule(centre - [0, 0, 0.4], centre + [0, 0, 0.4], 0.12, "chest")


def _layer_rows(robot, qp, q, v, human, vh, exact_box=True):
    """One tick of the layer (pairs and rows) at (q, v); returns the state, the pairs, the rows."""
    state = qp.state(q, v)
    pin.updateFramePlacements(robot.model, qp._data)
    bodies = robot_bodies(robot.model, qp._data, v, robot.ee_frame_id)
    pairs = contact_pairs(bodies, np.linalg.cholesky(state.M), v, human, np.tile(vh, (1, 2, 1)), SafetySettings())
    lo, hi = _qp_box(qp, state)
    return state, pairs, qp_rows(pairs, v, 1e-3, SafetySettings(), Actuation(state.M, state.h, robot.tau_max, lo, hi))


def _ratio_by_pinocchio(robot, q, v, centre) -> tuple[float, float]:
    """E / E_allowed of the tool point against the vertical chest segment through `centre` (no braking credit:
    one pair), and the tool point's speed along u, from Pinocchio's M and frame Jacobian alone."""
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    pin.framesForwardKinematics(model, data, q)
    x = data.oMf[fid].translation
    closest = np.array([centre[0], centre[1], np.clip(x[2], centre[2] - 0.4, centre[2] + 0.4)])
    u = (closest - x) / np.linalg.norm(closest - x)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    m_r = 1.0 / (u @ J @ np.linalg.solve(M, J.T @ u))
    mu = 1.0 / (1.0 / 40.0 + 1.0 / m_r)
    return 0.5 * mu * max(float(u @ J @ v) + PERSON_CLOSING, 0.0) ** 2 / 0.392, float(u @ J @ v)


PERSON_CLOSING = 0.6  # m/s, the review's case


def test_a_retreating_robot_keeps_retreating_when_a_person_walks_into_it():
    # the review's case: a person walks into the tool point at 0.6 m/s while the robot retreats at 0.2 m/s
    # (E / E_allowed = 0.68 at m_R = 3.65 kg); the pose task pulls the tool 0.3 m toward the person. The layer's
    # rows go into the QP, the torque into Pinocchio's ABA, 30 ticks; E / E_allowed is recomputed from Pinocchio's
    # M and Jacobian after each tick. The old row (brake the robot's own closing speed to 0 at 1 m/s²) let the
    # QP stop the retreat within a few ticks: E / E_allowed rose to 1.54.
    robot, qp, q, v, u, centre, vh = _tool_case(PERSON_CLOSING, -0.2)
    model, data, dt = robot.model, robot.model.createData(), 1e-3
    ratios = [_ratio_by_pinocchio(robot, q, v, centre)[0]]
    assert ratios[0] == pytest.approx(0.68, abs=0.01)
    for k in range(30):
        c = centre + vh * k * dt
        state, pairs, rows = _layer_rows(robot, qp, q, v, _chest(c), vh)
        if k == 0:  # the ordinary row, by hand: (0.99 v_allowed − 0.6 − (−0.2 + dt u·J̇v)) / dt
            drift = pin.getFrameClassicalAcceleration(model, qp._data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
            mu = 1.0 / (1.0 / 40.0 + 1.0 / pairs.m_robot[0])
            ordinary = (0.99 * math.sqrt(2 * 0.392 / mu) - PERSON_CLOSING + 0.2 - dt * u @ drift.linear) / dt
            np.testing.assert_allclose(rows.h, [ordinary], rtol=1e-9)
        target = pin.SE3(state.placement.rotation, state.placement.translation + 0.3 * u)
        result = qp.solve(state, TaskReference(target, q, np.zeros(robot.nv)), energy=rows)
        assert result.status == "optimal"
        v = v + dt * pin.aba(model, data, q, v, np.clip(result.tau, -robot.tau_max, robot.tau_max))
        q = pin.integrate(model, q, v * dt)
        ratios.append(_ratio_by_pinocchio(robot, q, v, centre + vh * (k + 1) * dt)[0])
    assert max(ratios) <= 1.0  # the rows aim at 0.99 of the allowed speed: E / E_allowed ≤ 0.98
    assert max(ratios) > 0.95  # and they bind: the pose task pulls toward the person


def test_where_no_torque_meets_the_row_the_robot_retreats_as_hard_as_it_can():
    # a person at 1.5 m/s into a tool point closing at 0.2 m/s: the ordinary row would ask the closing speed to
    # fall by 1.2 m/s in one tick (1200 m/s²). The row asks for 0.9 of the strongest retreat instead (the linear
    # program's optimum, by cvxpy), the QP gives it, and the tool's closing speed after Pinocchio's ABA is down by
    # that much; the old row asked only 1 m/s² (braking_decel_m_s2).
    robot, qp, q, v, u, centre, vh = _tool_case(1.5, 0.2)
    model, dt = robot.model, 1e-3
    state, pairs, rows = _layer_rows(robot, qp, q, v, _chest(centre), vh)
    lo, hi = _qp_box(qp, state)
    strongest = _lp_min(pairs.W[0], state, robot.tau_max, lo, hi)
    assert strongest < -50.0 and (0.99 * pairs.allowed_speed[0] - 1.5 - 0.2) / dt < strongest
    np.testing.assert_allclose(rows.h, [0.9 * strongest], rtol=1e-5)
    target = pin.SE3(state.placement.rotation, state.placement.translation + 0.3 * u)
    result = qp.solve(state, TaskReference(target, q, np.zeros(robot.nv)), energy=rows)
    assert result.status == "optimal"
    drift = pin.getFrameClassicalAcceleration(model, qp._data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED).linear
    free = 0.2 + dt * u @ drift  # the closing speed one tick ahead with a = 0
    v_next = v + dt * pin.aba(model, model.createData(), q, v, np.clip(result.tau, -robot.tau_max, robot.tau_max))
    closing_next = _ratio_by_pinocchio(robot, pin.integrate(model, q, v_next * dt), v_next, centre)[1]
    assert closing_next <= free + 0.9 * strongest * dt + 1e-4  # down by 0.9 of the strongest retreat (first order)
    assert closing_next < free - 0.04  # the old row: free − 0.001


def test_a_wrong_safety_key_is_named(tmp_path):
    text = get_scenario("pick-place").source
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "scenarios" / "pick-place.toml"
    path = tmp_path / "bad.toml"
    path.write_text(src.read_text().replace('contact = "quasi_static"', 'contakt = "quasi_static"'))
    assert text
    with pytest.raises(ScenarioError, match=r"bad.toml: unknown key\(s\) safety.contakt \(\[safety\]\); valid keys:"
                                            r" \['speed_scaling', 'qp_rows', 'contact'"):
        get_scenario(path)
    path.write_text(src.read_text().replace('contact = "quasi_static"', 'contact = "soft"'))
    with pytest.raises(ScenarioError, match=r"bad.toml: safety.contact: 'soft' is not one of"):
        get_scenario(path)


def test_compare_skips_or_refuses_formulations_that_do_not_apply():
    from mpc_mass.compare import applying_formulations
    from mpc_mass.formulations import load_formulation

    fixed, mpc = load_formulation("fixed"), load_formulation("mpc")
    assert fixed.tasks == ("hold", "path") and mpc.tasks == ("hold",)
    lines = []
    assert applying_formulations([fixed, mpc], "path", named=False, echo=lines.append) == [fixed]
    assert lines == ["skipping mpc: it applies to ['hold'] tasks, the scenario's is 'path'"]
    with pytest.raises(ValueError, match=r"formulation\(s\) mpc \(.*mpc.toml: tasks = \['hold'\]\) do not apply to a"
                                         r" 'path' task"):
        applying_formulations([fixed, mpc], "path", named=True)


def test_a_bad_tasks_key_in_a_formulation_is_named(tmp_path):
    from mpc_mass.formulations import load_formulation

    path = tmp_path / "f.toml"
    path.write_text('generator = "fixed"\ntasks = ["walk"]\n')
    with pytest.raises(ValueError, match=r"f.toml: tasks: \['walk'\] must be a non-empty list of \['hold', 'path'\]"):
        load_formulation(path)
