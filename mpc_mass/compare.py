"""`mpc-mass compare`: every formulation on one robot and scenario with one seed → table, logs, oracle bounds,
figures.

Output folder: `config.json` (resolved configuration, versions, seed), `logs/<formulation>.parquet` (per tick;
`.csv` with `CompareRequest.log_format`),
`oracle/<formulation>.csv` (the oracle's bounds at sampled instants), `figures/time_series.png`,
`figures/mass_bounds.png`, `figures/tradeoff.png`, and `summary.csv`, written last (its presence means the
run completed).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import json
import math
import numbers
import time
from dataclasses import dataclass
from pathlib import Path

from mpc_mass.episode import columns as registry
from mpc_mass.episode.columns import summary_csv_text
from mpc_mass.episode.logs import LOG_FORMATS, EpisodeLog, write_atomic
from mpc_mass.episode.metrics import add_reductions, bounds_csv_text, oracle_bounds, summarize
from mpc_mass.episode.provenance import package_versions
from mpc_mass.episode.scenarios import build_robot, get_scenario
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import Formulation, load_formulation, shipped_formulations
from mpc_mass.model.oracle import Oracle
from mpc_mass.plots.episode import plot_mass_with_bounds, plot_time_series, plot_tradeoff
from mpc_mass.plots.style import save_figure
from mpc_mass.sweep.progress import reporter

BEST_COLUMNS = registry.best_columns()  # the columns whose best value the table marks
ORACLE_PHASE = "/oracle"  # a formulation's progress key + this: its oracle scoring
BASELINE_GENERATOR = "fixed"  # the reductions are against the formulation using this generator




@dataclass(frozen=True)
class CompareRequest:
    """What to compare: formulation files, robot, scenario, duration (s), seed, definition, output folder, oracle.

    `oracle`: evaluate the oracle's lower bound and the worst posture along every log, every `oracle_every_s` s.
    `wall_clock`: references take effect after the measured compute time instead of the declared latency
    (results then depend on the machine; see `mpc_mass.episode.simulate.SimSettings`).
    """

    formulations: tuple[str, ...] = ()
    robot: str | None = None
    scenario: str = "paper-circle"
    duration_s: float | None = None
    seed: int | None = None
    definition: str = "khatib"
    out: str | None = None
    oracle: bool = True
    oracle_every_s: float = 0.5
    wall_clock: bool = False
    workers: int | None = 1  # formulations run in parallel on this many local processes (None: one per core)
    log_format: str = "parquet"  # the per-tick logs: "parquet" (lossless, about half the size) or "csv"
    rotor_inertia: bool | None = None  # None: the robot file's `[rotor] include`; False: the rigid links alone

    def __post_init__(self):
        if self.log_format not in LOG_FORMATS:
            raise ValueError(f"log_format must be one of {list(LOG_FORMATS)}, got {self.log_format!r}")
        if not self.oracle_every_s > 0:
            raise ValueError(f"oracle_every_s must be positive, got {self.oracle_every_s}")
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, int)
                                         or self.workers < 1):
            raise ValueError(f"workers must be an integer >= 1 or None (one per core), got {self.workers!r}")


def default_out_dir() -> Path:
    """Return a fresh folder name under results/ (UTC timestamp)."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d-%H%M%S")
    path = Path("results") / f"compare-{stamp}"
    k = 1
    while path.exists():
        path = Path("results") / f"compare-{stamp}-{k}"
        k += 1
    return path



def best_per_column(rows: list[dict], columns: tuple[str, ...] | None = None) -> dict[str, str]:
    """Return, per column (default: the registry's marked ones), the formulation with the best finite value.

    Best is the lowest, or the highest for a column registered with lower_is_better False; the first row wins
    ties; absent columns are skipped. With fewer than two rows there is nothing to compare: no marks.
    """
    best: dict[str, str] = {}
    if len(rows) < 2:
        return best
    for column in registry.best_columns() if columns is None else columns:
        sign = -1.0 if registry.get(column).lower_is_better is False else 1.0
        values = [(sign * float(r[column]), r["formulation"]) for r in rows if _is_finite_number(r.get(column))]
        if values:
            best[column] = min(values, key=lambda pair: pair[0])[1]
    return best


