"""`mpc-mass paper`: the seed's Fig. 2, the comparison figures and `results.md`, regenerated from the toolkit alone.

One `mpc_mass.compare.run_compare` call (into `<out>/compare/`) runs every
formulation of the plan on `lwr4plus` / `paper-circle` with the oracle bounds;
every figure and table is built from its outputs (rows, logs, `oracle/*.csv`):

| file (PNG and PDF, 300 dpi) | what |
|---|---|
| `fig2_seed.*` | the seed's Fig. 2: (a) `fixed`, (b) `nullspace_gradient`; m_u, d, θ against time, seed's ranges shaded |
| `formulation_<name>.*` | the same panels for every formulation, with the oracle's lower bound and the [oracle, worst] range |
| `formulations_mass.*` | m_u of every formulation side by side, each with its oracle bounds |
| `tradeoff.*` | mean m_u against compute time per tick (`mpc_mass.plots.plot_tradeoff`) |
| `allowed_speed.*` | ISO/TS 15066 maximum relative speed per body region at each formulation's max and mean m_u |
| `definitions.*` | Khatib and seed definitions of m_u along the `fixed` episode |
| `timeseries.csv` | the plotted time series, decimated to 50 Hz |

and `results.md` (beside the folder when it is called `figures`, i.e.
`paper/figures` → `paper/results.md`, else inside it): the tables behind every
figure and a fenced ```json block, a flat dict of named numbers (units in
the names: `fixed_m_u_max_kg`, `speed_at_max_chest_fixed_m_s`, …).

Numbers quoted in the hand-written `paper/paper.md` are tagged
`**2.61 kg**<!--fixed_m_u_max_kg-->`: a bold number (optionally followed by
a unit), then an HTML comment naming its json key. `check_tagged_numbers`
checks each against results.md, rounded to the quoted decimals.

Plans: the full run uses the scenario's duration (20 s, one circle of the
human) and every formulation of `FULL_FORMULATIONS`; `fast` runs the
`FAST_FORMULATIONS` (no IPOPT or fatrop MPC: each costs 3–7 s of wall time
per simulated second here) for `FAST_DURATION_S` with sparse oracle samples.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Callable, Mapping, Sequence

import numpy as np

from mpc_mass import iso15066
from mpc_mass.compare import CompareRequest, package_versions, run_compare
from mpc_mass.formulations import formulations_dir
from mpc_mass.logs import EpisodeLog, write_atomic
from mpc_mass.metrics import BOUNDS_CSV_COLUMNS, reduction_pct
from mpc_mass.plots import compute_ms_per_tick, plot_tradeoff, save_figure
from mpc_mass.robots import Robot, load_robot
from mpc_mass.scenarios import get_scenario

import matplotlib.pyplot as plt
from matplotlib.ticker import MaxNLocator

SCENARIO = "paper-circle"
DEFINITION = "khatib"
FIG2_FORMULATIONS = ("fixed", "nullspace_gradient")
FULL_FORMULATIONS = ("fixed", "nullspace_gradient", "oracle_tracking", "mpc", "mpc_rti", "mpc_fatrop")
FAST_FORMULATIONS = ("fixed", "nullspace_gradient", "oracle_tracking", "mpc_rti")
FAST_DURATION_S = 1.5
FAST_ORACLE_EVERY_S = 0.75
FULL_ORACLE_EVERY_S = 0.5
TIMESERIES_HZ = 50.0
# The seed's Fig. 2 (Joseph, Padois & Morel 2019, section IV): m_u ranges (kg, its eq. 2) and the reduction quoted.
SEED_RANGES_KG = MappingProxyType({"fixed": (2.6, 4.3), "nullspace_gradient": (2.5, 2.8)})
SEED_REDUCTION_PCT = 38.0

FONT_PT = 8.0  # labels and titles; ticks and legends one half-point smaller, never below 7 pt
SMALL_PT = 7.5
DOUBLE_COLUMN_IN = 7.0
SINGLE_COLUMN_IN = 3.5
STYLE = MappingProxyType({
    "font.size": FONT_PT, "axes.labelsize": FONT_PT, "axes.titlesize": FONT_PT, "xtick.labelsize": SMALL_PT,
    "ytick.labelsize": SMALL_PT, "legend.fontsize": SMALL_PT, "axes.linewidth": 0.6, "grid.linewidth": 0.4,
    "lines.linewidth": 1.0, "pdf.fonttype": 42, "ps.fonttype": 42,
})
BAND_COLOR = "0.86"
SEED_COLOR = "#f3c98b"
PANEL_ROWS = (("m_u", "$m_u$ ({}) [kg]"), ("d", "distance $d$ [m]"), ("theta_deg", r"angle $\theta$ [deg]"))
DEFINITION_LABELS = MappingProxyType({"khatib": "Khatib", "projected": "projected, seed eq. 2"})

SUMMARY_KEYS = MappingProxyType({  # summary.csv column → json key suffix (units in the name)
    "m_u_min": "m_u_min_kg", "m_u_max": "m_u_max_kg", "m_u_mean": "m_u_mean_kg",
    "m_u_reduction_vs_fixed_max_pct": "m_u_reduction_vs_fixed_max_pct",
    "m_u_reduction_vs_fixed_mean_pct": "m_u_reduction_vs_fixed_mean_pct",
    "m_u_oracle_mean": "m_u_oracle_mean_kg", "oracle_gap_mean_pct": "oracle_gap_mean_pct",
    "range_position_mean": "range_position_mean", "oracle_failures": "oracle_failures",
    "pose_error_max_mm": "pose_error_max_mm", "orientation_error_max_deg": "orientation_error_max_deg",
    "joint_limit_violations": "joint_limit_violations", "torque_limit_violations": "torque_limit_violations",
    "energy_violations": "energy_violations", "qp_failures": "qp_failures", "qp_rescues": "qp_rescues",
    "generator_failures": "generator_failures", "generator_time_median_ms": "generator_time_median_ms",
    "generator_time_p99_ms": "generator_time_p99_ms", "qp_time_median_ms": "qp_time_median_ms",
    "realtime_factor": "realtime_factor",
})
TAG_PATTERN = re.compile(r"\*\*\s*([-+]?\d+(?:\.\d+)?)(?:[^*<]*)\*\*<!--\s*([A-Za-z0-9_]+)\s*-->")
BOLD_NUMBER_PATTERN = re.compile(r"\*\*\s*[-+]?\d+(?:\.\d+)?[^*]*\*\*(?!<!--)")
JSON_BLOCK_PATTERN = re.compile(r"```json\n(.*?)\n```", re.DOTALL)


@dataclass(frozen=True)
class PaperPlan:
    """What one paper run simulates: formulation names, duration (s, None: the scenario's), oracle spacing (s)."""

    formulations: tuple[str, ...]
    duration_s: float | None
    oracle_every_s: float

    @classmethod
    def of(cls, fast: bool) -> "PaperPlan":
        """Return the fast plan (tests) or the full one (the paper)."""
        if fast:
            return cls(FAST_FORMULATIONS, FAST_DURATION_S, FAST_ORACLE_EVERY_S)
        return cls(FULL_FORMULATIONS, None, FULL_ORACLE_EVERY_S)


def default_results_md(out: Path) -> Path:
    """Return where results.md goes: beside `out` when it is called `figures` (paper/figures → paper/), else inside."""
    out = Path(out)
    return out.parent / "results.md" if out.name == "figures" else out / "results.md"


def read_bounds_csv(path: Path) -> dict[str, np.ndarray]:
    """Return the oracle bounds of `oracle/<name>.csv`: t (s), m_u, m_u_oracle, m_u_worst (kg) as arrays."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in BOUNDS_CSV_COLUMNS}


def formulation_colors(names: Sequence[str]) -> dict[str, str]:
    """Return one matplotlib colour per formulation, by its place in FULL_FORMULATIONS (stable across plans)."""
    order = list(FULL_FORMULATIONS) + [n for n in names if n not in FULL_FORMULATIONS]
    return {n: f"C{order.index(n) % 10}" for n in names}


# --------------------------------------------------------------------------- figures


def _style_axes(ax) -> None:
    """Light grid, at most 6 ticks per axis."""
    ax.grid(alpha=0.35)
    ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
    ax.xaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))


def _draw_bounds(ax, bounds: Mapping[str, np.ndarray]) -> None:
    """Draw the [oracle, worst] range (grey band) and the oracle's lower bound (dashed) on a m_u axes."""
    ax.fill_between(bounds["t"], bounds["m_u_oracle"], bounds["m_u_worst"], color=BAND_COLOR, lw=0, zorder=0,
                    label="range [oracle, worst]")
    ax.plot(bounds["t"], bounds["m_u_oracle"], color="k", ls="--", lw=0.8, marker=".", ms=2.5, zorder=1,
            label="oracle (lowest)")


def plot_episode_panels(logs: Mapping[str, EpisodeLog], titles: Mapping[str, str], *,
                        bounds: Mapping[str, Mapping[str, np.ndarray]] | None = None,
                        seed_ranges: Mapping[str, tuple[float, float]] | None = None,
                        width_in: float = DOUBLE_COLUMN_IN, definition: str = DEFINITION):
    """Return the seed's Fig. 2 layout: one column per formulation; rows m_u (kg), d (m), θ (deg) against time (s).

    `bounds` adds each column's oracle lower bound and [oracle, worst] band; `seed_ranges` shades the seed's m_u range.
    """
    names = list(titles)
    colors = formulation_colors(names)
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
            ax.plot(log["t"], log[key], color=colors[name] if key == "m_u" else "0.2", zorder=2)
            _style_axes(ax)
            if j == 0:
                ax.set_ylabel(label.format(DEFINITION_LABELS[definition]))
        axes[0, j].set_title(titles[name])
        axes[-1, j].set_xlabel("time [s]")
        axes[-1, j].set_xlim(log["t"][0], log["t"][0] + log.duration_s)
    fig.get_layout_engine().set(wspace=0.05)
    axes[-1, 0].set_ylim(0, 180)
    axes[-1, 0].yaxis.set_major_locator(plt.FixedLocator([0, 45, 90, 135, 180]))
    handles, labels = _unique_legend(axes[0, :])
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
    colors = formulation_colors(names)
    nrows = math.ceil(len(names) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(DOUBLE_COLUMN_IN, 0.5 + 1.75 * nrows), sharex=True, sharey=True,
                             squeeze=False, layout="constrained")
    for k, ax in enumerate(axes.flat):
        if k >= len(names):
            ax.set_visible(False)
            continue
        name = names[k]
        _draw_bounds(ax, bounds[name])
        ax.plot(logs[name]["t"], logs[name]["m_u"], color=colors[name], zorder=2)
        ax.set_title(name)
        _style_axes(ax)
        if k % ncols == 0:
            ax.set_ylabel(f"$m_u$ ({DEFINITION_LABELS[definition]}) [kg]")
        if k + ncols >= len(names):
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        ax.set_xlim(logs[name]["t"][0], logs[name]["t"][0] + logs[name].duration_s)
    handles, labels = _unique_legend(axes.flat[: len(names)])
    fig.legend(handles, labels, loc="outside upper center", ncol=2, frameon=False)
    return fig


def plot_tradeoff_colored(rows: Sequence[Mapping], definition: str = DEFINITION):
    """Return `mpc_mass.plots.plot_tradeoff` with each formulation in its paper colour (`formulation_colors`)."""
    fig = plot_tradeoff(list(rows), definition=DEFINITION_LABELS[definition])
    colors = formulation_colors([r["formulation"] for r in rows])
    for line, row in zip(fig.axes[0].lines, rows):  # one marker line per row, in row order
        line.set_color(colors[row["formulation"]])
    _separate_labels(fig.axes[0])
    return fig


LABEL_OFFSETS_PT = ((5, 3), (5, -10), (-5, 3), (-5, -10), (5, 10), (-5, 10))  # tried in turn, (dx, dy)
LABEL_GAP_PT = 4.0  # least space between two labels


def _separate_labels(ax) -> None:
    """Move each point label of `ax` to the first offset around its point where it overlaps no earlier label."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    placed = []
    for text in ax.texts:
        for dx, dy in LABEL_OFFSETS_PT:
            text.xyann = (dx, dy)
            text.set_ha("left" if dx > 0 else "right")
            box = text.get_window_extent(renderer).padded(fig.dpi * LABEL_GAP_PT / 72.0)
            if not any(box.overlaps(other) for other in placed):
                break
        placed.append(text.get_window_extent(renderer))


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


DEFINITION_SENTENCE = (
    "The seed's eq. (2), uᵀ(J M⁻¹ Jᵀ)⁻¹u, is never below Khatib's 1/(uᵀ J M⁻¹ Jᵀ u) "
    "(Cauchy–Schwarz: (uᵀu)² ≤ (uᵀΛu)(uᵀΛ⁻¹u) with Λ = (J M⁻¹ Jᵀ)⁻¹) and equals it only when u is an eigenvector "
    "of J M⁻¹ Jᵀ: the seed's value is the mass of a motion constrained along u, Khatib's the mass a point impact "
    "along u feels while the end-effector is free to move sideways."
)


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
        _style_axes(a)
    ax_r.set_yticks(np.round(np.linspace(1.0, float(ratio.max()), 3), 2))
    fig.legend(*ax.get_legend_handles_labels(), loc="outside upper center", ncol=1, frameon=False)
    return fig


# --------------------------------------------------------------------------- numbers


def speed_tables(rows: Sequence[Mapping]) -> dict[str, dict[str, dict[str, float]]]:
    """Return `[stat][formulation][region]` → ISO/TS 15066 max relative speed (m/s, transient) at the max / mean m_u."""
    return {stat: {r["formulation"]: {region: float(iso15066.max_relative_speed(region, float(r[f"m_u_{stat}"])))
                                      for region in iso15066.body_regions()} for r in rows}
            for stat in ("max", "mean")}


def definition_stats(log: EpisodeLog) -> dict[str, float]:
    """Return min / max / mean of both definitions (kg) along a log, their ratio projected/Khatib, and % of ticks equal to 1 %."""
    kh, sd = log["m_u_khatib"], log["m_u_projected"]
    ratio = sd / kh
    out = {}
    for name, x in (("khatib", kh), ("projected", sd)):
        out.update({f"{name}_min_kg": float(x.min()), f"{name}_max_kg": float(x.max()), f"{name}_mean_kg": float(x.mean())})
    out.update({"ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()), "ratio_mean": float(ratio.mean()),
                "equal_within_1pct_share_pct": float(100.0 * np.mean(ratio < 1.01))})
    return out


def instant_reduction_max_pct(base: EpisodeLog, log: EpisodeLog) -> float:
    """Return max over common ticks of 100·(m_u_base − m_u)/m_u_base (%): the largest reduction at one instant."""
    n = min(base.n, log.n)
    return float(np.max(reduction_pct(base["m_u"][:n], log["m_u"][:n])))


def joint_limit_excess_deg(log: EpisodeLog, robot: Robot) -> float:
    """Return the largest excursion of any joint beyond [q_min, q_max] over a log (deg; 0 when within)."""
    q = log["q"]
    excess = np.maximum(q - robot.q_max, 0.0) + np.maximum(robot.q_min - q, 0.0)
    return float(np.degrees(np.max(np.where(np.isfinite(excess), excess, 0.0))))


def paper_values(rows: Sequence[Mapping], logs: Mapping[str, EpisodeLog], bounds: Mapping[str, Mapping[str, np.ndarray]],
                 robot: Robot, *, duration_s: float, seed: int, oracle_every_s: float) -> dict[str, float]:
    """Return the flat dict of every number of results.md (units in the keys), as written in its json block."""
    scenario = get_scenario(SCENARIO)
    human = scenario.human.params
    values: dict[str, float] = {
        "scenario_duration_s": duration_s, "scenario_seed": seed, "oracle_every_s": oracle_every_s,
        "human_circle_radius_m": human["radius"], "human_speed_m_s": human["speed"],
        "human_circle_period_s": 2 * math.pi * human["radius"] / human["speed"],
        "seed_reduction_up_to_pct": SEED_REDUCTION_PCT,
    }
    for name, (lo, hi) in SEED_RANGES_KG.items():
        values[f"seed_{name}_m_u_min_kg"], values[f"seed_{name}_m_u_max_kg"] = lo, hi
    values["seed_reduction_of_max_pct"] = reduction_pct(SEED_RANGES_KG["fixed"][1], SEED_RANGES_KG["nullspace_gradient"][1])
    base = logs.get("fixed")
    for r in rows:
        name = r["formulation"]
        for column, suffix in SUMMARY_KEYS.items():
            if column in r and r[column] != "":
                values[f"{name}_{suffix}"] = float(r[column])
        values[f"{name}_compute_per_tick_ms"] = compute_ms_per_tick(r)
        values[f"{name}_joint_limit_excess_max_deg"] = joint_limit_excess_deg(logs[name], robot)
        if base is not None:
            values[f"{name}_m_u_reduction_vs_fixed_instant_max_pct"] = instant_reduction_max_pct(base, logs[name])
        for key, x in definition_stats(logs[name]).items():
            values[f"definition_{name}_{key}"] = x
    if "fixed" in bounds:
        b = bounds["fixed"]
        values.update({"oracle_lower_min_kg": float(np.nanmin(b["m_u_oracle"])), "oracle_lower_max_kg": float(np.nanmax(b["m_u_oracle"])),
                       "oracle_worst_min_kg": float(np.nanmin(b["m_u_worst"])), "oracle_worst_max_kg": float(np.nanmax(b["m_u_worst"]))})
    speeds = speed_tables(rows)
    for region in iso15066.body_regions():
        values[f"region_{region}_effective_mass_kg"] = iso15066.body_region(region).effective_mass_kg
        values[f"region_{region}_energy_J"] = iso15066.max_transferred_energy(region)
        for stat in ("max", "mean"):
            for name, v in speeds[stat].items():
                values[f"speed_at_{stat}_{region}_{name}_m_s"] = v[region]
                if "fixed" in speeds[stat]:
                    values[f"speed_gain_at_{stat}_{region}_{name}_pct"] = 100.0 * (v[region] / speeds[stat]["fixed"][region] - 1.0)
    return values


def markdown_table(header: Sequence[str], body: Sequence[Sequence[object]], align: str | None = None) -> str:
    """Return a GitHub markdown table; `align` is one letter per column (l, r), default: first left, others right."""
    align = align or "l" + "r" * (len(header) - 1)
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in body]
    return "\n".join(lines)


SUMMARY_TABLE = (  # (json key suffix, header, format)
    ("m_u_min_kg", "m_u min [kg]", ".2f"), ("m_u_max_kg", "max [kg]", ".2f"), ("m_u_mean_kg", "mean [kg]", ".2f"),
    ("m_u_reduction_vs_fixed_max_pct", "max vs fixed [%]", ".1f"), ("m_u_reduction_vs_fixed_mean_pct", "mean vs fixed [%]", ".1f"),
    ("m_u_reduction_vs_fixed_instant_max_pct", "instant. max vs fixed [%]", ".1f"),
    ("m_u_oracle_mean_kg", "oracle mean [kg]", ".2f"), ("oracle_gap_mean_pct", "gap to oracle [%]", ".1f"),
    ("range_position_mean", "range pos [0–1]", ".2f"),
)
QUALITY_TABLE = (
    ("pose_error_max_mm", "pose err max [mm]", ".3f"), ("orientation_error_max_deg", "orient. err max [deg]", ".3f"),
    ("joint_limit_violations", "q-limit viol. [ticks]", ".0f"), ("joint_limit_excess_max_deg", "q beyond limit, max [deg]", ".4f"),
    ("torque_limit_violations", "τ-limit viol. [ticks]", ".0f"),
    ("energy_violations", "energy viol. [ticks]", ".0f"), ("qp_failures", "QP fail [ticks]", ".0f"),
    ("generator_failures", "gen. fail", ".0f"), ("oracle_failures", "oracle fail [samples]", ".0f"),
)
TIMING_TABLE = (
    ("generator_time_median_ms", "generator median [ms]", ".3f"), ("generator_time_p99_ms", "generator p99 [ms]", ".3f"),
    ("qp_time_median_ms", "QP median [ms]", ".3f"), ("compute_per_tick_ms", "per tick [ms]", ".3f"),
    ("realtime_factor", "real-time factor", ".2f"),
)
DEFINITION_TABLE = (
    ("khatib_min_kg", "Khatib min [kg]", ".2f"), ("khatib_max_kg", "max [kg]", ".2f"), ("khatib_mean_kg", "mean [kg]", ".2f"),
    ("projected_min_kg", "projected min [kg]", ".2f"), ("projected_max_kg", "max [kg]", ".2f"), ("projected_mean_kg", "mean [kg]", ".2f"),
    ("ratio_min", "projected/Khatib min", ".3f"), ("ratio_max", "max", ".3f"), ("ratio_mean", "mean", ".3f"),
    ("equal_within_1pct_share_pct", "ticks within 1 % [%]", ".1f"),
)


def _fmt(value: float | None, spec: str) -> str:
    """Return a number formatted by `spec`, '–' when missing or NaN."""
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def _per_formulation_table(values: Mapping[str, float], names: Sequence[str], columns, prefix: str = "") -> str:
    """Return a markdown table, one row per formulation, of json values `{prefix}{name}_{suffix}`."""
    body = [[f"`{n}`"] + [_fmt(values.get(f"{prefix}{n}_{key}"), spec) for key, _, spec in columns] for n in names]
    return markdown_table(["formulation"] + [h for _, h, _ in columns], body)


def _speed_table(values: Mapping[str, float], names: Sequence[str], stat: str) -> str:
    """Return the allowed-speed markdown table at the max or mean m_u: regions × formulations (m/s), gain of the best."""
    minimisers = [n for n in names if n != "fixed"]
    header = ["body region", "m_H [kg]", "E [J]"] + [f"`{n}`" for n in names] + (["best gain vs fixed [%]"] if minimisers and "fixed" in names else [])
    body = []
    for region in iso15066.body_regions():
        row = [region.replace("_", " "), _fmt(values[f"region_{region}_effective_mass_kg"], ".1f"),
               _fmt(values[f"region_{region}_energy_J"], ".2f")]
        row += [_fmt(values[f"speed_at_{stat}_{region}_{n}_m_s"], ".3f") for n in names]
        if minimisers and "fixed" in names:
            row.append(_fmt(max(values[f"speed_gain_at_{stat}_{region}_{n}_pct"] for n in minimisers), ".1f"))
        body.append(row)
    return markdown_table(header, body)


def results_markdown(values: Mapping[str, float], names: Sequence[str], *, robot: str, fast: bool,
                     versions: Mapping[str, str], compare_dir: str) -> str:
    """Return results.md: the set-up, the tables behind every figure, and the json block of `values`."""
    scenario = get_scenario(SCENARIO)
    plan = "fast (test) run: shortened episodes, sparse oracle samples" if fast else "full run"
    v = values
    seed_rows = [
        ["`fixed` m_u min / max [kg]", f"{v['seed_fixed_m_u_min_kg']:.1f} / {v['seed_fixed_m_u_max_kg']:.1f}",
         f"{v['fixed_m_u_min_kg']:.2f} / {v['fixed_m_u_max_kg']:.2f}"],
    ]
    if "nullspace_gradient_m_u_max_kg" in v:
        seed_rows += [
            ["`nullspace_gradient` m_u min / max [kg]",
             f"{v['seed_nullspace_gradient_m_u_min_kg']:.1f} / {v['seed_nullspace_gradient_m_u_max_kg']:.1f}",
             f"{v['nullspace_gradient_m_u_min_kg']:.2f} / {v['nullspace_gradient_m_u_max_kg']:.2f}"],
            ["reduction of the max [%]", f"{v['seed_reduction_of_max_pct']:.1f}",
             f"{v['nullspace_gradient_m_u_reduction_vs_fixed_max_pct']:.1f}"],
            ["largest reduction at one instant [%]", f"up to {v['seed_reduction_up_to_pct']:.0f}",
             f"{v['nullspace_gradient_m_u_reduction_vs_fixed_instant_max_pct']:.1f}"],
        ]
    seed_rows.append(["m_u definition", "eq. (2) (seed)", f"{DEFINITION}"])
    oracle_line = ""
    if "oracle_lower_min_kg" in v:
        oracle_line = (f"Along the `fixed` run's u, the oracle's lower bound spans {v['oracle_lower_min_kg']:.2f}–"
                       f"{v['oracle_lower_max_kg']:.2f} kg and the worst posture {v['oracle_worst_min_kg']:.2f}–"
                       f"{v['oracle_worst_max_kg']:.2f} kg (the pose's reachable range).\n\n")
    versions_text = ", ".join(f"{k} {val}" for k, val in versions.items())
    parts = [
        "# Results (generated by `mpc-mass paper`; do not edit)\n",
        f"Robot `{robot}`, scenario `{SCENARIO}` ({scenario.description}), {v['scenario_duration_s']:g} s at 1 kHz, "
        f"seed {v['scenario_seed']:g}; human: a capsule body walking a {v['human_circle_radius_m']:g} m circle at "
        f"{v['human_speed_m_s']:.3f} m/s (one turn in {v['human_circle_period_s']:g} s). m_u: `{DEFINITION}` definition "
        f"at the end-effector along u (robot → closest human point). Oracle bounds every {v['oracle_every_s']:g} s "
        f"of each formulation's own log. This is a {plan}. Raw run: `{compare_dir}/` (summary.csv, config.json, oracle/).\n",
        f"Versions: {versions_text}.\n",
        "## The seed's Fig. 2 against this reproduction (`fig2_seed`)\n",
        markdown_table(["", "seed (LWR 4+, real)", "this toolkit (lwr4plus, simulated)"], seed_rows, "lrr") + "\n",
        "## Reflected mass per formulation (`formulation_<name>`, `formulations_mass`)\n",
        oracle_line + _per_formulation_table(v, names, SUMMARY_TABLE) + "\n",
        "Reductions are against `fixed`: of the max and of the mean over the episode, and the largest at one instant "
        "(same tick, same human position). Gap to oracle: mean over the oracle samples of 100·(m_u − oracle)/oracle; "
        "range pos: 0 = the oracle posture, 1 = the worst posture of the pose.\n",
        "## Task, limits and failures\n",
        _per_formulation_table(v, names, QUALITY_TABLE) + "\n",
        "## Compute time (`tradeoff`)\n",
        _per_formulation_table(v, names, TIMING_TABLE) + "\n",
        "Per tick: generator median (per call, at its own rate) + QP median; real-time factor: simulated s per wall s "
        "of the whole closed loop (perception, QP, logging) on this machine.\n",
        "## Allowed speed per ISO/TS 15066 body region (`allowed_speed`)\n",
        "Maximum relative speed v = F / sqrt(μ K), μ = (1/m_H + 1/m_u)⁻¹, transient contact (2 × the quasi-static "
        "force), at each formulation's **max** m_u over the episode [m/s]:\n",
        _speed_table(v, names, "max") + "\n",
        "and at its **mean** m_u [m/s]:\n",
        _speed_table(v, names, "mean") + "\n",
        "## Two definitions of the reflected mass (`definitions`)\n",
        DEFINITION_SENTENCE + "\n",
        _per_formulation_table(v, names, DEFINITION_TABLE, prefix="definition_") + "\n",
        "## All numbers\n",
        "```json\n" + json.dumps(dict(sorted(values.items())), indent=1) + "\n```\n",
    ]
    return "\n".join(parts)


def parse_results_json(text: str) -> dict[str, float]:
    """Return the flat dict of the ```json block of a results.md text; ValueError if there is none."""
    match = JSON_BLOCK_PATTERN.search(text)
    if not match:
        raise ValueError("no ```json block in the results text")
    return json.loads(match.group(1))


def tagged_numbers(text: str) -> list[tuple[str, str]]:
    """Return (quoted number as written, json key) for every `**<number> [unit]**<!--key-->` of a markdown text."""
    return [(m.group(1), m.group(2)) for m in TAG_PATTERN.finditer(text)]


def check_tagged_numbers(paper_text: str, results_text: str) -> list[str]:
    """Return what is wrong with the paper's quoted numbers: unknown keys, values that differ once rounded, untagged bold numbers."""
    values = parse_results_json(results_text)
    problems = []
    for quoted, key in tagged_numbers(paper_text):
        if key not in values:
            problems.append(f"{quoted}: unknown key {key!r}")
            continue
        decimals = len(quoted.split(".")[1]) if "." in quoted else 0
        expected = format(float(values[key]), f".{decimals}f")
        if float(expected) != float(quoted):
            problems.append(f"{quoted}<!--{key}-->: results.md says {values[key]!r}, i.e. {expected}")
    problems += [f"bold number without a tag: {m.group(0)!r}" for m in BOLD_NUMBER_PATTERN.finditer(paper_text)]
    return problems


def timeseries_csv_text(logs: Mapping[str, EpisodeLog], rate_hz: float = TIMESERIES_HZ) -> str:
    """Return t (s) and, per formulation, m_u_khatib, m_u_projected (kg), d (m), theta_deg at `rate_hz` as CSV."""
    first = next(iter(logs.values()))
    dt = float(first["t"][1] - first["t"][0]) if first.n > 1 else 1.0 / rate_hz
    step = max(1, int(round(1.0 / (rate_hz * dt))))
    n = min(log.n for log in logs.values())
    idx = np.arange(0, n, step)
    keys = ("m_u_khatib", "m_u_projected", "d", "theta_deg")
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["t"] + [f"{name}_{k}" for name in logs for k in keys])
    for i in idx:
        writer.writerow([f"{first['t'][i]:.6g}"] + [f"{logs[name][k][i]:.8g}" for name in logs for k in keys])
    return buf.getvalue()


