"""The ISO/TS 15066 safety layer against hand calculations and Pinocchio: μ, E_max, v_rel, the path-speed cap."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.scenarios import ScenarioError, get_scenario
from mpc_mass.safety.layer import Actuation


def _hand_actuation(tau_max: float) -> Actuation:
    # a 3-DoF point robot of 4 kg along each axis: M = 4 I, no gravity; W = [1, 0, 0] has m_R = 4 kg (Khatib)
    return Actuation(4.0 * np.eye(3), np.zeros(3), np.full(3, tau_max))


def _qp_box(qp, state) -> tuple[np.ndarray, np.ndarray]:
    """The QP's acceleration box (joint speed and range limits) at a state, from its own limit objects."""
    from mpc_mass.control.limits import BoxLimit

    lo, hi = np.full(state.v.size, -np.inf), np.full(state.v.size, np.inf)
    for limit in qp.limits:
        if isinstance(limit, BoxLimit) and limit.block == "a":
            a, b = limit.evaluate(state)
            lo, hi = np.maximum(lo, a), np.minimum(hi, b)
    return lo, hi


def _lp_min(w, state, tau_max, lo, hi) -> float:
    """min w a over |M a + h| ≤ τ_max and lo ≤ a ≤ hi, by cvxpy + Clarabel (not the layer's solver)."""
    import cvxpy as cp

    a = cp.Variable(w.size)
    tau = state.M @ a + state.h
    problem = cp.Problem(cp.Minimize(w @ a), [tau <= tau_max, tau >= -tau_max, a >= lo, a <= hi])
    problem.solve(solver="CLARABEL")
    return float(problem.value)


def test_the_strongest_retreat_is_the_linear_programs_optimum():
    from scipy.optimize import linprog

    from mpc_mass.control import QPSettings, TorqueQP

    robot = get_scenario("pick-place").load_robot()
    qp = TorqueQP(robot, QPSettings(energy_rows=4))
    rng = np.random.default_rng(0)
    base = np.radians([-15.0, -69.0, -97.0, 98.0, 68.0, -94.0, 65.0])
    for trial in range(8):
        q = robot.q_from_angles(base + rng.normal(scale=0.3, size=robot.nv))
        v = rng.normal(scale=0.5, size=robot.nv) if trial < 4 else 0.999 * np.sign(rng.normal(size=7)) * robot.v_max
        state = qp.state(q, v)
        lo, hi = _qp_box(qp, state)
        u = rng.normal(size=3)
        w = (u / np.linalg.norm(u)) @ state.J[:3]
        actuation = Actuation(state.M, state.h, robot.tau_max, lo, hi)
        cheap, exact = actuation.strongest_retreat(w[None])[0], actuation.strongest_retreat(w[None], exact=True)[0]
        # the torque box alone, by scipy's HiGHS: the closed form is its optimum
        tau_only = linprog(w, A_ub=np.vstack([state.M, -state.M]),
                           b_ub=np.concatenate([robot.tau_max - state.h, robot.tau_max + state.h]),
                           bounds=[(None, None)] * robot.nv, method="highs").fun
        reference = _lp_min(w, state, robot.tau_max, lo, hi)
        assert cheap >= reference - 1e-6 * abs(reference)  # never more than the robot can do
        assert exact == pytest.approx(reference, rel=1e-5)
        if trial < 4:  # joints far from their speed limits: the acceleration box does not cut, the closed form is exact
            assert cheap == pytest.approx(tau_only, rel=1e-9) and cheap == pytest.approx(reference, rel=1e-5)
        else:  # a joint at 0.999 of its speed limit cuts the segment: the linear program is needed
            assert cheap > 0.5 * reference


def _tool_case(person: float, robot_closing: float):
    """The pick-place robot at its start, its tool point moving at `robot_closing` m/s along u = +x (no rotation),
    a chest capsule 0.3 m away along u walking into it at `person` m/s."""
    from mpc_mass.control import QPSettings, TorqueQP

    robot = get_scenario("pick-place").load_robot()
    model, fid = robot.model, robot.ee_frame_id
    q = robot.q_from_angles(np.radians([-15.0, -69.0, -97.0, 98.0, 68.0, -94.0, 65.0]))
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    u = np.array([1.0, 0.0, 0.0])
    v = np.linalg.pinv(J) @ np.concatenate([robot_closing * u, np.zeros(3)])
    pin.framesForwardKinematics(model, data, q)
    centre = data.oMf[fid].translation + 0.3 * u
    return robot, TorqueQP(robot, QPSettings(energy_rows=4)), q, v, u, centre, -person * u


def test_a_wrong_safety_key_is_named(tmp_path):
    text = get_scenario("pick-place").source
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "scenarios" / "pick-place.toml"
    path = tmp_path / "bad.toml"
    path.write_text(src.read_text().replace('contact = "geometry"', 'contakt = "geometry"'))
    assert text
    with pytest.raises(ScenarioError, match=r"bad.toml: unknown key\(s\) safety.contakt \(\[safety\]\); valid keys:"
                                            r" \['speed_scaling', 'qp_rows', 'contact'"):
        get_scenario(path)
    path.write_text(src.read_text().replace('contact = "geometry"', 'contact = "soft"'))
    with pytest.raises(ScenarioError, match=r"bad.toml: safety.contact: 'soft' is not one of"):
        get_scenario(path)


def test_compare_skips_or_refuses_formulations_that_do_not_apply():
    from mpc_mass.compare import applying_formulations
    from mpc_mass.formulations import load_formulation

    fixed, mpc = load_formulation("fixed"), load_formulation("mpc")
    assert fixed.tasks == ("hold", "path") and mpc.tasks == ("hold",)
    lines = []
    assert applying_formulations([fixed, mpc], "path", named=False, echo=lines.append) == [fixed]
    assert lines == ["skipping mpc: it applies to ['hold'] tasks, the scenario's is 'path'"]
    with pytest.raises(ValueError, match=r"formulation\(s\) mpc \(.*mpc.toml: tasks = \['hold'\]\) do not apply to a"
                                         r" 'path' task"):
        applying_formulations([fixed, mpc], "path", named=True)


def test_a_bad_tasks_key_in_a_formulation_is_named(tmp_path):
    from mpc_mass.formulations import load_formulation

    path = tmp_path / "f.toml"
    path.write_text('generator = "fixed"\ntasks = ["walk"]\n')
    with pytest.raises(ValueError, match=r"f.toml: tasks: \['walk'\] must be a non-empty list of \['hold', 'path'\]"):
        load_formulation(path)
