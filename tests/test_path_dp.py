"""The posture-path bound (`mpc_mass.bounds.path_dp`): its program against brute-force enumeration, its plan
re-checked outside it with Pinocchio and the pair law at the plan's own joint velocities, a single branch against
the time-optimal profile of the same caps, and the committed records rerun."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.bounds.path_clairvoyant import PathClairvoyant, PathClairvoyantSettings, interval_times, topp_speeds
from mpc_mass.bounds.path_dp import PathBoundSettings, PathDP, path_bound
from mpc_mass.episode.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
RECORDS = sorted((ROOT / "paper" / "path_bound").glob("*.json"))
STATIC = 1e6  # s: a time grid this coarse reads the person at t = 0 (and at 1e6 s) for the whole task


def _one_cycle(name: str):
    sc = get_scenario(name)
    return dataclasses.replace(sc, task=dataclasses.replace(sc.task, cycles=1))


def _numpy_law(dp: PathDP) -> PathClairvoyant:
    """Return the same scenario's pairs under the NumPy pair law (the program itself uses the compiled kernel)."""
    return PathClairvoyant(dp.scenario, PathClairvoyantSettings(samples=dp.settings.samples))


def _interval_time_by_hand(c0: float, c1: float, top: float, accel: float, ds: float, n: int = 4000) -> float:
    """Return the shortest time (s) over ds from c0 to c1 under |acceleration| ≤ accel and speed ≤ top, by the
    forward-backward passes on a fine grid of n steps (inf where the ends cannot be met)."""
    h = ds / n
    c = np.full(n + 1, top)
    c[0], c[-1] = c0, c1
    for k in range(1, n + 1):
        c[k] = min(c[k], np.sqrt(c[k - 1] ** 2 + 2 * accel * h))
    for k in range(n - 1, -1, -1):
        c[k] = min(c[k], np.sqrt(c[k + 1] ** 2 + 2 * accel * h))
    if c[0] < c0 - 1e-9 or c[-1] < c1 - 1e-9 or np.any(c[1:] + c[:-1] <= 0):
        return np.inf
    return float(np.sum(2 * h / (c[1:] + c[:-1])))


def _step_time(dp: PathDP, ref: PathClairvoyant, i: int, q_from: np.ndarray, q_to: np.ndarray, c0: float, c1: float,
               t0: float) -> float:
    """Return the time (s) of the step from sample i (angles q_from, speed c0 m/s) to i + 1 (q_to, c1), inf where it
    breaks a limit, by hand: the joint speeds, every pair under the NumPy law at the step's joint velocity per m/s
    of path (not the program's compiled W tables) at the two time-grid points around t0, the acceleration."""
    robot, ds, task = dp.robot, float(dp.grid.ds[i]), dp.scenario.task
    D = (q_to - q_from) / ds
    moving = np.abs(D) > 1e-12
    top = min(task.peak_speed_m_s, float(np.min(robot.v_max[moving] / np.abs(D[moving]))) if moving.any() else np.inf)
    keep, h = 1.0 - ref.contact.settings.margin, dp.settings.time_step_s
    caps = []
    for theta in (q_from, q_to):
        cap = np.inf
        for t in (np.floor(t0 / h) * h, (np.floor(t0 / h) + 1) * h):
            pairs = ref.pairs_at(robot.q_from_angles(theta), D, t)  # v_robot per m/s of path
            closing = pairs.v_robot > 1e-12
            if closing.any():
                cap = min(cap, float(np.min(keep * pairs.v_allowed[closing] / pairs.v_robot[closing])))
        caps.append(cap)
    if c0 > min(top, caps[0]) + 1e-12 or c1 > min(top, caps[1]) + 1e-12:
        return np.inf
    return _interval_time_by_hand(c0, c1, min(top, *caps), task.accel_limit_m_s2, ds)


