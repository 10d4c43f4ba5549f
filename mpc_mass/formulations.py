"""Formulation files (`formulations/*.toml`): which posture generator, its rate, its settings.

Format::

    name = "fixed"            # optional; default: the file's stem
    description = "..."       # optional
    generator = "fixed"       # a module of mpc_mass.posture
    rate_hz = 1000.0          # how often the generator runs (the QP always runs at the control rate)
    latency_s = 0.0           # s, or "period": a reference computed at t takes effect at t + latency_s
                              # (simulated time: results never depend on the machine's speed)

    [settings]                # the generator's Settings dataclass fields
    [qp]                      # optional overrides of the shared QP's settings (e.g. energy_constraint = true)
    tasks = ["hold", "path"]  # optional (default ["hold"]): the scenario task kinds the formulation applies to
    start = "scenario"        # optional: where the episode starts, "scenario" (the scenario's start posture) or
                              # "fixed_best" (the scenario's stored `[baselines] fixed_best_q_deg`); a generator
                              # module may require one (its `START`, e.g. `fixed_best`)
    [safety]                  # optional overrides of the scenario's `[safety]` (`SafetySettings` fields, e.g.
                              # robot_mass = "iso_constant")

Unknown keys and wrong types are errors that name the file, the key and the valid choices. `[qp] dt` is refused:
the control period belongs to the simulator (`SimSettings.dt`), which passes it to the QP itself.
"""

from __future__ import annotations

import dataclasses
import os
import re
import tomllib
import types
import typing
from dataclasses import dataclass
from pathlib import Path

from mpc_mass.posture import generator_module
from mpc_mass.shipped import find_file, shipped_dir, shipped_files, unknown_name_message

TOP_KEYS = ("name", "description", "generator", "rate_hz", "latency_s", "settings", "qp", "tasks", "start", "safety")
STARTS = ("scenario", "fixed_best")  # `mpc_mass.episode.scenarios.STARTS`
TASK_KINDS = ("hold", "path")  # `mpc_mass.episode.scenarios.TASK_KINDS`
PERIOD = "period"  # latency_s = "period": one generator period (1 / rate_hz)
SIMULATOR_QP_KEYS = {"dt": "the control period belongs to the simulator (SimSettings.dt), which sets it for the QP"}


def formulations_dir() -> Path:
    """Return the folder of shipped formulation files (env `MPC_MASS_FORMULATIONS`, else the package's)."""
    return shipped_dir("formulations")


@dataclass(frozen=True)
class Formulation:
    """A parsed formulation file: generator name, rate (Hz), its settings and QP overrides."""

    name: str
    generator: str
    rate_hz: float
    settings: object
    qp_overrides: dict
    description: str = ""
    source: str = ""
    latency_s: float = 0.0  # s, the simulated compute latency of the generator (resolved from "period")
    tasks: tuple[str, ...] = ("hold",)  # the scenario task kinds it applies to
    start: str = "scenario"  # where its episodes start (`STARTS`)
    safety_overrides: dict = dataclasses.field(default_factory=dict)  # `[safety]`: over the scenario's settings

    def applies_to(self, task_kind: str) -> bool:
        """Return whether the formulation runs on a scenario whose task is `task_kind` ("hold" or "path")."""
        return task_kind in self.tasks

    def as_dict(self) -> dict:
        """Return a JSON-ready description (for the run's resolved configuration)."""
        return {
            "name": self.name, "generator": self.generator, "rate_hz": self.rate_hz, "latency_s": self.latency_s,
            "settings": dataclasses.asdict(self.settings), "qp": dict(self.qp_overrides),
            "description": self.description, "source": self.source, "tasks": list(self.tasks),
            "start": self.start, "safety": dict(self.safety_overrides),
        }


def _check_type(value, expected, where: str):
    """Return `value` (ints widened to float) if it has the annotated type; raise naming `where` otherwise."""
    origin, args = typing.get_origin(expected), typing.get_args(expected)
    if expected is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if origin is typing.Literal:
        if value not in args:
            raise ValueError(f"{where}: {value!r} is not one of {list(args)}")
        return value
    if origin in (typing.Union, types.UnionType):
        for option in args:
            try:
                return _check_type(value, option, where)
            except (TypeError, ValueError):
                continue
        raise TypeError(f"{where}: expected {expected}, got {type(value).__name__} {value!r}")
    if origin is tuple:
        if not isinstance(value, list):
            raise TypeError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        return tuple(_check_type(v, args[0], where) for v in value)
    if expected is type(None):
        if value is not None:
            raise TypeError(f"{where}: expected no value, got {value!r}")
        return value
    if isinstance(value, bool) != (expected is bool) or not isinstance(value, expected):
        raise TypeError(f"{where}: expected {expected.__name__}, got {type(value).__name__} {value!r}")
    return value


def settings_from_table(cls: type, table: dict, where: str):
    """Return `cls(**table)` after checking every key is a field and every value has the field's type.

    A field that is itself a dataclass is filled from the nested table of the same name (`[settings.ocp]`).
    `where` reads "<file>: [<table>]"; errors name the file and the dotted key (e.g. `settings.ocp.horizonn`).
    """
    hints = typing.get_type_hints(cls)
    fields = [f.name for f in dataclasses.fields(cls)]
    match = re.fullmatch(r"(.*)\[([^\]]+)\]", where)
    unknown = sorted(set(table) - set(fields))
    if unknown:
        keys = [f"{match.group(2)}.{k}" for k in unknown] if match else unknown
        raise ValueError(f"{where}: unknown keys {unknown} ({', '.join(keys)}); valid keys: {fields}")
    values = {}
    for k, v in table.items():
        hint = hints[k]
        if dataclasses.is_dataclass(hint) and isinstance(hint, type):
            sub = f"{match.group(1)}[{match.group(2)}.{k}]" if match else f"{where}.{k}"
            if not isinstance(v, dict):
                raise TypeError(f"{sub}: expected a table of {hint.__name__} settings, got {type(v).__name__} {v!r}")
            values[k] = settings_from_table(hint, v, sub)
        else:
            values[k] = _check_type(v, hint, f"{where}.{k}")
    return cls(**values)


