"""Figures read well: coinciding curves stay distinguishable, legends sit outside the data, every figure has a
title, θ is defined on its axis, region switches are marked where the log changes region, the trade-off figure
draws the tick budget. Checked on synthetic logs whose values are set by hand."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mpc_mass.episode.logs import EpisodeLog  # noqa: E402
from mpc_mass.paper.figures import plot_allowed_speed, plot_episode_panels, plot_mass_grid  # noqa: E402
from mpc_mass.plots.episode import plot_mass_with_bounds, plot_time_series, plot_tradeoff  # noqa: E402

NAMES = ("fixed", "mpc", "mpc_rti")
T = np.arange(0.0, 2.0, 0.01)
SWITCH_TICKS = (50, 120)  # the closest region changes at these rows: t = 0.50 s and 1.20 s


def _log(offset: float = 0.0) -> EpisodeLog:
    region = np.array(["chest"] * 50 + ["abdomen"] * 70 + ["chest"] * 80, dtype=object)
    cols = {"t": T, "m_u": 2.0 + 0.0 * T + offset, "m_u_khatib": 2.0 + 0.0 * T + offset, "d": 1.0 - 0.1 * T,
            "theta_deg": 30 + 10 * T, "region": region}
    return EpisodeLog(columns=cols, n=len(T))


@pytest.fixture
def logs():
    return {n: _log() for n in NAMES}  # identical curves: only their styles tell them apart


def _bounds():
    t = np.array([0.0, 1.0, 1.99])
    return {n: {"t": t, "m_u_oracle": np.full(3, 1.5), "m_u_worst": np.full(3, 3.0)} for n in NAMES}


def _data_lines(ax):
    return [line for line in ax.get_lines() if line.get_label() in NAMES]


def _overlaps_data(fig) -> list[str]:
    """Return the axes whose data area a legend of the figure overlaps (display coordinates, after drawing)."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends, "no legend"
    return [ax.get_title() or repr(ax) for leg in legends for ax in fig.axes if ax.get_visible()
            and leg.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))]


def _title(fig) -> str:
    texts = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    return " ".join(texts + [ax.get_title() for ax in fig.axes])


def test_time_series_styles_legend_title_theta_and_switches(logs):
    fig = plot_time_series(logs)
    for ax in fig.axes:
        lines = _data_lines(ax)
        assert len(lines) == len(NAMES)
        styles = {(str(line.get_linestyle()), line.get_marker()) for line in lines}
        # identical data, distinct line style and marker each, none dotted like the switch marks
        assert len(styles) == len(NAMES) and ":" not in {line.get_linestyle() for line in lines}
    assert not _overlaps_data(fig)
    assert _title(fig).strip()
    theta_ax = fig.axes[-1]
    assert "world y" in theta_ax.get_ylabel()
    # dotted verticals at the hand-set region changes, once per formulation
    xs = sorted(line.get_xdata()[0] for line in theta_ax.get_lines()
                if line.get_linestyle() == ":" and line.get_label() not in NAMES)
    assert xs == pytest.approx(sorted([T[k] for k in SWITCH_TICKS] * len(NAMES)))
    plt.close(fig)


def test_no_switch_marks_when_the_region_never_changes():
    log = _log()
    log.columns["region"] = np.array(["chest"] * len(T), dtype=object)
    fig = plot_time_series({"fixed": log})
    assert not [ln for ln in fig.axes[-1].get_lines() if ln.get_linestyle() == ":" and ln.get_label() != "fixed"]
    plt.close(fig)


def test_mass_with_bounds_and_paper_panels_keep_legends_off_the_data(logs):
    for fig in (plot_mass_with_bounds(logs, _bounds()), plot_mass_grid(logs, _bounds()),
                plot_episode_panels(logs, {n: n for n in NAMES}, bounds=_bounds())):
        assert not _overlaps_data(fig)
        assert _title(fig).strip()
        plt.close(fig)


def test_paper_panels_define_theta_and_mark_switches(logs):
    fig = plot_episode_panels(logs, {"fixed": "fixed"})
    theta_ax = fig.axes[-1]
    assert "world y" in theta_ax.get_ylabel()
    xs = sorted(line.get_xdata()[0] for line in theta_ax.get_lines()
                if line.get_linestyle() == ":" and line.get_label() not in NAMES)
    assert xs == pytest.approx([T[k] for k in SWITCH_TICKS])
    plt.close(fig)


def test_tradeoff_draws_the_tick_budget_and_a_title():
    rows = [{"formulation": n, "generator_time_median_ms": g, "qp_time_median_ms": 0.2, "m_u_mean": m}
            for n, g, m in (("fixed", 0.001, 3.0), ("mpc", 90.0, 2.6), ("mpc_rti", 7.0, 2.6))]
    fig = plot_tradeoff(rows)
    ax = fig.axes[0]
    budget = [line for line in ax.get_lines() if "budget" in line.get_label()]
    assert len(budget) == 1 and np.all(np.asarray(budget[0].get_xdata()) == 1.0)  # 1 kHz tick: 1 ms
    markers = {line.get_marker() for line in ax.get_lines() if line.get_label() != budget[0].get_label()}
    assert len(markers) == 3
    assert ax.get_title() and not _overlaps_data(fig)
    plt.close(fig)


def test_allowed_speed_has_a_title_and_its_legend_off_the_data():
    regions = ("skull_forehead", "face", "neck", "back_shoulders", "chest", "abdomen", "pelvis", "upper_arms_elbows",
               "lower_arms_wrists", "hands_fingers", "thighs_knees", "lower_legs")
    speeds = {s: {"fixed": {r: 0.5 for r in regions}} for s in ("max", "mean")}
    fig = plot_allowed_speed(speeds)
    assert _title(fig).strip() and not _overlaps_data(fig)
    plt.close(fig)
