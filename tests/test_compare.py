"""`run_compare` with the oracle bounds: files written, bounds below every formulation, reductions, best per column."""

from __future__ import annotations

import csv
import dataclasses
import json
from types import MappingProxyType

import numpy as np
import pytest
from matplotlib.image import imread

from mpc_mass import compare as compare_module
from mpc_mass import load_robot, reflected_mass
from mpc_mass.compare import BEST_COLUMNS, CompareRequest, best_per_column, marked_cells, run_compare
from mpc_mass.episode import columns
from mpc_mass.episode.columns import summary_csv_text
from mpc_mass.episode.metrics import SUMMARY_COLUMNS, bounds_summary, sample_ticks
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.formulations import formulations_dir
from mpc_mass.model.kinematics import frame_pose, pose_error

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper

FILES = tuple(str(formulations_dir() / f) for f in ("fixed.toml", "nullspace_gradient.toml"))
NAMES = ("fixed", "nullspace_gradient")
FIGURES = ("time_series.png", "mass_bounds.png", "tradeoff.png")
PAPER_FIGURES = ("mass_bounds.png", "tradeoff.png")  # one 3.5 in column wide


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    request = CompareRequest(formulations=FILES, duration_s=2.0, out=str(out))
    rows, logs, path = run_compare(request, echo=lambda _: None)
    return rows, logs, path


