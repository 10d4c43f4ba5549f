"""The robot's compiled tick (`mpc_mass.model.tick_kinematics`) against Pinocchio's algorithms: every array to 1e-9
on random states of every shipped robot and on the states of a short episode of every shipped scenario, what the
loop's phases read from it against the Pinocchio-based Python layer they read before, and an episode under either
producer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.control import ControlState
from mpc_mass.episode.scenarios import get_scenario, scenario_names
from mpc_mass.episode.simulate import Episode, SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.model.link_capsules import LinkCapsules
from mpc_mass.model.point_kinematics import point_kinematics, point_kinematics_of
from mpc_mass.model.robots import load_robot, registry
from mpc_mass.model.tick_kinematics import RobotTick, TickFrames, pinocchio_tick, tick_kinematics
from mpc_mass.safety.layer import bodies_of_frames, robot_bodies

TOL = 1e-9  # absolute, on values scaled by max(1, |reference|)
ARRAYS = [f.name for f in dataclasses.fields(RobotTick)]


def assert_same_tick(want: RobotTick, got: RobotTick) -> None:
    """Assert every array of two `RobotTick`s equal to TOL relative to max(1, |want|)."""
    for name in ARRAYS:
        a, b = getattr(want, name), getattr(got, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(b, a, rtol=0, atol=TOL * max(1.0, float(np.abs(a).max(initial=0.0))), err_msg=name)


@pytest.mark.parametrize("name", sorted(registry()))
def test_the_compiled_tick_equals_pinocchio_on_random_states(name):
    robot = load_robot(name)
    geometry = LinkCapsules(robot)
    compiled = tick_kinematics(robot, geometry, "compiled")
    frames, data = TickFrames.of(robot, geometry), robot.model.createData()
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, v = robot.random_q(rng), rng.normal(scale=1.0, size=robot.nv)
        assert_same_tick(pinocchio_tick(robot, data, frames, q, v), compiled(q, v, None))


def _reference_reads(episode: Episode, q: np.ndarray, v: np.ndarray, point: np.ndarray) -> dict:
    """Return what the loop's phases read about the robot, by the Pinocchio-based Python layer (before the tick)."""
    robot, model = episode.robot, episode.robot.model
    data = model.createData()
    state = ControlState.compute(robot, data, q, v)
    pin.updateFramePlacements(model, data)
    links = episode.geometry.capsules(data)
    frames = tuple(model.getFrameId(s.joint) for s in episode.geometry.segments)
    bodies = robot_bodies(model, data, v, robot.ee_frame_id, links, frames, episode.safety.tool_radius_m)
    chol = np.linalg.cholesky(state.M)
    link = episode.geometry.segments[0].joint
    frame, offset = episode.geometry.frame_and_offset(data, link, point)
    facing = point_kinematics(model, data, chol, model.getFrameId(frame), offset, v)
    ee = point_kinematics(model, data, chol, robot.ee_frame_id, None, v)
    return {"state": state, "links": links, "bodies": bodies, "facing": facing, "ee": ee, "link": link}


def _compiled_reads(episode: Episode, kin: RobotTick, link: str, point: np.ndarray) -> dict:
    """Return the same reads from the compiled tick, as the loop makes them (`Episode.sense`, `masses`, `safe`)."""
    v = kin.v
    links = episode.geometry.capsules_at(kin.link_p0, kin.link_p1)
    b = 1 + [s.joint for s in episode.geometry.segments].index(link)
    offset = kin.frame_R[b].T @ (point - kin.frame_p[b])
    return {"state": ControlState.of_tick(episode.robot, kin), "links": links,
            "bodies": bodies_of_frames(links, kin.frame_p, kin.frame_J, kin.frame_acc, v,
                                       episode.safety.tool_radius_m),
            "facing": point_kinematics_of(kin.frame_J[b], kin.frame_R[b], kin.frame_acc[b], offset, v, kin.chol_M),
            "ee": point_kinematics_of(kin.frame_J[0], kin.frame_R[0], kin.frame_acc[0], None, v, kin.chol_M)}


