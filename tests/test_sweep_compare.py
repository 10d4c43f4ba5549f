"""`compare` on the sweep engine: its formulations as parallel tasks on 2 local worker processes give the same
summary values, logs and oracle bounds as one after the other in this process."""

from __future__ import annotations

import csv
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from mpc_mass.compare import CompareRequest, run_compare
from mpc_mass.sweep import WALL_CLOCK_COLUMNS
from mpc_mass.sweep.storage import WALL_CLOCK_LOG_COLUMNS

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper

FORMULATIONS = ("fixed", "nullspace_gradient")


def _run(out: Path, workers: int):
    request = CompareRequest(formulations=FORMULATIONS, duration_s=0.6, out=str(out), oracle_every_s=0.3,
                             workers=workers)
    lines = []
    rows, logs, _ = run_compare(request, echo=lines.append)
    return rows, logs, lines


def _csv(path: Path, drop=()) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(fh)]


def test_two_workers_give_the_serial_values(tmp_path):
    serial_rows, serial_logs, _ = _run(tmp_path / "serial", 1)
    rows, logs, lines = _run(tmp_path / "two", 2)
    assert "workers: 2" in lines[0]
    # progress: each formulation announced once as it finishes (episode, then its oracle scoring), counted
    done = sorted(line for line in lines if ": done (" in line)
    assert [line.split(" (")[1].split(",")[0] for line in sorted(done, key=lambda x: x.split("(")[1])] == [
        "1 of 2", "2 of 2"]
    assert sorted(line.split(":")[0] for line in done) == sorted(FORMULATIONS)
    same = [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in rows]
    assert same == [{k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS} for r in serial_rows]
    assert [r["formulation"] for r in rows] == list(FORMULATIONS)
    assert rows[1]["m_u_mean"] != rows[0]["m_u_mean"] and rows[0]["m_u_oracle_mean"] > 0
    for name in FORMULATIONS:
        for key, column in logs[name].columns.items():
            if key not in WALL_CLOCK_LOG_COLUMNS:
                assert (column == serial_logs[name].columns[key]).all(), (name, key)
        two = pq.read_table(tmp_path / "two" / "logs" / f"{name}.parquet")
        serial = pq.read_table(tmp_path / "serial" / "logs" / f"{name}.parquet")
        drop = [c for c in two.column_names if c in WALL_CLOCK_LOG_COLUMNS]
        assert two.drop_columns(drop).equals(serial.drop_columns(drop))
        assert _csv(tmp_path / "two" / "oracle" / f"{name}.csv") == _csv(tmp_path / "serial" / "oracle" / f"{name}.csv")
    summary = _csv(tmp_path / "two" / "summary.csv", WALL_CLOCK_COLUMNS)
    assert summary == _csv(tmp_path / "serial" / "summary.csv", WALL_CLOCK_COLUMNS)


def test_cli_compare_takes_workers(tmp_path, capsys):
    from mpc_mass.cli import main

    assert main(["compare", "--formulations", "fixed", "--duration", "0.2", "--no-oracle", "--workers", "1",
                 "--out", str(tmp_path)]) == 0
    assert "workers: 1" in capsys.readouterr().err
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        CompareRequest(workers=0)


def test_run_tasks_chains_a_second_stage_and_reports_each_result_once():
    """Serially: then(fn(*a), *a) per task, in order, and on_done once per task with its final result."""
    import operator

    from mpc_mass.sweep.run import run_tasks

    seen = []
    out = run_tasks(operator.mul, [(2, 3), (4, 5)], workers=1, then=min, on_done=lambda i, r: seen.append((i, r)))
    assert out == [min(6, 2, 3), min(20, 4, 5)] == [2, 4]
    assert seen == [(0, 2), (1, 4)]
    assert run_tasks(operator.mul, [(2, 3), (4, 5)], workers=1) == [6, 20]
