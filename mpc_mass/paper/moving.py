"""The moving-task part of `paper/results.md`, "what the mass buys": `pick-place` at the ISO/TS 15066 limit.

`mpc-mass paper --moving` runs every shipped formulation that applies to `pick-place` (`mpc-mass compare
--scenario pick-place --no-oracle`, into `<figures>/moving/`), then draws into `<figures>/` (PNG and PDF):

- `moving_task_time`: task time per formulation (s), labelled with its gain over `fixed`;
- `moving_speed`: path speed ṡ against time for `fixed` and the fastest minimiser, with the speed the safety layer
  allowed (its cap, shown at the nominal peak when the cap is above it) and the ticks where it cut ṡ;
- `moving_allowed_speed_map`: the allowed closing speed toward the person's chest over the path's horizontal
  slice, at the posture IK reaches from the start posture by continuation (what `fixed` holds) and at the
  oracle's lowest-mass posture (the best any minimiser can hold there);

and rewrites results.md's `moving` part (`mpc_mass.paper.parts`), with `task_time_bound`: the time-optimal task
time under the same limit at both kinds of posture, i.e. the most that choosing postures can buy on this path.
The same part tabulates `OTHER_SCENARIOS` (the same path on `panda`, and with a person walking past), run the same
way into `<figures>/moving-<scenario>/`: the scenarios where minimising the mass buys little or nothing.
`mpc-mass paper --moving --no-run` redraws from the run already in `<figures>/moving/` (its `logs/` are
git-ignored, so that needs a run on this machine).

Allowed closing speed at a pose (the safety layer's law, `mpc_mass.safety.layer`): v = sqrt(2 E_max / μ), μ =
(1/m_H + 1/m_R)⁻¹, m_R the reflected mass at the end-effector along u (the unit vector from the tool point to the
closest point of the chest capsule's axis, the person standing as at t = 0, payload included), m_H and E_max the
chest's under the scenario's contact type. No braking credit: this is the speed at contact.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from mpc_mass.bounds.path_time import (  # noqa: F401 (re-exported: the bound moved to mpc_mass.bounds)
    MAP_REGION,
    ChestContact,
    bound_legs,
    bound_times,
    time_optimal_segment,
)
from mpc_mass.episode.logs import write_atomic
from mpc_mass.paper.parts import with_part

SCENARIO = "pick-place"
RUN_FOLDER = "moving"  # under the figures folder
# each run into `moving-<scenario>/`: pick-place's path on another robot, person or law, and a side pass
OTHER_SCENARIOS = ("pick-place-panda", "pick-place-walk", "pick-place-pfl", "side-pass-pfl")
PREFIXES = ("moving_",)
MAP_GRID = (13, 13)  # x, y points of the slice
MAP_MARGIN_M = 0.25  # the slice extends this far beyond the path's waypoints in x and y
FILES = ("moving_task_time", "moving_speed", "moving_allowed_speed_map")


def other_run_folder(figures: Path, scenario: str) -> Path:
    """Return the run folder of one of `OTHER_SCENARIOS` under the figures folder."""
    return Path(figures) / f"{RUN_FOLDER}-{scenario}"


def run_moving(figures: Path, workers: int = 2, echo: Callable[[str], None] = print) -> Path:
    """Run every applying shipped formulation on `pick-place` into `figures/moving/`, and on each of
    `OTHER_SCENARIOS` into `figures/moving-<scenario>/`; return the first folder."""
    from mpc_mass.compare import CompareRequest, run_compare

    out = Path(figures) / RUN_FOLDER
    run_compare(CompareRequest(scenario=SCENARIO, out=str(out), oracle=False, workers=workers), echo=echo)
    for name in OTHER_SCENARIOS:
        run_compare(CompareRequest(scenario=name, out=str(other_run_folder(figures, name)), oracle=False,
                                   workers=workers), echo=echo)
    return out


BASELINES = ("fixed", "fixed_best", "iso_constant")  # not minimisers: the rows a gain is measured against


def read_rows(run: Path) -> list[dict]:
    """Return the summary rows of a moving run (`summary.csv`), numbers as floats where they parse."""
    with open(Path(run) / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            try:
                r[k] = float(v)
            except (TypeError, ValueError):
                pass
    return rows


def fastest_minimiser(rows: list[dict]) -> dict | None:
    """Return the row with the shortest task time among the finished, violation-free rows other than the baselines
    (`BASELINES`)."""
    ok = [r for r in rows if r["formulation"] not in BASELINES and r["contact_violations"] == 0
          and str(r["task_unfinished"]) != "True"]
    return min(ok, key=lambda r: r["task_time_s"]) if ok else None


def scenario_key(scenario: str) -> str:
    """Return the json key part of one of `OTHER_SCENARIOS` (`pick-place-panda` → `on_pick_place_panda`)."""
    return "on_" + scenario.replace("-", "_")


def bound_key(peak_speed_m_s: float, accel_limit_m_s2: float) -> str:
    """Return the json key of the bound's gain at a nominal peak and acceleration (`moving_bound_v0p7_a3_gain_pct`)."""
    return f"moving_bound_v{peak_speed_m_s:g}_a{accel_limit_m_s2:g}_gain_pct".replace(".", "p")


