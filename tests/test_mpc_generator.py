"""The `mpc` generator: human prediction modes, failed-solve accounting, the time-shifted warm start, `Plan.at`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from safety_reference import contact_speed, iso_table

from mpc_mass import load_robot
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.human import HumanBody, make_motion, perceive
from mpc_mass.ocp import OCPSettings, SolverSettings
from mpc_mass.ocp.solvers import OCPResult
from mpc_mass.posture import Context, Observation, Plan
from mpc_mass.posture.mpc import MPC, Settings

N, DT, PERIOD = 4, 0.05, 0.01


@pytest.fixture(scope="module")
def setup():
    robot = load_robot("lwr4plus")
    scenario = get_scenario("paper-circle")
    target, q0 = scenario.task_and_start(robot)
    motion = make_motion(scenario.human.motion, **scenario.human.params)
    body = HumanBody.adult(height=scenario.human.height_m)
    return robot, target, q0, motion, body


def make(setup, **settings) -> MPC:
    robot, target, q0, motion, body = setup
    s = Settings(ocp=OCPSettings(horizon=N, dt=DT), solver=SolverSettings(compiled=False), **settings)
    return MPC(robot, s, Context(target, q0, human_motion=motion, human_body=body, period_s=PERIOD))


def observation(setup, t=0.3, velocity=(0.4, -0.2, 0.0)) -> Observation:
    robot, target, q0, _, _ = setup
    human = target.translation + np.array([0.1, 0.9, -0.2])
    return Observation(t=t, q=q0, v=np.zeros(robot.nv), u=np.array([0.0, 1.0, 0.0]), d=0.9,
                       robot_point=target.translation, human_point=human, human_velocity=np.array(velocity))


def ee_directions(gen: MPC, params: np.ndarray) -> np.ndarray:
    """The (N+1)×3 directions u_dir,k of the human from the EE read back from the packed parameter vector."""
    return knot_params(gen, params)[:, :3]


def knot_params(gen: MPC, params: np.ndarray) -> np.ndarray:
    """The (N+1)×stride per-knot parameters: u_dir, U_pts, E, 1/m_H, c_h (per energy point), p_T, R_T."""
    nv, npts = gen.robot.nv, len(gen.ocp.points)
    stride = 3 + 3 * npts + 3 * npts + 12
    return params[2 * nv:].reshape(N + 1, stride)


def unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_constant_velocity_moves_the_predicted_point_by_v_t(setup):
    gen, obs = make(setup), observation(setup)
    ee = setup[1].translation
    expected = unit(obs.human_point + np.arange(N + 1)[:, None] * DT * obs.human_velocity - ee)  # by hand
    np.testing.assert_allclose(ee_directions(gen, gen.parameters(obs)), expected, atol=1e-12)
    assert np.linalg.norm(expected[-1] - expected[0]) > 0.05  # the prediction does move


def test_static_prediction_holds_the_point(setup):
    gen, obs = make(setup, prediction="static"), observation(setup)
    expected = unit(obs.human_point - setup[1].translation)
    np.testing.assert_allclose(ee_directions(gen, gen.parameters(obs)), np.tile(expected, (N + 1, 1)), atol=1e-12)


@pytest.mark.slow
def test_perfect_prediction_reads_the_scenario_motion(setup):
    _, target, _, motion, body = setup
    gen, obs = make(setup, prediction="perfect"), observation(setup, t=2.0)
    ee = target.translation
    expected = unit(np.array([perceive(body.in_world(motion.pose(obs.t + k * DT)), ee).human_point
                              for k in range(N + 1)]) - ee)
    got = ee_directions(gen, gen.parameters(obs))
    np.testing.assert_allclose(got, expected, atol=1e-12)
    # the observation's point and velocity are not used: not the constant-velocity prediction
    assert np.max(np.abs(got - ee_directions(make(setup), make(setup).parameters(obs)))) > 0.05
    assert np.linalg.norm(got[-1] - got[0]) > 1e-3  # the human walks during the horizon


def fake_result(gen: MPC, w: np.ndarray, *, success=True, solve_time_s=1e-4) -> OCPResult:
    n_g = gen.ocp.n_g
    return OCPResult(w=w, lam_g=np.arange(n_g, dtype=float), lam_x=-np.arange(len(w), dtype=float), f=1.0,
                     success=success, status="fake", iterations=3, solve_time_s=solve_time_s, eval_time_s=0.0)


def test_failed_solves_are_counted_and_the_plan_kept_whatever_the_solve_time(setup, monkeypatch):
    """A failed solve keeps the previous plan; a slow one is used like a fast one (latency is the simulator's)."""
    robot = setup[0]
    gen = make(setup)
    plan_w = gen.ocp.pack_trajectory(
        np.tile(robot.angles(setup[2]), (N + 1, 1)) + 0.01 * np.arange(N + 1)[:, None],
        np.full((N + 1, robot.nv), 0.2), np.zeros((N, robot.nv)),
    )
    outcomes = iter([dict(), dict(solve_time_s=2 * PERIOD), dict(success=False), dict(success=False,
                     solve_time_s=2 * PERIOD), dict()])
    monkeypatch.setattr(gen.solver, "solve", lambda *args: fake_result(gen, plan_w.copy(), **next(outcomes)))
    obs = observation(setup)
    first = gen.make_step(obs)
    assert gen.counters() == {"mpc_failures": 0} and first.plan.t0 == pytest.approx(obs.t)
    np.testing.assert_allclose(first.plan.theta, gen.ocp.trajectory(plan_w)[0], rtol=0, atol=1e-12)
    slow = gen.make_step(dataclasses.replace(obs, t=obs.t + PERIOD))
    assert gen.counters() == {"mpc_failures": 0}
    assert slow.plan is not first.plan and slow.plan.t0 == pytest.approx(obs.t + PERIOD)  # used: not wall-clock
    failed = gen.make_step(dataclasses.replace(obs, t=obs.t + 2 * PERIOD))
    assert gen.counters() == {"mpc_failures": 1} and failed.plan is slow.plan
    both = gen.make_step(dataclasses.replace(obs, t=obs.t + 3 * PERIOD))
    assert gen.counters() == {"mpc_failures": 2} and both.plan is slow.plan
    assert both.info["mpc_failures"] == 2
    fresh = gen.make_step(dataclasses.replace(obs, t=obs.t + 4 * PERIOD))
    assert fresh.plan is not slow.plan and fresh.plan.t0 == pytest.approx(obs.t + 4 * PERIOD)
    assert gen.counters() == {"mpc_failures": 2}


def test_warm_start_is_the_previous_solution_shifted_by_one_period_with_its_multipliers(setup, monkeypatch):
    robot, _, q0, _, _ = setup
    gen = make(setup)
    rng = np.random.default_rng(4)
    theta0 = robot.angles(q0)
    a = rng.uniform(-1, 1, (N, robot.nv))
    v = np.zeros((N + 1, robot.nv))
    theta = np.zeros((N + 1, robot.nv))
    theta[0], v[0] = theta0, rng.uniform(-0.3, 0.3, robot.nv)
    for k in range(N):  # the double integrator, by hand
        theta[k + 1] = theta[k] + v[k] * DT + 0.5 * a[k] * DT**2
        v[k + 1] = v[k] + a[k] * DT
    first_w = gen.ocp.pack_trajectory(theta, v, a)
    calls = []

    def solve(params, lbw, ubw, w0, lam_g, lam_x):
        calls.append((w0.copy(), lam_g, lam_x))
        return fake_result(gen, first_w.copy())

    monkeypatch.setattr(gen.solver, "solve", solve)
    obs = observation(setup)
    gen.make_step(obs)
    assert calls[0][1] is None and calls[0][2] is None  # cold start: no multipliers
    q_now, v_now = robot.q_from_angles(theta0 + 0.001), np.full(robot.nv, 0.05)
    gen.make_step(dataclasses.replace(obs, t=obs.t + PERIOD, q=q_now, v=v_now))
    w0, lam_g, lam_x = calls[1]
    previous = fake_result(gen, first_w)
    np.testing.assert_array_equal(lam_g, previous.lam_g)  # the previous solve's multipliers
    np.testing.assert_array_equal(lam_x, previous.lam_x)
    th_s, v_s, a_s = gen.ocp.trajectory(w0)
    # knot 0: the measured state; knots k ≥ 1: the previous plan at PERIOD + k·DT (hand: constant a per interval)
    np.testing.assert_allclose(th_s[0], theta0 + 0.001, atol=1e-12)
    np.testing.assert_allclose(v_s[0], v_now, atol=1e-12)
    for k in range(1, N + 1):
        s = PERIOD + k * DT
        if s >= N * DT:
            np.testing.assert_allclose(th_s[k], theta[N], atol=1e-12)
            np.testing.assert_allclose(v_s[k], 0.0, atol=1e-12)
            continue
        j = int(s / DT + 1e-9)
        r = s - j * DT
        np.testing.assert_allclose(th_s[k], theta[j] + v[j] * r + 0.5 * a[j] * r**2, atol=1e-12)
        np.testing.assert_allclose(v_s[k], v[j] + a[j] * r, atol=1e-12)
        if k < N:
            np.testing.assert_array_equal(a_s[k], a[j])


def test_plan_at_is_the_double_integrator():
    """θ0 = 0.2 rad, v0 = -0.5 rad/s, a = (2, -1, 0.5) rad/s² on 0.1 s intervals, knots by hand."""
    theta = np.array([[0.2], [0.16], [0.125], [0.0875]])
    v = np.array([[-0.5], [-0.3], [-0.4], [-0.35]])
    a = np.array([[2.0], [-1.0], [0.5]])
    plan = Plan(2.0, 0.1, np.hstack([theta, -theta]), np.hstack([v, -v]), np.hstack([a, -a]))
    for t, th, vel in [(2.0, 0.2, -0.5), (2.05, 0.1775, -0.4), (2.1, 0.16, -0.3), (2.25, 0.105625, -0.375),
                       (2.31, 0.0875, 0.0), (5.0, 0.0875, 0.0)]:  # beyond the horizon: at rest at θ_N
        got_theta, got_v = plan.at(t)
        np.testing.assert_allclose(got_theta, [th, -th], atol=1e-12, err_msg=str(t))
        np.testing.assert_allclose(got_v, [vel, -vel], atol=1e-12, err_msg=str(t))
    # just before the end of the horizon: the last interval's motion, continuous into θ_N
    got_theta, got_v = plan.at(2.3 - 1e-9)
    np.testing.assert_allclose(got_theta, [0.0875, -0.0875], atol=1e-9)
    np.testing.assert_allclose(got_v, [-0.35, 0.35], atol=1e-8)


def test_the_energy_rows_get_the_layers_contact_law(setup):
    # per energy point: E_max (transient: nothing to clamp against), 1/m_H of the region it faces and the person's
    # closing speed max(-u·v_h, 0) toward it, by hand from the ISO table and the static prediction's direction
    gen = make(setup, prediction="static")
    obs = dataclasses.replace(observation(setup, velocity=(0.0, -0.5, 0.0)), region="chest")
    robot, npts = gen.robot, len(gen.ocp.points)
    k0 = knot_params(gen, gen.parameters(obs))[0]
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, obs.q)
    e_max, _, _ = contact_speed("chest", False, 1.0)
    for j, frame in enumerate(gen.ocp.points):
        u = k0[3 + 3 * j:6 + 3 * j]
        np.testing.assert_allclose(u, unit(obs.human_point - data.oMf[robot.model.getFrameId(frame)].translation),
                                   atol=1e-12)
        assert k0[3 + 3 * npts + j] == pytest.approx(e_max, rel=1e-12)
        assert k0[3 + 4 * npts + j] == pytest.approx(1.0 / iso_table()["chest"]["effective_mass_kg"], rel=1e-12)
        assert k0[3 + 5 * npts + j] == pytest.approx(max(0.5 * u[1], 0.0), rel=1e-12)
        assert k0[3 + 5 * npts + j] > 0.1  # the person closes on every point: the term is not vacuous


