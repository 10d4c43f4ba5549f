"""The documentation's generated text: marked blocks of README.md, docs/*.md and paper/README.md, rendered from
the committed files they quote, and the benchmark page (`docs/benchmarks.md`, `mpc_mass.paper.bench_page`).

A block is a begin and an end marker on lines of their own, `<!-- table:NAME:begin -->` … `<!-- table:NAME:end -->`
(or `text:NAME` for sentences), around the markdown `FRAGMENTS[NAME](root)` returns; `render_blocks` rewrites every
block of a text. The numbers of the hand-written prose are tagged `**2.61 kg**<!--fixed_m_u_max_kg-->` with a key of
`paper/results.md`'s json block (`mpc_mass.paper.results.check_tagged_numbers`). tests/test_docs.py checks both, and
that no other number is left in the prose.

`python -m mpc_mass.paper.docs [ROOT]` rewrites the blocks and the benchmark page of a checkout in place (after a
new `mpc-mass paper`, `bench all` or sweep); `--check` lists the files that are out of date instead.
"""

from __future__ import annotations

import csv
import json
import re
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from types import MappingProxyType

from mpc_mass.paper.path_bound import path_bound_table
from mpc_mass.paper.results import markdown_table
from mpc_mass.paper.walk_bound import walk_bound_table

BLOCK_PATTERN = re.compile(r"<!-- (table|text):([A-Za-z0-9_-]+):begin -->\n(.*?)<!-- \1:\2:end -->", re.DOTALL)
PAGES = ("README.md", "docs/*.md", "paper/README.md")  # the pages whose blocks are generated (globs below the root)
BENCH_JSON, BENCH_PAGE = "paper/bench.json", "docs/benchmarks.md"
BENCH_COUNTS_JSON = "paper/bench_counts.json"  # `mpc-mass bench counts --json --out` (optional)
COMPARE_RUN = "paper/figures/compare"  # the committed `mpc-mass paper` comparison
MOVING_RUNS = MappingProxyType({"pick-place": "paper/figures/moving", "pick-place-panda":
                                "paper/figures/moving-pick-place-panda",
                                "pick-place-walk": "paper/figures/moving-pick-place-walk",
                                "pick-place-pfl": "paper/figures/moving-pick-place-pfl",
                                "side-pass-pfl": "paper/figures/moving-side-pass-pfl"})
TUNINGS = ("tune_nullspace_gradient", "tune_nullspace_gradient_motion", "tune_mpc_path",
           "tune_side_pass_pfl")  # under paper/sweeps/
# Measured on this project's 2-core development machine (AMD EPYC, shared). tests/test_docs.py re-measures the first
# two where it can: the running virtual environment's size, and the log of a short compare run.
ENVIRONMENT_GB = 2.4  # `du -sh .venv` after the quickstart's install (with the dev extra)
LOG_BYTES_PER_TICK = 650  # bytes of a compare log (`logs/<formulation>.parquet`) per simulated control tick
# `pytest -n 2` here: 12 min 33 s on 2026-12-24 with a warm compile cache (16-20 min before); an empty one adds it
SUITE_MINUTES = (12, 18)
CORES = 2  # the machine the estimates are for (`mpc_mass.estimate.expected_duration_s` with this many workers)
MOVING_TARGET_PCT = 5.0  # the moving-task issue's goal: this much faster than `fixed`, no energy violation


