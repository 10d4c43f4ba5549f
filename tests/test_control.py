"""The shared torque controller: settings, closed loop on Pinocchio's ABA, fallback (fixtures: control_support)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from control_support import check_fallback, ee_energy_bound, ee_kinematics, home_pose, pose_error, solve

from mpc_mass.control import QPSettings, TaskReference, TorqueQP

pytest_plugins = ("control_support",)  # its fixtures: robot, generated, closed_loop, plain

# --------------------------------------------------------------------------------------------- settings


@pytest.mark.parametrize("field,value,message", [
    ("kp_pos", -1.0, "kp_pos must be a finite number >= 0"),
    ("weight_pose", 0.0, "weight_pose must be a finite number > 0"),
    ("dt", float("nan"), "dt must be a finite number > 0"),
    ("limit_horizon_steps", 0, "limit_horizon_steps must be an integer >= 1"),
    ("solver", "gurobi", "solver must be one of"),
    ("energy_constraint", 1, "energy_constraint must be True or False"),
])
def test_settings_are_validated(field, value, message):
    with pytest.raises(ValueError, match=message):
        QPSettings(**{field: value})


def test_wrong_shapes_are_usage_errors(robot):
    qp = TorqueQP(robot, QPSettings(solver="clarabel"))
    state = qp.state(robot.q_home, np.zeros(robot.nv))
    with pytest.raises(ValueError, match="q_des must have shape"):
        qp.solve(state, TaskReference(home_pose(robot), robot.q_home[:-1], np.zeros(robot.nv)))


# ------------------------------------------------------------------------------------------ closed loop


def test_closed_loop_holds_the_home_pose(robot, closed_loop):
    """1 kHz, ABA + semi-implicit Euler, 0.8 s from a velocity kick: pose error < 1 mm and 0.01 rad."""
    model, data, dt = robot.model, robot.model.createData(), closed_loop.settings.dt
    target = home_pose(robot)
    reference = TaskReference(target, robot.q_home, np.zeros(robot.nv))
    q, v = robot.q_home.copy(), np.random.default_rng(3).uniform(-0.3, 0.3, robot.nv)
    worst = 0.0
    for _ in range(800):
        result = closed_loop.solve(closed_loop.state(q, v), reference)
        assert result.status == "optimal", result.solver_status
        v = v + dt * pin.aba(model, data, q, v, result.tau)
        q = pin.integrate(model, q, v * dt)
        ee_error = pose_error(ee_kinematics(robot, q, v)[0], target)
        worst = max(worst, ee_error[0])
    assert worst > 2e-3  # the kick did move the end effector
    assert ee_error[0] < 1e-3 and ee_error[1] < 1e-2


# -------------------------------------------------------------------------------------------- fallback


def test_conflicting_energy_bound_falls_back(robot, closed_loop):
    """Moving at 0.5 m/s toward the human with E_max = 0: stopping in one tick exceeds the torques."""
    q = robot.q_home
    _, J, _, _ = ee_kinematics(robot, q, np.zeros(robot.nv))
    v = np.linalg.pinv(J) @ np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    bound = ee_energy_bound(robot, q, v, [0.0, 1.0, 0.0], 0.0)
    result = solve(closed_loop, q, v, home_pose(robot), q, np.zeros(robot.nv), bound)
    check_fallback(closed_loop, robot, result, q, v)
    assert "infeasible" in result.solver_status or "violated" in result.solver_status


@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_tiny_torques_at_a_joint_limit_fall_back(robot, solver):
    """tau_max = 1e-3 N m while moving into a joint limit: no torque can brake in time."""
    weak = dataclasses.replace(robot, tau_max=np.full(robot.nv, 1e-3))
    qp = TorqueQP(weak, QPSettings(solver=solver))
    theta = robot.angles(robot.q_home).copy()
    theta[3] = robot.q_min[3] + 0.005
    v = np.zeros(robot.nv)
    v[3] = -1.0
    q = robot.q_from_angles(theta)
    check_fallback(qp, robot, solve(qp, q, v, home_pose(robot), robot.q_home, np.zeros(robot.nv)), q, v)


def test_non_finite_state_falls_back_without_raising(robot, closed_loop):
    q = robot.q_home.copy()
    q[2] = np.nan
    result = solve(closed_loop, q, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv))
    assert result.status == "fallback" and np.all(np.isfinite(result.tau))
