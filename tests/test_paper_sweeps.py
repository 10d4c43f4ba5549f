"""The sweeps part of paper/results.md: its numbers recomputed from the committed rows with numpy and scipy, a few
committed cells rerun by the current code, and the part's rewriting on a hand-made results text."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.paper.results import parse_results_json
from mpc_mass.paper.sweeps import BEGIN, END, import_folder, sweeps_part, with_sweeps

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or rerun committed cells

ROOT = Path(__file__).resolve().parents[1]
RESULTS_MD = ROOT / "paper" / "results.md"
PAPER_MD = ROOT / "paper" / "paper.md"
SWEEPS = ROOT / "paper" / "sweeps"
COMMITTED = sorted(p for p in SWEEPS.glob("*/sweep.json")) if SWEEPS.is_dir() else []
PAPER_SWEEPS = ("lwr4plus", "lwr4plus_cad", "panda")  # the studies the paper quotes
THOUSAND = "paper_1000_lwr4plus"  # the part of paper_1000.toml that was run: lwr4plus, 1000 humans, the current model


def _rows(folder: Path) -> list[dict]:
    with open(folder / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k in ("m_u_mean", "m_u_max"):
            r[k] = float(r[k])
    return rows


def test_the_paper_quotes_the_three_studies_and_the_tuning():
    assert {p.parent.name for p in COMMITTED} >= set(PAPER_SWEEPS)
    assert (SWEEPS / "tune_nullspace_gradient" / "tune.json").is_file()
    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    assert values["sweep_lwr4plus_humans"] >= 100
    variants = {r["variant"] for r in _rows(SWEEPS / "lwr4plus")}
    assert {"fixed", "nullspace_gradient", "nullspace_gradient_tuned", "mpc"} <= variants


@pytest.mark.parametrize("name", PAPER_SWEEPS + (THOUSAND,))
def test_results_md_sweep_numbers_equal_numpy_and_scipy_on_the_committed_rows(name):
    """Medians, means, paired means, win rates and Wilcoxon p-values, recomputed here from summary.csv."""
    from scipy.stats import wilcoxon

    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    rows = _rows(SWEEPS / name)
    fixed = {r["seed"]: r for r in rows if r["variant"] == "fixed"}
    assert values[f"sweep_{name}_humans"] == len(fixed) and values[f"sweep_{name}_cells"] == len(rows)
    checked = 0
    for variant in {r["variant"] for r in rows}:
        sel = [r for r in rows if r["variant"] == variant]
        key = variant.replace("-", "_")
        for metric in ("m_u_mean", "m_u_max"):
            x = np.array([r[metric] for r in sel])
            assert values[f"sweep_{name}_{key}_{metric}_median_kg"] == pytest.approx(np.median(x), rel=1e-12)
            assert values[f"sweep_{name}_{key}_{metric}_mean_kg"] == pytest.approx(x.mean(), rel=1e-12)
            head = f"sweep_{name}_{key}_{metric}"
            low, high = values[f"{head}_ci_low_kg"], values[f"{head}_ci_high_kg"]
            assert low < x.mean() < high
            if variant == "fixed":
                continue
            d = np.array([r[metric] - fixed[r["seed"]][metric] for r in sel])
            head = f"sweep_{name}_{key}_vs_fixed_{metric}"
            assert values[f"{head}_n"] == d.size == len(fixed)
            assert values[f"{head}_mean_kg"] == pytest.approx(d.mean(), rel=1e-9, abs=1e-12)
            assert values[f"{head}_win_rate_pct"] == pytest.approx(100 * np.mean(d < 0))
            if np.any(d != 0):
                assert values[f"{head}_wilcoxon_p"] == pytest.approx(wilcoxon(d).pvalue, rel=1e-9)
            checked += 1
    assert checked == 2 * (len({r["variant"] for r in rows}) - 1) >= 2  # two metrics of every variant but fixed


def test_pick_place_sweep_task_times_equal_numpy_and_scipy():
    """The moving-task sweep (`studies/sweeps/pick_place.toml`): results.md's task-time statistics recomputed from
    summary.csv (paired per person against `fixed`: mean, win rate, Wilcoxon p), its people none of a tuning's. No
    cell is rerun: it ran the previous safety model (the tool point alone, a braking credit, no rotor inertia),
    which the code no longer has; results.md flags it."""
    from scipy.stats import wilcoxon

    from mpc_mass.sweep import load_sweep
    from mpc_mass.sweep.tune import load_tune

    folder = ROOT / "studies" / "sweeps"
    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    rows = _rows(SWEEPS / "pick_place")
    for r in rows:
        r["task_time_s"] = float(r["task_time_s"])
    fixed = {r["seed"]: r for r in rows if r["variant"] == "fixed"}
    assert values["sweep_pick_place_humans"] == len(fixed) == 32 and values["sweep_pick_place_cells"] == len(rows)
    for variant in ("nullspace_gradient_motion", "mpc_path", "mpc_progress"):
        sel = [r for r in rows if r["variant"] == variant]
        t = np.array([r["task_time_s"] for r in sel])
        assert values[f"sweep_pick_place_{variant}_task_time_s_mean_s"] == pytest.approx(t.mean(), rel=1e-12)
        d = np.array([r["task_time_s"] - fixed[r["seed"]]["task_time_s"] for r in sel])
        head = f"sweep_pick_place_{variant}_vs_fixed_task_time_s"
        assert values[f"{head}_mean_s"] == pytest.approx(d.mean(), rel=1e-9) and values[f"{head}_n"] == 32
        assert values[f"{head}_win_rate_pct"] == pytest.approx(100 * np.mean(d < 0))
        assert values[f"{head}_wilcoxon_p"] == pytest.approx(wilcoxon(d).pvalue, rel=1e-9)
        assert values[f"{head}_ci_low_s"] < d.mean() < values[f"{head}_ci_high_s"]
    spec = load_sweep(folder / "pick_place.toml")
    for tune in ("tune_nullspace_gradient_motion", "tune_mpc_path"):
        record = load_tune(folder / f"{tune}.toml")
        assert set(spec.seeds).isdisjoint(set(record.train_seeds) | set(record.test_seeds))
    assert 0 not in spec.seeds  # nor the scored person
    cells = {c.id: c for c in spec.cells()}
    assert {r["cell_id"] for r in rows} == set(cells)


RECORDED = ROOT / "studies" / "recorded"
PFL_SWEEPS = [  # (sweep, its file, its scenarios, its variants)
    ("pick_place_pfl", ROOT / "studies" / "sweeps" / "pick_place_pfl.toml", ("pick-place-pfl",),
     {"fixed_best", "nullspace_gradient_tuned", "iso_constant", "branch_following", "nullspace_progress_tuned"}),
    ("side_pass_pfl", ROOT / "studies" / "sweeps" / "side_pass_pfl.toml", ("side-pass-pfl",),
     {"fixed_best", "nullspace_gradient_motion", "nullspace_gradient", "iso_constant", "nullspace_progress",
      "branch_following", "nullspace_progress_tuned"}),
    ("pfl_cmu", RECORDED / "pfl_cmu.toml",
     ("studies/recorded/pick-place-pfl-cmu07_01.toml", "studies/recorded/pick-place-pfl-cmu02_02.toml"),
     {"fixed_best", "nullspace_gradient_tuned", "iso_constant", "branch_following", "nullspace_progress_tuned"}),
    ("side_pass_pfl_cmu", RECORDED / "side_pass_pfl_cmu.toml",
     ("studies/recorded/side-pass-pfl-cmu07_01.toml", "studies/recorded/side-pass-pfl-cmu02_02.toml"),
     {"fixed_best", "nullspace_gradient_motion", "nullspace_gradient", "iso_constant", "nullspace_progress",
      "branch_following", "nullspace_progress_tuned"}),
]
CLIPS = ("07_01.bvh", "02_02.bvh")  # studies/recorded/README.md: not committed


@pytest.mark.parametrize("name, path, scenarios, variants", PFL_SWEEPS)
def test_the_pfl_sweeps_are_paired_against_fixed_best_and_their_numbers_are_numpy_and_scipys(name, path, scenarios,
                                                                                               variants):
    """The committed rows of a power-and-force-limiting sweep: every person (scenario, seed) has every formulation,
    no touch above the limit, and results.md's and docs/scenarios.md's paired task times (mean, Wilcoxon p, win
    rate) and docs/scenarios.md's violation counts recomputed here from summary.csv; where the sweep file loads (the
    recorded one needs its clips, which are not committed), its rows are the cells of the file as it is now and its
    people are none of a tuning's nor the scored one."""
    from scipy.stats import wilcoxon

    from mpc_mass.paper.docs import baseline_sweep
    from mpc_mass.sweep import load_sweep
    from mpc_mass.sweep.tune import load_tune

    rows = _rows(SWEEPS / name)
    assert {r["scenario"] for r in rows} == {Path(s).stem for s in scenarios}
    people = {(r["scenario"], r["seed"]) for r in rows}
    assert len(people) >= (32 if len(scenarios) == 1 else 20)
    if path.parent != RECORDED or all((RECORDED / "clips" / f).is_file() for f in CLIPS):
        folder = ROOT / "studies" / "sweeps"
        spec = load_sweep(path)
        assert spec.baseline == "fixed_best" and spec.scenarios == scenarios
        assert {r["cell_id"] for r in rows} == {c.id for c in spec.cells()}
        for tune in ("tune_nullspace_gradient_motion", "tune_mpc_path", "tune_side_pass_pfl"):
            record = load_tune(folder / f"{tune}.toml")
            assert set(spec.seeds).isdisjoint(set(record.train_seeds) | set(record.test_seeds))
        assert 0 not in spec.seeds
        if name == "side_pass_pfl":  # docs/scenarios.md: none of the other sweeps' people either
            others = [load_sweep(f) for f in folder.glob("*.toml") if f.stem != name and not f.stem.startswith("tune_")]
            assert others and all(set(spec.seeds).isdisjoint(o.seeds) for o in others)
    if path.parent != RECORDED:  # paper.md: no scripted person touched above the limit (the recorded: its table)
        assert all(float(r["contact_violations"]) == 0 for r in rows)
    assert {r["variant"] for r in rows} == variants
    if name == "side_pass_pfl_cmu":  # docs/scenarios.md: only ISO's model finishes; all touch as many
        assert all(r["task_unfinished"] == "True" for r in rows if r["variant"] != "iso_constant")
        assert len({sum(float(r["contact_violations"]) > 0 for r in rows if r["variant"] == v) for v in variants}) == 1
    base = {(r["scenario"], r["seed"]): float(r["task_time_s"]) for r in rows if r["variant"] == "fixed_best"}
    assert set(base) == people
    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    table = baseline_sweep(name)(ROOT)
    assert table.rstrip() in (ROOT / "docs" / "scenarios.md").read_text(encoding="utf-8")
    for variant in {r["variant"] for r in rows} - {"fixed_best"}:
        d = np.array([float(r["task_time_s"]) - base[(r["scenario"], r["seed"])] for r in rows
                      if r["variant"] == variant])
        assert len(d) == len(base)
        head = f"sweep_{name}_{variant}_vs_fixed_best_task_time_s"
        assert values[f"{head}_mean_s"] == pytest.approx(d.mean(), rel=1e-9) and values[f"{head}_n"] == len(d)
        assert values[f"{head}_win_rate_pct"] == pytest.approx(100 * np.mean(d < 0))
        assert values[f"{head}_wilcoxon_p"] == pytest.approx(wilcoxon(d).pvalue, rel=1e-9)
        assert values[f"{head}_ci_low_s"] <= d.mean() <= values[f"{head}_ci_high_s"]
        assert f"| `{variant}` | {len(d)} | {d.mean():.3f} |" in table
    follow = {(r["scenario"], r["seed"]): float(r["task_time_s"]) for r in rows if r["variant"] == "branch_following"}
    for variant in ({r["variant"] for r in rows} - {"branch_following"}) if follow else ():  # the second baseline
        d = np.array([float(r["task_time_s"]) - follow[(r["scenario"], r["seed"])] for r in rows
                      if r["variant"] == variant])
        head = f"sweep_{name}_{variant}_vs_branch_following_task_time_s"
        assert len(d) == len(follow) and values[f"{head}_mean_s"] == pytest.approx(d.mean(), rel=1e-9)
        assert values[f"{head}_win_rate_pct"] == pytest.approx(100 * np.mean(d < 0))
        assert values[f"{head}_ci_low_s"] <= d.mean() <= values[f"{head}_ci_high_s"]
        if np.any(d != 0):
            assert values[f"{head}_wilcoxon_p"] == pytest.approx(wilcoxon(d).pvalue, rel=1e-9)
    for variant in {r["variant"] for r in rows}:  # the violations table beside it, recounted from summary.csv
        mine = [r for r in rows if r["variant"] == variant]
        ssm = np.array([float(r["ssm_violations"]) for r in mine])
        touched = int(np.sum(np.array([float(r["contact_violations"]) for r in mine]) > 0))
        mean_time = np.mean([float(r["task_time_s"]) for r in mine])
        row = f"| `{variant}` | {len(mine)} | {mean_time:.3f} | {touched} | {int(np.sum(ssm > 0))} | {int(ssm.max())} |"
        assert row in table, variant
        if variant == "iso_constant" and path.parent != RECORDED:  # paper.md: all close faster than allowed
            assert np.all(ssm > 0)


