"""Figures (matplotlib, Agg): episode quantities against time, formulations overlaid."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mpc_mass.logs import EpisodeLog  # noqa: E402

PANELS = (("m_u", "reflected mass $m_u$ [kg]"), ("d", "distance $d$ [m]"), ("theta_deg", r"angle $\theta$ [deg]"))


def save_figure(fig, path: Path, dpi: int = 300) -> None:
    """Save `fig` to `path` (format from the suffix) atomically, then close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)
        plt.close(fig)


def plot_time_series(logs: Mapping[str, EpisodeLog], title: str = "", definition: str = "khatib"):
    """Return a figure: m_u, d and θ against time (s), one panel each, every formulation overlaid."""
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(7.0, 6.0), sharex=True, constrained_layout=True)
    for name, log in logs.items():
        for ax, (key, _) in zip(axes, PANELS):
            ax.plot(log["t"], log[key], label=name, lw=1.2)
    for ax, (key, label) in zip(axes, PANELS):
        ax.set_ylabel(label if key != "m_u" else f"$m_u$ ({definition}) [kg]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].legend(loc="best", fontsize=8)
    if title:
        axes[0].set_title(title, fontsize=10)
    return fig
