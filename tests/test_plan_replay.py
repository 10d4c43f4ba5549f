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
