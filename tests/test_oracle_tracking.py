"""`oracle_tracking`: its posture holds the task pose and is no heavier along u than the measured posture."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_mass import load_robot, reflected_mass
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import formulations_dir, load_formulation
from mpc_mass.model.kinematics import frame_pose, pose_error, solve_ik
from mpc_mass.model.oracle import OracleResult
from mpc_mass.posture import Context, Observation, PostureGenerator
from mpc_mass.posture.oracle_tracking import OracleTracking, Settings

FORMULATION = formulations_dir() / "oracle_tracking.toml"


@pytest.fixture(scope="module")
def lwr():
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    return robot, target, q0


class Recorder(PostureGenerator):
    """Wraps a generator; keeps every (observation, reference) pair the simulator exchanged with it."""

    def __init__(self, generator):
        self.generator, self.calls = generator, []

    def counters(self):
        return self.generator.counters()

    def make_step(self, obs):
        ref = self.generator.make_step(obs)
        self.calls.append((obs, ref))
        return ref


@pytest.fixture(scope="module")
def closed_loop():
    """A 2 s paper-circle episode with `oracle_tracking` (5 Hz), recording what the generator saw and returned."""
    scenario = get_scenario("paper-circle").with_overrides(duration_s=2.0)
    episode = Episode(scenario, load_formulation(FORMULATION), SimSettings(progress=False))
    episode.generator = recorder = Recorder(episode.generator)
    log = episode.run()
    return episode, recorder.calls, log


def _obs(q: np.ndarray, u: np.ndarray, t: float = 0.0) -> Observation:
    return Observation(t=t, q=q, v=np.zeros(7), u=u, d=1.0, robot_point=np.zeros(3), human_point=u)


def test_formulation_file_runs_at_5_hz_with_the_documented_defaults():
    f = load_formulation(FORMULATION)
    assert f.generator == "oracle_tracking" and f.rate_hz == 5.0
    assert f.settings == Settings(n_starts=6, definition="context", seed=0, component=True)


@pytest.mark.slow
def test_closed_loop_oracle_posture_holds_the_pose_and_is_no_heavier_than_the_measured_one(closed_loop, lwr):
    episode, calls, log = closed_loop
    robot, target, q0 = lwr
    assert len(calls) == 10  # 2 s at 5 Hz
    assert log.generator_failures == 0
    for obs, ref in calls:
        dp, dR = pose_error(frame_pose(robot, ref.q_des), target)  # Pinocchio FK
        assert dp < 1e-8 and dR < 1e-8
        theta = robot.angles(ref.q_des)
        assert np.all(theta >= robot.q_min) and np.all(theta <= robot.q_max)
        np.testing.assert_array_equal(ref.v_des, np.zeros(robot.nv))
        m_des = reflected_mass(robot, ref.q_des, obs.u)
        assert ref.info["oracle_failed"] == 0 and m_des == pytest.approx(ref.info["m_u_ref"], rel=1e-10)
        # the measured posture is within the controller's pose error of the manifold: compare with its IK projection
        q_meas = solve_ik(robot, target, obs.q)
        assert m_des <= reflected_mass(robot, q_meas, obs.u) + 1e-9
    obs0, ref0 = calls[0]
    np.testing.assert_array_equal(obs0.q, q0)  # t = 0: the measured posture is q0, exactly on the manifold
    assert reflected_mass(robot, ref0.q_des, obs0.u) < reflected_mass(robot, q0, obs0.u)


@pytest.mark.parametrize("definition", ["khatib", "projected"])
def test_generator_minimises_the_chosen_definition(lwr, definition):
    robot, target, q0 = lwr
    gen = OracleTracking(robot, Settings(n_starts=3, definition=definition), Context(target, q0, definition="khatib"))
    for deg in (30.0, 200.0):
        a = np.radians(deg)
        u = np.array([np.cos(a), np.sin(a), -0.1]) / np.linalg.norm([np.cos(a), np.sin(a), -0.1])
        ref = gen.make_step(_obs(q0, u))
        m_des = reflected_mass(robot, ref.q_des, u, definition=definition)
        assert m_des == pytest.approx(ref.info["m_u_ref"], rel=1e-10)
        assert m_des <= reflected_mass(robot, q0, u, definition=definition) + 1e-12
        dp, dR = pose_error(frame_pose(robot, ref.q_des), target)
        assert dp < 1e-8 and dR < 1e-8


def test_a_failed_search_keeps_the_previous_reference_and_says_so(lwr):
    robot, target, q0 = lwr
    gen = OracleTracking(robot, Settings(n_starts=2), Context(target, q0))
    u = np.array([0.0, 1.0, 0.0])
    first = gen.make_step(_obs(q0, u))
    failed = OracleResult(q=q0.copy(), m_u=float("nan"), converged=0, starts=3)
    gen.oracle = type("Failing", (), {"minimize": lambda self, target, u, hints=(): failed})()
    second = gen.make_step(_obs(q0, -u, t=0.2))
    np.testing.assert_array_equal(second.q_des, first.q_des)
    assert second.info["oracle_failed"] == 1 and "kept the previous q_des" in second.info["status"]
    assert "m_u_ref" not in second.info
