"""The paper's figures (matplotlib, drawn under `mpc_mass.plots.style.PAPER_RC`): the seed's Fig. 2 layout, the m_u
grid, the trade-off, the ISO/TS 15066 allowed speeds and the two definitions of m_u.

`mpc_mass.paper.build.draw_paper` saves them; the style (sizes, colours) is `mpc_mass.plots.style`'s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType

import matplotlib.pyplot as plt
import numpy as np

from mpc_mass.episode.logs import EpisodeLog
from mpc_mass.paper.results import DEFINITION
from mpc_mass.plots.episode import SWITCH_LINE, THETA_LABEL, mark_region_switches, plot_tradeoff, region_switch_times
from mpc_mass.plots.style import (
    BAND_COLOR,
    DOUBLE_COLUMN_IN,
    ORACLE_LINE,
    SEED_COLOR,
    SINGLE_COLUMN_IN,
    formulation_colors,
    formulation_styles,
    style_axes,
)
from mpc_mass.safety import iso15066

PANEL_ROWS = (("m_u", "$m_u$ ({}) [kg]"), ("d", "distance $d$ [m]"), ("theta_deg", THETA_LABEL))
DEFINITION_LABELS = MappingProxyType({"khatib": "Khatib", "projected": "projected, seed eq. 2"})
FIGURE_TITLES = MappingProxyType({  # the seed's Fig. 2 panels
    "fixed": "a. fixed posture (no minimisation)",
    "nullspace_gradient": "b. null-space gradient on $m_u$ (seed)",
})


def _draw_bounds(ax, bounds: Mapping[str, np.ndarray]) -> None:
    """Draw the [oracle, worst] range (grey band) and the oracle's lower bound (dashed) on a m_u axes."""
    ax.fill_between(bounds["t"], bounds["m_u_oracle"], bounds["m_u_worst"], color=BAND_COLOR, lw=0, zorder=0,
                    label="range [oracle, worst]")
    ax.plot(bounds["t"], bounds["m_u_oracle"], **ORACLE_LINE, zorder=1, label="oracle (lowest)")


def plot_episode_panels(logs: Mapping[str, EpisodeLog], titles: Mapping[str, str], *,
                        bounds: Mapping[str, Mapping[str, np.ndarray]] | None = None,
                        seed_ranges: Mapping[str, tuple[float, float]] | None = None,
                        width_in: float = DOUBLE_COLUMN_IN, definition: str = DEFINITION):
    """Return the seed's Fig. 2 layout: one column per formulation; rows m_u (kg), d (m), θ (deg) against time (s).

    `bounds` adds each column's oracle lower bound and [oracle, worst] band; `seed_ranges` shades the seed's m_u range.
    """
    names = list(titles)
    colors, styles = formulation_colors(names), formulation_styles(names)
    height = 3.9 if len(names) > 1 else 3.7
    fig, axes = plt.subplots(len(PANEL_ROWS), len(names), figsize=(width_in, height), sharex=True, sharey="row",
                             squeeze=False, layout="constrained")
    for j, name in enumerate(names):
        log = logs[name]
        for i, (key, label) in enumerate(PANEL_ROWS):
            ax = axes[i, j]
            if key == "m_u" and seed_ranges and name in seed_ranges:
                lo, hi = seed_ranges[name]
                ax.axhspan(lo, hi, color=SEED_COLOR, alpha=0.55, lw=0, zorder=0, label="seed's range (its Fig. 2)")
            if key == "m_u" and bounds and name in bounds:
                _draw_bounds(ax, bounds[name])
            if key == "m_u":
                ax.plot(log["t"], log[key], color=colors[name], zorder=2, **styles[name])
            else:
                ax.plot(log["t"], log[key], color="0.2", zorder=2)
            if key == "theta_deg":
                mark_region_switches(ax, log, "0.45")
            style_axes(ax)
            if j == 0:
                ax.set_ylabel(label.format(DEFINITION_LABELS[definition]))
        axes[0, j].set_title(titles[name])
        axes[-1, j].set_xlabel("time [s]")
        axes[-1, j].set_xlim(log["t"][0], log["t"][0] + log.duration_s)
    fig.get_layout_engine().set(wspace=0.05)
    axes[-1, 0].set_ylim(0, 180)
    axes[-1, 0].yaxis.set_major_locator(plt.FixedLocator([0, 45, 90, 135, 180]))
    handles, labels = _unique_legend(axes[0, :])
    if any(len(region_switch_times(logs[n])) for n in names):
        handles.append(plt.Line2D([], [], color="0.45", **SWITCH_LINE))
        labels.append("region switch ($\\theta$ jumps)")
    if labels:
        fig.legend(handles, labels, loc="outside upper center", ncol=min(len(labels), 3 if width_in > 5 else 2),
                   frameon=False, handlelength=1.8, columnspacing=1.2)
    return fig


def _unique_legend(axes) -> tuple[list, list[str]]:
    """Return the legend handles and labels of several axes, each label once, in drawing order."""
    seen: dict[str, object] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    return list(seen.values()), list(seen)


