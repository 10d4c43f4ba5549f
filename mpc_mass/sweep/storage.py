"""A sweep's output folder: `sweep.json`, `cells/<id>.json` + `cells/<id>.parquet`, `summary.parquet` + `.csv`.

Every file is written atomically (a temporary file in the same folder, then a rename): a killed worker or an
interrupted sweep never leaves a half-written file, and a cell's json (written last) means the cell is done.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mpc_mass.episode.logs import EpisodeLog, write_atomic, write_parquet_atomic

# Summary columns measured on the wall clock: they differ from run to run and machine to machine, and are left
# out of any comparison of results (every other column is identical whatever the workers and the scheduler).
WALL_CLOCK_COLUMNS = ("generator_time_median_ms", "generator_time_p99_ms", "budget_misses", "realtime_ok",
                      "qp_time_median_ms", "realtime_factor", "wall_time_s")
WALL_CLOCK_LOG_COLUMNS = ("gen_ms", "qp_ms")  # per-tick log columns measured on the wall clock (ms)


def cells_dir(out: Path) -> Path:
    """Return the folder of the per-cell files."""
    return Path(out) / "cells"


def cell_json_path(out: Path, cell_id: str) -> Path:
    """Return the path of a cell's summary row and description."""
    return cells_dir(out) / f"{cell_id}.json"


def cell_log_path(out: Path, cell_id: str) -> Path:
    """Return the path of a cell's per-tick log."""
    return cells_dir(out) / f"{cell_id}.parquet"


def done_ids(out: Path) -> set[str]:
    """Return the ids of the cells whose json exists in `out`."""
    folder = cells_dir(out)
    return {p.stem for p in folder.glob("*.json")} if folder.is_dir() else set()


def _json_default(value):
    """Return a JSON-ready form of numpy scalars and other values."""
    if isinstance(value, np.generic):
        return value.item()
    return repr(value)


def write_json(path: Path, data: dict) -> None:
    """Write `data` as indented JSON, atomically."""
    write_atomic(path, json.dumps(data, indent=2, default=_json_default, allow_nan=True))


def write_cell(out: Path, cell_id: str, record: dict, log: EpisodeLog) -> None:
    """Write a cell's per-tick log, then its json (the json last: its presence means the cell is complete)."""
    write_parquet_atomic(cell_log_path(out, cell_id), log.to_arrow(strings=False))
    write_json(cell_json_path(out, cell_id), record)


def read_cell(out: Path, cell_id: str) -> dict:
    """Return a cell's record: {"id", "cell", "row", "notes"}."""
    return json.loads(cell_json_path(out, cell_id).read_text())


def summary_columns(rows: list[dict]) -> list[str]:
    """Return the union of the rows' keys, in first-seen order."""
    return list(dict.fromkeys(k for r in rows for k in r))


def write_summary(out: Path, rows: list[dict]) -> None:
    """Write `summary.parquet` and `summary.csv` of all rows (missing values empty)."""
    import pyarrow as pa

    names = summary_columns(rows)
    table = pa.Table.from_pylist([{k: r.get(k) for k in names} for r in rows])
    write_parquet_atomic(Path(out) / "summary.parquet", table)
    first = ["cell_id", "variant", "formulation", "robot", "scenario", "seed", "duration_s"]
    csv_rows = [{**{k: r.get(k) for k in first}, **r} for r in rows]
    write_atomic(Path(out) / "summary.csv", _csv_text(csv_rows))


def _csv_text(rows: list[dict]) -> str:
    """Return the rows as CSV with every key of every row, in first-seen order."""
    import csv
    import io

    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=summary_columns(rows))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def comparable(row: dict) -> dict:
    """Return the row without its wall-clock columns (what must be identical across runs)."""
    return {k: v for k, v in row.items() if k not in WALL_CLOCK_COLUMNS}
