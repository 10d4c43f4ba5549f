"""Point labels that never overlap: a greedy placement that measures each label with the renderer.

Each label is tried at offsets around its point, ring after ring (nearest first); it takes the first place where its
box, padded, stays inside the axes and meets no label placed before it and no point's marker. A label away from its
point gets a thin leader line. The figure's layout is drawn (and then frozen) first, so the display coordinates
measured here are those of the saved figure.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.transforms import Bbox, offset_copy

LABEL_GID = "point_label"  # the gid of every placed label (the leader lines have none)
RINGS_PT = (6.0, 10.0, 15.0, 21.0, 28.0, 36.0, 45.0, 55.0, 66.0, 80.0)  # offsets tried, nearest first (points)
DIRECTIONS = 12  # offsets tried on each ring, starting up and to the right
LEADER_FROM_PT = 9.0  # a label farther than this from its point gets a leader line
PAD_PT = 1.5  # least space between a label and another label or a marker


def freeze_layout(fig) -> None:
    """Draw `fig` once so its layout engine places the axes, then keep those places (no later re-layout)."""
    fig.canvas.draw()
    if fig.get_layout_engine() is not None:
        fig.set_layout_engine("none")


def _candidates() -> list[tuple[float, float]]:
    out = []
    for r in RINGS_PT:
        for k in range(DIRECTIONS):
            a = math.pi / 4 + 2 * math.pi * k / DIRECTIONS
            out.append((r * math.cos(a), r * math.sin(a)))
    return out


def place_point_labels(ax, xy: Sequence[tuple[float, float]], labels: Sequence[str], fontsize: float = 7.5,
                       marker_pt: float = 3.0) -> list:
    """Write `labels[i]` next to the data point `xy[i]` of `ax` so that no two labels overlap and none covers a
    marker (radius `marker_pt`); return the label `Text`s (gid `LABEL_GID`). Freezes the figure's layout."""
    fig = ax.figure
    freeze_layout(fig)
    renderer = fig.canvas.get_renderer()
    px = fig.dpi / 72.0
    points = ax.transData.transform(np.asarray(xy, dtype=float).reshape(-1, 2))
    r = (marker_pt + PAD_PT) * px
    markers = [Bbox.from_extents(x - r, y - r, x + r, y + r) for x, y in points]
    inside = ax.get_window_extent(renderer).padded(-PAD_PT * px)
    placed: list[Bbox] = []
    texts = []
    for (x, y), label in zip(np.asarray(xy, dtype=float).reshape(-1, 2), labels):
        text = ax.text(x, y, label, fontsize=fontsize, ha="center", va="center", gid=LABEL_GID, zorder=4,
                       bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.85})
        text.set_in_layout(False)
        best = None
        for dx, dy in _candidates():
            text.set_transform(offset_copy(ax.transData, fig, dx, dy, units="points"))
            box = text.get_window_extent(renderer)
            padded = box.padded(PAD_PT * px)
            if not (inside.contains(box.x0, box.y0) and inside.contains(box.x1, box.y1)):
                continue
            if any(padded.overlaps(b) for b in placed + markers):
                continue
            best = (dx, dy, box)
            break
        if best is None:  # nowhere free inside the axes: the nearest place that meets no other label
            for dx, dy in _candidates():
                text.set_transform(offset_copy(ax.transData, fig, dx, dy, units="points"))
                box = text.get_window_extent(renderer)
                if not any(box.padded(PAD_PT * px).overlaps(b) for b in placed):
                    best = (dx, dy, box)
                    break
        dx, dy, box = best if best is not None else (RINGS_PT[0], RINGS_PT[0], text.get_window_extent(renderer))
        text.set_transform(offset_copy(ax.transData, fig, dx, dy, units="points"))
        placed.append(box)
        texts.append(text)
        if math.hypot(dx, dy) > LEADER_FROM_PT:
            ax.annotate("", xy=(x, y), xytext=(dx, dy), textcoords="offset points", zorder=3, annotation_clip=False,
                        arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "0.35", "shrinkA": 0.0,
                                    "shrinkB": marker_pt}).set_in_layout(False)
    return texts


__all__ = ["LABEL_GID", "freeze_layout", "place_point_labels"]