def _close(a, b, what: str) -> None:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    np.testing.assert_allclose(b, a, rtol=0, atol=TOL * max(1.0, float(np.abs(a).max(initial=0.0))), err_msg=what)


@pytest.mark.parametrize("name", scenario_names())
def test_every_shipped_scenario_reads_the_same_robot_tick_by_tick(name):
    """At every 10th state of a 0.15 s episode (the loop's compiled tick), the compiled tick equals Pinocchio's, and
    what the phases read from it (the control state, the link capsules, the safety layer's bodies, the facing point's
    and the end-effector's kinematics) equals the Pinocchio-based Python layer's."""
    scenario = get_scenario(name).with_overrides(duration_s=0.15)
    # a moving task's baseline moves the arm along the path; on a hold task the seed's gradient moves the posture
    formulation = load_formulation("fixed" if scenario.task.kind == "path" else "nullspace_gradient")
    episode = Episode(scenario, formulation, SimSettings(progress=False))
    log = episode.run()
    robot = episode.robot
    frames, data = TickFrames.of(robot, episode.geometry), robot.model.createData()
    compiled = tick_kinematics(robot, episode.geometry, "compiled")
    moved = 0.0
    for k in range(0, log.n, 10):
        q, v = robot.q_from_angles(log["q"][k]), np.asarray(log["v"][k], dtype=float)
        kin = compiled(q, v, None)
        assert_same_tick(pinocchio_tick(robot, data, frames, q, v), kin)
        point = kin.link_p0[0] + 0.3 * (kin.link_p1[0] - kin.link_p0[0]) + np.array([0.0, 0.05, 0.0])
        want = _reference_reads(episode, q, v, point)
        got = _compiled_reads(episode, kin, want["link"], point)
        for field in ("M", "h", "J", "drift"):
            _close(getattr(want["state"], field), getattr(got["state"], field), field)
        _close(want["state"].placement.homogeneous, got["state"].placement.homogeneous, "placement")
        assert np.array_equal(want["state"].theta, got["state"].theta)
        _close(want["links"].p0, got["links"].p0, "links.p0")
        _close(want["links"].p1, got["links"].p1, "links.p1")
        assert want["bodies"].capsules.names == got["bodies"].capsules.names
        for field in ("origin", "J_lin", "J_ang", "acc_lin", "acc_ang", "omega"):
            _close(getattr(want["bodies"], field), getattr(got["bodies"], field), f"bodies.{field}")
        _close(want["bodies"].capsules.p0, got["bodies"].capsules.p0, "bodies.p0")
        for which in ("facing", "ee"):
            for field in ("J_v", "drift", "lam_inv"):
                _close(getattr(want[which], field), getattr(got[which], field), f"{which}.{field}")
        moved = max(moved, float(np.abs(v).max()))
    assert moved > 1e-3  # the states are not all at rest: the drifts and h's velocity terms are compared


@pytest.mark.parametrize("name", ["paper-circle", "pick-place"])
def test_an_episode_under_either_producer_is_the_same(name):
    """`fixed` for 0.3 s with the compiled tick and with Pinocchio's: the same joint trajectory, masses and task."""
    scenario = get_scenario(name).with_overrides(duration_s=0.3)
    fixed = load_formulation("fixed")
    logs = [run_episode(scenario, fixed, SimSettings(progress=False, kinematics=k)) for k in ("pinocchio", "compiled")]
    for column in ("q", "v", "tau", "m_u", "d"):
        _close(logs[0][column], logs[1][column], column)
    if "path_s" in logs[0].columns:
        _close(logs[0]["path_s"], logs[1]["path_s"], "path_s")


def test_a_bad_kinematics_name_is_refused_with_the_choices():
    with pytest.raises(ValueError, match="kinematics must be one of.*'compiled'.*'pinocchio'.*'fortran'"):
        SimSettings(kinematics="fortran")