def _is_finite_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def marked_cells(rows: list[dict], view: list[tuple[str, str, str]], best: dict[str, str]) -> list[dict[str, str]]:
    """Return rows as strings per (key, header, format spec) of `view`; a column's best value gets a trailing `*`.

    Missing values print as `-`; unmarked cells get a trailing space so the numbers stay aligned.
    """
    marked_columns = {key for key, _, _ in view if key in best}
    out = []
    for r in rows:
        cells = {}
        for key, _, spec in view:
            text = format(r[key], spec) if key in r and r[key] != "" else "-"
            if key in marked_columns:
                text += "*" if best[key] == r["formulation"] else " "
            cells[key] = text
        out.append(cells)
    return out


def baseline_name(formulations: list[Formulation]) -> str | None:
    """Return the name of the first formulation using the `fixed` generator, None if there is none."""
    return next((f.name for f in formulations if f.generator == BASELINE_GENERATOR), None)


@functools.lru_cache(maxsize=4)
def _robot(robot_key: tuple):
    """Return the scenario's robot (with its payload and base), built once per process; `robot_key` is
    `_robot_key(scenario)`."""
    return build_robot(*robot_key)


@functools.lru_cache(maxsize=4)
def _oracle(robot_key: tuple, definition: str, seed: int) -> Oracle:
    """Return the Oracle of `_robot(robot_key)`, built once per process (its NLPs too)."""
    return Oracle(_robot(robot_key), definition=definition, seed=seed)


def _robot_key(scenario) -> tuple:
    """Return what of a scenario defines its robot (name, payload, base position), hashable."""
    return scenario.robot, scenario.payload, tuple(scenario.base_position_m), scenario.rotor_inertia


def run_formulation(scenario, formulation: Formulation, settings: SimSettings, out: str,
                    oracle_every_s: float | None, log_format: str = "parquet") -> EpisodeLog:
    """Run one formulation's episode (the first task of a compare's formulation, `run_tasks`); write its log under
    `out`; return the log. The log depends only on the arguments, not on the process."""
    robot = _robot(_robot_key(scenario))
    log = run_episode(scenario, formulation, settings, robot, on_progress=reporter(formulation.name))
    log.write(Path(out) / "logs" / f"{formulation.name}.{log_format}")
    return log


def score_formulation(log: EpisodeLog, scenario, formulation: Formulation, settings: SimSettings, out: str,
                      oracle_every_s: float | None, log_format: str = "parquet"
                      ) -> tuple[dict, EpisodeLog, dict | None, float]:
    """Score one formulation's log (its second task, run once `run_formulation` is done): the oracle bounds along
    it (written under `out`) and its summary row.

    Return (its summary row, its log, its oracle bounds or None, the oracle's wall time in s). The row depends only
    on the arguments, not on the process (the oracle's starts are seeded).
    """
    key = _robot_key(scenario)
    robot = _robot(key)
    oracle = _oracle(key, settings.definition, scenario.seed) if oracle_every_s is not None else None
    target, _ = scenario.task_and_start(robot)
    bounds, oracle_s = None, 0.0
    if oracle is not None:
        t0 = time.perf_counter()
        bounds = oracle_bounds(log, robot, target, settings.definition, oracle_every_s, oracle,
                               on_progress=reporter(formulation.name + ORACLE_PHASE))
        oracle_s = time.perf_counter() - t0
        write_atomic(Path(out) / "oracle" / f"{formulation.name}.csv", bounds_csv_text(bounds))
    row = summarize(log, robot, formulation=formulation.name, scenario=scenario.name,
                    definition=settings.definition, seed=scenario.seed, bounds=bounds)
    return row, log, bounds, oracle_s


