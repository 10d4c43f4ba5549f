"""The shared torque QP: its answers re-checked with Pinocchio outside the solver, closed loop, energy, fallback.

The generated (cvxpygen) solver used throughout is the energy-enabled problem's
(its energy rows are inactive when no bound is passed); one more, the default
problem's, is built to check that two coexist. Each is built once into the
cache (~15 s) and imported on later runs. Where a test needs settings that
would key yet another generated solver, it uses plain cvxpy.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest

import mpc_mass.control as control
from mpc_mass import load_robot
from mpc_mass.control import EnergyBound, QPError, QPSettings, TorqueQP

ENERGY = QPSettings(energy_constraint=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot("lwr4plus")


@pytest.fixture(scope="module")
def generated(robot):
    """The QP with the generated solver; skipped, with the reason, only where cvxpygen cannot build here."""
    try:
        return TorqueQP(robot, dataclasses.replace(ENERGY, solver="cvxpygen"))
    except QPError as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"cvxpygen solver cannot be generated on this machine: {exc}")


@pytest.fixture(scope="module")
def plain(robot):
    return TorqueQP(robot, dataclasses.replace(ENERGY, solver="clarabel"))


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
    M = pin.crba(robot.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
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
    """Return (lo, hi) on a from the joint position (horizon T) and velocity limits, recomputed here."""
    theta, T, dt = robot.angles(q), settings.limit_horizon_steps * settings.dt, settings.dt
    lo = np.maximum(2 * (robot.q_min - theta - v * T) / T**2, (-robot.v_max - v) / dt)
    hi = np.minimum(2 * (robot.q_max - theta - v * T) / T**2, (robot.v_max - v) / dt)
    return lo, hi


def ee_energy_bound(robot, q, v, u, e_max) -> EnergyBound:
    """Return the energy bound at the end-effector origin along u, with the Khatib reflected mass."""
    M, _ = dynamics(robot, q, v)
    _, J, _, drift = ee_kinematics(robot, q, v)
    u = np.asarray(u, dtype=float) / np.linalg.norm(u)
    m_u = 1.0 / (u @ J[:3] @ np.linalg.solve(M, J[:3].T) @ u)
    return EnergyBound(J_p=J[:3], drift=drift[:3], u=u, m_u=m_u, e_max=e_max)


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


def test_problem_is_dpp_and_a_qp(robot):
    for settings in (QPSettings(solver="osqp"), dataclasses.replace(ENERGY, solver="osqp")):
        problem = TorqueQP(robot, settings).qp.problem
        assert problem.is_dpp() and problem.is_qp()


def test_energy_bound_without_energy_rows_is_a_usage_error(robot):
    qp = TorqueQP(robot, QPSettings(solver="clarabel"))
    bound = ee_energy_bound(robot, robot.q_home, np.zeros(robot.nv), [1, 0, 0], 1.0)
    with pytest.raises(ValueError, match="energy_constraint=True"):
        qp.solve(robot.q_home, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv), bound)


# -------------------------------------------------------------------------------- answers, re-checked


def test_solution_satisfies_dynamics_and_limits(robot, generated):
    """M a + h = τ (Pinocchio, 1e-6), |τ| ≤ tau_max, a inside the joint-limit bounds; some limit active."""
    weak = dataclasses.replace(robot, tau_max=0.6 * robot.tau_max)  # same problem structure, tighter torques
    qp = TorqueQP(weak, generated.settings)
    rng = np.random.default_rng(1)
    states = [random_state(robot, rng, speed=1.5) for _ in range(20)]
    theta = robot.angles(robot.q_home).copy()
    theta[1] = robot.q_max[1] - 0.01  # moving into the shoulder limit: the position bound binds
    v_edge = np.zeros(robot.nv)
    v_edge[1] = 1.5
    states.append((robot.q_from_angles(theta), v_edge))
    active = 0
    for q, v in states:
        result = qp.solve(q, v, home_pose(robot), robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal", result.solver_status
        M, h = dynamics(robot, q, v)
        np.testing.assert_allclose(M @ result.a + h, result.tau, atol=1e-6)
        assert np.all(np.abs(result.tau) <= weak.tau_max)
        lo, hi = acceleration_bounds(robot, qp.settings, q, v)
        assert np.all(result.a >= lo - 1e-9) and np.all(result.a <= hi + 1e-9)
        active += np.any(np.abs(result.tau) > 0.99 * weak.tau_max) or np.any(result.a > hi - 1e-2 * np.abs(hi))
    assert active >= 2, "the check should see active limits"


def test_pose_task_acceleration_is_realised(robot):
    """Posture weight 0, no active limit: J a + J̇v equals ẍ* = kp e + kd (0 − ẋ), world axes, to 1e-6."""
    settings = QPSettings(weight_posture=0.0, weight_torque=0.0, solver="clarabel")
    qp = TorqueQP(robot, settings)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, v = random_state(robot, rng, speed=0.2)
        target = nearby_pose(robot, q, rng)
        result = qp.solve(q, v, target, robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal"
        assert np.all(np.abs(result.tau) < 0.9 * robot.tau_max)  # no active limit
        pose, J, twist, drift = ee_kinematics(robot, q, v)
        e = np.concatenate([target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)])
        kp = np.repeat([settings.kp_pos, settings.kp_rot], 3)
        kd = np.repeat([settings.kd_pos, settings.kd_rot], 3)
        np.testing.assert_allclose(J @ result.a + drift, kp * e - kd * twist, atol=1e-6)


def test_closed_loop_holds_the_home_pose(robot, generated):
    """1 kHz, ABA + semi-implicit Euler, 0.8 s from a velocity kick: pose error < 1 mm and 0.01 rad."""
    model, data, dt = robot.model, robot.model.createData(), generated.settings.dt
    target = home_pose(robot)
    q, v = robot.q_home.copy(), np.random.default_rng(3).uniform(-0.3, 0.3, robot.nv)
    worst = 0.0
    for _ in range(800):
        result = generated.solve(q, v, target, robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal", result.solver_status
        v = v + dt * pin.aba(model, data, q, v, result.tau)
        q = pin.integrate(model, q, v * dt)
        ee_error = pose_error(ee_kinematics(robot, q, v)[0], target)
        worst = max(worst, ee_error[0])
    assert worst > 2e-3  # the kick did move the end effector
    assert ee_error[0] < 1e-3 and ee_error[1] < 1e-2


def test_energy_bound_is_enforced_where_it_binds(robot, generated):
    """The end effector tracks a target moving at 0.3 m/s along u; E_max allows 0.29 m/s: ½ m_u s⁺² ≤ E_max."""
    q = robot.q_home
    _, J, _, _ = ee_kinematics(robot, q, np.zeros(robot.nv))
    u = np.array([0.0, 1.0, 0.0])
    twist = np.concatenate([0.3 * u, np.zeros(3)])
    v = np.linalg.pinv(J) @ twist
    bound = ee_energy_bound(robot, q, v, u, 1.0)
    bound = dataclasses.replace(bound, e_max=0.5 * bound.m_u * 0.29**2)
    pose, J, ee_twist, _ = ee_kinematics(robot, q, v)
    result = generated.solve(q, v, pose, q, v, bound, target_twist=ee_twist)
    assert result.status == "optimal", result.solver_status
    _, _, _, drift = ee_kinematics(robot, q, v)
    speed = u @ (J[:3] @ (v + result.a * generated.settings.dt) + drift[:3] * generated.settings.dt)
    energy = 0.5 * bound.m_u * speed**2
    assert energy <= bound.e_max + 1e-9
    assert energy > 0.99 * bound.e_max  # the bound is active: without it the speed would stay near 0.3 m/s
    free = generated.solve(q, v, pose, q, v, None, target_twist=ee_twist)
    assert bound.predicted_speed(v, free.a, generated.settings.dt) > 0.295


# -------------------------------------------------------------------------------------------- fallback


def check_fallback(qp, robot, result, q, v):
    assert result.status == "fallback"
    assert np.all(np.isfinite(result.tau)) and np.all(np.abs(result.tau) <= qp.robot.tau_max)
    g = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q)
    expected = np.clip(g - qp.settings.fallback_damping * v, -qp.robot.tau_max, qp.robot.tau_max)
    np.testing.assert_allclose(result.tau, expected, atol=1e-12)


def test_conflicting_energy_bound_falls_back(robot, generated):
    """Moving at 0.5 m/s toward the human with E_max = 0: stopping in one tick exceeds the torques."""
    q = robot.q_home
    _, J, _, _ = ee_kinematics(robot, q, np.zeros(robot.nv))
    v = np.linalg.pinv(J) @ np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    bound = ee_energy_bound(robot, q, v, [0.0, 1.0, 0.0], 0.0)
    result = generated.solve(q, v, home_pose(robot), q, np.zeros(robot.nv), bound)
    check_fallback(generated, robot, result, q, v)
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
    check_fallback(qp, robot, qp.solve(q, v, home_pose(robot), robot.q_home, np.zeros(robot.nv)), q, v)


def test_non_finite_state_falls_back_without_raising(robot, generated):
    q = robot.q_home.copy()
    q[2] = np.nan
    result = generated.solve(q, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv))
    assert result.status == "fallback" and np.all(np.isfinite(result.tau))


# -------------------------------------------------------------------------------------------- backends


def test_generated_and_plain_solvers_agree(robot, generated, plain):
    """Same a, τ (1e-5) from the generated solver, its documented CPG route and plain cvxpy (Clarabel)."""
    rng = np.random.default_rng(4)
    for k in range(10):
        q, v = random_state(robot, rng)
        target = nearby_pose(robot, q, rng)
        q_des = robot.q_from_angles(robot.angles(robot.q_home) + rng.uniform(-0.3, 0.3, robot.nv))
        bound = ee_energy_bound(robot, q, v, rng.normal(size=3), 0.5) if k % 2 else None
        fast = generated.solve(q, v, target, q_des, np.zeros(robot.nv), bound)
        ref = plain.solve(q, v, target, q_des, np.zeros(robot.nv), bound)
        assert fast.status == ref.status == "optimal", (fast.solver_status, ref.solver_status)
        np.testing.assert_allclose(fast.a, ref.a, atol=1e-5)
        np.testing.assert_allclose(fast.tau, ref.tau, atol=1e-5)
        tick = generated.prepare(q, v, target, q_des, np.zeros(robot.nv), bound)
        x, status = generated._backend.solve_documented(tick.values)
        assert status == "solved"
        np.testing.assert_allclose(x[: robot.nv], ref.a, atol=1e-5)


def test_generated_solver_is_cached(robot, generated):
    assert generated.backend == "cvxpygen-osqp"
    folder = generated._backend.folder
    assert folder.parent == control.cache_dir() and folder.name.startswith("qp_")
    before = sorted(p.name for p in control.cache_dir().glob("qp_*"))
    stamp = (folder / "cpg_solver.py").stat().st_mtime_ns
    again = TorqueQP(robot, generated.settings)
    assert again.backend == "cvxpygen-osqp" and again._backend.folder == folder
    # cached: nothing regenerated, no new solver folder
    assert sorted(p.name for p in control.cache_dir().glob("qp_*")) == before
    assert (folder / "cpg_solver.py").stat().st_mtime_ns == stamp


def test_auto_falls_back_to_plain_osqp_when_generation_fails(robot, monkeypatch):
    def broken(*args, **kwargs):
        raise ImportError("no cvxpygen here")

    monkeypatch.setattr(control, "load_generated", broken)
    with pytest.warns(RuntimeWarning, match="no cvxpygen here"):
        qp = TorqueQP(robot, QPSettings(solver="auto"))
    assert qp.backend == "cvxpy-osqp"
    result = qp.solve(robot.q_home, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv))
    assert result.status == "optimal" and result.backend == "cvxpy-osqp"
    with pytest.raises(QPError, match="no cvxpygen here"):
        TorqueQP(robot, QPSettings(solver="cvxpygen"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        TorqueQP(robot, QPSettings(solver="osqp"))  # an explicit plain solver never warns


def test_two_generated_solvers_coexist_in_one_process(robot, generated):
    """The default problem (no energy rows) and the energy one: two generated modules, both usable."""
    default = TorqueQP(robot, QPSettings(solver="cvxpygen"))
    assert default.qp.structure_key() != generated.qp.structure_key()
    for qp in (default, generated):
        result = qp.solve(robot.q_home, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal" and result.backend == "cvxpygen-osqp"
        np.testing.assert_allclose(result.a, 0.0, atol=1e-4)  # at rest on target: (nearly) hold still