@pytest.mark.parametrize("name", ["lwr4plus", "panda"])
def test_committed_cells_are_the_shipped_sweep_files_and_rerun_to_the_same_masses(name, tmp_path):
    """The committed rows are cells of `studies/sweeps/<name>.toml` as it is now (ids hash the resolved
    formulations), and the current code (rotor inertia on, the model they ran) reruns one `fixed`, one gradient and
    one `mpc` cell to the committed masses (a second run)."""
    from mpc_mass.sweep import load_sweep
    from mpc_mass.sweep.cell import run_cell

    rows = _rows(SWEEPS / name)
    cells = {c.id: c for c in load_sweep(ROOT / "studies" / "sweeps" / f"{name}.toml").cells()}
    assert {r["cell_id"] for r in rows} == set(cells)
    short = [r for r in rows if r["variant"] in ("fixed", "nullspace_gradient", "mpc") and r["seed"] == "7"]
    assert len(short) == 3
    for r in short:
        again = run_cell(cells[r["cell_id"]], str(tmp_path))
        for metric in ("m_u_mean", "m_u_max"):
            assert again[metric] == pytest.approx(r[metric], rel=1e-9), (r["variant"], metric)


def test_what_paper_md_says_of_the_thousand_humans_in_words():
    """Section 8: neither gradient raises a human's maximum over `fixed`'s, and where one does not lower it the two
    tie exactly (the same humans for both); both lower every human's mean, the tuned one below the seed's."""
    rows = _rows(SWEEPS / THOUSAND)
    by = {v: {r["seed"]: r for r in rows if r["variant"] == v}
          for v in ("fixed", "nullspace_gradient", "nullspace_gradient_tuned")}
    fixed, ties = by["fixed"], []
    for variant in ("nullspace_gradient", "nullspace_gradient_tuned"):
        grad = by[variant]
        d_max = np.array([grad[s]["m_u_max"] - fixed[s]["m_u_max"] for s in sorted(fixed)])
        d_mean = np.array([grad[s]["m_u_mean"] - fixed[s]["m_u_mean"] for s in sorted(fixed)])
        assert len(grad) == 1000 and np.all(d_max <= 0.0) and np.all(d_mean < 0.0), variant
        assert 0 < np.sum(d_max == 0.0) == 1000 - np.sum(d_max < 0.0)
        ties.append(d_max == 0.0)
    assert np.array_equal(*ties)
    tuned, seed = by["nullspace_gradient_tuned"], by["nullspace_gradient"]
    assert all(tuned[s]["m_u_mean"] < seed[s]["m_u_mean"] for s in fixed)
    text = PAPER_MD.read_text(encoding="utf-8").replace("\n", " ")
    assert "for the others the maximum is the starting posture's and ties exactly" in text
    assert "lower than the seed's gradient for every human" in text and "the same ties" in text


