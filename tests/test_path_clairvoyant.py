"""The path task's clairvoyant NLP (`mpc_mass.bounds.path_clairvoyant`) on a short side pass: its fixed-posture plan
against the time-optimal passes on a standing person, its free plan re-checked with Pinocchio and the NumPy law; the
committed records (`paper/path_clairvoyant/`) re-checked and their loop replays run again."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.bounds.path_clairvoyant import (
    PathClairvoyant,
    PathClairvoyantSettings,
    PathPlan,
    interval_times,
    topp_speeds,
)
from mpc_mass.bounds.path_plan_check import check_plan
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.paper.path_clairvoyant import usable

SAMPLES = 4


def _short_pass(standing: bool):
    """Return side-pass-pfl with one cycle; `standing`: the person's arm hangs for the whole task (a still person)."""
    sc = get_scenario("side-pass-pfl")
    params = dict(sc.human.params)
    if standing:
        params.update(period=1000.0, phase=10.0)  # the reach (2 s of each 1000 s cycle) is over before t = 0
    return dataclasses.replace(sc, task=dataclasses.replace(sc.task, cycles=1),
                               human=dataclasses.replace(sc.human, params=params))


def test_topp_passes_by_hand():
    """Two intervals of 1 m from rest to rest, accel 2 m/s², the middle capped at 1 m/s: c = (0, 1, 0) and each
    interval takes 2 Δs / (0 + 1) = 2 s; uncapped the middle reaches √(2 a Δs) = 2 m/s."""
    ds, rest = np.array([1.0, 1.0]), np.array([True, False, True])
    c = topp_speeds(np.array([np.inf, 1.0, np.inf]), ds, rest, peak=10.0, accel=2.0)
    assert c == pytest.approx([0.0, 1.0, 0.0]) and interval_times(c, ds) == pytest.approx([2.0, 2.0])
    assert topp_speeds(np.full(3, np.inf), ds, rest, 10.0, 2.0)[1] == pytest.approx(2.0)


@pytest.fixture(scope="module")
def standing():
    sc = _short_pass(standing=True)
    return PathClairvoyant(sc, PathClairvoyantSettings(samples=SAMPLES, posture="branch"))


def test_the_fixed_posture_nlp_is_the_time_optimal_profile_on_a_still_person(standing):
    """With the posture fixed and the person still, every cap is a constant: IPOPT's plan must take the time of
    the forward and backward passes (an independent algorithm) over the caps the NumPy law gives."""
    plan = standing.solve()
    assert plan.ok, plan.status
    g, task = standing.grid, standing.scenario.task
    caps = standing.caps(plan.theta, np.zeros(len(g.rest)))
    c = topp_speeds(caps, g.ds, g.rest, task.peak_speed_m_s, task.accel_limit_m_s2)
    free_run = topp_speeds(np.full(len(caps), np.inf), g.ds, g.rest, task.peak_speed_m_s, task.accel_limit_m_s2)
    assert np.any(c < free_run - 0.05)  # the caps bind somewhere: not the acceleration limit alone
    assert plan.task_time_s == pytest.approx(float(np.sum(interval_times(c, g.ds))), rel=1e-5)


@pytest.mark.slow
def test_the_free_plan_is_no_slower_and_meets_what_it_claims_outside_the_nlp():
    """On the moving person: the free posture's plan is at most the branch's time, and re-checked with Pinocchio's
    kinematics and the NumPy pair law it holds the pose, the joint ranges and speeds, the path acceleration, the
    timing and every pair's limit at the samples (the midpoints are reported, not claimed)."""
    sc = _short_pass(standing=False)
    branch = PathClairvoyant(sc, PathClairvoyantSettings(samples=SAMPLES, posture="branch"))
    free = PathClairvoyant(sc, PathClairvoyantSettings(samples=SAMPLES, posture="free"))
    b, f = branch.solve(), free.solve()
    assert b.ok and f.ok, (b.status, f.status)
    assert f.task_time_s <= b.task_time_s + 1e-6
    for pc, plan in ((branch, b), (free, f)):
        chk = check_plan(pc, plan)
        assert chk.pose_error_m < 1e-6 and chk.pose_error_rad < 1e-6
        assert chk.joint_range_rad <= 1e-8 and chk.joint_speed_ratio <= 1.0 + 1e-6
        assert chk.accel_ratio <= 1.0 + 1e-6 and chk.timing_m >= -1e-7
        assert chk.pair_ratio <= 1.0 + 1e-4
        assert math.isfinite(chk.pair_ratio_mid) and chk.pose_error_mid_m < 0.05