def moving_values(rows: list[dict], allowed_map: dict | None, bound: dict | None = None,
                  others: dict[str, list[dict]] | None = None) -> dict[str, float]:
    """Return the part's json values: per formulation (`moving_<name>_...`), of the allowed-speed map, of the
    task-time bound (`task_time_bound`) and per formulation of each other scenario
    (`moving_on_<scenario>_<name>_...`)."""
    values = _formulation_values(rows, "moving")
    for name, other in (others or {}).items():
        values.update(_formulation_values(other, f"moving_{scenario_key(name)}"))
    best = fastest_minimiser(rows)
    if best is not None:
        values["moving_best_faster_pct"] = values[f"moving_{best['formulation']}_faster_pct"]
    if bound is not None:
        values.update({"moving_bound_fixed_task_time_s": bound["fixed_s"], "moving_bound_gain_pct": bound["gain_pct"],
                       "moving_bound_lowest_task_time_s": bound["lowest_s"]})
        for row in bound.get("grid", ()):
            values[bound_key(row["peak_speed_m_s"], row["accel_limit_m_s2"])] = row["gain_pct"]
    if allowed_map is not None:
        fixed_v, low_v = allowed_map["fixed"], allowed_map["lowest"]
        ok = np.isfinite(fixed_v) & np.isfinite(low_v)
        values.update({
            "moving_map_points": int(ok.sum()),
            "moving_map_fixed_median_m_s": float(np.median(fixed_v[ok])),
            "moving_map_lowest_median_m_s": float(np.median(low_v[ok])),
            "moving_map_gain_median_pct": float(np.median(100.0 * (low_v[ok] / fixed_v[ok] - 1.0))),
        })
    return values


def _formulation_values(rows: list[dict], prefix: str) -> dict[str, float]:
    """Return one run's per-formulation values, `<prefix>_<formulation>_<quantity>`."""
    fixed = next(r for r in rows if r["formulation"] == "fixed")
    best = next((r for r in rows if r["formulation"] == "fixed_best"), None)
    values: dict[str, float] = {}
    for r in rows:
        head = f"{prefix}_{r['formulation']}"
        if best is not None:
            values[f"{head}_faster_than_fixed_best_pct"] = 100.0 * (1.0 - r["task_time_s"] / best["task_time_s"])
        if "joint_speed_limit_fraction" in r:
            values[f"{head}_joint_speed_limit_pct"] = 100.0 * r["joint_speed_limit_fraction"]
        values.update({f"{head}_{k}": r[k] for k in ("min_distance_m", "binding_links") if k in r})
        values.update({
            f"{head}_task_time_s": r["task_time_s"],
            f"{head}_faster_pct": 100.0 * (1.0 - r["task_time_s"] / fixed["task_time_s"]),
            f"{head}_speed_limited_pct": 100.0 * r["speed_limited_fraction"],
            f"{head}_path_speed_mean_m_s": r["path_speed_mean"],
            f"{head}_contact_violations": r["contact_violations"],
            f"{head}_ssm_violations": r["ssm_violations"],

            f"{head}_path_error_max_mm": r["path_error_max_mm"],
            f"{head}_m_u_mean_kg": r["m_u_mean"],
        })
    return values