def _value(text: str):
    """Return a summary.csv cell as `mpc-mass compare` has it in memory: bool, int, float or the text."""
    if text in ("True", "False"):
        return text == "True"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def read_summary(folder: Path) -> list[dict]:
    """Return the rows of `folder/summary.csv`, cells typed as `mpc-mass compare` prints them."""
    with open(Path(folder) / "summary.csv", newline="") as fh:
        return [{k: _value(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def by_name(rows: list[dict]) -> dict[str, dict]:
    """Return summary rows keyed by formulation."""
    return {r["formulation"]: r for r in rows}


def _num(x) -> float:
    return float(x) if x not in ("", None) else float("nan")


def _names(names: list[str]) -> str:
    """Return `a`, `b` and `c`."""
    quoted = [f"`{n}`" for n in names]
    return quoted[0] if len(quoted) == 1 else ", ".join(quoted[:-1]) + " and " + quoted[-1]


# --- the README --------------------------------------------------------------------------------------------------

def _columns_table(names) -> str:
    """Header, summary.csv name, unit and meaning of compare-table columns, from the column registry."""
    from mpc_mass.episode import columns

    body = [[f"`{c.label}`", f"`{c.name}`", c.unit or "–", c.description] for c in map(columns.get, names)]
    marked = [columns.get(n).label for n in names if columns.get(n).mark_best]
    return (markdown_table(["header", "summary.csv column", "unit", "what it is"], body, "llll") + "\n\n"
            f"A `*` marks the lowest value of the columns {', '.join(f'`{m}`' for m in marked)}.")


def compare_columns(root: Path) -> str:
    """The compare table's default columns."""
    from mpc_mass.compare_cli import COMPARE_TABLE

    return _columns_table(COMPARE_TABLE)


def all_columns(root: Path) -> str:
    """Every column `compare --columns all` prints."""
    from mpc_mass.compare_cli import ALL_COLUMNS

    return _columns_table(ALL_COLUMNS)


def _solver(f) -> str:
    """Return what computes a formulation's posture reference, in a few words, from its settings."""
    s, generator = f.settings, f.generator
    if generator == "mpc":
        hessian = getattr(s.solver, "hessian", "")
        return f"{s.solver.solver} ({hessian} Hessian)" if hessian else s.solver.solver
    if generator in ("mpc_reduced", "mpc_progress"):
        return (f"reduced SQP + DAQP, {s.solver.max_iter} iteration" + ("s" if s.solver.max_iter > 1 else "")
                + (f" at most, tol {s.solver.tol:g}" if s.solver.max_iter > 1 else ""))
    if generator == "nullspace_gradient":
        return f"gradient step, α = {s.alpha:.3g}" + (" (normalised)" if s.normalize else "")
    if generator == "nullspace_progress":
        return f"soft-min cap ascent, α = {s.alpha:.3g}"
    if generator == "oracle_tracking":
        return f"multi-start IPOPT, {s.n_starts} starts"
    if generator == "branch_following":
        return f"IK branch, {s.samples} points per segment"
    return "–"


def formulation_names(root: Path) -> str:
    """The shipped formulations: solver, horizon, rate, latency, tasks (from formulations/*.toml)."""
    from mpc_mass.formulations import load_formulation, shipped_formulations

    body = []
    for f in map(load_formulation, shipped_formulations()):
        ocp = getattr(f.settings, "ocp", None)
        horizon = f"{ocp.horizon} × {ocp.dt:g} s" if ocp is not None else "–"
        body.append([f"`{f.name}`", _solver(f), horizon, f"{f.rate_hz:g}", f"{f.latency_s:g}", ", ".join(f.tasks)])
    return markdown_table(["formulation", "solver / step", "horizon N × dt", "rate [Hz]", "latency [s]", "tasks"],
                          body, "lllrrl")


def quickstart_costs(root: Path) -> str:
    """What the quickstart costs: the environment, the main job's estimate and output, the test suite."""
    from mpc_mass.compare import CompareRequest
    from mpc_mass.estimate import expected_duration_s

    default = CompareRequest(workers=CORES)
    n, ticks = len(_applying(default.scenario)), _ticks(default.scenario)
    log_mb = LOG_BYTES_PER_TICK * ticks / 1e6
    return (f"The install takes about {ENVIRONMENT_GB:g} GB (`.venv`). `mpc-mass compare` prints its expected duration "
            f"first (about {expected_duration_s(default) / 60:.0f} min on two quiet cores, scaled by a short "
            "calibration run on your machine, plus the compilation of its solvers on a first run), then a progress "
            "bar per running formulation (on a terminal), a line per finished formulation, the table, and the "
            f"folder it wrote: about {n * log_mb:.0f} MB for its {n} formulations, almost all of it the per-tick "
            f"logs ({log_mb:.1f} MB of Parquet per formulation). The tests take {SUITE_MINUTES[0]} to "
            f"{SUITE_MINUTES[1]} minutes on two cores, longer on a busy machine.")


def _applying(scenario: str) -> list[str]:
    """Return the shipped formulations `compare` runs on a scenario by default."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.formulations import load_formulation, shipped_formulations

    kind = get_scenario(scenario).task.kind
    return [f.name for f in map(load_formulation, shipped_formulations()) if f.applies_to(kind)]


def _ticks(scenario: str) -> int:
    """Return the control ticks of a shipped scenario's episode."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings

    return round(get_scenario(scenario).duration_s / SimSettings().dt)


FIRST_HOUR = (  # (command, what it shows, the request `compare` estimates)
    ("mpc-mass compare --formulations fixed nullspace_gradient --duration 2 --no-oracle --out results/first",
     "the seed's method beside the baseline, on a short episode",
     dict(formulations=("fixed", "nullspace_gradient"), duration_s=2.0, oracle=False)),
    ("mpc-mass compare --formulations fixed nullspace_gradient_motion mpc_path --scenario pick-place --no-oracle"
     " --out results/pick-place",
     "a moving task at the ISO/TS 15066 limit: the task time each posture buys",
     dict(formulations=("fixed", "nullspace_gradient_motion", "mpc_path"), scenario="pick-place", oracle=False)),
)


def first_hour(root: Path) -> str:
    """The first hour's commands with the duration `compare` estimates for each on two cores."""
    from mpc_mass.compare import CompareRequest
    from mpc_mass.estimate import expected_duration_s

    body = []
    for command, what, request in FIRST_HOUR:
        wall = expected_duration_s(CompareRequest(workers=CORES, **request))
        body.append([f"`{command}`", what, f"{wall / 60:.0f} min" if wall > 120 else f"{wall:.0f} s"])
    return markdown_table(["command", "what it shows", "estimate"], body, "llr")


# --- docs/: the committed runs -----------------------------------------------------------------------------------

def compare_table(root: Path) -> str:
    """The committed paper run's table, as `mpc-mass compare` prints it."""
    from mpc_mass.compare_cli import compare_table_text

    rows = read_summary(root / COMPARE_RUN)
    r0 = rows[0]
    head = (f"{r0['robot']} / {r0['scenario']}, {r0['duration_s']:g} s, seed {r0['seed']}, m_u: {r0['definition']} "
            "definition at the end-effector along u")
    return f"```text\n{head}\n\n{compare_table_text(rows)}\n```"


def compare_realtime(root: Path) -> str:
    """Which formulations of the committed run missed their declared latency, and the counts of their generators."""
    rows = read_summary(root / COMPARE_RUN)
    late = [r["formulation"] for r in rows if r["realtime_ok"] is False]
    on_time = len(rows) - len(late)
    from mpc_mass.episode.metrics import REALTIME_MISS_SHARE

    share = f"{100 * REALTIME_MISS_SHARE:g} %"
    late_text = (f"{_names(late)} missed it on more than {share} of their calls, the {on_time} others did not"
                 if late else "every formulation met it")
    caps = [f"`{r['formulation']}` stopped {int(r['mpc_iteration_caps'])} of its {r['generator_calls']} solves at "
            "its iteration cap" for r in rows if _num(r.get("mpc_iteration_caps")) > 0]
    fails = [f"`{r['formulation']}` {int(r['mpc_failures'])}" for r in rows if _num(r.get("mpc_failures")) > 0]
    return (f"Declared latencies in this run (`real time`): {late_text}. "
            + (f"{'; '.join(caps)} (`mpc_iteration_caps`). " if caps else "")
            + (f"Failed MPC solves: {', '.join(fails)}." if fails else "No MPC solve failed."))


MOVING_COLUMNS = (("task time [s]", "task_time_s", ".2f"), ("contact viol", "contact_violations", ".0f"),
                  ("SSM viol", "ssm_violations", ".0f"), ("speed cut [%]", "speed_limited_fraction", "%"),
                  ("at a joint-speed limit [%]", "joint_speed_limit_fraction", "%"),
                  ("path err max [mm]", "path_error_max_mm", ".2f"), ("mean m_u [kg]", "m_u_mean", ".2f"),
                  ("QP fail ticks", "qp_failures", ".0f"))


def _cell(value, fmt: str) -> str:
    """Return a table cell: a share as a percentage with one decimal ("%"), else the format spec's."""
    return f"{100 * _num(value):.1f}" if fmt == "%" else format(_num(value), fmt)


def _faster(r: dict, base: dict | None) -> str:
    """Return how much faster than the row `base` the row `r` is (%), "—" for the row itself or without one."""
    if base is None or r is base:
        return "—"
    return f"{100 * (1 - _num(r['task_time_s']) / _num(base['task_time_s'])):.1f}"


def moving_table(scenario: str) -> Callable[[Path], str]:
    """Return the renderer of a committed moving run's table (`paper/figures/moving*/summary.csv`)."""

    def render(root: Path) -> str:
        rows = read_summary(root / MOVING_RUNS[scenario])
        named = by_name(rows)
        fixed, best = named["fixed"], named.get("fixed_best")
        body = []
        for r in rows:
            capped = _num(r.get("mpc_iteration_caps"))
            calls = f"{int(capped)} of {r['generator_calls']}" if capped == capped else "–"
            body.append([f"`{r['formulation']}`", format(_num(r["task_time_s"]), ".2f"), _faster(r, best),
                         _faster(r, fixed)] + [_cell(r[k], f) for _, k, f in MOVING_COLUMNS[1:]] + [calls])
        header = (["formulation", "task time [s]", "faster than fixed_best [%]", "faster than fixed [%]"]
                  + [h for h, _, _ in MOVING_COLUMNS[1:]])
        unfinished = [r["formulation"] for r in rows if r.get("task_unfinished") is True]
        note = ("\n\nUnfinished within the episode (task time extrapolated): "
                f"{'every formulation' if len(unfinished) == len(rows) else _names(unfinished)}.") if unfinished else ""
        return markdown_table(header + ["solves at the iteration cap"], body) + note

    return render


def moving_target(root: Path) -> str:
    """Whether a minimiser beats the best constant posture (`fixed_best`) on each committed moving run."""
    parts = []
    for scenario in MOVING_RUNS:
        rows = by_name(read_summary(root / MOVING_RUNS[scenario]))
        t_best = _num(rows["fixed_best"]["task_time_s"])
        gains = {n: 100 * (1 - _num(r["task_time_s"]) / t_best) for n, r in rows.items()
                 if n not in ("fixed", "fixed_best", "iso_constant") and _num(r["contact_violations"]) == 0}
        best = max(gains, key=gains.get)
        parts.append(f"on `{scenario}` the fastest minimiser without a contact violation, `{best}`, is "
                     f"{gains[best]:.1f} % faster than `fixed_best` ({_num(rows['fixed_best']['task_time_s']):.2f} s; "
                     f"`fixed` {_num(rows['fixed']['task_time_s']):.2f} s, `iso_constant` "
                     f"{_num(rows['iso_constant']['task_time_s']):.2f} s)")
    return "Against the best constant posture: " + "; ".join(parts) + "."


def paired_task_times(folder: Path, target_pct: float | None = None) -> str:
    """A moving-task sweep's task times paired per person against its baseline (`stats.csv`'s), as a table; with
    `target_pct`, whether each variant's interval reaches that gain over the baseline."""
    with open(folder / "stats.csv", newline="") as fh:
        stats = [r for r in csv.DictReader(fh) if r["kind"] == "paired_vs_baseline" and r["metric"] == "task_time_s"]
    baseline = stats[0]["baseline"]
    with open(folder / "summary.csv", newline="") as fh:
        summary = list(csv.DictReader(fh))
    times = [float(r["task_time_s"]) for r in summary if r["variant"] == baseline]
    mean_base = sum(times) / len(times)
    body = [[f"`{s['variant']}`", s["n"], f"{float(s['mean']):.3f}", f"[{float(s['ci_low']):.3f}, "
             f"{float(s['ci_high']):.3f}]", f"{-100 * float(s['mean']) / mean_base:.1f}",
             f"{-100 * float(s['ci_low']) / mean_base:.1f}", f"{100 * float(s['win_rate']):.0f}"] for s in stats]
    text = (markdown_table(["variant", "people", "paired difference [s]", "95 % CI [s]",
                            f"shorter [% of {baseline}]", f"CI's far end [% of {baseline}]",
                            "shorter for [% of people]"], body)
            + f"\n\n`{baseline}`'s mean task time over the same people: {mean_base:.3f} s.")
    if target_pct is not None:
        reach = [s["variant"] for s in stats if -100 * float(s["ci_low"]) / mean_base >= target_pct]
        text += ((f" The intervals of {_names(reach)} reach" if reach else " No variant's interval reaches")
                 + f" the moving-task target of {target_pct:g} %.")
    if summary and "ssm_violations" in summary[0]:
        text += "\n\n" + _sweep_violations(summary)
    return text


def _sweep_violations(summary: list[dict]) -> str:
    """Per variant of a sweep's summary rows: its people, mean task time, and how many people had a contact
    violation, an SSM violation tick (the true pairs' speed above the law's), the most such ticks, and the mean share
    of ticks at a joint-speed limit."""
    body = []
    for variant in dict.fromkeys(r["variant"] for r in summary):
        rows = [r for r in summary if r["variant"] == variant]
        ssm = [int(float(r["ssm_violations"])) for r in rows]
        body.append([f"`{variant}`", str(len(rows)), f"{sum(float(r['task_time_s']) for r in rows) / len(rows):.3f}",
                     str(sum(float(r["contact_violations"]) > 0 for r in rows)), str(sum(n > 0 for n in ssm)),
                     str(max(ssm)),
                     f"{100 * sum(float(r['joint_speed_limit_fraction']) for r in rows) / len(rows):.1f}"])
    return markdown_table(["variant", "people", "mean task time [s]", "people with a contact violation",
                           "people with SSM violation ticks", "most SSM violation ticks of one person",
                           "at a joint-speed limit [% of ticks, mean]"], body)


def pick_place_sweep(root: Path) -> str:
    """The pick-place sweep's task times paired per person against `fixed` (`paper/sweeps/pick_place/`)."""
    return paired_task_times(root / "paper" / "sweeps" / "pick_place", MOVING_TARGET_PCT)


def baseline_sweep(name: str) -> Callable[[Path], str]:
    """Return the fragment of a committed sweep's task times paired per person against its own baseline
    (`paper/sweeps/<name>/`, the sweep file's `baseline`: `fixed_best` for the power-and-force-limiting sweeps)."""

    def render(root: Path) -> str:
        return paired_task_times(root / "paper" / "sweeps" / name)

    return render


def tunings(root: Path) -> str:
    """The committed tunings (`paper/sweeps/tune_*/tune.json`): budget, chosen values, held-out scores."""
    body = []
    for name in TUNINGS:
        data = json.loads((root / "paper" / "sweeps" / name / "tune.json").read_text(encoding="utf-8"))
        for formulation, r in data["results"].items():
            chosen = ", ".join(f"`{k}` = {v:.3g}" for k, v in r["chosen"].items())
            body.append([f"`{formulation}`", chosen, f"{len(r['candidates'])}", f"{len(r['train_seeds'])}",
                         f"{len(r['test_seeds'])}", f"`{r['metric']}`", f"{r['untuned_test_score']:.3f}",
                         f"{r['test_score']:.3f}"])
    return markdown_table(["formulation", "chosen", "candidates", "training humans", "test humans", "metric",
                           "test: as declared", "test: tuned"], body, "llrrrlrr")


def formulation_descriptions(root: Path) -> str:
    """Each shipped formulation's generator and `description`, as its TOML file states them."""
    from mpc_mass.formulations import load_formulation, shipped_formulations

    body = [[f"`{f.name}`", f"`{f.generator}`", f.description] for f in map(load_formulation, shipped_formulations())]
    return markdown_table(["formulation", "generator", "description (its file's `description`)"], body, "lll")


def scenario_list(root: Path) -> str:
    """The shipped scenarios: robot, task, duration, human motion, description (scenarios/*.toml)."""
    from mpc_mass.episode.scenarios import get_scenario, scenario_names

    body = [[f"`{s.name}`", f"`{s.robot}`", s.task.kind, f"{s.duration_s:g}", f"`{s.human.motion}`", s.description]
            for s in map(get_scenario, scenario_names())]
    return markdown_table(["scenario", "robot", "task", "duration [s]", "human motion", "description"], body,
                          "lllrll")


def paper_plans(root: Path) -> str:
    """What `mpc-mass paper` runs, full and `--fast` (`mpc_mass.paper.build.PaperPlan`), with `compare`'s estimate."""
    from mpc_mass.compare import CompareRequest
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.estimate import expected_duration_s
    from mpc_mass.paper.build import PAPER_WORKERS, SCENARIO, PaperPlan

    body = []
    for label, fast in (("`mpc-mass paper`", False), ("`mpc-mass paper --fast`", True)):
        plan = PaperPlan.of(fast)
        duration = plan.duration_s if plan.duration_s is not None else get_scenario(SCENARIO).duration_s
        wall = expected_duration_s(CompareRequest(formulations=plan.formulations, scenario=SCENARIO,
                                                  duration_s=duration, oracle_every_s=plan.oracle_every_s,
                                                  workers=PAPER_WORKERS))
        body.append([label, f"{len(plan.formulations)}: {', '.join(f'`{n}`' for n in plan.formulations)}",
                     f"{duration:g}", f"{plan.oracle_every_s:g}", f"{wall / 60:.0f} min" if wall > 120 else
                     f"{wall:.0f} s"])
    return markdown_table(["command", "formulations", "episode [s]", "oracle every [s]", "comparison's estimate"],
                          body, "llrrr")


FRAGMENTS: Mapping[str, Callable[[Path], str]] = MappingProxyType({
    "compare-columns": compare_columns, "all-columns": all_columns, "formulation-names": formulation_names,
    "quickstart-costs": quickstart_costs,
    "first-hour": first_hour, "compare-table": compare_table, "compare-realtime": compare_realtime,
    **{f"moving-{name}": moving_table(name) for name in MOVING_RUNS}, "pick-place-sweep": pick_place_sweep,
    "pick-place-pfl-sweep": baseline_sweep("pick_place_pfl"), "side-pass-pfl-sweep": baseline_sweep("side_pass_pfl"),
    "pfl-cmu-sweep": baseline_sweep("pfl_cmu"), "side-pass-pfl-cmu-sweep": baseline_sweep("side_pass_pfl_cmu"),
    "moving-target": moving_target,
    "tunings": tunings, "formulation-descriptions": formulation_descriptions, "scenarios": scenario_list,
    "paper-plans": paper_plans, "walk-bound": walk_bound_table, "path-bound": path_bound_table,
})


def blocks(text: str) -> list[tuple[str, str, str]]:
    """Return (kind, name, content) of every generated block of a text, in order."""
    return [(m.group(1), m.group(2), m.group(3)) for m in BLOCK_PATTERN.finditer(text)]


def render_blocks(text: str, root: Path, cache: dict[str, str] | None = None) -> str:
    """Return `text` with every generated block rendered anew from the files below `root`; KeyError on a block
    whose name has no fragment."""
    cache = {} if cache is None else cache

    def render(m: re.Match) -> str:
        kind, name = m.group(1), m.group(2)
        if name not in FRAGMENTS:
            raise KeyError(f"no fragment {name!r} (known: {', '.join(FRAGMENTS)})")
        if name not in cache:
            cache[name] = FRAGMENTS[name](Path(root)).strip("\n")
        return f"<!-- {kind}:{name}:begin -->\n{cache[name]}\n<!-- {kind}:{name}:end -->"

    return BLOCK_PATTERN.sub(render, text)


def pages(root: Path) -> list[Path]:
    """Return the pages below `root` that may hold generated blocks (README.md, docs/*.md, paper/README.md)."""
    return sorted(p for pattern in PAGES for p in Path(root).glob(pattern) if p.is_file())


def expected_files(root: Path) -> dict[Path, str]:
    """Return every generated page's text as it should be: the benchmark page and each page's blocks rendered."""
    from mpc_mass.paper.bench_page import benchmarks_page

    root = Path(root)
    counts = root / BENCH_COUNTS_JSON
    out = {root / BENCH_PAGE: benchmarks_page(json.loads((root / BENCH_JSON).read_text(encoding="utf-8")),
                                              json.loads(counts.read_text(encoding="utf-8")) if counts.is_file()
                                              else None)}
    cache: dict[str, str] = {}
    for page in pages(root):
        if page not in out:
            out[page] = render_blocks(page.read_text(encoding="utf-8"), root, cache)
    return out


def main(argv: list[str] | None = None) -> int:
    """`python -m mpc_mass.paper.docs [--check] [ROOT]`: rewrite (or list) the out-of-date generated pages."""
    args = list(sys.argv[1:] if argv is None else argv)
    check = "--check" in args
    args = [a for a in args if a != "--check"]
    root = Path(args[0] if args else ".")
    expected = expected_files(root)
    stale = [p for p, text in expected.items() if not p.is_file() or p.read_text(encoding="utf-8") != text]
    for path in stale:
        if not check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(expected[path], encoding="utf-8")
        print(f"{'out of date' if check else 'wrote'}: {path}")
    return 1 if check and stale else 0


if __name__ == "__main__":
    raise SystemExit(main())
