"""The ISO/TS 15066 safety layer against hand calculations and Pinocchio: μ, E_max, v_rel, the path-speed cap."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.scenarios import ScenarioError, get_scenario
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.robots import load_robot
from mpc_mass.safety.layer import Pairs, SafetySettings, contact_pairs, qp_rows, region_data, robot_bodies, speed_cap


def test_region_limits_by_hand():
    # chest, quasi-static: F = 140 N, K = 25 N/mm: E = F² / 2K = 140² / (2 · 25 000) = 0.392 J; m_H = 40 kg
    assert region_data("chest", "quasi_static") == pytest.approx((40.0, 0.392))
    # transient doubles the force: 280² / 50 000 = 1.568 J; hands: (2·140)² / (2·75 000) = 0.52267 J, m_H 0.6 kg
    assert region_data("chest", "transient") == pytest.approx((40.0, 1.568))
    assert region_data("hands_fingers", "transient") == pytest.approx((0.6, 280.0**2 / 150000.0))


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


@pytest.mark.parametrize("robot_closing", [0.2, 0.0005, -0.1])
def test_where_the_human_alone_exceeds_the_limit_the_row_asks_for_braking_not_retreat(robot_closing):
    # a chest pair whose person walks into the arm at 1 m/s (u·v_h = −1): the allowed closing speed (0.44 m/s at
    # m_R = 4 kg) is used up by the person alone. The row asks the robot point's closing speed w v⁺ to drop by at
    # most dt·a_b (a_b = 2 m/s²) per tick, down to 0: w a ≤ (max(c − dt a_b, 0) − c) / dt, c its speed now.
    dt, a_b = 1e-3, 2.0
    v_allowed = math.sqrt(2 * 0.392 / (1 / (1 / 40 + 1 / 4)))
    assert v_allowed < 1.0
    pairs = _pairs(np.array([1.0, 0, 0]), 4.0, "chest", vh=(-1.0, 0.0, 0.0))
    rows = qp_rows(pairs, np.array([robot_closing, 0.0, 0.0]), dt, SafetySettings(qp_margin=0.0,
                                                                                    braking_decel_m_s2=a_b))
    expected = {0.2: -a_b, 0.0005: -0.0005 / dt, -0.1: 0.1 / dt}[robot_closing]
    np.testing.assert_allclose(rows.h, [expected], rtol=1e-12)
    # a slower person (0.1 m/s) leaves 0.34 m/s to the robot: the ordinary row, whatever the robot does now
    slow = qp_rows(_pairs(np.array([1.0, 0, 0]), 4.0, "chest", vh=(-0.1, 0.0, 0.0)),
                   np.array([robot_closing, 0.0, 0.0]), dt, SafetySettings(qp_margin=0.0, braking_decel_m_s2=a_b))
    np.testing.assert_allclose(slow.h, [(v_allowed - 0.1 - robot_closing) / dt], rtol=1e-12)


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
