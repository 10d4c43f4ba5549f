"""Sweep files (`studies/sweeps/*.toml`, shipped as `mpc_mass/shipped/sweeps/`): the axes of a study and the cells
they span. `load_sweep` takes a path or a shipped name (`smoke`, `smoke.toml`).

Format::

    name = "smoke"                     # optional; default: the file's stem
    description = "..."                # optional
    robots = ["lwr4plus"]              # optional; default: each scenario's own robot
    scenarios = ["paper-circle"]
    formulations = ["fixed", "nullspace_gradient"]   # shipped names or paths (relative to this file)
    baseline = "fixed"                 # optional; the formulation stats.csv pairs every other one against
    seeds = [0, 1, 2, 3]               # or { start = 0, count = 4 }
    duration_s = 1.0                   # s, a number or a list of them; optional (default: the scenario's)
    definition = "khatib"              # reflected-mass definition, optional
    randomise = true                   # draw each seed's human from the scenario's [human.random]; default false

    [overrides]                        # grids of formulation fields, every combination is a variant
    settings.alpha = [0.25, 0.5, 1.0]  # dataclasses.replace on the settings (nested: settings.ocp.horizon)
    qp.energy_constraint = [false, true]
    latency_s = [0.0, 0.01]

An override applies to the formulations that have the field (others run once, unchanged); a key no formulation
of the sweep has is an error. A cell = (robot, scenario, seed, duration, formulation, overrides); its id is a hash
of its resolved content, so the same cell keeps its id (and its result files) across runs and files.

`randomise = true` draws the human's `[human.random]` parameters of each cell from its seed
(`mpc_mass.episode.randomise`); the drawn values are columns `human_<key>` of the cell's row. Without it (the default)
every seed runs the scenario's declared human, and a seed only seeds the sensor's noise.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.formulations import SIMULATOR_QP_KEYS, Formulation, load_formulation, settings_from_table
from mpc_mass.model.robots import RobotError, load_robot
from mpc_mass.posture import ID_NEUTRAL_DEFAULT
from mpc_mass.shipped import find_file, unknown_name_message
from mpc_mass.sweep.stats import BASELINE

TOP_KEYS = ("name", "description", "robots", "scenarios", "formulations", "baseline", "seeds", "duration_s",
            "definition", "randomise", "overrides")
DEFINITIONS = ("khatib", "projected")
FORMULATION_FIELDS = ("latency_s", "rate_hz")  # top-level formulation fields an override may set


class SweepFileError(ValueError):
    """A sweep file that cannot be used; the message names the file, the key and the valid choices."""


def _id_content(settings) -> dict:
    """Return `dataclasses.asdict(settings)` without the fields marked `ID_NEUTRAL_DEFAULT` that hold their default
    (recursively): a setting added later, at the value that reproduces the earlier episodes, keeps the ids."""
    out = {}
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if f.metadata.get(ID_NEUTRAL_DEFAULT) and value == f.default:
            continue
        out[f.name] = _id_content(value) if dataclasses.is_dataclass(value) else copy.deepcopy(value)
    return out


@dataclass(frozen=True)
class Cell:
    """One episode of a sweep: robot, scenario, seed, duration (s), formulation (overrides applied) and definition."""

    robot: str
    scenario: str
    seed: int
    duration_s: float | None  # s; None: the scenario's
    formulation: Formulation  # with the overrides applied
    overrides: tuple[tuple[str, object], ...] = ()  # (dotted key, value) applied to the formulation
    definition: str = "khatib"
    randomise: bool = False  # draw the human's [human.random] parameters from the seed

    def describe(self) -> dict:
        """Return the JSON-ready resolved content of the cell (what its id hashes)."""
        f = self.formulation.as_dict()
        f.pop("source", None)  # where the file lay does not change the episode
        f.pop("description", None)
        f["settings"] = _id_content(self.formulation.settings)
        # keys added after sweeps were committed (the baselines' start and [safety]): at their defaults they leave
        # the ids what they were
        if f.get("start") == "scenario":
            del f["start"]
        if not f.get("safety"):
            f.pop("safety", None)
        out = {"robot": self.robot, "scenario": self.scenario, "seed": self.seed, "duration_s": self.duration_s,
               "definition": self.definition, "overrides": {k: v for k, v in self.overrides},
               "formulation": f}
        if self.randomise:  # only when set, so that the ids of unrandomised cells stay what they were
            out["randomise"] = True
        return out

    @property
    def id(self) -> str:
        """Return the cell's stable id: 16 hex digits of the sha256 of its resolved content."""
        text = json.dumps(self.describe(), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def variant(self) -> str:
        """Return the formulation's name with its overrides, e.g. `nullspace_gradient[settings.alpha=0.25]`."""
        if not self.overrides:
            return self.formulation.name
        return f"{self.formulation.name}[{','.join(f'{k}={v}' for k, v in self.overrides)}]"


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file: its axes, the override grid and the source path."""

    name: str
    robots: tuple[str, ...]  # empty: each scenario's own robot
    scenarios: tuple[str, ...]
    formulations: tuple[Formulation, ...]
    seeds: tuple[int, ...]
    durations_s: tuple[float | None, ...]  # s; (None,): the scenario's
    overrides: tuple[tuple[str, tuple], ...] = ()  # (dotted key, values)
    definition: str = "khatib"
    description: str = ""
    source: str = ""
    randomise: bool = False
    baseline: str = BASELINE  # the formulation the paired statistics are against (`mpc_mass.sweep.stats`)

    def cells(self) -> list[Cell]:
        """Return every cell of the sweep, in a fixed order (robot, scenario, formulation, variant, duration, seed)."""
        cells, seen = [], set()
        for scenario in self.scenarios:
            robots = self.robots or (get_scenario(scenario).robot,)
            for robot, formulation in itertools.product(robots, self.formulations):
                for variant, applied in variants(formulation, self.overrides):
                    for duration, seed in itertools.product(self.durations_s, self.seeds):
                        cell = Cell(robot, scenario, seed, duration, variant, applied, self.definition,
                                    self.randomise)
                        if cell.id not in seen:
                            seen.add(cell.id)
                            cells.append(cell)
        return cells

    def as_dict(self) -> dict:
        """Return the JSON-ready resolved configuration."""
        return {"name": self.name, "description": self.description, "source": self.source,
                "robots": list(self.robots), "scenarios": list(self.scenarios),
                "formulations": [f.as_dict() for f in self.formulations], "seeds": list(self.seeds),
                "durations_s": list(self.durations_s), "definition": self.definition, "randomise": self.randomise,
                "overrides": {k: list(v) for k, v in self.overrides}, "baseline": self.baseline}


def _has_field(formulation: Formulation, key: str) -> bool:
    """Return whether the dotted `key` names a field of `formulation` (settings.*, qp.*, latency_s, rate_hz)."""
    head, _, rest = key.partition(".")
    if head == "qp":
        from mpc_mass.control import QPSettings

        return rest in {f.name for f in dataclasses.fields(QPSettings)} - set(SIMULATOR_QP_KEYS)
    if head != "settings":
        return not rest and head in FORMULATION_FIELDS
    obj = formulation.settings
    for part in rest.split("."):
        if not dataclasses.is_dataclass(obj) or part not in {f.name for f in dataclasses.fields(obj)}:
            return False
        obj = getattr(obj, part)
    return True


def _replace_nested(obj, parts: list[str], value, where: str):
    """Return `obj` with the field path `parts` set to `value` (type-checked), by `dataclasses.replace`."""
    name = parts[0]
    if len(parts) > 1:
        return dataclasses.replace(obj, **{name: _replace_nested(getattr(obj, name), parts[1:], value, where)})
    checked = getattr(settings_from_table(type(obj), {name: value}, where), name)
    return dataclasses.replace(obj, **{name: checked})


def apply_override(formulation: Formulation, key: str, value, where: str = "") -> Formulation:
    """Return `formulation` with the dotted field `key` set to `value` (settings.*, qp.*, latency_s, rate_hz)."""
    head, _, rest = key.partition(".")
    if head == "settings":
        return dataclasses.replace(formulation, settings=_replace_nested(formulation.settings, rest.split("."), value,
                                                                          f"{where}[overrides]"))
    if head == "qp":
        from mpc_mass.control import QPSettings

        qp = {**formulation.qp_overrides, rest: value}
        settings_from_table(QPSettings, qp, f"{where}[overrides.qp]")
        return dataclasses.replace(formulation, qp_overrides=qp)
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise SweepFileError(f"{where}overrides.{key}: expected a number >= 0, got {value!r}")
    if key == "rate_hz" and not value > 0:
        raise SweepFileError(f"{where}overrides.rate_hz: must be positive, got {value!r}")
    return dataclasses.replace(formulation, **{key: float(value)})


def variants(formulation: Formulation, overrides: tuple[tuple[str, tuple], ...]) -> list[tuple[Formulation, tuple]]:
    """Return (formulation with overrides, applied (key, value) pairs) for every combination that applies to it."""
    keys = [(k, vs) for k, vs in overrides if _has_field(formulation, k)]
    out = []
    for combo in itertools.product(*(vs for _, vs in keys)):
        f, applied = formulation, []
        for (k, _), v in zip(keys, combo):
            f = apply_override(f, k, v)
            applied.append((k, v))
        out.append((f, tuple(applied)))
    return out


def _flatten(table: dict, prefix: str = "") -> list[tuple[str, object]]:
    """Return the leaves of a nested TOML table as (dotted key, value) pairs."""
    out = []
    for k, v in table.items():
        key = f"{prefix}{k}"
        out += _flatten(v, f"{key}.") if isinstance(v, dict) else [(key, v)]
    return out


def _str_list(spec: dict, key: str, where: str, required: bool = True) -> tuple[str, ...]:
    """Return `spec[key]` as a tuple of strings; raise naming the file and the key."""
    if key not in spec:
        if required:
            raise SweepFileError(f"{where}: missing key {key!r} (a list of names)")
        return ()
    value = spec[key]
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise SweepFileError(f"{where}: {key}: expected a non-empty list of names, got {value!r}")
    return tuple(value)


def _seeds(value, where: str) -> tuple[int, ...]:
    """Return the seeds of a list of ints or a `{start, count}` table."""
    if isinstance(value, dict):
        unknown = sorted(set(value) - {"start", "count"})
        if unknown:
            raise SweepFileError(f"{where}: seeds: unknown keys {unknown}; valid keys: ['start', 'count']")
        start, count = value.get("start", 0), value.get("count")
        if not isinstance(start, int) or not isinstance(count, int) or isinstance(count, bool) or count < 1:
            raise SweepFileError(f"{where}: seeds: expected integers start and count >= 1, got {value!r}")
        return tuple(range(start, start + count))
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, int) and not isinstance(v, bool)
                                                           for v in value):
        raise SweepFileError(f"{where}: seeds: expected a list of integers or {{start, count}}, got {value!r}")
    if len(set(value)) != len(value):
        raise SweepFileError(f"{where}: seeds: repeated seeds in {value}")
    return tuple(value)


def _durations(value, where: str) -> tuple[float | None, ...]:
    """Return the durations (s) of a number or a list of numbers (None: the scenario's)."""
    if value is None:
        return (None,)
    values = value if isinstance(value, list) else [value]
    if not values or any(isinstance(v, bool) or not isinstance(v, int | float) or not v > 0 for v in values):
        raise SweepFileError(f"{where}: duration_s: expected a positive number of s or a list of them, got {value!r}")
    return tuple(float(v) for v in values)


def _formulation(name: str, base: Path, where: str) -> Formulation:
    """Return the formulation `name`: a shipped name, or a path relative to the sweep file's folder."""
    candidate = base / name
    try:
        return load_formulation(candidate if candidate.suffix == ".toml" and candidate.is_file() else name)
    except (ValueError, TypeError, OSError) as exc:
        raise SweepFileError(f"{where}: formulations: {exc}") from exc


def sweep_from_dict(spec: dict, where: str = "<sweep>", base: Path = Path(".")) -> SweepSpec:
    """Return the `SweepSpec` a parsed sweep table describes; `where` names it in errors."""
    unknown = sorted(set(spec) - set(TOP_KEYS))
    if unknown:
        raise SweepFileError(f"{where}: unknown keys {unknown}; valid keys: {list(TOP_KEYS)}")
    robots = _str_list(spec, "robots", where, required=False)
    for robot in robots:
        try:
            load_robot(robot)
        except (RobotError, ValueError, OSError) as exc:
            raise SweepFileError(f"{where}: robots: {exc}") from exc
    scenarios = _str_list(spec, "scenarios", where)
    for scenario in scenarios:
        try:
            get_scenario(scenario)
        except (ValueError, OSError) as exc:
            raise SweepFileError(f"{where}: scenarios: {exc}") from exc
    formulations = tuple(_formulation(n, base, where) for n in _str_list(spec, "formulations", where))
    names = [f.name for f in formulations]
    if len(set(names)) != len(names):
        raise SweepFileError(f"{where}: formulations: two share a name: {names}; set `name` in one of the files")
    baseline = spec.get("baseline", BASELINE)
    if "baseline" in spec and baseline not in names:
        raise SweepFileError(f"{where}: baseline: {baseline!r} is not one of the sweep's formulations {names}")
    if "seeds" not in spec:
        raise SweepFileError(f"{where}: missing key 'seeds' (a list of integers or {{start, count}})")
    definition = spec.get("definition", "khatib")
    if definition not in DEFINITIONS:
        raise SweepFileError(f"{where}: definition: {definition!r} is not one of {list(DEFINITIONS)}")
    randomise = spec.get("randomise", False)
    if not isinstance(randomise, bool):
        raise SweepFileError(f"{where}: randomise: expected true or false, got {randomise!r}")
    if randomise:
        bare = [s for s in scenarios if not get_scenario(s).human.random]
        if bare:
            raise SweepFileError(f"{where}: randomise = true, but scenario(s) {bare} declare no [human.random]"
                                 " distributions (see scenarios/README.md)")
    table = spec.get("overrides", {})
    if not isinstance(table, dict):
        raise SweepFileError(f"{where}: overrides: expected a table of dotted keys, got {table!r}")
    overrides = []
    for key, values in _flatten(table):
        values = values if isinstance(values, list) else [values]
        if not values:
            raise SweepFileError(f"{where}: overrides.{key}: empty list of values")
        if key.startswith("qp.") and key[3:] in SIMULATOR_QP_KEYS:
            raise SweepFileError(f"{where}: overrides.{key}: cannot be swept: {SIMULATOR_QP_KEYS[key[3:]]}")
        if not any(_has_field(f, key) for f in formulations):
            fields = sorted({k for f in formulations for k in _field_names(f)})
            raise SweepFileError(f"{where}: overrides.{key}: no formulation of the sweep ({names}) has this field;"
                                 f" valid keys: {fields}")
        for f in formulations:
            if _has_field(f, key):
                for v in values:  # type-check every value now, not on a worker
                    try:
                        apply_override(f, key, v, f"{where}: ")
                    except (TypeError, ValueError) as exc:
                        raise SweepFileError(f"{where}: overrides.{key}: {exc}") from exc
        overrides.append((key, tuple(values)))
    return SweepSpec(
        name=str(spec.get("name", Path(where).stem)), robots=robots, scenarios=scenarios, formulations=formulations,
        seeds=_seeds(spec["seeds"], where), durations_s=_durations(spec.get("duration_s"), where),
        overrides=tuple(overrides), definition=definition, description=str(spec.get("description", "")),
        source=where, randomise=randomise, baseline=baseline,
    )


def _field_names(formulation: Formulation) -> list[str]:
    """Return the dotted keys an override may set on `formulation`."""
    from mpc_mass.control import QPSettings

    def walk(obj, prefix):
        out = []
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            out += walk(value, f"{prefix}{f.name}.") if dataclasses.is_dataclass(value) else [f"{prefix}{f.name}"]
        return out

    return [*FORMULATION_FIELDS, *walk(formulation.settings, "settings."),
            *(f"qp.{f.name}" for f in dataclasses.fields(QPSettings) if f.name not in SIMULATOR_QP_KEYS)]


def read_toml(path: Path, kind: str) -> dict:
    """Return the table of the `kind` ("sweep", "tune") TOML file `path`; raise `SweepFileError` naming it."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise SweepFileError(f"{path}: no such {kind} file") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SweepFileError(f"{path}: not valid TOML: {exc}") from exc


def sweep_file(name_or_path: str | os.PathLike, kind: str = "sweep") -> Path:
    """Return the file of a sweep (`kind` "sweep") or tune ("tune") file given as a path or as a shipped name (`smoke`,
    `tune_mpc_path`); raise `SweepFileError` naming it, with the shipped names close to it and all of them."""
    kinds = {"sweep": "sweeps", "tune": "tunes"}
    path = find_file(kinds[kind], name_or_path)
    if path is None:
        raise SweepFileError(unknown_name_message(kinds[kind], name_or_path))
    return path


def load_sweep(path: str | os.PathLike) -> SweepSpec:
    """Return the `SweepSpec` of a sweep TOML file or shipped sweep name; raise `SweepFileError` naming the file and
    the key."""
    path = sweep_file(path)
    return sweep_from_dict(read_toml(path, "sweep"), str(path), path.parent)
