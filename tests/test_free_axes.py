"""Freer tasks (`[task] free_axes = ["yaw"]`): the 5-D pose task, its null space, the QP, the oracle, the parsing.

The references are Pinocchio's own: frame Jacobians rotated into the tool frame, forward kinematics of the
logged postures, the tool axis's angle measured from the placements.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.control import ControlState, TaskAxes
from mpc_mass.episode.scenarios import ScenarioError, load_scenario, scenarios_dir
from mpc_mass.episode.simulate import Episode, SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.model.oracle import Oracle
from mpc_mass.model.robots import Payload, with_payload
from mpc_mass.posture import Context, Observation
from mpc_mass.posture.nullspace_gradient import nullspace_projector
from mpc_mass.posture.oracle_tracking import OracleTracking, Settings

YAW = TaskAxes(("yaw",))


def _random_inside(robot, rng: np.random.Generator) -> np.ndarray:
    """Return a random configuration (nq) away from the joint limits and from the home posture's symmetries."""
    lo, hi = np.maximum(robot.q_min, -2.5), np.minimum(robot.q_max, 2.5)
    return robot.q_from_angles(lo + (hi - lo) * (0.2 + 0.6 * rng.random(robot.nv)))


def _tool_jacobian(robot, q: np.ndarray) -> np.ndarray:
    """Return Pinocchio's 6×nv end-effector Jacobian with both its linear and angular rows in the tool axes."""
    model, data = robot.model, robot.model.createData()
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    R = data.oMf[robot.ee_frame_id].rotation
    return np.vstack([R.T @ J[:3], R.T @ J[3:]])


def _placement(robot, q: np.ndarray) -> pin.SE3:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.ee_frame_id].copy()


def _axis_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Return the angle (rad) between two vectors, accurate near 0."""
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


@pytest.mark.parametrize("name", ["lwr4plus", "panda"])
def test_free_yaw_leaves_a_two_dimensional_null_space(name):
    """(a) Pinocchio's Jacobian in the tool frame without its yaw row has rank 5: the null space has dimension 2;
    the task's 5-row Jacobian spans the same rows and its null-space projector has trace 2."""
    robot = load_robot(name)
    rng = np.random.default_rng(3)
    for q in (robot.q_home, _random_inside(robot, rng), _random_inside(robot, rng)):
        tool = _tool_jacobian(robot, q)
        reference = np.delete(tool, 5, axis=0)  # the angular velocity about the tool's own z axis is free
        sigma = np.linalg.svd(reference, compute_uv=False)
        assert len(sigma) == 5 and sigma[-1] > 1e-3  # rank 5
        assert robot.nv - 5 == 2
        null = np.linalg.svd(reference)[2][5:]  # an orthonormal basis of the null space (2 × nv)
        state = ControlState.compute(robot, robot.model.createData(), q, np.zeros(robot.nv))
        J5 = YAW.reduce(state.J, state.placement.rotation)
        assert J5.shape == (5, robot.nv)
        np.testing.assert_allclose(J5 @ null.T, 0.0, atol=1e-12)  # the same null space
        assert np.linalg.matrix_rank(np.vstack([J5, reference]), tol=1e-9) == 5  # the same row space
        N = nullspace_projector(J5, damping=0.0)
        assert np.trace(N) == pytest.approx(2.0, abs=1e-9)
        np.testing.assert_allclose(N, null.T @ null, atol=1e-9)


