"""The QP's limits: their bounds against hand formulas, and the QP's answers re-checked against them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from control_support import (
    acceleration_bounds,
    dynamics,
    ee_energy_bound,
    ee_kinematics,
    home_pose,
    random_state,
    solve,
)

from mpc_mass import load_robot
from mpc_mass.control import EnergyLimit, JointPositionLimit, JointVelocityLimit, QPSettings, TorqueLimit, TorqueQP

pytest_plugins = ("control_support",)  # its fixtures: robot, generated, closed_loop, plain


def test_limit_bounds_match_hand_formulas(robot):
    """Box limits: `acceleration_bounds` and ±tau_max; energy rows: ±dt uᵀJ_p a ≤ s ∓ uᵀ(J_p v + J̇_p v dt)."""
    settings = QPSettings(solver="clarabel")
    rng = np.random.default_rng(6)
    q, v = random_state(robot, rng, speed=1.0)
    state = TorqueQP(robot, settings).state(q, v)
    horizon = settings.limit_horizon_steps * settings.dt
    lo_p, hi_p = JointPositionLimit(robot.q_min, robot.q_max, horizon, robot.tau_max, settings.dt).evaluate(state)
    lo_v, hi_v = JointVelocityLimit(robot.v_max, settings.dt).evaluate(state)
    lo, hi = acceleration_bounds(robot, settings, q, v)
    np.testing.assert_allclose(np.maximum(lo_p, lo_v), lo, rtol=1e-12)
    np.testing.assert_allclose(np.minimum(hi_p, hi_v), hi, rtol=1e-12)
    lo_t, hi_t = TorqueLimit(robot.tau_max).evaluate(state)
    np.testing.assert_array_equal(lo_t, -robot.tau_max)
    np.testing.assert_array_equal(hi_t, robot.tau_max)

    bound = ee_energy_bound(robot, q, v, [0.0, 1.0, 0.0], 0.5)
    G, h = EnergyLimit(robot.nv, settings.dt).evaluate(state, bound)
    _, J, _, drift = ee_kinematics(robot, q, v)
    row = settings.dt * (bound.u @ J[:3])
    free = bound.u @ (J[:3] @ v + drift[:3] * settings.dt)
    s = np.sqrt(2 * 0.5 / bound.m_u)
    np.testing.assert_allclose(G, np.block([[row, np.zeros(robot.nv)], [-row, np.zeros(robot.nv)]]), atol=1e-12)
    np.testing.assert_allclose(h, [s - free, s + free], atol=1e-12)


def test_acceleration_box_is_each_states_own(robot):
    """`TorqueQP.acceleration_box` (the safety layer's actuation) equals the hand formulas' box at each of two states
    asked in turn, and again after the QP prepared the first: its once-per-state data are never another state's."""
    settings = QPSettings()
    qp = TorqueQP(robot, settings)
    rng = np.random.default_rng(11)
    states = [qp.state(*random_state(robot, rng, speed=1.5)) for _ in range(2)]
    for state in states + states[:1]:
        lo, hi = acceleration_bounds(robot, settings, state.q, state.v)
        box = qp.acceleration_box(state)
        np.testing.assert_allclose(box[0], lo, rtol=1e-12)
        np.testing.assert_allclose(box[1], hi, rtol=1e-12)
        qp.prepare(state, _holding(state))
        assert qp.limit_data(state)[1] is qp.limit_data(state)[1]  # computed once for this state


def _holding(state):
    """Return a task reference holding the state's own end-effector pose and posture."""
    from mpc_mass.control import TaskReference

    return TaskReference(state.placement, state.q, np.zeros_like(state.v))


def test_energy_bound_without_energy_rows_is_a_usage_error(robot):
    qp = TorqueQP(robot, QPSettings(solver="clarabel"))
    bound = ee_energy_bound(robot, robot.q_home, np.zeros(robot.nv), [1, 0, 0], 1.0)
    with pytest.raises(ValueError, match="energy_constraint=True"):
        solve(qp, robot.q_home, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv), bound)