def _read_csv(path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_documented_file_is_written(run):
    rows, logs, out = run
    assert (out / "summary.csv").is_file()
    for name in NAMES:
        assert (out / "logs" / f"{name}.parquet").is_file() and (out / "oracle" / f"{name}.csv").is_file()
    assert all((out / "figures" / fig).is_file() for fig in FIGURES)
    for fig in PAPER_FIGURES:
        width = imread(out / "figures" / fig).shape[1]
        assert 800 < width < 1400  # ≈ 3.5 in at 300 dpi (tight bounding box)
    config = json.loads((out / "config.json").read_text())
    assert config["seed"] == 0 and config["oracle"]["enabled"] and config["oracle"]["every_s"] == 0.5
    assert {"python", "mpc_mass", "casadi", "pin", "numpy"} <= set(config["versions"])
    summary = _read_csv(out / "summary.csv")
    assert [r["formulation"] for r in summary] == list(NAMES)
    assert list(summary[0]) == list(SUMMARY_COLUMNS)
    for row, written in zip(rows, summary):
        for key in ("m_u_max", "oracle_gap_mean_pct", "m_u_reduction_vs_fixed_max_pct"):
            assert float(written[key]) == pytest.approx(row[key], rel=1e-12)


def test_oracle_is_a_lower_bound_held_on_the_pose_at_every_sampled_instant(run):
    rows, logs, out = run
    robot = load_robot("lwr4plus")
    target, _ = get_scenario("paper-circle").task_and_start(robot)
    for name in NAMES:
        log, samples = logs[name], _read_csv(out / "oracle" / f"{name}.csv")
        assert len(samples) == 5  # 0, 0.5, 1, 1.5 s and the last tick
        ticks = np.searchsorted(log["t"], [float(s["t"]) - 1e-9 for s in samples])
        assert ticks[0] == 0 and ticks[-1] == log.n - 1
        for s, k in zip(samples, ticks):
            u, m_logged = log["u"][k], log["m_u"][k]
            assert float(s["m_u"]) == pytest.approx(m_logged, rel=1e-10)
            assert float(s["m_u_oracle"]) <= m_logged + 1e-9
            for key in ("oracle", "worst"):
                q = robot.q_from_angles([float(s[f"q_{key}_{i}"]) for i in range(robot.nv)])
                dp, dR = pose_error(frame_pose(robot, q), target)
                assert dp < 1e-8 and dR < 1e-8
                assert float(s[f"m_u_{key}"]) == pytest.approx(reflected_mass(robot, q, u), rel=1e-9)
            assert float(s["m_u_worst"]) >= float(s["m_u_oracle"])


def test_summary_oracle_columns_are_the_means_over_the_samples(run):
    rows, _, out = run
    for row in rows:
        s = _read_csv(out / "oracle" / f"{row['formulation']}.csv")
        m, lo, hi = (np.array([float(r[k]) for r in s]) for k in ("m_u", "m_u_oracle", "m_u_worst"))
        assert row["m_u_oracle_mean"] == pytest.approx(lo.mean(), rel=1e-9)
        assert row["oracle_gap_mean_pct"] == pytest.approx(np.mean(100 * (m - lo) / lo), rel=1e-6, abs=1e-9)
        assert row["range_position_mean"] == pytest.approx(np.mean((m - lo) / (hi - lo)), rel=1e-6, abs=1e-9)
        assert row["oracle_failures"] == 0


def test_reductions_against_fixed_are_recomputed_from_the_logs(run):
    rows, logs, _ = run
    by_name = {r["formulation"]: r for r in rows}
    fixed, ng = logs["fixed"]["m_u"], logs["nullspace_gradient"]["m_u"]
    row = by_name["nullspace_gradient"]
    max_pct, mean_pct = 100 * (fixed.max() - ng.max()) / fixed.max(), 100 * (fixed.mean() - ng.mean()) / fixed.mean()
    assert row["m_u_reduction_vs_fixed_max_pct"] == pytest.approx(max_pct, rel=1e-12)
    assert row["m_u_reduction_vs_fixed_mean_pct"] == pytest.approx(mean_pct, rel=1e-12)


def test_best_per_column_picks_the_minimum(run):
    rows, _, _ = run
    best = best_per_column(rows)
    assert set(best) == {c for c in BEST_COLUMNS if c in rows[0]}  # a hold task has no path columns
    for column, name in best.items():
        assert name == min(rows, key=lambda r: r[column])["formulation"]
    synthetic = [{"formulation": "a", "x": 2.0, "y": float("nan")}, {"formulation": "b", "x": 1.0, "y": 3.0},
                 {"formulation": "c", "x": 1.0}]
    assert best_per_column(synthetic, ("x", "y", "z")) == {"x": "b", "y": "b"}  # ties: first; NaN and absent skipped
    cells = marked_cells(synthetic, [("formulation", "f", "s"), ("x", "x", ".1f"), ("y", "y", ".1f")], {"x": "b"})
    assert [c["x"] for c in cells] == ["2.0 ", "1.0*", "1.0 "] and [c["y"] for c in cells] == ["nan", "3.0", "-"]


def test_sample_ticks_include_first_and_last():
    t = np.arange(2001) * 1e-3
    np.testing.assert_array_equal(sample_ticks(t, 0.5), [0, 500, 1000, 1500, 2000])
    np.testing.assert_array_equal(sample_ticks(t[:1800], 0.5), [0, 500, 1000, 1500, 1799])
    np.testing.assert_array_equal(sample_ticks(t[:1], 0.5), [0])


def test_bounds_summary_by_hand():
    row = bounds_summary({"m_u": np.array([3.0, 2.0, 4.0]), "m_u_oracle": np.array([2.0, 2.0, np.nan]),
                          "m_u_worst": np.array([4.0, 3.0, 5.0])})
    assert row == {"m_u_oracle_mean": 2.0, "oracle_gap_mean_pct": 25.0, "range_position_mean": 0.25,
                   "oracle_failures": 1}


def test_an_interrupted_run_leaves_no_summary(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(compare_module, "plot_tradeoff", broken)
    request = CompareRequest(formulations=FILES[:1], duration_s=0.2, out=str(tmp_path), oracle=False)
    with pytest.raises(RuntimeError, match="plotting failed"):
        run_compare(request, echo=lambda _: None)
    assert (tmp_path / "logs" / "fixed.parquet").is_file() and (tmp_path / "config.json").is_file()
    assert not (tmp_path / "summary.csv").exists() and not (tmp_path / "oracle").exists()
    assert not list(tmp_path.glob("**/.*"))  # no temporary file left behind


def test_every_summary_column_is_registered(run):
    rows, _, out = run
    for row in rows:
        for key in row:
            assert key in columns.REGISTRY or columns.is_counter(key), key
            assert columns.get(key).kind in ("id", "measure", "counter"), key
    assert list(_read_csv(out / "summary.csv")[0]) == list(columns.summary_columns())
    assert set(BEST_COLUMNS) == {c.name for c in columns.COLUMNS if c.mark_best}
    assert columns.get("widget_resets") == columns.Column("widget_resets", "", "d", "widget resets",
                                                          "a count the posture generator reported", True,
                                                          kind="counter")


def test_summary_csv_and_best_marks_follow_the_registry(monkeypatch):
    reordered = dict(columns.REGISTRY)
    reordered = {"m_u_max": dataclasses.replace(reordered.pop("m_u_max"), lower_is_better=False), **reordered}
    reordered["m_u_min"] = dataclasses.replace(reordered["m_u_min"], mark_best=True)
    monkeypatch.setattr(columns, "REGISTRY", MappingProxyType(reordered))
    rows = [{"formulation": "a", "m_u_min": 1.0, "m_u_max": 2.0, "mpc_failures": 3},
            {"formulation": "b", "m_u_min": 0.5, "m_u_max": 4.0, "mpc_failures": 1}]
    header = summary_csv_text(rows).splitlines()[0].split(",")
    assert header[:2] == ["m_u_max", "formulation"] and header[-1] == "mpc_failures"
    assert best_per_column(rows) == {"m_u_max": "b", "m_u_min": "b"}  # m_u_max: highest, now


def test_a_default_compare_skips_the_formulations_whose_generator_cannot_run_on_the_robot():
    from mpc_mass import load_robot
    from mpc_mass.compare import supporting_formulations
    from mpc_mass.formulations import load_formulation

    both = [load_formulation("fixed"), load_formulation("mpc_rti_fast")]
    lines: list[str] = []
    assert [f.name for f in supporting_formulations(both, load_robot("ur5"), lines.append)] == ["fixed"]
    assert lines == ["skipping mpc_rti_fast: ur5 has 6 DoF: holding the 6-D pose leaves no self-motion to plan (the "
                     "null-space-reduced MPC would have no control)"]
    assert [f.name for f in supporting_formulations(both, load_robot("lwr4plus"), lines.append)] == [
        "fixed", "mpc_rti_fast"]


def test_a_default_compare_skips_exactly_the_formulations_that_refuse_a_free_tool_axis():
    """On a task that frees the tool's yaw (`side-pass-pfl`) the skip list is the set of formulations whose episode
    refuses to start (their generator's own check, `Context.reject_free_axes`), and no other."""
    from mpc_mass.compare import applying_formulations, supporting_formulations
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import Episode, SimSettings
    from mpc_mass.formulations import load_formulation, shipped_formulations

    scenario = get_scenario("side-pass-pfl")
    assert scenario.task.free_axes == ("yaw",)
    robot = scenario.load_robot()
    path = applying_formulations([load_formulation(p) for p in shipped_formulations()], "path", False, lambda _: None)
    lines: list[str] = []
    kept = {f.name for f in supporting_formulations(path, robot, lines.append, scenario.task.free_axes)}
    refused = set()
    for f in path:
        try:
            Episode(scenario, f, SimSettings(progress=False), robot=robot)
        except ValueError as exc:
            assert "free" in str(exc), (f.name, exc)
            refused.add(f.name)
    assert refused and kept and kept == {f.name for f in path} - refused
    assert len(lines) == len(refused) and all("frees ['yaw']" in line for line in lines)
