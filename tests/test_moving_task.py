"""Closed-loop moving tasks: the safety layer binds on `fixed` and E ≤ E_allowed when recomputed from the logs.

The recomputation uses nothing of `mpc_mass.safety.layer`: Pinocchio's M and frame Jacobian at the logged q, the logged
v, the scenario's true human capsules (`mpc_mass.human.body_at`) with finite-difference velocities of their end points,
each capsule's closest axis point found here, the ISO table (`mpc_mass.safety.iso15066`) and the braking credit's
formula as `scenarios/README.md` states it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.path import PathState
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.human import HumanBody, body_at, make_motion
from mpc_mass.safety.iso15066 import body_region, body_regions, max_transferred_energy

H = 1e-5  # s, central-difference step of the human's end points


def tool_point(robot, data, log, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the logged tick k's (J_v 3×nv, M⁻¹, tool point m, v rad/s) from Pinocchio, independent of the layer."""
    model, fid = robot.model, robot.ee_frame_id
    q, v = robot.q_from_angles(log["q"][k]), log["v"][k]
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    M = pin.crba(model, data, q)
    return J, np.linalg.inv(np.triu(M) + np.triu(M, 1).T), data.oMf[fid].translation.copy(), v


def recomputed_ratios(scenario, log) -> tuple[np.ndarray, np.ndarray]:
    """Return per tick the worst E / E_allowed over the tool point × every human capsule, and the worst E (J)."""
    robot = scenario.load_robot()
    data = robot.model.createData()
    body = HumanBody.adult(height=scenario.human.height_m)
    motion = make_motion(scenario.human.motion, **scenario.human.params)
    safety = scenario.safety
    ratios, energies = np.zeros(log.n), np.zeros(log.n)
    for k in range(log.n):
        t = log["t"][k]
        J, Minv, x, v = tool_point(robot, data, log, k)
        caps = body_at(body, motion, t)
        before, after = body_at(body, motion, t - H), body_at(body, motion, t + H)
        rows = []
        for i in range(len(caps)):
            a, b = caps.p0[i], caps.p1[i]
            ab = b - a
            s = 0.0 if ab @ ab < 1e-18 else float(np.clip((x - a) @ ab / (ab @ ab), 0.0, 1.0))
            c = a + s * ab
            dist = np.linalg.norm(c - x)
            u = (c - x) / dist
            va = (after.p0[i] - before.p0[i]) / (2 * H)
            vb = (after.p1[i] - before.p1[i]) / (2 * H)
            vh = (1 - s) * va + s * vb
            region = caps.regions[i]
            if caps.back_regions[i] is not None and u @ caps.forward > 0:
                region = caps.back_regions[i]
            m_r = 1.0 / (u @ J @ Minv @ J.T @ u)
            mu = 1.0 / (1.0 / body_region(region).effective_mass_kg + 1.0 / m_r)
            v_rel = u @ (J @ v) - u @ vh
            energy = 0.5 * mu * max(v_rel, 0.0) ** 2
            rows.append((dist - caps.radius[i], mu, energy, max_transferred_energy(region, safety.contact)))
        d = np.array([r[0] for r in rows])
        mu, energy, e_max = (np.array([r[j] for r in rows]) for j in (1, 2, 3))
        allowed = e_max + mu * safety.braking_decel_m_s2 * (d - d.min())
        ratios[k], energies[k] = np.max(energy / allowed), energy[np.argmax(energy / allowed)]
    return ratios, energies


@pytest.fixture(scope="module")
def fixed_episode():
    scenario = get_scenario("pick-place").with_overrides(duration_s=2.0)
    formulation = load_formulation("fixed")
    return scenario, formulation, run_episode(scenario, formulation)


@pytest.mark.slow
def test_fixed_is_speed_limited_on_a_fifth_of_the_ticks_with_no_violation(fixed_episode):
    scenario, _, log = fixed_episode
    robot = scenario.load_robot()
    row = summarize(log, robot, formulation="fixed", scenario=scenario.name, definition="khatib", seed=0)
    assert np.mean(log["speed_limited"]) >= 0.2
    assert row["speed_limited_fraction"] >= 0.2
    ratio, _ = recomputed_ratios(scenario, log)
    assert np.max(ratio) <= 1.0 + 1e-9
    assert row["energy_violations_true"] == 0 and row["energy_violations"] == 0
    # the layer logged what an independent computation gives (the worst pair's ratio), and it came near the limit
    np.testing.assert_allclose(log["e_ratio_true"], ratio, rtol=1e-6, atol=1e-9)
    assert np.max(ratio) > 0.9


@pytest.mark.slow
def test_the_qp_energy_rows_alone_hold_where_they_bind():
    base = get_scenario("pick-place").with_overrides(duration_s=1.5)
    scenario = dataclasses.replace(base, safety=dataclasses.replace(base.safety, speed_scaling=False))
    log = run_episode(scenario, load_formulation("fixed"))
    ratio, _ = recomputed_ratios(scenario, log)
    binding = ratio > 0.95
    assert np.sum(binding) >= 50  # without the cap the path runs at its nominal speed: the rows bind
    assert np.max(ratio) <= 1.0 + 1e-9
    assert np.all(log["qp_status"] == "optimal")