def _best_by_enumeration(dp: PathDP, step_time) -> float:
    """Return the shortest task time (s) over every plan of a one-cycle, two-samples-per-segment instance (5 samples,
    at rest at 0, 2 and 4): every branch sequence from fixed_best's and every pair of interior speed levels, each
    step timed by `step_time(i, branch_from, branch_to, c_from, c_to)` (inf: not allowed; cached)."""
    B, S = dp.theta.shape[:2]
    cache: dict = {}
    best = np.inf
    for seq in itertools.product(range(B), repeat=S - 1):
        branches = (dp.fixed_best, *seq)
        for mid in itertools.product(range(len(dp.levels)), repeat=2):
            speeds = (0.0, dp.levels[mid[0]], 0.0, dp.levels[mid[1]], 0.0)
            t = 0.0
            for i in range(S - 1):
                key = (i, branches[i], branches[i + 1], speeds[i], speeds[i + 1])
                if key not in cache:
                    cache[key] = step_time(*key)
                t += cache[key]
                if not np.isfinite(t):
                    break
            best = min(best, t)
    return best


def test_the_program_is_the_best_of_every_feasible_plan():
    """Independent reference: every branch sequence and speed sequence of a small instance enumerated, each step
    checked by hand with the pair law at its own joint velocities."""
    dp = PathDP(_one_cycle("side-pass-pfl"), PathBoundSettings(samples=2, postures=4, yaw_offsets_deg=(), speeds=4,
                                                               time_step_s=STATIC))
    B, S = dp.theta.shape[:2]
    assert B >= 3 and S == 5 and list(np.flatnonzero(dp.grid.rest)) == [0, 2, 4]
    ref = _numpy_law(dp)
    best = _best_by_enumeration(dp, lambda i, j0, j1, c0, c1: _step_time(dp, ref, i, dp.theta[j0, i],
                                                                         dp.theta[j1, i + 1], c0, c1, 0.0))
    plan = dp.solve()
    assert np.isfinite(best)
    assert plan.task_time_s == pytest.approx(best, rel=1e-4)  # the by-hand interval times: a fine grid's


@pytest.mark.parametrize("seed", range(6))
def test_the_forward_pass_is_the_best_plan_on_random_pair_tables(seed):
    """Independent reference: every plan of a small instance enumerated, on random pair tables (so that any end of a
    step, departure or arrival, and any branch switch can be the one that binds), each step's caps by hand. The
    tables do not change with time here (where they do, the earliest arrival per state is not always the best)."""
    dp = PathDP(_one_cycle("side-pass-pfl"), PathBoundSettings(samples=2, postures=4, yaw_offsets_deg=(), speeds=5,
                                                               time_step_s=0.2))
    B, S = dp.theta.shape[:2]
    rng = np.random.default_rng(seed)
    W = rng.normal(size=(S, B, 6, dp.robot.nv))  # (sample, branch, pair, joint)
    allowed = rng.uniform(0.5, 3.0, size=(S, B, 6))
    dp.table = lambda i, j, k: (W[i, j], allowed[i, j])
    task = dp.scenario.task

    def step(i, j0, j1, c0, c1):
        ds = float(dp.grid.ds[i])
        D = (dp.theta[j1, i + 1] - dp.theta[j0, i]) / ds
        top = min(task.peak_speed_m_s, float(np.min(dp.robot.v_max / np.maximum(np.abs(D), 1e-300))))
        for sample, j in ((i, j0), (i + 1, j1)):
            beta = W[sample, j] @ D
            closing = beta > 1e-12
            if closing.any():
                top = min(top, float(np.min(allowed[sample, j][closing] / beta[closing])))
        if c0 > top + 1e-12 or c1 > top + 1e-12:
            return np.inf
        return _interval_time_by_hand(c0, c1, top, task.accel_limit_m_s2, ds, n=400)

    best = _best_by_enumeration(dp, step)
    assert np.isfinite(best)
    assert dp.solve().task_time_s == pytest.approx(best, rel=1e-3)