def allowed_speed_map(scenario_name: str = SCENARIO, grid: tuple[int, int] = MAP_GRID) -> dict:
    """Return the allowed closing speed (m/s) toward the chest over the path's horizontal slice (module docstring).

    Keys: `x`, `y` (grid axes, world m), `z` (the slice's height), `fixed` and `lowest` ((ny, nx) m/s; nan where
    the pose is out of reach), `m_fixed`, `m_lowest` (kg), `human_xy`, `waypoints_xy`.
    """
    import pinocchio as pin

    from mpc_mass.episode.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    contact = ChestContact.of(scenario)
    target0, q_start = scenario.task_and_start(contact.robot)
    waypoints = np.array([w.position_m for w in scenario.task.waypoints])
    z = float(waypoints[0, 2])
    lo, hi = waypoints[:, :2].min(axis=0) - MAP_MARGIN_M, waypoints[:, :2].max(axis=0) + MAP_MARGIN_M
    xs, ys = np.linspace(lo[0], hi[0], grid[0]), np.linspace(lo[1], hi[1], grid[1])
    out = {k: np.full((len(ys), len(xs)), np.nan) for k in ("fixed", "lowest", "m_fixed", "m_lowest")}
    # continuation from the first waypoint: each point's IK starts from an already solved neighbour's posture,
    # so the map follows the branch `fixed` holds (IK from the start posture directly fails far from it)
    start = (int(np.argmin(np.abs(ys - waypoints[0, 1]))), int(np.argmin(np.abs(xs - waypoints[0, 0]))))
    guesses, queue, seen = {start: q_start}, [start], {start}
    while queue:
        j, i = queue.pop(0)
        found = contact.at(pin.SE3(target0.rotation, np.array([xs[i], ys[j], z])), guesses[(j, i)])
        if found is None:
            continue
        q, _, m_fixed, m_low = found
        out["m_fixed"][j, i], out["fixed"][j, i] = m_fixed, contact.speed(m_fixed)
        out["m_lowest"][j, i], out["lowest"][j, i] = m_low, contact.speed(m_low)
        for dj, di in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            nb = (j + dj, i + di)
            if 0 <= nb[0] < len(ys) and 0 <= nb[1] < len(xs) and nb not in seen:
                seen.add(nb)
                guesses[nb] = q
                queue.append(nb)
    out.update(x=xs, y=ys, z=z, human_xy=np.array([scenario.human.params["x"], scenario.human.params["y"]]),
               waypoints_xy=waypoints[:, :2], m_h=contact.m_h, e_max=contact.e_max)
    return out


# (nominal peak path speed m/s, path acceleration limit m/s²) of the bound's sensitivity table: the shipped task's,
# a faster acceleration, and the 1.5 m/s (which joint 1 cannot follow on this path: `pick-place.toml`)
BOUND_GRID = ((0.7, 3.0), (0.7, 6.0), (1.0, 3.0), (1.0, 6.0), (1.5, 10.0))


def task_time_bound(scenario_name: str = SCENARIO, samples: int = 41,
                    grid: tuple[tuple[float, float], ...] = BOUND_GRID) -> dict:
    """Return the time-optimal task time (s) of the path under the chest's energy limit, at the postures IK reaches
    from the start (`fixed_s`) and at the lowest-mass posture of every point (`lowest_s`), and the gain (%); under
    `grid` the same (`bound_times`) for other nominal peaks and acceleration limits (the same legs, joint-speed
    limits not applied).

    Per segment the speed bound on ṡ is the allowed closing speed over the closing part of the tangent,
    v(m_R) / max(t·u, 0), capped at the nominal peak, the person standing as at t = 0 (no reach, no braking
    credit); a bound on what choosing postures can buy on this path, not a simulation.
    """
    from mpc_mass.episode.scenarios import get_scenario

    scenario = get_scenario(scenario_name)
    task = scenario.task
    legs = bound_legs(scenario, samples)
    result = bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)
    result["grid"] = [dict(peak_speed_m_s=v, accel_limit_m_s2=a, **bound_times(legs, task.cycles, v, a))
                      for v, a in grid]
    return result


