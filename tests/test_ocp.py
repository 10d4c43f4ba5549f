"""The MPC's OCP on its own: every solver on the same fixtures, constraints re-checked with Pinocchio."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.kinematics import frame_pose
from mpc_mass.model.oracle import Oracle
from mpc_mass.model.reflected_mass import inverse_apparent_mass, point_jacobian, reflected_mass
from mpc_mass.ocp import (
    MultipleShooting,
    OCPSettings,
    OCPSolver,
    PostureCost,
    ReflectedMassOCP,
    SolverSettings,
    reflected_mass_problem,
)

N = 10
U = np.array([0.3, 0.95, -0.1]) / np.linalg.norm([0.3, 0.95, -0.1])
SOLVERS = {
    "ipopt-gn-compiled": SolverSettings(solver="ipopt", hessian="gauss-newton", compiled=True, max_iter=200, tol=1e-9),
    "ipopt-exact-vm": SolverSettings(solver="ipopt", hessian="exact", compiled=False, max_iter=200, tol=1e-9),
    "fatrop-exact-vm": SolverSettings(solver="fatrop", hessian="exact", compiled=False, max_iter=200, tol=1e-9),
    "sqp-gn-compiled": SolverSettings(solver="sqp_rti", hessian="gauss-newton", compiled=True, max_iter=200, tol=1e-9),
}


@pytest.fixture(scope="module")
def lwr():
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    return robot, target, q0


def _problem(ocp: ReflectedMassOCP, target, q0, v0=None, E=0.5):
    v0 = np.zeros(ocp.robot.nv) if v0 is None else v0
    npts = len(ocp.points)
    params = ocp.pack_params(q0, v0, target, np.tile(U, (N + 1, 1)), np.tile(U, (npts, N + 1, 1)), np.full(npts, E))
    lbw, ubw = ocp.bounds(q0, v0)
    return params, lbw, ubw, ocp.initial_guess(q0, v0)


@pytest.fixture(scope="module")
def solutions(lwr):
    robot, target, q0 = lwr
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N))
    params, lbw, ubw, w0 = _problem(ocp, target, q0)
    out = {}
    for name, settings in SOLVERS.items():
        solver = OCPSolver(ocp, settings)
        out[name] = (solver, solver.solve(params, lbw, ubw, w0))
    return ocp, params, lbw, ubw, w0, out


def _check_plan(ocp: ReflectedMassOCP, target, w, E_max: float, u=U, tol=1e-6):
    """Re-check every constraint of a plan with Pinocchio numerics (independent of the CasADi transcription)."""
    robot, st = ocp.robot, ocp.settings
    model, data = robot.model, robot.model.createData()
    theta, v, a = ocp.trajectory(w)
    assert np.all(theta >= robot.q_min - tol) and np.all(theta <= robot.q_max + tol)
    assert np.all(np.abs(v) <= robot.v_max + tol) and np.all(np.abs(a) <= st.a_max + tol)
    for k in range(1, N + 1):  # dynamics: exact double integrator
        np.testing.assert_allclose(theta[k], theta[k - 1] + v[k - 1] * st.dt + 0.5 * a[k - 1] * st.dt**2, atol=1e-8)
        np.testing.assert_allclose(v[k], v[k - 1] + a[k - 1] * st.dt, atol=1e-8)
    for k in range(N + 1):
        q = robot.q_from_angles(theta[k])
        if k >= 1:  # pose band
            M = frame_pose(robot, q)
            assert np.max(np.abs(M.translation - target.translation)) <= st.position_tol + tol
            assert np.linalg.norm(pin.log3(target.rotation.T @ M.rotation)) <= np.sqrt(3) * st.orientation_tol + tol
        if k < N:  # torques by Pinocchio's RNEA
            assert np.all(np.abs(pin.rnea(model, data, q, v[k], a[k])) <= robot.tau_max + 1e-4)
        if k >= 1:  # ISO/TS 15066 energy with the numeric reflected mass, at every energy point
            for frame in ocp.points:
                m = reflected_mass(robot, q, u, frame=frame)
                speed = float(u @ point_jacobian(robot, q, frame)[:3] @ v[k])
                assert 0.5 * m * speed**2 <= E_max * (1 + 1e-6) + 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SOLVERS))
def test_every_solver_returns_a_plan_satisfying_every_constraint(solutions, lwr, name):
    ocp, params, lbw, ubw, _, out = solutions
    solver, result = out[name]
    assert result.success, result.status
    _check_plan(ocp, lwr[1], result.w, E_max=0.5)
    assert solver.constraint_violation(result.w, params, lbw, ubw) < 1e-6


@pytest.mark.slow
def test_every_solver_reaches_the_same_optimum(solutions):
    costs = {name: result.f for name, (_, result) in solutions[-1].items()}
    ref = costs["ipopt-exact-vm"]
    for f in costs.values():
        assert f == pytest.approx(ref, rel=1e-6), costs


def test_plan_lowers_reflected_mass_but_never_below_the_oracle(solutions, lwr):
    robot, target, q0 = lwr
    ocp, *_, out = solutions
    theta, _, _ = ocp.trajectory(out["ipopt-exact-vm"][1].w)
    m_now = reflected_mass(robot, q0, U)
    oracle = Oracle(robot, n_starts=6).minimize(target, U, [q0]).m_u
    for k in range(1, N + 1):
        m_k = reflected_mass(robot, robot.q_from_angles(theta[k]), U)
        assert oracle - 1e-6 <= m_k <= m_now + 1e-9
    assert reflected_mass(robot, robot.q_from_angles(theta[-1]), U) < m_now - 1e-4  # it does move downhill


@pytest.mark.slow
def test_without_the_mass_term_the_posture_is_kept(lwr):
    robot, target, q0 = lwr
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N, w_mass=0.0))
    params, lbw, ubw, w0 = _problem(ocp, target, q0)
    result = OCPSolver(ocp, SOLVERS["ipopt-exact-vm"]).solve(params, lbw, ubw, w0)
    assert result.success
    theta, v, a = ocp.trajectory(result.w)
    np.testing.assert_allclose(theta, np.tile(robot.angles(q0), (N + 1, 1)), atol=1e-7)
    np.testing.assert_allclose(v, 0.0, atol=1e-7)


def test_warm_start_reaches_the_cold_optimum(solutions):
    ocp, params, lbw, ubw, w0, out = solutions
    for name in ("ipopt-gn-compiled", "sqp-gn-compiled"):
        solver, cold = out[name]
        warm = solver.solve(params, lbw, ubw, cold.w + 1e-4, cold.lam_g, cold.lam_x)
        assert warm.success and warm.f == pytest.approx(cold.f, rel=1e-8)
        assert warm.iterations <= cold.iterations


@pytest.mark.slow
def test_an_active_energy_bound_is_respected(lwr):
    """A tight ISO limit (1e-5 J) binds at the elbow while the posture reconfigures; re-checked numerically."""
    robot, target, q0 = lwr
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N))
    params, lbw, ubw, w0 = _problem(ocp, target, q0, E=1e-5)
    free = ReflectedMassOCP(robot, OCPSettings(horizon=N, energy_limits=False))
    pf, lf, uf, wf = _problem(free, target, q0)
    unconstrained = OCPSolver(free, SOLVERS["ipopt-exact-vm"]).solve(pf, lf, uf, wf)
    result = OCPSolver(ocp, SOLVERS["ipopt-exact-vm"]).solve(params, lbw, ubw, w0)
    assert result.success
    _check_plan(ocp, target, result.w, E_max=1e-5)
    # it binds exactly: the plan's largest E / E_max, recomputed with Pinocchio, is 1 (a row made stricter fails)
    theta_c, v_c, _ = ocp.trajectory(result.w)
    planned = [0.5 * reflected_mass(robot, robot.q_from_angles(theta_c[k]), U, frame=frame)
               * float(U @ point_jacobian(robot, robot.q_from_angles(theta_c[k]), frame)[:3] @ v_c[k]) ** 2
               for k in range(1, N + 1) for frame in ocp.points]
    assert max(planned) / 1e-5 == pytest.approx(1.0, abs=1e-6)
    # the bound is active: without it the plan moves faster toward the human than 1e-5 J allows
    theta, v, _ = free.trajectory(unconstrained.w)
    elbow = ocp.points[-1]
    energies = [0.5 * reflected_mass(robot, robot.q_from_angles(theta[k]), U, frame=elbow)
                * float(U @ point_jacobian(robot, robot.q_from_angles(theta[k]), elbow)[:3] @ v[k]) ** 2
                for k in range(1, N + 1)]
    assert max(energies) > 1e-5
    assert result.f > unconstrained.f


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ipopt-gn-compiled", "sqp-gn-compiled", "fatrop-exact-vm"])
def test_infeasible_requests_are_reported_not_raised(lwr, name):
    robot, target, q0 = lwr
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N))
    solver = OCPSolver(ocp, SOLVERS[name])
    far = pin.SE3(target.rotation, target.translation + np.array([2.0, 0.0, 0.0]))  # out of reach
    params, lbw, ubw, w0 = _problem(ocp, far, q0)
    result = solver.solve(params, lbw, ubw, w0)
    assert not result.success or solver.constraint_violation(result.w, params, lbw, ubw) > 1e-3
    # a velocity limit tighter than the current state: x₀ violates its own bounds
    tight = dataclasses.replace(robot, v_max=np.full(robot.nv, 0.01))
    ocp_t = ReflectedMassOCP(tight, OCPSettings(horizon=N))
    params, lbw, ubw, w0 = _problem(ocp_t, target, q0, v0=np.full(robot.nv, 0.5))
    result = OCPSolver(ocp_t, SOLVERS[name]).solve(params, lbw, ubw, w0)
    assert not result.success


def test_inverse_apparent_mass_matches_between_paths(lwr):
    """The energy margin's Λ⁻¹ (symbolic, Lᵀ D L) equals the numeric one at the elbow point."""
    robot, _, q0 = lwr
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N))
    elbow = ocp.points[-1]
    f = ca.Function("lam", [ocp.sym.q], [ocp.sym.inverse_apparent_mass_expr(elbow)])
    np.testing.assert_allclose(np.array(f(q0)), inverse_apparent_mass(robot, q0, elbow), rtol=1e-10)