def test_a_blocked_start_waits_for_the_person():
    """Hand calculation: with the first sample's pairs allowing no closing speed until the third time step (a
    person in the way), the plan waits there at rest and is that much later than the same plan unblocked."""
    dp = PathDP(_one_cycle("side-pass-pfl"), PathBoundSettings(samples=2, postures=4, yaw_offsets_deg=(), speeds=5,
                                                               time_step_s=0.2, wait_s=1.0))
    B, S = dp.theta.shape[:2]
    rng = np.random.default_rng(3)
    W = np.abs(rng.normal(size=(S, B, 6, dp.robot.nv)))  # every pair closes on any forward joint motion
    allowed = rng.uniform(0.5, 3.0, size=(S, B, 6))
    dp.table = lambda i, j, k: (W[i, j], allowed[i, j])
    free = dp.solve()
    dp = PathDP(dp.scenario, dp.settings)
    dp.table = lambda i, j, k: (W[i, j], allowed[i, j] * (0.0 if i == 0 and k < 3 else 1.0))
    blocked = dp.solve()
    assert blocked.wait[0] == pytest.approx(0.6) and np.all(blocked.wait[1:] == 0.0)
    assert blocked.task_time_s == pytest.approx(free.task_time_s + 0.6, rel=1e-12)
    dp = PathDP(dp.scenario, dataclasses.replace(dp.settings, wait_s=0.4))
    dp.table = lambda i, j, k: (W[i, j], allowed[i, j] * (0.0 if i == 0 and k < 3 else 1.0))
    assert dp.solve() is None  # waiting longer than wait_s is not considered


@pytest.fixture(scope="module")
def side_pass():
    return path_bound(get_scenario("side-pass-pfl"), PathBoundSettings(samples=4, postures=3, speeds=8))


def test_the_free_plan_keeps_every_limit_rechecked_outside_the_program(side_pass):
    """Independent re-check: every branch sample's pose by Pinocchio's forward kinematics, the plan's times from its
    speeds, and every step's joint speeds, path acceleration and pairs by hand."""
    bound = side_pass
    sc = get_scenario("side-pass-pfl")
    dp = PathDP(sc, bound.settings)
    np.testing.assert_allclose(dp.theta, bound.theta, atol=0)
    model = dp.robot.model
    data = model.createData()
    for theta in bound.theta:
        for target, angles in zip(dp.grid.targets, theta):
            pin.framesForwardKinematics(model, data, dp.robot.q_from_angles(angles))
            placed = data.oMf[dp.robot.ee_frame_id]
            np.testing.assert_allclose(placed.translation, target.translation, atol=1e-9)
            np.testing.assert_allclose(placed.rotation[:, 2], target.rotation[:, 2], atol=1e-9)  # yaw free
    plan, ref = bound.free, _numpy_law(dp)
    assert plan.branch[0] == bound.fixed_best and plan.speed[dp.grid.rest].max() == 0.0
    assert plan.task_time_s == pytest.approx(plan.t[-1], rel=1e-12)
    assert np.all(plan.wait[plan.speed > 0] == 0.0)  # a wait only at rest
    for i in range(len(plan.t) - 1):
        depart = plan.t[i] + plan.wait[i]
        tau = _step_time(dp, ref, i, bound.theta[plan.branch[i], i], bound.theta[plan.branch[i + 1], i + 1],
                         plan.speed[i], plan.speed[i + 1], depart)
        assert plan.t[i + 1] - depart == pytest.approx(tau, rel=1e-4)
    s = bound.summary()
    assert s["free_s"] <= s["constant_s"] + 1e-12 <= s["branch_s"] + 2e-12  # the free plan may hold one branch


