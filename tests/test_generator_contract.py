"""Every shipped posture generator honours the same contract (rockit's style: one fixture set, every method).

On the seed's pose with a human standing still: the reference has the robot's shapes, the pose is held, two
runs give the same log, the episode survives a generator that fails on every other call (and counts it), and
`counters()` gives named integer counts that the summary reports. A generator that fails on more than 80 % of at
least 20 calls stops the episode with a RuntimeError; 75 % is survived.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.scenarios import Baselines
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import load_formulation
from mpc_mass.model.kinematics import frame_pose, pose_error
from mpc_mass.posture import PostureGenerator

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or rerun committed cells

TIMING = ("gen_ms", "qp_ms", "gen_mpc_solve_ms", "gen_mpc_eval_ms")  # wall-clock columns: not compared
POSE_TOL_MM = 5.0  # oracle_tracking jumps between optimal postures and loses ~3 mm doing so; the others < 0.1 mm


class Checked(PostureGenerator):
    """Wraps a generator: records its references; with fail_every = n, calls 1, n + 1, 2n + 1, … raise instead."""

    def __init__(self, inner: PostureGenerator, fail_every: int = 0):
        self.inner, self.fail_every, self.calls, self.raised, self.references = inner, fail_every, 0, 0, []

    def make_step(self, obs):
        self.calls += 1
        if self.fail_every and self.calls % self.fail_every == 1 % self.fail_every:
            self.raised += 1
            raise RuntimeError("injected solver failure")
        reference = self.inner.make_step(obs)
        self.references.append(reference)
        return reference

    def counters(self):
        return self.inner.counters()


def _run(scenario, formulation, fail_every: int = 0):
    episode = Episode(scenario, formulation, SimSettings(progress=False))
    episode.generator = checked = Checked(episode.generator, fail_every)
    return episode, checked, episode.run()


@pytest.fixture(scope="module")
def runs(shipped_formulation, static_human_scenario):
    formulation = load_formulation(shipped_formulation)
    if formulation.start == "fixed_best":  # a stored posture for the baseline to start from: the scenario's own
        robot = static_human_scenario.load_robot()
        q0 = np.degrees(robot.angles(static_human_scenario.task_and_start(robot)[1]))
        static_human_scenario = dataclasses.replace(static_human_scenario, baselines=Baselines(tuple(q0.tolist())))
    return {
        "formulation": formulation,
        "first": _run(static_human_scenario, formulation),
        "second": _run(static_human_scenario, formulation),
        "failing": _run(static_human_scenario, formulation, fail_every=2),
    }


@pytest.mark.slow
def test_references_have_the_robot_shapes(runs):
    episode, checked, _ = runs["first"]
    robot = episode.robot
    assert checked.references, "the generator was never called"
    for reference in checked.references:
        q_des, v_des = reference.at(0.0, robot.q_from_angles)
        assert q_des.shape == (robot.nq,) and v_des.shape == (robot.nv,)
        assert np.all(np.isfinite(q_des)) and np.all(np.isfinite(v_des))


def test_pose_is_held_with_a_still_human(runs):
    episode, _, log = runs["first"]
    robot = episode.robot
    for k in range(0, log.n, 50):  # re-checked from the logged joint angles with Pinocchio
        dp, _ = pose_error(frame_pose(robot, robot.q_from_angles(log["q"][k])), episode.target)
        assert dp * 1e3 < POSE_TOL_MM
    assert log.n == int(round(episode.scenario.duration_s / 1e-3))


def test_two_runs_give_identical_logs(runs):
    (_, _, a), (_, _, b) = runs["first"], runs["second"]
    assert set(a.columns) == set(b.columns)
    for key in a.columns:
        if key not in TIMING:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_episode_survives_a_failing_generator_and_counts_it(runs):
    episode, checked, log = runs["failing"]
    assert checked.raised >= 1 and log.generator_failures == checked.raised
    assert log.n == int(round(episode.scenario.duration_s / 1e-3))
    assert np.max(log["pos_err_mm"]) < POSE_TOL_MM
    assert len(log.notes) == min(checked.raised, 100) and "injected solver failure" in log.notes[0]


def test_counters_are_named_integers_reported_in_the_summary(runs):
    episode, checked, log = runs["first"]
    counts = checked.inner.counters()
    assert all(isinstance(k, str) and isinstance(v, int) and v >= 0 for k, v in counts.items())
    row = summarize(log, episode.robot, formulation=runs["formulation"].name, scenario=episode.scenario.name,
                    definition="khatib", seed=0)
    assert {k: row[k] for k in counts} == counts


class MostlyFailing(PostureGenerator):
    """Wraps a generator: raises on every call except each `succeed_every`-th (never succeeds when 0)."""

    def __init__(self, inner: PostureGenerator, succeed_every: int):
        self.inner, self.succeed_every, self.calls = inner, succeed_every, 0

    def make_step(self, obs):
        self.calls += 1
        if self.succeed_every and self.calls % self.succeed_every == 0:
            return self.inner.make_step(obs)
        raise RuntimeError(f"injected failure {self.calls}")


def _mostly_failing(scenario, succeed_every: int):
    episode = Episode(scenario, load_formulation("fixed"), SimSettings(progress=False))
    episode.generator = wrapped = MostlyFailing(episode.generator, succeed_every)
    return episode, wrapped


def test_a_generator_that_always_fails_stops_the_episode_with_a_clear_error(static_human_scenario):
    episode, wrapped = _mostly_failing(static_human_scenario, succeed_every=0)
    with pytest.raises(RuntimeError, match=r"'fixed'.*failed on 20 of its 20 calls.*injected failure 1'\)") as err:
        episode.run()
    assert wrapped.calls == 20  # stopped as soon as the threshold is crossed (20 calls, 100 % > 80 %)
    assert "more than 80%" in str(err.value) and isinstance(err.value.__cause__, RuntimeError)


def test_a_generator_failing_on_three_calls_in_four_is_survived_and_counted(static_human_scenario):
    episode, wrapped = _mostly_failing(static_human_scenario, succeed_every=4)  # 75 % of calls fail: below 80 %
    log = episode.run()
    assert log.n == wrapped.calls == 400 and log.generator_failures == 300
