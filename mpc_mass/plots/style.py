"""The figures' style, shared by `mpc_mass.plots.episode` (compare) and `mpc_mass.paper.figures` (the paper).

Paper sizes: a two-column paper, one column 3.5 in, both 7 in; 8 pt labels, 7.5 pt ticks and legends. Colours:
one per formulation, by its place in `FORMULATION_ORDER`, so a formulation keeps its colour in every figure.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType

import matplotlib.pyplot as plt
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
FORMULATION_ORDER = ("fixed", "nullspace_gradient", "nullspace_gradient_motion", "oracle_tracking", "mpc", "mpc_rti",
                     "mpc_fatrop", "mpc_rti_fast", "mpc_fast", "nullspace_gradient_tuned")


def formulation_colors(names: Sequence[str]) -> dict[str, str]:
    """Return one matplotlib colour per formulation, by its place in FORMULATION_ORDER (others after, in order)."""
    order = _order(names)
    return {n: f"C{order.index(n) % 10}" for n in names}


# one line style and marker per formulation (same order as the colours), so coinciding curves stay visible
# no pure dotted line: dotted verticals mark events (`mpc_mass.plots.episode.SWITCH_LINE`)
LINESTYLES = ("-", "--", "-.", (0, (6, 1.5, 1, 1.5, 1, 1.5)), (0, (9, 2)), (0, (3, 1, 1, 1)))
MARKERS = ("o", "s", "^", "D", "v", "x")
MARK_EVERY = 0.12  # a marker every 12 % of the axes' data span, shifted per formulation


def _order(names: Sequence[str]) -> list[str]:
    return list(FORMULATION_ORDER) + [n for n in names if n not in FORMULATION_ORDER]


def formulation_styles(names: Sequence[str]) -> dict[str, dict]:
    """Return per formulation the matplotlib line keywords (ls, marker, markevery, ms) of its place in the order."""
    order = _order(names)
    out = {}
    for n in names:
        k = order.index(n)
        out[n] = {"ls": LINESTYLES[k % len(LINESTYLES)], "marker": MARKERS[k % len(MARKERS)], "ms": 3.0,
                  "markevery": (round(0.02 * (k % 6), 2), MARK_EVERY), "mfc": "none"}
    return out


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