@pytest.mark.slow
def test_the_thousand_people_are_cells_of_paper_1000_and_rerun_to_the_same_masses(tmp_path):
    """The 1000-person rows are cells of `paper_1000_lwr4plus.toml`, and but for `fixed_best` (which the full file
    does not hold) of `paper_1000.toml` (same ids, so a --resume with the full file reuses them), one per
    (formulation, seed) for seeds 0-999, and the current code (the current model: rotor inertia on) reruns a
    `fixed`, a gradient and a `fixed_best` cell to the committed masses."""
    from mpc_mass.sweep import load_sweep
    from mpc_mass.sweep.cell import run_cell

    rows = _rows(SWEEPS / THOUSAND)
    part = {c.id: c for c in load_sweep(ROOT / "studies" / "sweeps" / f"{THOUSAND}.toml").cells()}
    full = {c.id for c in load_sweep(ROOT / "studies" / "sweeps" / "paper_1000.toml").cells()}
    assert {r["cell_id"] for r in rows} == set(part)
    assert {r["cell_id"] for r in rows if r["variant"] != "fixed_best"} <= full
    for variant in ("fixed", "nullspace_gradient", "nullspace_gradient_tuned", "fixed_best"):
        assert sorted(int(r["seed"]) for r in rows if r["variant"] == variant) == list(range(1000))
    created = json.loads((SWEEPS / THOUSAND / "sweep.json").read_text(encoding="utf-8"))["created_utc"]
    assert created >= "2026-12-24"  # after the model change (rotor inertia, whole-arm law)
    for r in (r for r in rows if r["seed"] == "7"):
        again = run_cell(part[r["cell_id"]], str(tmp_path))
        for metric in ("m_u_mean", "m_u_max"):
            assert again[metric] == pytest.approx(r[metric], rel=1e-9), (r["variant"], metric)


