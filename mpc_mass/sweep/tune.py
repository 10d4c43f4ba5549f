"""Fair tuning (`mpc-mass tune TUNE.toml`): the same episode budget and seeds for every formulation's search.

Format (`studies/sweeps/tune_*.toml`)::

    name = "tune_nullspace_gradient"          # optional; default: the file's stem
    scenarios = ["paper-circle"]
    robots = ["lwr4plus"]                     # optional; default: each scenario's own robot
    duration_s = 5.0                          # s, optional (default: the scenario's)
    randomise = true                          # each seed its own human (`mpc_mass.episode.randomise`), default false
    metric = "m_u_mean"                       # a summary column, lower is better; a score = its mean over cells
    search = "random"                         # "random" (seeded) or "grid" (every combination of `choice`s)
    search_seed = 0
    budget = 48                               # training episodes per formulation (the same for all)
    train_seeds = { start = 0, count = 8 }
    test_seeds = { start = 1000, count = 16 } # disjoint from train_seeds

    [parameters.nullspace_gradient]           # one table per formulation: dotted keys as a sweep's [overrides]
    "settings.alpha" = { log_uniform = [0.05, 5.0] }
    "qp.kp_posture" = { uniform = [10.0, 400.0] }  # the draws of an integer field (a horizon) are rounded
    "qp.weight_posture" = { choice = [1e-4, 1e-3, 1e-2] }

A formulation's search has `budget // episodes_per_candidate` candidates (episodes per candidate = train seeds ×
scenarios × robots). Random search: candidate 0 is the formulation as declared (untuned), the others are drawn
from the distributions (`mpc_mass.episode.randomise.Distribution`, from `search_seed`). Grid search: every combination
of the `choice` values, in order; more than the budget allows is an error. The candidate with the lowest mean metric
on the training cells is chosen (ties: the first); the chosen and the untuned formulation then run on the test
seeds. Every episode is a sweep cell run by the sweep engine (`run_cells`: LocalCluster, scheduler or serial).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mpc_mass.episode.logs import write_atomic
from mpc_mass.episode.randomise import Distribution, DistributionError, parse_distribution
from mpc_mass.formulations import Formulation, load_formulation
from mpc_mass.sweep.run import run_cells, write_config
from mpc_mass.sweep.spec import (
    Cell,
    SweepFileError,
    _field_names,
    _has_field,
    _seeds,
    apply_override,
    read_toml,
    sweep_file,
)
from mpc_mass.sweep.storage import write_json

TOP_KEYS = ("name", "description", "scenarios", "robots", "duration_s", "randomise", "definition", "metric",
            "search", "search_seed", "budget", "train_seeds", "test_seeds", "parameters")
SEARCHES = ("random", "grid")


@dataclass(frozen=True)
class Parameter:
    """A tunable field of a formulation: its dotted key, its distribution, whether its values are integers."""

    key: str
    distribution: Distribution
    integer: bool = False

    def value(self, x: float):
        """Return `x` as the field's value (rounded to an int for an integer parameter)."""
        return int(round(x)) if self.integer else float(x)


@dataclass(frozen=True)
class TuneSpec:
    """A parsed tune file."""

    name: str
    formulations: tuple[Formulation, ...]
    parameters: tuple[tuple[Parameter, ...], ...]  # per formulation
    scenarios: tuple[str, ...]
    robots: tuple[str, ...]
    duration_s: float | None
    randomise: bool
    definition: str
    metric: str
    search: str
    search_seed: int
    budget: int
    train_seeds: tuple[int, ...]
    test_seeds: tuple[int, ...]
    source: str = ""

    @property
    def episodes_per_candidate(self) -> int:
        """Return the training episodes one candidate costs (train seeds × scenarios × robots)."""
        return len(self.train_seeds) * len(self.scenarios) * max(len(self.robots), 1)

    def as_dict(self) -> dict:
        """Return the JSON-ready resolved tune configuration."""
        return {"name": self.name, "source": self.source, "scenarios": list(self.scenarios),
                "robots": list(self.robots), "duration_s": self.duration_s, "randomise": self.randomise,
                "definition": self.definition, "metric": self.metric, "search": self.search,
                "search_seed": self.search_seed, "budget": self.budget, "train_seeds": list(self.train_seeds),
                "test_seeds": list(self.test_seeds),
                "parameters": {f.name: {p.key: dataclasses.asdict(p.distribution) | {"integer": p.integer}
                                        for p in ps} for f, ps in zip(self.formulations, self.parameters)}}