# --------------------------------------------------------------------------- the command


def _save(fig, out: Path, stem: str) -> list[Path]:
    """Save `fig` as out/stem.pdf and out/stem.png (300 dpi, atomic); return both paths."""
    paths = [out / f"{stem}.pdf", out / f"{stem}.png"]
    for path in paths:
        save_figure(fig, path)  # closes the figure; a closed figure still saves
    return paths


FIGURE_TITLES = MappingProxyType({
    "fixed": "a. fixed posture (no minimisation)",
    "nullspace_gradient": "b. null-space gradient on $m_u$ (seed)",
})


def draw_paper(out: Path, rows: Sequence[Mapping], logs: Mapping[str, EpisodeLog],
               bounds: Mapping[str, Mapping[str, np.ndarray]], *, fast: bool, oracle_every_s: float,
               results_md: Path, compare_dir: Path, echo: Callable[[str], None] = print) -> dict:
    """Draw every figure into `out`, write timeseries.csv and results.md from one comparison's outputs; return them."""
    names = list(logs)
    figures: list[Path] = []
    with plt.rc_context(STYLE):
        fig2 = {n: FIGURE_TITLES[n] for n in FIG2_FORMULATIONS if n in logs}
        figures += _save(plot_episode_panels(logs, fig2, seed_ranges=SEED_RANGES_KG), out, "fig2_seed")
        for name in names:
            fig = plot_episode_panels(logs, {name: name}, bounds=bounds, width_in=SINGLE_COLUMN_IN)
            figures += _save(fig, out, f"formulation_{name}")
        figures += _save(plot_mass_grid(logs, bounds), out, "formulations_mass")
        figures += _save(plot_tradeoff_colored(rows), out, "tradeoff")
        figures += _save(plot_allowed_speed(speed_tables(rows)), out, "allowed_speed")
        figures += _save(plot_definitions(logs["fixed"]), out, "definitions")
    write_atomic(out / "timeseries.csv", timeseries_csv_text(logs))
    values = paper_values(rows, logs, bounds, load_robot(str(rows[0]["robot"])), duration_s=float(rows[0]["duration_s"]), seed=int(rows[0]["seed"]),
                          oracle_every_s=oracle_every_s)
    config = json.loads((compare_dir / "config.json").read_text(encoding="utf-8"))
    values.update({f"{f['name']}_rate_hz": float(f["rate_hz"]) for f in config["formulations"]})
    try:
        compare_label = compare_dir.relative_to(results_md.parent).as_posix()
    except ValueError:
        compare_label = compare_dir.as_posix()
    text = results_markdown(values, names, robot=str(rows[0]["robot"]), fast=fast, versions=package_versions(),
                            compare_dir=compare_label)
    write_atomic(results_md, text)
    echo(f"wrote {len(figures)} figure files to {out}/ and {results_md}")
    return {"out": out, "results_md": results_md, "figures": figures, "timeseries": out / "timeseries.csv",
            "compare_dir": compare_dir, "values": values, "rows": list(rows)}