def supporting_formulations(formulations: list[Formulation], robot, echo=print, free_axes: tuple[str, ...] = ()
                            ) -> list[Formulation]:
    """Return the formulations whose generator runs on `robot` (a generator module's optional
    `unsupported(robot) -> reason | None`) and, where the task frees tool axes, takes them (its module's optional
    `free_axes_refusal(settings) -> reason | None`); the others are skipped with a line giving the reason."""
    from mpc_mass.posture import free_axes_refusal, generator_module

    kept = []
    for f in formulations:
        check = getattr(generator_module(f.generator), "unsupported", None)
        reason = check(robot) if check is not None else None
        refusal = free_axes_refusal(f.generator, f.settings) if reason is None and free_axes else None
        if refusal is not None:
            reason = f"{refusal}; the scenario's task frees {list(free_axes)}"
        if reason is None:
            kept.append(f)
        else:
            echo(f"skipping {f.name}: {reason}")
    return kept


def startable_formulations(formulations: list[Formulation], scenario, robot, echo=print) -> list[Formulation]:
    """Return the formulations whose start posture the scenario gives (`start = "fixed_best"` needs the scenario's
    `[baselines] fixed_best_q_deg`); the others are skipped with a line giving the reason and the fix."""
    kept = []
    for f in formulations:
        try:
            if f.start != "scenario":
                scenario.task_and_start(robot, f.start)
            kept.append(f)
        except ValueError as exc:
            echo(f"skipping {f.name}: {exc}")
    return kept


def applying_formulations(formulations: list[Formulation], task_kind: str, named: bool, echo=print
                          ) -> list[Formulation]:
    """Return the formulations that apply to `task_kind` (their `tasks`); a non-applying one is skipped with a line,
    or, when the formulations were named explicitly, refused with a ValueError naming it and its tasks."""
    wrong = [f for f in formulations if not f.applies_to(task_kind)]
    if wrong and named:
        listed = ", ".join(f"{f.name} ({f.source}: tasks = {list(f.tasks)})" for f in wrong)
        raise ValueError(f"formulation(s) {listed} do not apply to a {task_kind!r} task; their `tasks` key lists the"
                         " task kinds they run on")
    for f in wrong:
        echo(f"skipping {f.name}: it applies to {list(f.tasks)} tasks, the scenario's is {task_kind!r}")
    if len(wrong) == len(formulations):
        raise ValueError(f"no formulation applies to a {task_kind!r} task")
    return [f for f in formulations if f.applies_to(task_kind)]


