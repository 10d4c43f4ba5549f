"""Figures (matplotlib): episode quantities against time, formulations faceted by family; the oracle band; the
trade-off.

Many formulations are faceted into panels of at most `PANEL_FORMULATIONS` (`mpc_mass.plots.style.family_panels`),
each with its legend outside the data and away from the axis labels; the trade-off numbers its points (labels placed
so that none overlaps another, `mpc_mass.plots.labels`) and lists the numbers in its legend. The paper figures are
one 3.5 in column wide with 8 pt text; the style (sizes, colours, `save_figure`) is `mpc_mass.plots.style`'s.
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt  # headless, matplotlib picks Agg itself; in Jupyter the inline backend stays
import numpy as np

from mpc_mass.episode.logs import EpisodeLog
from mpc_mass.plots.labels import place_point_labels
from mpc_mass.plots.style import (
    BAND_COLOR,
    DOUBLE_COLUMN_IN,
    FONT_PT,
    GRID_ALPHA,
    ORACLE_LINE,
    SINGLE_COLUMN_IN,
    SMALL_PT,
    by_family,
    family_panels,
    formulation_colors,
    formulation_styles,
    style_axes,
)

THETA_LABEL = "$\\theta$ [deg]\nu to world y"  # the angle of u to the world y axis, as in the seed's Fig. 2
PANELS = (("m_u", "reflected mass $m_u$ [kg]"), ("d", "distance $d$ [m]"), ("theta_deg", THETA_LABEL))
SWITCH_LINE = {"ls": ":", "lw": 0.7, "alpha": 0.8}  # where the closest body region changes
SWITCH_GID = "region_switch"  # the gid of the vertical marks (one collection per formulation and axes)


def region_switch_times(log: EpisodeLog) -> np.ndarray:
    """Return the times (s) at which the logged closest body region changes (θ and u may jump there)."""
    if "region" not in log.columns:
        return np.empty(0)
    region = np.asarray(log["region"], dtype=object)
    changed = np.flatnonzero(region[1:] != region[:-1]) + 1
    return np.asarray(log["t"])[changed]


def mark_region_switches(ax, log: EpisodeLog, color) -> None:
    """Draw a dotted vertical line at each closest-region change of `log` on `ax` (one collection, gid SWITCH_GID:
    marks are not curves, so they do not count against a panel's curves)."""
    t = region_switch_times(log)
    if len(t):
        ax.vlines(t, 0.0, 1.0, transform=ax.get_xaxis_transform(), colors=[color], linestyles=SWITCH_LINE["ls"],
                  lw=SWITCH_LINE["lw"], alpha=SWITCH_LINE["alpha"], zorder=1, gid=SWITCH_GID)


def plot_time_series(logs: Mapping[str, EpisodeLog], title: str = "", definition: str = "khatib"):
    """Return a figure: rows m_u, d and θ against time (s); a column per panel of formulations (`family_panels`).

    Each formulation has its family's colour and its own line style and markers, so curves that coincide stay
    visible; a column's legend sits above it; dotted verticals on the θ panels mark where the closest body region
    changes (the closest point then jumps to another capsule).
    """
    names = by_family(list(logs))
    panels = family_panels(names)
    fig, axes = plt.subplots(len(PANELS), len(panels), figsize=(DOUBLE_COLUMN_IN, 6.4), sharex=True, sharey="row",
                             squeeze=False, layout="constrained")
    colors, styles = formulation_colors(names), formulation_styles(names)
    for j, group in enumerate(panels):
        for name in group:
            log = logs[name]
            for ax, (key, _) in zip(axes[:, j], PANELS):
                ax.plot(log["t"], log[key], label=name, lw=1.2, color=colors[name], **styles[name])
            mark_region_switches(axes[-1, j], log, colors[name])
        axes[0, j].legend(loc="lower center", bbox_to_anchor=(0.5, 1.02), ncol=1 if len(panels) > 1 else 2,
                          fontsize=SMALL_PT, frameon=False, borderaxespad=0.0, handlelength=2.2)
        axes[-1, j].set_xlabel("time [s]", fontsize=FONT_PT + 1)
        for ax in axes[:, j]:
            ax.grid(alpha=GRID_ALPHA)
            ax.tick_params(labelsize=SMALL_PT)
    for ax, (key, label) in zip(axes[:, 0], PANELS):
        ax.set_ylabel(label if key != "m_u" else f"$m_u$ ({definition}) [kg]", fontsize=FONT_PT + 1)
    if any(len(region_switch_times(log)) for log in logs.values()):
        fig.legend([plt.Line2D([], [], color="0.3", **SWITCH_LINE)], ["closest body region changes"],
                   loc="outside lower center", fontsize=SMALL_PT, frameon=False)
    fig.suptitle(title or f"$m_u$ ({definition}), distance and $\\theta$ per formulation", fontsize=10)
    return fig


def bounds_envelope(bounds: Mapping[str, Mapping]) -> tuple:
    """Return (t s, lowest m_u_oracle kg, highest m_u_worst kg) over formulations, on the first one's sample times."""
    first = next(iter(bounds.values()))
    t = np.asarray(first["t"], dtype=float)
    lows = [np.interp(t, b["t"], b["m_u_oracle"]) for b in bounds.values()]
    highs = [np.interp(t, b["t"], b["m_u_worst"]) for b in bounds.values()]
    return t, np.min(lows, axis=0), np.max(highs, axis=0)


def plot_mass_with_bounds(logs: Mapping[str, EpisodeLog], bounds: Mapping[str, Mapping], definition: str = "khatib",
                          title: str = ""):
    """Return a figure, one column wide: m_u (kg) against time (s) per formulation over the oracle's lower bound and
    [oracle, worst] band, a panel per group of formulations (`family_panels`, shared axes) with its legend above it;
    the band's and the bound's legend below the time axis."""
    names = by_family(list(logs))
    panels = family_panels(names)
    fig, axes = plt.subplots(len(panels), 1, figsize=(SINGLE_COLUMN_IN, 0.9 + 1.55 * len(panels)), sharex=True,
                             sharey=True, squeeze=False, layout="constrained")
    t, low, high = bounds_envelope(bounds)
    colors, styles = formulation_colors(names), formulation_styles(names)
    for ax, group in zip(axes[:, 0], panels):
        ax.fill_between(t, low, high, color=BAND_COLOR, lw=0, label="range [oracle, worst]", zorder=0)
        ax.plot(t, low, **ORACLE_LINE, label="oracle (lowest)", zorder=1)
        drawn = []
        for name in group:
            log = logs[name]
            drawn += ax.plot(log["t"], log[f"m_u_{definition}"], lw=1.1, label=name, color=colors[name], zorder=2,
                             **styles[name])
        ax.set_ylabel(f"$m_u$ ({definition}) [kg]", fontsize=FONT_PT)
        ax.set_xlim(t[0], t[-1])
        style_axes(ax)
        ax.legend(handles=drawn, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=SMALL_PT,
                  frameon=False, handlelength=1.8, columnspacing=0.8, handletextpad=0.4, borderaxespad=0.2)
    axes[-1, 0].set_xlabel("time [s]", fontsize=FONT_PT)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles[:2], labels[:2], loc="outside lower center", ncol=2, fontsize=SMALL_PT, frameon=False,
               handlelength=1.8, columnspacing=1.0)
    fig.suptitle(title or "$m_u$ and the oracle's bounds", fontsize=FONT_PT + 1)
    return fig


