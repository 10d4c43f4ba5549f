"""Figures read well: coinciding curves stay distinguishable, legends sit outside the data and off the axis labels,
at most 6 curves a panel (ten formulations are faceted by family), every figure has a title, θ is defined on its
axis, region switches are marked where the log changes region, the trade-off figure draws the tick budget and its
point labels never overlap. Checked on synthetic logs whose values are set by hand."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mpc_mass.episode.logs import EpisodeLog  # noqa: E402
from mpc_mass.paper.figures import plot_allowed_speed, plot_episode_panels, plot_mass_grid  # noqa: E402
from mpc_mass.plots.episode import SWITCH_GID, plot_mass_with_bounds, plot_time_series, plot_tradeoff  # noqa: E402
from mpc_mass.plots.labels import LABEL_GID  # noqa: E402
from mpc_mass.plots.style import FAMILIES, by_family, formulation_colors, formulation_family  # noqa: E402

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


def _switch_xs(ax) -> list[float]:
    """Return the times of the region-switch marks drawn on `ax` (vertical segments of the SWITCH_GID collections)."""
    return sorted(float(seg[0][0]) for c in ax.collections if c.get_gid() == SWITCH_GID for seg in c.get_segments())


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
    assert _switch_xs(theta_ax) == pytest.approx(sorted([T[k] for k in SWITCH_TICKS] * len(NAMES)))
    plt.close(fig)


def test_no_switch_marks_when_the_region_never_changes():
    log = _log()
    log.columns["region"] = np.array(["chest"] * len(T), dtype=object)
    fig = plot_time_series({"fixed": log})
    assert not _switch_xs(fig.axes[-1])
    plt.close(fig)


@pytest.mark.slow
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
    assert _switch_xs(theta_ax) == pytest.approx([T[k] for k in SWITCH_TICKS])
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


TEN = ("fixed", "mpc", "mpc_fast", "mpc_fatrop", "mpc_rti", "mpc_rti_fast", "nullspace_gradient",
       "nullspace_gradient_motion", "nullspace_gradient_tuned", "oracle_tracking")  # the default comparison


def _ten_logs() -> dict[str, EpisodeLog]:
    """Ten formulations 0.1 kg apart, in the run's (alphabetical) order."""
    return {n: _log(0.1 * k) for k, n in enumerate(TEN)}


def _axis_label_boxes(fig, renderer) -> list:
    """Return the display boxes of every non-empty axis label of the figure (axes labels and sup-labels)."""
    labels = [a.label for ax in fig.axes if ax.get_visible() for a in (ax.xaxis, ax.yaxis)]
    labels += [t for t in (fig._supxlabel, fig._supylabel) if t is not None]
    return [t.get_window_extent(renderer) for t in labels if t.get_visible() and t.get_text()]


def _check_faceted(fig) -> None:
    """At most 6 lines on any axes, each of the ten formulations drawn once per quantity, no legend on an axis
    label or on another axes' data."""
    for ax in fig.axes:
        assert len(ax.get_lines()) <= 6, (ax.get_ylabel(), [ln.get_label() for ln in ax.get_lines()])
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    boxes = _axis_label_boxes(fig, renderer)
    assert boxes
    for leg in legends:
        extent = leg.get_window_extent(renderer)
        assert not [b for b in boxes if extent.overlaps(b)], [t.get_text() for t in leg.get_texts()]
    assert not _overlaps_data(fig)
    shown = [ln.get_label() for ax in fig.axes for ln in ax.get_lines() if ln.get_label() in TEN]
    per_quantity = len(shown) // len(TEN)
    assert sorted(shown) == sorted(TEN * per_quantity) and per_quantity >= 1


@pytest.mark.slow
def test_ten_formulations_are_faceted_with_legends_off_the_axis_labels():
    logs = _ten_logs()
    bounds = {n: _bounds()[NAMES[0]] for n in TEN}
    for fig in (plot_mass_with_bounds(logs, bounds), plot_time_series(logs)):
        _check_faceted(fig)
        plt.close(fig)


def test_families_colour_the_shipped_formulations():
    """One function names each formulation's family; a family shares a hue, families differ in hue."""
    from matplotlib.colors import rgb_to_hsv, to_rgb

    families = {n: formulation_family(n) for n in TEN}
    assert families == {"fixed": "fixed", "mpc": "mpc", "mpc_fatrop": "mpc", "mpc_rti": "mpc_rti",
                        "mpc_rti_fast": "mpc_rti", "mpc_fast": "mpc_reduced", "nullspace_gradient":
                        "nullspace_gradient", "nullspace_gradient_motion": "nullspace_gradient",
                        "nullspace_gradient_tuned": "nullspace_gradient", "oracle_tracking": "oracle_tracking"}
    assert formulation_family("my_mpc_variant", generator="mpc_reduced") == "mpc_reduced"
    assert formulation_family("mine") == "other" and set(families.values()) <= set(FAMILIES)
    colors = formulation_colors(list(TEN))
    assert len(set(colors.values())) == len(TEN)  # shades tell the members apart
    hue = {n: rgb_to_hsv(to_rgb(c))[0] for n, c in colors.items() if n != "fixed"}  # fixed: grey, no hue
    for a in hue:
        for b in hue:
            assert (abs(hue[a] - hue[b]) < 0.02) == (families[a] == families[b]), (a, b)


@pytest.mark.slow
def test_tradeoff_point_labels_never_overlap():
    """Ten points, four on one spot and three within a hair of another: the renderer's boxes of the ten labels
    do not intersect, at the figure's dpi and at the 300 dpi it is saved at; the legend names each number."""
    spots = [(0.001, 3.0), (5.0, 2.6), (5.0, 2.6), (5.0, 2.6), (5.0, 2.6), (8.8, 2.61), (9.0, 2.61), (9.1, 2.612),
             (0.6, 2.6), (700.0, 2.64)]
    rows = [{"formulation": n, "generator_time_median_ms": g, "qp_time_median_ms": 0.2, "m_u_mean": m}
            for n, (g, m) in zip(TEN, spots)]
    fig = plot_tradeoff(rows)
    ax = fig.axes[0]
    for dpi in (fig.dpi, 300):
        fig.set_dpi(dpi)
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        labels = [t for t in ax.texts if t.get_gid() == LABEL_GID]
        assert sorted(t.get_text() for t in labels) == sorted(str(k) for k in range(1, len(TEN) + 1))
        boxes = [t.get_window_extent(renderer) for t in labels]
        clashes = [(labels[i].get_text(), labels[j].get_text()) for i in range(len(boxes))
                   for j in range(i + 1, len(boxes)) if boxes[i].overlaps(boxes[j])]
        assert not clashes, clashes
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend[:-1] == [f"{k}  {n}" for k, n in enumerate(by_family(list(TEN)), start=1)]  # then the budget
    plt.close(fig)


def test_sweep_cdf_legend_sits_beside_the_curves():
    from mpc_mass.sweep.figures import cdf_figure

    rng = np.random.default_rng(0)
    rows = [{"variant": v, "m_u_mean": 2.5 + rng.random(), "m_u_max": 3.5 + rng.random()}
            for v in ("fixed", "nullspace_gradient", "nullspace_gradient_tuned", "mpc") for _ in range(20)]
    fig = cdf_figure(rows)
    assert not _overlaps_data(fig)
    plt.close(fig)