def _path_heading(name: str) -> str:
    """Return "The same path" for a scenario on `SCENARIO`'s waypoints (or an unknown name), else "Another path"."""
    from mpc_mass.episode.scenarios import ScenarioError, get_scenario

    try:
        same = get_scenario(name).task.waypoints == get_scenario(SCENARIO).task.waypoints
    except ScenarioError:
        return "The same path"
    return "The same path" if same else "Another path"


ARM_BOUND_KEYS = ("nominal_s", "start_s", "fixed_best_s", "iso_constant_s", "best_s", "gain_pct")


def arm_bound_values(scenarios: tuple[str, ...]) -> dict[str, float]:
    """Return the whole-arm power-and-force-limiting bound (`mpc_mass.bounds.arm_bound.scenario_arm_bound`) of each
    scenario as json values, `moving_arm_bound_<scenario>_<key>`."""
    from mpc_mass.bounds.arm_bound import scenario_arm_bound
    from mpc_mass.episode.scenarios import get_scenario

    values = {}
    for name in scenarios:
        times = scenario_arm_bound(get_scenario(name))
        values.update({f"moving_arm_bound_{name.replace('-', '_')}_{k}": times[k] for k in ARM_BOUND_KEYS})
    return values


def arm_bound_markdown(values: dict[str, float], scenarios: tuple[str, ...]) -> list[str]:
    """Return results.md's lines of the whole-arm bound table (empty when the values hold none)."""
    rows = [n for n in scenarios if f"moving_arm_bound_{n.replace('-', '_')}_best_s" in values]
    if not rows:
        return []
    lines = ["What choosing postures could buy under power and force limiting with the whole arm "
             "(`mpc-mass arm-bound`, `mpc_mass.bounds.arm_bound`: every robot body against every capsule of the "
             "person standing as at t = 0, each pair's region and contact type, rotor inertia in m_R, the joints "
             "following the path at J⁺ξ; ṡ ≤ min over closing pairs of v_c / β, no stop-before-contact credit: "
             "the bound of a law without it, so of the scenarios with `braking_fraction = 0` only; the "
             "per-sample best picks each sample's best of 15 self-motion postures, transitions ignored):", "",
             "| scenario | nominal [s] | start's branch [s] | fixed_best's branch [s] | iso_constant [s] | "
             "per-sample best [s] | best vs fixed_best [%] |", "|---|---|---|---|---|---|---|"]
    for n in rows:
        v = {k: values[f"moving_arm_bound_{n.replace('-', '_')}_{k}"] for k in ARM_BOUND_KEYS}
        lines.append(f"| `{n}` | {v['nominal_s']:.2f} | {v['start_s']:.2f} | {v['fixed_best_s']:.2f} | "
                     f"{v['iso_constant_s']:.2f} | {v['best_s']:.2f} | {v['gain_pct']:.1f} |")
    return lines + [""]


