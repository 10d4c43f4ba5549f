"""The baselines of the moving-task claims (issue 28): `fixed_best` (the best constant posture, chosen offline with
the bound's information) and `iso_constant` (ISO/TS 15066 Annex A's constant robot mass M/2 + m_L).

Each against an independent reference: the scan's minimum against a brute-force bound written here (own IK
continuation, Pinocchio's CRBA and Jacobian, the trapezoid passes) on a short two-waypoint path; the scan's
postures against Pinocchio's forward kinematics and the joint limits; M/2 + m_L against Pinocchio's inertias by
hand and the allowed speed against sqrt(2 E_max / μ); the episode's start against the stored posture; the
violation counts against the reflected mass (the law's constant mass would count none).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.bounds.posture_scan import scan_fixed_best, self_motion, spread, with_baselines
from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.scenarios import (
    Baselines,
    ScenarioError,
    get_scenario,
    load_scenario,
    scenario_path,
)
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import load_formulation
from mpc_mass.model.kinematics import solve_ik
from mpc_mass.model.robots import load_robot
from mpc_mass.safety.iso15066 import body_region, max_transferred_energy

SETTINGS = SimSettings(progress=False)


@pytest.fixture(scope="module")
def short_path(short_leg):
    """pick-place cut to one 0.15 m leg toward the person (one cycle back and forth)."""
    return short_leg("pick-place")


def _brute_force_bound(scenario, q_start, samples: int = 41) -> float:
    """The time-optimal bound from q_start, written independently: IK continuation, m_R = 1/(u J M⁻¹ Jᵀ u) by
    Pinocchio, v = sqrt(2 E_max (1/m_H + 1/m_R)) / (t·u) capped at the peak, forward/backward passes."""
    from mpc_mass.human import HumanBody, body_at, make_motion

    robot = scenario.load_robot()
    model, data = robot.model, robot.model.createData()
    fid = robot.ee_frame_id
    human = body_at(HumanBody.adult(height=scenario.human.height_m),
                    make_motion(scenario.human.motion, **scenario.human.params), 0.0)
    k = human.regions.index("chest")
    c0, c1 = human.p0[k], human.p1[k]
    m_h, e_max = body_region("chest").effective_mass_kg, max_transferred_energy("chest", "transient")
    task = scenario.task
    a, b = (np.array(w.position_m) for w in task.waypoints)
    rot = task.waypoints[0].placement().rotation
    q, total = np.array(q_start, dtype=float), 0.0
    for p0, p1 in ((a, b), (b, a)):
        length = np.linalg.norm(p1 - p0)
        tangent = (p1 - p0) / length
        v = np.full(samples, task.peak_speed_m_s)
        for i, f in enumerate(np.linspace(0.0, 1.0, samples)):
            q = solve_ik(robot, pin.SE3(rot, p0 + f * (p1 - p0)), q, tol=1e-10, max_iter=200)
            theta = robot.angles(q)
            if np.any(theta < robot.q_min) or np.any(theta > robot.q_max):
                return math.inf
            pin.framesForwardKinematics(model, data, q)
            p = data.oMf[fid].translation
            axis = c1 - c0
            closest = c0 + np.clip((p - c0) @ axis / (axis @ axis), 0.0, 1.0) * axis
            u = (closest - p) / np.linalg.norm(closest - p)
            M = pin.crba(model, data, q)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            m_r = 1.0 / (u @ J @ np.linalg.solve(M, J.T) @ u)
            if tangent @ u > 1e-9:
                v[i] = min(v[i], math.sqrt(2.0 * e_max * (1.0 / m_h + 1.0 / m_r)) / (tangent @ u))
        ds, acc = length / (samples - 1), task.accel_limit_m_s2
        v[0] = v[-1] = 0.0
        for i in range(1, samples):
            v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * acc * ds))
        for i in range(samples - 2, -1, -1):
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * acc * ds))
        total += float(np.sum(2.0 * ds / (v[1:] + v[:-1])))
    return task.cycles * total


@pytest.fixture(scope="module")
def scan(short_path):
    return scan_fixed_best(short_path, postures=9, samples=21)


def test_fixed_best_is_the_brute_force_minimum_of_the_scanned_postures(short_path, scan):
    robot = short_path.load_robot()
    brute = [_brute_force_bound(short_path, robot.q_from_angles(np.radians(r.q_deg)), samples=21) for r in scan.rows]
    finite = np.isfinite(brute)
    assert finite.sum() >= 3, "too few postures keep the short path within reach"
    np.testing.assert_allclose(np.array([r.bound_s for r in scan.rows])[finite], np.array(brute)[finite], rtol=1e-6)
    assert all(not math.isfinite(r.bound_s) for r, ok in zip(scan.rows, finite) if not ok)
    assert scan.best_row.bound_s == pytest.approx(min(brute), rel=1e-9)
    assert scan.best_row.bound_s <= scan.start_row.bound_s
    spread_times = np.ptp(np.array(brute)[finite])
    assert spread_times > 1e-3, "the limit should bind on this leg (otherwise every posture ties)"


def test_scanned_postures_hold_the_first_waypoint_pose_within_joint_limits(short_path, scan):
    robot = short_path.load_robot()
    target = short_path.task.waypoints[0].placement()
    model, data = robot.model, robot.model.createData()
    curve, closed = self_motion(robot, target, short_path.task_and_start(robot)[1])
    thetas = [np.radians(r.q_deg) for r in scan.rows] + [robot.angles(q) for q in curve]
    for theta in thetas:
        pin.framesForwardKinematics(model, data, robot.q_from_angles(theta))
        placement = data.oMf[robot.ee_frame_id]
        # q_deg is stored rounded to float64 deg: 1e-8 m / rad
        assert np.linalg.norm(placement.translation - target.translation) < 1e-8
        assert np.linalg.norm(pin.log3(placement.rotation.T @ target.rotation)) < 1e-8
        assert np.all(theta >= robot.q_min) and np.all(theta <= robot.q_max)
    # the curve is one self-motion branch: its points differ (it moves) and its neighbours are close
    steps = np.linalg.norm(np.diff([robot.angles(q) for q in curve], axis=0), axis=1)
    assert len(curve) > 20 and np.all(steps < 0.1) and np.ptp([robot.angles(q) for q in curve], axis=0).max() > 0.5
    idx = spread(curve, robot, 9, closed)
    assert len(idx) >= 8 and np.all(np.diff(idx) > 0)


def test_the_shipped_pick_place_files_hold_their_scans_answer():
    """The stored posture is the scan's best (as `mpc-mass fixed-best pick-place --write` writes it)."""
    scenario = get_scenario("pick-place")
    robot = scenario.load_robot()
    target, q = scenario.task_and_start(robot, "fixed_best")
    assert np.allclose(np.degrees(robot.angles(q)), scenario.baselines.fixed_best_q_deg, atol=1e-5)
    target0, q_start = scenario.task_and_start(robot)
    assert target.isApprox(target0) and not np.allclose(q, q_start, atol=1e-3)