def display_path(path: str | os.PathLike) -> str:
    """Return `path` as recorded in results: relative to the working directory, or to the shipped folder's parent."""
    resolved = Path(path).resolve()
    for base in (Path.cwd().resolve(), formulations_dir().resolve().parent):
        if resolved.is_relative_to(base):
            return resolved.relative_to(base).as_posix()
    return resolved.as_posix()


def formulation_path(name_or_path: str | os.PathLike) -> Path:
    """Return the file of a formulation given as a path, or as a shipped name (`fixed` or `fixed.toml`)."""
    path = find_file("formulations", name_or_path)
    if path is None:
        raise FileNotFoundError(unknown_name_message("formulations", name_or_path))
    return path


def load_formulation(name_or_path: str | os.PathLike) -> Formulation:
    """Return the `Formulation` a TOML file (or a shipped name) describes; raise a clear error on bad content."""
    path = formulation_path(name_or_path)
    try:
        spec = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from exc
    unknown = sorted(set(spec) - set(TOP_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown}; valid keys: {list(TOP_KEYS)}")
    if "generator" not in spec:
        raise ValueError(f"{path}: missing key 'generator'")
    module = generator_module(spec["generator"])
    rate = _check_type(spec.get("rate_hz", 1000.0), float, f"{path}: rate_hz")
    if not rate > 0:
        raise ValueError(f"{path}: rate_hz must be positive, got {rate}")
    latency = _latency(spec.get("latency_s", 0.0), rate, path)
    settings = settings_from_table(module.Settings, spec.get("settings", {}), f"{path}: [settings]")
    from mpc_mass.control import QPSettings  # the shared QP's settings validate the overrides

    qp = spec.get("qp", {})
    owned = sorted(set(qp) & set(SIMULATOR_QP_KEYS)) if isinstance(qp, dict) else []
    if owned:
        reasons = "; ".join(f"qp.{k}: {SIMULATOR_QP_KEYS[k]}" for k in owned)
        raise ValueError(f"{path}: [qp]: keys {owned} cannot be set in a formulation ({reasons})")
    settings_from_table(QPSettings, qp, f"{path}: [qp]")
    tasks = _check_type(spec.get("tasks", ["hold"]), tuple[str, ...], f"{path}: tasks")
    bad = sorted(set(tasks) - set(TASK_KINDS))
    if bad or not tasks:
        raise ValueError(f"{path}: tasks: {list(tasks)} must be a non-empty list of {list(TASK_KINDS)}")
    return Formulation(
        name=_check_type(spec.get("name", path.stem), str, f"{path}: name"), generator=spec["generator"],
        rate_hz=rate, settings=settings, qp_overrides=qp, description=spec.get("description", ""),
        source=display_path(path), latency_s=latency, tasks=tasks, start=_start(spec, module, path),
        safety_overrides=_safety_overrides(spec.get("safety", {}), path),
    )


def _start(spec: dict, module, path: Path) -> str:
    """Return the formulation's `start`: given, else its generator's required one (`START`), else "scenario"."""
    required = getattr(module, "START", None)
    start = _check_type(spec.get("start", required or "scenario"), str, f"{path}: start")
    if start not in STARTS:
        raise ValueError(f"{path}: start: {start!r} is not one of {list(STARTS)}")
    if required is not None and start != required:
        raise ValueError(f"{path}: start: generator {spec['generator']!r} holds the {required!r} posture, so its "
                         f"start must be {required!r} (got {start!r}); remove the key or set start = {required!r}")
    return start


def _safety_overrides(table, path: Path) -> dict:
    """Return the `[safety]` overrides checked: `SafetySettings` fields of the right types and valid values."""
    from mpc_mass.safety.layer import SafetySettings  # deferred, as the QP's settings

    where = f"{path}: [safety]"
    if not isinstance(table, dict):
        raise TypeError(f"{where}: expected a table of SafetySettings fields, got {type(table).__name__} {table!r}")
    fields = [f.name for f in dataclasses.fields(SafetySettings)]
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown} ({', '.join('safety.' + k for k in unknown)}); valid "
                         f"keys: {fields}")
    hints = typing.get_type_hints(SafetySettings)
    values = {k: _check_type(v, hints[k], f"{where}.{k}") for k, v in table.items()}
    try:
        SafetySettings(**values)
    except ValueError as exc:
        raise ValueError(f"{where}: safety.{exc}") from None
    return values


def _latency(value: object, rate_hz: float, path: Path) -> float:
    """Return the declared latency in s: a number >= 0, or one generator period for "period"."""
    if value == PERIOD:
        return 1.0 / rate_hz
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise ValueError(f"{path}: latency_s must be a number of seconds >= 0 or {PERIOD!r}, got {value!r}")
    return float(value)


def shipped_formulations() -> list[Path]:
    """Return the formulation files shipped in `formulations/`, sorted."""
    return list(shipped_files("formulations").values())