THOUSAND_MPC = "paper_1000_lwr4plus_mpc"  # the IPOPT MPC on the same 1000 people, paired against fixed_best


@pytest.mark.slow
def test_the_mpc_over_a_thousand_people_is_paired_against_fixed_best_and_its_fixed_best_reran_the_same(tmp_path):
    """`paper_1000_lwr4plus_mpc.toml`'s rows: its `mpc` cells are `paper_1000.toml`'s, its `fixed_best` cells are
    `paper_1000_lwr4plus.toml`'s and, run again hours later in another folder (a second run), came out with the
    committed masses to rounding; each MPC's paired mean, win rate and Wilcoxon p against `fixed_best` and its
    flagged count in results.md recomputed here, and a cell of each rerun by the current code to its masses."""
    from scipy.stats import wilcoxon

    from mpc_mass.sweep import load_sweep
    from mpc_mass.sweep.cell import run_cell

    rows = _rows(SWEEPS / THOUSAND_MPC)
    spec = load_sweep(ROOT / "studies" / "sweeps" / f"{THOUSAND_MPC}.toml")
    assert spec.baseline == "fixed_best"
    part = {c.id: c for c in spec.cells()}
    full = {c.id for c in load_sweep(ROOT / "studies" / "sweeps" / "paper_1000.toml").cells()}
    assert {r["cell_id"] for r in rows} == set(part)
    by = {v: {r["seed"]: r for r in rows if r["variant"] == v} for v in ("fixed_best", "mpc", "mpc_rti_fast")}
    best = by["fixed_best"]
    assert all(sorted(int(s) for s in seeds) == list(range(1000)) for seeds in by.values())
    assert {r["cell_id"] for r in by["mpc"].values()} <= full
    earlier = {r["cell_id"]: r for r in _rows(SWEEPS / THOUSAND) if r["variant"] == "fixed_best"}
    for r in best.values():  # the tick computed differently since (one compiled call): the same to rounding
        for metric in ("m_u_mean", "m_u_max"):
            assert r[metric] == pytest.approx(earlier[r["cell_id"]][metric], rel=1e-12, abs=0.0)
    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    assert values[f"sweep_{THOUSAND_MPC}_humans"] == 1000 and values[f"sweep_{THOUSAND_MPC}_cells"] == 3000
    with open(SWEEPS / THOUSAND_MPC / "summary.csv", newline="") as fh:
        flags = {(r["variant"], r["seed"]): r["failed_calls_flag"] == "True" for r in csv.DictReader(fh)}
    for variant in ("mpc", "mpc_rti_fast"):
        mpc = by[variant]
        for metric in ("m_u_mean", "m_u_max"):
            d = np.array([mpc[s][metric] - best[s][metric] for s in sorted(mpc)])
            head = f"sweep_{THOUSAND_MPC}_{variant}_vs_fixed_best_{metric}"
            assert values[f"{head}_n"] == 1000
            assert values[f"{head}_mean_kg"] == pytest.approx(d.mean(), rel=1e-9, abs=1e-12)
            assert values[f"{head}_win_rate_pct"] == pytest.approx(100 * np.mean(d < 0))
            assert values[f"{head}_wilcoxon_p"] == pytest.approx(wilcoxon(d).pvalue, rel=1e-9)
            assert values[f"{head}_ci_low_kg"] < d.mean() < values[f"{head}_ci_high_kg"]
        flagged = sum(flags[(variant, s)] for s in mpc)  # no key when none is flagged
        if variant == "mpc":  # ρ_q at m_u's minima: a flagged episode is one with a failed solve, most with one
            assert all(r["generator_calls"] == "12" for r in mpc.values())
            assert all((int(r["mpc_failures"]) > 0) == flags[("mpc", s)] for s, r in mpc.items())
            assert sum(r["mpc_failures"] == "1" for r in mpc.values()) > flagged / 2
            fixed = np.median([r["m_u_mean"] for r in _rows(SWEEPS / THOUSAND) if r["variant"] == "fixed"])
            assert np.median([r["m_u_mean"] for r in mpc.values()]) < fixed - 2.0  # it leaves the start posture
        assert values.get(f"sweep_{THOUSAND_MPC}_{variant}_flagged_cells", 0) == flagged
        r = mpc["7"]
        again = run_cell(part[r["cell_id"]], str(tmp_path))
        for metric in ("m_u_mean", "m_u_max"):
            assert again[metric] == pytest.approx(r[metric], rel=1e-9), (variant, metric)


