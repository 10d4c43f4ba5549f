"""The README's moving-task table is the committed `pick-place` run's (`paper/figures/moving/summary.csv`), row by
row, and that run came from the current formulation and scenario files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from mpc_mass.formulations import load_formulation
from mpc_mass.scenarios import get_scenario

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "paper" / "figures" / "moving"


def moving_rows() -> list[dict]:
    with open(RUN / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def readme_line(row: dict, fixed: dict) -> str:
    """Return the README table line of one summary row (the formats of the table's header)."""
    t, t_fixed = float(row["task_time_s"]), float(fixed["task_time_s"])
    faster = "—" if row is fixed else f"{100 * (1 - t / t_fixed):.1f} %"
    return (f"| `{row['formulation']}` | {t:.2f} | {faster} | {float(row['speed_limited_fraction']):.3f} |"
            f" {int(float(row['energy_violations_true']))} | {float(row['energy_margin_min']):.3f} |"
            f" {float(row['path_error_max_mm']):.2f} | {float(row['m_u_mean']):.2f} |")


def test_readme_moving_table_is_the_committed_run():
    rows = moving_rows()
    fixed = next(r for r in rows if r["formulation"] == "fixed")
    readme = (ROOT / "README.md").read_text()
    assert len(rows) >= 4
    for row in rows:
        assert readme_line(row, fixed) in readme, readme_line(row, fixed)


def test_the_committed_moving_run_used_the_current_files():
    config = json.loads((RUN / "config.json").read_text())
    assert config["scenario"]["name"] == "pick-place"
    shipped = get_scenario("pick-place")
    assert config["scenario"]["duration_s"] == shipped.duration_s and config["seed"] == shipped.seed
    for recorded in config["formulations"]:
        current = load_formulation(recorded["name"]).as_dict()
        assert json.loads(json.dumps(current, default=str)) == recorded, recorded["name"]


def test_readme_quotes_the_task_time_bound_of_results_md():
    from mpc_mass.paper_results import parse_results_json

    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"takes {values['moving_bound_fixed_task_time_s']:.2f} s at the postures IK reaches from the start "
            f"posture and {values['moving_bound_lowest_task_time_s']:.2f} s at the lowest-mass posture") in readme
    assert f"buys at most {values['moving_bound_gain_pct']:.1f} % here" in readme