def _hand_written_gauss_newton_diagonal(ocp: ReflectedMassOCP, q_regularization: float) -> np.ndarray:
    """The Hessian diagonal the OCP used to write by hand (band/equality pose: no slack)."""
    st, L, nv = ocp.settings, ocp.layout, ocp.robot.nv
    diag = np.zeros(L.n_w)
    for k in range(L.N + 1):
        x = L.x(k)
        diag[x.start:x.start + nv] = q_regularization if k >= 1 else 0.0
        diag[x.start + nv:x.stop] = 2 * st.w_velocity * (k >= 1) + (2 * st.w_terminal_velocity if k == L.N else 0.0)
        if k < L.N:
            diag[L.control(k)] = 2 * st.w_acceleration
    return np.maximum(diag, 1e-9)


def test_generic_gauss_newton_hessian_is_that_of_the_squared_residuals(lwr):
    """Equal to the former hand-written matrix, and to ca.hessian of the cost without m_u plus ρ_q I on θ_k, k ≥ 1."""
    robot, target, q0 = lwr
    rho = 2.0
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N, w_velocity=0.1))
    params, *_ = _problem(ocp, target, q0)
    rng = np.random.default_rng(3)
    w = ocp.initial_guess(q0, np.zeros(robot.nv)) + 0.1 * rng.standard_normal(ocp.layout.n_w)
    H = np.array(ocp.gauss_newton_hessian(rho)(w, params, 1.0, np.zeros(ocp.n_g)))
    np.testing.assert_array_equal(H, np.diag(_hand_written_gauss_newton_diagonal(ocp, rho)))
    # independently: the exact Hessian of the cost with the mass term removed (every other term a sum of squares)
    for pose in ("band", "slack"):
        free = ReflectedMassOCP(robot, OCPSettings(horizon=N, w_mass=0.0, pose=pose, w_velocity=0.1))
        nlp = free.build_nlp(compiled=False)
        exact = ca.Function("h", [nlp["x"], nlp["p"]], [ca.hessian(nlp["f"], nlp["x"])[0]])
        wf = free.initial_guess(q0, np.zeros(robot.nv)) + 0.1 * rng.standard_normal(free.layout.n_w)
        pf = _problem(free, target, q0)[0]
        prox = np.zeros(free.layout.n_w)
        for k in range(1, N + 1):
            prox[free.layout.x(k).start:free.layout.x(k).start + robot.nv] = rho
        expected = np.array(exact(wf, pf)) + np.diag(prox)
        expected[np.diag_indices_from(expected)] = np.maximum(np.diag(expected), 1e-9)
        np.testing.assert_allclose(np.array(free.gauss_newton_hessian(rho)(wf, pf, 1.0, np.zeros(free.n_g))),
                                   expected, rtol=1e-14, atol=0)