@pytest.mark.parametrize("tune, formulation, tuned", [
    ("tune_nullspace_gradient", "nullspace_gradient", "nullspace_gradient_tuned"),
    ("tune_side_pass_pfl", "nullspace_progress", "nullspace_progress_tuned"),
])
def test_a_shipped_tuned_file_holds_its_tuning_records_choice_the_best_training_candidate(tune, formulation, tuned):
    """The shipped tuned file's values are the record's chosen ones, the candidate with the best training score; its
    training and test people are disjoint."""
    from mpc_mass.formulations import load_formulation

    record = json.loads((SWEEPS / tune / "tune.json").read_text(encoding="utf-8"))["results"][formulation]
    f = load_formulation(tuned)
    for key, value in record["chosen"].items():
        section, field = key.split(".")
        got = getattr(f.settings, field) if section == "settings" else f.qp_overrides[field]
        assert got == pytest.approx(value, rel=1e-12), key
    best = min(record["candidates"], key=lambda c: c["train_score"])
    assert best["values"] == record["chosen"] and best["train_score"] == record["train_score"]
    assert set(record["train_seeds"]).isdisjoint(record["test_seeds"]) and 0 not in record["test_seeds"]


def test_the_tuned_gradients_humans_are_none_of_the_hold_sweeps():
    """The seed gradient's tuning people (its file's values are checked above) are held out of every hold sweep."""
    from mpc_mass.sweep import load_sweep

    record = json.loads((SWEEPS / "tune_nullspace_gradient" / "tune.json").read_text(encoding="utf-8"))
    record = record["results"]["nullspace_gradient"]
    seeds = set(record["train_seeds"]) | set(record["test_seeds"])
    for name in PAPER_SWEEPS + (THOUSAND,):
        assert seeds.isdisjoint(load_sweep(ROOT / "studies" / "sweeps" / f"{name}.toml").seeds)


