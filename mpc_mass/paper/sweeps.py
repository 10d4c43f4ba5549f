"""The sweeps part of `paper/results.md`: the committed sweeps and tunings under `paper/sweeps/`, as tables and values.

`mpc-mass paper --sweeps DIR [DIR ...]` imports finished sweep folders (`mpc-mass sweep`'s output: `sweep.json`,
`summary.csv`, `summary.parquet`, `stats.csv`, `figures/*.png`) and tune folders (`mpc-mass tune`'s `tune.json`)
into `paper/sweeps/<name>/`, then rewrites the part of results.md between `BEGIN` and `END` and the `sweep_*` /
`tune_*` keys of its json block, without rerunning the comparison; a full `mpc-mass paper` writes the same part
from whatever `paper/sweeps/` holds. The per-tick logs (`cells/`) stay behind: they are not needed for the
statistics, and `tests/test_paper_sweeps.py` reruns a few committed cells to check they still come out the same.

Values (units by suffix, read by `mpc_mass.paper.results.key_units`): a sweep's as `mpc_mass.paper.sweep_report`
names them; a tuning's `tune_<formulation>_{train,test,untuned_train,untuned_test}_score_<unit>` (its metric's
unit: kg for m_u_mean, s for task_time_s),
`tune_<formulation>_test_gain_pct` (100 (untuned − tuned)/untuned on the test humans) and the chosen values
`tune_<formulation>_<key>` (bare numbers).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from mpc_mass.episode.logs import write_atomic
from mpc_mass.paper.parts import markers, with_part

BEGIN, END = markers("sweeps")
SWEEP_FILES = ("sweep.json", "summary.csv", "summary.parquet", "stats.csv")
# `mpc-mass clairvoyant --sweep`, `mpc-mass walk-bound --sweep`, `mpc-mass path-bound --sweep`
OPTIONAL_FILES = ("clairvoyant.csv", "walk_bound.csv", "path_bound.csv")
FIGURES = ("box.png", "cdf.png", "forest.png")
TUNE_FILE = "tune.json"
# when the robot and safety model changed (rotor inertia on, whole-arm SSM+PFL law): older sweeps are flagged
MODEL_CHANGE_UTC = "2026-12-24T00:00:00+00:00"
PREFIXES = ("sweep_", "tune_")  # the json keys this part owns


def sweeps_dir(results_md: Path) -> Path:
    """Return the folder of the committed sweeps for a results.md: `sweeps/` beside it."""
    return Path(results_md).parent / "sweeps"


def import_folder(src: str | Path, dest_root: Path) -> Path:
    """Copy a finished sweep or tune folder's small files into `dest_root/<its name>/`; return that folder.

    A sweep folder is recognised by `sweep.json`, a tune folder by `tune.json`; anything else is a ValueError that
    names the folder and what it lacks.
    """
    src = Path(src)
    if (src / "sweep.json").is_file():
        name = json.loads((src / "sweep.json").read_text(encoding="utf-8"))["sweep"]["name"]
        missing = [f for f in SWEEP_FILES if not (src / f).is_file()]
        if missing:
            raise ValueError(f"{src}: not a finished sweep (no {', '.join(missing)}); run it to the end, or with "
                             "--resume")
        dest = Path(dest_root) / name
        dest.mkdir(parents=True, exist_ok=True)
        for f in SWEEP_FILES + OPTIONAL_FILES:
            if (src / f).is_file():
                shutil.copyfile(src / f, dest / f)
        (dest / "figures").mkdir(exist_ok=True)
        for f in FIGURES:
            if (src / "figures" / f).is_file():
                shutil.copyfile(src / "figures" / f, dest / "figures" / f)
        return dest
    if (src / TUNE_FILE).is_file():
        data = json.loads((src / TUNE_FILE).read_text(encoding="utf-8"))
        dest = Path(dest_root) / data["tune"]["name"]
        dest.mkdir(parents=True, exist_ok=True)
        for record in data["results"].values():  # an absolute path of the machine that ran it says nothing here
            record["tuned_file"] = Path(record["tuned_file"]).name
        write_atomic(dest / TUNE_FILE, json.dumps(data, indent=1, sort_keys=True) + "\n")
        return dest
    raise ValueError(f"{src}: neither a sweep folder (sweep.json) nor a tune folder (tune.json)")


def _slug(text: str) -> str:
    from mpc_mass.paper.sweep_report import slug

    return slug(text)


def metric_unit(metric: str) -> str:
    """Return the unit of a tuning's metric (a summary column's: "kg" for m_u_mean, "s" for task_time_s)."""
    from mpc_mass.episode.columns import get

    return get(metric).unit


def tune_values(data: dict, folder: str | None = None) -> dict[str, float]:
    """Return the json values of a tune.json (scores of `metric` in its unit, the test gain in %, the chosen
    values): keys `tune_<formulation>_…` for a folder named `tune_<formulation>` (or none given), else
    `<folder>_<formulation>_…` (a tune of several formulations, or a second tune of one)."""
    values: dict[str, float] = {}
    for name, r in data["results"].items():
        head = f"tune_{_slug(name)}"
        if folder is not None and folder != head:
            head = f"{_slug(folder)}_{_slug(name)}"
        unit = metric_unit(r["metric"])
        for k in ("train_score", "test_score", "untuned_train_score", "untuned_test_score"):
            if r.get(k) is not None:
                values[f"{head}_{k}_{unit}"] = float(r[k])
        values[f"{head}_test_gain_pct"] = 100.0 * (r["untuned_test_score"] - r["test_score"]) / r[
            "untuned_test_score"]
        values[f"{head}_train_episodes"] = r["train_episodes"]
        values[f"{head}_test_humans"] = len(r["test_seeds"])
        for key, value in r["chosen"].items():
            values[f"{head}_{_slug(key)}"] = float(value)
    return values


def tune_markdown(data: dict, folder: str) -> str:
    """Return a tuning's markdown: the search, its candidates' train scores, and the test of the chosen one."""
    from mpc_mass.paper.results import markdown_table

    lines = []
    for name, r in data["results"].items():
        unit = metric_unit(r["metric"])
        lines += [f"### Tuning `{name}` (`{folder}/{TUNE_FILE}`, file `formulations/{r['tuned_file']}`)", "",
                  f"{r['search']} search (seed {r['search_seed']}) over {', '.join(r['chosen']) or 'nothing'}; "
                  f"{r['train_episodes']} training episodes ({len(r['train_seeds'])} randomised humans, seeds "
                  f"{min(r['train_seeds'])}–{max(r['train_seeds'])}), scored on {len(r['test_seeds'])} held-out "
                  f"humans (seeds {min(r['test_seeds'])}–{max(r['test_seeds'])}); scenarios "
                  f"{', '.join(r['scenarios'])}, episodes of {r['duration_s']:g} s; score: mean `{r['metric']}` "
                  f"({unit}, lower is better). Candidate 0 is the formulation as declared.", ""]
        keys = list(dict.fromkeys([k for c in r["candidates"] for k in c["values"]]))
        body = [[str(i), *[f"{c['values'][k]:.4g}" if k in c["values"] else "declared" for k in keys],
                 f"{c['train_score']:.4f}"] for i, c in enumerate(r["candidates"])]
        lines.append(markdown_table(["candidate", *[f"`{k}`" for k in keys], f"train score [{unit}]"], body,
                                    "l" + "r" * (len(keys) + 1)))
        lines += ["", markdown_table(
            ["", f"train score [{unit}]", f"test score [{unit}]"],
            [["declared", f"{r['untuned_train_score']:.4f}" if r["untuned_train_score"] is not None else "",
              f"{r['untuned_test_score']:.4f}"],
             ["chosen", f"{r['train_score']:.4f}", f"{r['test_score']:.4f}"]], "lrr"), ""]
    return "\n".join(lines)


def sweeps_part(root: Path) -> tuple[str, dict[str, float]]:
    """Return (markdown, json values) of every tune and sweep folder under `root` (empty when there is none)."""
    from mpc_mass.paper.sweep_report import sweep_markdown, sweep_values

    root = Path(root)
    folders = sorted(p for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
    tunes = [p for p in folders if (p / TUNE_FILE).is_file()]
    sweeps = [p for p in folders if (p / "sweep.json").is_file()]
    if not tunes and not sweeps:
        return "", {}
    values: dict[str, float] = {}
    parts = ["## Sweeps over randomised humans (`sweeps/`)", "",
             "Each sweep: every formulation on the same randomised humans (`[human.random]` of the scenario, drawn "
             "from the seed), one episode per (robot, human, formulation); the box, CDF and forest plots are in "
             "each folder's `figures/`. Statistics: `mpc_mass.sweep.stats` (percentile bootstrap of the mean, 2000 "
             "resamples, seed 0; paired differences per human against the sweep's baseline, `fixed` unless its file "
             "names another (each table says which); two-sided Wilcoxon signed-rank test, scipy; win rate: share of "
             "humans with a lower value than under the baseline, a mass or on a path the task time).", "",
             f"**Model caveat.** Every sweep and tune here dated before {MODEL_CHANGE_UTC[:10]} (each says its date "
             "below; a tune without a date predates it) ran the previous robot and safety model: no rotor inertia, "
             "the tool point alone as a candidate contact, a braking credit instead of the speed-and-separation law. "
             "Their numbers are of that model and are not comparable with the tables above until rerun "
             "(`mpc-mass sweep` / `mpc-mass tune` with the same files); the formulations tuned there keep those "
             "settings.", ""]
    for folder in tunes:
        data = json.loads((folder / TUNE_FILE).read_text(encoding="utf-8"))
        parts.append(tune_markdown(data, f"sweeps/{folder.name}"))
        values.update(tune_values(data, folder.name))
    for folder in sweeps:
        parts.append(sweep_markdown(folder).replace("## Sweep", "### Sweep", 1))
        created = json.loads((folder / "sweep.json").read_text(encoding="utf-8")).get("created_utc", "")
        if created < MODEL_CHANGE_UTC:
            parts.append(f"*Run {created[:10] or 'undated'}: the previous model (see the caveat above).*\n")
        parts.append(f"Figures: `sweeps/{folder.name}/figures/` ({', '.join(FIGURES)}).\n")
        values.update(sweep_values(folder))
    return "\n".join(parts) + "\n", values


def with_sweeps(results_text: str, part: str, values: dict[str, float]) -> str:
    """Return a results.md text with its sweeps part replaced by `part` and its json keys by `values`."""
    return with_part(results_text, "sweeps", part, values, PREFIXES)


def write_sweeps(results_md: Path, imports: tuple[str | Path, ...] = ()) -> dict[str, float]:
    """Import `imports` (sweep or tune folders) into `sweeps/` beside `results_md`, rewrite its sweeps part; return
    the part's values."""
    results_md = Path(results_md)
    if not results_md.is_file():
        raise FileNotFoundError(f"{results_md}: no results.md to add the sweeps to; run `mpc-mass paper` first")
    root = sweeps_dir(results_md)
    for src in imports:
        import_folder(src, root)
    part, values = sweeps_part(root)
    write_atomic(results_md, with_sweeps(results_md.read_text(encoding="utf-8"), part, values))
    return values
