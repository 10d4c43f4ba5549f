"""Sweeps on Dask: a real scheduler and workers, a LocalCluster and a serial run give the same summary values;
a worker killed mid-sweep loses no cell; a resumed sweep runs only the missing cells; bad sweep files are named."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from mpc_mass.sweep import SweepFileError, comparable, load_sweep, run_sweep, sweep_from_dict
from mpc_mass.sweep.storage import WALL_CLOCK_LOG_COLUMNS, cell_json_path, cell_log_path, done_ids

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")
SPEC = {  # 2 formulations x 4 seeds of 0.3 s: 8 cells
    "name": "test", "scenarios": ["paper-circle"], "formulations": ["fixed", "nullspace_gradient"],
    "seeds": {"start": 0, "count": 4}, "duration_s": 0.3, "randomise": True,  # each seed its own human
}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env() -> dict:
    """The environment of the Dask processes: this checkout of mpc_mass first on the path."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([str(DASK), *args], env=_env(), cwd=ROOT, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _kill(proc: subprocess.Popen) -> None:
    """Kill the process and its children (a worker's nanny runs the worker in a child process)."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=30)


class DaskCluster:
    """A `dask scheduler` and `dask worker` processes on localhost, on free ports."""

    def __init__(self, n_workers: int = 2):
        self.address = f"tcp://127.0.0.1:{_free_port()}"
        port = self.address.rsplit(":", 1)[1]
        self.scheduler = _start(["scheduler", "--host", "127.0.0.1", "--port", port, "--no-dashboard"])
        self.workers = [_start(["worker", self.address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                                "--host", "127.0.0.1"]) for _ in range(n_workers)]
        from distributed import Client

        with Client(self.address, timeout="60s") as client:
            client.wait_for_workers(n_workers, timeout=120)

    def close(self) -> None:
        for proc in [*self.workers, self.scheduler]:
            _kill(proc)


@pytest.fixture
def dask_cluster():
    """A scheduler and two single-threaded workers, torn down after the test."""
    cluster = DaskCluster(2)
    yield cluster
    cluster.close()


@pytest.fixture(scope="module")
def spec():
    return sweep_from_dict(SPEC, "test.toml")


@pytest.fixture(scope="module")
def serial(spec, tmp_path_factory):
    """The reference: every cell run in this process."""
    return run_sweep(spec, tmp_path_factory.mktemp("serial"), scheduler="serial", progress=False)


def _values(result) -> list[dict]:
    return [comparable(r) for r in result.rows]


def _log(out: Path, cell_id: str) -> dict:
    table = pq.read_table(cell_log_path(out, cell_id))
    return {k: v for k, v in table.to_pydict().items() if k not in WALL_CLOCK_LOG_COLUMNS}


def test_cells_are_distinct_and_stable(spec):
    cells = spec.cells()
    assert len(cells) == 8 and len({c.id for c in cells}) == 8
    assert [c.id for c in sweep_from_dict(SPEC, "elsewhere/other.toml").cells()] == [c.id for c in cells]


@pytest.mark.slow
def test_scheduler_local_cluster_and_serial_agree(spec, serial, dask_cluster, tmp_path):
    remote = run_sweep(spec, tmp_path / "remote", scheduler=dask_cluster.address, progress=False)
    local = run_sweep(spec, tmp_path / "local", workers=2, progress=False)
    assert len(serial.rows) == 8 and sorted(remote.ran) == sorted(local.ran) == sorted(c.id for c in spec.cells())
    assert _values(remote) == _values(serial) == _values(local)  # every non-wall-clock column, exactly
    assert {r["seed"] for r in serial.rows} == {0, 1, 2, 3}
    assert len({r["m_u_mean"] for r in serial.rows}) == 8  # randomised humans: every cell its own episode
    cell = spec.cells()[-1].id
    assert _log(remote.out, cell) == _log(serial.out, cell)  # the per-tick logs too
    summary = pq.read_table(remote.out / "summary.parquet").to_pylist()
    assert [comparable(r) for r in summary] == _values(serial)
    config = json.loads((remote.out / "sweep.json").read_text())
    assert [c["id"] for c in config["cells"]] == [c.id for c in spec.cells()] and "casadi" in config["versions"]


@pytest.mark.slow
def test_killed_worker_loses_no_cell(spec, serial, dask_cluster, tmp_path):
    out = tmp_path / "killed"
    state = {}

    def kill_after_first_result():
        deadline = time.monotonic() + 120
        while not done_ids(out) and time.monotonic() < deadline:
            time.sleep(0.02)
        state["done_at_kill"] = len(done_ids(out))
        _kill(dask_cluster.workers[0])

    killer = threading.Thread(target=kill_after_first_result)
    killer.start()
    result = run_sweep(spec, out, scheduler=dask_cluster.address, progress=False)
    killer.join()
    assert dask_cluster.workers[0].poll() is not None and state["done_at_kill"] < len(spec.cells())
    assert done_ids(out) == {c.id for c in spec.cells()}
    assert _values(result) == _values(serial)


@pytest.mark.slow
def test_resume_runs_only_the_missing_cells(spec, serial, tmp_path):
    out = tmp_path / "resumed"
    run_sweep(spec, out, scheduler="serial", progress=False)
    missing = [c.id for c in spec.cells()[1::3]]
    for cell_id in missing:  # an interrupted sweep: these cells never finished
        cell_json_path(out, cell_id).unlink()
    kept = {k: cell_json_path(out, k).stat().st_mtime_ns for k in done_ids(out)}
    result = run_sweep(spec, out, scheduler="serial", resume=True, progress=False)
    assert sorted(result.ran) == sorted(missing) and len(result.skipped) == 8 - len(missing)
    assert {k: cell_json_path(out, k).stat().st_mtime_ns for k in kept} == kept  # not rerun
    assert _values(result) == _values(serial)
    again = run_sweep(spec, out, scheduler="serial", resume=True, progress=False)
    assert again.ran == () and _values(again) == _values(serial)


def test_shipped_smoke_sweep_has_eight_short_cells():
    spec = load_sweep(ROOT / "studies" / "sweeps" / "smoke.toml")
    cells = spec.cells()
    assert len(cells) >= 8 and len({c.id for c in cells}) == len(cells) and all(c.duration_s <= 1 for c in cells)


@pytest.mark.slow
def test_cli_runs_a_sweep_serially(tmp_path, capsys):
    from mpc_mass.cli import main

    path = tmp_path / "two.toml"
    path.write_text('scenarios = ["paper-circle"]\nformulations = ["fixed"]\nseeds = [0, 1]\nduration_s = 0.3\n')
    assert main(["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out")]) == 0
    assert "2 cells (2 run, 0 already done)" in capsys.readouterr().out
    assert main(["sweep", str(path), "--scheduler", "serial", "--out", str(tmp_path / "out"), "--resume"]) == 0
    assert "2 cells (0 run, 2 already done)" in capsys.readouterr().out
    assert {p.name for p in (tmp_path / "out").iterdir()} >= {"summary.csv", "summary.parquet", "stats.csv",
                                                            "sweep.json", "cells"}


def _summary_m_u_mean(out: Path) -> float:
    import csv

    with open(out / "summary.csv", newline="") as fh:
        (row,) = csv.DictReader(fh)
    return float(row["m_u_mean"])


@pytest.mark.slow
def test_a_rerun_without_resume_recomputes_every_cell(tmp_path, monkeypatch, capsys):
    """A stale cell file (a wrong m_u_mean) in the folder is rewritten with the true values by a rerun without
    --resume, and kept with --resume; the sweep is named as a shipped one (MPC_MASS_SWEEPS: a folder of one file)."""
    from mpc_mass.cli import main

    shipped = tmp_path / "sweeps"
    shipped.mkdir()
    (shipped / "tiny.toml").write_text('scenarios = ["paper-circle"]\nformulations = ["fixed"]\nseeds = [0]\n'
                                       "duration_s = 0.2\n")
    monkeypatch.setenv("MPC_MASS_SWEEPS", str(shipped))
    out = tmp_path / "out"
    argv = ["sweep", "tiny", "--scheduler", "serial", "--out", str(out)]
    assert main(argv) == 0
    assert "1 cells (1 run, 0 already done)" in capsys.readouterr().out
    (cell_id,) = done_ids(out)
    path = cell_json_path(out, cell_id)
    true = json.loads(path.read_text())
    assert true["row"]["m_u_mean"] > 0 and _summary_m_u_mean(out) == true["row"]["m_u_mean"]
    path.write_text(json.dumps({**true, "row": {**true["row"], "m_u_mean": -1.0}}))  # a stale cell
    assert main([*argv, "--resume"]) == 0
    assert "1 cells (0 run, 1 already done)" in capsys.readouterr().out
    assert json.loads(path.read_text())["row"]["m_u_mean"] == -1.0 and _summary_m_u_mean(out) == -1.0  # kept
    assert main(argv) == 0
    assert "1 cells (1 run, 0 already done)" in capsys.readouterr().out
    rerun = json.loads(path.read_text())
    assert rerun["row"]["m_u_mean"] == true["row"]["m_u_mean"] and _summary_m_u_mean(out) == true["row"]["m_u_mean"]
    assert comparable(rerun["row"]) == comparable(true["row"])  # every non-wall-clock value recomputed, the same


def test_override_grid_expands_where_the_field_exists():
    spec = sweep_from_dict({**SPEC, "seeds": [0], "overrides": {"settings": {"alpha": [0.25, 1.0]}}}, "grid.toml")
    cells = spec.cells()
    assert [c.variant for c in cells] == ["fixed", "nullspace_gradient[settings.alpha=0.25]",
                                          "nullspace_gradient[settings.alpha=1.0]"]
    assert [c.formulation.settings.alpha for c in cells[1:]] == [0.25, 1.0]
    nested = sweep_from_dict({**SPEC, "formulations": ["mpc"], "seeds": [0],
                              "overrides": {"settings": {"ocp": {"horizon": [5, 10]}}}}, "nested.toml").cells()
    assert [c.formulation.settings.ocp.horizon for c in nested] == [5, 10] and nested[0].id != nested[1].id


GOOD = 'scenarios = ["paper-circle"]\nformulations = ["fixed", "nullspace_gradient"]\nduration_s = 0.3\n'


@pytest.mark.parametrize("text, words", [
    (GOOD + "seed = [0]\n", ["unknown keys ['seed']", "valid keys", "seeds"]),
    (GOOD.replace("paper-circle", "paper-circel") + "seeds = [0]\n", ["scenarios", "paper-circel", "paper-circle"]),
    (GOOD.replace('"fixed"', '"fixd"') + "seeds = [0]\n", ["formulations", "fixd", "nullspace_gradient"]),
    (GOOD + "seeds = [0]\n[overrides]\nsettings.alpah = [0.1]\n", ["overrides.settings.alpah", "settings.alpha"]),
    (GOOD + "seeds = [0]\n[overrides]\nsettings.alpha = ['big']\n", ["overrides.settings.alpha", "float"]),
    (GOOD + "seeds = { start = 0, cnt = 3 }\n", ["seeds", "cnt", "count"]),
    (GOOD, ["missing key 'seeds'"]),
    (GOOD + "seeds = [0]\n[overrides]\nqp.dt = [0.002]\n", ["overrides.qp.dt", "simulator"]),
    (GOOD + 'baseline = "fixed_best"\nseeds = [0]\n', ["baseline", "fixed_best", "fixed", "nullspace_gradient"]),
])
def test_bad_sweep_file_names_file_key_and_choices(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SweepFileError) as info:
        load_sweep(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message


def test_cli_reports_a_bad_sweep_file(tmp_path, capsys):
    from mpc_mass.cli import main

    path = tmp_path / "bad.toml"
    path.write_text('scenarios = ["paper-circle"]\nformulations = ["fixed"]\nseeds = [0]\nrobot = ["lwr4plus"]\n')
    assert main(["sweep", str(path), "--scheduler", "serial"]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "unknown keys ['robot']" in err and "robots" in err


def test_stats_paired_against_fixed_are_seeded_and_signed():
    from mpc_mass.sweep.stats import sweep_stats

    rows = [{"variant": v, "robot": "r", "scenario": "s", "duration_s": 1.0, "seed": s,
             "m_u_mean": 3.0 + 0.1 * s - (0.5 if v == "ng" else 0.0) + (0.01 * s if v == "ng" else 0.0),
             "m_u_max": 4.0 + s}
            for v in ("fixed", "ng") for s in range(8)]
    stats = sweep_stats(rows)
    paired = {r["metric"]: r for r in stats if r["kind"] == "paired_vs_baseline"}
    mean = paired["m_u_mean"]
    # the CI by hand: 2000 resamples of the 8 paired differences with numpy's generator seeded 0, 2.5/97.5 percentiles
    d = np.array([-0.5 + 0.01 * s for s in range(8)])
    means = d[np.random.default_rng(0).integers(0, 8, size=(2000, 8))].mean(axis=1)
    assert (mean["ci_low"], mean["ci_high"]) == pytest.approx(tuple(np.percentile(means, (2.5, 97.5))), rel=1e-12)
    assert mean["n"] == 8 and mean["win_rate"] == 1.0 and mean["ci_low"] <= mean["mean"] <= mean["ci_high"] < 0
    assert mean["wilcoxon_p"] == pytest.approx(2 / 2**8)  # all 8 differences negative: exact two-sided p
    assert np.isnan(paired["m_u_max"]["wilcoxon_p"]) and paired["m_u_max"]["win_rate"] == 0.0  # no difference
    fixed = next(r for r in stats if r["variant"] == "fixed" and r["metric"] == "m_u_max")
    assert (fixed["median"], fixed["iqr"], fixed["mean"]) == (7.5, 3.5, 7.5)


def test_a_sweep_names_its_baseline_and_the_stats_pair_against_it_by_hand(tmp_path):
    """`baseline` (default `fixed`) is what `stats.csv` pairs against: 3 seeds where `ng` has 0.2, 0.1 and 0.3 kg
    less than `best` give a mean difference of −0.2 kg against `best`, and `fixed` is then a variant like any."""
    from mpc_mass.sweep.stats import sweep_stats

    assert load_sweep(_write(tmp_path, GOOD + "seeds = [0]\n")).baseline == "fixed"
    assert load_sweep(_write(tmp_path, GOOD + 'baseline = "nullspace_gradient"\nseeds = [0]\n')).baseline == \
        "nullspace_gradient"
    less = [0.2, 0.1, 0.3]
    rows = [{"variant": v, "robot": "r", "scenario": "s", "duration_s": 1.0, "seed": k, "m_u_max": 4.0,
             "m_u_mean": 3.0 + k - {"best": 0.0, "ng": less[k], "fixed": -1.0}[v]}
            for v in ("fixed", "best", "ng") for k in range(3)]
    paired = {r["variant"]: r for r in sweep_stats(rows, "best")
              if r["kind"] == "paired_vs_baseline" and r["metric"] == "m_u_mean"}
    assert set(paired) == {"fixed", "ng"} and {r["baseline"] for r in paired.values()} == {"best"}
    assert paired["ng"]["mean"] == pytest.approx(-0.2, abs=1e-12) and paired["ng"]["win_rate"] == 1.0
    assert paired["fixed"]["mean"] == pytest.approx(1.0, abs=1e-12) and paired["fixed"]["win_rate"] == 0.0


def _write(folder, text: str):
    path = folder / "sweep.toml"
    path.write_text(text)
    return path


def test_stats_of_a_path_task_add_the_paired_task_time_by_hand():
    """Rows that all hold a task time (a path task) get its statistics too, paired per seed: 4 seeds where `mp`
    takes 0.3, 0.3, 0.2 and 0.4 s less than `fixed` have a mean difference of −0.3 s and a win rate of 1; rows
    without one (a hold task) keep the masses only; one missing task time drops the metric."""
    from mpc_mass.sweep.stats import metrics_of, sweep_stats

    gains = [0.3, 0.3, 0.2, 0.4]
    rows = [{"variant": v, "robot": "r", "scenario": "s", "duration_s": 9.0, "seed": k, "m_u_mean": 3.0,
             "m_u_max": 4.0, "task_time_s": 7.8 + 0.1 * k - (gains[k] if v == "mp" else 0.0)}
            for v in ("fixed", "mp") for k in range(4)]
    assert metrics_of(rows) == ("m_u_mean", "m_u_max", "task_time_s")
    paired = {r["metric"]: r for r in sweep_stats(rows) if r["kind"] == "paired_vs_baseline"}
    time = paired["task_time_s"]
    assert time["mean"] == pytest.approx(-0.3, abs=1e-12) and time["n"] == 4 and time["win_rate"] == 1.0
    assert time["median"] == pytest.approx(-0.3, abs=1e-12) and time["wilcoxon_p"] == pytest.approx(2 / 2**4)
    hold = [{k: v for k, v in r.items() if k != "task_time_s"} for r in rows]
    assert metrics_of(hold) == ("m_u_mean", "m_u_max")
    assert metrics_of(rows[:-1] + [dict(rows[-1], task_time_s=float("nan"))]) == ("m_u_mean", "m_u_max")


def test_figures_show_the_values_of_stats_csv(serial):
    from mpc_mass.sweep.figures import box_figure, forest_figure, read_stats, read_summary

    assert {p.name for p in (serial.out / "figures").iterdir()} == {"box.png", "cdf.png", "forest.png"}
    stats = read_stats(serial.out)
    per = {(s["variant"], s["metric"]): s for s in stats if s["kind"] == "per_variant"}
    fig = box_figure(read_summary(serial.out))
    for ax, metric in zip(fig.axes, ("m_u_mean", "m_u_max")):
        labels = [t.get_text() for t in ax.get_xticklabels()]
        assert labels == ["fixed", "nullspace_gradient"]
        medians = [line.get_ydata()[0] for line in ax.lines if line.get_gid() == "median"]
        boxes = [(min(line.get_ydata()), max(line.get_ydata())) for line in ax.lines if line.get_gid() == "box"]
        assert len(medians) == len(boxes) == 2
        for v, median, (q25, q75) in zip(labels, medians, boxes):
            s = per[(v, metric)]
            assert (median, q25, q75) == pytest.approx((s["median"], s["q25"], s["q75"]), rel=1e-12)
    paired = [s for s in stats if s["kind"] == "paired_vs_baseline"]
    assert [s["variant"] for s in paired] == ["nullspace_gradient"] * 2
    forest = forest_figure(stats).axes[0]
    segments = forest.collections[0].get_segments()
    points = forest.lines[0].get_xdata()
    rows = read_summary(serial.out)
    for s, seg, x in zip(paired, segments, points):
        assert (seg[0][0], seg[1][0], x) == pytest.approx((s["ci_low"], s["ci_high"], s["mean"]), rel=1e-12)
        d = [r[s["metric"]] - b[s["metric"]] for r in rows for b in rows  # the paired mean, recomputed by hand
             if r["variant"] == "nullspace_gradient" and b["variant"] == "fixed" and r["seed"] == b["seed"]]
        assert x == pytest.approx(np.mean(d), rel=1e-12) and len(d) == 4


@pytest.mark.slow
def test_shipped_study_sweeps_randomise_and_nest_in_the_1000_human_file():
    from mpc_mass.sweep.tune import load_tune

    folder = ROOT / "studies" / "sweeps"
    big = {c.id for c in load_sweep(folder / "paper_1000.toml").cells()}
    tune = load_tune(folder / "tune_nullspace_gradient.toml")
    for name, humans in (("lwr4plus", 100), ("lwr4plus_cad", 20), ("panda", 20)):
        spec = load_sweep(folder / f"{name}.toml")
        assert spec.randomise and len(spec.seeds) >= humans and spec.robots == (name,)
        assert {c.id for c in spec.cells()} <= big  # a --resume into the big sweep's folder reuses these cells
        assert set(spec.seeds).isdisjoint(tune.test_seeds)  # the tuning's held-out humans stay held out
    assert len(load_sweep(folder / "paper_1000.toml").seeds) == 1000


def test_paper_section_values_are_the_stats_and_the_rows(serial):
    from mpc_mass.paper.results import key_units
    from mpc_mass.paper.sweep_report import sweep_section

    section = sweep_section(serial.out)
    values = section["values"]
    rows = [r for r in serial.rows if r["variant"] == "fixed"]
    assert (values["sweep_test_cells"], values["sweep_test_humans"], values["sweep_test_duration_s"]) == (8, 4, 0.3)
    assert values["sweep_test_fixed_m_u_mean_median_kg"] == pytest.approx(np.median([r["m_u_mean"] for r in rows]),
                                                                          rel=1e-12)
    assert values["sweep_test_fixed_m_u_max_mean_kg"] == pytest.approx(np.mean([r["m_u_max"] for r in rows]), rel=1e-12)
    key = "sweep_test_nullspace_gradient_vs_fixed_m_u_mean"
    d = [n["m_u_mean"] - f["m_u_mean"] for n in serial.rows for f in rows
         if n["variant"] == "nullspace_gradient" and n["seed"] == f["seed"]]
    assert values[f"{key}_mean_kg"] == pytest.approx(np.mean(d), rel=1e-12) and values[f"{key}_n"] == 4
    assert values[f"{key}_win_rate_pct"] == pytest.approx(100 * np.mean(np.array(d) < 0))
    assert all(key_units(k) != ("",) or k.endswith(("_cells", "_humans", "_p", "_n")) for k in values)
    assert "## Sweep `test` (8 episodes)" in section["markdown"] and "4 randomised humans" in section["markdown"]


def test_clairvoyant_on_a_sweep_bounds_every_variant_and_scores_its_own_log(serial):
    """`mpc-mass clairvoyant --sweep`: the bound of each seed is below every variant's mean m_u at its knots, and the
    gap is recomputed here from the cell's parquet log (np.interp at the knots of the stored plan's grid)."""
    from mpc_mass.bounds.clairvoyant import ClairvoyantSettings
    from mpc_mass.bounds.sweep import read_clairvoyant, sweep_clairvoyant

    rows = sweep_clairvoyant(serial.out, humans=1, settings=ClairvoyantSettings(knot_dt=0.1), echo=lambda _: None)
    stored = read_clairvoyant(serial.out)
    assert [r["gap_to_clairvoyant_pct"] for r in stored] == pytest.approx([r["gap_to_clairvoyant_pct"] for r in rows])
    seeds = {r["seed"] for r in rows}
    assert len(seeds) == 1 and {r["variant"] for r in rows} == {r["variant"] for r in serial.rows}
    by_variant = {r["variant"]: r for r in serial.rows if r["seed"] in seeds}
    for r in rows:
        assert r["bound_success"] and r["m_u_clairvoyant_mean"] <= r["m_u_at_knots_mean"] + 1e-9
        table = pq.read_table(cell_log_path(serial.out, by_variant[r["variant"]]["cell_id"]))
        t, m = table["t"].to_numpy(), table["m_u_true"].to_numpy()
        knots = np.arange(1, round(r["duration_s"] / 0.1) + 1) * 0.1
        expected = np.interp(knots, t, m).mean()
        assert r["m_u_at_knots_mean"] == pytest.approx(expected, rel=1e-9)
        assert r["gap_to_clairvoyant_pct"] == pytest.approx(100 * (expected / r["m_u_clairvoyant_mean"] - 1), rel=1e-9)


def test_a_cell_runs_its_scenarios_robot_with_payload_and_base(tmp_path):
    """pick-place carries a 1 kg payload on a base 0.75 m up: a sweep cell's episode is the one `run_episode` gives
    on the scenario's own robot (`Scenario.load_robot`), tick for tick, and its end-effector starts on the first
    waypoint (z = 1.15 m, reachable only from the raised base)."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import formulations_dir, load_formulation

    path = tmp_path / "pp.toml"
    path.write_text('scenarios = ["pick-place"]\nformulations = ["fixed"]\nseeds = [0]\nduration_s = 0.05\n')
    result = run_sweep(path, tmp_path / "out", scheduler="serial", progress=False, figures=False)
    scenario = get_scenario("pick-place").with_overrides(duration_s=0.05)
    log = run_episode(scenario, load_formulation(formulations_dir() / "fixed.toml"), SimSettings(progress=False),
                      scenario.load_robot())
    assert result.rows[0]["m_u_mean"] == float(np.mean(log["m_u"])) and result.rows[0]["m_u_mean"] > 3.0
    table = pq.read_table(cell_log_path(tmp_path / "out", result.ran[0]))
    assert table.column("robot_point_2").to_numpy()[0] == pytest.approx(1.15, abs=2e-3)


