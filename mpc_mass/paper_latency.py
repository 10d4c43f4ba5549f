"""The latency study of issue 13: energy violations against the true human as the sensor gets late, with and
without the safety layer's latency margin (`mpc_mass.safety_margin`), and the task time it costs.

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

from mpc_mass.formulations import load_formulation
from mpc_mass.logs import write_atomic
from mpc_mass.metrics import summarize
from mpc_mass.scenarios import Scenario, get_scenario
from mpc_mass.simulate import SimSettings, run_episode

LATENCIES_S = (0.0, 0.05, 0.1, 0.2)
FORMULATIONS = ("fixed", "nullspace_gradient_motion")
STALLED_S = 1e6  # an extrapolated task time above this means the path barely moved (the cap held it at rest)
COLUMNS = ("formulation", "latency_s", "margin", "energy_violations", "energy_violations_true",
           "energy_margin_min", "task_time_s", "task_unfinished", "speed_limited_fraction")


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
    """Return the rows as a markdown table (ticks, the lowest 1 - E/E_allowed, s)."""
    lines = ["| formulation | latency (s) | margin | violations (perceived) | violations (true) | "
             "lowest margin 1 - E/E_allowed (true) | task time (s) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["task_time_s"] > STALLED_S:
            time = "stalled (the path barely moved)"
        else:
            time = f"{r['task_time_s']:.2f}" + (" (unfinished, extrapolated)" if r["task_unfinished"] else "")
        lines.append(f"| {r['formulation']} | {r['latency_s']:.2f} | {'on' if r['margin'] else 'off'} | "
                     f"{r['energy_violations']} | {r['energy_violations_true']} | "
                     f"{r['energy_margin_min']:.3f} | {time} |")
    return "\n".join(lines) + "\n"


def latency_figure(rows: Sequence[dict], path: Path) -> None:
    """Save violations against the true human and task time against latency, margin off (dashed) and on (solid)."""
    import matplotlib.pyplot as plt

    from mpc_mass.style import formulation_colors, save_figure, style_axes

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
            ax_v.plot(x, [r["energy_violations_true"] for r in cell], **style)
            ax_t.plot(x, [r["task_time_s"] if r["task_time_s"] <= STALLED_S else math.nan for r in cell], **style)
    ax_v.set(xlabel="sensor latency (s)", ylabel="ticks with E > E_allowed (true human)")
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


__all__ = ["COLUMNS", "FORMULATIONS", "LATENCIES_S", "latency_scenario", "latency_study", "latency_table",
           "write_latency_study"]
