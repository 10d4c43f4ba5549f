"""`point = "binding"`: the null-space gradient on the safety layer's binding pair, checked against Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.posture import BindingPair, Context, Observation
from mpc_mass.posture.nullspace_gradient import NullspaceGradient, Settings


@pytest.fixture(scope="module")
def lwr():
    robot = load_robot("lwr4plus")
    target, q0 = get_scenario("paper-circle").task_and_start(robot)
    return robot, target, q0


def _mass_at(robot, q: np.ndarray, frame: str, point: np.ndarray, u: np.ndarray) -> float:
    """m_R = 1 / (uᵀ J_p M⁻¹ J_pᵀ u) of the world point `point` carried by `frame`, from Pinocchio's CRBA and
    frame Jacobian (v_p = v_frame + ω × (p − p_frame))."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(frame)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    r = point - data.oMf[fid].translation
    J_p = J[:3] - pin.skew(r) @ J[3:]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    w = J_p.T @ u
    return float(1.0 / (w @ np.linalg.solve(M, w)))


def _observation(q: np.ndarray, binding: BindingPair) -> Observation:
    u_perceived = np.array([0.0, 0.0, 1.0])  # deliberately not the binding pair's u
    return Observation(t=0.0, q=q, v=np.zeros(len(q)), u=u_perceived, d=1.0, robot_point=np.zeros(3),
                       human_point=u_perceived, binding=binding)


def _generator(robot, target, q0, point: str = "binding") -> NullspaceGradient:
    return NullspaceGradient(robot, Settings(alpha=0.5, point=point, compiled=False), Context(target, q0))


def test_binding_link_point_mass_is_pinocchios(lwr):
    """m_u the step reports is m_R of the binding link's point along the binding pair's u (not the perceived u, not
    the end-effector), by Pinocchio; a small step lowers it."""
    robot, target, q0 = lwr
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, q0)
    frame = "joint_3"
    point = data.oMf[model.getFrameId(frame)].act(np.array([0.02, -0.03, 0.15]))
    u = np.array([0.6, -0.8, 0.0])
    gen = _generator(robot, target, q0)
    q1, m = gen.step(q0, u, _observation(q0, BindingPair(frame, point, u, 0.0, 0.0)))
    assert m == pytest.approx(_mass_at(robot, q0, frame, point, u), rel=1e-9)
    ee = robot.model.frames[robot.ee_frame_id].name
    assert abs(m - _mass_at(robot, q0, ee, data.oMf[robot.ee_frame_id].translation, u)) > 1e-3
    # the point moves with the link: its offset in the link frame is held while q changes
    offset_world = data.oMf[model.getFrameId(frame)].actInv(point)
    pin.framesForwardKinematics(model, data, q1)
    moved = data.oMf[model.getFrameId(frame)].act(offset_world)
    assert _mass_at(robot, q1, frame, moved, u) < m


def test_make_step_takes_the_binding_pairs_direction(lwr):
    """make_step minimises along the binding pair's u; the tool sphere is the end-effector point."""
    robot, target, q0 = lwr
    u = np.array([0.0, 1.0, 0.0])
    ee = robot.model.frames[robot.ee_frame_id].name
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    tool = BindingPair("tool", data.oMf[robot.ee_frame_id].translation.copy(), u, 0.0, 0.0)
    ref = _generator(robot, target, q0).make_step(_observation(q0, tool))
    assert ref.info["m_u_ref"] == pytest.approx(
        _mass_at(robot, q0, ee, data.oMf[robot.ee_frame_id].translation, u), rel=1e-9)
    # without a binding pair (a hold task) the step falls back on the perceived u at the end-effector
    obs = _observation(q0, tool)
    ref_none = _generator(robot, target, q0).make_step(Observation(**{**obs.__dict__, "binding": None}))
    assert ref_none.info["m_u_ref"] == pytest.approx(
        _mass_at(robot, q0, ee, data.oMf[robot.ee_frame_id].translation, obs.u), rel=1e-9)


def test_binding_formulation_runs_on_a_path_and_sees_the_logged_pair():
    """A short pick-place episode: the generator never fails, and the first tick's reference mass is the logged
    binding pair's m_R (the generator starts at the measured start posture, the layer scores the same posture)."""
    scenario = get_scenario("pick-place").with_overrides(duration_s=0.02)
    formulation = load_formulation("nullspace_gradient_binding")
    log = run_episode(scenario, formulation, SimSettings())
    assert log.generator_failures == 0
    assert log["binding_link"][0] in {"tool", *(f"joint_{i}" for i in range(7))}
    assert np.all(np.isfinite(log["gen_m_u_ref"]))
    assert log["gen_m_u_ref"][0] == pytest.approx(log["binding_m_R"][0], rel=1e-6)