@pytest.mark.slow
def test_perfect_prediction_moves_the_limbs(setup):
    # a person reaching (an articulated motion): the predicted closest points are those of the posed skeleton at
    # every knot, not of the body moved rigidly, and they differ where the arm reaches
    robot, target, q0, _, body = setup
    reach = make_motion("stand_and_reach", x=0.9, y=0.3, reach_time=0.6, hold=0.2, period=2.0, phase=0.0)
    gen = MPC(robot, Settings(ocp=OCPSettings(horizon=N, dt=DT), solver=SolverSettings(compiled=False),
                              prediction="perfect"),
              Context(target, q0, human_motion=reach, human_body=body, period_s=PERIOD))
    obs = observation(setup, t=0.2)
    ee = target.translation
    steps = obs.t + np.arange(N + 1) * DT
    posed = unit(np.array([perceive(body.skeleton.posed(reach, t), ee).human_point for t in steps]) - ee)
    rigid = unit(np.array([perceive(body.in_world(reach.pose(t)), ee).human_point for t in steps]) - ee)
    got = ee_directions(gen, gen.parameters(obs))
    np.testing.assert_allclose(got, posed, atol=1e-12)
    assert np.max(np.abs(got - rigid)) > 1e-3  # the limbs' motion is what differs


def test_a_shifted_start_farther_than_the_gap_from_the_measured_state_is_replaced_by_a_cold_one(setup, monkeypatch):
    """`warm_start_gap`: the previous plan at one period (the double integrator by hand) within the gap of the
    measured state is shifted (multipliers kept); farther, every knot starts at the measured state with no
    multipliers, counted as `mpc_cold_starts`."""
    robot, _, q0, _, _ = setup
    gen = make(setup, warm_start_gap=0.1)
    rng = np.random.default_rng(5)
    theta0, v0, a0 = robot.angles(q0), rng.uniform(-0.3, 0.3, robot.nv), rng.uniform(-1, 1, robot.nv)
    a = np.tile(a0, (N, 1))
    t = np.arange(N + 1)[:, None] * DT
    first_w = gen.ocp.pack_trajectory(theta0 + v0 * t + 0.5 * a0 * t**2, v0 + a0 * t, a)
    calls = []

    def solve(params, lbw, ubw, w0, lam_g, lam_x):
        calls.append((w0.copy(), lam_g))
        return fake_result(gen, first_w.copy())

    monkeypatch.setattr(gen.solver, "solve", solve)
    obs = observation(setup)
    gen.make_step(obs)
    theta_p, v_p = theta0 + v0 * PERIOD + 0.5 * a0 * PERIOD**2, v0 + a0 * PERIOD  # the plan one period on
    for dv, cold in ((0.05, False), (0.3, True)):
        q_now, v_now = robot.q_from_angles(theta_p), v_p + dv
        gen.make_step(dataclasses.replace(obs, t=obs.t + PERIOD, q=q_now, v=v_now))
        w0, lam_g = calls[-1]
        guess = gen.ocp.initial_guess(q_now, v_now)
        assert np.array_equal(w0, guess) == cold and (lam_g is None) == cold
        assert gen.counters()["mpc_cold_starts"] == int(cold)
    assert "mpc_cold_starts" not in make(setup).counters()  # no gap: never counted