def _current(formulation: Formulation, key: str):
    """Return the formulation's declared value of the dotted field `key`."""
    head, _, rest = key.partition(".")
    if head == "qp":
        from mpc_mass.control import QPSettings

        return formulation.qp_overrides.get(rest, getattr(QPSettings(), rest))
    if head != "settings":
        return getattr(formulation, key)
    obj = formulation.settings
    for part in rest.split("."):
        obj = getattr(obj, part)
    return obj


def _parameter(formulation: Formulation, key: str, table, where: str) -> Parameter:
    if not _has_field(formulation, key):
        raise SweepFileError(f"{where}: {formulation.name!r} has no field {key!r}; valid keys: "
                             f"{_field_names(formulation)}")
    try:
        dist = parse_distribution(table, where)
    except DistributionError as exc:
        raise SweepFileError(str(exc)) from None
    current = _current(formulation, key)
    integer = isinstance(current, int) and not isinstance(current, bool)  # e.g. a horizon: rounded draws
    param = Parameter(key, dist, integer)
    for bound in (min(dist.args), max(dist.args)) if dist.kind != "normal" else ():
        try:
            apply_override(formulation, key, param.value(bound), f"{where}: ")
        except (TypeError, ValueError) as exc:
            raise SweepFileError(f"{where}: the value {bound} is not valid: {exc}") from None
    return param