def test_one_branch_matches_the_time_optimal_profile_of_its_caps_on_a_fine_grid():
    """Independent reference: the forward-backward time-optimal profile (`topp_speeds`) on the same branch, each
    interval cut into 50 with the lower end's cap inside, under the caps `PathClairvoyant.caps` computes with the
    NumPy law; the program's speed levels and interval times differ from it by the discretisation only."""
    sc = _one_cycle("side-pass-pfl")
    dp = PathDP(sc, PathBoundSettings(samples=10, postures=1, yaw_offsets_deg=(), speeds=80, time_step_s=STATIC))
    theta, g, task, m = dp.theta[dp.fixed_best], dp.grid, sc.task, 50
    S = len(theta)
    ref = _numpy_law(dp)
    caps = np.minimum(ref.caps(theta, np.zeros(S)), ref.caps(theta, np.full(S, STATIC)))
    fine_caps = [caps[i] if k == 0 else min(caps[i], caps[i + 1]) for i in range(S - 1) for k in range(m)]
    fine_rest = [bool(g.rest[i]) and k == 0 for i in range(S - 1) for k in range(m)]
    fine_ds = np.repeat(g.ds / m, m)
    c = topp_speeds(np.array(fine_caps + [caps[-1]]), fine_ds, np.array(fine_rest + [bool(g.rest[-1])]),
                    task.peak_speed_m_s, task.accel_limit_m_s2)
    assert np.any(np.abs(np.diff(c**2)) >= 2 * task.accel_limit_m_s2 * fine_ds - 1e-9)  # the acceleration binds
    assert np.min(caps[~g.rest]) < task.peak_speed_m_s  # and so do the pairs
    topp = float(np.sum(interval_times(c, fine_ds)))
    plan = dp.solve(np.array([dp.fixed_best]))
    assert np.all(plan.speed <= caps + 1e-9)
    assert plan.task_time_s == pytest.approx(topp, rel=0.02)


RERUN_BRANCHES = 100  # records with more branches (the finer side-pass grid) are not rerun here: minutes, gigabytes


@pytest.mark.parametrize("path", RECORDS, ids=[p.stem for p in RECORDS])
def test_committed_records_rerun(path):
    """A second run: each committed record's times recomputed at its own settings (the quick ones), and its scored
    run's shares recomputed by hand from that run's summary.csv."""
    import csv

    record = json.loads(path.read_text())
    if "run" in record:
        with open(ROOT / record["run"]["dir"] / "summary.csv", newline="") as f:
            times = {r["formulation"]: float(r["task_time_s"]) for r in csv.DictReader(f)}
        for row in record["run"]["formulations"]:
            by_hand = 100 * (times["fixed_best"] - times[row["formulation"]]) / times["fixed_best"]
            assert row["vs_fixed_best_pct"] == pytest.approx(by_hand, abs=1e-9)
            if record["gain_pct"] >= 1.0:
                assert row["capture_pct"] == pytest.approx(100 * by_hand / record["gain_pct"], abs=1e-9)
            else:
                assert row["capture_pct"] is None
    if record["branches"] > RERUN_BRANCHES:
        pytest.skip(f"{path.name}: {record['branches']} branches, minutes to rerun")
    settings = PathBoundSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in record["settings"].items()})
    summary = path_bound(get_scenario(record["scenario"]), settings).summary()
    for key in ("branch_s", "constant_s", "free_s", "gain_pct", "branches", "switches"):
        assert summary[key] == pytest.approx(record[key], rel=1e-9, abs=1e-9)


def test_a_run_of_another_scenario_or_without_fixed_best_is_refused(tmp_path):
    """The capture is measured against the run's own fixed_best on the bound's scenario."""
    import shutil

    from mpc_mass.bounds.path_dp import score_run

    bound = path_bound(_one_cycle("side-pass-pfl"), PathBoundSettings(samples=2, postures=4, yaw_offsets_deg=(),
                                                                       speeds=4))
    with pytest.raises(ValueError, match="not of the bound's 'side-pass-pfl'"):
        score_run(bound, ROOT / "paper" / "figures" / "moving-pick-place-pfl")
    run = tmp_path / "run"
    run.mkdir()
    for name in ("config.json", "summary.csv"):
        shutil.copyfile(ROOT / "paper" / "figures" / "moving-side-pass-pfl" / name, run / name)
    lines = (run / "summary.csv").read_text().splitlines()
    (run / "summary.csv").write_text("\n".join(line for line in lines if not line.startswith("fixed_best,")) + "\n")
    with pytest.raises(ValueError, match="has no fixed_best"):
        score_run(bound, run)