def test_a_fixed_best_run_without_the_stored_posture_names_file_key_and_fix(short_path, tmp_path):
    with pytest.raises(ScenarioError, match=r"needs \[baselines\] fixed_best_q_deg.*mpc-mass fixed-best .* --write"):
        Episode(short_path, load_formulation("fixed_best"), SETTINGS)
    text = scenario_path("pick-place").read_text(encoding="utf-8")
    bad = tmp_path / "s.toml"
    bad.write_text(text.replace("fixed_best_q_deg = [", "fixed_best_q_deg = [10.0, "), encoding="utf-8")
    with pytest.raises(ScenarioError, match="has 8 angles"):
        load_scenario(bad).task_and_start(load_scenario(bad).load_robot(), "fixed_best")
    bad.write_text(text.replace("[baselines]", "[baselines]\nfixed_worst = 1"), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"baselines.fixed_worst.*valid keys: \['fixed_best_q_deg'\]"):
        load_scenario(bad)


def test_with_baselines_replaces_the_table_and_keeps_the_rest(scan):
    text = '# a comment\nrobot = "x"\n\n[baselines]\nfixed_best_q_deg = [1.0]\n\n[human]\nmotion = "circle"\n'
    out = with_baselines(text, scan)
    assert out.count("[baselines]") == 1 and "# a comment" in out and '[human]\nmotion = "circle"' in out
    assert "fixed_best_q_deg = [1.0]" not in out
    import tomllib

    stored = tomllib.loads(out)["baselines"]["fixed_best_q_deg"]
    assert np.allclose(stored, scan.best_row.q_deg, atol=1e-6)