def compute_ms_per_tick(row: Mapping) -> float:
    """Return a formulation's compute time per control tick (ms): generator median + QP median."""
    return float(row["generator_time_median_ms"]) + float(row["qp_time_median_ms"])


TICK_BUDGET_MS = 1.0  # the 1 kHz control tick: compute per tick above it cannot run in real time


def plot_tradeoff(rows: list[Mapping], definition: str = "khatib", title: str = "", budget_ms: float = TICK_BUDGET_MS):
    """Return a figure: mean m_u (kg) against compute time per tick (ms, log axis), a numbered point per formulation
    (numbers placed so that none overlaps another; the legend below names them) and the real-time budget of a tick
    (`budget_ms`, dashed vertical)."""
    fig, ax = plt.subplots(figsize=(SINGLE_COLUMN_IN, 2.4 + 0.14 * ((len(rows) + 2) // 2)), layout="constrained")
    order = by_family([str(r["formulation"]) for r in rows])  # numbered by family: the legend groups them
    rows = sorted(rows, key=lambda r: order.index(str(r["formulation"])))
    x = np.array([compute_ms_per_tick(r) for r in rows])
    y = np.array([float(r["m_u_mean"]) for r in rows])
    names = [str(r["formulation"]) for r in rows]
    colors, styles = formulation_colors(names), formulation_styles(names)
    for k, (name, xi, yi) in enumerate(zip(names, x, y), start=1):
        ax.plot(xi, yi, ls="none", marker=styles[name]["marker"], ms=5, color=colors[name], mfc=colors[name],
                zorder=2, label=f"{k}  {name}")
    ax.axvline(budget_ms, color="0.3", ls="--", lw=0.8, zorder=1, label=f"real-time budget: {budget_ms:g} ms/tick")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncol=2, frameon=False, fontsize=SMALL_PT,
              borderaxespad=0.0, handlelength=1.4, handletextpad=0.3, columnspacing=0.7)
    ax.set_xscale("log")
    lo, hi = min(x.min(), budget_ms), max(x.max(), budget_ms)
    ax.set_xlim(lo / 3.0, hi * 3.0)
    pad = 0.2 * max(y.max() - y.min(), 0.05 * y.max())
    ax.set_ylim(y.min() - pad, y.max() + pad)
    ax.set_xlabel("compute per tick: generator + QP, medians [ms]", fontsize=FONT_PT)
    ax.set_ylabel(f"mean $m_u$ ({definition}) [kg]", fontsize=FONT_PT)
    style_axes(ax, locators=False)  # log x axis
    ax.set_title(title or "mean $m_u$ against compute per tick", fontsize=FONT_PT + 1)
    place_point_labels(ax, list(zip(x, y)), [str(k) for k in range(1, len(rows) + 1)], fontsize=SMALL_PT,
                       marker_pt=2.5)
    return fig