def plot_task_time(rows: list[dict]):
    """Return a bar figure of task time (s) per formulation, each labelled with its gain over `fixed` (%)."""
    import matplotlib.pyplot as plt

    from mpc_mass.plots.style import SINGLE_COLUMN_IN, formulation_colors, style_axes

    names = [r["formulation"] for r in rows]
    colors = formulation_colors(names)
    fixed = next(r for r in rows if r["formulation"] == "fixed")["task_time_s"]
    fig, ax = plt.subplots(figsize=(SINGLE_COLUMN_IN, 0.5 + 0.32 * len(rows)))
    y = np.arange(len(rows))[::-1]
    ax.barh(y, [r["task_time_s"] for r in rows], color=[colors[n] for n in names], height=0.6)
    for yi, r in zip(y, rows):
        gain = 100.0 * (1.0 - r["task_time_s"] / fixed)
        label = f"{r['task_time_s']:.2f} s" + ("" if r["formulation"] == "fixed" else f" ({gain:+.1f} %)")
        ax.text(r["task_time_s"], yi, " " + label, va="center", fontsize=6)
    ax.set_yticks(y, names)
    ax.set_xlim(0.0, 1.25 * max(r["task_time_s"] for r in rows))
    ax.set_xlabel("task time [s] (3 pick-place cycles, ISO/TS 15066 limit on)")
    ax.set_title("Task time at equal safety (0 energy violations)")
    style_axes(ax, locators=False)
    fig.tight_layout()
    return fig


def plot_speed(logs: dict, peak_m_s: float):
    """Return the path speed ṡ (m/s) against t (s) of each log with its allowed speed, one panel per log."""
    import matplotlib.pyplot as plt

    from mpc_mass.plots.style import DOUBLE_COLUMN_IN, formulation_colors, style_axes

    colors = formulation_colors(list(logs))
    fig, axes = plt.subplots(len(logs), 1, figsize=(DOUBLE_COLUMN_IN, 1.5 + 1.2 * len(logs)), sharex=True,
                             squeeze=False)
    for ax, (name, log) in zip(axes[:, 0], logs.items()):
        c = log.columns
        t = c["t"]
        allowed = np.minimum(c["path_cap"], peak_m_s)
        ax.fill_between(t, 0, peak_m_s * 1.05, where=c["speed_limited"], color="0.88", lw=0, step="mid",
                        label="safety layer cuts ṡ")
        ax.plot(t, allowed, color="k", lw=0.7, ls="--", label="allowed (cap, ≤ nominal peak)")
        ax.plot(t, c["path_sdot"], color=colors[name], lw=1.0, label=f"ṡ, {name}")
        ax.set_ylabel("path speed [m/s]")
        ax.set_ylim(0.0, peak_m_s * 1.1)
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        style_axes(ax)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("Path speed against the speed the ISO/TS 15066 energy limit allows")
    fig.tight_layout()
    return fig


def plot_allowed_map(allowed: dict):
    """Return the two-panel map of the allowed closing speed (m/s) toward the chest, IK and lowest-mass postures."""
    import matplotlib.pyplot as plt

    from mpc_mass.plots.style import DOUBLE_COLUMN_IN, style_axes

    fig, axes = plt.subplots(1, 2, figsize=(DOUBLE_COLUMN_IN, 2.9), sharey=True)
    values = np.concatenate([allowed["fixed"].ravel(), allowed["lowest"].ravel()])
    vmin, vmax = np.nanmin(values), np.nanmax(values)
    titles = {"fixed": "posture IK reaches from the start (fixed)", "lowest": "lowest-mass posture (oracle)"}
    for ax, key in zip(axes, ("fixed", "lowest")):
        mesh = ax.pcolormesh(allowed["x"], allowed["y"], allowed[key], vmin=vmin, vmax=vmax, shading="nearest",
                             cmap="viridis")
        w = allowed["waypoints_xy"]
        ax.plot(w[:, 0], w[:, 1], "w-", lw=1.5)
        ax.plot(w[:, 0], w[:, 1], "wo", ms=3)
        ax.plot(*allowed["human_xy"], marker="*", color="tab:red", ms=8, ls="none")
        ax.set_xlabel("x [m]")
        ax.set_title(titles[key], fontsize=7)
        ax.set_aspect("equal")
        style_axes(ax, locators=False)
    axes[0].set_ylabel("y [m]")
    fig.colorbar(mesh, ax=axes, label=f"allowed closing speed [m/s] (z = {allowed['z']:.2f} m)", shrink=0.9)
    fig.suptitle("Allowed closing speed toward the chest (white: the path, star: the person)", fontsize=7)
    return fig


