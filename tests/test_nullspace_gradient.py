"""The seed's eq. (3) step: pose unchanged to first order, m_u non-increasing for small α."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot, reflected_mass
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.model.kinematics import frame_pose
from mpc_mass.posture import Context, Observation
from mpc_mass.posture.nullspace_gradient import NullspaceGradient, Settings, nullspace_projector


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


@pytest.mark.slow
def test_closed_loop_lowers_the_maximum_mass_against_fixed():
    """paper-circle, 3 s: the null-space descent's largest m_u, recomputed with Pinocchio from the logged q and u,
    is at least 15 % below `fixed`'s (measured: 3.18 vs 4.24 kg, -25 %), while the pose is held (< 5 mm)."""
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import formulations_dir, load_formulation

    robot = load_robot("lwr4plus")
    scenario = get_scenario("paper-circle").with_overrides(duration_s=3.0)
    worst = {}
    for name in ("fixed", "nullspace_gradient"):
        log = run_episode(scenario, load_formulation(formulations_dir() / f"{name}.toml"), SimSettings(progress=False))
        ticks = np.unique(np.r_[np.arange(0, log.n, 20), log.n - 1])
        worst[name] = max(reflected_mass(robot, robot.q_from_angles(log["q"][k]), log["u"][k]) for k in ticks)
        assert np.max(log["pos_err_mm"]) < 5.0
    assert worst["nullspace_gradient"] < 0.85 * worst["fixed"], worst