def test_error_derivative_matches_the_jacobian():
    """(b) Finite differences of the 5-D error along a joint velocity v equal −S J v (the error is target − pose)
    at the target and at a target turned about the tool axis (still no error); the drift S J̇ v is d/dt (S J v)."""
    robot = load_robot("lwr4plus")
    model, rng, h = robot.model, np.random.default_rng(11), 1e-6
    for _ in range(3):
        q, v = _random_inside(robot, rng), rng.normal(size=robot.nv)
        pose = _placement(robot, q)
        turned = pose * pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.8])), np.zeros(3))
        for target in (pose, turned):
            assert np.abs(YAW.error(pose, target)).max() < 1e-12
            e_plus = YAW.error(_placement(robot, pin.integrate(model, q, h * v)), target)
            e_minus = YAW.error(_placement(robot, pin.integrate(model, q, -h * v)), target)
            state = ControlState.compute(robot, model.createData(), q, v)
            Jv = YAW.reduce(state.J, state.placement.rotation) @ v
            np.testing.assert_allclose((e_plus - e_minus) / (2 * h), -Jv, atol=1e-7 * (1 + np.abs(Jv).max()))
        # drift: d/dt (S(q) J(q) v) along q̇ = v, v constant, is S J̇ v (the classical acceleration reduced)
        ends = [ControlState.compute(robot, model.createData(), pin.integrate(model, q, s * h * v), v) for s in (1, -1)]
        SJv = [YAW.reduce(st.J, st.placement.rotation) @ v for st in ends]
        state = ControlState.compute(robot, model.createData(), q, v)
        drift = YAW.reduce(state.drift, state.placement.rotation)
        np.testing.assert_allclose((SJv[0] - SJv[1]) / (2 * h), drift, atol=1e-6 * (1 + np.abs(drift).max()))
    # a rotation about the tool axis changes nothing; a tilt by δ gives an error of norm δ
    pose = _placement(robot, robot.q_home)
    tilt = pose * pin.SE3(pin.exp3(np.array([0.03, -0.04, 0.0])) @ pin.exp3(np.array([0.0, 0.0, 0.5])), np.zeros(3))
    assert np.linalg.norm(YAW.error(pose, tilt)[3:]) == pytest.approx(0.05, rel=1e-3)


def _scenario_file(tmp_path: Path, name: str, task_line: str) -> Path:
    """Write a copy of a shipped scenario with one more line under its `[task]`; return its path."""
    text = (scenarios_dir() / f"{name}.toml").read_text(encoding="utf-8")
    assert "\n[task]\n" in text
    path = tmp_path / f"{name}-free.toml"
    path.write_text(text.replace("\n[task]\n", f"\n[task]\n{task_line}\n", 1), encoding="utf-8")
    return path


def test_hold_with_free_yaw_keeps_position_and_tool_axis(tmp_path):
    """(c) A 0.4 s hold (paper-circle, `nullspace_gradient` with a brisk step) with free yaw: Pinocchio's FK of
    the logged postures stays within 1 mm and 0.1 deg of the tool axis, while the yaw turns."""
    scenario = load_scenario(_scenario_file(tmp_path, "paper-circle", 'free_axes = ["yaw"]'))
    assert scenario.task.free_axes == ("yaw",)
    assert scenario.with_overrides(robot="panda").task.free_axes == ("yaw",)  # another robot's home, same task
    scenario = scenario.with_overrides(duration_s=0.4)
    formulation = load_formulation("nullspace_gradient")
    formulation = dataclasses.replace(formulation, settings=dataclasses.replace(formulation.settings, alpha=0.5,
                                                                                 normalize=True))
    episode = Episode(scenario, formulation, SimSettings(progress=False))
    assert episode.qp.pose_task.rows == 5 and episode.qp.qp.parameters["A_pose"].shape == (5, episode.robot.nv)
    log = episode.run()
    robot, target = episode.robot, episode.target
    positions, axis_angles, yaws = [], [], []
    for theta in log["q"]:
        pose = _placement(robot, robot.q_from_angles(theta))
        positions.append(np.linalg.norm(pose.translation - target.translation))
        axis_angles.append(_axis_angle(pose.rotation[:, 2], target.rotation[:, 2]))
        yaws.append(np.linalg.norm(pin.log3(target.rotation.T @ pose.rotation)))
    assert max(positions) < 1e-3
    assert math.degrees(max(axis_angles)) < 0.1
    assert math.degrees(yaws[-1]) > max(0.1, 10 * math.degrees(max(axis_angles)))  # the free yaw was used
    assert np.all(log["qp_status"] == "optimal")


def test_path_with_free_yaw_runs_with_the_reduced_speed_cap(tmp_path):
    """A 0.3 s path task (pick-place) with free yaw runs under the safety layer's cap (fed S J and S ξ) and tracks
    the path's position and tool axis."""
    scenario = load_scenario(_scenario_file(tmp_path, "pick-place", 'free_axes = ["yaw"]'))
    assert scenario.task.free_axes == ("yaw",)
    log = run_episode(scenario.with_overrides(duration_s=0.3), load_formulation("nullspace_gradient_motion"),
                      SimSettings(progress=False))
    assert np.all(np.isfinite(log["path_cap"]))
    assert np.max(log["pos_err_mm"]) < 5.0
    assert log["path_s"][-1] > 0.02


