"""A sweep's statistics figures (`figures/` of its output folder): box plots per variant, CDFs, a forest plot.

- `box.png`: per variant, the distribution over cells of `m_u_mean` and `m_u_max` (kg), and on a path task of
  `task_time_s` (s); matplotlib's box (median, quartiles; whiskers at 1.5 IQR) computed from the summary rows.
- `cdf.png`: per variant, the empirical CDF over cells of `m_u_mean` (solid) and `m_u_max` (dashed), kg; the
  legend beside the axes.
- `forest.png`: per variant and metric, the mean paired difference against the baseline (`stats.csv`'s, same robot,
  scenario, duration and seed; kg, negative = lower mass) with its bootstrap 95 % CI, from `stats.csv`; the masses
  only (a path task's time is in `box.png` and `stats.csv`).

`sweep_figures(out)` draws them from a finished sweep folder (`summary.parquet`, `stats.csv`); `run_sweep` calls
it, and the paper can call it on any sweep folder.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from mpc_mass.plots.style import DOUBLE_COLUMN_IN, SMALL_PT, save_figure, style_axes
from mpc_mass.sweep.stats import BASELINE, METRICS, UNITS, metrics_of

STAT_FLOATS = ("median", "q25", "q75", "iqr", "mean", "ci_low", "ci_high", "wilcoxon_p", "win_rate")
LINESTYLES = {"m_u_mean": "-", "m_u_max": "--"}


def read_stats(out: Path) -> list[dict]:
    """Return the rows of a sweep's `stats.csv`, numbers as floats (empty cells: nan), n as int."""
    with open(Path(out) / "stats.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in STAT_FLOATS:
            r[k] = float(r[k]) if r.get(k) not in (None, "") else float("nan")
        r["n"] = int(r["n"])
    return rows


def read_summary(out: Path) -> list[dict]:
    """Return the summary rows of a sweep folder (`summary.parquet`), in cell order."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out) / "summary.parquet").to_pylist()


def _variants(rows: list[dict]) -> list[str]:
    return list(dict.fromkeys(r["variant"] for r in rows))


def box_figure(rows: list[dict], metrics: tuple[str, ...] | None = None):
    """Return a figure with one box per variant for each metric (kg; a path task's time in s), one panel per metric
    (default: `metrics_of(rows)`)."""
    import matplotlib.pyplot as plt

    metrics = metrics_of(rows) if metrics is None else metrics
    variants = _variants(rows)
    fig, axes = plt.subplots(1, len(metrics), figsize=(DOUBLE_COLUMN_IN, 2.6), squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        data = [np.array([r[metric] for r in rows if r["variant"] == v], dtype=float) for v in variants]
        ax.boxplot(data, tick_labels=variants, widths=0.6, flierprops={"markersize": 2},
                   medianprops={"gid": "median"}, boxprops={"gid": "box"})  # gids: to find them again
        ax.set_ylabel(f"{metric} [{UNITS[metric]}]")
        ax.tick_params(axis="x", labelrotation=30)
        plt.setp(ax.get_xticklabels(), ha="right", rotation_mode="anchor")  # long names end under their box
        style_axes(ax, locators=False)
    fig.tight_layout()
    return fig


def cdf_figure(rows: list[dict], metrics: tuple[str, ...] = METRICS):
    """Return a figure with the empirical CDF over cells of each metric (kg) per variant."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(DOUBLE_COLUMN_IN * 0.8, 2.6), layout="constrained")  # legend: right
    for i, variant in enumerate(_variants(rows)):
        for metric in metrics:
            values = np.array([r[metric] for r in rows if r["variant"] == variant], dtype=float)
            ax.ecdf(values, color=f"C{i % 10}", ls=LINESTYLES.get(metric, ":"), label=f"{variant} {metric}")
    ax.set_xlabel("reflected mass m_u [kg] (per cell)")
    ax.set_ylabel("share of cells")
    ax.legend(fontsize=SMALL_PT, frameon=False, loc="upper left", bbox_to_anchor=(1.02, 1.0),
              borderaxespad=0.0)  # beside the curves, not on them
    style_axes(ax, locators=False)
    return fig


def forest_figure(stats: list[dict], baseline: str = BASELINE):
    """Return a forest plot: per (variant, metric) the mean paired difference against `baseline` and its CI (kg)."""
    import matplotlib.pyplot as plt

    paired = [s for s in stats if s["kind"] == "paired_vs_baseline" and s["metric"] in METRICS]
    fig, ax = plt.subplots(figsize=(DOUBLE_COLUMN_IN / 2, 0.6 + 0.3 * max(len(paired), 1)))
    y = np.arange(len(paired))[::-1]
    if paired:
        ax.hlines(y, [s["ci_low"] for s in paired], [s["ci_high"] for s in paired], color="k", lw=1.2)
        ax.plot([s["mean"] for s in paired], y, "o", color="k", ms=3.5, ls="none")
    ax.axvline(0.0, color="0.5", lw=0.8, ls="--")
    ax.set_yticks(y, [f"{s['variant']} {s['metric']}" for s in paired])
    ax.set_xlabel(f"paired difference vs {baseline} [kg] (mean, bootstrap 95 % CI)")
    style_axes(ax, locators=False)
    fig.tight_layout()
    return fig


def sweep_figures(out: str | Path, dest: str | Path | None = None, rows: list[dict] | None = None,
                  stats: list[dict] | None = None) -> dict[str, Path]:
    """Write `box.png`, `cdf.png` and `forest.png` of a sweep folder into `dest` (default `<out>/figures`).

    Return {name: path}. `rows` and `stats` default to the folder's `summary.parquet` and `stats.csv`.
    """
    out = Path(out)
    dest = Path(dest) if dest is not None else out / "figures"
    rows = read_summary(out) if rows is None else rows
    stats = read_stats(out) if stats is None else stats
    paths = {"box": dest / "box.png", "cdf": dest / "cdf.png", "forest": dest / "forest.png"}
    save_figure(box_figure(rows), paths["box"], dpi=150)
    save_figure(cdf_figure(rows), paths["cdf"], dpi=150)
    baseline = next((s["baseline"] for s in stats if s["kind"] == "paired_vs_baseline"), BASELINE)
    save_figure(forest_figure(stats, baseline), paths["forest"], dpi=150)
    return paths