def test_a_sweep_is_scored_per_person_against_its_own_bound_and_fixed_best(tmp_path):
    """`path_sweep` on a two-person sweep folder written by hand: each seed's bound equals the bound of that seed's
    randomised scenario computed directly, and the gains and the pooled share are the hand's."""
    from mpc_mass.bounds.path_sweep import path_stats, read_path_bound, sweep_path_bound
    from mpc_mass.episode.randomise import randomised

    settings = PathBoundSettings(samples=2, postures=4, yaw_offsets_deg=(), speeds=4)
    base = get_scenario("side-pass-pfl")
    times = {0: {"fixed_best": 9.0, "other": 8.9}, 1: {"fixed_best": 9.2, "other": 9.25}}
    (tmp_path / "cells").mkdir()
    for seed, variants in times.items():
        person = randomised(base.with_overrides(seed=seed))[0].human.params
        for variant, t in variants.items():
            cell = {"robot": base.robot, "scenario": base.name, "seed": seed, "duration_s": base.duration_s,
                    "randomise": True}
            row = {"variant": variant, "task_time_s": t, "task_unfinished": False, "contact_violations": 0,
                   "ssm_violations": 0}
            (tmp_path / "cells" / f"{seed}{variant}.json").write_text(json.dumps(
                {"id": f"{seed}{variant}", "cell": cell, "human_params": person, "row": row}))
    sweep_path_bound(tmp_path, settings, echo=lambda _: None)
    rows = read_path_bound(tmp_path)
    assert len(rows) == 4
    bounds = {s: path_bound(randomised(base.with_overrides(seed=s))[0], settings).summary()["gain_pct"]
              for s in times}
    for r in rows:
        assert r["gain_pct"] == pytest.approx(bounds[r["seed"]], rel=1e-12)
        t = times[r["seed"]]
        assert r["vs_fixed_best_pct"] == pytest.approx(100 * (t["fixed_best"] - t[r["variant"]]) / t["fixed_best"])
    other = next(s for s in path_stats(rows) if s["variant"] == "other")
    gains = [100 * (t["fixed_best"] - t["other"]) / t["fixed_best"] for t in times.values()]
    assert other["share_pct"] == pytest.approx(100 * np.mean(gains) / np.mean(list(bounds.values())))
    assert other["share_ci_low_pct"] <= other["share_pct"] <= other["share_ci_high_pct"]
    for p in (tmp_path / "cells").glob("*fixed_best.json"):
        p.unlink()
    with pytest.raises(ValueError, match="no finished fixed_best cell"):
        sweep_path_bound(tmp_path, settings, echo=lambda _: None)


def test_results_md_holds_the_records_values():
    """paper/results.md's path-bound values are the committed records' (`mpc-mass paper --path-bound` was run)."""
    from mpc_mass.paper.path_bound import path_bound_values
    from mpc_mass.paper.results import parse_results_json

    values = path_bound_values(ROOT / "paper" / "path_bound")
    parsed = parse_results_json((ROOT / "paper" / "results.md").read_text())
    assert values and {k: v for k, v in parsed.items() if k.startswith("path_bound_")} == values
    assert values["path_bound_side_pass_pfl_10_gain_pct"] == pytest.approx(
        100 * (1 - values["path_bound_side_pass_pfl_10_free_s"] / values["path_bound_side_pass_pfl_10_branch_s"]))