def run_compare(request: CompareRequest, echo=print, on_progress=None
                ) -> tuple[list[dict], dict[str, EpisodeLog], Path]:
    """Run every formulation of `request`; write logs, oracle/, config.json, figures, then summary.csv; return them.

    Each formulation is two tasks of `mpc_mass.sweep.run.run_tasks` (`request.workers` local processes; 1: in this
    process, one after the other): its episode (`run_formulation`, writing its log), then its scoring
    (`score_formulation`: oracle bounds, summary row), so that the short scorings fill the cores while long
    episodes still run; progress is echoed as each formulation finishes. The summary values do not depend on the
    number of workers. `on_progress(key, fraction)` is told how far each formulation's episode (key: its name) and
    oracle scoring (its name + `ORACLE_PHASE`) are, from whichever process runs them. The oracle bounds are
    computed per formulation on its own logged u (see `mpc_mass.episode.metrics`), with one `Oracle` per process
    (its NLPs built once).
    """
    files = request.formulations or tuple(str(p) for p in shipped_formulations())
    formulations: list[Formulation] = [load_formulation(f) for f in files]
    names = [f.name for f in formulations]
    if len(set(names)) != len(names):
        raise ValueError(f"two formulations share a name: {names}; set `name` in one of the files")
    scenario = get_scenario(request.scenario).with_overrides(duration_s=request.duration_s, seed=request.seed,
                                                             robot=request.robot, rotor_inertia=request.rotor_inertia)
    formulations = applying_formulations(formulations, scenario.task.kind, bool(request.formulations), echo)
    robot = scenario.load_robot()  # with the scenario's payload, if any
    if not request.formulations:  # a formulation named explicitly fails with its own error instead
        formulations = startable_formulations(supporting_formulations(formulations, robot, echo,
                                                                      scenario.task.free_axes), scenario, robot, echo)
    if scenario.task.kind == "path" and request.oracle:
        echo("the oracle's bounds need a fixed task pose: skipped on a path task")
        request = dataclasses.replace(request, oracle=False)
    settings = SimSettings(definition=request.definition, timing="wall-clock" if request.wall_clock else "simulated")
    oracle = Oracle(robot, definition=request.definition, seed=scenario.seed) if request.oracle else None
    out = Path(request.out) if request.out else default_out_dir()
    out.mkdir(parents=True, exist_ok=True)
    config = {
        "robot": robot.name, "scenario": dataclasses.asdict(scenario), "seed": scenario.seed,
        "definition": request.definition, "sim": dataclasses.asdict(settings),
        "formulations": [f.as_dict() for f in formulations],
        "oracle": {"enabled": request.oracle, "every_s": request.oracle_every_s,
                   "n_starts": oracle.n_starts if oracle else None, "seed": oracle.seed if oracle else None},
        "versions": package_versions(),
        "created_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    write_atomic(out / "config.json", json.dumps(config, indent=2, default=str))
    from mpc_mass.sweep.run import run_tasks

    echo(f"running {', '.join(f.name for f in formulations)} on {robot.name} / {scenario.name} for"
         f" {scenario.duration_s:g} s (seed {scenario.seed}), workers: {request.workers or 'one per core'}")
    every = request.oracle_every_s if request.oracle else None
    start, finished = time.perf_counter(), []
    # the longest first, so that no core waits at the end on one long episode started last (the results do not
    # depend on the order: each formulation's tasks are its own)
    from mpc_mass.estimate import formulation_wall_s

    order = sorted(range(len(formulations)), reverse=True,
                   key=lambda i: formulation_wall_s(formulations[i], scenario.task.kind, scenario.duration_s, every))

    def done(j: int, result: tuple) -> None:  # progress, in the order the formulations finish
        i = order[j]
        _, log, bound, oracle_s = result
        finished.append(i)
        echo(f"{formulations[i].name}: done ({len(finished)} of {len(formulations)},"
             f" {time.perf_counter() - start:.0f} s; episode {log.wall_time_s:.1f} s)")
        if bound is not None:
            echo(f"  oracle bounds at {len(bound['t'])} instants in {oracle_s:.1f} s")
        for line in log.notes[:5]:
            echo(f"  note: {line}")

    ran = run_tasks(run_formulation, [(scenario, formulations[i], settings, str(out), every, request.log_format)
                                      for i in order],
                    workers=request.workers, then=score_formulation, on_done=done, on_progress=on_progress)
    results = [ran[order.index(i)] for i in range(len(formulations))]
    rows, logs, bounds = [], {}, {}
    for formulation, (row, log, bound, _) in zip(formulations, results):
        logs[formulation.name] = log
        rows.append(row)
        if bound is not None:
            bounds[formulation.name] = bound
    baseline = baseline_name(formulations)
    if baseline is not None:
        rows = add_reductions(rows, baseline)
    title = f"{robot.name}, {scenario.name}"
    save_figure(plot_time_series(logs, title=title, definition=request.definition), out / "figures" / "time_series.png")
    if bounds:
        save_figure(plot_mass_with_bounds(logs, bounds, definition=request.definition),
                    out / "figures" / "mass_bounds.png")
    save_figure(plot_tradeoff(rows, definition=request.definition), out / "figures" / "tradeoff.png")
    write_atomic(out / "summary.csv", summary_csv_text(rows))  # last: its presence means the run completed
    return rows, logs, out
