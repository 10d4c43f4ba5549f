"""The clairvoyant bound on a subset of a finished sweep's humans: `clairvoyant.csv` in the sweep folder.

`mpc-mass clairvoyant --sweep DIR [--humans N]` takes the first N seeds of the sweep (in order), rebuilds each
seed's randomised scenario exactly as its cells ran it (`mpc_mass.sweep.cell.run_cell`: the scenario with the
cell's duration, seed and robot, then `mpc_mass.episode.randomise.randomised`), solves its clairvoyant bound
(`mpc_mass.bounds.clairvoyant`, the whole episode known) and scores every variant's cell of that seed against it: its
logged `m_u_true` (cells/<id>.parquet) at the bound's knots, as `mpc_mass.bounds.files.clairvoyant_gap` does for
a compare run. One row per (seed, variant): `robot, scenario, seed, variant, m_u_clairvoyant_mean` (kg),
`m_u_at_knots_mean` (kg), `gap_to_clairvoyant_pct`, `bound_success`, `bound_wall_time_s`. A failed bound gives NaN
gaps (it bounds nothing).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from mpc_mass.episode.logs import write_atomic

FILE = "clairvoyant.csv"
COLUMNS = ("robot", "scenario", "seed", "duration_s", "variant", "m_u_clairvoyant_mean", "m_u_at_knots_mean",
           "gap_to_clairvoyant_pct", "bound_success", "bound_wall_time_s")


def _records(out: Path) -> list[dict]:
    return [json.loads(p.read_text(encoding="utf-8")) for p in sorted((Path(out) / "cells").glob("*.json"))]


def sweep_clairvoyant(out: str | Path, humans: int = 10, settings=None, echo=print) -> list[dict]:
    """Bound the first `humans` seeds of the sweep folder `out` (per robot, scenario and duration), write
    `clairvoyant.csv` there atomically; return its rows (module docstring)."""
    import pyarrow.parquet as pq

    from mpc_mass.bounds.clairvoyant import ClairvoyantSettings, clairvoyant_bound
    from mpc_mass.bounds.files import at_knots

    out = Path(out)
    settings = settings or ClairvoyantSettings()
    rows = []
    for scenario, cells in seed_scenarios(out, humans):
        c = cells[0]["cell"]
        robot_name, scenario_name, duration, seed = c["robot"], c["scenario"], c["duration_s"], c["seed"]
        robot = scenario.load_robot()
        result = clairvoyant_bound(scenario, robot, settings)
        echo(f"seed {seed} ({robot_name}, {scenario_name}, {duration:g} s): {result.status}, bound mean "
             f"{result.mean:.4f} kg in {result.wall_time_s:.1f} s")
        for r in cells:
            table = pq.read_table(out / "cells" / f"{r['id']}.parquet", columns=["t", "m_u_true"])
            m = at_knots(result, table["t"].to_numpy(), table["m_u_true"].to_numpy())
            gap = 100.0 * (m.mean() - result.mean) / result.mean if result.success else float("nan")
            rows.append({"robot": robot_name, "scenario": scenario_name, "seed": seed, "duration_s": duration,
                         "variant": r["row"]["variant"], "m_u_clairvoyant_mean": result.mean,
                         "m_u_at_knots_mean": float(m.mean()), "gap_to_clairvoyant_pct": gap,
                         "bound_success": bool(result.success), "bound_wall_time_s": result.wall_time_s})
    write_rows(out / FILE, COLUMNS, rows)
    return rows


def seed_scenarios(out: Path, humans: int | None = None) -> list[tuple]:
    """Return per seed of a finished sweep folder (the first `humans` seeds, default all; per robot, scenario and
    duration) its scenario rebuilt as its cells ran it and its cells' records sorted by variant; ValueError for a
    folder without cells or a seed whose human is not the one its cells ran."""
    from mpc_mass.episode.randomise import randomised
    from mpc_mass.episode.scenarios import get_scenario

    records = _records(out)
    if not records:
        raise ValueError(f"{out}: no finished cells (cells/*.json); is it a sweep folder?")
    seeds = sorted({r["cell"]["seed"] for r in records})[:humans]
    groups: dict[tuple, list[dict]] = {}
    for r in records:
        c = r["cell"]
        if c["seed"] in seeds:
            groups.setdefault((c["robot"], c["scenario"], c["duration_s"], c["seed"], c["randomise"]), []).append(r)
    out_list = []
    for (robot_name, scenario_name, duration, seed, randomise), cells in sorted(groups.items()):
        scenario = get_scenario(scenario_name).with_overrides(duration_s=duration, seed=seed, robot=robot_name)
        if randomise:
            scenario, _ = randomised(scenario)
        if any(r["human_params"] != scenario.human.params for r in cells):
            raise ValueError(f"{out}: seed {seed}'s human is not the one its cells ran (the scenario file changed?)")
        out_list.append((scenario, sorted(cells, key=lambda r: r["row"]["variant"])))
    return out_list


def write_rows(path: Path, columns: tuple[str, ...], rows: list[dict]) -> None:
    """Write `rows` as a CSV file with `columns`, atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(path, buf.getvalue())


def read_rows(path: Path) -> list[dict]:
    """Return a CSV file's rows as dicts of strings, [] when there is no file."""
    if not Path(path).is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def read_clairvoyant(out: str | Path) -> list[dict]:
    """Return the rows of a sweep folder's clairvoyant.csv (numbers as floats), [] when it has none."""
    rows = read_rows(Path(out) / FILE)
    for r in rows:
        for k in ("m_u_clairvoyant_mean", "m_u_at_knots_mean", "gap_to_clairvoyant_pct", "bound_wall_time_s",
                  "duration_s"):
            r[k] = float(r[k])
        r["seed"], r["bound_success"] = int(r["seed"]), r["bound_success"] == "True"
    return rows


def gap_stats(rows: list[dict]) -> list[dict]:
    """Return per variant: n (humans with a successful bound), the mean gap (%) with its bootstrap 95 % CI, the
    median gap and the bound's mean (kg)."""
    from mpc_mass.sweep.stats import bootstrap_ci

    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        sel = [r for r in rows if r["variant"] == variant and r["bound_success"]]
        gaps = np.array([r["gap_to_clairvoyant_pct"] for r in sel])
        low, high = bootstrap_ci(gaps)
        out.append({"variant": variant, "n": len(sel), "mean_pct": float(gaps.mean()) if sel else float("nan"),
                    "ci_low_pct": low, "ci_high_pct": high,
                    "median_pct": float(np.median(gaps)) if sel else float("nan"),
                    "bound_mean_kg": float(np.mean([r["m_u_clairvoyant_mean"] for r in sel])) if sel else float("nan")})
    return out
