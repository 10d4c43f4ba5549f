"""The posture-path bound on every person of a finished path sweep: `path_bound.csv` in the sweep folder.

`mpc-mass path-bound --sweep DIR` rebuilds each seed's randomised scenario exactly as its cells ran it (as
`mpc_mass.bounds.sweep` does for the clairvoyant bound), computes that person's posture-path bound
(`mpc_mass.bounds.path_dp`) and scores every variant's cell of the seed: its task time against the same seed's
`fixed_best` cell, and that gain's share of the bound's. One row per (seed, variant): `robot, scenario, seed,
variant, branch_s, free_s, gain_pct, task_time_s, fixed_best_s, vs_fixed_best_pct, contact_violations,
ssm_violations` (times in s, gains in %). `path_stats` pools them per variant: the mean gain over `fixed_best`,
the mean bound gain, and the share of the one in the other (the ratio of the means, with a paired bootstrap CI
over the people).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mpc_mass.bounds.path_dp import MIN_GAIN_PCT, PathBoundSettings, path_bound
from mpc_mass.bounds.sweep import read_rows, seed_scenarios, write_rows

FILE = "path_bound.csv"
COLUMNS = ("robot", "scenario", "seed", "variant", "branch_s", "free_s", "gain_pct", "task_time_s", "fixed_best_s",
           "vs_fixed_best_pct", "contact_violations", "ssm_violations")


def sweep_path_bound(out: str | Path, settings: PathBoundSettings = PathBoundSettings(), humans: int | None = None,
                     echo=print) -> list[dict]:
    """Bound every seed (the first `humans`) of the path sweep folder `out` and score its cells; write
    `path_bound.csv` there atomically; return its rows (module docstring). ValueError for a folder without cells,
    a seed without a finished `fixed_best` cell, or a hold task."""
    out = Path(out)
    rows = []
    for scenario, cells in seed_scenarios(out, humans):
        c = cells[0]["cell"]
        if scenario.task.kind != "path":
            raise ValueError(f"{out}: {c['scenario']} is not a path task; a hold sweep: mpc-mass walk-bound --sweep")
        by_variant = {r["row"]["variant"]: r["row"] for r in cells}
        base = by_variant.get("fixed_best")
        if base is None or base["task_unfinished"]:
            raise ValueError(f"{out}: seed {c['seed']} has no finished fixed_best cell to measure against "
                             f"(variants: {sorted(by_variant)})")
        summary = path_bound(scenario, settings).summary()
        echo(f"seed {c['seed']} ({c['robot']}, {c['scenario']}): fixed_best's branch {summary['branch_s']:.3f} s, "
             f"free {summary['free_s']:.3f} s ({summary['gain_pct']:.2f} %)")
        for variant, row in by_variant.items():
            t = np.nan if row["task_unfinished"] else float(row["task_time_s"])
            rows.append({"robot": c["robot"], "scenario": c["scenario"], "seed": c["seed"], "variant": variant,
                         "branch_s": summary["branch_s"], "free_s": summary["free_s"],
                         "gain_pct": summary["gain_pct"], "task_time_s": t, "fixed_best_s": base["task_time_s"],
                         "vs_fixed_best_pct": 100.0 * (1.0 - t / base["task_time_s"]),
                         "contact_violations": row["contact_violations"], "ssm_violations": row["ssm_violations"]})
    write_rows(out / FILE, COLUMNS, rows)
    return rows


def read_path_bound(out: str | Path) -> list[dict]:
    """Return the rows of a sweep folder's path_bound.csv (numbers as floats, seeds and counts as ints), [] when it
    has none."""
    rows = read_rows(Path(out) / FILE)
    for r in rows:
        for k in COLUMNS[4:10]:
            r[k] = float(r[k])
        for k in ("seed", "contact_violations", "ssm_violations"):
            r[k] = int(r[k])
    return rows


def path_stats(rows: list[dict], n_boot: int = 2000, seed: int = 0) -> list[dict]:
    """Return per variant: n (people), the mean gain over fixed_best and the mean bound gain (%), the share of the
    bound's gain the variant captures, 100 mean(gain) / mean(bound) (%), with its paired percentile bootstrap 95 %
    CI over the people (seeded; None where the bound's mean gain is below `MIN_GAIN_PCT`), and the people with a
    contact violation."""
    out = []
    for variant in dict.fromkeys(r["variant"] for r in rows):
        sel = [r for r in rows if r["variant"] == variant and np.isfinite(r["vs_fixed_best_pct"])]
        gain = np.array([r["vs_fixed_best_pct"] for r in sel])
        bound = np.array([r["gain_pct"] for r in sel])
        share = {"share_pct": None, "share_ci_low_pct": None, "share_ci_high_pct": None}
        if bound.mean() >= MIN_GAIN_PCT:  # below it a share says nothing
            idx = np.random.default_rng(seed).integers(0, len(sel), size=(n_boot, len(sel)))
            shares = 100.0 * gain[idx].mean(axis=1) / bound[idx].mean(axis=1)
            share = {"share_pct": 100.0 * float(gain.mean() / bound.mean()),
                     "share_ci_low_pct": float(np.percentile(shares, 2.5)),
                     "share_ci_high_pct": float(np.percentile(shares, 97.5))}
        out.append({"variant": variant, "n": len(sel), "gain_mean_pct": float(gain.mean()),
                    "bound_mean_pct": float(bound.mean()), **share,
                    "contact_people": sum(r["contact_violations"] > 0 for r in sel)})
    return out


__all__ = ["COLUMNS", "FILE", "path_stats", "read_path_bound", "sweep_path_bound"]