def write_paper(out: Path = Path("paper/figures"), fast: bool = False, results_md: Path | None = None,
                echo: Callable[[str], None] = print, keep_logs: bool = False) -> dict:
    """Run the comparison into `out/compare/`, then every paper figure (PNG + PDF) into `out` and results.md.

    Returns the paths (`out`, `results_md`, `figures`, `timeseries`, `compare_dir`), the json `values` and the
    summary `rows`. `fast`: the test plan (short episodes, no IPOPT / fatrop MPC). `keep_logs`: keep the per-tick
    logs of `out/compare/logs/` (≈15 MB per formulation for 20 s), deleted once the figures are drawn otherwise.
    """
    out = Path(out)
    results_md = Path(results_md) if results_md is not None else default_results_md(out)
    plan = PaperPlan.of(fast)
    files = tuple(str(formulations_dir() / f"{name}.toml") for name in plan.formulations)
    compare_dir = out / "compare"
    request = CompareRequest(formulations=files, scenario=SCENARIO, duration_s=plan.duration_s, definition=DEFINITION,
                             out=str(compare_dir), oracle=True, oracle_every_s=plan.oracle_every_s)
    rows, logs, _ = run_compare(request, echo=echo)
    bounds = {name: read_bounds_csv(compare_dir / "oracle" / f"{name}.csv") for name in logs}
    echo("drawing the figures")
    result = draw_paper(out, rows, logs, bounds, fast=fast, oracle_every_s=plan.oracle_every_s, results_md=results_md,
                        compare_dir=compare_dir, echo=echo)
    if not keep_logs:
        shutil.rmtree(compare_dir / "logs", ignore_errors=True)
    return result
