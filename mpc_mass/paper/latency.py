"""The latency study of issue 13: energy violations against the true human as the sensor gets late, with and
without the safety layer's latency margin (`mpc_mass.safety.margin`), and the task time it costs.

`latency_study` runs every (formulation, latency, margin) cell on a path scenario (default `pick-place`) and
returns one row per cell; `write_latency_study` writes `latency.md` (a markdown table for `paper/results.md`),
`latency.json` (the values) and `latency.png` (violations and task time against latency) into a folder.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path

from mpc_mass.episode.logs import write_atomic
from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.scenarios import Scenario, get_scenario
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation

LATENCIES_S = (0.0, 0.05, 0.1, 0.2)
FORMULATIONS = ("fixed", "nullspace_gradient_motion")
STALLED_S = 1e6  # an extrapolated task time above this means the path barely moved (the cap held it at rest)
COLUMNS = ("formulation", "latency_s", "margin", "contact_violations", "ssm_violations",
           "speed_ratio_max", "task_time_s", "task_unfinished", "speed_limited_fraction")


def latency_scenario(base: Scenario, latency_s: float, margin: bool, **margin_keys) -> Scenario:
    """Return `base` with the sensor `latency_s` (s) late and the latency margin on or off (extra `[safety]` keys)."""
    human = dataclasses.replace(base.human, latency_s=float(latency_s))
    safety = dataclasses.replace(base.safety, latency_margin=margin, **margin_keys)
    return dataclasses.replace(base, human=human, safety=safety)


def latency_study(scenario: str = "pick-place", formulations: Sequence[str] = FORMULATIONS,
                  latencies_s: Sequence[float] = LATENCIES_S, duration_s: float | None = None,
                  settings: SimSettings = SimSettings(), human_params: dict | None = None,
                  **margin_keys) -> list[dict]:
    """Return one row per (formulation, latency s, margin off/on): the `COLUMNS` of its summary (J ratios, s).

    `human_params` override some of the scenario's `[human.params]`; `margin_keys` are `[safety]` keys of the margin.
    """
    base = get_scenario(scenario)
    if duration_s is not None:
        base = base.with_overrides(duration_s=duration_s)
    if human_params:
        params = {**base.human.params, **human_params}
        base = dataclasses.replace(base, human=dataclasses.replace(base.human, params=params))
    robot = base.load_robot()
    rows = []
    for name in formulations:
        formulation = load_formulation(name)
        for latency in latencies_s:
            for margin in (False, True):
                cell = latency_scenario(base, latency, margin, **margin_keys)
                log = run_episode(cell, formulation, settings, robot)
                summary = summarize(log, robot, formulation=name, scenario=cell.name,
                                    definition=settings.definition, seed=cell.seed)
                row = {"formulation": name, "latency_s": float(latency), "margin": margin}
                row.update({key: summary[key] for key in COLUMNS if key not in row})
                rows.append(row)
    return rows


def latency_table(rows: Sequence[dict]) -> str:
    """Return the rows as a markdown table (ticks, the largest v_robot / v_allowed, s)."""
    lines = ["| formulation | latency (s) | margin | contact violations (true) | SSM violations (true) | "
             "largest v_robot / v_allowed (true) | task time (s) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["task_time_s"] > STALLED_S:
            time = "stalled (the path barely moved)"
        else:
            time = f"{r['task_time_s']:.2f}" + (" (unfinished, extrapolated)" if r["task_unfinished"] else "")
        lines.append(f"| {r['formulation']} | {r['latency_s']:.2f} | {'on' if r['margin'] else 'off'} | "
                     f"{r['contact_violations']} | {r['ssm_violations']} | "
                     f"{r['speed_ratio_max']:.3f} | {time} |")
    return "\n".join(lines) + "\n"


def latency_figure(rows: Sequence[dict], path: Path) -> None:
    """Save violations against the true human and task time against latency, margin off (dashed) and on (solid)."""
    import matplotlib.pyplot as plt

    from mpc_mass.plots.style import formulation_colors, save_figure, style_axes

    names = list(dict.fromkeys(r["formulation"] for r in rows))
    colors = formulation_colors(names)
    fig, (ax_v, ax_t) = plt.subplots(1, 2, figsize=(8.0, 3.2))
    for name in names:
        for margin in (False, True):
            cell = sorted((r for r in rows if r["formulation"] == name and r["margin"] == margin),
                          key=lambda r: r["latency_s"])
            x = [r["latency_s"] for r in cell]
            style = {"color": colors[name], "linestyle": "-" if margin else "--", "marker": "o",
                     "label": f"{name}, margin {'on' if margin else 'off'}"}
            ax_v.plot(x, [r["ssm_violations"] for r in cell], **style)
            ax_t.plot(x, [r["task_time_s"] if r["task_time_s"] <= STALLED_S else math.nan for r in cell], **style)
    ax_v.set(xlabel="sensor latency (s)", ylabel="ticks closing faster than allowed (true human)")
    ax_t.set(xlabel="sensor latency (s)", ylabel="task time (s; stalled runs not drawn)")
    for ax in (ax_v, ax_t):
        style_axes(ax)
    ax_v.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def write_latency_study(out: Path, rows: Sequence[dict]) -> None:
    """Write latency.md, latency.json and latency.png into the folder `out` (each atomically)."""
    out = Path(out)
    write_atomic(out / "latency.json", json.dumps(list(rows), indent=2))
    write_atomic(out / "latency.md", latency_table(rows))
    latency_figure(rows, out / "latency.png")


# The paper's study (`mpc-mass paper --latency`): pick-place with a faster reach than the shipped one (at the shipped
# 1.5 s reach, 0.2 s of latency hides no violation), the hand/arm speed bound of ISO 13855 (2.0 m/s) and an
# acceleration bound the scripted reach satisfies (5 m/s², checked in tests/test_latency_margin.py).
PAPER_STUDY = {"scenario": "pick-place", "duration_s": 2.0, "human_params": {"reach_time": 1.0},
               "margin_keys": {"human_speed_max_m_s": 2.0, "human_accel_max_m_s2": 5.0}}
PREFIXES = ("latency_",)


def _study_of(name: str) -> list[dict]:
    study = PAPER_STUDY
    return latency_study(study["scenario"], (name,), duration_s=study["duration_s"],
                         human_params=study["human_params"], **study["margin_keys"])


def paper_latency_rows(workers: int = 2) -> list[dict]:
    """Return the rows of the paper's study (`PAPER_STUDY`), one process per formulation (rows do not depend on it)."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers) as pool:
        return [row for rows in pool.map(_study_of, FORMULATIONS) for row in rows]


