"""`bench all`'s JSON plumbing: machine description, flat ratios, the benchmark tables (no timing asserted)."""

from __future__ import annotations

import json
import os

from mpc_mass.bench import machine, per_round_ratios, ratios, write_json
from mpc_mass.paper.bench_page import markdown_tables

RESULT = {  # the shape `bench_all` returns, with hand-written values
    "machine": {"cpu": "Test CPU 9000", "cores": 2, "date_utc": "2026-12-17 18:00", "load_average": [1.0, 2.0, 3.0],
                "packages": {"casadi": "3.8.2", "pin": "4.1"}},
    "dynamics": {"batch": 10, "robots": [{"name": "panda", "nv": 7, "pinocchio_mu_us": 10.0,
                                          "compiled_mu_grad_us": 2.5, "ratio": 0.25}]},
    "sim": {"error": "RuntimeError: not here"},
    "mpc": {"robot": "lwr4plus", "scenario": "paper-circle", "duration_s": 1.0, "rate_hz": 100.0,
            "gradient_step_median_ms": 0.2,
            "converged_reference": {"solver": "ipopt, tol 1e-9", "N": 20, "m_u_mean": 2.4},
            "rows": [{"solver": "reduced_rti", "N": 20, "solve_median_ms": 1.4, "solve_p99_ms": 2.0,
                      "iterations_median": 1.0, "gradient_step_median_ms": 0.2, "ratio_to_gradient_step": 7.0,
                      "m_u_mean": 2.41,
                      "m_u_vs_converged_pct": 0.42}]},
    "sweep": {"runs": [{"workers": 1, "cells": 4, "wall_s": 2.0, "cells_per_s": 2.0, "speedup": 1.0},
                       {"workers": 2, "cells": 4, "wall_s": 1.25, "cells_per_s": 3.2, "speedup": 1.6}]},
}


def test_ratios_are_flat_and_complete():
    assert ratios(RESULT) == {
        "dynamics.panda.compiled_mu_grad_over_pinocchio_mu": 0.25,
        "mpc.reduced_rti.N20.ratio_to_gradient_step": 7.0,
        "sweep.workers1.speedup": 1.0,
        "sweep.workers2.speedup": 1.6,
    }


def test_markdown_tables_carry_the_values_the_date_and_the_cpu():
    text = markdown_tables(RESULT)
    assert "2026-12-17 18:00 UTC on Test CPU 9000 (2 logical cores" in text
    assert "| reduced_rti | 20 | 1.40 | 2.00 | 1 | 0.200 | 7.0 | 2.4100 | +0.42 % |" in text
    assert "| panda | 7 | 10.00 | 2.500 | – | 0.250 |" in text  # no node count recorded: a dash
    assert "| 2 | 4 | 1.25 | 3.200 | 1.60 |" in text
    assert "Closed loop" not in text  # the benchmark that failed has no table


SIM_ROW = {"scenario": "pick-place", "task": "path", "formulation": "fixed", "robot": "lwr4plus", "duration_s": 2.0,
           "robot_bodies": 9, "human_capsules": 16, "realtime_factor": 0.25, "tick_ms": 4.0,
           "phase_ms": {"sense": 0.5, "safety": 2.25}, "qp_median_ms": 0.3, "qp_backend": "daqp",
           "bare_dynamics_ms": 0.02, "floor_ms": 0.08, "tick_over_bare_dynamics": 200.0, "tick_over_floor": 50.0,
           "pair_law": "compiled", "tick_ms_numpy_pairs": 6.0, "numpy_pairs_over_compiled": 1.5,
           "kinematics": "compiled", "tick_ms_pinocchio_kinematics": 5.0, "pinocchio_kinematics_over_compiled": 1.25}


def test_the_closed_loop_table_has_a_row_per_scenario_with_its_phases_and_both_ratios():
    result = {**RESULT, "sim": {"rows": [SIM_ROW]}}
    text = markdown_tables(result)
    assert "| scenario | task | pairs | tick [ms] | sense [ms] | safety [ms] |" in text
    assert ("| pick-place | path | 9 × 16 | 4.000 | 0.500 | 2.250 | 20.0 | 80.0 | 200 | 50.0 | 6.000 | 1.50 | 5.000 |"
            " 1.25 |") in text
    assert ratios(result)["sim.pick-place.tick_over_floor"] == 50.0
    assert ratios(result)["sim.pick-place.numpy_pairs_over_compiled"] == 1.5
    assert ratios(result)["sim.pick-place.pinocchio_kinematics_over_compiled"] == 1.25


def test_machine_description_and_atomic_json(tmp_path):
    m = machine()
    assert m["cores"] == os.cpu_count() and m["cpu"] and m["packages"]["casadi"]
    path = tmp_path / "sub" / "bench.json"
    write_json({"machine": m}, str(path))
    assert json.loads(path.read_text()) == {"machine": m}
    assert [p.name for p in path.parent.iterdir()] == ["bench.json"]  # no temporary file left


def test_per_round_ratios_by_hand():
    """The median of the rounds' own ratios, with their range; the ratio of the medians lies inside that range."""
    compiled, pinocchio = [2.0, 3.0, 9.0], [10.0, 10.0, 30.0]  # rounds' ratios 0.2, 0.3, 0.3
    assert per_round_ratios(compiled, pinocchio) == {"ratio": 0.3, "ratio_min": 0.2, "ratio_max": 0.3}
    r = per_round_ratios([1.0, 4.0, 2.0, 8.0], [2.0, 5.0, 5.0, 10.0])  # 0.5, 0.8, 0.4, 0.8
    assert r == {"ratio": 0.65, "ratio_min": 0.4, "ratio_max": 0.8}
    assert r["ratio_min"] <= 3.0 / 5.0 <= r["ratio_max"]  # median 3.0 over median 5.0


def test_the_oracle_table_and_its_ratio():
    oracle = {"scenario": "paper-circle", "robot": "lwr4plus", "instants": 6, "rounds": 3, "starts": 13,
              "compiled_ms_per_instant": 50.0, "vm_ms_per_instant": 80.0, "vm_over_compiled": 1.6,
              "max_m_u_diff_kg": 0.0}
    result = {**RESULT, "oracle": oracle}
    text = markdown_tables(result)
    assert "| paper-circle | 13 | 50.0 | 80.0 | 1.60 | 0.0e+00 |" in text
    assert ratios(result)["oracle.vm_over_compiled"] == 1.6
