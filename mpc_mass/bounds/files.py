"""The clairvoyant bound in a compare run folder: its files, the gap columns of summary.csv, `mpc-mass clairvoyant`.

`mpc-mass clairvoyant RUN_DIR` solves the bound (`mpc_mass.bounds.clairvoyant`) of the run's scenario (from its
config.json), writes `clairvoyant.csv` (the plan per knot) and `clairvoyant.json` (settings, status, objective
value, the Pinocchio re-check), then rewrites summary.csv with `m_u_clairvoyant_mean` and
`gap_to_clairvoyant_pct` per formulation (its `m_u_true` log column taken at the same knots). `--objective max`
writes `clairvoyant_max.csv` and the columns `m_u_clairvoyant_max`, `gap_to_clairvoyant_max_pct`.
`mpc-mass clairvoyant --scenario S` solves a scenario alone into `--out`.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from pathlib import Path

import numpy as np

from mpc_mass.bounds.clairvoyant import (
    CSV_COLUMNS,
    CSV_NAME,
    ClairvoyantResult,
    ClairvoyantSettings,
    PlanCheck,
    check_plan,
    clairvoyant_bound,
)
from mpc_mass.episode.columns import summary_csv_text
from mpc_mass.episode.logs import log_path, read_log, write_atomic
from mpc_mass.episode.scenarios import Scenario, get_scenario


def at_knots(result: ClairvoyantResult, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Return a logged series (e.g. m_u_true, kg) at the knots k = 1…N, linearly interpolated (held past the end)."""
    return np.interp(result.t[1:], np.asarray(t, dtype=float), np.asarray(values, dtype=float))


def clairvoyant_gap(result: ClairvoyantResult, t: np.ndarray, m_u_true: np.ndarray) -> dict:
    """Return the summary columns against the bound: the bound's mean or max m_u (kg) and the gap (%) to it.

    Mean objective: m_u_clairvoyant_mean and gap_to_clairvoyant_pct = 100 (mean_k m_u − bound)/bound, the
    episode's m_u along the true direction taken at the same knots k = 1…N. Max objective: m_u_clairvoyant_max
    and gap_to_clairvoyant_max_pct, with the episode's max over those knots.
    """
    m = at_knots(result, t, m_u_true)
    if result.objective == "max":
        return {"m_u_clairvoyant_max": result.max, "gap_to_clairvoyant_max_pct": 100.0 * (m.max() - result.max)
                / result.max}
    return {"m_u_clairvoyant_mean": result.mean, "gap_to_clairvoyant_pct": 100.0 * (m.mean() - result.mean)
            / result.mean}


def csv_name(objective: str) -> str:
    """Return the file name of a bound in a compare run folder: clairvoyant.csv (mean), clairvoyant_max.csv."""
    return CSV_NAME if objective == "mean" else CSV_NAME.replace(".csv", f"_{objective}.csv")


def result_csv_text(result: ClairvoyantResult) -> str:
    """Return the plan as CSV: t (s), m_u (kg), u (world), θ_i (rad), v_i (rad/s), a_i (rad/s², 0 at k = N)."""
    nv = result.theta.shape[1]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(list(CSV_COLUMNS) + [f"{n}_{i}" for n in ("q", "v", "a") for i in range(nv)])
    a = np.vstack([result.a, np.zeros(nv)])
    for k in range(len(result.t)):
        values = [result.t[k], result.m_u[k], *result.u[k], *result.theta[k], *result.v[k], *a[k]]
        writer.writerow([f"{float(x):.12g}" for x in values])
    return buf.getvalue()


def result_meta(result: ClairvoyantResult, settings: ClairvoyantSettings, check: PlanCheck | None) -> dict:
    """Return the bound's record: settings, objective value, solver status, wall time (s), the plan check."""
    fields = ("mean", "max", "objective", "definition", "success", "status", "iterations", "wall_time_s")
    return {"settings": dataclasses.asdict(settings), **{f: getattr(result, f) for f in fields},
            "check": dataclasses.asdict(check) if check else None}


def write_result(folder: Path, result: ClairvoyantResult, settings: ClairvoyantSettings,
                 check: PlanCheck | None = None) -> Path:
    """Write the plan (clairvoyant[_max].csv) and its record (.json) into `folder`, atomically; return the csv."""
    path = Path(folder) / csv_name(result.objective)
    write_atomic(path.with_suffix(".json"), json.dumps(result_meta(result, settings, check), indent=2))
    write_atomic(path, result_csv_text(result))  # last: its presence means the record is there
    return path


