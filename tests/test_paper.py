"""`write_paper` (fast plan): every file, PNG sizes, results.md's numbers recomputed from the run's own files;
`paper/paper.md`'s quoted numbers against the committed `paper/results.md` (the full run)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest
from matplotlib.image import imread

from mpc_mass import load_robot
from mpc_mass.episode import columns
from mpc_mass.episode.logs import log_path, read_log
from mpc_mass.formulations import formulations_dir, load_formulation
from mpc_mass.paper.build import FAST_DURATION_S, FAST_FORMULATIONS, default_results_md, write_paper
from mpc_mass.paper.parts import without_parts
from mpc_mass.paper.results import (
    SUMMARY_KEYS,
    check_tagged_numbers,
    parse_results_json,
    results_markdown,
    tagged_numbers,
)
from mpc_mass.plots.style import DOUBLE_COLUMN_IN, SINGLE_COLUMN_IN
from mpc_mass.safety import iso15066

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper

ROOT = Path(__file__).resolve().parents[1]
DPI = 300
FIGURE_WIDTHS_IN = {"fig2_seed": DOUBLE_COLUMN_IN, "formulations_mass": DOUBLE_COLUMN_IN, "tradeoff": SINGLE_COLUMN_IN,
                    "allowed_speed": SINGLE_COLUMN_IN, "definitions": SINGLE_COLUMN_IN,
                    **{f"formulation_{n}": SINGLE_COLUMN_IN for n in FAST_FORMULATIONS}}


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "figures"
    result = write_paper(out, fast=True, echo=lambda _: None, keep_logs=True)
    text = result["results_md"].read_text(encoding="utf-8")
    return result, text, parse_results_json(text)


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _column(table: dict[str, np.ndarray] | list[dict], key: str) -> np.ndarray:
    """Return a column of a log's columns (`q_3`: the 4th of q) or of CSV rows, as floats."""
    if isinstance(table, list):
        return np.array([float(r[key]) for r in table])
    if key in table:
        return np.asarray(table[key], dtype=float)
    name, index = key.rsplit("_", 1)
    return np.asarray(table[name][:, int(index)], dtype=float)


