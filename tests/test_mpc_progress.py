"""The path MPC that plans its progress (`mpc_progress.toml`): the anticipated caps and the capped profile by hand,
the predicted cap against Pinocchio's M⁻¹ and the ISO/TS 15066 table, and the planned speed against the speed the
simulator's safety layer then applies."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.path import PathProgress, PathState, anticipated_caps
from mpc_mass.episode.scenarios import PathTask, Waypoint, get_scenario
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import load_formulation
from mpc_mass.model.capsules import CapsuleSet


def _task(length: float) -> PathTask:
    return PathTask(waypoints=(Waypoint((0.5, 0.0, 0.6), (180.0, 0.0, 0.0)),
                               Waypoint((0.5, length, 0.6), (180.0, 0.0, 0.0))),
                    peak_speed_m_s=0.5, accel_limit_m_s2=2.0, cycles=1, mode="back_and_forth")


def test_anticipated_caps_by_hand():
    """Lowered backward by at most dv per step: [inf, inf, inf, 0.2, 1.0] with dv = 0.1 gives [0.5, 0.4, 0.3, 0.2,
    1.0]; a rising cap is left as it is; a negative cap is refused."""
    np.testing.assert_allclose(anticipated_caps(np.array([math.inf, math.inf, math.inf, 0.2, 1.0]), 0.1),
                               [0.5, 0.4, 0.3, 0.2, 1.0], atol=1e-15)
    np.testing.assert_array_equal(anticipated_caps(np.array([0.1, 0.2, 0.3]), 0.1), [0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match="speeds >= 0"):
        anticipated_caps(np.array([0.1, -0.2]), 0.1)


def test_capped_profile_brakes_ahead_of_a_lower_cap_by_hand():
    """A 2 m segment from rest, steps of 0.05 s at 2 m/s² (0.1 m/s per step), peak 0.5 m/s, caps inf on the first
    four steps and 0.2 m/s after: anticipated [0.6, 0.5, 0.4, 0.3, 0.2, ...], so the speeds are 0.1, 0.2, 0.3, 0.3,
    0.2, 0.2, ... and s_k the semi-implicit sums (s⁺ = s + ṡ⁺ dt); without caps the ramp would reach 0.4 before
    the cap, and meeting it there would drop 0.2 m/s in one step."""
    progress = PathProgress(_task(2.0), 1e-3)
    caps = np.array([math.inf] * 4 + [0.2] * 6)
    states = progress.preview_states(PathState(), 0.05, 10, caps)
    speeds = [0.1, 0.2, 0.3, 0.3, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
    np.testing.assert_allclose([st.sdot for st in states[1:]], speeds, atol=1e-12)
    np.testing.assert_allclose([st.s for st in states], np.r_[0.0, np.cumsum(speeds) * 0.05], atol=1e-12)
    free = progress.preview_states(PathState(), 0.05, 10)
    assert free[4].sdot == pytest.approx(0.4)
    assert [p.translation[1] for p, _ in progress.preview(PathState(), 0.05, 10, caps)] == pytest.approx(
        [st.s for st in states], abs=1e-12)
    with pytest.raises(ValueError, match="3 caps for 10 steps"):
        progress.preview_states(PathState(), 0.05, 10, np.ones(3))


@pytest.fixture(scope="module")
def progress_episode():
    """A 1.5 s pick-place episode of mpc_progress, its generator's observations and references, and its log; the
    layer without a stop credit (`braking_fraction = 0`: contact within the limit alone), so that its cap binds."""
    import dataclasses

    f = load_formulation("mpc_progress")
    assert f.generator == "mpc_progress" and f.tasks == ("path",)
    scenario = get_scenario("pick-place").with_overrides(duration_s=1.5)
    scenario = dataclasses.replace(scenario, safety=dataclasses.replace(scenario.safety, braking_fraction=0.0))
    episode = Episode(scenario, f, SimSettings(progress=False))
    generator, calls = episode.generator, []
    step = generator.make_step
    generator.make_step = lambda obs: calls.append((obs, step(obs))) or calls[-1][1]
    log = episode.run()
    return episode, calls, log


@pytest.mark.slow
def test_predicted_cap_of_a_point_on_the_chest_by_hand(progress_episode):
    """The tool point at rest, a chest point 0.3 m away straight along the path tangent: the cap is (1 − margin) of
    the allowed closing speed of the law, recomputed by `safety_reference`'s brute-force march: a free contact
    (nothing behind the chest), E_max = F² / (2K) = 280² / (2 × 25 000) J (transient chest, the ISO/TS 15066 table),
    μ = (1/40 + 1/m_R)⁻¹ with m_R = 1 / (uᵀ J M⁻¹ Jᵀ u) from Pinocchio's M⁻¹ (rotor inertia on), the planner's
    braking at `braking_decel_m_s2` (it knows no torques), the tool as a point, the person at rest."""
    from safety_reference import allowed_speed_bruteforce, contact_speed

    episode, _, _ = progress_episode
    generator, robot = episode.generator, episode.robot
    model, data, q = robot.model, robot.model.createData(), episode.q0
    pin.framesForwardKinematics(model, data, q)
    tool = data.oMf[robot.ee_frame_id].translation.copy()
    u = np.array([0.0, 1.0, 0.0])
    chest = CapsuleSet(("torso",), ("chest",), (tool + 0.3 * u)[None, :], (tool + 0.3 * u)[None, :],
                       np.zeros(1), (None,))
    tangent = np.r_[u, 0.0, 0.0, 0.0]
    cap = generator.knot_cap(q, np.zeros(model.nv), tangent, chest, np.zeros((1, 2, 3)))
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    assert np.all(model.armature > 0)
    m_r = 1.0 / (u @ J @ pin.computeMinverse(model, data, q) @ J.T @ u)
    e_max, mu, v_c = contact_speed("chest", False, m_r)
    assert e_max == pytest.approx(280.0**2 / 50_000.0) and mu == pytest.approx(1.0 / (1.0 / 40.0 + 1.0 / m_r))
    safety = episode.safety
    allowed = allowed_speed_bruteforce(0.3, 0.0, v_c, safety.braking_decel_m_s2, T=1e-3,
                                       tau=0.0, Z=0.0, v_max=safety.human_speed_max_m_s,
                                       a_max=safety.human_accel_max_m_s2)
    assert safety.contact == "geometry" and safety.margin == pytest.approx(0.02)
    assert cap == pytest.approx((1.0 - safety.margin) * allowed, rel=2e-3)  # J⁺ damped by 1e-3, the march's steps


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="mpc_progress predicts the tool point's cap only; under the whole-arm law the "
                   "binding pair is a link (joint 5 on most capped ticks of this episode), so its planned speed misses "
                   "the applied one by about 0.14 m/s, as much as the uncapped profile (issue 28)")
def test_planned_speed_is_the_speed_the_safety_layer_then_applies(progress_episode):
    """Where the safety layer cuts the speed, the plan's speed for its first interval (at knot 1, 50 ms after the
    observation) is the path speed the simulator applies then to within 10 mm/s on average (4.6 mm/s measured),
    where the uncapped profile mpc_path places its knots on is off by more than 30 mm/s (0.14 m/s measured); no
    solve fails."""
    episode, calls, log = progress_episode
    path, dt = episode.path, episode.generator.ocp.dt
    realized, limited = log["path_sdot"], log["speed_limited"].astype(bool)
    planned, uncapped, at = [], [], []
    for obs, ref in calls:
        k = int(round(obs.t / episode.settings.dt)) + int(round(dt / episode.settings.dt))
        if k < len(realized) and limited[k] and "mpc_planned_sdot" in ref.info:
            at.append(k)
            planned.append(ref.info["mpc_planned_sdot"])
            uncapped.append(path.preview_states(obs.path_state, dt, 1)[1].sdot)
    assert len(at) > 50 and episode.generator.failures == 0
    err, err_uncapped = (float(np.mean(np.abs(np.array(x) - realized[at]))) for x in (planned, uncapped))
    assert err < 0.01 and err_uncapped > 0.03