def test_formulation_start_and_safety_are_checked(tmp_path):
    f = tmp_path / "f.toml"
    f.write_text('generator = "fixed_best"\nstart = "scenario"\n')
    with pytest.raises(ValueError, match=r"start must be 'fixed_best'"):
        load_formulation(f)
    f.write_text('generator = "fixed"\nstart = "best"\n')
    with pytest.raises(ValueError, match=r"start: 'best' is not one of \['scenario', 'fixed_best'\]"):
        load_formulation(f)
    f.write_text('generator = "fixed"\n[safety]\nrobot_mas = "iso_constant"\n')
    with pytest.raises(ValueError, match=r"f.toml: \[safety\]: unknown keys \['robot_mas'\].*robot_mass"):
        load_formulation(f)
    f.write_text('generator = "fixed"\n[safety]\nrobot_mass = "iso"\n')
    with pytest.raises(ValueError, match=r"robot_mass: 'iso' is not one of \['reflected', 'iso_constant'\]"):
        load_formulation(f)
    assert load_formulation("fixed_best").start == "fixed_best"
    assert load_formulation("iso_constant").safety_overrides == {"robot_mass": "iso_constant"}


def test_iso_constant_mass_and_allowed_speed_by_hand():
    scenario = get_scenario("pick-place")
    bare = load_robot(scenario.robot)  # no payload: the robot's own links
    M = sum(bare.model.inertias[j].mass for j in range(1, bare.model.njoints))  # every body a joint carries
    m_l = scenario.payload.mass_kg
    episode = Episode(scenario.with_overrides(duration_s=0.01), load_formulation("iso_constant"), SETTINGS)
    assert episode.iso_mass_kg == pytest.approx(M / 2 + m_l, rel=1e-12)
    assert 10.0 < M < 16.0  # the LWR 4+'s links (ISIR inertias): about 12.4 kg
    # one tick of the layer at the start: every perceived pair has that mass and its region's v_c by hand
    robot = episode.robot
    data = robot.model.createData()
    q, v = episode.q0, np.zeros(robot.nv)
    sensed = episode.sense(0.0, q, v, data)
    from mpc_mass.episode.path import PathState

    safe = episode.safe(sensed, PathState())
    pairs, truth = safe.pairs, safe.true_pairs
    assert np.all(pairs.m_robot == episode.iso_mass_kg)
    for i in range(len(pairs.d)):
        region = body_region(pairs.region[i])
        kind = "quasi_static" if pairs.clamping[i] else "transient"
        mu = episode.iso_mass_kg if pairs.clamping[i] else 1.0 / (1.0 / region.effective_mass_kg
                                                                  + 1.0 / episode.iso_mass_kg)
        assert pairs.v_contact[i] == pytest.approx(math.sqrt(2.0 * max_transferred_energy(pairs.region[i], kind)
                                                             / mu), rel=1e-12)
    # the true pairs keep the Khatib reflected mass: the tool point's by hand (Pinocchio CRBA and Jacobian)
    model = robot.model
    pin.framesForwardKinematics(model, data, q)
    M_q = pin.crba(model, data, q)
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    tool = np.flatnonzero(truth.body == 0)
    assert len(tool) > 0
    for i in tool:
        u = truth.u[i]
        assert truth.m_robot[i] == pytest.approx(1.0 / (u @ J @ np.linalg.solve(M_q, J.T) @ u), rel=1e-9)
    assert not np.allclose(truth.m_robot, episode.iso_mass_kg)


