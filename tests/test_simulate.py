"""The closed loop on paper-circle with `fixed`: pose held, limits kept, reproducible; recorded clouds drive it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.scenarios import HumanSpec, get_scenario
from mpc_mass.episode.simulate import SimSettings, energy_limit, run_episode
from mpc_mass.formulations import formulations_dir, load_formulation
from mpc_mass.human import save_recording
from mpc_mass.model.kinematics import frame_pose, pose_error
from mpc_mass.safety import iso15066

FIXED = formulations_dir() / "fixed.toml"


@pytest.fixture(scope="module")
def fixed_runs():
    scenario = get_scenario("paper-circle").with_overrides(duration_s=2.5)
    formulation = load_formulation(FIXED)
    settings = SimSettings(progress=False)
    return scenario, run_episode(scenario, formulation, settings), run_episode(scenario, formulation, settings)


@pytest.mark.slow
def test_fixed_holds_the_pose_within_limits(fixed_runs):
    scenario, log, _ = fixed_runs
    robot = load_robot("lwr4plus")
    target, _ = scenario.task_and_start(robot)
    # re-check the pose independently from the logged joint angles with Pinocchio
    for k in range(0, log.n, 250):
        dp, dR = pose_error(frame_pose(robot, robot.q_from_angles(log["q"][k])), target)
        assert dp < 1e-3 and dR < 0.01
    assert np.max(log["pos_err_mm"]) < 1.0 and np.max(log["ori_err_deg"]) < math.degrees(0.01)
    # the QP's request, not the clipped torque the plant receives, stays within ±τ_max; the applied one is its clip
    assert np.all(np.abs(log["tau_requested"]) <= robot.tau_max * (1 + 1e-9))
    np.testing.assert_array_equal(log["tau"], np.clip(log["tau_requested"], -robot.tau_max, robot.tau_max))
    assert np.all(log["q"] >= robot.q_min) and np.all(log["q"] <= robot.q_max)
    row = summarize(log, robot, formulation="fixed", scenario=scenario.name, definition="khatib", seed=0)
    assert row["joint_limit_violations"] == 0 and row["torque_limit_violations"] == 0 and row["qp_failures"] == 0
    assert row["duration_s"] == pytest.approx(2.5)


@pytest.mark.slow
def test_same_seed_gives_identical_logs(fixed_runs):
    _, a, b = fixed_runs
    for key in a.columns:
        if key in ("gen_ms", "qp_ms"):  # wall-clock timings are the only non-deterministic columns
            continue
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_logged_reflected_mass_and_energy_are_the_numeric_reference(fixed_runs):
    """m_u and the energy toward the human, recomputed from the logged state with the Pinocchio reference."""
    from mpc_mass.model.reflected_mass import reflected_mass

    _, log, _ = fixed_runs
    robot = load_robot("lwr4plus")
    data = robot.model.createData()
    for k in range(0, log.n, 500):
        q, v, u = robot.q_from_angles(log["q"][k]), log["v"][k], log["u"][k]
        assert log["m_u"][k] == pytest.approx(reflected_mass(robot, q, u), rel=1e-10)
        assert log["m_u_projected"][k] == pytest.approx(reflected_mass(robot, q, u, definition="projected"), rel=1e-10)
        J = pin.computeFrameJacobian(robot.model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        assert log["e_toward_human"][k] == pytest.approx(
            0.5 * log["m_u"][k] * float(u @ J @ v) ** 2, rel=1e-9, abs=1e-15
        )
        assert log["e_max"][k] == pytest.approx(iso15066.max_transferred_energy(log["region"][k]))
        # θ is the angle between u and the world y axis
        assert log["theta_deg"][k] == pytest.approx(math.degrees(math.acos(u[1])), abs=1e-9)


def test_recorded_point_cloud_drives_the_loop(tmp_path):
    """A recorded cloud: one point 0.5 m in front of the flange; perception must report it."""
    robot = load_robot("lwr4plus")
    scenario = get_scenario("paper-circle")
    target, _ = scenario.task_and_start(robot)
    p = target.translation + np.array([0.0, 0.5, 0.0])
    t = np.array([0.0, 0.1, 0.2])
    path = save_recording(tmp_path / "cloud.npz", t, points=[np.array([p, p + [0.0, 0.3, 0.0]])] * 3)
    scenario = dataclasses.replace(scenario, duration_s=0.05, human=HumanSpec("recorded", {"path": str(path)}))
    log = run_episode(scenario, load_formulation(FIXED), SimSettings(progress=False))
    np.testing.assert_allclose(log["u"][0], [0.0, 1.0, 0.0], atol=1e-9)
    assert log["d"][0] == pytest.approx(0.5, abs=1e-9)
    assert log["theta_deg"][0] == pytest.approx(0.0, abs=1e-6)
    assert log["region"][0] == "unknown"
    assert log["e_max"][0] == pytest.approx(min(iso15066.max_transferred_energy(r) for r in iso15066.body_regions()))
    assert energy_limit("unknown") == log["e_max"][0]


def test_whole_arm_perception_finds_the_closest_link():
    """With the human next to the elbow, whole-arm perception names a link and its point is on the robot."""
    scenario = dataclasses.replace(get_scenario("paper-circle"), duration_s=0.02, perception="arm")
    log = run_episode(scenario, load_formulation(FIXED), SimSettings(progress=False))
    assert log["robot_link"][0] in load_robot("lwr4plus").model.names
    ee_only = run_episode(
        dataclasses.replace(scenario, perception="ee"), load_formulation(FIXED), SimSettings(progress=False)
    )
    assert log["d"][0] <= ee_only["d"][0] + 1e-12  # the whole arm is never farther than its flange


@pytest.mark.slow
def test_sensor_noise_is_seeded():
    """With sensor noise on: the same seed twice gives identical logs, another seed other human points."""
    base = get_scenario("paper-circle")
    noisy = dataclasses.replace(base, human=dataclasses.replace(base.human, noise_std_m=0.01), duration_s=0.3)
    formulation, settings = load_formulation(FIXED), SimSettings(progress=False)
    a, b = run_episode(noisy, formulation, settings), run_episode(noisy, formulation, settings)
    other = run_episode(noisy.with_overrides(seed=1), formulation, settings)
    clean = run_episode(dataclasses.replace(noisy, human=base.human), formulation, settings)
    for key in a.columns:
        if key in ("gen_ms", "qp_ms"):  # wall-clock timings
            continue
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    # the noise is on (std 0.01 m on the body's x and y): the perceived point moves off the noise-free one
    offset = a["human_point"][:, :2] - clean["human_point"][:, :2]
    assert 0.003 < float(np.sqrt(np.mean(offset**2))) < 0.03
    # another seed, other samples of the same size
    between = a["human_point"][:, :2] - other["human_point"][:, :2]
    assert 0.003 < float(np.sqrt(np.mean(between**2))) < 0.05
    assert not np.array_equal(a["u"], other["u"]) and not np.array_equal(a["d"], other["d"])
