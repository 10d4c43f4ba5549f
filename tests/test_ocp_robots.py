"""The MPC's OCP on the non-redundant arms: its energy points move, and IPOPT and SQP-RTI (HPIPM) solve it alike."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_ocp import N, _check_plan, _problem

from mpc_mass import load_robot
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.robots import registry
from mpc_mass.ocp import OCPSettings, OCPSolver, ReflectedMassOCP, SolverSettings


@pytest.mark.parametrize("name", sorted(registry()))
def test_every_energy_point_moves_with_q(name):
    """Each point of the OCP's energy rows has a position Jacobian (Pinocchio's) far from zero at home: a point that
    never moves (ur5's base joint frame was picked once) gives rows that constrain nothing."""
    robot = load_robot(name)
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=2))
    data = robot.model.createData()
    assert len(set(ocp.points)) == 2
    for frame in ocp.points:
        J = pin.computeFrameJacobian(robot.model, data, robot.q_home, robot.model.getFrameId(frame),
                                     pin.LOCAL_WORLD_ALIGNED)[:3]
        assert np.linalg.norm(J, 2) > 0.1, (name, frame)  # m/rad: it moves at least 10 cm per radian


def test_a_row_that_depends_on_no_variable_is_refused_by_name():
    robot = load_robot("ur5")
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=2, energy_points=("ee", "shoulder_pan_joint")))
    with pytest.raises(ValueError, match="constraint 'energy' at knot 1.*depend on no variable"):
        ocp.build_nlp()


@pytest.fixture(scope="module")
def ur5_solutions():
    robot = load_robot("ur5")
    target, q0 = get_scenario("paper-circle").with_overrides(robot="ur5").task_and_start(robot)
    ocp = ReflectedMassOCP(robot, OCPSettings(horizon=N))
    params, lbw, ubw, w0 = _problem(ocp, target, q0, E=0.5)
    out = {}
    for solver in ("ipopt", "sqp_rti"):
        s = OCPSolver(ocp, SolverSettings(solver=solver, hessian="gauss-newton", compiled=True, max_iter=200,
                                          tol=1e-9))
        out[solver] = s.solve(params, lbw, ubw, w0)
    return ocp, target, out


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["ipopt", "sqp_rti"])
def test_ur5_plan_satisfies_every_constraint(ur5_solutions, solver):
    ocp, target, out = ur5_solutions
    assert out[solver].success, out[solver].status
    _check_plan(ocp, target, out[solver].w, E_max=0.5)


def test_ur5_sqp_with_hpipm_reaches_ipopts_optimum(ur5_solutions):
    ocp, _, out = ur5_solutions
    assert out["sqp_rti"].f == pytest.approx(out["ipopt"].f, rel=1e-5, abs=1e-8)
    theta_sqp, theta_ipopt = ocp.trajectory(out["sqp_rti"].w)[0], ocp.trajectory(out["ipopt"].w)[0]
    assert np.max(np.abs(theta_sqp - theta_ipopt)) < 1e-3  # rad; the accelerations' optimum is flat
