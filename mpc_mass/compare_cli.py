"""`mpc-mass compare`: its arguments, and the tables and warnings it prints (its expected duration:
`mpc_mass.estimate`)."""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

from mpc_mass.episode import columns
from mpc_mass.shipped import shipped_files
from mpc_mass.shipped.arguments import (
    formulation_name,
    nonnegative_int,
    positive_float,
    positive_int,
    robot_name,
    scenario_name,
)
from mpc_mass.tables import format_table

# the compare table's columns by default (at most 120 characters wide); headers and formats from the registry
# (`mpc_mass.episode.columns`); `--columns all` prints ALL_COLUMNS, every one of them is in summary.csv
COMPARE_TABLE = ("formulation", "m_u_min", "m_u_max", "m_u_mean", "oracle_gap_mean_pct", "qp_failures",
                 "failed_calls_pct", "realtime_ok")
ALL_COLUMNS = (
    "formulation", "m_u_min", "m_u_max", "m_u_mean", "pose_error_max_mm", "orientation_error_max_deg",
    "joint_limit_violations", "torque_limit_violations", "energy_violations", "qp_failures", "failed_calls_pct",
    "generator_time_median_ms", "generator_time_p99_ms", "latency_s", "budget_misses", "realtime_ok",
    "qp_time_median_ms", "realtime_factor",
    "oracle_gap_mean_pct", "range_position_mean", "m_u_reduction_vs_fixed_max_pct", "m_u_reduction_vs_fixed_mean_pct",
    "m_u_reduction_vs_fixed_best_max_pct", "m_u_reduction_vs_fixed_best_mean_pct",
)


def table_columns(spec: str | None) -> tuple[str, ...]:
    """Return the compare table's columns for `--columns`: None the default, "all" every one, else a comma list of
    summary column names (ValueError naming `--columns` and the valid names for an unknown one)."""
    if spec is None:
        return COMPARE_TABLE
    if spec == "all":
        return ALL_COLUMNS
    names = tuple(n.strip() for n in spec.split(",") if n.strip())
    valid = columns.summary_columns()
    unknown = [n for n in names if n not in valid]
    if unknown or not names:
        raise ValueError(f"--columns: unknown column(s) {unknown or [spec]}; give 'all' or a comma list of"
                         f" {', '.join(valid)}")
    return names if names[0] == "formulation" else ("formulation", *names)


class ProgressBars:
    """One tqdm bar per running formulation on stderr, and the lines printed above them; without a terminal (or
    `enabled=False`) no bars, only the lines."""

    def __init__(self, enabled: bool | None = None):
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._bars: dict = {}

    def update(self, key: str, fraction: float) -> None:
        """Show task `key` (a formulation, or `name/phase`) at `fraction` (0..1) done."""
        if not self.enabled:
            return
        from tqdm import tqdm

        name, _, phase = key.partition("/")
        bar = self._bars.get(name)
        if bar is None:
            bar = self._bars[name] = tqdm(total=100, position=len(self._bars), leave=False, file=sys.stderr,
                                          bar_format="{desc:<36} {percentage:3.0f}% |{bar:30}| {elapsed}")
        bar.set_description_str(f"{name} ({phase})" if phase else name, refresh=False)
        bar.n = round(100 * fraction)
        bar.refresh()

    def write(self, line: str) -> None:
        """Print a line on stderr above the bars."""
        if self.enabled:
            from tqdm import tqdm

            tqdm.write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr)

    def close(self) -> None:
        """Remove the bars."""
        for bar in self._bars.values():
            bar.close()
        self._bars.clear()


def counter_lines(rows: list[dict]) -> list[str]:
    """Return one line per row with generator counters (`name: 4 failed MPC solves, …`), then what each one counts."""
    lines, shown = [], {}
    for row in rows:
        names = columns.counter_names(row)
        if names:
            counts = ", ".join(f"{format(row[k], columns.get(k).fmt)} {columns.get(k).label}" for k in names)
            lines.append(f"{row['formulation']}: {counts}")
            shown.update(dict.fromkeys(names))
    lines += [f"  {columns.get(k).label}: {columns.get(k).description}" for k in shown]
    return lines


