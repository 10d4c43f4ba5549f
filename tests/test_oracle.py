"""The oracle against independent checks: pose held, KKT in the null space, the manifold scan."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import SymbolicRobot, load_robot, reflected_mass
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.kinematics import frame_pose, pose_error
from mpc_mass.model.oracle import Oracle, scan_self_motion
from mpc_mass.posture.nullspace_gradient import nullspace_projector

DIRECTIONS_DEG = (0.0, 60.0, 135.0, 250.0)


@pytest.fixture(scope="module")
def setup():
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    return robot, target, q0, Oracle(robot, n_starts=10, seed=1)


def _u(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([np.cos(a), np.sin(a), -0.2]) / np.linalg.norm([np.cos(a), np.sin(a), -0.2])


@pytest.mark.parametrize("deg", DIRECTIONS_DEG)
def test_oracle_holds_the_pose_and_its_projected_gradient_vanishes(setup, deg):
    robot, target, q0, oracle = setup
    u = _u(deg)
    res = oracle.minimize(target, u, [q0])
    assert res.success
    dp, dR = pose_error(frame_pose(robot, res.q), target)
    assert dp < 1e-8 and dR < 1e-8
    theta = robot.angles(res.q)
    margin = np.minimum(theta - robot.q_min, robot.q_max - theta)
    if np.all(margin > 1e-4):  # interior optimum: the gradient has no component along the self-motion
        m, g = SymbolicRobot(robot).reflected_mass_gradient()(res.q, u)
        J = pin.computeFrameJacobian(
            robot.model, robot.model.createData(), res.q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        )
        g = np.array(g).ravel()
        assert np.linalg.norm(nullspace_projector(J, 0.0) @ g) <= 1e-6 * max(1.0, np.linalg.norm(g))
    assert res.m_u == pytest.approx(reflected_mass(robot, res.q, u), rel=1e-10)


@pytest.mark.slow
@pytest.mark.parametrize("deg", DIRECTIONS_DEG[:2])
def test_manifold_scan_agrees_with_multistart_nlp(setup, deg):
    """The scan of the optimum's self-motion component and of the start's never beats the NLP's minimum."""
    robot, target, q0, oracle = setup
    u = _u(deg)
    best, worst = oracle.minimize(target, u, [q0]), oracle.maximize(target, u, [q0])
    for q_start in (best.q, q0):
        path = scan_self_motion(robot, q_start, step=0.01)
        assert len(path) > 50
        for q in path[:: max(1, len(path) // 50)]:
            dp, dR = pose_error(frame_pose(robot, q), target)
            assert dp < 1e-9 and dR < 1e-9
        values = np.array([reflected_mass(robot, q, u) for q in path])
        assert values.min() >= best.m_u - 1e-9
        assert values.max() <= worst.m_u + 1e-9
    # the optimum's own component, scanned finely, reaches the NLP value (to the scan's resolution)
    values = np.array([reflected_mass(robot, q, u) for q in scan_self_motion(robot, best.q, step=0.005)])
    assert values.min() == pytest.approx(best.m_u, rel=1e-6)


def test_oracle_is_below_every_sampled_posture_of_the_manifold(setup):
    robot, target, q0, oracle = setup
    u = _u(30.0)
    best, worst = oracle.minimize(target, u, [q0]), oracle.maximize(target, u, [q0])
    for q in oracle.manifold_starts(target):
        assert best.m_u <= reflected_mass(robot, q, u) + 1e-9 <= worst.m_u + 2e-9


def test_the_compiled_nlp_gives_the_virtual_machines_optima(setup):
    """The oracle's NLP functions compiled to C (the default) against the same NLP on CasADi's virtual machine: the
    same lowest and highest m_u, postures and converged starts, from the same starts, in two directions."""
    robot, target, q0, _ = setup
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no quiet fallback to the virtual machine
        oracle = Oracle(robot, n_starts=10, seed=1)
        assert all(s.oracle().is_a("External") for s in oracle._problem["solvers"].values())  # loaded from C
    vm = Oracle(robot, n_starts=10, seed=1, compiled=False)
    for deg in DIRECTIONS_DEG[1:3]:
        for solve in ("minimize", "maximize"):
            want, got = getattr(vm, solve)(target, _u(deg), [q0]), getattr(oracle, solve)(target, _u(deg), [q0])
            assert got.converged == want.converged and got.starts == want.starts
            assert got.m_u == pytest.approx(want.m_u, rel=1e-12)
            np.testing.assert_allclose(got.q, want.q, rtol=0, atol=1e-10)
