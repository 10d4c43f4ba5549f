"""A sweep's statistics (`stats.csv`): per variant median, IQR, mean with a seeded bootstrap 95 % CI of the masses
(and of the task time on a path task); paired differences against the baseline (the sweep file's `baseline`, default
`fixed`) per seed with a bootstrap CI, Wilcoxon p-value and win rate (the share of pairs where the variant is lower:
a lower mass, a shorter task)."""

from __future__ import annotations

import csv
import io
import warnings
from pathlib import Path

import numpy as np

from mpc_mass.episode.logs import write_atomic

METRICS = ("m_u_mean", "m_u_max")  # kg
PATH_METRICS = ("task_time_s",)  # s, on a path task: every row has it
UNITS = {"m_u_mean": "kg", "m_u_max": "kg", "task_time_s": "s"}
BASELINE = "fixed"
N_BOOTSTRAP = 2000
BOOTSTRAP_SEED = 0  # the CIs are reproducible: the same rows give the same file
COLUMNS = ("kind", "variant", "baseline", "metric", "n", "median", "q25", "q75", "iqr", "mean", "ci_low", "ci_high",
           "wilcoxon_p", "win_rate")
PAIR_KEYS = ("robot", "scenario", "duration_s", "seed")  # what a paired difference holds fixed


def bootstrap_ci(x: np.ndarray, level: float = 0.95, n: int = N_BOOTSTRAP, seed: int = BOOTSTRAP_SEED
                 ) -> tuple[float, float]:
    """Return the percentile bootstrap CI of the mean of `x` (seeded resampling)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n, x.size))].mean(axis=1)
    tail = (1 - level) / 2 * 100
    return float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def describe(x: np.ndarray) -> dict:
    """Return n, median, quartiles, IQR, mean and its bootstrap 95 % CI of `x` (units of `x`)."""
    x = np.asarray(x, dtype=float)
    q25, median, q75 = (float(v) for v in np.percentile(x, [25, 50, 75]))
    low, high = bootstrap_ci(x)
    return {"n": int(x.size), "median": median, "q25": q25, "q75": q75, "iqr": q75 - q25, "mean": float(np.mean(x)),
            "ci_low": low, "ci_high": high}


def wilcoxon_p(d: np.ndarray) -> float:
    """Return the two-sided Wilcoxon signed-rank p-value of the differences `d` (nan when all are zero)."""
    from scipy.stats import wilcoxon

    d = np.asarray(d, dtype=float)
    if d.size == 0 or not np.any(d != 0):
        return float("nan")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return float(wilcoxon(d).pvalue)
        except ValueError:
            return float("nan")


def metrics_of(rows: list[dict]) -> tuple[str, ...]:
    """Return the metrics of these summary rows: the masses (kg), and the task time (s) when every row has a finite
    one (a path task)."""
    def finite(value) -> bool:
        return isinstance(value, (int, float)) and bool(np.isfinite(value))

    return METRICS + tuple(m for m in PATH_METRICS if rows and all(finite(r.get(m)) for r in rows))


def sweep_stats(rows: list[dict], baseline: str = BASELINE) -> list[dict]:
    """Return the statistics rows: one per (variant, metric), then paired differences (variant - baseline), in the
    metric's unit (`UNITS`)."""
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    metrics = metrics_of(rows)
    out = []
    for variant in variants:
        sel = [r for r in rows if r["variant"] == variant]
        for metric in metrics:
            out.append({"kind": "per_variant", "variant": variant, "metric": metric,
                        **describe([r[metric] for r in sel])})
    base = {tuple(r[k] for k in PAIR_KEYS): r for r in rows if r["variant"] == baseline}
    if not base:
        return out
    for variant in variants:
        if variant == baseline:
            continue
        pairs = [(r, base[key]) for r in rows if r["variant"] == variant
                 and (key := tuple(r[k] for k in PAIR_KEYS)) in base]
        for metric in metrics:
            d = np.array([r[metric] - b[metric] for r, b in pairs])
            if not d.size:
                continue
            out.append({"kind": "paired_vs_baseline", "variant": variant, "baseline": baseline, "metric": metric,
                        **describe(d), "wilcoxon_p": wilcoxon_p(d), "win_rate": float(np.mean(d < 0))})
    return out


def write_stats(out: Path, rows: list[dict], baseline: str = BASELINE) -> list[dict]:
    """Write `stats.csv` (kg, s; paired rows: variant - baseline, win rate = share of pairs where it is lower)."""
    stats = sweep_stats(rows, baseline)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(stats)
    write_atomic(Path(out) / "stats.csv", buf.getvalue())
    return stats