def realtime_warnings(rows: list[dict], wall_clock: bool) -> list[str]:
    """Return a warning per formulation that was not real time on this machine (more than 1 % of calls late)."""
    effect = ("its references took effect late, and the results depend on this machine" if wall_clock else
              "the results do not depend on it: its latency is simulated")
    lines = [f"flagged: {r['formulation']} failed on {r['failed_calls_pct']:.1f} % of its {r['generator_calls']}"
             " generator calls (more than 5 %)" for r in rows if r.get("failed_calls_flag")]
    for r in rows:
        if not r.get("realtime_ok", True):
            why = "" if wall_clock else " (its declared latency, at least a tick)"
            budget = f"its budget of {r['budget_s']:g} s{why}"
            lines.append(f"warning: {r['formulation']} was not real time here: {r['budget_misses']} calls took"
                         f" longer than {budget}; {effect}")
    return lines


# what a compare run writes into its folder (`mpc_mass.compare`; clairvoyant*: `mpc-mass clairvoyant RUN_DIR`), in the
# order `--overwrite` removes them: the completion marker first, config.json (what marks a run folder) last
RUN_FILES = ("summary.csv", "figures", "oracle", "logs", "clairvoyant.csv", "clairvoyant.json", "clairvoyant_max.csv",
             "clairvoyant_max.json", "config.json")