MOVING_HEADER = ["formulation", "task time [s]", "faster than fixed_best [%]", "faster than fixed [%]",
                 "speed cut [% of ticks]", "at a joint-speed limit [% of ticks]", "mean path speed [m/s]",
                 "contact violations", "SSM violations", "path error max [mm]", "mean m_u [kg]"]


def _moving_table(rows: list[dict], values: dict[str, float], prefix: str) -> str:
    """Return one run's per-formulation table (markdown) from its values (`_formulation_values`)."""
    from mpc_mass.paper.results import markdown_table

    body = []
    for r in rows:
        h = f"{prefix}_{r['formulation']}"
        vs_best = values.get(h + "_faster_than_fixed_best_pct")
        at_limit = values.get(h + "_joint_speed_limit_pct")
        body.append([f"`{r['formulation']}`", f"{values[h + '_task_time_s']:.2f}",
                     "—" if vs_best is None or r["formulation"] == "fixed_best" else f"{vs_best:.1f}",
                     "—" if r["formulation"] == "fixed" else f"{values[h + '_faster_pct']:.1f}",
                     f"{values[h + '_speed_limited_pct']:.1f}", "—" if at_limit is None else f"{at_limit:.1f}",
                     f"{values[h + '_path_speed_mean_m_s']:.3f}",
                     f"{values[h + '_contact_violations']:.0f}", f"{values[h + '_ssm_violations']:.0f}",
                     f"{values[h + '_path_error_max_mm']:.2f}", f"{values[h + '_m_u_mean_kg']:.2f}"])
    return markdown_table(MOVING_HEADER, body, "l" + "r" * (len(MOVING_HEADER) - 1))


def moving_markdown(rows: list[dict], values: dict[str, float], run_label: str,
                    others: dict[str, tuple[list[dict], str]] | None = None) -> str:
    """Return the part's markdown: the per-formulation table, the map's medians, the figures, then one table per
    other scenario (`others`: scenario → (rows, run label))."""
    lines = [f"## What the mass buys: `{SCENARIO}` at the ISO/TS 15066 limit (`{run_label}/`)", "",
             "Three cycles of the pick-place path; every robot body (the tool as a 5 cm sphere) against every "
             "human capsule, rotor inertia on, contact types from the bench's geometry; the path speed is cut where "
             "a pair's robot closing speed would pass its speed-and-separation limit one tick ahead "
             "(`mpc_mass.safety.ssm`), the QP's rows hold it; violations against the true human. Baselines: "
             "`fixed` (the scenario's start posture, held), `fixed_best` (the best constant posture of the start "
             "pose's self-motion, `mpc-mass fixed-best`), `iso_constant` (`fixed_best`'s posture, the cap and rows "
             "on ISO/TS 15066's constant m_R = M/2 + m_L). Every gain is stated against `fixed_best` first.", "",
             _moving_table(rows, values, "moving"), ""]
    if "moving_map_points" in values:
        lines += [f"Allowed closing speed toward the chest over {values['moving_map_points']:.0f} reachable points of "
                  "the path's slice (`moving_allowed_speed_map`): median "
                  f"{values['moving_map_fixed_median_m_s']:.3f} m/s at the posture IK reaches from the start, "
                  f"{values['moving_map_lowest_median_m_s']:.3f} m/s at the lowest-mass posture (median gain "
                  f"{values['moving_map_gain_median_pct']:.1f} %).", ""]
    if "moving_bound_gain_pct" in values:
        lines += ["What choosing postures could buy on this path under the chest's contact limit alone "
                  "(`mpc_mass.paper.moving.task_time_bound`: the time-optimal speed profile with the robot's closing "
                  "speed toward the chest at most its allowed contact speed v_c, the person standing as at t = 0, "
                  "no stop-before-contact credit; not a bound of the closed loop, whose speed-and-separation law "
                  "also allows any speed it can stop from): "
                  f"{values['moving_bound_fixed_task_time_s']:.2f} s at the postures IK reaches from the start, "
                  f"{values['moving_bound_lowest_task_time_s']:.2f} s at the lowest-mass posture of every point, "
                  f"{values['moving_bound_gain_pct']:.1f} % faster; the away legs (no closing speed) run at the "
                  "nominal peak whatever the posture.", ""]
        grid = [(v, a) for v, a in BOUND_GRID if bound_key(v, a) in values]
        if grid:
            from mpc_mass.episode.scenarios import get_scenario

            task = get_scenario(SCENARIO).task
            lines += ["The same bound for other nominal peaks and acceleration limits of the path (`BOUND_GRID`; "
                      "the same legs and postures, joint-speed limits not applied; the task runs at "
                      f"{task.peak_speed_m_s:g} m/s and {task.accel_limit_m_s2:g} m/s²):", "",
                      "| nominal peak [m/s] | acceleration limit [m/s²] | lowest-mass postures faster [%] |",
                      "|---|---|---|"]
            lines += [f"| {v:g} | {a:g} | {values[bound_key(v, a)]:.1f} |" for v, a in grid]
            lines.append("")
    lines += arm_bound_markdown(values, (SCENARIO,) + OTHER_SCENARIOS)
    lines.append("Figures: " + ", ".join(f"`{f}`" for f in FILES) + ".")
    for name, (other_rows, label) in (others or {}).items():
        lines += ["", f"### {_path_heading(name)}: `{name}` (`{label}/`)", "",
                  _moving_table(other_rows, values, f"moving_{scenario_key(name)}")]
    return "\n".join(lines) + "\n"


