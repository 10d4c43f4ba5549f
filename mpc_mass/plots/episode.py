"""Figures (matplotlib): episode quantities against time, formulations overlaid; the oracle band; the trade-off.

The paper figures (`plot_mass_with_bounds`, `plot_tradeoff`) are one 3.5 in column wide with 8 pt text; the
style (sizes, colours, `save_figure`) is `mpc_mass.plots.style`'s.
"""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib.pyplot as plt  # headless, matplotlib picks Agg itself; in Jupyter the inline backend stays
import numpy as np

from mpc_mass.episode.logs import EpisodeLog
from mpc_mass.plots.style import (
    BAND_COLOR,
    DOUBLE_COLUMN_IN,
    FONT_PT,
    GRID_ALPHA,
    ORACLE_LINE,
    SINGLE_COLUMN_IN,
    formulation_colors,
    formulation_styles,
    style_axes,
)

THETA_LABEL = "$\\theta$ [deg]\nu to world y"  # the angle of u to the world y axis, as in the seed's Fig. 2
PANELS = (("m_u", "reflected mass $m_u$ [kg]"), ("d", "distance $d$ [m]"), ("theta_deg", THETA_LABEL))
SWITCH_LINE = {"ls": ":", "lw": 0.7, "alpha": 0.8}  # where the closest body region changes


def region_switch_times(log: EpisodeLog) -> np.ndarray:
    """Return the times (s) at which the logged closest body region changes (θ and u may jump there)."""
    if "region" not in log.columns:
        return np.empty(0)
    region = np.asarray(log["region"], dtype=object)
    changed = np.flatnonzero(region[1:] != region[:-1]) + 1
    return np.asarray(log["t"])[changed]


def mark_region_switches(ax, log: EpisodeLog, color) -> None:
    """Draw a dotted vertical line at each closest-region change of `log` on `ax`."""
    for t in region_switch_times(log):
        ax.axvline(t, color=color, **SWITCH_LINE, zorder=1)


def plot_time_series(logs: Mapping[str, EpisodeLog], title: str = "", definition: str = "khatib"):
    """Return a figure: m_u, d and θ against time (s), one panel each, every formulation overlaid.

    Each formulation has its own line style and markers, so curves that coincide stay visible; dotted verticals
    on the θ panel mark where the closest body region changes (the closest point then jumps to another capsule).
    """
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(DOUBLE_COLUMN_IN, 6.0), sharex=True, layout="constrained")
    colors, styles = formulation_colors(list(logs)), formulation_styles(list(logs))
    for name, log in logs.items():
        for ax, (key, _) in zip(axes, PANELS):
            ax.plot(log["t"], log[key], label=name, lw=1.2, color=colors[name], **styles[name])
        mark_region_switches(axes[-1], log, colors[name])
    for ax, (key, label) in zip(axes, PANELS):
        ax.set_ylabel(label if key != "m_u" else f"$m_u$ ({definition}) [kg]")
        ax.grid(alpha=GRID_ALPHA)
    axes[-1].set_xlabel("time [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    if any(len(region_switch_times(log)) for log in logs.values()):
        handles.append(plt.Line2D([], [], color="0.3", **SWITCH_LINE))
        labels.append("closest body region changes")
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4), fontsize=8, frameon=False)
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
    """Return a figure: m_u (kg) against time (s) per formulation, the oracle's lower bound, [oracle, worst] band."""
    fig, ax = plt.subplots(figsize=(SINGLE_COLUMN_IN, 3.0), constrained_layout=True)
    t, low, high = bounds_envelope(bounds)
    colors, styles = formulation_colors(list(logs)), formulation_styles(list(logs))
    ax.fill_between(t, low, high, color=BAND_COLOR, lw=0, label="range [oracle, worst]", zorder=0)
    ax.plot(t, low, **ORACLE_LINE, label="oracle (lowest)", zorder=1)
    for name, log in logs.items():
        ax.plot(log["t"], log[f"m_u_{definition}"], lw=1.1, label=name, color=colors[name], zorder=2, **styles[name])
    ax.set_xlabel("time [s]", fontsize=FONT_PT)
    ax.set_ylabel(f"$m_u$ ({definition}) [kg]", fontsize=FONT_PT)
    ax.set_xlim(t[0], t[-1])
    style_axes(ax)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, fontsize=FONT_PT, frameon=False,
              handlelength=1.8, columnspacing=1.0, borderaxespad=0.0)
    ax.set_title(title or "$m_u$ and the oracle's bounds", fontsize=FONT_PT + 1)
    return fig


def compute_ms_per_tick(row: Mapping) -> float:
    """Return a formulation's compute time per control tick (ms): generator median + QP median."""
    return float(row["generator_time_median_ms"]) + float(row["qp_time_median_ms"])


TICK_BUDGET_MS = 1.0  # the 1 kHz control tick: compute per tick above it cannot run in real time


def plot_tradeoff(rows: list[Mapping], definition: str = "khatib", title: str = "", budget_ms: float = TICK_BUDGET_MS):
    """Return a figure: mean m_u (kg) against compute time per tick (ms, log axis), a labelled point per formulation,
    and the real-time budget of a tick (`budget_ms`, dashed vertical)."""
    fig, ax = plt.subplots(figsize=(SINGLE_COLUMN_IN, 2.4), constrained_layout=True)
    x = np.array([compute_ms_per_tick(r) for r in rows])
    y = np.array([float(r["m_u_mean"]) for r in rows])
    names = [str(r["formulation"]) for r in rows]
    colors, styles = formulation_colors(names), formulation_styles(names)
    for row, xi, yi in zip(rows, x, y):
        ax.plot(xi, yi, ls="none", marker=styles[row["formulation"]]["marker"], ms=5, color=colors[row["formulation"]],
                zorder=2)
        ax.annotate(row["formulation"], (xi, yi), xytext=(5, 3), textcoords="offset points", fontsize=FONT_PT)
    ax.axvline(budget_ms, color="0.3", ls="--", lw=0.8, zorder=1, label=f"real-time budget: {budget_ms:g} ms per tick")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.32), frameon=False, fontsize=FONT_PT, borderaxespad=0.0)
    ax.set_xscale("log")
    lo, hi = min(x.min(), budget_ms), max(x.max(), budget_ms)
    ax.set_xlim(lo / 2.0, hi * 6.0)  # room on the right for the labels
    pad = 0.15 * max(y.max() - y.min(), 0.05 * y.max())
    ax.set_ylim(y.min() - pad, y.max() + pad)
    ax.set_xlabel("compute per tick: generator + QP, medians [ms]", fontsize=FONT_PT)
    ax.set_ylabel(f"mean $m_u$ ({definition}) [kg]", fontsize=FONT_PT)
    style_axes(ax, locators=False)  # log x axis
    ax.set_title(title or "mean $m_u$ against compute per tick", fontsize=FONT_PT + 1)
    return fig
