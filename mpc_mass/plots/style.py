"""The figures' style, shared by `mpc_mass.plots.episode` (compare) and `mpc_mass.paper.figures` (the paper).

Paper sizes: a two-column paper, one column 3.5 in, both 7 in; 8 pt labels, 7.5 pt ticks and legends. Colours:
by family (`formulation_family`: fixed, null-space gradient, oracle tracking, full-OCP MPC, RTI MPC, reduced MPC),
the hue of the family and a shade, line style and marker per member by its place in `FORMULATION_ORDER`, so a
formulation keeps its look in every figure, the animation and the viewer. Figures with many formulations facet them
into panels of at most `PANEL_FORMULATIONS` (`family_panels`: a family's members together).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from mpc_mass.episode.logs import readable_mode

FONT_PT = 8.0  # labels and titles; ticks and legends one half-point smaller, never below 7 pt
SMALL_PT = 7.5
SINGLE_COLUMN_IN = 3.5
DOUBLE_COLUMN_IN = 7.0
DPI = 300
PAPER_RC: Mapping[str, object] = MappingProxyType({
    "font.size": FONT_PT, "axes.labelsize": FONT_PT, "axes.titlesize": FONT_PT, "xtick.labelsize": SMALL_PT,
    "ytick.labelsize": SMALL_PT, "legend.fontsize": SMALL_PT, "axes.linewidth": 0.6, "grid.linewidth": 0.4,
    "lines.linewidth": 1.0, "pdf.fonttype": 42, "ps.fonttype": 42,
})
GRID_ALPHA = 0.35
GRID_LW = 0.4
BAND_COLOR = "0.86"  # the [oracle, worst] range
SEED_COLOR = "#f3c98b"  # the seed paper's m_u range
ORACLE_LINE: Mapping[str, object] = MappingProxyType(  # the oracle's lower bound
    {"color": "k", "ls": "--", "lw": 0.8, "marker": ".", "ms": 2.5})
FORMULATION_ORDER = ("fixed", "nullspace_gradient", "nullspace_gradient_motion", "nullspace_gradient_tuned",
                     "oracle_tracking", "mpc", "mpc_fatrop", "mpc_rti", "mpc_rti_fast", "mpc_fast", "mpc_path",
                     "mpc_progress")  # the shipped formulations, by family: a member's place sets its style
# the families of formulations, in drawing order: key → (label, hue); colour by family, line style by member
FAMILIES: Mapping[str, tuple[str, str]] = MappingProxyType({
    "fixed": ("fixed posture", "#7f7f7f"),
    "nullspace_gradient": ("null-space gradient", "#ff7f0e"),
    "oracle_tracking": ("oracle tracking", "#2ca02c"),
    "mpc": ("MPC, full OCP (IPOPT, fatrop)", "#1f77b4"),
    "mpc_rti": ("MPC, real-time iteration", "#9467bd"),
    "mpc_reduced": ("MPC, null-space reduced", "#d62728"),
    "other": ("other", "#8c564b"),
})
# a formulation's family by its name's prefix (first match); the generator decides for other names
NAME_PREFIXES = (("mpc_rti", "mpc_rti"), ("mpc_fatrop", "mpc"), ("mpc_fast", "mpc_reduced"),
                 ("mpc_path", "mpc_reduced"), ("mpc_progress", "mpc_reduced"), ("mpc_reduced", "mpc_reduced"),
                 ("nullspace_gradient", "nullspace_gradient"), ("oracle_tracking", "oracle_tracking"),
                 ("fixed", "fixed"))
GENERATOR_FAMILIES: Mapping[str, str] = MappingProxyType({
    "fixed": "fixed", "nullspace_gradient": "nullspace_gradient", "oracle_tracking": "oracle_tracking",
    "mpc": "mpc", "mpc_reduced": "mpc_reduced", "mpc_progress": "mpc_reduced"})
SHADES = (0.0, -0.35, 0.4, -0.6, 0.65)  # per member of a family: the hue mixed with black (< 0) or white (> 0)
PANEL_FORMULATIONS = 4  # formulations per panel where figures facet (at most 6 curves with the bounds' lines)


def formulation_family(name: str, generator: str | None = None) -> str:
    """Return the family key (in FAMILIES) of a formulation: by its name, else by its generator, else "other"."""
    for prefix, family in NAME_PREFIXES:
        if name == prefix or name.startswith(prefix + "_"):
            return family
    if name == "mpc":
        return "mpc"
    if generator in GENERATOR_FAMILIES:
        return GENERATOR_FAMILIES[generator]
    return "mpc" if name.startswith("mpc") else "other"


def family_label(family: str) -> str:
    """Return a family's readable name (for titles and legends)."""
    return FAMILIES[family][0]


