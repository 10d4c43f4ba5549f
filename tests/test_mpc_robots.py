"""The Gauss–Newton ρ_q sized to the robot (`mpc_mass.ocp.regularization`), and the IPOPT MPC converging on panda."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import load_formulation
from mpc_mass.model.kinematics import frame_pose
from mpc_mass.model.oracle import scan_self_motion
from mpc_mass.model.reflected_mass import horizontal_directions
from mpc_mass.model.robots import RobotError, load_robot_toml, robots_dir
from mpc_mass.model.symbolic import SymbolicRobot
from mpc_mass.ocp import OCPSolver, ReflectedMassOCP, SolverSettings
from mpc_mass.ocp.regularization import resolve_q_regularization, self_motion_basis, self_motion_curvature


def _panda_paper_circle(duration_s: float):
    return get_scenario("paper-circle").with_overrides(robot="panda", duration_s=duration_s)


@pytest.fixture(scope="module")
def panda():
    robot = load_robot("panda")
    _, q0 = _panda_paper_circle(1.0).task_and_start(robot)
    return robot, q0


def _exact_curvature(robot, q, directions):
    """Zᵀ ∇²m_u Z at q by CasADi AD of the symbolic reflected mass (revolute joints: q = θ)."""
    sym = SymbolicRobot(robot)
    m = sym.reflected_mass_expr(sym.u, None, "khatib")
    hess = ca.Function("m_u_hessian", [sym.q, sym.u], [ca.hessian(m, sym.q)[0]])
    Z = self_motion_basis(robot, q)
    return np.array([Z.T @ np.array(hess(q, u)) @ Z for u in directions])


def test_self_motion_curvature_matches_casadis_exact_hessian(panda):
    """Central differences through Pinocchio against the AD Hessian of the symbolic reflected mass, projected on Z,
    at the start and at two other postures of the self-motion."""
    robot, q0 = panda
    U = horizontal_directions(12)
    for q in scan_self_motion(robot, q0, step=0.5)[::3]:
        Z = self_motion_basis(robot, q)
        assert Z.shape == (7, 1)
        np.testing.assert_allclose(self_motion_curvature(robot, q, U), _exact_curvature(robot, q, U),
                                   rtol=1e-4, atol=1e-6)
        # the basis is the self-motion: the end-effector does not move along it (first order)
        J = pin.computeFrameJacobian(robot.model, robot.model.createData(), q, robot.ee_frame_id,
                                     pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J @ Z, 0.0, atol=1e-10)


@pytest.mark.slow
def test_rho_is_measured_per_robot_and_a_stated_value_wins(panda, tmp_path):
    robot, q0 = panda
    rho_panda = resolve_q_regularization("robot", robot, q0)
    lwr = load_robot("lwr4plus")
    _, q_lwr = get_scenario("paper-circle").task_and_start(lwr)
    rho_lwr = resolve_q_regularization("robot", lwr, q_lwr)
    assert 1.4 < rho_panda < 1.7 and 7.5 < rho_lwr < 8.5  # 1.57, 7.93 kg/rad² with rotors (0.35, 0.75 without)
    # the median over the manifold lies between the extreme curvatures met on it (exact Hessians, CasADi)
    U = horizontal_directions(36)
    largest = [np.abs(_exact_curvature(robot, q, U)).max() for q in scan_self_motion(robot, q0, step=0.5)]
    assert min(largest) - 1e-6 <= rho_panda <= max(largest) + 1e-6
    stated = tmp_path / "panda_rho.toml"
    stated.write_text((robots_dir() / "panda.toml").read_text() + "\n[ocp]\nq_regularization = 2.0\n")
    assert resolve_q_regularization("robot", load_robot_toml(stated), q0) == 2.0  # a robot file's value
    assert resolve_q_regularization(0.7, robot, q0) == 0.7  # a formulation's number wins


def test_bad_q_regularization_is_refused_with_the_choices(tmp_path):
    with pytest.raises(ValueError, match=r"\['robot', 'minima'\]"):
        SolverSettings(q_regularization="auto")
    with pytest.raises(ValueError, match="q_regularization"):
        SolverSettings(q_regularization=-1.0)
    src = (robots_dir() / "panda.toml").read_text()
    bad = tmp_path / "panda_bad.toml"
    bad.write_text(src + '\n[ocp]\nq_regularization = "small"\n')
    with pytest.raises(RobotError, match=r"panda_bad.toml: \[ocp\] q_regularization"):
        load_robot_toml(bad)


@pytest.mark.slow
@pytest.mark.parametrize(("robot", "name", "duration_s", "solves"),
                         [("panda", "mpc", 0.75, 3), ("panda", "mpc_fatrop", 1.5, 2), ("lwr4plus", "mpc", 0.75, 3)])
def test_mpc_solves_converge_to_the_exact_hessian_optimum(robot, name, duration_s, solves):
    """A short episode of a shipped MPC (IPOPT + Gauss–Newton; fatrop, whose second solve used to fail from the
    shifted warm start; on lwr4plus with rotor inertia, where the "robot" ρ_q left IPOPT at its cap on nearly every
    solve): every solve succeeds, and each plan is the optimum of the same NLP solved again from a cold start with
    IPOPT's exact Hessian to 1e-9, and feasible re-checked."""
    formulation = load_formulation(name)
    scenario = get_scenario("paper-circle").with_overrides(robot=robot, duration_s=duration_s)
    episode = Episode(scenario, formulation, SimSettings())
    gen = episode.generator
    calls = []
    solve = gen.solver.solve

    def recording(params, lbw, ubw, w0, lam_g0=None, lam_x0=None):
        result = solve(params, lbw, ubw, w0, lam_g0, lam_x0)
        calls.append((params, lbw, ubw, result))
        return result

    gen.solver.solve = recording
    episode.run()
    assert len(calls) == solves
    exact = SolverSettings(solver="ipopt", hessian="exact", compiled=False, max_iter=500, tol=1e-9)
    reference = OCPSolver(ReflectedMassOCP(gen.robot, gen.ocp.settings), exact)
    for params, lbw, ubw, result in calls:
        assert result.success, result.status
        w0 = reference.ocp.initial_guess(gen.robot.q_from_angles(lbw[gen.ocp.layout.x(0)][:7]),
                                         lbw[gen.ocp.layout.x(0)][7:])
        ref = reference.solve(params, lbw, ubw, w0)
        assert ref.success, ref.status
        assert result.f == pytest.approx(ref.f, rel=1e-6)  # measured: 1.5e-7
        assert reference.constraint_violation(result.w, params, lbw, ubw) < 1e-6
        theta, theta_ref = gen.ocp.trajectory(result.w)[0], reference.ocp.trajectory(ref.w)[0]
        np.testing.assert_allclose(theta, theta_ref, atol=2e-4)  # rad: the same plan (measured: 2.5e-5)