def test_fixed_best_by_the_path_program_scores_each_posture_on_its_own_branch():
    """`posture_scan.path_posture_bounds`: each posture's time is the program's on that posture's IK branch alone
    (built here directly), in the postures' order; a posture from which the path leaves reach scores inf."""
    from mpc_mass.bounds.posture_scan import path_posture_bounds
    from mpc_mass.bounds.self_motion import self_motion, spread
    from mpc_mass.episode.path import segments_of
    from mpc_mass.posture.branch_following import ik_branch

    sc = _one_cycle("side-pass-pfl")
    robot = sc.load_robot()
    target, q0 = sc.task_and_start(robot, start="fixed_best")
    curve, closed = self_motion(robot, target, q0)
    postures = [curve[k] for k in spread(curve, robot, 3, closed)] + [np.full(robot.nq, 3.0)]
    times = path_posture_bounds(sc, postures)
    assert len(times) == 4 and times[-1] == np.inf
    for q, t in zip(postures[:-1], times[:-1]):
        theta = ik_branch(robot, segments_of(sc.task), q, PathBoundSettings().samples).theta
        if np.any(theta < robot.q_min) or np.any(theta > robot.q_max):
            assert t == np.inf
            continue
        alone = PathDP(sc, PathBoundSettings(), branches=(theta[None], 0)).solve()
        assert t == pytest.approx(alone.task_time_s, rel=1e-12)


@pytest.mark.parametrize("name", ["pick-place-pfl", "side-pass-pfl"])
def test_the_stored_fixed_best_is_also_the_best_constant_posture_under_the_declared_motion(name):
    """What docs/scenarios.md says: the scan by the path program (the person moving) picks the posture stored from
    the scan by the whole-arm bound (the person as at t = 0)."""
    from mpc_mass.bounds.posture_scan import scan_fixed_best

    sc = get_scenario(name)
    best = scan_fixed_best(sc, bound="path").best_row
    np.testing.assert_allclose(best.q_deg, sc.baselines.fixed_best_q_deg, atol=1e-3)


SCORED_SWEEPS = sorted(p.parent.name for p in (ROOT / "paper" / "sweeps").glob("*/path_bound.csv"))


@pytest.mark.parametrize("name", SCORED_SWEEPS)
def test_a_scored_sweeps_shares_in_results_md_are_numpys_on_its_path_bound_csv(name):
    """results.md's per-variant bound values of a committed sweep recomputed here from its path_bound.csv: the mean
    gain over the same person's fixed_best, the mean bound, their ratio; every cell's gain from its task times."""
    import csv

    from mpc_mass.paper.results import parse_results_json

    with open(ROOT / "paper" / "sweeps" / name / "path_bound.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    values = parse_results_json((ROOT / "paper" / "results.md").read_text())
    assert len({(r["scenario"], r["seed"]) for r in rows}) >= 20
    for r in rows:
        t, base = float(r["task_time_s"]), float(r["fixed_best_s"])
        assert float(r["vs_fixed_best_pct"]) == pytest.approx(100 * (base - t) / base, rel=1e-9, abs=1e-12)
    for variant in {r["variant"] for r in rows}:
        sel = [r for r in rows if r["variant"] == variant]
        gain = np.mean([float(r["vs_fixed_best_pct"]) for r in sel])
        bound = np.mean([float(r["gain_pct"]) for r in sel])
        head = f"sweep_{name}_{variant}_path_bound"
        assert values[f"{head}_humans"] == len(sel)
        assert values[f"{head}_gain_mean_pct"] == pytest.approx(gain, rel=1e-12, abs=1e-12)
        assert values[f"{head}_bound_mean_pct"] == pytest.approx(bound, rel=1e-12)
        if bound >= 1.0:
            assert values[f"{head}_share_pct"] == pytest.approx(100 * gain / bound, rel=1e-12, abs=1e-12)
        else:
            assert f"{head}_share_pct" not in values
