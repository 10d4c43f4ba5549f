"""The walk bound on every human of a finished hold sweep: `walk_bound.csv` in the sweep folder.

`mpc-mass walk-bound --sweep DIR` rebuilds each seed's randomised scenario exactly as its cells ran it (as
`mpc_mass.bounds.sweep` does for the clairvoyant bound), computes its walk bound (`mpc_mass.bounds.walk_bound`:
the best constant posture and the best posture path for that person's circle) and scores every variant's cell of
that seed at its logged masses (cells/<id>.parquet: `m_u_true`; a cell's log holds no strings, so the region at
each tick is the declared person's closest to the held end-effector, `walk_bound.person_seen_from`, as the loop
perceives it without latency or noise). One row per (seed, variant): `robot,
scenario, seed, duration_s, variant, constant_mean_m_s, tracking_mean_m_s, mean_speed_m_s, lowest_speed_m_s,
vs_constant_pct, share_of_room_pct` (speeds in m/s, the last two in %).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mpc_mass.bounds.sweep import read_rows, seed_scenarios, write_rows
from mpc_mass.bounds.walk_bound import STEP_S, contact_of, logged_speeds, person_seen_from, walk_bound

FILE = "walk_bound.csv"
COLUMNS = ("robot", "scenario", "seed", "duration_s", "variant", "constant_mean_m_s", "tracking_mean_m_s",
           "mean_speed_m_s", "lowest_speed_m_s", "vs_constant_pct", "share_of_room_pct")


def sweep_walk_bound(out: str | Path, step_s: float = STEP_S, postures: int = 60, echo=print) -> list[dict]:
    """Bound every seed of the hold sweep folder `out` and score its cells; write `walk_bound.csv` there
    atomically; return its rows (module docstring). ValueError for a folder without cells or with a path task."""
    import pyarrow.parquet as pq

    out = Path(out)
    rows = []
    for scenario, cells in seed_scenarios(out):
        c = cells[0]["cell"]
        robot_name, scenario_name, duration, seed = c["robot"], c["scenario"], c["duration_s"], c["seed"]
        if scenario.task.kind != "hold" or scenario.human.latency_s or scenario.human.noise_std_m \
                or scenario.human.dropout_rate_hz:
            raise ValueError(f"{out}: {scenario_name} is not a hold task with a perfectly perceived person")
        bound = walk_bound(scenario, step_s=step_s, postures=postures)
        room = bound.tracking_mean - bound.constant_mean
        target, _ = scenario.task_and_start(scenario.load_robot())
        ticks = None
        echo(f"seed {seed} ({robot_name}, {scenario_name}): best constant {bound.constant_mean:.4f} m/s, posture "
             f"path {bound.tracking_mean:.4f} m/s")
        for r in cells:
            table = pq.read_table(out / "cells" / f"{r['id']}.parquet", columns=["t", "m_u_true"])
            t = table["t"].to_numpy()
            if ticks is None or not np.array_equal(ticks[0], t):  # every variant of a seed logs the same ticks
                ticks = (t, person_seen_from(scenario, target.translation, t)[1])
            speeds = logged_speeds(table["m_u_true"].to_numpy(), ticks[1], contact_of(scenario))
            mean = float(speeds.mean())
            rows.append({"robot": robot_name, "scenario": scenario_name, "seed": seed, "duration_s": duration,
                         "variant": r["row"]["variant"], "constant_mean_m_s": bound.constant_mean,
                         "tracking_mean_m_s": bound.tracking_mean, "mean_speed_m_s": mean,
                         "lowest_speed_m_s": float(speeds.min()),
                         "vs_constant_pct": 100.0 * (mean / bound.constant_mean - 1.0),
                         "share_of_room_pct": 100.0 * (mean - bound.constant_mean) / room if room > 0 else np.nan})
    write_rows(out / FILE, COLUMNS, rows)
    return rows


def read_walk_bound(out: str | Path) -> list[dict]:
    """Return the rows of a sweep folder's walk_bound.csv (numbers as floats, seeds as ints), [] when it has none."""
    rows = read_rows(Path(out) / FILE)
    for r in rows:
        for k in COLUMNS[5:] + ("duration_s",):
            r[k] = float(r[k])
        r["seed"] = int(r["seed"])
    return rows


def walk_stats(rows: list[dict]) -> list[dict]:
    """Return per variant: n (humans), the mean gain over the best constant posture and the mean share of the
    room (%) with their bootstrap 95 % CIs, and the mean lowest allowed speed (m/s)."""
    from mpc_mass.sweep.stats import bootstrap_ci

    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        sel = [r for r in rows if r["variant"] == variant]
        gain = np.array([r["vs_constant_pct"] for r in sel])
        share = np.array([r["share_of_room_pct"] for r in sel if np.isfinite(r["share_of_room_pct"])])
        (g_lo, g_hi), (s_lo, s_hi) = bootstrap_ci(gain), bootstrap_ci(share)
        out.append({"variant": variant, "n": len(sel), "gain_mean_pct": float(gain.mean()), "gain_ci_low_pct": g_lo,
                    "gain_ci_high_pct": g_hi, "share_mean_pct": float(share.mean()) if share.size else np.nan,
                    "share_ci_low_pct": s_lo, "share_ci_high_pct": s_hi,
                    "room_mean_pct": float(np.mean([100.0 * (r["tracking_mean_m_s"] / r["constant_mean_m_s"] - 1.0)
                                                    for r in sel])),
                    "lowest_mean_m_s": float(np.mean([r["lowest_speed_m_s"] for r in sel]))})
    return out


__all__ = ["COLUMNS", "FILE", "read_walk_bound", "sweep_walk_bound", "walk_stats"]