def test_a_formulation_number_still_reaches_the_solver(panda):
    """`[settings.solver] q_regularization = 2.0` is the old behaviour: the solver's ρ_q is that number."""
    robot, q0 = panda
    formulation = load_formulation("mpc")
    solver = dataclasses.replace(formulation.settings.solver, q_regularization=2.0)
    ocp = ReflectedMassOCP(robot, formulation.settings.ocp_settings("khatib"))
    assert OCPSolver(ocp, solver, q_start=q0).q_regularization == 2.0
    assert OCPSolver(ocp, formulation.settings.solver, q_start=q0).q_regularization == pytest.approx(
        resolve_q_regularization("minima", robot, q0))  # mpc.toml's rule


@pytest.mark.slow
def test_the_minima_rho_is_the_median_exact_curvature_at_the_masses_minima_along_the_self_motion(panda):
    """`"minima"`: the median κ at the local minima of m_u along the self-motion (36 horizontal directions), against
    the same median of CasADi's exact Hessians at minima found here posture by posture; a robot file's value wins."""
    from mpc_mass.model.reflected_mass import reflected_mass
    from mpc_mass.ocp.regularization import SCAN_STEP

    robot, q0 = panda
    U = horizontal_directions(36)
    postures = scan_self_motion(robot, q0, step=SCAN_STEP)
    exact = []
    for u in U:
        m = [reflected_mass(robot, q, u) for q in postures]
        for i in range(1, len(m) - 1):
            if m[i] < m[i - 1] and m[i] < m[i + 1]:
                exact.append(_exact_curvature(robot, postures[i], u[None, :])[0, 0, 0])
    assert len(exact) >= len(U)  # every direction has a minimum inside the scan
    rho = resolve_q_regularization("minima", robot, q0)
    assert rho == pytest.approx(float(np.median(exact)), rel=1e-3)
    assert 0.9 < rho < 1.3  # 1.12 kg/rad² with rotors; the "robot" rule's 1.57 bounds the curvature from above
    assert resolve_q_regularization("minima", dataclasses.replace(robot, q_regularization=2.0), q0) == 2.0


