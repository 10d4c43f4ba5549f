"""Fixtures and independent references (straight Pinocchio, hand formulas) shared by the tests/test_control*.py files.

The generated (cvxpygen) solver used throughout is the energy-enabled problem's
(its energy rows are inactive when no bound is passed); one more, the default
problem's, is built to check that two coexist. Each is built once into the
cache (~15 s) and imported on later runs. Where a test needs settings that
would key yet another generated solver, it uses plain cvxpy.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.control import EnergyBound, QPError, QPSettings, TaskReference, TorqueQP
from mpc_mass.model.point_kinematics import symmetric_from_upper

ENERGY = QPSettings(energy_constraint=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot("lwr4plus")


@pytest.fixture(scope="module")
def generated_or_reason(robot):
    """(the QP with the generated solver, "") or (None, why cvxpygen cannot build it on this machine)."""
    try:
        return TorqueQP(robot, dataclasses.replace(ENERGY, solver="cvxpygen")), ""
    except QPError as exc:  # pragma: no cover - depends on the machine
        return None, f"cvxpygen solver cannot be generated on this machine: {exc}"


@pytest.fixture(scope="module")
def generated(generated_or_reason):
    """The QP with the generated solver, for the tests of that solver only: skipped, with the reason, where
    cvxpygen cannot build here (every other test uses `closed_loop`, which never skips)."""
    qp, reason = generated_or_reason
    if qp is None:  # pragma: no cover - depends on the machine
        pytest.skip(reason)
    return qp


@pytest.fixture(scope="module")
def closed_loop(robot, generated_or_reason):
    """The energy-enabled QP the closed-loop and limit tests run on: the generated solver where cvxpygen builds,
    else plain cvxpy + OSQP on the same problem (QPSettings(solver="osqp")), so these tests never skip."""
    qp, _ = generated_or_reason
    return qp if qp is not None else TorqueQP(robot, dataclasses.replace(ENERGY, solver="osqp"))


@pytest.fixture(scope="module")
def plain(robot):
    return TorqueQP(robot, dataclasses.replace(ENERGY, solver="clarabel"))


def solve(qp: TorqueQP, q, v, target: pin.SE3, q_des, v_des, energy: EnergyBound | None = None, **feed_forward):
    """Return `qp.solve` at (q, v) for the reference (target, q_des, v_des, feed-forward), the state from `qp`."""
    return qp.solve(qp.state(q, v), TaskReference(target, q_des, v_des, **feed_forward), energy)


def home_pose(robot) -> pin.SE3:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_home)
    return data.oMf[robot.ee_frame_id].copy()


def random_state(robot, rng, speed=0.5, spread=0.4):
    theta = robot.angles(robot.q_home) + rng.uniform(-spread, spread, robot.nv)
    return robot.q_from_angles(theta), rng.uniform(-speed, speed, robot.nv)


def nearby_pose(robot, q, rng, offset=0.01) -> pin.SE3:
    """Return the end-effector pose at q moved by up to `offset` m and rad: a small tracking error."""
    pose = ee_kinematics(robot, q, np.zeros(robot.nv))[0]
    return pose * pin.exp6(pin.Motion(rng.uniform(-offset, offset, 6)))


def dynamics(robot, q, v):
    """Return M (full) and h from Pinocchio, independently of the controller's state."""
    data = robot.model.createData()
    M = symmetric_from_upper(pin.crba(robot.model, data, q))
    return M, pin.nonLinearEffects(robot.model, data, q, v)


def ee_kinematics(robot, q, v):
    """Return (pose, J (6×nv), twist, J̇v) of the end effector, LOCAL_WORLD_ALIGNED, from Pinocchio."""
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    twist = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
    drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
    return data.oMf[fid].copy(), J, twist, drift


def pose_error(pose: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    """Return (position error m, orientation error rad)."""
    return (float(np.linalg.norm(target.translation - pose.translation)),
            float(np.linalg.norm(pin.log3(target.rotation @ pose.rotation.T))))


def acceleration_bounds(robot, settings, q, v):
    """Return (lo, hi) on a from the joint position (horizon T; stopping before the range at half the joint's own
    torque-limited deceleration, never more than all of it) and velocity limits, recomputed here (Pinocchio)."""
    theta, T, dt = robot.angles(q), settings.limit_horizon_steps * settings.dt, settings.dt
    M, h = dynamics(robot, q, v)
    cap = np.maximum(robot.tau_max - np.abs(h), 0.0) / np.diag(M)
    nxt = theta + v * dt
    stop_hi = (np.sqrt(2 * 0.5 * cap * np.maximum(robot.q_max - nxt, 0.0)) - v) / dt
    stop_lo = (-np.sqrt(2 * 0.5 * cap * np.maximum(nxt - robot.q_min, 0.0)) - v) / dt
    pos_lo = np.minimum(np.maximum(2 * (robot.q_min - theta - v * T) / T**2, stop_lo), cap)
    pos_hi = np.maximum(np.minimum(2 * (robot.q_max - theta - v * T) / T**2, stop_hi), -cap)
    return np.maximum(pos_lo, (-robot.v_max - v) / dt), np.minimum(pos_hi, (robot.v_max - v) / dt)


def ee_energy_bound(robot, q, v, u, e_max) -> EnergyBound:
    """Return the energy bound at the end-effector origin along u, with the Khatib reflected mass."""
    M, _ = dynamics(robot, q, v)
    _, J, _, drift = ee_kinematics(robot, q, v)
    u = np.asarray(u, dtype=float) / np.linalg.norm(u)
    m_u = 1.0 / (u @ J[:3] @ np.linalg.solve(M, J[:3].T) @ u)
    return EnergyBound(J_p=J[:3], drift=drift[:3], u=u, m_u=m_u, e_max=e_max)


def check_fallback(qp, robot, result, q, v):
    assert result.status == "fallback"
    assert np.all(np.isfinite(result.tau)) and np.all(np.abs(result.tau) <= qp.robot.tau_max)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    expected = np.clip(g - qp.settings.fallback_damping * v, -qp.robot.tau_max, qp.robot.tau_max)
    np.testing.assert_allclose(result.tau, expected, atol=1e-12)