def _is_compare_run(folder: Path) -> bool:
    """Return whether `folder` holds the config.json of a `mpc-mass compare` run."""
    try:
        config = json.loads((folder / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(config, dict) and {"formulations", "oracle", "sim"} <= set(config)


def check_out(out: str | None, overwrite: bool) -> None:
    """Refuse an `--out` that cannot take a new run (ValueError naming `--out`), before any heavy work: a file (or a
    folder below one), or an existing non-empty folder unless `overwrite` and it holds a previous compare run."""
    if out is None:
        return
    path = Path(out)
    existing = next((p for p in (path, *path.parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        where = "is an existing file" if existing == path else f"is below {existing}, an existing file"
        raise ValueError(f"--out {out}: {where}, not a folder; give a folder")
    if not path.is_dir() or not any(path.iterdir()):
        return
    if not overwrite:
        raise ValueError(f"--out {out}: the folder exists and is not empty; give --overwrite to replace the compare"
                         " run in it, or choose another folder")
    if not _is_compare_run(path):
        raise ValueError(f"--out {out}: --overwrite replaces a previous compare run, and this folder holds none (no"
                         " config.json of `mpc-mass compare`); choose another folder")


def remove_run_files(folder: str | os.PathLike) -> list[str]:
    """Remove a previous compare run's files (`RUN_FILES`) from `folder`, nothing else; return the names removed."""
    removed = []
    for name in RUN_FILES:
        path = Path(folder) / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.is_symlink() or path.exists():
            path.unlink()
        else:
            continue
        removed.append(name)
    return removed


def compare_table_text(rows: list[dict], names: tuple[str, ...] = COMPARE_TABLE) -> str:
    """Return the table `mpc-mass compare` prints for summary rows, of the columns `names` (the lowest of each
    marked column marked with *)."""
    from mpc_mass.compare import best_per_column, marked_cells

    view = columns.text_view(names)
    return format_table(marked_cells(rows, view, best_per_column(rows)), [(k, h, "s") for k, h, _ in view])


def _cmd_compare(args: argparse.Namespace) -> int:
    from mpc_mass.compare import CompareRequest, best_per_column, marked_cells, run_compare
    from mpc_mass.estimate import CALIBRATION_S, estimate_line, expected_duration_s

    request = CompareRequest(
        formulations=tuple(args.formulations or ()), robot=args.robot, scenario=args.scenario,
        duration_s=args.duration, seed=args.seed, definition=args.definition, out=args.out,
        oracle=not args.no_oracle, oracle_every_s=args.oracle_every, wall_clock=args.wall_clock,
        workers=args.workers, log_format=args.log_format, rotor_inertia=False if args.no_rotor_inertia else None,
    )
    shown = table_columns(args.columns)
    check_out(args.out, args.overwrite)
    expected_duration_s(request)  # a bad scenario or robot fails here, before the calibration
    print(f"timing {CALIBRATION_S:g} s of `fixed` here for the estimate …", file=sys.stderr, flush=True)
    print(estimate_line(request), file=sys.stderr)
    if args.out and args.overwrite and Path(args.out).is_dir():
        removed = remove_run_files(args.out)
        if removed:
            print(f"--overwrite: removed the previous run's {', '.join(removed)} from {args.out}", file=sys.stderr)
    bars = ProgressBars()
    try:
        rows, _, out = run_compare(request, echo=bars.write, on_progress=bars.update)
    finally:
        bars.close()
    r0 = rows[0]
    print(f"{r0['robot']} / {r0['scenario']}, {r0['duration_s']:g} s, seed {r0['seed']},"
          f" m_u: {r0['definition']} definition at the end-effector along u\n")
    print(compare_table_text(rows, shown))
    marks = "* lowest of its column; " if len(rows) > 1 else ""
    print(f"\n{marks}gap to oracle: mean over instants {request.oracle_every_s:g} s apart of (m_u - oracle)/oracle,"
          " in %;\nevery column (`--columns all`, described in the README's glossary) is in summary.csv")
    if "task_time_s" in r0:  # a path task: the moving-task table
        path_view = columns.text_view(columns.path_columns())
        print("\nmoving task (ISO/TS 15066 safety layer; energies against the true human):\n")
        cells = marked_cells(rows, path_view, best_per_column(rows))
        print(format_table(cells, [(k, h, "s") for k, h, _ in path_view]))
    for line in counter_lines(rows):
        print(line)
    for line in realtime_warnings(rows, args.wall_clock):
        print(line)
    oracle = ["oracle/"] if request.oracle else []
    written = ", ".join(["summary.csv", "logs/", *oracle, "config.json", "figures/"])
    print(f"\nwrote {out}/{written}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `compare` to the command line's subparsers."""
    p = sub.add_parser("compare", help="run formulations side by side on one robot and scenario")
    p.add_argument("--log-format", choices=("parquet", "csv"), default="parquet",
                   help="per-tick logs in logs/: parquet (default; lossless, about half the CSV's size) or csv")
    p.add_argument("--columns", metavar="all|LIST",
                   help="the table's columns: 'all', or a comma list of summary.csv's column names (default: the"
                        " formulation, the masses, the gap to the oracle, failures, real time)")
    p.add_argument("--formulations", nargs="+", metavar="NAME_OR_FILE", type=formulation_name,
                   help="shipped formulation names or formulation TOML files (default: all of formulations/)")
    p.add_argument("--robot", type=robot_name, metavar="NAME_OR_FILE",
                   help="robot name (`mpc-mass robots`), robot TOML or URDF (default: the scenario's, lwr4plus)")
    p.add_argument("--scenario", default="paper-circle", metavar="NAME_OR_FILE", type=scenario_name,
                   help=f"shipped scenario name ({', '.join(sorted(shipped_files('scenarios')))}) or a scenario"
                        " TOML file (default: paper-circle)")
    p.add_argument("--duration", type=positive_float, metavar="S",
                   help="episode duration in s (default: the scenario's)")
    p.add_argument("--seed", type=nonnegative_int, help="random seed of the episode, >= 0 (default: the scenario's)")
    p.add_argument("--definition", default="khatib", choices=["khatib", "projected"], help="reflected-mass definition")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: a fresh folder under results/); it must not exist or be empty,"
                        " unless --overwrite")
    p.add_argument("--overwrite", action="store_true",
                   help="with --out: replace the previous compare run in that folder; its run files (summary.csv,"
                        " config.json, logs/, oracle/, figures/, clairvoyant*.csv/.json) are removed just before the"
                        " run starts, anything else in it is kept; refused when the folder holds no compare run")
    p.add_argument("--no-oracle", action="store_true", help="skip the oracle bounds along the logs (faster)")
    p.add_argument("--no-rotor-inertia", action="store_true",
                   help="load the robot without its rotor inertia (zero armature), for comparison with the default")
    p.add_argument("--wall-clock", action="store_true",
                   help="real-time experiment: a reference takes effect after its measured compute time, not the"
                        " declared latency (results then depend on this machine and its load)")
    p.add_argument("--oracle-every", type=positive_float, default=0.5, metavar="S",
                   help="s between oracle samples (default 0.5)")
    p.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, metavar="N",
                   help="run the formulations as parallel tasks on N local processes (default: the core count;"
                        " 1: one after the other in this process); the summary values do not depend on N")
    p.set_defaults(func=_cmd_compare)
