"""The walk bound (`mpc_mass.bounds.walk_bound`): its posture path against brute force, its allowed speeds against
Pinocchio and the ISO table by hand, its postures and path re-checked outside it, the committed records rerun."""

from __future__ import annotations

import itertools
import json
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.bounds.walk_bound import best_path, walk_bound
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.kinematics import frame_pose

ROOT = Path(__file__).resolve().parents[1]
RECORDS = sorted((ROOT / "paper" / "walk_bound").glob("*.json"))
REGIONS = {r["name"]: r for r in tomllib.loads(
    (ROOT / "mpc_mass" / "data" / "iso_ts_15066_body_regions.toml").read_text())["region"]}


def _speeds_by_hand(scenario, q: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Return the flange's transient allowed speed (m/s) at posture q toward the scenario's declared person at each
    time: m_R = 1 / (uᵀ J M⁻¹ Jᵀ u) from Pinocchio's CRBA and Jacobian, F / sqrt(mu K) from the data file."""
    from mpc_mass.human import HumanBody, Sensor, make_motion

    robot = scenario.load_robot()
    target, _ = scenario.task_and_start(robot)
    model, data = robot.model, robot.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    spec = scenario.human
    sensor = Sensor(make_motion(spec.motion, **spec.params), HumanBody.adult(height=spec.height_m))
    speeds = []
    for t in times:
        p = sensor.perceived(float(t)).closest_to(target.translation.copy())
        reg = REGIONS[p.region]
        m_r = 1.0 / float(p.u @ J @ np.linalg.solve(M, J.T @ p.u))
        mu = 1.0 / (1.0 / reg["effective_mass_kg"] + 1.0 / m_r)
        speeds.append(2.0 * reg["force_quasi_static_N"] / np.sqrt(mu * reg["spring_constant_N_per_mm"] * 1e3))
    return np.array(speeds)


@pytest.fixture(scope="module")
def bound():
    return walk_bound(get_scenario("paper-circle").with_overrides(duration_s=6.0), step_s=0.2, postures=40)


@pytest.mark.parametrize("seed", range(6))
def test_best_path_is_the_best_of_every_feasible_path(seed):
    """Independent reference: every path of a small instance enumerated."""
    rng = np.random.default_rng(seed)
    K, T = 4, 5
    speeds = rng.uniform(0.2, 1.0, size=(K, T))
    reachable = rng.uniform(size=(K, K)) < 0.5
    np.fill_diagonal(reachable, True)
    feasible = [p for p in itertools.product(range(K), repeat=T)
                if all(reachable[a, b] for a, b in zip(p, p[1:]))]
    best = max(sum(speeds[k, t] for t, k in enumerate(p)) for p in feasible)
    path = best_path(speeds, reachable)
    assert all(reachable[a, b] for a, b in zip(path, path[1:]))
    assert speeds[path, np.arange(T)].sum() == pytest.approx(best, rel=1e-12)


def test_allowed_speeds_are_pinocchio_and_the_iso_table_by_hand(bound):
    """m_R = 1 / (uᵀ J M⁻¹ Jᵀ u) with Pinocchio's CRBA (armature included) and Jacobian, then F / sqrt(mu K) with the
    region's values read from the data file (transient: twice the quasi-static force)."""
    scenario = get_scenario("paper-circle")
    robot = scenario.load_robot()
    target, _ = scenario.task_and_start(robot)
    model, data = robot.model, robot.model.createData()
    from mpc_mass.human import HumanBody, Sensor, make_motion

    spec = scenario.human
    sensor = Sensor(make_motion(spec.motion, **spec.params), HumanBody.adult(height=spec.height_m))
    for k in (0, bound.start, len(bound.postures) - 1):
        q = bound.postures[k]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        for t_index in (0, 7, len(bound.times_s) - 1):
            seen = sensor.perceived(float(bound.times_s[t_index])).closest_to(target.translation.copy())
            u = (seen.human_point - target.translation) / np.linalg.norm(seen.human_point - target.translation)
            m_r = 1.0 / float(u @ J @ np.linalg.solve(M, J.T @ u))
            region = REGIONS[bound.regions[t_index]]
            assert region["name"] == seen.region
            m_h, K = region["effective_mass_kg"], region["spring_constant_N_per_mm"] * 1e3
            mu = m_h * m_r / (m_h + m_r)
            v = 2.0 * region["force_quasi_static_N"] / np.sqrt(mu * K)
            assert bound.speeds[k, t_index] == pytest.approx(v, rel=1e-9)


def test_postures_hold_the_pose_and_the_path_keeps_the_joint_speeds(bound):
    """Re-checked outside the bound: Pinocchio's FK of every posture, the path's joint steps against v_max."""
    scenario = get_scenario("paper-circle")
    robot = scenario.load_robot()
    target, q0 = scenario.task_and_start(robot)
    for q in bound.postures:
        pose = frame_pose(robot, q)
        assert np.linalg.norm(pose.translation - target.translation) < 1e-9
        assert np.linalg.norm(pin.log3(pose.rotation.T @ target.rotation)) < 1e-9
    theta = np.array([robot.angles(q) for q in bound.postures[bound.path]])
    assert np.all(np.abs(np.diff(theta, axis=0)) <= robot.v_max * 0.2 + 1e-12)
    assert np.allclose(robot.angles(bound.postures[bound.start]), robot.angles(q0), atol=1e-9)
    # the best constant posture is one feasible path, the free choice bounds every path
    assert bound.start_mean <= bound.constant_mean <= bound.tracking_mean <= bound.free_mean + 1e-15


def test_the_fixed_best_command_stores_the_highest_mean_speed_of_a_hold_task(tmp_path, capsys):
    """`mpc-mass fixed-best` on a hold task writes the posture whose mean allowed speed, recomputed by hand from
    Pinocchio and the ISO table for every sampled posture, is the highest; an episode of `fixed_best` starts there."""
    from mpc_mass.cli import main
    from mpc_mass.episode.scenarios import load_scenario, scenario_path
    from mpc_mass.episode.simulate import Episode, SimSettings
    from mpc_mass.formulations import load_formulation

    text = scenario_path("paper-circle").read_text(encoding="utf-8")
    path = tmp_path / "circle.toml"
    path.write_text(text[: text.index("[baselines]")].replace("duration_s = 20.0", "duration_s = 4.0"))
    assert main(["fixed-best", str(path), "--write", "--postures", "30"]) == 0
    assert "wrote [baselines] fixed_best_q_deg" in capsys.readouterr().out
    scenario = load_scenario(path)
    robot = scenario.load_robot()
    bound = walk_bound(scenario, postures=30)
    means = [_speeds_by_hand(scenario, q, bound.times_s).mean() for q in bound.postures]
    best = int(np.argmax(means))
    np.testing.assert_allclose(scenario.baselines.fixed_best_q_deg, np.degrees(robot.angles(bound.postures[best])),
                               atol=1e-5)
    assert means[best] > means[bound.start]
    log = Episode(scenario.with_overrides(duration_s=0.05), load_formulation("fixed_best"),
                  SimSettings(progress=False)).run()
    np.testing.assert_allclose(np.degrees(log["q"][0]), scenario.baselines.fixed_best_q_deg, atol=1e-5)


def test_a_path_task_is_refused_with_its_name():
    with pytest.raises(ValueError, match="pick-place.*hold task"):
        walk_bound(get_scenario("pick-place"))


@pytest.mark.parametrize("record", RECORDS, ids=[r.stem for r in RECORDS])
def test_committed_records_rerun(record):
    """Second run: each committed record's numbers from the bound computed again with its settings."""
    saved = json.loads(record.read_text())
    scenario = get_scenario(saved["scenario"]).with_overrides(robot=saved["robot"],
                                                               rotor_inertia=saved["rotor_inertia"])
    again = walk_bound(scenario, **saved["settings"]).summary()
    for key in ("start_mean_m_s", "constant_mean_m_s", "tracking_mean_m_s", "free_mean_m_s",
                "tracking_vs_constant_pct"):
        assert again[key] == pytest.approx(saved[key], rel=1e-9), key
    assert again["regions"] == pytest.approx(saved["regions"])


def test_the_records_cover_the_shipped_redundant_arms():
    assert {json.loads(r.read_text())["robot"] for r in RECORDS} >= {"lwr4plus", "lwr4plus_cad", "panda", "xarm7"}


def test_logged_mean_speed_is_the_iso_table_by_hand():
    rng = np.random.default_rng(3)
    names = ["chest", "thighs_knees", "hands_fingers", "face"]
    regions = np.array([names[i] for i in rng.integers(0, len(names), size=50)], dtype=object)
    m = rng.uniform(1.0, 30.0, size=50)
    by_hand = []
    for mi, r in zip(m, regions):
        reg = REGIONS[r]
        mu = 1.0 / (1.0 / reg["effective_mass_kg"] + 1.0 / mi)
        by_hand.append(2.0 * reg["force_quasi_static_N"] / np.sqrt(mu * reg["spring_constant_N_per_mm"] * 1e3))
    from mpc_mass.bounds.walk_bound import logged_mean_speed

    assert logged_mean_speed(m, regions) == pytest.approx(np.mean(by_hand), rel=1e-12)


def test_a_compare_run_is_scored_at_its_logged_masses(tmp_path):
    """A short run of `fixed_best` and `fixed` on xarm7-circle: `fixed_best`'s logged mean speed is the one of its
    stored posture by hand (Pinocchio, the person's closest point at each tick, the ISO table), and the scores are
    refused for another scenario's bound."""
    from mpc_mass.bounds.walk_bound import score_run
    from mpc_mass.cli import main

    out = tmp_path / "run"
    assert main(["compare", "--scenario", "xarm7-circle", "--formulations", "fixed_best", "fixed", "--duration",
                 "1", "--no-oracle", "--workers", "1", "--out", str(out)]) == 0
    scenario = get_scenario("xarm7-circle").with_overrides(duration_s=1.0)
    bound = walk_bound(scenario, step_s=0.05, postures=30)
    rows = {r["formulation"]: r for r in score_run(bound, out)}
    _, q = scenario.task_and_start(scenario.load_robot(), "fixed_best")
    speeds = _speeds_by_hand(scenario, q, np.arange(1000) * 1e-3)
    assert rows["fixed_best"]["mean_speed_m_s"] == pytest.approx(np.mean(speeds), rel=1e-4)
    room = bound.tracking_mean - bound.constant_mean
    assert room > 0
    for r in rows.values():
        assert r["share_of_room_pct"] == pytest.approx(100 * (r["mean_speed_m_s"] - bound.constant_mean) / room)
    with pytest.raises(ValueError, match="not of the bound's"):
        score_run(walk_bound(get_scenario("paper-circle").with_overrides(duration_s=1.0), step_s=0.1, postures=10),
                  out)
    with pytest.raises(ValueError, match="the bound covers 2 s"):
        score_run(walk_bound(scenario.with_overrides(duration_s=2.0), step_s=0.1, postures=10), out)


def test_a_sweep_is_scored_per_human_at_its_cells_masses(tmp_path):
    """Two randomised xarm7-circle people, 1 s: each `fixed_best` cell's mean allowed speed is the one of the stored
    posture by hand against that person's circle (the randomised scenario rebuilt here), and the statistics are the
    rows' means."""
    from mpc_mass.bounds.walk_sweep import read_walk_bound, sweep_walk_bound, walk_stats
    from mpc_mass.episode.randomise import randomised
    from mpc_mass.sweep.run import run_sweep
    from mpc_mass.sweep.spec import sweep_from_dict

    spec = sweep_from_dict({"name": "walk_test", "robots": ["xarm7"], "scenarios": ["xarm7-circle"],
                            "formulations": ["fixed_best", "nullspace_gradient_motion"], "baseline": "fixed_best",
                            "seeds": {"start": 60100, "count": 2}, "duration_s": 1.0, "randomise": True})
    out = tmp_path / "sweep"
    run_sweep(spec, out, scheduler="serial", progress=False, figures=False)
    rows = sweep_walk_bound(out, step_s=0.05, postures=20, echo=lambda _: None)
    read = read_walk_bound(out)
    assert len(read) == len(rows) == 4
    for a, b in zip(read, rows):
        assert a["variant"] == b["variant"] and a["seed"] == b["seed"]
        assert a["mean_speed_m_s"] == pytest.approx(b["mean_speed_m_s"], rel=1e-12)
    for seed in (60100, 60101):
        scenario, _ = randomised(get_scenario("xarm7-circle").with_overrides(duration_s=1.0, seed=seed))
        _, q = scenario.task_and_start(scenario.load_robot(), "fixed_best")
        speeds = _speeds_by_hand(scenario, q, np.arange(1000) * 1e-3)
        row = next(r for r in rows if r["seed"] == seed and r["variant"] == "fixed_best")
        assert row["mean_speed_m_s"] == pytest.approx(np.mean(speeds), rel=1e-4)
        assert row["lowest_speed_m_s"] == pytest.approx(np.min(speeds), rel=1e-3)
    for s in walk_stats(rows):
        sel = [r for r in rows if r["variant"] == s["variant"]]
        assert s["n"] == 2 and s["gain_mean_pct"] == pytest.approx(np.mean([r["vs_constant_pct"] for r in sel]))