RESULTS_TEXT = """# Results

## Compute time

| a | b |

## All numbers

```json
{
 "fixed_m_u_max_kg": 2.5,
 "sweep_old_cells": 3
}
```
"""


def test_with_sweeps_puts_the_part_before_the_numbers_and_replaces_it_on_a_second_call():
    first = with_sweeps(RESULTS_TEXT, "## Sweeps\n\nA\n", {"sweep_x_cells": 8, "tune_y_test_gain_pct": 1.5})
    assert first.index(BEGIN) < first.index("## Sweeps") < first.index(END) < first.index("## All numbers")
    assert parse_results_json(first) == {"fixed_m_u_max_kg": 2.5, "sweep_x_cells": 8, "tune_y_test_gain_pct": 1.5}
    second = with_sweeps(first, "## Sweeps\n\nB\n", {"sweep_x_cells": 9})
    assert second.count(BEGIN) == 1 and "\nA\n" not in second and "\nB\n" in second
    assert parse_results_json(second) == {"fixed_m_u_max_kg": 2.5, "sweep_x_cells": 9}
    assert with_sweeps(second, "", {}) .count(BEGIN) == 0  # no sweeps: no part, no sweep keys
    assert second.startswith("# Results\n\n## Compute time\n\n| a | b |\n")