def _members(names: Sequence[str], generators: Mapping[str, str] | None = None) -> dict[str, tuple[str, int]]:
    """Return per name (family, rank among its family's members in FORMULATION_ORDER, others after in order)."""
    generators = generators or {}
    order = _order(names)
    out = {}
    for n in names:
        family = formulation_family(n, generators.get(n))
        peers = [m for m in order if formulation_family(m, generators.get(m)) == family]
        out[n] = (family, peers.index(n))
    return out


def _shade(color: str, amount: float) -> str:
    """Return `color` mixed with white (amount > 0) or black (amount < 0) by |amount|, as #rrggbb."""
    from matplotlib.colors import to_hex, to_rgb

    rgb = np.array(to_rgb(color))
    target = np.ones(3) if amount > 0 else np.zeros(3)
    return to_hex((1 - abs(amount)) * rgb + abs(amount) * target)


def formulation_colors(names: Sequence[str], generators: Mapping[str, str] | None = None) -> dict[str, str]:
    """Return one colour per formulation: its family's hue, a shade per member (stable: from FORMULATION_ORDER)."""
    return {n: _shade(FAMILIES[family][1], SHADES[rank % len(SHADES)])
            for n, (family, rank) in _members(names, generators).items()}


# one line style and marker per member of a family (its place in the order), so coinciding curves stay visible
# no pure dotted line: dotted verticals mark events (`mpc_mass.plots.episode.SWITCH_LINE`)
LINESTYLES = ("-", "--", "-.", (0, (6, 1.5, 1, 1.5, 1, 1.5)), (0, (9, 2)), (0, (3, 1, 1, 1)))
MARKERS = ("o", "s", "^", "D", "v", "x", "P", "*", "<", ">", "h", "X")  # one per shipped formulation
MARK_EVERY = 0.12  # a marker every 12 % of the axes' data span, shifted per formulation


def _order(names: Sequence[str]) -> list[str]:
    return list(FORMULATION_ORDER) + [n for n in names if n not in FORMULATION_ORDER]


def formulation_styles(names: Sequence[str], generators: Mapping[str, str] | None = None) -> dict[str, dict]:
    """Return per formulation the matplotlib line keywords: ls by its rank in its family, marker (and where the
    markers start) by its place in FORMULATION_ORDER, so coinciding curves and points stay distinct."""
    order = _order(names)
    out = {}
    for n, (_, rank) in _members(names, generators).items():
        k = order.index(n)
        out[n] = {"ls": LINESTYLES[rank % len(LINESTYLES)], "marker": MARKERS[k % len(MARKERS)], "ms": 3.0,
                  "markevery": (round(0.02 * (k % 6), 2), MARK_EVERY), "mfc": "none"}
    return out


def by_family(names: Sequence[str], generators: Mapping[str, str] | None = None) -> list[str]:
    """Return the formulations sorted by family (FAMILIES' order), then by their place in FORMULATION_ORDER."""
    members = _members(names, generators)
    families = list(FAMILIES)
    return sorted(names, key=lambda n: (families.index(members[n][0]), members[n][1]))


def family_panels(names: Sequence[str], per_panel: int = PANEL_FORMULATIONS,
                  generators: Mapping[str, str] | None = None) -> list[list[str]]:
    """Return the formulations grouped into panels of at most `per_panel`, in family order: a family is kept in one
    panel when it fits (families packed together while they fit), a larger family is split."""
    members = _members(names, generators)
    panels: list[list[str]] = []
    for family in FAMILIES:
        group = [n for n in names if members[n][0] == family]
        while group:
            chunk, group = group[:per_panel], group[per_panel:]
            if panels and len(panels[-1]) + len(chunk) <= per_panel:
                panels[-1].extend(chunk)
            else:
                panels.append(chunk)
    return panels


def style_axes(ax, locators: bool = True) -> None:
    """Style an axes: paper tick size, light grid; with `locators` (linear axes) at most 6 ticks per axis."""
    ax.tick_params(labelsize=SMALL_PT)
    ax.grid(alpha=GRID_ALPHA, lw=GRID_LW)
    if locators:
        ax.yaxis.set_major_locator(MaxNLocator(nbins=5))
        ax.xaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))


def save_figure(fig, path: Path, dpi: int = DPI) -> None:
    """Save `fig` to `path` (format from the suffix) atomically, then close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        os.chmod(tmp, readable_mode())
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
        plt.close(fig)