def test_solution_satisfies_dynamics_and_limits(robot, closed_loop):
    """M a + h = τ (Pinocchio, 1e-6), |τ| ≤ tau_max, a inside the joint-limit bounds; some limit active."""
    robot = load_robot("lwr4plus", rotor_inertia=False)  # the random states are drawn for the bare arm
    weak = dataclasses.replace(robot, tau_max=0.6 * robot.tau_max)  # same problem structure, tighter torques
    qp = TorqueQP(weak, closed_loop.settings)
    rng = np.random.default_rng(1)
    states = [random_state(robot, rng, speed=1.5) for _ in range(20)]
    theta = robot.angles(robot.q_home).copy()
    theta[1] = robot.q_max[1] - 0.01  # moving into the shoulder limit: the position bound binds
    states.append((robot.q_from_angles(theta), np.eye(robot.nv)[1] * 0.3))  # slower: the stop bound, not T's
    v_edge = np.zeros(robot.nv)
    v_edge[1] = 1.5
    states.append((robot.q_from_angles(theta), v_edge))
    active = 0
    for q, v in states:
        result = solve(qp, q, v, home_pose(robot), robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal", result.solver_status
        M, h = dynamics(robot, q, v)
        np.testing.assert_allclose(M @ result.a + h, result.tau, atol=1e-6)
        assert np.all(np.abs(result.tau) <= weak.tau_max)
        lo, hi = acceleration_bounds(weak, qp.settings, q, v)
        assert np.all(result.a >= lo - 1e-9) and np.all(result.a <= hi + 1e-9)
        active += np.any(np.abs(result.tau) > 0.99 * weak.tau_max) or np.any(result.a > hi - 1e-2 * np.abs(hi))
    assert active >= 2, "the check should see active limits"


def test_energy_bound_is_enforced_where_it_binds(robot, closed_loop):
    """The end effector tracks a target moving at 0.3 m/s along u; E_max allows 0.29 m/s: ½ m_u s⁺² ≤ E_max."""
    q = robot.q_home
    _, J, _, _ = ee_kinematics(robot, q, np.zeros(robot.nv))
    u = np.array([0.0, 1.0, 0.0])
    twist = np.concatenate([0.3 * u, np.zeros(3)])
    v = np.linalg.pinv(J) @ twist
    bound = ee_energy_bound(robot, q, v, u, 1.0)
    bound = dataclasses.replace(bound, e_max=0.5 * bound.m_u * 0.29**2)
    pose, J, ee_twist, _ = ee_kinematics(robot, q, v)
    result = solve(closed_loop, q, v, pose, q, v, bound, target_twist=ee_twist)
    assert result.status == "optimal", result.solver_status
    _, _, _, drift = ee_kinematics(robot, q, v)
    speed = u @ (J[:3] @ (v + result.a * closed_loop.settings.dt) + drift[:3] * closed_loop.settings.dt)
    energy = 0.5 * bound.m_u * speed**2
    assert energy <= bound.e_max + 1e-9
    assert energy > 0.99 * bound.e_max  # the bound is active: without it the speed would stay near 0.3 m/s
    free = solve(closed_loop, q, v, pose, q, v, None, target_twist=ee_twist)
    assert bound.predicted_speed(v, free.a, closed_loop.settings.dt) > 0.295


def test_a_fast_joint_near_its_limit_stops_inside_its_range():
    """The last joint of the LWR 4+ (rotor inertia on) at 3 rad/s, 0.15 rad from its limit, its posture target past
    it: the QP never falls back and the joint stops inside the range, integrated with Pinocchio's ABA. The 10 ms
    position bound alone asks for more deceleration than the joint's torque gives there (infeasible QP)."""
    robot = load_robot("lwr4plus")
    assert robot.model.armature[6] > 0
    settings = QPSettings(solver="clarabel", weight_pose=1e-9)  # the posture task drives: nothing else brakes
    qp = TorqueQP(robot, settings)
    data = robot.model.createData()
    theta = robot.angles(robot.q_home).copy()
    theta[6] = robot.q_max[6] - 0.15
    q, v = robot.q_from_angles(theta), np.eye(robot.nv)[6] * 3.0
    q_des = robot.q_from_angles(np.where(np.arange(robot.nv) == 6, robot.q_max[6] + 0.5, theta))
    pose = None
    peak = -np.inf
    for _ in range(400):
        pin.framesForwardKinematics(robot.model, data, q)
        pose = pose or data.oMf[robot.ee_frame_id].copy()
        result = solve(qp, q, v, pose, q_des, np.zeros(robot.nv))
        assert result.status == "optimal", result.solver_status
        a = pin.aba(robot.model, data, q, v, np.clip(result.tau, -robot.tau_max, robot.tau_max))
        q, v = pin.integrate(robot.model, q, v * settings.dt + 0.5 * a * settings.dt**2), v + a * settings.dt
        peak = max(peak, robot.angles(q)[6])
    assert peak <= robot.q_max[6] + 1e-6
