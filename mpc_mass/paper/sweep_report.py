"""A sweep folder as a paper section: markdown tables and the flat json values `paper/results.md` records.

`sweep_section(out)` reads `sweep.json`, `summary.parquet` and `stats.csv` of a finished sweep and returns
`{"markdown": ..., "values": {...}}`. Keys (units by suffix, as `mpc_mass.paper.results.key_units` reads them):

- `sweep_<name>_cells`, `sweep_<name>_humans` (distinct seeds), `sweep_<name>_duration_s`;
- per variant and metric: `sweep_<name>_<variant>_<metric>_{median,q25,q75,mean,ci_low,ci_high}_<unit>` (kg for
  the masses, s for a path task's `task_time_s`: `mpc_mass.sweep.stats.UNITS`);
- paired against the sweep's baseline (`fixed` unless its file names another), and against each of
  `SECOND_BASELINES` the sweep holds (recomputed here from the summary rows, not in `stats.csv`):
  `sweep_<name>_<variant>_vs_<baseline>_<metric>_{mean,ci_low,ci_high,median}_<unit>`,
  `..._wilcoxon_p`, `..._win_rate_pct`, `..._n`;
- with a `clairvoyant.csv` (`mpc_mass.bounds.sweep`): `sweep_<name>_<variant>_gap_to_clairvoyant_{mean,ci_low,
  ci_high}_pct` and `..._humans`.

A variant's overrides (`nullspace_gradient[settings.alpha=1.0]`) become `nullspace_gradient_settings_alpha_1_0`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from mpc_mass.bounds.path_sweep import FILE as PATH_FILE
from mpc_mass.bounds.path_sweep import path_stats, read_path_bound
from mpc_mass.bounds.sweep import FILE as CLAIRVOYANT_FILE
from mpc_mass.bounds.sweep import gap_stats, read_clairvoyant
from mpc_mass.bounds.walk_sweep import FILE as WALK_FILE
from mpc_mass.bounds.walk_sweep import read_walk_bound, walk_stats
from mpc_mass.sweep.figures import read_stats, read_summary
from mpc_mass.sweep.stats import METRICS, UNITS, sweep_stats

# no-strategy baselines every variant is also paired against, where swept (the best constant posture, the branch)
SECOND_BASELINES = ("fixed_best", "branch_following")


def slug(text: str) -> str:
    """Return `text` as a json-key fragment: lower case, runs of non-alphanumerics as one underscore."""
    return re.sub(r"[^0-9a-zA-Z]+", "_", text).strip("_").lower()


def with_second_baselines(rows: list[dict], stats: list[dict]) -> list[dict]:
    """Return `stats` (a sweep's `stats.csv` rows) with the paired rows against each of `SECOND_BASELINES` the sweep
    holds and does not already pair against, recomputed from its summary `rows`."""
    primary = {s["baseline"] for s in stats if s["kind"] == "paired_vs_baseline"}
    out = list(stats)
    for second in SECOND_BASELINES:
        if second not in primary and any(r["variant"] == second for r in rows):
            out += [s for s in sweep_stats(rows, second) if s["kind"] == "paired_vs_baseline"]
    return out


def sweep_values(out: str | Path) -> dict[str, float]:
    """Return the flat json values of a sweep folder (kg, s, %, p-values; see the module docstring)."""
    out = Path(out)
    name = slug(json.loads((out / "sweep.json").read_text())["sweep"]["name"])
    rows = read_summary(out)
    stats = with_second_baselines(rows, read_stats(out))
    durations = sorted({r["duration_s"] for r in rows})
    values: dict[str, float] = {f"sweep_{name}_cells": len(rows),
                                f"sweep_{name}_humans": len({r["seed"] for r in rows})}
    if len(durations) == 1:
        values[f"sweep_{name}_duration_s"] = durations[0]
    for variant in sorted({r["variant"] for r in rows if r.get("failed_calls_flag")}):  # flagged: > 5 % failed calls
        values[f"sweep_{name}_{slug(variant)}_flagged_cells"] = sum(
            1 for r in rows if r["variant"] == variant and r.get("failed_calls_flag"))
    for s in stats:
        metric = s["metric"]
        if s["kind"] == "per_variant":
            head = f"sweep_{name}_{slug(s['variant'])}_{metric}"
            for k in ("median", "q25", "q75", "mean", "ci_low", "ci_high"):
                values[f"{head}_{k}_{UNITS[metric]}"] = s[k]
        else:
            head = f"sweep_{name}_{slug(s['variant'])}_vs_{slug(s['baseline'])}_{metric}"
            for k in ("mean", "ci_low", "ci_high", "median"):
                values[f"{head}_{k}_{UNITS[metric]}"] = s[k]
            values[f"{head}_wilcoxon_p"] = s["wilcoxon_p"]
            values[f"{head}_win_rate_pct"] = 100.0 * s["win_rate"]
            values[f"{head}_n"] = s["n"]
    for s in gap_stats(read_clairvoyant(out)):
        head = f"sweep_{name}_{slug(s['variant'])}_gap_to_clairvoyant"
        values.update({f"{head}_mean_pct": s["mean_pct"], f"{head}_ci_low_pct": s["ci_low_pct"],
                       f"{head}_ci_high_pct": s["ci_high_pct"], f"{head}_humans": s["n"]})
    for s in walk_stats(read_walk_bound(out)):
        head = f"sweep_{name}_{slug(s['variant'])}_walk"
        values.update({f"{head}_humans": s["n"], f"{head}_room_mean_pct": s["room_mean_pct"],
                       f"{head}_lowest_mean_m_s": s["lowest_mean_m_s"],
                       **{f"{head}_{k}": s[k] for k in ("gain_mean_pct", "gain_ci_low_pct", "gain_ci_high_pct",
                                                        "share_mean_pct", "share_ci_low_pct", "share_ci_high_pct")}})
    for s in path_stats(read_path_bound(out)):
        head = f"sweep_{name}_{slug(s['variant'])}_path_bound"
        values.update({f"{head}_humans": s["n"], f"{head}_contact_people": s["contact_people"],
                       **{f"{head}_{k}": s[k] for k in ("gain_mean_pct", "bound_mean_pct", "share_pct",
                                                        "share_ci_low_pct", "share_ci_high_pct") if s[k] is not None}})
    return values


def sweep_markdown(out: str | Path) -> str:
    """Return the sweep's markdown section: per-variant and paired tables (kg; a path task's time in s), with the
    sweep's size."""
    from mpc_mass.paper.results import markdown_table

    out = Path(out)
    config = json.loads((out / "sweep.json").read_text())["sweep"]
    rows = read_summary(out)
    stats = with_second_baselines(rows, read_stats(out))
    masses_only = all(s["metric"] in METRICS for s in stats)
    robots = sorted({r["robot"] for r in rows})
    durations = sorted({r["duration_s"] for r in rows})
    lines = [f"## Sweep `{config['name']}` ({len(rows)} episodes)", "",
             f"Robots {', '.join(f'`{r}`' for r in robots)}; scenarios {', '.join(config['scenarios'])};"
             f" {len({r['seed'] for r in rows})} {'randomised humans' if config.get('randomise') else 'seeds'};"
             f" episodes of {', '.join(f'{d:g}' for d in durations)} s. Mean with a bootstrap 95 % CI, "
             f"{'kg' if masses_only else 'kg (task time: s)'}.", ""]
    per = [s for s in stats if s["kind"] == "per_variant"]
    lines.append(markdown_table(
        ["variant", "metric", "n", "median", "IQR", "mean", "95 % CI"],
        [[f"`{s['variant']}`", s["metric"], s["n"], f"{s['median']:.3f}", f"{s['iqr']:.3f}", f"{s['mean']:.3f}",
          f"[{s['ci_low']:.3f}, {s['ci_high']:.3f}]"] for s in per], "llrrrrr"))
    paired_all = [s for s in stats if s["kind"] == "paired_vs_baseline"]
    for baseline in dict.fromkeys(s["baseline"] for s in paired_all):
        paired = [s for s in paired_all if s["baseline"] == baseline]
        lower = "lower mass" if masses_only else "lower mass, shorter task"
        lines += ["", f"Differences paired per human against `{baseline}` (negative: {lower}):", ""]
        lines.append(markdown_table(
            ["variant", "metric", "n", "mean", "95 % CI", "Wilcoxon p", "win rate [%]"],
            [[f"`{s['variant']}`", s["metric"], s["n"], f"{s['mean']:.3f}", f"[{s['ci_low']:.3f}, {s['ci_high']:.3f}]",
              f"{s['wilcoxon_p']:.3g}", f"{100 * s['win_rate']:.0f}"] for s in paired], "llrrrrr"))
    bounds = read_clairvoyant(out)
    gaps = gap_stats(bounds)
    if gaps:
        seeds = {r["seed"] for r in bounds}
        failed = sorted({r["seed"] for r in bounds if not r["bound_success"]})
        note = f" (the bound failed on seed {', '.join(map(str, failed))}: left out)" if failed else ""
        lines += ["", f"Gap to the clairvoyant bound (`{CLAIRVOYANT_FILE}`: the whole episode known, "
                  "`mpc-mass clairvoyant --sweep`), 100 (mean m_u at the bound's knots − bound) / bound, on the first "
                  f"{len(seeds)} humans{note}:", ""]
        lines.append(markdown_table(
            ["variant", "humans", "bound mean [kg]", "gap mean [%]", "95 % CI [%]", "gap median [%]"],
            [[f"`{s['variant']}`", s["n"], f"{s['bound_mean_kg']:.3f}", f"{s['mean_pct']:.1f}",
              f"[{s['ci_low_pct']:.1f}, {s['ci_high_pct']:.1f}]", f"{s['median_pct']:.1f}"] for s in gaps], "lrrrrr"))
    walk = walk_stats(read_walk_bound(out))
    if walk:
        lines += ["", f"Against the walk bound (`{WALK_FILE}`: per human the best constant posture and the best "
                  "posture path within the joint speeds, the end-effector's allowed contact speed; "
                  "`mpc-mass walk-bound --sweep`), each variant's mean allowed speed at its logged masses: its gain "
                  "over the best constant posture, its share of the bound's room, and the episode's lowest allowed "
                  "speed:", ""]
        lines.append(markdown_table(
            ["variant", "humans", "room [%]", "gain mean [%]", "95 % CI [%]", "share of the room [%]", "95 % CI [%]",
             "lowest speed mean [m/s]"],
            [[f"`{s['variant']}`", s["n"], f"{s['room_mean_pct']:.1f}", f"{s['gain_mean_pct']:.1f}",
              f"[{s['gain_ci_low_pct']:.1f}, {s['gain_ci_high_pct']:.1f}]", f"{s['share_mean_pct']:.0f}",
              f"[{s['share_ci_low_pct']:.0f}, {s['share_ci_high_pct']:.0f}]", f"{s['lowest_mean_m_s']:.3f}"]
             for s in walk], "lrrrrrrr"))
    paths = path_stats(read_path_bound(out))
    if paths:
        lines += ["", f"Against the posture-path bound (`{PATH_FILE}`: per human the program's gain of the branches "
                  "switched freely over `fixed_best`'s branch alone; `mpc-mass path-bound --sweep`), each variant's "
                  "task time against the same human's `fixed_best`: its mean gain, the bound's mean gain, and the "
                  "share of the one in the other (the ratio of the means, paired bootstrap CI over the humans):", ""]
        lines.append(markdown_table(
            ["variant", "humans", "gain over fixed_best [%]", "bound's gain [%]", "share of the bound's gain [%]",
             "95 % CI [%]", "humans with a contact violation"],
            [[f"`{s['variant']}`", s["n"], f"{s['gain_mean_pct']:.2f}", f"{s['bound_mean_pct']:.2f}",
              "–" if s["share_pct"] is None else f"{s['share_pct']:.0f}",
              "–" if s["share_pct"] is None else f"[{s['share_ci_low_pct']:.0f}, {s['share_ci_high_pct']:.0f}]",
              s["contact_people"]] for s in paths], "lrrrrrr"))
    return "\n".join(lines) + "\n"


def sweep_section(out: str | Path) -> dict:
    """Return {"markdown": the section's text, "values": its flat json values} of a finished sweep folder."""
    return {"markdown": sweep_markdown(out), "values": sweep_values(out)}
