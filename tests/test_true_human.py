"""Perception faults scored against the true human: m_u_true, d_true, u_true; dropouts in the closed loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.scenarios import get_scenario, scenario_names
from mpc_mass.episode.simulate import Episode, SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.human import HumanBody, make_motion, perceive
from mpc_mass.model.kinematics import frame_pose
from mpc_mass.model.reflected_mass import reflected_mass

SETTINGS = SimSettings(progress=False)
TIMING = ("gen_ms", "qp_ms")


def _with_human(scenario, duration_s, **human):
    return dataclasses.replace(scenario, duration_s=duration_s, human=dataclasses.replace(scenario.human, **human))


@pytest.mark.parametrize("name", scenario_names())
def test_perfect_perception_scores_the_perceived_human(name):
    """Every shipped scenario perceives perfectly: the true pair is the perceived one, bit for bit."""
    log = run_episode(get_scenario(name).with_overrides(duration_s=0.05), load_formulation("fixed"), SETTINGS)
    np.testing.assert_array_equal(log["m_u_true"], log["m_u"])
    np.testing.assert_array_equal(log["d_true"], log["d"])
    np.testing.assert_array_equal(log["u_true"], log["u"])
    row = summarize(log, load_robot(get_scenario(name).robot), formulation="fixed", scenario=name,
                    definition="khatib", seed=0)
    assert (row["m_u_true_max"], row["m_u_true_mean"]) == (row["m_u_max"], row["m_u_mean"])


def test_the_true_query_gives_the_perceived_pair_when_perception_is_perfect():
    """The second closest-pair query (forced on) finds, under perfect perception, exactly the perceived pair."""
    scenario = get_scenario("paper-circle").with_overrides(duration_s=0.05)
    episode = Episode(scenario, load_formulation("fixed"), SETTINGS)
    episode.perfect = False
    log = episode.run()
    np.testing.assert_array_equal(log["m_u_true"], log["m_u"])
    np.testing.assert_array_equal(log["u_true"], log["u"])
    np.testing.assert_array_equal(log["d_true"], log["d"])


@pytest.fixture(scope="module")
def late_log():
    scenario = _with_human(get_scenario("paper-circle"), 0.6, latency_s=0.2)
    return scenario, run_episode(scenario, load_formulation("fixed"), SETTINGS)


def test_under_latency_m_u_true_is_pinocchios_along_the_true_human(late_log):
    """Latency 0.2 s: the robot perceives where the human was; m_u_true is recomputed from q and the true human."""
    scenario, log = late_log
    robot = load_robot(scenario.robot)
    motion = make_motion(scenario.human.motion, **scenario.human.params)
    body = HumanBody.adult(height=scenario.human.height_m)
    assert np.max(np.abs(log["m_u_true"] - log["m_u"])) > 1e-3  # the perceived human lags: the masses differ
    assert np.max(np.linalg.norm(log["u_true"] - log["u"], axis=1)) > 1e-2
    for k in range(0, log.n, 50):
        q = robot.q_from_angles(log["q"][k])
        ee = frame_pose(robot, q).translation
        true = perceive(body.in_world(motion.pose(log["t"][k])), ee)
        np.testing.assert_allclose(log["u_true"][k], true.u, atol=1e-12)
        assert log["d_true"][k] == pytest.approx(true.d, abs=1e-12)
        assert log["m_u_true"][k] == pytest.approx(reflected_mass(robot, q, true.u), rel=1e-9)
        late = perceive(body.in_world(motion.pose(log["t"][k] - 0.2)), ee)  # what the controller saw
        assert log["m_u"][k] == pytest.approx(reflected_mass(robot, q, late.u), rel=1e-9)
    row = summarize(log, robot, formulation="fixed", scenario="late", definition="khatib", seed=0)
    assert row["m_u_true_max"] == float(np.max(log["m_u_true"])) != row["m_u_max"]
    assert row["m_u_true_mean"] == pytest.approx(float(np.mean(log["m_u_true"])))


def test_dropouts_reach_the_sensor_and_hold_the_perceived_human():
    scenario = _with_human(get_scenario("paper-circle"), 0.5, dropout_rate_hz=4.0, dropout_max_s=0.2)
    episode = Episode(scenario, load_formulation("fixed"), SETTINGS)
    sensor = episode.sensor
    assert (sensor.dropout_rate_hz, sensor.dropout_max_s, sensor.seed) == (4.0, 0.2, scenario.seed)
    gaps = sensor.dropouts(0.0, 0.5)
    assert gaps, "seed 0 has a dropout in the first 0.5 s"
    log = episode.run()
    t = log["t"]
    held = np.zeros(log.n, dtype=bool)
    for a, b in gaps:
        held |= (t > a) & (t < b)
    # the controller's human is frozen during a gap, the true one walks on: their distances part
    assert np.max(np.abs(log["d"][held] - log["d_true"][held])) > 1e-4
    np.testing.assert_array_equal(log["d"][~held & (t < gaps[0][0])], log["d_true"][~held & (t < gaps[0][0])])


def test_dropouts_off_leave_the_log_bit_identical():
    base = get_scenario("paper-circle").with_overrides(duration_s=0.1)
    off = _with_human(base, 0.1, dropout_rate_hz=0.0, dropout_max_s=0.3)
    a, b = (run_episode(s, load_formulation("fixed"), SETTINGS) for s in (base, off))
    for key in a.columns:
        if key not in TIMING:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_bad_dropout_settings_of_a_scenario_are_refused():
    scenario = _with_human(get_scenario("paper-circle"), 0.1, dropout_rate_hz=1.0, dropout_max_s=0.8)
    with pytest.raises(ValueError, match="dropout_max_s must be at most 0.5"):
        Episode(scenario, load_formulation("fixed"), SETTINGS)
