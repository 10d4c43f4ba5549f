"""Run a sweep's cells: serially in this process, on a local Dask cluster, or on a running Dask scheduler."""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

from mpc_mass.sweep.cell import run_cell
from mpc_mass.sweep.progress import listening
from mpc_mass.sweep.spec import Cell, SweepSpec, load_sweep
from mpc_mass.sweep.stats import write_stats
from mpc_mass.sweep.storage import WALL_CLOCK_COLUMNS, done_ids, read_cell, write_json, write_summary

SERIAL = "serial"


@dataclass(frozen=True)
class SweepResult:
    """What a sweep produced: output folder, summary rows (in cell order), the ids run now and those skipped."""

    out: Path
    rows: tuple[dict, ...]
    ran: tuple[str, ...]  # ids of the cells run by this call
    skipped: tuple[str, ...]  # ids of the cells found done (resume)
    wall_time_s: float = 0.0  # s, wall time of the run (not a result)


def _bar(total: int, progress: bool):
    """Return a tqdm bar over finished cells (disabled when `progress` is false)."""
    from tqdm import tqdm

    return tqdm(total=total, desc="cells", unit="cell", disable=not progress, file=sys.stderr)


def _run_serial(cells: list[Cell], out: str, progress: bool) -> list[str]:
    """Run the cells one after the other in this process; return the ids of the failed ones."""
    with _bar(len(cells), progress) as bar:
        for cell in cells:
            run_cell(cell, out)
            bar.update()
    return []


def _run_dask(client, cells: list[Cell], out: str, progress: bool) -> list[str]:
    """Map the cells over the client's workers (pure tasks, 2 retries); return 'id: error' of the failed ones."""
    from distributed import as_completed

    salt = hashlib.sha256(out.encode()).hexdigest()[:8]  # the same cell for another folder is another task
    keys = [f"run_cell-{c.id}-{salt}" for c in cells]
    futures = client.map(run_cell, cells, [out] * len(cells), key=keys, pure=True, retries=2)
    failed = []
    with _bar(len(cells), progress) as bar:
        for future in as_completed(futures):
            if future.status == "error":
                failed.append(f"{future.key}: {future.exception()!r}")
            bar.update()
    return failed


def _client(scheduler: str | None, workers: int | None):
    """Return (client, cluster or None): a new LocalCluster by default, else a Client of the scheduler address."""
    from distributed import Client, LocalCluster

    if scheduler is None:
        with warnings.catch_warnings():  # "port 8787 in use": the HTTP server moves to another port
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
        return Client(cluster), cluster
    return Client(scheduler), None


def run_tasks(fn, args: list[tuple], workers: int | None = None, scheduler: str | None = None, *,
              then=None, on_done=None, on_progress=None) -> list:
    """Return `[fn(*a) for a in args]`, in order, or with `then`, `[then(fn(*a), *a) for a in args]`: in this process
    when `workers` is 1, `scheduler` is "serial" or there is one task; else as Dask tasks (retried twice) on a new
    LocalCluster of `workers` single-threaded processes (default one per core, at most one per task) or on the
    scheduler at `scheduler`.

    With `then`, each `then` call is a task of its own, run on any worker once its `fn` task is done: the second
    stages fill the cores while long first stages still run. `on_done(i, result)` is called in this process as each
    task i's final result arrives (in completion order). `fn` and `then` must be importable by the workers
    (module-level functions) and their arguments and results picklable. `on_progress(key, fraction)` receives what
    the tasks report through `mpc_mass.sweep.progress.reporter(key)`, in this process or from the workers.
    """
    n = workers or os.cpu_count() or 1
    if scheduler == SERIAL or (scheduler is None and n == 1) or len(args) <= 1:
        results = []
        with listening(on_progress):
            for i, a in enumerate(args):
                result = fn(*a) if then is None else then(fn(*a), *a)
                if on_done is not None:
                    on_done(i, result)
                results.append(result)
        return results
    from distributed import as_completed

    client, cluster = _client(scheduler, min(n, len(args)))
    try:
        with listening(on_progress, client):
            columns = list(zip(*args))
            futures = client.map(fn, *columns, pure=False, retries=2)
            if then is not None:
                futures = client.map(then, futures, *columns, pure=False, retries=2)
            index = {f.key: i for i, f in enumerate(futures)}
            results: list = [None] * len(futures)
            for future, result in as_completed(futures, with_results=True):
                results[index[future.key]] = result
                if on_done is not None:
                    on_done(index[future.key], result)
            return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def run_cells(cells: list[Cell], out: str | os.PathLike, scheduler: str | None = None, workers: int | None = None,
              resume: bool = False, progress: bool = True) -> tuple[tuple[dict, ...], tuple[str, ...], tuple[str, ...]]:
    """Run `cells` into `out/cells/` (with `resume`, only those without `cells/<id>.json`).

    Return (their summary rows in the given order, the ids run now, the ids found done). `scheduler` as `run_sweep`.
    """
    out = Path(out).resolve()
    done = done_ids(out) if resume else set()
    todo = [c for c in cells if c.id not in done]
    if todo and scheduler == SERIAL:
        failed = _run_serial(todo, str(out), progress)
    elif todo:
        client, cluster = _client(scheduler, workers)
        try:
            failed = _run_dask(client, todo, str(out), progress)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    else:
        failed = []
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(todo)} cells failed (their files are missing; rerun with"
                           f" resume=True): " + "; ".join(failed[:5]))
    rows = tuple(read_cell(out, c.id)["row"] for c in cells)
    return rows, tuple(c.id for c in todo), tuple(c.id for c in cells if c.id in done)


def run_sweep(spec: SweepSpec | str | os.PathLike, out: str | os.PathLike, scheduler: str | None = None,
              workers: int | None = None, resume: bool = False, progress: bool = True, figures: bool = True
              ) -> SweepResult:
    """Run every cell of `spec` (with `resume`, only those without `cells/<id>.json`); write the summary; return it.

    Writes `summary.*`, `stats.csv` and, with `figures`, `figures/{box,cdf,forest}.png` (`sweep.figures`).
    scheduler: None, a new `distributed.LocalCluster` (`workers` processes, default one per core, one thread each);
    "tcp://host:port", the Dask scheduler there (its workers must import this `mpc_mass`; `workers` is ignored);
    "serial", this process. A script starting a local cluster needs the `if __name__ == "__main__":` guard (spawn).
    """
    import time

    t0 = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    out = Path(out).resolve()
    cells = spec.cells()
    write_config(out / "sweep.json", {"sweep": spec.as_dict()}, cells, scheduler, workers, resume)
    rows, ran, skipped = run_cells(cells, out, scheduler, workers, resume, progress)
    write_summary(out, list(rows))
    write_stats(out, list(rows), spec.baseline)
    if figures:
        from mpc_mass.sweep.figures import sweep_figures

        sweep_figures(out)
    return SweepResult(out=out, rows=rows, ran=ran, skipped=skipped, wall_time_s=time.perf_counter() - t0)


def write_config(path: Path, head: dict, cells: list[Cell], scheduler: str | None, workers: int | None,
                 resume: bool) -> None:
    """Write the resolved configuration: `head`, every cell's id and content, wall-clock columns, versions."""
    from mpc_mass.episode.provenance import package_versions

    write_json(path, {
        **head, "cells": [{"id": c.id, "variant": c.variant, **c.describe()} for c in cells],
        "wall_clock_columns": list(WALL_CLOCK_COLUMNS), "versions": package_versions(),
        "execution": {"scheduler": scheduler or "local", "workers": workers, "resume": resume},
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    })