def test_a_fixed_best_episode_starts_at_and_holds_its_posture(paper_circle):
    """On a hold task given a stored posture (another point of the pose's self-motion than the start), the episode
    starts there and stays there (the stored posture is the reference; nothing moves the task)."""
    robot = paper_circle.load_robot()
    target, q_start = paper_circle.task_and_start(robot)
    curve, _ = self_motion(robot, target, q_start)
    q_best = curve[len(curve) // 3]
    assert np.linalg.norm(robot.angles(q_best) - robot.angles(q_start)) > 0.2
    scenario = dataclasses.replace(paper_circle, duration_s=0.3,
                                   baselines=Baselines(tuple(np.degrees(robot.angles(q_best)).tolist())))
    episode = Episode(scenario, load_formulation("fixed_best"), SETTINGS)
    log = episode.run()
    theta0 = robot.angles(q_best)
    np.testing.assert_allclose(log["q"][0], theta0, atol=1e-9)
    assert np.max(np.abs(log["q"] - theta0)) < math.radians(0.5)
    assert np.max(log["pos_err_mm"]) < 0.5


def test_a_fixed_best_path_episode_starts_at_the_stored_posture():
    scenario = get_scenario("pick-place").with_overrides(duration_s=0.05)
    log = Episode(scenario, load_formulation("fixed_best"), SETTINGS).run()
    np.testing.assert_allclose(np.degrees(log["q"][0]), scenario.baselines.fixed_best_q_deg, atol=1e-5)


def test_iso_constant_violations_are_counted_with_the_reflected_mass(tmp_path):
    """With the law's mass made tiny (M/2 + m_L → 1 g: the cap lets the path run at its nominal speed) and every
    pair counted as in contact (contact_tolerance_m = 10 m), the true (reflected-mass) pairs' energies exceed the
    chest's limit and are counted, while the law's own pairs never do."""
    f = tmp_path / "iso_tiny.toml"
    f.write_text('generator = "fixed_best"\ntasks = ["path"]\n[safety]\nrobot_mass = "iso_constant"\n'
                 'contact_tolerance_m = 10.0\n')
    scenario = get_scenario("pick-place").with_overrides(duration_s=0.6)
    episode = Episode(scenario, load_formulation(f), SETTINGS)
    episode.iso_mass_kg = 1e-3
    log = episode.run()
    row = summarize(log, episode.robot, formulation="iso_tiny", scenario=scenario.name, definition="khatib", seed=0)
    assert row["contact_violations"] > 0
    assert np.all(log["binding_m_R"] == 1e-3)
    assert np.all(log["binding_E"] <= log["binding_E_max"])  # at 1 g the law's energies stay far below the limit
    assert np.all(log["closest_m_R"] > 1.0)  # the reflected mass: kilograms


def test_compare_skips_fixed_best_on_a_scenario_without_the_stored_posture(short_path):
    from mpc_mass.compare import startable_formulations

    formulations = [load_formulation(n) for n in ("fixed", "fixed_best", "iso_constant")]
    lines: list[str] = []
    kept = startable_formulations(formulations, short_path, short_path.load_robot(), echo=lines.append)
    assert [f.name for f in kept] == ["fixed"]
    assert len(lines) == 2 and all("mpc-mass fixed-best" in line for line in lines)
    full = get_scenario("pick-place")
    assert len(startable_formulations(formulations, full, full.load_robot(), echo=lines.append)) == 3


def test_the_fixed_best_command_writes_a_posture_episodes_can_start_from(tmp_path, capsys):
    from mpc_mass.cli import main

    text = scenario_path("pick-place").read_text(encoding="utf-8")
    path = tmp_path / "mine.toml"
    path.write_text(text[: text.index("[baselines]")], encoding="utf-8")
    assert load_scenario(path).baselines.fixed_best_q_deg is None
    assert main(["fixed-best", str(path), "--write", "--postures", "5", "--samples", "11"]) == 0
    out = capsys.readouterr().out
    assert "best (*)" in out and "wrote [baselines] fixed_best_q_deg" in out
    scenario = load_scenario(path)
    robot = scenario.load_robot()
    target, q = scenario.task_and_start(robot, "fixed_best")
    assert np.allclose(np.degrees(robot.angles(q)), scenario.baselines.fixed_best_q_deg, atol=1e-5)


def test_a_pfl_scenarios_scan_ranks_postures_by_the_whole_arm_bound():
    """On `side-pass-pfl` (power and force limiting alone) the face binds through the arm's links, which the chest's
    bound does not see (every posture ties there); `auto` scans with the whole-arm bound: each row's time is the
    whole-arm bound from that row's stored angles, the best is their minimum and beats the start posture, which the
    chest scan keeps."""
    from mpc_mass.bounds.arm_bound import ArmContact, arm_bound_legs, arm_bound_times

    scenario = get_scenario("side-pass-pfl")
    arm = scan_fixed_best(scenario, postures=7, samples=21)
    chest = scan_fixed_best(scenario, postures=7, samples=21, bound="chest")
    assert arm.bound == "arm" and chest.bound == "chest"
    contact = ArmContact.of(scenario)
    robot, task = contact.robot, scenario.task

    def whole_arm(q_deg) -> float:
        try:
            legs = arm_bound_legs(scenario, robot.q_from_angles(np.radians(q_deg)), 21, None, contact)
        except ValueError:
            return math.inf
        return arm_bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)["branch_s"]

    times = np.array([whole_arm(r.q_deg) for r in arm.rows])
    finite = np.isfinite(times)
    assert finite.sum() >= 4
    np.testing.assert_allclose(np.array([r.bound_s for r in arm.rows])[finite], times[finite], rtol=1e-6)
    assert arm.best_row.bound_s == pytest.approx(times[finite].min(), rel=1e-9)
    assert arm.best_row.bound_s < arm.start_row.bound_s - 0.1  # the face's limit depends on the posture
    assert chest.best_row.start  # the chest never binds: every posture ties and the start is kept
    assert whole_arm(chest.best_row.q_deg) > arm.best_row.bound_s + 0.1
    text = scenario_path("side-pass-pfl").read_text(encoding="utf-8")
    assert "bound: the whole arm under power and force limiting" in with_baselines(text, arm)