def latency_values(rows: Sequence[dict]) -> dict[str, float]:
    """Return the json values of the study: per (formulation, latency in ms, margin) the true contact and SSM
    violations (ticks), the largest true speed ratio, and the task time (s) or `_stalled` = 1 when the path
    barely moved."""
    values: dict[str, float] = {}
    for r in rows:
        head = f"latency_{r['formulation']}_{round(1000 * r['latency_s'])}ms_margin_{'on' if r['margin'] else 'off'}"
        values[f"{head}_contact_violations"] = int(r["contact_violations"])
        values[f"{head}_ssm_violations"] = int(r["ssm_violations"])
        values[f"{head}_speed_ratio_max"] = float(r["speed_ratio_max"])
        stalled = r["task_time_s"] > STALLED_S
        values[f"{head}_stalled"] = int(stalled)
        if not stalled:
            values[f"{head}_task_time_s"] = float(r["task_time_s"])
    return values


def latency_part(rows: Sequence[dict]) -> str:
    """Return the study's markdown part of results.md: its set-up, the table and the figure's name."""
    study = PAPER_STUDY
    keys = ", ".join(f"{k} = {v:g}" for k, v in study["margin_keys"].items())
    return (f"## Perception latency against the energy limit (`latency`)\n\n`{study['scenario']}` for "
            f"{study['duration_s']:g} s with the reach at {study['human_params']['reach_time']:g} s, the sensor "
            f"{', '.join(f'{1000 * x:.0f}' for x in LATENCIES_S)} ms late; contact violations are ticks with a "
            "pair in contact above E_max, SSM "
            f"violations ticks where a pair closed faster than the speed-and-separation law allows, both against the "
            f"true human; margin: `[safety] latency_margin = true` (the perception's age in the law) with {keys} "
            "(`mpc_mass.safety.ssm`). A stalled path is one the margin held at rest: its task time is not "
            "drawn.\n\n" + latency_table(rows))


def write_paper_latency(figures: Path, results_md: Path, workers: int = 2) -> dict[str, float]:
    """Run the paper's latency study, write latency.{json,md,png} into `figures`, rewrite results.md's `latency`
    part; return its values."""
    from mpc_mass.paper.parts import with_part

    rows = paper_latency_rows(workers)
    write_latency_study(Path(figures), rows)
    values = latency_values(rows)
    text = Path(results_md).read_text(encoding="utf-8")
    write_atomic(Path(results_md), with_part(text, "latency", latency_part(rows), values, PREFIXES))
    return values


__all__ = ["COLUMNS", "FORMULATIONS", "LATENCIES_S", "PAPER_STUDY", "latency_part", "latency_scenario",
           "latency_study", "latency_table", "latency_values", "paper_latency_rows", "write_latency_study",
           "write_paper_latency"]
