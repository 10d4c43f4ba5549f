"""The moving-task part of the paper against hand calculations, Pinocchio and the committed pick-place run."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.paper.moving import (
    BOUND_GRID,
    OTHER_SCENARIOS,
    ChestContact,
    bound_key,
    bound_times,
    moving_markdown,
    moving_values,
    read_rows,
    scenario_key,
    time_optimal_segment,
)
from mpc_mass.paper.results import parse_results_json

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "paper" / "figures" / "moving"


@pytest.mark.parametrize("length, v_max, accel, expected", [
    (0.6, 0.7, 3.0, 0.6 / 0.7 + 0.7 / 3.0),  # trapezoid: cruise L/v plus v/a of ramps
    (0.1, 1.0, 3.0, 2.0 * math.sqrt(0.1 / 3.0)),  # triangle: the peak sqrt(a L) stays below v_max
])
def test_time_optimal_segment_is_the_trapezoid_by_hand(length, v_max, accel, expected):
    n = 20001
    assert time_optimal_segment(length / (n - 1), np.full(n, v_max), accel) == pytest.approx(expected, rel=1e-3)


def test_a_slow_stretch_costs_its_length_over_its_speed_plus_the_ramps_into_and_out_of_it():
    n, length, accel = 30001, 0.6, 3.0
    s = np.linspace(0.0, length, n)
    v = np.where((s > 0.2) & (s < 0.4), 0.3, 0.7)
    # by hand: ramp 0→0.7 (0.7/3 s, 0.0817 m), cruise at 0.7, ramp down to 0.3 before 0.2 m, 0.2 m at 0.3,
    # ramp up after 0.4 m, cruise, ramp 0.7→0
    ramp = (0.7 - 0.3) / accel  # s between 0.7 and 0.3
    ramp_len = (0.7 ** 2 - 0.3 ** 2) / (2 * accel)  # m
    stop_len = 0.7 ** 2 / (2 * accel)
    cruise = (length - 0.2 - 2 * ramp_len - 2 * stop_len) / 0.7
    expected = 2 * 0.7 / accel + 2 * ramp + 0.2 / 0.3 + cruise
    assert time_optimal_segment(length / (n - 1), v, accel) == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("peak, accel", [(0.7, 3.0), (1.5, 10.0)])
def test_bound_times_of_one_capped_and_one_free_leg_by_hand(peak, accel):
    """A closing leg capped below the peak everywhere and a leg that never closes (inf): trapezoids by hand."""
    n, length, cap = 20001, 0.6, 0.4
    legs = [(length / (n - 1), np.full(n, cap), np.full(n, 0.5)), (length / (n - 1), np.full(n, np.inf),
                                                                     np.full(n, np.inf))]
    trapezoid = lambda v: length / v + v / accel  # noqa: E731 (both legs are long enough to cruise)
    out = bound_times(legs, 3, peak, accel)
    assert out["fixed_s"] == pytest.approx(3 * (trapezoid(cap) + trapezoid(peak)), rel=1e-3)
    assert out["lowest_s"] == pytest.approx(3 * (trapezoid(0.5) + trapezoid(peak)), rel=1e-3)
    assert out["gain_pct"] == pytest.approx(100 * (1 - out["lowest_s"] / out["fixed_s"]), rel=1e-12)


def test_results_md_bound_grid_holds_the_shipped_task_as_its_first_entry():
    """The grid's entry at the task's own peak and acceleration is the bound computed for the task itself."""
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    task = get_scenario("pick-place").task
    assert BOUND_GRID[0] == (task.peak_speed_m_s, task.accel_limit_m_s2)
    assert values[bound_key(*BOUND_GRID[0])] == pytest.approx(values["moving_bound_gain_pct"], rel=1e-12)
    gains = [values[bound_key(v, a)] for v, a in BOUND_GRID]
    assert min(gains) == gains[0] and max(gains) == gains[-1]  # a faster task leaves choosing postures more to gain


def test_allowed_speed_of_the_chest_by_hand():
    contact = ChestContact.of(get_scenario("pick-place"))  # free contact: F 2 × 140 N, K 25 N/mm, m_H 40 kg
    m_r = 4.0
    mu = 1.0 / (1.0 / 40.0 + 1.0 / m_r)
    assert contact.speed(m_r) == pytest.approx(280.0 / math.sqrt(mu * 25e3), rel=1e-12)  # v = F / sqrt(mu K)


def test_chest_contact_mass_is_pinocchios_and_the_lowest_is_not_above_it():
    scenario = get_scenario("pick-place")
    contact = ChestContact.of(scenario)
    robot = contact.robot
    target, q_start = scenario.task_and_start(robot)
    target = pin.SE3(target.rotation, target.translation + np.array([0.1, 0.05, 0.0]))
    q, u, m_q, m_low = contact.at(target, q_start)
    model, data = robot.model, robot.model.createData()
    fid = robot.ee_frame_id
    pin.framesForwardKinematics(model, data, q)
    assert np.allclose(data.oMf[fid].homogeneous, target.homogeneous, atol=1e-9)
    M = pin.crba(model, data, q)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
    assert m_q == pytest.approx(1.0 / (u @ J @ np.linalg.solve(M, J.T) @ u), rel=1e-9)
    assert np.linalg.norm(u) == pytest.approx(1.0) and m_low <= m_q + 1e-12


def test_moving_values_by_hand():
    rows = [{"formulation": "fixed", "task_time_s": 8.0, "speed_limited_fraction": 0.5, "path_speed_mean": 0.4,
             "contact_violations": 0.0, "ssm_violations": 0.0, "path_error_max_mm": 1.0, "m_u_mean": 4.0,
             "task_unfinished": "False"},
            {"formulation": "a", "task_time_s": 7.6, "speed_limited_fraction": 0.25, "path_speed_mean": 0.42,
             "contact_violations": 0.0, "ssm_violations": 0.0, "path_error_max_mm": 2.0, "m_u_mean": 3.0,
             "task_unfinished": "False"},
            {"formulation": "b", "task_time_s": 7.0, "speed_limited_fraction": 0.2, "path_speed_mean": 0.5,
             "contact_violations": 3.0, "ssm_violations": 0.0, "path_error_max_mm": 2.0, "m_u_mean": 2.0,
             "task_unfinished": "False"}]
    values = moving_values(rows, None)
    assert values["moving_a_faster_pct"] == pytest.approx(5.0) and values["moving_a_speed_limited_pct"] == 25.0
    assert values["moving_best_faster_pct"] == pytest.approx(5.0)  # b is faster but violates the limit
    # another scenario's rows: their own prefix, their own fixed as the reference, no effect on the main values
    other = [dict(rows[0], task_time_s=10.0), dict(rows[1], task_time_s=9.9)]
    both = moving_values(rows, None, others={"pick-place-x": other})
    assert both["moving_on_pick_place_x_a_faster_pct"] == pytest.approx(1.0)
    assert both["moving_on_pick_place_x_fixed_task_time_s"] == 10.0
    assert {k: v for k, v in both.items() if not k.startswith("moving_on_")} == values
    text = moving_markdown(rows, both, "figures/moving", {"pick-place-x": (other, "figures/moving-pick-place-x")})
    assert "### The same path: `pick-place-x` (`figures/moving-pick-place-x/`)" in text
    assert "| `a` | 9.90 | — | 1.0 |" in text  # no fixed_best row: no gain against it


def test_results_md_moving_part_is_the_committed_run():
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    rows = read_rows(RUN)
    fixed = next(r for r in rows if r["formulation"] == "fixed")
    for r in rows:
        head = f"moving_{r['formulation']}"
        assert values[f"{head}_task_time_s"] == pytest.approx(r["task_time_s"], rel=1e-12)
        assert values[f"{head}_faster_pct"] == pytest.approx(100 * (1 - r["task_time_s"] / fixed["task_time_s"]))
        assert values[f"{head}_contact_violations"] == r["contact_violations"] == 0
    assert fixed["speed_limited_fraction"] == 0.0  # the whole-arm law never binds on `fixed` here
    # the chest-only profile (no stop credit) is stricter than the loop's law: `fixed` beats its start-branch time,
    # and the nominal profile (no cap) is what every baseline runs
    assert fixed["task_time_s"] < values["moving_bound_fixed_task_time_s"]
    assert values["moving_bound_lowest_task_time_s"] <= values["moving_bound_fixed_task_time_s"]


@pytest.mark.parametrize("scenario", OTHER_SCENARIOS)
def test_results_md_tabulates_the_other_committed_runs(scenario):
    """results.md's values of each other scenario are its committed run's summary (a second reading of the file)."""
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    with open(ROOT / "paper" / "figures" / f"moving-{scenario}" / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows and {r["scenario"] for r in rows} == {scenario}
    fixed = next(r for r in rows if r["formulation"] == "fixed")
    for r in rows:
        head = f"moving_{scenario_key(scenario)}_{r['formulation']}"
        assert values[f"{head}_task_time_s"] == pytest.approx(float(r["task_time_s"]), rel=1e-12)
        assert values[f"{head}_faster_pct"] == pytest.approx(
            100 * (1 - float(r["task_time_s"]) / float(fixed["task_time_s"])))
        assert values[f"{head}_contact_violations"] == float(r["contact_violations"])