def test_import_refuses_a_folder_that_is_neither_a_sweep_nor_a_tuning(tmp_path):
    with pytest.raises(ValueError, match="neither a sweep folder"):
        import_folder(tmp_path, tmp_path / "dest")
    (tmp_path / "sweep.json").write_text(json.dumps({"sweep": {"name": "half"}}))
    with pytest.raises(ValueError, match="not a finished sweep.*summary.csv"):
        import_folder(tmp_path, tmp_path / "dest")


def test_results_md_sweeps_part_is_what_the_committed_folders_give():
    part, values = sweeps_part(SWEEPS)
    text = RESULTS_MD.read_text(encoding="utf-8")
    assert part and part.rstrip() in text
    recorded = parse_results_json(text)
    assert {k: recorded[k] for k in values} == values


def test_what_paper_md_says_of_the_lwr4plus_sweep_in_words():
    """Section 8: every Wilcoxon p of lwr4plus's paired differences is below 1e-6, and the humans whose maximum a
    gradient does not lower tie with `fixed` exactly (the maximum at t = 0)."""
    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    ps = [v for k, v in values.items() if k.startswith("sweep_lwr4plus_") and not k.startswith("sweep_lwr4plus_cad_")
          and k.endswith("_wilcoxon_p")]
    assert len(ps) >= 6 and max(ps) < 1e-6
    rows = _rows(SWEEPS / "lwr4plus")
    fixed = {r["seed"]: r for r in rows if r["variant"] == "fixed"}
    for variant in ("nullspace_gradient", "nullspace_gradient_tuned"):
        d = np.array([r["m_u_max"] - fixed[r["seed"]]["m_u_max"] for r in rows if r["variant"] == variant])
        assert np.all(d <= 0.0) and np.all((d < 0) | (d == 0))
        first = [r for r in rows if r["variant"] == variant and r["m_u_max"] == fixed[r["seed"]]["m_u_max"]]
        assert len(first) == np.sum(d == 0)


def test_what_paper_md_says_of_the_mpc_on_panda_and_of_the_cad_inertias():
    """Section 8: the IPOPT MPC is flagged (> 5 % failed solves) in 3 of the 20 Panda episodes, 1 of the 20 CAD ones
    and 19 of the 100 `lwr4plus` ones, a flag being one failed solve of 12 or more, most flagged episodes with one;
    with the rotors the CAD model's masses are about 70 % of the ISIR model's (median mean m_u under `fixed`)."""
    for name, n, flagged in (("panda", 20, 3), ("lwr4plus_cad", 20, 1), ("lwr4plus", 100, 19)):
        with open(SWEEPS / name / "summary.csv", newline="") as fh:
            mpc = [r for r in csv.DictReader(fh) if r["variant"] == "mpc"]
        assert len(mpc) == n and sum(r["failed_calls_flag"] == "True" for r in mpc) == flagged
        assert all(int(r["generator_calls"]) == 12 for r in mpc)
        assert all((float(r["failed_calls_pct"]) > 5) == (r["failed_calls_flag"] == "True") for r in mpc)
        assert all((int(r["mpc_failures"]) > 0) == (r["failed_calls_flag"] == "True") for r in mpc)
        flagged_rows = [r for r in mpc if r["failed_calls_flag"] == "True"]
        assert sum(r["mpc_failures"] == "1" for r in flagged_rows) > len(flagged_rows) / 2
    paper = " ".join((ROOT / "paper" / "paper.md").read_text(encoding="utf-8").split())
    assert ("in **3**<!--sweep_panda_mpc_flagged_cells--> of the **20**<!--sweep_panda_humans--> Panda episodes, in"
            " **1**<!--sweep_lwr4plus_cad_mpc_flagged_cells--> of the **20**<!--sweep_lwr4plus_cad_humans--> CAD ones"
            " and in **19**<!--sweep_lwr4plus_mpc_flagged_cells--> of the **100**<!--sweep_lwr4plus_humans-->"
            " `lwr4plus` ones, most of them with one failed solve of the 12") in paper
    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    assert (values["sweep_panda_mpc_flagged_cells"], values["sweep_lwr4plus_cad_mpc_flagged_cells"],
            values["sweep_lwr4plus_mpc_flagged_cells"]) == (3, 1, 19)
    ratio = values["sweep_lwr4plus_cad_fixed_m_u_mean_median_kg"] / values["sweep_lwr4plus_fixed_m_u_mean_median_kg"]
    assert 0.6 < ratio < 0.8


