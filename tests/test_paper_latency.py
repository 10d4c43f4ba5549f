"""The latency part of results.md: its values from rows by hand, and the committed part against latency.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mpc_mass.paper.latency import FORMULATIONS, LATENCIES_S, latency_values
from mpc_mass.paper.results import parse_results_json

ROOT = Path(__file__).resolve().parents[1]


def test_latency_values_by_hand():
    rows = [{"formulation": "fixed", "latency_s": 0.05, "margin": False, "contact_violations": 0, "ssm_violations": 12,
             "speed_ratio_max": 1.2, "task_time_s": 7.9},
            {"formulation": "fixed", "latency_s": 0.05, "margin": True, "contact_violations": 0, "ssm_violations": 0,
             "speed_ratio_max": 0.9, "task_time_s": 3e9}]
    values = latency_values(rows)
    assert values["latency_fixed_50ms_margin_off_ssm_violations"] == 12
    assert values["latency_fixed_50ms_margin_off_task_time_s"] == 7.9
    assert values["latency_fixed_50ms_margin_on_stalled"] == 1
    assert "latency_fixed_50ms_margin_on_task_time_s" not in values  # a stalled path has no task time


def test_results_md_latency_part_is_the_committed_study():
    rows = json.loads((ROOT / "paper" / "figures" / "latency.json").read_text())
    assert {(r["formulation"], r["latency_s"], r["margin"]) for r in rows} == {
        (f, x, m) for f in FORMULATIONS for x in LATENCIES_S for m in (False, True)}
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    assert {k: values[k] for k in latency_values(rows)} == pytest.approx(latency_values(rows))
    assert all(r["contact_violations"] == 0 for r in rows)  # nobody is touched above the limit, at any latency
    fixed = [r for r in rows if r["formulation"] == "fixed"]
    assert fixed and all(r["ssm_violations"] == 0 for r in fixed)  # the person stays beyond the arm's stop
