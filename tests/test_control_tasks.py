"""The QP's tasks: their rows against Pinocchio and hand formulas, and the pose task realised by the QP."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from control_support import ee_kinematics, nearby_pose, random_state, solve

from mpc_mass.control import PoseTask, PostureTask, QPSettings, TaskReference, TorqueQP, TorqueRegularisation

pytest_plugins = ("control_support",)  # its fixtures: robot, generated, closed_loop, plain


def test_task_rows_match_pinocchio(robot):
    """(A, b) of each task from the formulas in their docstrings, with the kinematics recomputed by Pinocchio."""
    rng = np.random.default_rng(5)
    q, v = random_state(robot, rng)
    q_des, v_des = random_state(robot, rng)
    target = nearby_pose(robot, q, rng)
    twist_des, feed_forward = rng.normal(size=6), rng.normal(size=6)
    state = TorqueQP(robot, QPSettings(solver="clarabel")).state(q, v)
    pose, J, twist, drift = ee_kinematics(robot, q, v)
    e = np.concatenate([target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)])

    task = PoseTask(kp_pos=3.0, kd_pos=2.0, kp_rot=5.0, kd_rot=4.0, weight=4.0)
    A, b = task.objective(state, TaskReference(target, q_des, v_des, twist_des, feed_forward))
    kp, kd = np.repeat([3.0, 5.0], 3), np.repeat([2.0, 4.0], 3)
    np.testing.assert_allclose(A, 2.0 * J, atol=1e-12)
    np.testing.assert_allclose(b, 2.0 * (feed_forward + kp * e + kd * (twist_des - twist) - drift), atol=1e-10)

    posture = PostureTask(robot.model, kp=7.0, kd=3.0, weight=0.25)
    A, b = posture.objective(state, TaskReference(target, q_des, v_des))
    np.testing.assert_allclose(A, 0.5 * np.eye(robot.nv))
    np.testing.assert_allclose(b, 0.5 * (7.0 * pin.difference(robot.model, q, q_des) + 3.0 * (v_des - v)))

    A, b = TorqueRegularisation(robot.nv, weight=1e-8).objective(state, TaskReference(target, q_des, v_des))
    np.testing.assert_allclose(A, math.sqrt(1e-8) * np.eye(robot.nv))
    np.testing.assert_array_equal(b, 0.0)


def test_task_reference_checks_the_feed_forward_shape(robot):
    with pytest.raises(ValueError, match="target_twist must have shape"):
        TaskReference(pin.SE3.Identity(), robot.q_home, np.zeros(robot.nv), target_twist=np.zeros(3))


def test_pose_task_acceleration_is_realised(robot):
    """Posture weight 0, no active limit: J a + J̇v equals ẍ* = kp e + kd (0 − ẋ), world axes, to 1e-6."""
    settings = QPSettings(weight_posture=0.0, weight_torque=0.0, solver="clarabel")
    qp = TorqueQP(robot, settings)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v = random_state(robot, rng, speed=0.2)
        target = nearby_pose(robot, q, rng)
        result = solve(qp, q, v, target, robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal"
        assert np.all(np.abs(result.tau) < 0.9 * robot.tau_max)  # no active limit
        pose, J, twist, drift = ee_kinematics(robot, q, v)
        e = np.concatenate([target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)])
        kp = np.repeat([settings.kp_pos, settings.kp_rot], 3)
        kd = np.repeat([settings.kd_pos, settings.kd_rot], 3)
        np.testing.assert_allclose(J @ result.a + drift, kp * e - kd * twist, atol=1e-6)