def draw_moving(run: Path, figures: Path, results_md: Path, *, with_map: bool = True,
                echo: Callable[[str], None] = print) -> dict[str, float]:
    """Draw the moving figures of the run folder `run` into `figures`, rewrite results.md's moving part; return its
    values."""
    import matplotlib.pyplot as plt

    from mpc_mass.episode.logs import log_path, read_log
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.paper.build import _save
    from mpc_mass.plots.style import PAPER_RC

    run, figures = Path(run), Path(figures)
    rows = read_rows(run)
    best = fastest_minimiser(rows)
    shown = ["fixed"] + ([best["formulation"]] if best is not None else [])
    logs = {name: read_log(log_path(run / "logs", name)) for name in shown}
    echo("moving: the allowed-speed map (an oracle per point)" if with_map else "moving: no map")
    allowed = allowed_speed_map() if with_map else None
    bound = task_time_bound() if with_map else None
    others = {name: read_rows(other_run_folder(figures, name)) for name in OTHER_SCENARIOS
              if (other_run_folder(figures, name) / "summary.csv").exists()}
    values = moving_values(rows, allowed, bound, others)
    if with_map:  # the bound of power and force limiting alone: of the scenarios whose law has no stop credit
        pfl = tuple(n for n in (SCENARIO,) + tuple(others) if get_scenario(n).safety.braking_fraction == 0.0)
        echo(f"moving: the whole-arm bounds of {', '.join(pfl) or 'no scenario'} (a self-motion scan per sample)")
        values.update(arm_bound_values(pfl))
    with plt.rc_context(PAPER_RC):
        _save(plot_task_time(rows), figures, FILES[0])
        _save(plot_speed(logs, get_scenario(SCENARIO).task.peak_speed_m_s), figures, FILES[1])
        if allowed is not None:
            _save(plot_allowed_map(allowed), figures, FILES[2])
            write_atomic(figures / "moving_allowed_speed_map.json", json.dumps(
                {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in allowed.items()}, indent=0))
    text = Path(results_md).read_text(encoding="utf-8")
    labelled = {name: (r, _label(other_run_folder(figures, name), results_md)) for name, r in others.items()}
    write_atomic(Path(results_md), with_part(text, "moving", moving_markdown(rows, values, _label(run, results_md),
                                                                             labelled), values, PREFIXES))
    return values


def _label(run: Path, results_md: Path) -> str:
    """Return a run folder as results.md names it: relative to results.md's folder when inside it."""
    try:
        return Path(run).relative_to(Path(results_md).parent).as_posix()
    except ValueError:
        return Path(run).as_posix()