def plot_mass_grid(logs: Mapping[str, EpisodeLog], bounds: Mapping[str, Mapping[str, np.ndarray]],
                   definition: str = DEFINITION):
    """Return every formulation's m_u (kg) against time (s), one panel each (shared axes), with its oracle bounds."""
    names = list(logs)
    ncols = 3 if len(names) > 4 else 2
    colors, styles = formulation_colors(names), formulation_styles(names)
    nrows = math.ceil(len(names) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(DOUBLE_COLUMN_IN, 0.5 + 1.75 * nrows), sharex=True, sharey=True,
                             squeeze=False, layout="constrained")
    for k, ax in enumerate(axes.flat):
        if k >= len(names):
            ax.set_visible(False)
            continue
        name = names[k]
        _draw_bounds(ax, bounds[name])
        ax.plot(logs[name]["t"], logs[name]["m_u"], color=colors[name], zorder=2, **styles[name])
        ax.set_title(name)
        style_axes(ax)
        if k % ncols == 0:
            ax.set_ylabel(f"$m_u$ ({DEFINITION_LABELS[definition]}) [kg]")
        if k + ncols >= len(names):
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlim(logs[name]["t"][0], logs[name]["t"][0] + logs[name].duration_s)
    handles, labels = _unique_legend(axes.flat[: len(names)])
    fig.legend(handles, labels, loc="outside lower center", ncol=2, frameon=False)
    fig.suptitle(f"$m_u$ ({DEFINITION_LABELS[definition]}) per formulation, with its oracle's bounds")
    return fig


def plot_tradeoff_colored(rows: Sequence[Mapping], definition: str = DEFINITION):
    """Return `mpc_mass.plots.episode.plot_tradeoff` (family colours, numbered points that never overlap)."""
    return plot_tradeoff(list(rows), definition=DEFINITION_LABELS[definition],
                         title="mean $m_u$ against compute per tick")


def plot_allowed_speed(speeds: Mapping[str, Mapping[str, Mapping[str, float]]]):
    """Return ISO/TS 15066 max relative speed (m/s) per body region: a dot per formulation at its max and mean m_u.

    `speeds[stat][formulation][region]`, stat "max" (filled dot: the speed the worst m_u of the episode allows)
    or "mean" (open dot), as `speed_tables` returns.
    """
    names = list(speeds["max"])
    regions = list(iso15066.body_regions())
    colors = formulation_colors(names)
    fig, ax = plt.subplots(figsize=(SINGLE_COLUMN_IN, 0.8 + 0.26 * len(regions)), layout="constrained")
    spread = 0.7
    offsets = np.linspace(-spread / 2, spread / 2, len(names)) if len(names) > 1 else np.zeros(1)
    y = np.arange(len(regions))[::-1]  # head at the top
    for name, dy in zip(names, offsets):
        v_max = np.array([speeds["max"][name][r] for r in regions])
        v_mean = np.array([speeds["mean"][name][r] for r in regions])
        ax.hlines(y + dy, v_max, v_mean, color=colors[name], lw=0.8)
        ax.plot(v_max, y + dy, "o", ms=3.2, color=colors[name], label=name)
        ax.plot(v_mean, y + dy, "o", ms=3.2, mfc="white", mec=colors[name], mew=0.8)
    for yi in y[1::2]:
        ax.axhspan(yi - 0.5, yi + 0.5, color="0.95", lw=0, zorder=0)
    ax.set_yticks(y, [_region_label(r) for r in regions])
    ax.set_ylim(-0.6, len(regions) - 0.4)
    ax.set_xlabel("allowed relative speed, transient contact [m/s]")
    ax.set_title("ISO/TS 15066 allowed speed per body region")
    ax.grid(axis="x", alpha=0.35)
    ax.tick_params(axis="y", length=0)
    mean_marker = plt.Line2D([], [], ls="none", marker="o", ms=3.2, mfc="white", mec="0.3", label="at mean $m_u$")
    max_marker = plt.Line2D([], [], ls="none", marker="o", ms=3.2, color="0.3", label="at max $m_u$")
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles + [max_marker, mean_marker], labels + ["at max $m_u$", "at mean $m_u$"],
               loc="outside upper center", ncol=2, frameon=False, handletextpad=0.3, columnspacing=1.0)
    return fig


def _region_label(region: str) -> str:
    """Return a body region's name for an axis: 'upper_arms_elbows' → 'upper arms, elbows'."""
    groups: list[str] = []
    for word in region.split("_"):
        if groups and groups[-1] in ("upper", "lower"):
            groups[-1] += " " + word
        else:
            groups.append(word)
    return ", ".join(groups)



def plot_definitions(log: EpisodeLog, title: str = "fixed"):
    """Return m_u along one episode (kg) under both definitions against time (s), and their ratio (seed / Khatib)."""
    fig, (ax, ax_r) = plt.subplots(2, 1, figsize=(SINGLE_COLUMN_IN, 2.9), sharex=True, layout="constrained",
                                   gridspec_kw={"height_ratios": [2, 1]})
    t = log["t"]
    ax.plot(t, log["m_u_projected"], color="C3", label="seed, eq. (2): $u^T (J M^{-1} J^T)^{-1} u$")
    ax.plot(t, log["m_u_khatib"], color="C0", label="Khatib: $1 / (u^T J M^{-1} J^T u)$")
    ax.set_ylabel("$m_u$ [kg]")
    ax.set_title(f"{title}: the same episode, two definitions")
    ratio = log["m_u_projected"] / log["m_u_khatib"]
    ax_r.plot(t, ratio, color="0.2")
    pad = 0.08 * max(float(ratio.max()) - 1.0, 1e-3)
    ax_r.set_ylim(1.0 - pad, float(ratio.max()) + pad)
    ax_r.axhline(1.0, color="0.5", lw=0.6, ls=":")
    ax_r.set_ylabel("seed / Khatib [–]")
    ax_r.set_xlabel("time [s]")
    ax_r.set_xlim(t[0], t[0] + log.duration_s)
    for a in (ax, ax_r):
        style_axes(a)
    ax_r.set_yticks(np.round(np.linspace(1.0, float(ratio.max()), 3), 2))
    fig.legend(*ax.get_legend_handles_labels(), loc="outside upper center", ncol=1, frameon=False)
    return fig

