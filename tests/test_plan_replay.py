"""`plan_replay`: a path clairvoyant record's posture schedule read back at the path's arclength (by hand)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.path import PathState
from mpc_mass.model.robots import load_robot
from mpc_mass.posture import Context, Observation
from mpc_mass.posture.plan_replay import PlanReplay, Settings


def _record(tmp_path, nv):
    theta = np.array([np.zeros(nv), np.full(nv, 0.2), np.full(nv, -0.1)])
    path = tmp_path / "plan.json"
    path.write_text(json.dumps({"arclength_m": [0.0, 0.5, 1.0], "free": {"theta": theta.tolist()},
                                "branch": {"theta": (0 * theta).tolist()}}))
    return path, theta


def _obs(robot, done, s, sdot):
    q = robot.q_home
    return Observation(t=0.0, q=q, v=np.zeros(robot.nv), u=np.array([1.0, 0, 0]), d=1.0, robot_point=np.zeros(3),
                       human_point=np.ones(3), path_state=PathState(index=1, s=s, sdot=sdot, done_length=done))


def test_the_angles_are_the_plan_interpolated_in_arclength_and_the_velocity_their_rate_times_sdot(tmp_path):
    robot = load_robot("lwr4plus")
    path, theta = _record(tmp_path, robot.nv)
    context = Context(target=pin.SE3.Identity(), q0=robot.q_home, task_kind="path")
    gen = PlanReplay(robot, Settings(plan_file=str(path)), context)
    ref = gen.make_step(_obs(robot, done=0.5, s=0.25, sdot=0.4))  # L = 0.75 m: halfway between 0.2 and -0.1 rad
    assert robot.angles(ref.q_des) == pytest.approx(np.full(robot.nv, 0.05), abs=1e-12)
    assert ref.v_des == pytest.approx(np.full(robot.nv, (-0.1 - 0.2) / 0.5 * 0.4), abs=1e-12)
    end = gen.make_step(_obs(robot, done=1.0, s=0.3, sdot=0.0))  # past the end: the last sample, at rest
    assert robot.angles(end.q_des) == pytest.approx(theta[-1], abs=1e-12) and np.all(end.v_des == 0.0)


def test_a_bad_plan_file_names_the_setting_and_the_choices(tmp_path):
    robot = load_robot("lwr4plus")
    path, _ = _record(tmp_path, robot.nv)
    context = Context(target=pin.SE3.Identity(), q0=robot.q_home, task_kind="path")
    with pytest.raises(ValueError, match=r"settings.plan_file = .*plan 'best' \('free' or 'branch'\)"):
        PlanReplay(robot, Settings(plan_file=str(path), plan="best"), context)
    with pytest.raises(ValueError, match="needs a path task"):
        PlanReplay(robot, Settings(plan_file=str(path)), Context(target=pin.SE3.Identity(), q0=robot.q_home))


def test_the_ik_branch_holds_the_path_at_every_sample_and_moves_continuously():
    """`branch_following`'s branch: Pinocchio's forward kinematics of every sample is the path's placement there
    (1e-9 m, 1e-9 rad), and no joint jumps between neighbouring samples (a continuation, not a second IK branch)."""
    from mpc_mass.episode.path import PathProgress
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.posture.branch_following import ik_branch

    sc = get_scenario("side-pass-pfl")
    robot = sc.load_robot()
    _, q0 = sc.task_and_start(robot, start="fixed_best")
    progress = PathProgress(sc.task, 1e-3)
    segments = [progress.cycle[i % len(progress.cycle)] for i in range(progress.n_segments)]
    schedule = ik_branch(robot, segments, q0, samples=5)
    data = robot.model.createData()
    k = 0
    for seg in segments:
        for j in range(1, 6):
            k += 1
            pin.framesForwardKinematics(robot.model, data, robot.q_from_angles(schedule.theta[k]))
            err = pin.log6(seg.placement(seg.length * j / 5).actInv(data.oMf[robot.ee_frame_id])).vector
            assert np.linalg.norm(err) < 1e-9
    assert schedule.arclength[-1] == pytest.approx(sum(s.length for s in segments), rel=1e-12)
    assert np.max(np.abs(np.diff(schedule.theta, axis=0))) < 0.5  # rad between samples a few cm apart


@pytest.mark.slow
def test_branch_following_runs_to_the_committed_replay_of_the_clairvoyant_records_branch():
    """Two constructions of fixed_best's branch, the path clairvoyant's grid (the committed record's branch plan,
    replayed) and the generator's own continuation from the episode's path, give the same episode."""
    from pathlib import Path

    from mpc_mass.episode.metrics import summarize
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import run_episode
    from mpc_mass.formulations import load_formulation
    from mpc_mass.paper.results import parse_results_json

    root = Path(__file__).resolve().parents[1]
    values = parse_results_json((root / "paper" / "results.md").read_text(encoding="utf-8"))
    sc = get_scenario("side-pass-pfl")
    robot = sc.load_robot()
    f = load_formulation("branch_following")
    row = summarize(run_episode(sc, f, robot=robot), robot, formulation=f.name, scenario=sc.name,
                    definition="khatib", seed=sc.seed)
    assert row["task_time_s"] == pytest.approx(values["path_clairvoyant_side_pass_pfl_20_replay_branch_s"], rel=1e-12)