@pytest.mark.parametrize("name, payload", [
    ("lwr4plus", None), ("panda", None), ("lwr4plus", Payload(mass_kg=2.0, com_m=(0.15, 0.0, 0.05)))])
def test_oracle_with_free_yaw_is_at_most_the_full_pose_oracle(name, payload):
    """(d) With the yaw free the oracle's minimum m_u is ≤ the 6-D oracle's at the same target (its optimum is a
    feasible start); the optimum holds the position and the tool axis (Pinocchio), not necessarily the yaw.

    On the bare LWR 4+ the minima agree: its tool z is joint 7's axis and its last link is symmetric about it, so
    the extra freedom (joint 7 alone) does not change the EE's m_u; an off-axis payload makes it matter."""
    robot = load_robot(name) if payload is None else with_payload(load_robot(name), payload)
    target = _placement(robot, robot.q_home)
    u = np.array([1.0, 0.3, 0.0]) / np.linalg.norm([1.0, 0.3, 0.0])
    full = Oracle(robot, n_starts=3).minimize(target, u, [robot.q_home])
    free = Oracle(robot, n_starts=3, free_axis=2).minimize(target, u, [full.q, robot.q_home])
    assert full.success and free.success
    assert free.m_u <= full.m_u + 1e-9
    if payload is not None:
        assert free.m_u < 0.95 * full.m_u
    pose = _placement(robot, free.q)
    assert np.linalg.norm(pose.translation - target.translation) < 1e-8
    assert _axis_angle(pose.rotation[:, 2], target.rotation[:, 2]) < 1e-8
    print(f"{name}{' + payload' if payload else ''}: min m_u full pose {full.m_u:.4f} kg, free yaw {free.m_u:.4f} kg")


@pytest.mark.parametrize("line, message", [
    ('free_axes = ["spin"]', "task.free_axes: ['spin'] is not a list of distinct entries of ['yaw']"),
    ('free_axes = ["yaw", "yaw"]', "task.free_axes: ['yaw', 'yaw'] is not a list of distinct entries"),
    ('free_axes = "yaw"', "task.free_axes"),
])
def test_bad_free_axes_is_a_clear_error(tmp_path, line, message):
    """(e) An unknown, repeated or non-list `free_axes` is a ScenarioError naming the file, the key, the choices."""
    path = _scenario_file(tmp_path, "paper-circle", line)
    with pytest.raises(ScenarioError, match=r"paper-circle-free\.toml") as info:
        load_scenario(path)
    assert message in str(info.value)


def test_mpc_formulations_refuse_free_axes(tmp_path):
    """The MPC generators (full 6-D pose in their OCP) raise at episode construction instead of ignoring it."""
    scenario = load_scenario(_scenario_file(tmp_path, "paper-circle", 'free_axes = ["yaw"]'))
    with pytest.raises(ValueError, match="formulation 'mpc' does not support free_axes yet"):
        Episode(scenario.with_overrides(duration_s=0.01), load_formulation("mpc"), SimSettings(progress=False))


def test_oracle_tracking_with_free_yaw_searches_the_larger_manifold():
    """`oracle_tracking` (component = false) with free yaw: its q_des holds the position and the tool axis
    (Pinocchio) and is no heavier than its full-pose q_des; component = true (a 1-D trace) is refused."""
    robot = with_payload(load_robot("lwr4plus"), Payload(mass_kg=2.0, com_m=(0.15, 0.0, 0.05)))
    q0 = robot.q_home
    target = _placement(robot, q0)
    u = np.array([1.0, 0.3, 0.0]) / np.linalg.norm([1.0, 0.3, 0.0])
    obs = Observation(t=0.0, q=q0, v=np.zeros(robot.nv), u=u, d=1.0, robot_point=np.zeros(3), human_point=u)
    full = OracleTracking(robot, Settings(n_starts=2), Context(target, q0)).make_step(obs)
    free = OracleTracking(robot, Settings(n_starts=2), Context(target, q0, free_axes=("yaw",))).make_step(obs)
    assert free.info["m_u_ref"] <= full.info["m_u_ref"] + 1e-9
    pose = _placement(robot, free.q_des)
    assert np.linalg.norm(pose.translation - target.translation) < 1e-8
    assert _axis_angle(pose.rotation[:, 2], target.rotation[:, 2]) < 1e-8
    with pytest.raises(ValueError, match="component = true"):
        OracleTracking(robot, Settings(n_starts=2, component=True), Context(target, q0, free_axes=("yaw",)))
