"""The null-space-reduced OCP and its dense SQP: IPOPT's optimum on the same NLP, plans re-checked with Pinocchio."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.kinematics import frame_pose
from mpc_mass.model.reflected_mass import point_jacobian, reflected_mass
from mpc_mass.ocp import OCPSettings
from mpc_mass.ocp.dense_sqp import DenseSQP, DenseSQPSettings
from mpc_mass.ocp.nullspace import NullspaceOCP

N = 10
U = np.array([0.3, 0.95, -0.1]) / np.linalg.norm([0.3, 0.95, -0.1])
SETTINGS = OCPSettings(horizon=N, dt=0.05, w_velocity=0.1)  # mpc_rti_fast.toml's OCP on a shorter horizon
E_LOOSE, E_TIGHT = 0.5, 0.002  # J: the energy rows inactive, and binding


@pytest.fixture(scope="module")
def fixture():
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    return robot, target, q0, NullspaceOCP(robot, SETTINGS)


def _params(ocp, target, q0, E):
    npts = len(ocp.points)
    return ocp.pack_params(q0, np.zeros(ocp.nv), target, np.tile(U, (N + 1, 1)), np.tile(U, (npts, N + 1, 1)),
                           np.full(npts, E))


def _ipopt(ocp, params, nbar):
    nlp = ocp.nlp()
    solver = ca.nlpsol("ref", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                                             "ipopt.tol": 1e-11, "ipopt.constr_viol_tol": 1e-11,
                                             "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": 3000})
    lbg, ubg = ocp.nlp_bounds(params)
    sol = solver(x0=np.zeros(N), p=np.r_[params, nbar], lbg=lbg, ubg=ubg)
    assert solver.stats()["success"], solver.stats()["return_status"]
    objective = ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])
    return np.array(sol["x"]).ravel(), float(sol["f"]), objective


@pytest.fixture(scope="module", params=[E_LOOSE, E_TIGHT], ids=["energy-inactive", "energy-binding"])
def solved(fixture, request):
    robot, target, q0, ocp = fixture
    params = _params(ocp, target, q0, request.param)
    theta0 = robot.angles(q0)
    nbar = ocp.reference_direction(theta0)
    sqp = DenseSQP(ocp, DenseSQPSettings(max_iter=400, tol=1e-10))
    result = sqp.solve(params, np.tile(theta0, (N + 1, 1)), np.zeros(N), nbar)
    return request.param, params, nbar, result, _ipopt(ocp, params, nbar)


@pytest.mark.slow
def test_sqp_reaches_the_optimum_of_ipopt_on_the_same_nlp(solved):
    _, params, nbar, result, (z_ref, f_ref, objective) = solved
    assert result.success and result.status == "Solve_Succeeded", result.status
    f_sqp = float(objective(result.z, np.r_[params, nbar]))
    assert f_sqp == pytest.approx(f_ref, rel=1e-7)
    np.testing.assert_allclose(result.z, z_ref, atol=1e-4)
    assert result.cost == pytest.approx(f_sqp, rel=1e-8)  # the QP model's cost is the NLP's at a converged point


@pytest.mark.slow
def test_the_energy_fixture_binds(fixture, solved):
    """The tight fixture has an active energy row (so the test above checks the energy rows' derivatives)."""
    robot, _, q0, ocp = fixture
    E, params, nbar, result, _ = solved
    nlp = ocp.nlp()
    g = ca.Function("g", [nlp["x"], nlp["p"]], [nlp["g"]])(result.z, np.r_[params, nbar])
    energy = np.array(g).ravel()[-(N - 1) * len(ocp.points):]
    assert (np.max(energy) > -1e-6) == (E == E_TIGHT)


def test_plan_satisfies_every_constraint_rechecked_with_pinocchio(fixture, solved):
    robot, target, q0, ocp = fixture
    E, _, _, result, _ = solved
    model, data, dt = robot.model, robot.model.createData(), SETTINGS.dt
    theta, V = result.theta, result.V
    np.testing.assert_allclose(theta[0], robot.angles(q0), atol=1e-12)
    assert np.all(theta >= robot.q_min - 1e-9) and np.all(theta <= robot.q_max + 1e-9)
    assert np.all(np.abs(V) <= robot.v_max + 1e-9)
    acc = np.diff(np.vstack([np.zeros(robot.nv), V]), axis=0) / dt
    assert np.all(np.abs(acc) <= SETTINGS.a_max + 1e-6)
    for k in range(1, N + 1):
        q = robot.q_from_angles(theta[k])
        M = frame_pose(robot, q)  # the pose is kept by construction (to second order in the step): the band
        assert np.max(np.abs(M.translation - target.translation)) <= SETTINGS.position_tol
        assert np.linalg.norm(pin.log3(target.rotation.T @ M.rotation)) <= SETTINGS.orientation_tol
        assert np.all(np.abs(pin.rnea(model, data, q, np.zeros(robot.nv), np.zeros(robot.nv))) <= robot.tau_max)
        if k < N:
            tau = pin.rnea(model, data, q, V[k], acc[k])  # the full torque, velocity and acceleration included
            assert np.all(np.abs(tau) <= robot.tau_max)
            for frame in ocp.points:
                m = reflected_mass(robot, q, U, frame=frame)
                speed = float(U @ point_jacobian(robot, q, frame)[:3] @ V[k])
                assert 0.5 * m * speed**2 <= E * (1 + 1e-6) + 1e-12


def test_condensed_sensitivities_match_finite_differences_of_the_rollout(fixture):
    robot, target, q0, ocp = fixture
    params = _params(ocp, target, q0, E_LOOSE)
    theta0 = robot.angles(q0)
    nbar = ocp.reference_direction(theta0)
    nlp = ocp.nlp()
    states = ca.Function("states", [nlp["x"], nlp["p"]], [nlp["g"][:N * ocp.nv]])  # θ_1..θ_N by the rollout

    def rollout(z):
        return np.r_[theta0, np.array(states(z, np.r_[params, nbar])).ravel()].reshape(N + 1, ocp.nv)

    z = np.linspace(0.3, -0.2, N)
    theta = rollout(z)
    lin = ocp.linearise(theta, z, params, nbar, rho=2.0)
    assert lin.gap < 1e-12  # linearised along its own rollout: no gaps
    h = 1e-6
    for j in range(N):
        dz = np.zeros(N)
        dz[j] = h
        fd = (rollout(z + dz) - rollout(z - dz)) / (2 * h)
        np.testing.assert_allclose(lin.S[:, :, j], fd, atol=1e-6)


def test_rti_steps_from_their_own_output_reach_the_optimum(fixture, solved):
    robot, _, q0, ocp = fixture
    _, params, nbar, result, _ = solved
    rti = DenseSQP(ocp, DenseSQPSettings(max_iter=1))
    theta, z = np.tile(robot.angles(q0), (N + 1, 1)), np.zeros(N)
    for _ in range(400):
        step = rti.solve(params, theta, z, nbar)
        assert step.success and step.iterations == 1
        theta, z = step.theta, step.z
    np.testing.assert_allclose(z, result.z, atol=1e-6)


def test_bad_robots_and_settings_are_refused_with_the_reason(fixture):
    with pytest.raises(ValueError, match="7 DoF"):
        NullspaceOCP(load_robot("ur5"), SETTINGS)
    with pytest.raises(ValueError, match="pose must be 'band'"):
        NullspaceOCP(fixture[0], OCPSettings(horizon=N, dt=0.05, pose="equality"))
    with pytest.raises(ValueError, match="daqp"):
        DenseSQPSettings(qpsol="osqp")


def test_condensing_keeps_the_causal_sparsity_of_the_sensitivities(fixture):
    """State k depends on the controls z_0..z_{k-1} only: the condensed ∂θ/∂δz is block lower-triangular by
    structure (nv (1 + 2 + … + N) entries, the rest structural zeros, so CasADi's products skip them), and the
    finite differences of the rollout above agree that the skipped entries are zeros."""
    _, _, _, ocp = fixture
    S = ocp.linearisation.sparsity_out("S")
    assert S.shape == ((N + 1) * ocp.nv, N) and S.nnz() == ocp.nv * N * (N + 1) // 2
    rows, cols = S.get_triplet()
    assert all(col < row // ocp.nv for row, col in zip(rows, cols))


def test_soft_kinematic_rows_keep_the_hard_answer_where_it_exists(fixture, solved):
    """Where the hard rows are feasible the exact L1 penalty changes nothing: IPOPT's optimum, zero slacks."""
    robot, _, q0, ocp = fixture
    _, params, nbar, hard, (z_ref, _, _) = solved
    soft = DenseSQP(ocp, DenseSQPSettings(max_iter=400, tol=1e-10, soft_kinematics=1e3)).solve(
        params, np.tile(robot.angles(q0), (N + 1, 1)), np.zeros(N), nbar)
    assert soft.success and soft.status == "Solve_Succeeded", soft.status
    np.testing.assert_allclose(soft.z, z_ref, atol=1e-4)
    np.testing.assert_allclose(soft.z, hard.z, atol=1e-6)
    np.testing.assert_allclose(soft.slack, 0.0, atol=1e-7)


@pytest.mark.parametrize("speed", [1.5, -1.5])  # the rows' upper sides bind, then their lower sides
def test_soft_kinematic_rows_give_a_plan_where_the_hard_ones_are_infeasible(fixture, speed):
    """Measured at ±1.5 rad/s on every joint, the arm cannot reach the plan's next interval within a_max: the hard QP
    fails; the soft one converges, its acceleration slack is the plan's largest excess over a_max recomputed from
    the returned states, its velocities are within v_max and its velocity slack is zero."""
    robot, target, q0, ocp = fixture
    v_m = np.full(ocp.nv, speed)
    npts = len(ocp.points)
    params = ocp.pack_params(q0, v_m, target, np.tile(U, (N + 1, 1)), np.tile(U, (npts, N + 1, 1)),
                             np.full(npts, E_LOOSE))
    theta0 = robot.angles(q0)
    nbar = ocp.reference_direction(theta0)
    guess = (params, np.tile(theta0, (N + 1, 1)), np.zeros(N), nbar)
    hard = DenseSQP(ocp, DenseSQPSettings(max_iter=400, tol=1e-10)).solve(*guess)
    assert not hard.success and hard.status.startswith("QP failed")
    soft = DenseSQP(ocp, DenseSQPSettings(max_iter=400, tol=1e-10, soft_kinematics=1e3)).solve(*guess)
    assert soft.success and soft.status == "Solve_Succeeded", soft.status
    acc = np.diff(np.vstack([v_m, soft.V]), axis=0) / SETTINGS.dt
    excess = np.max(np.abs(acc)) - SETTINGS.a_max
    assert excess > 1.0 and soft.slack[1] == pytest.approx(excess, abs=1e-6)
    assert np.all(np.abs(soft.V) <= robot.v_max + 1e-9) and soft.slack[0] == pytest.approx(0.0, abs=1e-7)