# ---------------------------------------------------------------- the committed records (paper/path_clairvoyant/)
ROOT = Path(__file__).resolve().parents[1]
RECORDS = sorted((ROOT / "paper" / "path_clairvoyant").glob("*.json"))


def _values() -> dict[str, float]:
    from mpc_mass.paper.results import parse_results_json

    return parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))


def _plan(record: dict, key: str) -> PathPlan:
    p = record[key]
    t = np.asarray(p["t"])
    return PathPlan(t, np.asarray(p["theta"]), np.asarray(p["c"]), float(t[-1]), key, p["status"], p["iterations"],
                    p["wall_s"], p["pairs_kept"], 1)


def test_a_plan_is_replayed_only_if_it_holds_the_path_the_pairs_and_the_timing():
    ok = {"pose_error_m": 1e-12, "pair_ratio": 0.999, "timing_m": 0.0}
    assert usable(ok)
    for key, bad in (("pose_error_m", 0.2), ("pair_ratio", 1.12), ("timing_m", -0.1)):  # the 40-sample free plan's
        assert not usable({**ok, key: bad}), key


def test_there_are_records_and_results_md_quotes_their_times_and_gain():
    assert RECORDS, "no committed path clairvoyant record"
    values = _values()
    for path in RECORDS:
        record = json.loads(path.read_text(encoding="utf-8"))
        key = "path_clairvoyant_" + path.stem.replace("-", "_") + "_"
        b, f = record["branch"]["task_time_s"], record["free"]["task_time_s"]
        assert values[key + "branch_s"] == b and values[key + "free_s"] == f
        assert values[key + "gain_pct"] == pytest.approx(100.0 * (b - f) / b, rel=1e-12)
        assert record["free"]["t"][-1] == pytest.approx(f, rel=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("path", RECORDS, ids=[p.stem for p in RECORDS])
def test_a_committed_free_plan_rechecked_with_pinocchio_holds_the_pose_and_the_pairs_at_its_samples(path):
    """The committed plan, re-checked now by Pinocchio's kinematics and the NumPy pair law (not the NLP's symbolic
    law): the pose and every pair's limit at the samples, as results.md's table claims; and its time is its grid's."""
    record = json.loads(path.read_text(encoding="utf-8"))
    sc = get_scenario(record["scenario"])
    pc = PathClairvoyant(sc, PathClairvoyantSettings(samples=record["settings"]["samples"], posture="free"))
    plan = _plan(record, "free")
    assert np.asarray(record["arclength_m"]) == pytest.approx(np.r_[0.0, np.cumsum(pc.grid.ds)], abs=1e-12)
    chk = check_plan(pc, plan)
    if usable(record["free"]["check"]):
        assert chk.pose_error_m < 1e-6 and chk.joint_range_rad <= 1e-8 and chk.joint_speed_ratio <= 1.0 + 1e-6
        assert chk.pair_ratio <= 1.0 + 1e-3 and chk.timing_m >= -1e-6
    else:  # an NLP stopped far from feasible: the re-check finds what the record says, and results.md replays nothing
        assert not usable(dataclasses.asdict(chk))
        assert chk.pose_error_m == pytest.approx(record["free"]["check"]["pose_error_m"], rel=1e-9)
        assert "path_clairvoyant_" + path.stem.replace("-", "_") + "_replay_free_s" not in _values()
    assert chk.pair_ratio_mid == pytest.approx(_values()["path_clairvoyant_" + path.stem.replace("-", "_")
                                                         + "_free_pair_ratio_mid"], rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("path", RECORDS, ids=[p.stem for p in RECORDS])
def test_the_replayed_free_plan_runs_again_to_results_md_time(path):
    """A second run of the loop replaying the committed free plan gives results.md's task time and violations."""
    from mpc_mass.paper.path_clairvoyant import replay_values

    values, key = _values(), "path_clairvoyant_" + path.stem.replace("-", "_") + "_"
    if not usable(json.loads(path.read_text(encoding="utf-8"))["free"]["check"]):
        pytest.skip("this record's free plan breaks its constraints: it is not replayed (checked above)")
    again = replay_values(path, only=("replay_free",))
    assert again["replay_free_s"] == pytest.approx(values[key + "replay_free_s"], rel=1e-9)
    assert again["replay_free_ssm_violations"] == values[key + "replay_free_ssm_violations"]