def _numeric_gradient(robot, q: np.ndarray, u: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Return ∇_q m_u (kg/rad, tangent space) by central differences of Pinocchio's numeric m_u."""
    g = np.zeros(robot.nv)
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = h
        plus, minus = pin.integrate(robot.model, q, e), pin.integrate(robot.model, q, -e)
        g[i] = (reflected_mass(robot, plus, u) - reflected_mass(robot, minus, u)) / (2 * h)
    return g


def _postures(robot, q0: np.ndarray, count: int, seed: int) -> list[np.ndarray]:
    """Return q0 and `count - 1` random postures within 0.4 rad of it, inside the joint limits."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    return [q0] + [np.clip(q0 + rng.uniform(-0.4, 0.4, robot.nq), lo, hi) for _ in range(count - 1)]


def test_dynamic_step_is_the_kinetic_energy_steepest_descent_in_the_null_space(lwr):
    """Δq descends m_u (finite-difference gradient), keeps J Δq = 0, lowers m_u, and solves the KKT system.

    Reference: argmin gᵀΔq + ΔqᵀMΔq / (2 α Δt) s.t. J Δq = 0, from Pinocchio's CRBA and frame Jacobian.
    """
    robot, target, q0 = lwr
    data = robot.model.createData()
    rng = np.random.default_rng(3)
    st = Settings(alpha=1e-3, step_dt=1.0, damping=0.0, projector="dynamic", max_step=10.0, compiled=False)
    gen = NullspaceGradient(robot, st, Context(target, q0))
    for q in _postures(robot, q0, 4, seed=1):
        J = pin.computeFrameJacobian(robot.model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(robot.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        for _ in range(6):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            q1, m0 = gen.step(q, u, _obs(q, u))
            dq = pin.difference(robot.model, q, q1)
            g = _numeric_gradient(robot, q, u)
            assert g @ dq < 0.0  # a descent direction
            assert np.linalg.norm(J @ dq) <= 1e-9 * np.linalg.norm(dq)  # the pose is held to first order
            assert reflected_mass(robot, q1, u) < m0  # and m_u does go down
            kkt = np.block([[M / (st.alpha * st.step_dt), J.T], [J, np.zeros((6, 6))]])
            expected = np.linalg.solve(kkt, np.concatenate([-g, np.zeros(6)]))[: robot.nv]
            np.testing.assert_allclose(dq, expected, rtol=0, atol=1e-5 * np.linalg.norm(expected))


def test_dynamic_descent_direction_is_a_descent_for_every_direction_with_damping(lwr):
    """With λ > 0 (the shipped damping) the dynamic direction still descends: gᵀΔq < 0."""
    robot, target, q0 = lwr
    rng = np.random.default_rng(5)
    gen = NullspaceGradient(robot, Settings(alpha=1e-3, damping=1e-3, projector="dynamic", compiled=False),
                            Context(target, q0))
    for q in _postures(robot, q0, 3, seed=2):
        for _ in range(8):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            q1, _ = gen.step(q, u, _obs(q, u))
            assert _numeric_gradient(robot, q, u) @ pin.difference(robot.model, q, q1) < 0.0


def test_closest_point_under_end_effector_perception_is_the_end_effector():
    """Under EE perception `point = "closest"` never fails and moves the posture exactly as `point = "ee"` does."""
    scenario = get_scenario("paper-circle").with_overrides(duration_s=0.3)
    assert scenario.perception == "ee"
    formulation = load_formulation("nullspace_gradient")
    logs = {}
    for point in ("ee", "closest"):
        settings = dataclasses.replace(formulation.settings, point=point)
        logs[point] = run_episode(scenario, dataclasses.replace(formulation, settings=settings),
                                  SimSettings(progress=False))
    assert logs["closest"].generator_failures == 0 and not logs["closest"].notes
    moved = np.linalg.norm(logs["ee"]["q"][-1] - logs["ee"]["q"][0])
    assert moved > 1e-2  # the reference point run does move the posture (the fixed reference moves < 1e-5 rad)
    np.testing.assert_allclose(logs["closest"]["q"], logs["ee"]["q"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("robot_name", ["lwr4plus", "panda"])
def test_normalized_step_has_length_alpha_dt_along_the_same_direction(robot_name):
    """`normalize`: ‖Δq‖ = α Δt on any robot, along the unnormalized step's direction."""
    robot = load_robot(robot_name)
    target, q0 = get_scenario("paper-circle").with_overrides(robot=robot_name).task_and_start(robot)
    rng = np.random.default_rng(7)
    for projector in ("kinematic", "dynamic"):
        plain = NullspaceGradient(robot, Settings(alpha=0.5, projector=projector, compiled=False), Context(target, q0))
        unit = NullspaceGradient(robot, Settings(alpha=0.3, projector=projector, normalize=True, compiled=False),
                                 Context(target, q0))
        for _ in range(3):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            a = pin.difference(robot.model, q0, plain.step(q0, u, _obs(q0, u))[0])
            b = pin.difference(robot.model, q0, unit.step(q0, u, _obs(q0, u))[0])
            assert np.linalg.norm(b) == pytest.approx(0.3 * 1e-3, rel=1e-6)
            np.testing.assert_allclose(b / np.linalg.norm(b), a / np.linalg.norm(a), atol=1e-6)


def test_normalize_floor_makes_steps_proportional_below_it_and_unit_above():
    """`normalize_floor` d₀: Δq = α Δt d / max(‖d‖, d₀) — by hand against the plain step α' Δt d of the same d."""
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    u = np.array([0.0, 1.0, 0.0])
    plain = NullspaceGradient(robot, Settings(alpha=1.0, compiled=False), Context(target, q0))
    a = pin.difference(robot.model, q0, plain.step(q0, u, _obs(q0, u))[0])  # = Δt d
    size = np.linalg.norm(a) / 1e-3  # ‖d‖, kg/rad
    for floor in (0.5 * size, 2.0 * size, 100.0 * size):
        gen = NullspaceGradient(robot, Settings(alpha=0.3, normalize=True, normalize_floor=floor, compiled=False),
                                Context(target, q0))
        b = pin.difference(robot.model, q0, gen.step(q0, u, _obs(q0, u))[0])
        np.testing.assert_allclose(b, 0.3 * a / max(size, floor), rtol=1e-9, atol=1e-15)


@pytest.mark.slow
def test_the_shipped_normalised_gradient_does_not_amplify_round_off():
    """A 1e-12 rad change of the human's starting phase moves 1.5 s of the shipped `nullspace_gradient_motion` by about
    as much (no amplification: 2e-12 kg measured on 2026-12-24); with unit steps (floor 0) the reference chatters at
    the minimum and the same change grows about 1e8-fold (above 1e-5 kg from 1.2 s on, 9.7e-5 kg at 1.5 s): the loop
    that made the episode differ from one CPU to another."""
    import dataclasses

    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import load_formulation

    shipped = load_formulation("nullspace_gradient_motion")
    assert shipped.settings.normalize and shipped.settings.normalize_floor > 0
    unit = dataclasses.replace(shipped, settings=dataclasses.replace(shipped.settings, normalize_floor=0.0))
    base = get_scenario("paper-circle").with_overrides(duration_s=1.5)
    moved = dataclasses.replace(base, human=dataclasses.replace(
        base.human, params={**base.human.params, "phase0": base.human.params["phase0"] + 1e-12}))
    robot = base.load_robot()

    def spread(formulation) -> float:
        a, b = (run_episode(s, formulation, SimSettings(progress=False), robot)["m_u"] for s in (base, moved))
        return float(np.abs(a - b).max())

    assert spread(shipped) < 1e-9
    assert spread(unit) > 1e-5