def _walking_cloud(scenario, duration_s: float, speed: float, frame_s: float = 0.01):
    """A point cloud of the scenario's own person (`HumanBody.adult` at the scenario's stand-and-reach spot, arms
    down), 5 points on each capsule's surface facing the robot base, walking rigidly toward the base at `speed`
    m/s and arriving at the scenario's spot at the end: (t (T,), frames (T, N, 3))."""
    p = scenario.human.params
    body = HumanBody.adult(height=scenario.human.height_m)
    toward = -np.array([p["x"], p["y"]]) / np.hypot(p["x"], p["y"])  # horizontal unit vector to the base
    yaw = float(np.arctan2(toward[1], toward[0]))
    t = np.arange(0.0, duration_s + 1e-9, frame_s)
    frames = []
    for tk in t:
        xy = np.array([p["x"], p["y"]]) - speed * (duration_s - tk) * toward
        caps = body.in_world((xy[0], xy[1], yaw))
        s = np.linspace(0.0, 1.0, 5)[:, None, None]
        axis = caps.p0[None] + s * (caps.p1 - caps.p0)[None]  # (5, K, 3)
        surface = axis + caps.radius[None, :, None] * np.array([toward[0], toward[1], 0.0])
        frames.append(surface.reshape(-1, 3))
    return t, np.array(frames)


def recomputed_cloud_ratios(scenario, log, t_frames, frames) -> np.ndarray:
    """Return per tick the worst E / E_allowed over the tool point × every cloud point × every ISO region.

    Independent of the layer: the held frame (the latest at or before t), its velocity the centroid's horizontal
    finite difference to the previous frame (the recording format's definition), Pinocchio's M and frame Jacobian,
    every region of the ISO table for every point (an unknown region may be any), the braking credit beyond the
    closest point as `scenarios/README.md` states it.
    """
    robot = scenario.load_robot()
    data = robot.model.createData()
    m_h = np.array([body_region(r).effective_mass_kg for r in body_regions()])
    e_max = np.array([max_transferred_energy(r, scenario.safety.contact) for r in body_regions()])
    centroids = frames.mean(axis=1)
    ratios = np.zeros(log.n)
    for k in range(log.n):
        t = log["t"][k]
        J, Minv, x, v = tool_point(robot, data, log, k)
        Lam_inv = J @ Minv @ J.T
        j = max(int(np.searchsorted(t_frames, t, side="right")) - 1, 0)
        vh = np.zeros(3)
        if j > 0:
            vh[:2] = (centroids[j, :2] - centroids[j - 1, :2]) / (t_frames[j] - t_frames[j - 1])
        diff = frames[j] - x
        d = np.linalg.norm(diff, axis=1)
        u = diff / d[:, None]
        m_r = 1.0 / np.einsum("pi,ij,pj->p", u, Lam_inv, u)
        v_rel = u @ (J @ v) - u @ vh
        mu = 1.0 / (1.0 / m_h[None, :] + 1.0 / m_r[:, None])  # (points, regions)
        energy = 0.5 * mu * np.maximum(v_rel, 0.0)[:, None] ** 2
        allowed = e_max[None, :] + mu * scenario.safety.braking_decel_m_s2 * (d - d.min())[:, None]
        ratios[k] = np.max(energy / allowed)
    return ratios


@pytest.mark.slow
def test_a_recorded_point_cloud_is_speed_limited_and_within_its_limits(tmp_path):
    # the scenario's person as a point cloud walking toward the robot at 0.05 m/s (below the lowest allowed speed
    # of any region, 0.08 m/s: the robot alone is to be limited): every cloud point is a candidate contact
    from mpc_mass.episode.simulate import Episode
    from mpc_mass.human import save_recording

    base = get_scenario("pick-place")
    duration = 3.0
    t_frames, frames = _walking_cloud(base, duration, 0.05)
    path = save_recording(tmp_path / "cloud.npz", t_frames, points=list(frames))
    scenario = dataclasses.replace(base, duration_s=duration,
                                   human=dataclasses.replace(base.human, motion="recorded", params={"path": str(path)},
                                                             random={}))
    # the pairs at the first tick: one per cloud point (the tool point, EE perception), the rows built
    episode = Episode(scenario, load_formulation("fixed"))
    data = episode.robot.model.createData()
    sensed = episode.sense(0.0, episode.q0, np.zeros(episode.robot.nv), data)
    safe = episode.safe(sensed, PathState(), data)
    assert len(safe.pairs.d) == frames.shape[1] and set(safe.pairs.region) == {"unknown"}
    assert safe.rows is not None and math.isfinite(safe.cap)
    log = run_episode(scenario, load_formulation("fixed"))
    row = summarize(log, scenario.load_robot(), formulation="fixed", scenario=scenario.name, definition="khatib",
                    seed=0)
    assert row["speed_limited_fraction"] > 0.5  # the layer is on: the cloud's strictest regions bind
    assert math.isfinite(row["energy_margin_min"]) and row["energy_violations_true"] == 0
    assert np.all(log["path_cap"] < 1e9)
    ratio = recomputed_cloud_ratios(scenario, log, t_frames, frames)
    np.testing.assert_allclose(log["e_ratio_true"], ratio, rtol=1e-6, atol=1e-9)
    assert np.max(ratio) <= 1.0 + 1e-9
    assert np.max(ratio) > 0.9  # and it came near the limit