HOLD_VS_FIXED_BEST = ("paper_1000_lwr4plus", "xarm7_circle")  # hold sweeps with the best constant posture swept


@pytest.mark.parametrize("name", HOLD_VS_FIXED_BEST)
def test_hold_sweeps_pair_every_variant_against_fixed_best_as_numpy_and_scipy_do(name):
    """results.md's differences paired per human against `fixed_best` (the mass metrics: mean, win rate, Wilcoxon
    p), recomputed from the committed summary.csv; every human has every variant; the sweep's cells are its file's."""
    from scipy.stats import wilcoxon

    from mpc_mass.sweep import load_sweep

    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    rows = _rows(SWEEPS / name)
    spec = load_sweep(ROOT / "studies" / "sweeps" / f"{name}.toml")
    assert {r["cell_id"] for r in rows} == {c.id for c in spec.cells()}
    best = {r["seed"]: r for r in rows if r["variant"] == "fixed_best"}
    variants = {r["variant"] for r in rows} - {"fixed_best"}
    assert best and variants
    for variant in variants:
        sel = [r for r in rows if r["variant"] == variant]
        assert {r["seed"] for r in sel} == set(best)
        for metric in ("m_u_mean", "m_u_max"):
            d = np.array([r[metric] - best[r["seed"]][metric] for r in sel])
            head = f"sweep_{name}_{variant}_vs_fixed_best_{metric}"
            assert values[f"{head}_n"] == d.size
            assert values[f"{head}_mean_kg"] == pytest.approx(d.mean(), rel=1e-9, abs=1e-12)
            assert values[f"{head}_win_rate_pct"] == pytest.approx(100 * np.mean(d < 0))
            assert values[f"{head}_wilcoxon_p"] == pytest.approx(wilcoxon(d).pvalue, rel=1e-9)


def test_the_xarm7_sweeps_walk_bound_table_is_numpys_and_its_bounds_rerun():
    """results.md's walk-bound values of the xarm7 sweep: the means of the committed walk_bound.csv (numpy), and one
    human's bound (best constant, posture path) computed again on the scenario rebuilt from the seed."""
    from mpc_mass.bounds.walk_bound import walk_bound
    from mpc_mass.bounds.walk_sweep import read_walk_bound
    from mpc_mass.episode.randomise import randomised
    from mpc_mass.episode.scenarios import get_scenario

    values = parse_results_json(RESULTS_MD.read_text(encoding="utf-8"))
    rows = read_walk_bound(SWEEPS / "xarm7_circle")
    assert len(rows) == 64 and len({r["seed"] for r in rows}) == 16
    for variant in {r["variant"] for r in rows}:
        sel = [r for r in rows if r["variant"] == variant]
        head = f"sweep_xarm7_circle_{variant}_walk"
        assert values[f"{head}_gain_mean_pct"] == pytest.approx(np.mean([r["vs_constant_pct"] for r in sel]))
        assert values[f"{head}_share_mean_pct"] == pytest.approx(np.mean([r["share_of_room_pct"] for r in sel]))
        assert values[f"{head}_lowest_mean_m_s"] == pytest.approx(np.mean([r["lowest_speed_m_s"] for r in sel]))
    first = rows[0]
    scenario, _ = randomised(get_scenario("xarm7-circle").with_overrides(duration_s=first["duration_s"],
                                                                          seed=first["seed"]))
    bound = walk_bound(scenario, postures=120)
    assert bound.constant_mean == pytest.approx(first["constant_mean_m_s"], rel=1e-12)
    assert bound.tracking_mean == pytest.approx(first["tracking_mean_m_s"], rel=1e-12)
