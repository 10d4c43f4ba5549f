"""`mpc-mass compare`: every formulation on one robot and scenario with one seed → table, logs, figures."""

from __future__ import annotations

import csv
import dataclasses
import datetime as _dt
import importlib.metadata
import io
import json
import platform
from dataclasses import dataclass
from pathlib import Path

from mpc_mass.formulations import Formulation, load_formulation, shipped_formulations
from mpc_mass.logs import EpisodeLog, write_atomic
from mpc_mass.metrics import SUMMARY_COLUMNS, summarize
from mpc_mass.plots import plot_time_series, save_figure
from mpc_mass.robots import load_robot
from mpc_mass.scenarios import get_scenario
from mpc_mass.simulate import SimSettings, run_episode

PACKAGES = ("mpc_mass", "casadi", "pin", "example-robot-data", "numpy", "cvxpy", "cvxpygen", "matplotlib", "coal")


def package_versions() -> dict[str, str]:
    """Return the installed versions of the packages a result depends on (and Python's)."""
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


@dataclass(frozen=True)
class CompareRequest:
    """What to compare: formulation files, robot, scenario, duration (s), seed, definition, output folder."""

    formulations: tuple[str, ...] = ()
    robot: str | None = None
    scenario: str = "paper-circle"
    duration_s: float | None = None
    seed: int | None = None
    definition: str = "khatib"
    out: str | None = None


def default_out_dir() -> Path:
    """Return a fresh folder name under results/ (UTC timestamp)."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%d-%H%M%S")
    path = Path("results") / f"compare-{stamp}"
    k = 1
    while path.exists():
        path = Path("results") / f"compare-{stamp}-{k}"
        k += 1
    return path


def summary_csv_text(rows: list[dict]) -> str:
    """Return the summary rows as CSV (the documented columns first, then any extra ones)."""
    extra = [k for r in rows for k in r if k not in SUMMARY_COLUMNS]
    columns = list(SUMMARY_COLUMNS) + list(dict.fromkeys(extra))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def run_compare(request: CompareRequest, echo=print) -> tuple[list[dict], dict[str, EpisodeLog], Path]:
    """Run every formulation of `request`; write summary.csv, logs, config.json and figures; return them."""
    files = request.formulations or tuple(str(p) for p in shipped_formulations())
    formulations: list[Formulation] = [load_formulation(f) for f in files]
    names = [f.name for f in formulations]
    if len(set(names)) != len(names):
        raise ValueError(f"two formulations share a name: {names}; set `name` in one of the files")
    scenario = get_scenario(request.scenario).with_overrides(duration_s=request.duration_s, seed=request.seed, robot=request.robot)
    robot = load_robot(scenario.robot)
    settings = SimSettings(definition=request.definition)
    out = Path(request.out) if request.out else default_out_dir()
    out.mkdir(parents=True, exist_ok=True)
    config = {
        "robot": robot.name, "scenario": dataclasses.asdict(scenario), "seed": scenario.seed,
        "definition": request.definition, "sim": dataclasses.asdict(settings),
        "formulations": [f.as_dict() for f in formulations], "versions": package_versions(),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    write_atomic(out / "config.json", json.dumps(config, indent=2, default=str))
    rows, logs = [], {}
    for formulation in formulations:
        echo(f"running {formulation.name} on {robot.name} / {scenario.name} for {scenario.duration_s:g} s (seed {scenario.seed})")
        log = run_episode(scenario, formulation, settings, robot)
        logs[formulation.name] = log
        log.write_csv(out / "logs" / f"{formulation.name}.csv")
        rows.append(summarize(log, robot, formulation=formulation.name, scenario=scenario.name, definition=request.definition, seed=scenario.seed))
        for line in log.notes[:5]:
            echo(f"  note: {line}")
    fig = plot_time_series(logs, title=f"{robot.name}, {scenario.name}", definition=request.definition)
    save_figure(fig, out / "figures" / "time_series.png")
    write_atomic(out / "summary.csv", summary_csv_text(rows))  # last: its presence means the run completed
    return rows, logs, out