def test_every_file_is_written_and_non_empty(paper):
    result, _, _ = paper
    out = result["out"]
    assert result["results_md"] == out.parent / "results.md" == default_results_md(out)
    for stem in FIGURE_WIDTHS_IN:
        for suffix in (".png", ".pdf"):
            path = out / f"{stem}{suffix}"
            assert path.is_file() and path.stat().st_size > 5000, path
        assert (out / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    assert sorted(result["figures"]) == sorted(out / f"{s}{x}" for s in FIGURE_WIDTHS_IN for x in (".png", ".pdf"))
    for name in ("timeseries.csv", "compare/summary.csv", "compare/config.json"):
        assert (out / name).stat().st_size > 0
    assert [r["formulation"] for r in _read_csv(out / "compare" / "summary.csv")] == list(FAST_FORMULATIONS)


def test_the_seed_replay_gif_has_a_frame_per_fifth_of_a_second_at_twice_real_time(paper):
    from PIL import Image

    from mpc_mass.paper.build import FAST_DURATION_S, REPLAY_FILE, REPLAY_FPS, REPLAY_SPEED

    with Image.open(paper[0]["out"] / REPLAY_FILE) as gif:
        frames = gif.n_frames
        frame_interval_ms = gif.info["duration"]  # the GIF header's per-frame display time, not a measured time
    # by hand: 1.5 s of episode at 2x real time and 5 frames/s is 0.75 s of animation, 3.75 frames (first and last)
    expected = FAST_DURATION_S / REPLAY_SPEED * REPLAY_FPS
    assert math.floor(expected) <= frames <= math.ceil(expected) + 1, frames
    assert frame_interval_ms == pytest.approx(1000 / REPLAY_FPS, abs=10)


def test_pngs_are_300_dpi_at_the_paper_widths(paper):
    result, _, _ = paper
    for stem, width_in in FIGURE_WIDTHS_IN.items():
        height, width = imread(result["out"] / f"{stem}.png").shape[:2]
        assert 0.9 * width_in * DPI < width < 1.1 * width_in * DPI, (stem, width)
        assert 0.3 * width < height < 1.5 * width, (stem, height)


def test_results_json_matches_the_runs_summary_csv(paper):
    result, _, values = paper
    rows = _read_csv(result["compare_dir"] / "summary.csv")
    for row in rows:
        name = row["formulation"]
        for column, suffix in SUMMARY_KEYS.items():
            if row.get(column, "") == "":  # a column this run has no value for (path task, clairvoyant): no key
                assert f"{name}_{suffix}" not in values, (name, column)
                continue
            assert values[f"{name}_{suffix}"] == pytest.approx(float(row[column]), rel=1e-12, abs=1e-12), (name, column)
        compute = float(row["generator_time_median_ms"]) + float(row["qp_time_median_ms"])
        assert values[f"{name}_compute_per_tick_ms"] == pytest.approx(compute, rel=1e-12)
        for region in iso15066.body_regions():  # v = 2 F_qs / sqrt(mu K), by hand from the region's data
            r = iso15066.body_region(region)
            for stat in ("max", "mean"):
                m_r = float(row[f"m_u_{stat}"])
                mu = 1.0 / (1.0 / r.effective_mass_kg + 1.0 / m_r)
                v = 2.0 * r.force_quasi_static_N / math.sqrt(mu * r.spring_constant_N_per_m)
                assert values[f"speed_at_{stat}_{region}_{name}_m_s"] == pytest.approx(v, rel=1e-12)
    fixed = next(r for r in rows if r["formulation"] == "fixed")
    assert values["scenario_duration_s"] == pytest.approx(FAST_DURATION_S)
    assert values["scenario_seed"] == int(fixed["seed"])


def test_log_derived_numbers_match_the_logs(paper):
    result, _, values = paper
    logs = {n: read_log(log_path(result["compare_dir"] / "logs", n)).columns for n in FAST_FORMULATIONS}
    base = _column(logs["fixed"], "m_u")
    robot = load_robot("lwr4plus")
    for name, log in logs.items():
        m = _column(log, "m_u")
        instant = np.max(100 * (base - m) / base)
        assert values[f"{name}_m_u_reduction_vs_fixed_instant_max_pct"] == pytest.approx(instant, abs=1e-6)  # 10 digits
        kh, sd = _column(log, "m_u_khatib"), _column(log, "m_u_projected")
        assert np.all(sd >= kh * (1 - 1e-9))  # the seed's definition is never below Khatib's
        assert values[f"definition_{name}_khatib_max_kg"] == pytest.approx(kh.max(), rel=1e-8)
        assert values[f"definition_{name}_projected_mean_kg"] == pytest.approx(sd.mean(), rel=1e-8)
        assert values[f"definition_{name}_ratio_min"] >= 1 - 1e-9
        q = np.stack([_column(log, f"q_{i}") for i in range(robot.nv)], axis=1)
        excess = np.maximum(q - robot.q_max, 0) + np.maximum(robot.q_min - q, 0)
        assert values[f"{name}_joint_limit_excess_max_deg"] == pytest.approx(np.degrees(excess.max()), abs=1e-6)
        if values[f"{name}_joint_limit_violations"] > 0:
            assert values[f"{name}_joint_limit_excess_max_deg"] > 0
    bounds = _read_csv(result["compare_dir"] / "oracle" / "fixed.csv")
    assert values["oracle_lower_min_kg"] == pytest.approx(_column(bounds, "m_u_oracle").min(), rel=1e-9)
    assert values["oracle_worst_max_kg"] == pytest.approx(_column(bounds, "m_u_worst").max(), rel=1e-9)
    assert values["oracle_lower_max_kg"] <= values["fixed_m_u_max_kg"] + 1e-9


def test_markdown_tables_show_the_json_values(paper):
    _, text, values = paper
    for name in FAST_FORMULATIONS:
        row = next(line for line in text.splitlines() if line.startswith(f"| `{name}` | "))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[1:4] == [format(values[f"{name}_m_u_{k}_kg"], ".2f") for k in ("min", "max", "mean")]
    assert "fast (test) run" in text and "Versions: python" in text and "`khatib` definition" in text


def test_tagged_number_checker_finds_wrong_missing_and_untagged_numbers():
    results = "```json\n{\"a_kg\": 2.6149, \"b_pct\": 38.0}\n```"
    assert check_tagged_numbers("m_u reaches **2.61 kg**<!--a_kg--> and **38 %**<!-- b_pct -->.", results) == []
    problems = check_tagged_numbers("**2.62 kg**<!--a_kg--> **1.0**<!--c--> and **4.3 kg** alone", results)
    assert len(problems) == 3 and "2.62" in problems[0] and "'c'" in problems[1] and "4.3 kg" in problems[2]
    assert tagged_numbers("**-1.5 %**<!--x-->") == [("-1.5", "x")]


CRAFTED_RESULTS = "```json\n" + json.dumps({"a_kg": 2.6149, "gain_pct": -1.5, "loss_pct": 1.5, "v_m_s": 0.377,
                                               "t_ms": 83.7, "n_violations": 17.0}) + "\n```"


@pytest.mark.parametrize("text", [
    "**2.61 kg**<!--a_kg--> **−1.5 %**<!--gain_pct--> **-1.5 %**<!--gain_pct--> **+1.5 %**<!--loss_pct-->",
    "**0.377 m/s**<!--v_m_s--> **84 ms**<!--t_ms--> **17**<!--n_violations--> **≈2.6 kg**<!--a_kg-->",
    "**~3 kg**<!--a_kg--> **about 0.38 m/s**<!--v_m_s-->",
])
def test_tagged_number_checker_accepts_right_units_signs_and_roundings(text):
    assert check_tagged_numbers(text, CRAFTED_RESULTS) == []


@pytest.mark.parametrize("text, needle", [
    ("**2.61 g**<!--a_kg-->", "unit 'g'"),  # wrong unit
    ("**2.61 %**<!--a_kg-->", "unit '%'"),
    ("**2.61**<!--a_kg-->", "unit ''"),  # unit missing
    ("**0.377 m**<!--v_m_s-->", "unit 'm'"),
    ("**83.7 s**<!--t_ms-->", "unit 's'"),
    ("**17 kg**<!--n_violations-->", "unit 'kg'"),  # a count has no unit
    ("**−1.5 %**<!--loss_pct-->", "results.md says 1.5"),  # a Unicode minus on a positive value
    ("**1.5 %**<!--gain_pct-->", "results.md says -1.5"),
    ("the loss is **−1.5 %** alone", "without a tag"),  # an untagged number with a Unicode minus
    ("**≈2.7 kg**<!--a_kg-->", "results.md says 2.6149"),  # marked rounded, rounded wrong
    ("**~4 kg**<!--a_kg-->", "i.e. 3"),
    ("**2.6 kg**<!--a_kg--> **2.62 kg**<!--a_kg-->", "i.e. 2.61"),  # rounded up at 2 digits
    ("about **≈ 2.6 kg** alone", "without a tag"),
    ("**roughly two kg**<!--a_kg-->", "no number to check"),  # a tag on a number the check cannot read
])
def test_tagged_number_checker_catches_units_unicode_minus_and_roundings(text, needle):
    problems = check_tagged_numbers(text, CRAFTED_RESULTS)
    assert len(problems) == 1 and needle in problems[0], problems


def test_paper_md_numbers_are_those_of_the_committed_results():
    paper_md, results_md = ROOT / "paper" / "paper.md", ROOT / "paper" / "results.md"
    text, results = paper_md.read_text(encoding="utf-8"), results_md.read_text(encoding="utf-8")
    assert "full run" in results and "fast (test) run" not in results
    tags = tagged_numbers(text)
    assert len(tags) >= 20
    assert check_tagged_numbers(text, results) == []
    assert "{{" not in text
    for target in re.findall(r"\]\((figures/[^)]+)\)", text):  # every figure paper.md shows is committed
        assert (paper_md.parent / target).is_file(), target


def test_committed_results_come_from_the_current_formulation_files():
    """A formulation file changed since the committed full run: rerun `mpc-mass paper`, re-read paper.md's numbers."""
    config = json.loads((ROOT / "paper" / "figures" / "compare" / "config.json").read_text(encoding="utf-8"))
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    for used in config["formulations"]:
        current = load_formulation(formulations_dir() / f"{used['name']}.toml").as_dict()
        current = json.loads(json.dumps(current, default=str))
        without_source = {k: v for k, v in used.items() if k != "source"}
        assert {k: v for k, v in current.items() if k != "source"} == without_source, used["name"]
        assert values[f"{used['name']}_rate_hz"] == used["rate_hz"]


def _committed_results() -> tuple[str, dict, list[str], dict[str, str]]:
    """Return results.md's text, json values, the compare's formulation names (table order, outside the parts: a
    path-only formulation is in the moving part alone) and versions."""
    text = (ROOT / "paper" / "results.md").read_text(encoding="utf-8")
    names = list(dict.fromkeys(re.findall(r"^\| `([a-z_]+)` \|", without_parts(text), re.M)))
    versions = dict(p.split(" ", 1) for p in re.search(r"^Versions: (.*)\.$", text, re.M).group(1).split(", "))
    return text, parse_results_json(text), names, versions


def test_results_md_tables_take_headers_formats_and_keys_from_the_registry(monkeypatch):
    text, values, names, versions = _committed_results()
    kwargs = {"robot": "lwr4plus", "fast": False, "versions": versions, "compare_dir": "figures/compare"}
    table_lines = [line for line in without_parts(text).splitlines() if line.startswith("|")]
    assert [line for line in results_markdown(values, names, **kwargs).splitlines() if line.startswith("|")] \
        == table_lines  # the committed tables, regenerated from their json block
    assert dict(SUMMARY_KEYS) == columns.summary_json_keys()
    changed = dataclasses.replace(columns.REGISTRY["m_u_max"], paper_label="highest m_u [kg]", paper_fmt=".4f")
    monkeypatch.setattr(columns, "REGISTRY", MappingProxyType({**columns.REGISTRY, "m_u_max": changed}))
    regenerated = results_markdown(values, names, **kwargs)
    assert "| formulation | m_u min [kg] | highest m_u [kg] | mean [kg] |" in regenerated
    row = next(line for line in regenerated.splitlines() if line.startswith("| `fixed` | "))
    assert row.split(" | ")[2] == format(values["fixed_m_u_max_kg"], ".4f")


def test_sources_digest_follows_a_simulation_module_but_not_a_reporting_one(tmp_path, monkeypatch):
    import shutil

    import mpc_mass
    from mpc_mass.paper import results as paper_results

    package = Path(mpc_mass.__file__).resolve().parent
    copy = tmp_path / "mpc_mass"
    shutil.copytree(package, copy, symlinks=True, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(paper_results, "__file__", str(copy / "paper" / "results.py"))
    before = paper_results.sources_digest()
    (copy / "plots" / "episode.py").write_text((copy / "plots" / "episode.py").read_text() + "\n# a reporting change\n")
    assert paper_results.sources_digest() == before
    simulate = copy / "episode" / "simulate.py"
    simulate.write_text(simulate.read_text() + "\n# a simulation change\n")
    assert paper_results.sources_digest() != before