def test_a_setting_added_at_its_neutral_default_keeps_the_cell_ids():
    """`mpc`'s `direction` came after the committed sweeps: at its default ("human", the earlier episodes) a cell's
    id is the one computed without the field, by hand from the description; set to "motion", the id changes."""
    import hashlib

    from mpc_mass.formulations import load_formulation

    spec = sweep_from_dict({"scenarios": ["paper-circle"], "formulations": ["mpc"], "seeds": [0], "duration_s": 0.1},
                           "ids.toml")
    cell = spec.cells()[0]
    described = cell.describe()
    assert "direction" not in described["formulation"]["settings"]
    full = load_formulation("mpc").as_dict()
    assert full["settings"]["direction"] == "human"
    del full["settings"]["direction"], full["source"], full["description"]
    # the baselines' `start` and `[safety]` came after the committed sweeps too: at their defaults, out of the id
    assert "start" not in described["formulation"] and "safety" not in described["formulation"]
    del full["start"], full["safety"]
    by_hand = {**described, "formulation": full}
    text = json.dumps(by_hand, sort_keys=True, default=repr)
    assert cell.id == hashlib.sha256(text.encode()).hexdigest()[:16]
    moved = sweep_from_dict({"scenarios": ["paper-circle"], "formulations": ["mpc"], "seeds": [0],
                             "duration_s": 0.1, "overrides": {"settings": {"direction": ["motion"]}}}, "ids.toml")
    assert moved.cells()[0].describe()["formulation"]["settings"]["direction"] == "motion"
    assert moved.cells()[0].id != cell.id