def tune_from_dict(spec: dict, where: str = "<tune>", base: Path = Path(".")) -> TuneSpec:
    """Return the `TuneSpec` of a parsed tune table; errors name the file, the key and the valid choices."""
    from mpc_mass.sweep.spec import sweep_from_dict

    unknown = sorted(set(spec) - set(TOP_KEYS))
    if unknown:
        raise SweepFileError(f"{where}: unknown keys {unknown}; valid keys: {list(TOP_KEYS)}")
    for key in ("budget", "train_seeds", "test_seeds", "parameters", "scenarios"):
        if key not in spec:
            raise SweepFileError(f"{where}: missing key {key!r}")
    table = spec["parameters"]
    if not isinstance(table, dict) or not table or not all(isinstance(v, dict) and v for v in table.values()):
        raise SweepFileError(f"{where}: parameters: expected [parameters.<formulation>] tables of dotted keys,"
                             f" got {table!r}")
    # the axes are checked as a sweep file checks them
    check = {k: spec[k] for k in ("scenarios", "robots", "duration_s", "randomise", "definition") if k in spec}
    sweep = sweep_from_dict({**check, "formulations": list(table), "seeds": [0]}, where, base)
    formulations = sweep.formulations
    if len(sweep.durations_s) != 1:
        raise SweepFileError(f"{where}: duration_s: expected one number of s, got {spec['duration_s']!r}")
    parameters = tuple(tuple(_parameter(f, k, v, f"{where}: parameters.{name}.{k}") for k, v in table[name].items())
                       for f, name in zip(formulations, table))
    train = _seeds(spec["train_seeds"], f"{where}: train_seeds")
    test = _seeds(spec["test_seeds"], f"{where}: test_seeds")
    shared = sorted(set(train) & set(test))
    if shared:
        raise SweepFileError(f"{where}: train_seeds and test_seeds must be disjoint; both hold {shared}")
    metric = spec.get("metric", "m_u_mean")
    from mpc_mass.episode.columns import get, summary_columns
    from mpc_mass.sweep.storage import WALL_CLOCK_COLUMNS

    if (not isinstance(metric, str) or metric not in summary_columns() or get(metric).lower_is_better is not True
            or metric in WALL_CLOCK_COLUMNS):
        raise SweepFileError(f"{where}: metric: {metric!r} is not a summary column where lower is better and not"
                             " measured on the wall clock (e.g. m_u_mean, m_u_max)")
    search = spec.get("search", "random")
    if search not in SEARCHES:
        raise SweepFileError(f"{where}: search: {search!r} is not one of {list(SEARCHES)}")
    budget, seed = spec["budget"], spec.get("search_seed", 0)
    for key, value in (("budget", budget), ("search_seed", seed)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise SweepFileError(f"{where}: {key}: expected an integer >= 0, got {value!r}")
    result = TuneSpec(
        name=str(spec.get("name", Path(where).stem)), formulations=formulations, parameters=parameters,
        scenarios=sweep.scenarios, robots=sweep.robots, duration_s=sweep.durations_s[0],
        randomise=sweep.randomise, definition=sweep.definition, metric=metric, search=search, search_seed=seed,
        budget=budget, train_seeds=train, test_seeds=test, source=where)
    if budget < result.episodes_per_candidate:
        raise SweepFileError(f"{where}: budget: {budget} episodes are fewer than one candidate costs"
                             f" ({result.episodes_per_candidate}: train seeds x scenarios x robots)")
    if search == "grid":
        for f, ps in zip(formulations, parameters):
            bad = [p.key for p in ps if p.distribution.kind != "choice"]
            if bad:
                raise SweepFileError(f"{where}: search = 'grid' needs {{ choice = [...] }} parameters;"
                                     f" parameters.{f.name}: {bad} are not")
            size = math.prod(len(p.distribution.args) for p in ps) * result.episodes_per_candidate
            if size > budget:
                raise SweepFileError(f"{where}: budget: the grid of {f.name} needs {size} episodes, more than the"
                                     f" budget of {budget}")
    return result


def load_tune(path: str | os.PathLike) -> TuneSpec:
    """Return the `TuneSpec` of a tune TOML file or shipped tune name (`tune_mpc_path`); raise `SweepFileError` naming
    the file and the key."""
    path = sweep_file(path, "tune")
    return tune_from_dict(read_toml(path, "tune"), str(path), path.parent)


def candidates(spec: TuneSpec, index: int) -> list[tuple[tuple[str, object], ...]]:
    """Return the candidates (tuples of (key, value)) of formulation `index`; () is the formulation as declared."""
    params = spec.parameters[index]
    n = spec.budget // spec.episodes_per_candidate
    if spec.search == "grid":
        grid = itertools.product(*([p.value(x) for x in p.distribution.args] for p in params))
        return [tuple(zip((p.key for p in params), combo)) for combo in grid]
    rng = np.random.default_rng((spec.search_seed, index))
    out = [()]
    while len(out) < n:
        out.append(tuple((p.key, p.value(p.distribution.draw(rng))) for p in params))
    return out


def _apply(formulation: Formulation, values: tuple[tuple[str, object], ...]) -> Formulation:
    for key, value in values:
        formulation = apply_override(formulation, key, value)
    return formulation


def _cells(spec: TuneSpec, formulation: Formulation, values, seeds) -> list[Cell]:
    from mpc_mass.episode.scenarios import get_scenario

    f = _apply(formulation, values)
    return [Cell(robot, scenario, seed, spec.duration_s, f, tuple(values), spec.definition, spec.randomise)
            for scenario in spec.scenarios for robot in (spec.robots or (get_scenario(scenario).robot,))
            for seed in seeds]


def _score(rows, metric: str) -> float:
    return float(np.mean([r[metric] for r in rows]))


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    return json.dumps(value)


def patch_toml(text: str, key: str, value) -> str:
    """Return the formulation TOML `text` with the dotted `key` (settings.*, qp.*, top level) set to `value`."""
    parts = key.split(".")
    section, name = ".".join(parts[:-1]), parts[-1]
    lines = text.splitlines()
    current, start, end = "", 0, None  # the section's first and one-past-last line
    for i, line in enumerate(lines):
        stripped = line.strip()
        if stripped.startswith("[") and not stripped.startswith("[["):
            if current == section and end is None:
                end = i
            current = stripped.strip("[]").strip()
            if current == section:
                start, end = i + 1, None
    if current == section and end is None:
        end = len(lines)
    new = f"{name} = {_toml_value(value)}  # tuned"
    if end is None and section:  # the section does not exist: append it
        return "\n".join([*lines, "", f"[{section}]", new]) + "\n"
    if not section:
        end = next((i for i, line in enumerate(lines) if line.strip().startswith("[")), len(lines))
    for i in range(start, end):
        if lines[i].split("=")[0].strip() == name and "=" in lines[i]:
            lines[i] = new
            return "\n".join(lines) + "\n"
    while end > start and not lines[end - 1].strip():
        end -= 1
    lines.insert(end, new)
    return "\n".join(lines) + "\n"


def tuned_toml(formulation: Formulation, values, record: dict) -> str:
    """Return the tuned formulation file: the declared file with the chosen values and the tuning record on top."""
    from mpc_mass.formulations import formulation_path

    try:
        path = formulation_path(formulation.source)
    except FileNotFoundError:  # `source` is shown relative to the working directory at load time
        path = formulation_path(formulation.name)
    text = path.read_text()
    text = "\n".join(line for line in text.splitlines() if not line.startswith("name ="))
    text = patch_toml(text, "name", f"{formulation.name}_tuned")
    for key, value in values:
        text = patch_toml(text, key, value)
    head = ["# Tuned by `mpc-mass tune` (mpc_mass.sweep.tune); the tuning record:"]
    head += [f"#   {k}: {json.dumps(v)}" for k, v in record.items()]
    return "\n".join(head) + "\n" + text


def _check_tuned(path: Path, expected: Formulation) -> None:
    """Raise unless the written tuned file loads as `expected` (same generator, rates, settings and QP)."""
    loaded = load_formulation(path)
    same = (loaded.generator, loaded.rate_hz, loaded.latency_s, loaded.settings, loaded.qp_overrides) == (
        expected.generator, expected.rate_hz, expected.latency_s, expected.settings, expected.qp_overrides)
    if not same:
        raise RuntimeError(f"{path}: the tuned file does not load as the chosen formulation (a key written in a"
                           " form the patcher does not find); please report")


def run_tune(spec: TuneSpec | str | os.PathLike, out: str | os.PathLike, scheduler: str | None = None,
             workers: int | None = None, resume: bool = False, progress: bool = True) -> dict:
    """Tune every formulation of `spec`; write `tune.json` and `<formulation>_tuned.toml` into `out`; return them.

    Returns {formulation name: record} with the candidates' train scores, the chosen values, the chosen and the
    untuned formulation's train and test scores (the mean of `metric` over their cells), budget, seeds and the
    tuned file's path.
    """
    if not isinstance(spec, TuneSpec):
        spec = load_tune(spec)
    out = Path(out).resolve()
    plan = [(f, candidates(spec, i)) for i, f in enumerate(spec.formulations)]
    train = [[_cells(spec, f, c, spec.train_seeds) for c in cands] for f, cands in plan]
    all_train = [cell for per in train for cells in per for cell in cells]
    write_config(out / "tune_train.json", {"tune": spec.as_dict()}, all_train, scheduler, workers, resume)
    rows, _, _ = run_cells(all_train, out, scheduler, workers, resume, progress)
    by_id = {r["cell_id"]: r for r in rows}
    chosen = []
    for per in train:
        scores = [_score([by_id[c.id] for c in cells], spec.metric) for cells in per]
        chosen.append((scores, int(np.argmin(scores))))  # ties: the first
    test = [(_cells(spec, f, cands[best], spec.test_seeds), _cells(spec, f, (), spec.test_seeds))
            for (f, cands), (_, best) in zip(plan, chosen)]
    all_test = [cell for pair in test for cells in pair for cell in cells]
    write_config(out / "tune_test.json", {"tune": spec.as_dict()}, all_test, scheduler, workers, resume)
    rows, _, _ = run_cells(all_test, out, scheduler, workers, resume, progress)
    by_id.update({r["cell_id"]: r for r in rows})
    records = {}
    for (f, cands), (scores, best), (tuned_cells, untuned_cells) in zip(plan, chosen, test):
        values = cands[best]
        record = {
            "formulation": f.name, "metric": spec.metric, "search": spec.search, "search_seed": spec.search_seed,
            "budget": spec.budget, "train_episodes": len(cands) * spec.episodes_per_candidate,
            "scenarios": list(spec.scenarios), "robots": list(spec.robots), "duration_s": spec.duration_s,
            "randomise": spec.randomise, "train_seeds": list(spec.train_seeds), "test_seeds": list(spec.test_seeds),
            "chosen": dict(values), "train_score": scores[best], "untuned_train_score": scores[0]
            if () in cands else None,
            "test_score": _score([by_id[c.id] for c in tuned_cells], spec.metric),
            "untuned_test_score": _score([by_id[c.id] for c in untuned_cells], spec.metric),
        }
        path = out / f"{f.name}_tuned.toml"
        write_atomic(path, tuned_toml(f, values, record))
        _check_tuned(path, _apply(f, values))
        record["candidates"] = [{"values": dict(c), "train_score": s} for c, s in zip(cands, scores)]
        record["tuned_file"] = str(path)
        records[f.name] = record
    write_json(out / "tune.json", {"tune": spec.as_dict(), "results": records})
    return records