def read_result(path: Path) -> ClairvoyantResult:
    """Return the bound stored by `write_result` (its .csv and .json); errors name the file."""
    path = Path(path)
    try:
        meta = json.loads(path.with_suffix(".json").read_text())
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the clairvoyant bound ({exc})") from exc
    header, table = rows[0], np.array(rows[1:], dtype=float)
    col = {name: i for i, name in enumerate(header)}
    if any(c not in col for c in CSV_COLUMNS):
        raise ValueError(f"{path}: expected columns {list(CSV_COLUMNS)} then q_i, v_i, a_i; got {header[:5]}")
    nv = sum(name.startswith("q_") for name in header)
    pick = lambda p: table[:, [col[f"{p}_{i}"] for i in range(nv)]]  # noqa: E731
    return ClairvoyantResult(table[:, col["t"]], pick("q"), pick("v"), pick("a")[:-1],
                             table[:, [col["u_x"], col["u_y"], col["u_z"]]], table[:, col["m_u"]], meta["mean"],
                             meta["max"], meta["objective"], meta["definition"], meta["success"], meta["status"],
                             meta["iterations"], meta["wall_time_s"])


def _log_series(path: Path, names: tuple[str, ...]) -> list[np.ndarray]:
    """Return the named columns of an episode log file (floats; ValueError for a missing one)."""
    log = read_log(path)
    missing = [n for n in names if n not in log.columns]
    if missing:
        raise ValueError(f"{path}: log has no column(s) {missing}")
    return [np.asarray(log[n], dtype=float) for n in names]


def add_gaps_to_run(run_dir: Path) -> list[dict]:
    """Rewrite a compare run's summary.csv with the clairvoyant columns of every bound file present; return rows.

    A bound whose solve failed gives NaN columns."""

    run_dir = Path(run_dir)
    bounds = [read_result(run_dir / csv_name(o)) for o in ("mean", "max") if (run_dir / csv_name(o)).exists()]
    with open(run_dir / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for row in rows:
        t, m = _log_series(log_path(run_dir / "logs", row["formulation"]), ("t", "m_u_true"))
        for bound in bounds:
            if bound.definition != row["definition"]:
                raise ValueError(f"{run_dir}: the bound minimises the {bound.definition!r} m_u, "
                                 f"the run scores {row['definition']!r}")
            gaps = clairvoyant_gap(bound, t, m)
            row.update(gaps if bound.success else dict.fromkeys(gaps, float("nan")))  # a failed solve bounds nothing
    write_atomic(run_dir / "summary.csv", summary_csv_text(rows))
    return rows


def run_scenario(run_dir: Path) -> Scenario:
    """Return the scenario a compare run folder ran (config.json: its file or name, duration, seed and robot)."""
    path = Path(run_dir) / "config.json"
    try:
        config = json.loads(path.read_text())
        recorded = config["scenario"]
    except (OSError, json.JSONDecodeError, KeyError) as exc:
        raise ValueError(f"{path}: not a compare run's config.json with a 'scenario' ({exc})") from exc
    source = recorded.get("source") or ""
    base = get_scenario(source if source and Path(source).exists() else recorded["name"])
    scenario = base.with_overrides(duration_s=recorded["duration_s"], seed=recorded["seed"], robot=recorded["robot"],
                                   rotor_inertia=recorded.get("rotor_inertia"))
    if json.loads(json.dumps(dataclasses.asdict(scenario), default=str)) != recorded:
        raise ValueError(f"{path}: scenario {recorded['name']!r} is not the one this run recorded (the file changed?);"
                         " run `mpc-mass clairvoyant --scenario FILE` instead")
    return scenario


def solve_into(folder: Path, scenario: Scenario, settings: ClairvoyantSettings, check_step_s: float = 0.01,
               echo=print) -> tuple[ClairvoyantResult, PlanCheck]:
    """Solve the bound of `scenario`, re-check its plan with Pinocchio, write both into `folder`; return them."""
    robot = scenario.load_robot()
    echo(f"clairvoyant bound ({settings.objective} m_u) on {robot.name} / {scenario.name}, "
         f"{scenario.duration_s:g} s, knots {settings.knot_dt:g} s")
    result = clairvoyant_bound(scenario, robot, settings)
    target, _ = scenario.task_and_start(robot)
    check = check_plan(result, robot, target, check_step_s, scenario)
    write_result(folder, result, settings, check)
    echo(f"  {result.status} after {result.iterations} iterations in {result.wall_time_s:.1f} s: "
         f"mean {result.mean:.4f} kg, max {result.max:.4f} kg over the knots")
    echo(f"  re-checked every {check_step_s:g} s: pose off by {check.fine_pose_m * 1e3:.3f} mm / "
         f"{np.degrees(check.fine_pose_rad):.3f} deg between knots ({check.knot_pose_m * 1e3:.2e} mm at them), "
         f"|tau|/tau_max {check.fine_torque_ratio:.3f}, |v|/v_max {check.fine_velocity_ratio:.3f}, "
         f"mean m_u {check.m_u_fine_mean:.4f} kg")
    return result, check