@pytest.mark.slow
def test_oracle_tracking_stays_on_the_reachable_component_and_beats_fixed_on_panda():
    """On panda the whole manifold holds a shoulder-flipped branch of equal m_u; with `component = true` (shipped)
    every q_des is on the component traced from the start (re-traced here with a finer step), holds the pose, and
    the 1 s episode's mean m_u is below `fixed`'s."""
    scenario = _panda_paper_circle(1.0)
    episode = Episode(scenario, load_formulation("oracle_tracking"), SimSettings())
    references = []
    make_step = episode.generator.make_step

    def recording(obs):
        reference = make_step(obs)
        references.append(reference.q_des.copy())
        return reference

    episode.generator.make_step = recording
    log = episode.run()
    robot, target, q0 = episode.robot, episode.target, episode.q0
    traced = np.array([robot.angles(q) for q in scan_self_motion(robot, q0, step=0.005)])
    assert len(references) == 5
    for q in references:
        assert np.min(np.linalg.norm(traced - robot.angles(q), axis=1)) < 0.01  # rad
        placement = frame_pose(robot, q)
        np.testing.assert_allclose(placement.translation, target.translation, atol=1e-8)
        np.testing.assert_allclose(placement.rotation, target.rotation, atol=1e-8)
    fixed = Episode(scenario, load_formulation("fixed"), SimSettings()).run()
    assert np.mean(log["m_u"]) < np.mean(fixed["m_u"]) - 0.05  # kg
    assert np.max(log["pos_err_mm"]) < 1.0


def test_robots_readme_states_the_measured_rho_at_paper_circles_start():
    """The ρ_q values robots/README.md quotes (both rules) are the ones measured at `paper-circle`'s start posture."""
    import re
    from pathlib import Path

    from mpc_mass.ocp.regularization import manifold_q_regularization, minima_q_regularization

    text = Path(__file__).resolve().parents[1].joinpath("robots", "README.md").read_text()
    quoted = dict((name, float(v)) for v, name in re.findall(r"(\d\.\d\d) on `(\w+)`", text))
    assert set(quoted) == {"lwr4plus", "panda", "lwr4plus_cad", "xarm7"}
    minima = dict((name, float(v)) for v, name in re.findall(r"(\d\.\d\d) for `(\w+)`", text))
    assert set(minima) == set(quoted)
    for name, value in quoted.items():
        robot = load_robot(name)
        _, q0 = get_scenario("paper-circle").with_overrides(robot=name).task_and_start(robot)
        assert round(manifold_q_regularization(robot, q0), 2) == value, name
        assert round(minima_q_regularization(robot, q0), 2) == minima[name], name


@pytest.mark.slow
def test_at_paper_circles_start_the_upper_bound_rho_stalls_ipopt_and_the_minima_rho_converges():
    """`mpc`'s first solve on lwr4plus (rotor inertia on) from the scenario's start: with the "robot" rule's ρ_q (an
    upper bound of the curvature) IPOPT stops at the 50-iteration cap; with "minima" it converges in under 30
    iterations, to the optimum a 300-iteration run of the first reaches (a second run)."""
    formulation = load_formulation("mpc")
    episode = Episode(get_scenario("paper-circle").with_overrides(duration_s=0.01), formulation, SimSettings())
    gen = episode.generator
    calls = []
    solve = gen.solver.solve
    gen.solver.solve = lambda *args: calls.append(args) or solve(*args)
    episode.run()
    params, lbw, ubw, w0 = calls[0][:4]
    results = {}
    for rule, max_iter in (("robot", 50), ("minima", 50), ("robot", 300)):
        settings = dataclasses.replace(formulation.settings.solver, q_regularization=rule, max_iter=max_iter)
        results[rule, max_iter] = OCPSolver(gen.ocp, settings, q_start=episode.q0).solve(params, lbw, ubw, w0)
    assert results["robot", 50].status == "Maximum_Iterations_Exceeded"
    assert results["minima", 50].success and results["minima", 50].iterations < 30
    assert results["robot", 300].success and results["robot", 300].iterations > 50
    assert results["minima", 50].f == pytest.approx(results["robot", 300].f, rel=1e-6)
