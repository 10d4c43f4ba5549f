"""The seed's eq. (3) step: pose unchanged to first order, m_u non-increasing for small α."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot, reflected_mass
from mpc_mass.kinematics import frame_pose
from mpc_mass.posture import Context, Observation
from mpc_mass.posture.nullspace_gradient import NullspaceGradient, Settings, nullspace_projector
from mpc_mass.scenarios import get_scenario


@pytest.fixture(scope="module")
def lwr():
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    return robot, target, q0


def _obs(q: np.ndarray, u: np.ndarray) -> Observation:
    return Observation(t=0.0, q=q, v=np.zeros(len(q)), u=u, d=1.0, robot_point=np.zeros(3), human_point=u)


def _pose_change(robot, q_a, q_b) -> float:
    a, b = frame_pose(robot, q_a), frame_pose(robot, q_b)
    return float(np.linalg.norm(pin.log6(a.actInv(b)).vector))


@pytest.mark.parametrize("projector", ["kinematic", "dynamic"])
def test_step_changes_the_pose_only_at_second_order(lwr, projector):
    robot, target, q0 = lwr
    u = np.array([0.0, 1.0, 0.0])
    changes = []
    for alpha in (40.0, 20.0, 10.0):
        gen = NullspaceGradient(
            robot,
            Settings(alpha=alpha, damping=0.0, projector=projector, max_step=10.0, compiled=False),
            Context(target, q0),
        )
        q1, _ = gen.step(q0, u, _obs(q0, u))
        changes.append(_pose_change(robot, q0, q1))
        assert np.linalg.norm(pin.difference(robot.model, q0, q1)) > 1e-4  # the step is not trivially small
    for big, small in zip(changes, changes[1:]):
        assert big / small == pytest.approx(4.0, rel=0.1)


@pytest.mark.parametrize("definition", ["khatib", "projected"])
def test_small_step_does_not_increase_reflected_mass(lwr, definition):
    robot, target, q0 = lwr
    rng = np.random.default_rng(0)
    for _ in range(10):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        gen = NullspaceGradient(robot, Settings(alpha=0.5, definition=definition, compiled=False), Context(target, q0))
        q1, m0 = gen.step(q0, u, _obs(q0, u))
        assert m0 == pytest.approx(reflected_mass(robot, q0, u, definition=definition), rel=1e-10)
        assert reflected_mass(robot, q1, u, definition=definition) <= m0 + 1e-12


def test_projectors_annihilate_the_task_jacobian(lwr):
    robot, _, q0 = lwr
    data = robot.model.createData()
    J = pin.computeFrameJacobian(robot.model, data, q0, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    Minv = pin.computeMinverse(robot.model, data, q0)
    Minv = np.triu(Minv) + np.triu(Minv, 1).T
    for N in (nullspace_projector(J, 0.0), nullspace_projector(J, 0.0, Minv)):
        np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)
        np.testing.assert_allclose(N @ N, N, atol=1e-10)  # a projector
    N = nullspace_projector(J, 0.0)
    np.testing.assert_allclose(N, N.T, atol=1e-12)  # the kinematic one is orthogonal
    np.testing.assert_allclose(N, np.eye(7) - np.linalg.pinv(J) @ J, atol=1e-10)  # = I − J⁺J (Moore–Penrose)


def test_closed_loop_lowers_the_maximum_mass_against_fixed():
    """paper-circle, 3 s: the null-space descent's largest m_u, recomputed with Pinocchio from the logged q and u,
    is at least 15 % below `fixed`'s (measured: 3.18 vs 4.24 kg, -25 %), while the pose is held (< 5 mm)."""
    from mpc_mass.formulations import formulations_dir, load_formulation
    from mpc_mass.simulate import SimSettings, run_episode

    robot = load_robot("lwr4plus")
    scenario = get_scenario("paper-circle").with_overrides(duration_s=3.0)
    worst = {}
    for name in ("fixed", "nullspace_gradient"):
        log = run_episode(scenario, load_formulation(formulations_dir() / f"{name}.toml"), SimSettings(progress=False))
        ticks = np.unique(np.r_[np.arange(0, log.n, 20), log.n - 1])
        worst[name] = max(reflected_mass(robot, robot.q_from_angles(log["q"][k]), log["u"][k]) for k in ticks)
        assert np.max(log["pos_err_mm"]) < 5.0
    assert worst["nullspace_gradient"] < 0.85 * worst["fixed"], worst
