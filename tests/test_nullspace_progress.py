"""`nullspace_progress`: the path-speed caps of a posture against an independent finite difference of the path's
motion, the soft minimum by hand, and the ascent against the objective's own directional derivatives."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.control import TaskAxes
from mpc_mass.episode.baselines import fixed_best_start
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.model.link_capsules import offset_in_frame
from mpc_mass.posture import nullspace_progress
from mpc_mass.safety.progress import soft_min

SCENARIO = "side-pass-pfl"  # power and force limiting alone: the caps bind from rest; the tool's yaw free


@pytest.fixture(scope="module")
def captured():
    """Return (generator, the observations it was given, the log) over 1 s of side-pass-pfl."""
    seen = []
    original = nullspace_progress.NullspaceProgress.make_step

    def recording(self, obs):
        seen.append((self, obs))
        return original(self, obs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(nullspace_progress.NullspaceProgress, "make_step", recording)
        scenario = get_scenario(SCENARIO).with_overrides(duration_s=1.0)
        log = run_episode(scenario, load_formulation("nullspace_progress"), SimSettings(progress=False))
    assert log.generator_failures == 0
    return seen[0][0], [obs for _, obs in seen], log


def test_soft_min_by_hand():
    x = np.array([1.0, 2.0, math.inf])
    want = -0.1 * math.log(math.exp(-10.0) + math.exp(-20.0) + math.exp(-30.0))
    assert soft_min(x, 3.0, 0.1) == pytest.approx(want, rel=1e-12)
    assert 1.0 - 0.1 * math.log(3) <= soft_min(x, 3.0, 0.1) <= 1.0
    assert soft_min(np.array([math.inf]), 0.7, 0.02) == pytest.approx(0.7, abs=1e-15)  # nothing closes: the peak
    assert soft_min(x, 3.0, 1e-4) == pytest.approx(1.0, abs=1e-12)


def test_each_pairs_cap_is_its_allowed_speed_over_the_closing_speed_the_path_gives_it(captured):
    """c_i (1 − margin) v_allowed / β_i: β_i recomputed as the robot point's displacement along u (the point fixed in
    its link) when the joints move by the path's J⁺ ξ (Pinocchio FK, central difference, undamped pseudo-inverse)."""
    gen, observations, _ = captured
    obs = observations[-1]
    robot, probe = gen.robot, gen._probe
    model, data = robot.model, robot.model.createData()
    tangent = gen._path.segment(obs.path_state).tangent
    pairs = probe.pairs(obs.q, obs.human, obs.human_velocity)
    caps = probe.caps(obs.q, tangent, obs.human, obs.human_velocity)
    axes = TaskAxes(get_scenario(SCENARIO).task.free_axes)
    fid = robot.ee_frame_id
    J = pin.computeFrameJacobian(model, data, obs.q, fid, pin.LOCAL_WORLD_ALIGNED)
    R = data.oMf[fid].rotation
    dq = np.linalg.pinv(axes.reduce(J, R)) @ axes.reduce(tangent, R)  # rad per m of path
    frames = (fid,) + probe._link_frames
    margin = get_scenario(SCENARIO).safety.margin
    checked = 0
    for i in range(len(caps)):
        frame = frames[int(pairs.body[i])]
        pin.framesForwardKinematics(model, data, obs.q)
        offset = offset_in_frame(data.oMf[frame], pairs.robot_point[i])
        eps = 1e-6
        ends = []
        for sign in (1.0, -1.0):
            pin.framesForwardKinematics(model, data, pin.integrate(model, obs.q, sign * eps * dq))
            ends.append(data.oMf[frame].act(offset))
        beta = float(pairs.u[i] @ (ends[0] - ends[1])) / (2 * eps)
        if beta > 1e-3:
            assert caps[i] == pytest.approx((1 - margin) * pairs.v_allowed[i] / beta, rel=1e-4)
            checked += 1
        elif beta < -1e-3:
            assert caps[i] == math.inf
    assert checked >= 3


def test_the_ascent_is_the_null_space_gradient_of_the_soft_minimum(captured):
    """g lies in the task's null space (Pinocchio's Jacobian), its size is Φ's derivative along it (central
    difference with a step 10× smaller than the generator's), and Φ rises along it."""
    gen, observations, _ = captured
    robot, model = gen.robot, gen.robot.model
    # the tick where the posture matters most: the largest ascent of the episode's observations
    obs = max(observations, key=lambda o: np.linalg.norm(gen.ascent(o.q, o)[0]))
    g, phi = gen.ascent(obs.q, obs)
    assert phi < gen._peak and np.linalg.norm(g) > 0.05
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, obs.q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    rows = TaskAxes(get_scenario(SCENARIO).task.free_axes).reduce(J, data.oMf[robot.ee_frame_id].rotation)
    assert np.linalg.norm(rows @ g) < 1e-9 * np.linalg.norm(g)
    n = g / np.linalg.norm(g)
    h = 1e-4
    up = gen.objective(pin.integrate(model, obs.q, h * n), obs)
    down = gen.objective(pin.integrate(model, obs.q, -h * n), obs)
    assert (up - down) / (2 * h) == pytest.approx(np.linalg.norm(g), rel=0.05)
    assert up > phi > down


def test_the_episode_starts_at_fixed_best_and_logs_the_objective(captured):
    gen, _, log = captured
    scenario = get_scenario(SCENARIO)
    _, want = fixed_best_start(scenario, gen.robot)
    assert np.allclose(log["q"][0], want, atol=1e-12)
    assert np.allclose(want, np.radians(scenario.baselines.fixed_best_q_deg), atol=1e-4)
    cap = log["gen_path_cap_ref"]
    ran = np.isfinite(cap)
    assert ran.sum() >= 90 and np.all(cap[ran] <= get_scenario(SCENARIO).task.peak_speed_m_s + 1e-12)


def test_on_a_hold_task_the_reference_stays_at_the_start_posture():
    """No path speed to raise on a hold task: the reference is the start posture at every call (an episode of
    paper-circle, whose person walks around the robot)."""
    from mpc_mass.episode.scenarios import Baselines

    scenario = get_scenario("paper-circle").with_overrides(duration_s=0.05)
    robot = scenario.load_robot()
    q0 = scenario.task_and_start(robot)[1]
    scenario = dataclasses.replace(scenario, baselines=Baselines(tuple(np.degrees(robot.angles(q0)).tolist())))
    log = run_episode(scenario, load_formulation("nullspace_progress"), SimSettings(progress=False))
    assert log.generator_failures == 0 and np.all(np.isnan(log["gen_path_cap_ref"][log["gen_ran"]]))
    assert np.max(np.abs(log["q"] - q0)) < 1e-3  # held against gravity by the QP around q_des = q0