@pytest.mark.parametrize("settings", [OCPSettings(horizon=N), OCPSettings(horizon=3, pose="slack", torque_limits=False),
                                      OCPSettings(horizon=4, energy_limits=False, pose="equality")])
def test_derived_constraint_count_is_the_nlp_size(lwr, settings):
    ocp = ReflectedMassOCP(lwr[0], settings)
    nlp = ocp.build_nlp(compiled=False)
    assert ocp.n_g == nlp["g"].numel() == len(nlp["lbg"]) == len(nlp["ubg"]) == len(nlp["equality"])


def test_logged_cost_terms_sum_to_the_objective(solutions):
    ocp, params, *_, out = solutions
    for name, (_solver, result) in out.items():
        assert set(result.costs) == {"acceleration", "mass", "velocity", "terminal_velocity"}, name
        assert sum(result.costs.values()) == pytest.approx(result.f, rel=1e-12, abs=1e-14), (name, result.costs)
        assert result.costs["mass"] > 0


@pytest.mark.slow
def test_adding_a_cost_term_is_one_entry(lwr):
    """One `add_cost` line: the objective, the Gauss–Newton Hessian and the logged costs follow; g is unchanged."""
    robot, target, q0 = lwr
    settings = OCPSettings(horizon=N)
    ocp = ReflectedMassOCP(robot, settings)
    problem = reflected_mass_problem(robot, settings)
    problem.add_cost("posture", PostureCost(), weight=0.5)
    extended = MultipleShooting(problem)
    L, zeros = ocp.layout, np.zeros(ocp.n_g)
    assert extended.n_g == ocp.n_g
    H = np.array(extended.gauss_newton_hessian(2.0)(np.zeros(L.n_w), np.zeros(ocp.n_params), 1.0, zeros))
    base = np.array(ocp.gauss_newton_hessian(2.0)(np.zeros(L.n_w), np.zeros(ocp.n_params), 1.0, zeros))
    added = np.zeros(L.n_w)
    for k in range(1, N + 1):
        added[L.x(k).start:L.x(k).start + robot.nv] = 2 * 0.5
    np.testing.assert_array_equal(np.diag(H), np.diag(base) + added)
    params, lbw, ubw, w0 = _problem(ocp, target, q0)
    w = w0 + 0.01
    value = {}
    for name, transcription in (("base", ocp), ("extended", extended)):
        nlp = transcription.build_nlp(compiled=False)
        value[name] = float(ca.Function("f", [nlp["x"], nlp["p"]], [nlp["f"]])(w, params))
    theta = ocp.trajectory(w)[0]
    assert value["extended"] == pytest.approx(value["base"] + 0.5 * np.sum((theta[1:] - robot.angles(q0)) ** 2),
                                              rel=1e-12)
    result = OCPSolver(extended, SOLVERS["ipopt-gn-compiled"]).solve(params, lbw, ubw, w0)
    assert result.success and list(result.costs)[-1] == "posture"
    assert sum(result.costs.values()) == pytest.approx(result.f, rel=1e-12)
