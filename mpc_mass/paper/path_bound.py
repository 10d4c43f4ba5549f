"""The posture-path bound in the paper: the committed `mpc-mass path-bound --json` records under
`paper/path_bound/` (`mpc_mass.bounds.path_dp`), their table on docs/scenarios.md and their part of
`paper/results.md`.

`mpc-mass paper --path-bound [FILE ...]` copies the records given into `paper/path_bound/` (as
`<scenario>_<samples>.json`) and rewrites the part from every record there (nothing is run). Values, per record,
prefix `path_bound_<scenario>_<samples>_`: `branch_s`, `constant_s`, `free_s` (the program's task times on
`fixed_best`'s branch alone, on the best single branch, with the branches switched freely), `gain_pct`
(100 (1 − free / branch)), `branches`, `switches`, `postures` (the setting); for a record with a scored run,
per formulation `<formulation>_task_time_s`, `<formulation>_vs_fixed_best_pct` and `<formulation>_capture_pct`
(absent where the bound gains too little for a share to mean anything, `path_dp.MIN_GAIN_PCT`).
"""

from __future__ import annotations

import json
from pathlib import Path

from mpc_mass.episode.logs import write_atomic
from mpc_mass.paper.parts import import_record, with_part

NAME, PREFIXES = "path-bound", ("path_bound_",)
RECORDS = "paper/path_bound"  # below the repository root


def path_bound_records(folder: Path) -> list[tuple[str, dict]]:
    """Return (file stem, record) of every record in `folder`, by scenario and then grid (samples per segment)."""
    rows = [(p.stem, json.loads(p.read_text(encoding="utf-8"))) for p in Path(folder).glob("*.json")]
    return sorted(rows, key=lambda r: (r[1]["scenario"], r[1]["settings"]["samples"]))


def path_bound_table(root: Path) -> str:
    """Return the Markdown tables of the records below the repository `root` (docs/scenarios.md's block)."""
    return records_table(Path(root) / RECORDS)


def records_table(folder: Path, runs: bool = True) -> str:
    """Return the Markdown table of the records in `folder`, then (`runs`) per record with a scored run (`--run`)
    that run's table: each formulation's task time, its gain over the run's fixed_best and its share of the
    bound's."""
    rows = path_bound_records(folder)
    lines = ["| scenario | samples per segment | postures per curve | branches | fixed_best's branch [s] "
             "| best single branch [s] | switched freely [s] | free vs fixed_best's branch [%] |",
             "| :--- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for _, r in rows:
        lines.append(f"| `{r['scenario']}` | {r['settings']['samples']} | {r['settings']['postures']} "
                     f"| {r['branches']} | {r['branch_s']:.3f} | {r['constant_s']:.3f} | {r['free_s']:.3f} "
                     f"| {r['gain_pct']:.2f} |")
    for scenario in dict.fromkeys(r["scenario"] for _, r in rows) if runs else ():
        scored = [r for _, r in rows if r["scenario"] == scenario and "run" in r]
        if not scored:
            continue
        grids = [r["settings"]["samples"] for r in scored]
        lines += ["", f"`{scenario}`'s comparison (`mpc-mass compare`, the scenario's person; `mpc-mass path-bound "
                  "--run`): each formulation's task time, its gain over the run's `fixed_best` and the share of the "
                  "bound's gain it captures at each grid (none where the bound gains less than a percent):", "",
                  "| formulation | task time [s] | vs fixed_best [%] | "
                  + " | ".join(f"share at {n} samples [%]" for n in grids) + " | contact violation ticks "
                  "| SSM violation ticks |", "| :--- | ---: | ---: | " + "---: | " * len(grids) + "---: | ---: |"]
        for k, f in enumerate(scored[0]["run"]["formulations"]):
            shares = [r["run"]["formulations"][k]["capture_pct"] for r in scored]
            lines.append(f"| `{f['formulation']}` | {f['task_time_s']:.3f} | {f['vs_fixed_best_pct']:.2f} | "
                         + " | ".join("–" if x is None else f"{x:.0f}" for x in shares)
                         + f" | {f['contact_violations']} | {f['ssm_violations']} |")
    return "\n".join(lines)


def path_bound_values(folder: Path) -> dict[str, float]:
    """Return the part's values (module docstring) of every record in `folder`."""
    values = {}
    for stem, r in path_bound_records(folder):
        key = "path_bound_" + stem.replace("-", "_") + "_"
        for name in ("branch_s", "constant_s", "free_s", "gain_pct", "branches", "switches"):
            values[key + name] = r[name]
        values[key + "postures"] = r["settings"]["postures"]
        for f in r.get("run", {}).get("formulations", ()):
            for name in ("task_time_s", "vs_fixed_best_pct", "capture_pct"):
                if f[name] is not None:
                    values[f"{key}{f['formulation']}_{name}"] = f[name]
    return values


def write_path_bound(results_md: Path, imports: tuple[str | Path, ...] = ()) -> dict[str, float]:
    """Import `imports` (records) into `path_bound/` beside `results_md`, rewrite its path-bound part; return the
    part's values."""
    results_md = Path(results_md)
    folder = results_md.parent / "path_bound"
    folder.mkdir(exist_ok=True)
    for src in imports:
        import_record(src, folder, "path-bound", (("gain_pct",), ("free_plan", "branch")))
    values = path_bound_values(folder)
    head = ("## The posture-path bound of the moving scenarios\n\n"
            "Records in `path_bound/` (`mpc-mass path-bound SCENARIO --json FILE [--run RUN_DIR]`, then `mpc-mass "
            "paper --path-bound FILE`; `mpc_mass.bounds.path_dp`): the program's task times on `fixed_best`'s IK "
            "branch alone, on the best single branch and with the branches switched freely, and the gain of the "
            "last over the first; a scored run's formulations with their gain over the run's `fixed_best` and "
            "their share of the bound's gain.\n\n")
    part = head + records_table(folder, runs=False) + "\n" if values else ""
    write_atomic(results_md, with_part(results_md.read_text(encoding="utf-8"), NAME, part, values, PREFIXES))
    return values
