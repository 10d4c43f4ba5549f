"""`mpc-mass` command line: compare | paper | robots | bench | sweep | tune | clairvoyant | view | animate."""

from __future__ import annotations

import argparse
import json
import os
import sys

from mpc_mass import columns
from mpc_mass.shipped import shipped_dir


def robots_table(names: list[str] | None = None, n_directions: int = 360) -> list[dict]:
    """Return one row per robot: DoF, EE frame, moving mass (kg), m_u range at home over horizontal u (kg)."""
    from mpc_mass.reflected_mass import horizontal_directions, reflected_mass_directions
    from mpc_mass.robots import load_robot, registry

    U = horizontal_directions(n_directions)
    rows = []
    for name in names or sorted(registry()):
        robot = load_robot(name)
        kh = reflected_mass_directions(robot, robot.q_home, U, definition="khatib")
        sd = reflected_mass_directions(robot, robot.q_home, U, definition="projected")
        rows.append({
            "name": name, "dof": robot.nv, "ee_frame": robot.ee_frame, "moving_mass_kg": robot.moving_mass,
            "m_u_khatib_min": float(kh.min()), "m_u_khatib_max": float(kh.max()),
            "m_u_projected_min": float(sd.min()), "m_u_projected_max": float(sd.max()),
        })
    return rows


def format_table(rows: list[dict], columns: list[tuple[str, str, str]]) -> str:
    """Return rows as an aligned text table; columns are (key, header, format spec)."""
    cells = [[h for _, h, _ in columns]] + [[format(r[k], f) for k, _, f in columns] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(columns))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths)))
             for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cmd_robots(args: argparse.Namespace) -> int:
    rows = robots_table(args.names or None)
    print(format_table(rows, [
        ("name", "robot", "s"), ("dof", "DoF", "d"), ("ee_frame", "end-effector", "s"),
        ("moving_mass_kg", "moving mass [kg]", ".2f"),
        ("m_u_khatib_min", "m_u khatib min [kg]", ".2f"), ("m_u_khatib_max", "max [kg]", ".2f"),
        ("m_u_projected_min", "m_u projected min [kg]", ".2f"), ("m_u_projected_max", "max [kg]", ".2f"),
    ]))
    print("\nm_u: reflected mass at the end-effector, home posture, over 360 horizontal directions u.")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from mpc_mass.bench import bench_dynamics, write_json

    if args.what == "all":
        from mpc_mass.bench import bench_all, markdown_tables

        result = bench_all(tuple(args.horizons or [20]), args.robots or None, args.batch, sweep_file=args.sweep)
        if args.out:
            write_json(result, args.out)
        print(json.dumps(result) if args.json else markdown_tables(result))
        return 0

    if args.what == "sim":
        from mpc_mass.bench import bench_sim

        result = bench_sim(args.duration, args.formulation)
        if args.json:
            print(json.dumps(result))
            return 0
        print(format_table([result], [
            ("formulation", "formulation", "s"), ("realtime_factor", "RT factor", ".2f"),
            ("tick_ms", "tick [ms]", ".3f"),
            ("qp_median_ms", "QP med [ms]", ".3f"), ("qp_p99_ms", "QP p99 [ms]", ".3f"),
            ("generator_median_ms", "gen med [ms]", ".3f"), ("other_ms", "rest [ms]", ".3f"),
            ("qp_backend", "QP backend", "s"),
        ]))
        print(f"\n{result['robot']} / {result['scenario']}, {result['duration_s']:g} s at 1 kHz;"
              " RT factor = simulated s per wall s;"
              " rest = perception, kinematics, logging, integration (mean per tick)")
        return 0
    if args.what == "mpc":
        from mpc_mass.bench import bench_mpc

        duration = args.duration if args.duration != 5.0 else 1.0
        result = bench_mpc(tuple(args.horizons or [10, 20, 40]), duration_s=duration,
                           solvers=tuple(args.solvers) if args.solvers else None)
        if args.out:
            write_json(result, args.out)
        if args.json:
            print(json.dumps(result))
            return 0
        print(format_table([{k: float("nan") if v is None else v for k, v in r.items()} for r in result["rows"]], [
            ("solver", "solver", "s"), ("N", "N", "d"), ("solves", "solves", "d"),
            ("solve_median_ms", "median [ms]", ".2f"), ("solve_p99_ms", "p99 [ms]", ".2f"),
            ("iterations_median", "iter", ".0f"), ("eval_share", "eval share", ".2f"), ("failures", "fail", "d"),
            ("m_u_mean", "m_u mean [kg]", ".4f"), ("ratio_to_gradient_step", "x gradient step", ".0f"),
        ]))
        ref = result["converged_reference"]
        print(f"\nclosed loop, {result['robot']} / {result['scenario']}, {result['duration_s']:g} s (fatrop: half),"
              f" replanning at {result['rate_hz']:g} Hz; eval share = time in function evaluations / solve time;"
              f" null-space gradient step: {result['gradient_step_median_ms']:.3f} ms;"
              f" converged reference ({ref['solver']}, N = {ref['N']}): m_u mean {ref['m_u_mean']:.4f} kg")
        own = result.get("reduced_converged_reference")
        if own:
            print(f"the reduced rows' own OCP converged ({own['solver']}, N = {own['N']}): m_u mean "
                  f"{own['m_u_mean']:.4f} kg")
        for row in result["rows"]:
            if row["N"] == 20 and row["m_u_vs_converged_pct"] is not None:
                print(f"  {row['solver']}, N = 20: m_u mean {row['m_u_vs_converged_pct']:+.2f} % vs converged IPOPT,"
                      f" {row['m_u_vs_own_converged_pct']:+.3f} % vs its own OCP converged")
        for key, goal in result["goals"].items():
            print(f"  goal {key} ({goal['solver']}): {goal['ratio_to_gradient_step']:.1f} x gradient step"
                  f" (goal <= {goal['goal_ratio']:g}), m_u mean {goal['m_u_vs_own_converged_pct']:+.3f} % vs its"
                  f" own OCP converged, {goal['m_u_vs_converged_pct']:+.2f} % vs converged IPOPT on the full one"
                  f" (goal within {goal['goal_pct']:g} %)")
        return 0
    if args.what == "sweep":
        from mpc_mass.bench import bench_sweep

        result = bench_sweep(args.sweep, tuple(args.workers))
        if args.json:
            print(json.dumps(result))
            return 0
        print(format_table(result["runs"], [
            ("workers", "workers", "d"), ("cells", "cells", "d"), ("wall_s", "wall [s]", ".2f"),
            ("cells_per_s", "cells/s", ".3f"), ("speedup", "x 1st", ".2f"),
        ]))
        print(f"\n{result['sweep']}; LocalCluster of single-threaded worker processes, started and warmed before"
              f" timing; same summary values: {result['same_values']}")
        return 0
    if args.what == "dynamics":
        result = bench_dynamics(args.robots or None, batch=args.batch)
        if args.json:
            print(json.dumps(result))
            return 0
        print(format_table(result["robots"], [
            ("name", "robot", "s"), ("nv", "nv", "d"),
            ("pinocchio_mu_crba_us", "pin m_u crba [us]", ".2f"), ("pinocchio_mu_aba_us", "pin m_u aba [us]", ".2f"),
            ("compiled_mu_grad_us", "C m_u+grad [us]", ".3f"), ("vm_mu_grad_us", "VM m_u+grad [us]", ".2f"),
            ("nodes_mu_grad", "SX nodes", "d"), ("ratio", "C(m_u+grad)/pin(m_u)", ".3f"),
        ]))
        print(f"\nmedians; symbolic costs per evaluation through Function.map over {result['batch']} configurations;"
              " Pinocchio's from a Python loop (best of CRBA + Jacobian + solve and the ABA trick).")
    return 0


COMPARE_TABLE = (  # the compare table's columns; headers and formats from the registry (`mpc_mass.columns`)
    "formulation", "m_u_min", "m_u_max", "m_u_mean", "pose_error_max_mm", "orientation_error_max_deg",
    "joint_limit_violations", "torque_limit_violations", "energy_violations", "qp_failures", "failed_calls_pct",
    "generator_time_median_ms", "generator_time_p99_ms", "latency_s", "budget_misses", "realtime_ok",
    "qp_time_median_ms", "realtime_factor",
    "oracle_gap_mean_pct", "range_position_mean", "m_u_reduction_vs_fixed_max_pct", "m_u_reduction_vs_fixed_mean_pct",
)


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


# rough wall s per simulated s of one worker process on this 2-core machine (the episodes of the README's 20 s run,
# both cores busy, 2026-12-20), per oracle instant (one search per formulation and instant), and a local cluster's
# start (worker imports, the robot's, the oracle's and the solvers' builds): the estimate `compare` prints first
WALL_PER_SIM_S = {"fixed": 0.4, "nullspace_gradient": 0.7, "oracle_tracking": 0.7, "mpc": 0.8, "mpc_reduced": 0.9,
                  "mpc_rti": 1.5, "mpc_fatrop": 0.8}
WALL_PER_ORACLE_INSTANT_S = 0.17
# on a path the safety layer pairs every robot point with every human capsule each tick (pick-place: 1.1 ms a tick)
WALL_PER_SIM_S_PATH = 2.0
# per generator where a path costs more (`mpc-mass paper --moving`, 2026-12-21, two episodes at a time: mpc_path
# 26.9 s and mpc_progress 49.9 s for 9 s of pick-place-panda; fixed 14.9 s)
WALL_PER_SIM_S_PATH_BY_GENERATOR = {"mpc_reduced": 3.0, "mpc_progress": 5.5}
CLUSTER_START_S = 20.0


def expected_duration_s(request) -> float:
    """Return a rough estimate of a compare request's wall time (s) on a 2-core machine, from its plan alone: the
    formulations' episodes and oracle searches shared by the worker processes (`request.workers`), plus the
    cluster's start when there are several."""
    import os

    from mpc_mass.formulations import load_formulation, shipped_formulations
    from mpc_mass.scenarios import get_scenario

    files = request.formulations or tuple(str(p) for p in shipped_formulations())
    scenario = get_scenario(request.scenario).with_overrides(duration_s=request.duration_s, robot=request.robot)
    scenario.load_robot()  # a bad robot fails here, before anything is printed
    duration = scenario.duration_s
    total, count = 0.0, 0
    kind = scenario.task.kind
    for f in (load_formulation(f) for f in files):
        if not f.applies_to(kind):
            continue  # compare skips it (or refuses it, when named)
        count += 1
        per_s = WALL_PER_SIM_S.get(f.name, WALL_PER_SIM_S.get(f.generator, 2.0))
        path_s = WALL_PER_SIM_S_PATH_BY_GENERATOR.get(f.generator, WALL_PER_SIM_S_PATH)
        total += duration * (path_s if kind == "path" else per_s)
        if request.oracle and kind != "path":  # compare skips the oracle on a path
            total += (int(duration / request.oracle_every_s) + 1) * WALL_PER_ORACLE_INSTANT_S
    parallel = max(1, min(request.workers or os.cpu_count() or 1, count))
    return total / parallel + (CLUSTER_START_S if parallel > 1 else 0.0)


def compare_table_text(rows: list[dict]) -> str:
    """Return the table `mpc-mass compare` prints for summary rows (the lowest of each column marked with *)."""
    from mpc_mass.compare import best_per_column, marked_cells

    view = columns.text_view(COMPARE_TABLE)
    return format_table(marked_cells(rows, view, best_per_column(rows)), [(k, h, "s") for k, h, _ in view])


def _cmd_compare(args: argparse.Namespace) -> int:
    from mpc_mass.compare import CompareRequest, best_per_column, marked_cells, run_compare

    request = CompareRequest(
        formulations=tuple(args.formulations or ()), robot=args.robot, scenario=args.scenario,
        duration_s=args.duration, seed=args.seed, definition=args.definition, out=args.out,
        oracle=not args.no_oracle, oracle_every_s=args.oracle_every, wall_clock=args.wall_clock,
        workers=args.workers,
    )
    wall = expected_duration_s(request)
    amount = f"{wall / 60:.0f} min" if wall > 120 else f"{wall:.0f} s" if wall >= 10 else f"{wall:.1f} s"
    print(f"expected duration: roughly {amount} (an estimate for a 2-core machine; a first run also compiles"
          " solvers)", file=sys.stderr)
    rows, _, out = run_compare(request, echo=lambda line: print(line, file=sys.stderr))
    r0 = rows[0]
    print(f"{r0['robot']} / {r0['scenario']}, {r0['duration_s']:g} s, seed {r0['seed']},"
          f" m_u: {r0['definition']} definition at the end-effector along u\n")
    print(compare_table_text(rows))
    marks = "* lowest of its column; " if len(rows) > 1 else ""
    print(f"\n{marks}gap to oracle: mean over instants {request.oracle_every_s:g} s apart of (m_u - oracle)/oracle,"
          " in %; range pos: 0 = oracle posture, 1 = worst posture; vs fixed: reduction of max / mean m_u")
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


def _part_results_md(args: argparse.Namespace, part: str):
    """Return the results.md a `mpc-mass paper --<part>` rewrites; exit with a message when there is none yet."""
    from pathlib import Path

    from mpc_mass.paper import default_results_md

    results_md = Path(args.results) if args.results else default_results_md(Path(args.out))
    if not results_md.is_file():
        raise SystemExit(f"{results_md}: no results.md to add the {part} part to; run `mpc-mass paper` first")
    return results_md


def _cmd_paper(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mpc_mass.paper import write_paper

    figures = Path(args.out)
    if args.sweeps is not None:
        from mpc_mass.paper_sweeps import write_sweeps

        results_md = _part_results_md(args, "sweeps")
        values = write_sweeps(results_md, tuple(args.sweeps))
        print(f"wrote the sweeps part ({len(values)} values) of {results_md}")
        return 0
    if args.latency:
        from mpc_mass.paper_latency import write_paper_latency

        results_md = _part_results_md(args, "latency")
        values = write_paper_latency(figures, results_md)
        print(f"wrote the latency part ({len(values)} values) of {results_md} and latency.png in {figures}/")
        return 0
    if args.moving:
        from mpc_mass.paper_moving import RUN_FOLDER, draw_moving, run_moving

        results_md = _part_results_md(args, "moving")
        echo = lambda line: print(line, file=sys.stderr)  # noqa: E731
        run = figures / RUN_FOLDER if args.no_run else run_moving(figures, echo=echo)
        values = draw_moving(run, figures, results_md, echo=echo)
        print(f"wrote the moving part ({len(values)} values) of {results_md} and its figures in {figures}/")
        return 0
    result = write_paper(Path(args.out), fast=args.fast, results_md=Path(args.results) if args.results else None,
                         echo=lambda line: print(line, file=sys.stderr), keep_logs=args.keep_logs)
    print(f"wrote {len(result['figures'])} figure files to {result['out']}/ and {result['results_md']}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mpc_mass.sweep import load_sweep, run_sweep

    spec = load_sweep(args.sweep)
    out = Path(args.out) if args.out else Path("results") / f"sweep-{spec.name}"
    result = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, resume=args.resume)
    print(f"{len(result.rows)} cells ({len(result.ran)} run, {len(result.skipped)} already done)"
          f" in {result.wall_time_s:.1f} s; wrote {result.out}/: summary.csv, summary.parquet, stats.csv, sweep.json,"
          " cells/")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mpc_mass.sweep.tune import load_tune, run_tune

    spec = load_tune(args.tune)
    out = Path(args.out) if args.out else Path("results") / f"tune-{spec.name}"
    records = run_tune(spec, out, scheduler=args.scheduler, workers=args.workers, resume=args.resume)
    for name, r in records.items():
        print(f"{name}: chose {r['chosen'] or 'the declared values'} from {len(r['candidates'])} candidates"
              f" ({r['train_episodes']} training episodes); {r['metric']}: train {r['train_score']:.4f},"
              f" test {r['test_score']:.4f} (untuned: test {r['untuned_test_score']:.4f}); wrote {r['tuned_file']}")
    print(f"wrote {Path(out).resolve()}/tune.json")
    return 0


def _engine_arguments(p: argparse.ArgumentParser, kind: str, resume_help: str) -> None:
    """Add the sweep engine's options (--scheduler, --workers, --out, --resume) to a subcommand's parser."""
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="tcp://host:port of a running Dask scheduler, or 'serial' (default: a local cluster)")
    p.add_argument("--workers", type=int, help="local cluster: worker processes (default: one per core)")
    p.add_argument("--out", help=f"output folder (default results/{kind}-<name>)")
    p.add_argument("--resume", action="store_true", help=resume_help)


def _cmd_clairvoyant(args: argparse.Namespace) -> int:
    from mpc_mass.clairvoyant_run import run_cli

    return run_cli(args)


def build_parser() -> argparse.ArgumentParser:
    """Return the `mpc-mass` argument parser."""
    parser = argparse.ArgumentParser(prog="mpc-mass", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("compare", help="run formulations side by side on one robot and scenario")
    p.add_argument("--formulations", nargs="+", metavar="FILE",
                   help="formulation TOML files (default: all of formulations/)")
    p.add_argument("--robot", help="robot name or URDF (default: the scenario's, lwr4plus)")
    p.add_argument("--scenario", default="paper-circle", metavar="NAME_OR_FILE",
                   help="shipped scenario name ("
                   + ", ".join(sorted(f.stem for f in shipped_dir("scenarios").glob("*.toml")))
                   + ") or a scenario TOML file (default: paper-circle)")
    p.add_argument("--duration", type=float, help="episode duration in s (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed of the episode (default: the scenario's)")
    p.add_argument("--definition", default="khatib", choices=["khatib", "projected"], help="reflected-mass definition")
    p.add_argument("--out", help="output folder (default: a fresh folder under results/)")
    p.add_argument("--no-oracle", action="store_true", help="skip the oracle bounds along the logs (faster)")
    p.add_argument("--wall-clock", action="store_true",
                   help="real-time experiment: a reference takes effect after its measured compute time, not the"
                        " declared latency (results then depend on this machine and its load)")
    p.add_argument("--oracle-every", type=float, default=0.5, metavar="S",
                   help="s between oracle samples (default 0.5)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="run the formulations as parallel tasks on N local processes (default: the core count;"
                        " 1: one after the other in this process); the summary values do not depend on N")
    p.set_defaults(func=_cmd_compare)
    p = sub.add_parser("paper",
                       help="regenerate the paper's figures and results.md (seed's Fig. 2, comparison, ISO speeds)")
    p.add_argument("--out", default="paper/figures",
                   help="figures folder (default paper/figures;"
                        " results.md goes beside a folder named figures, else inside)")
    p.add_argument("--fast", action="store_true", help="the tests' plan: 1.5 s episodes, no IPOPT/fatrop MPC")
    p.add_argument("--results", metavar="FILE", help="where to write results.md (default: see --out)")
    p.add_argument("--keep-logs", action="store_true", help="keep OUT/compare/logs (~15 MB per formulation)")
    p.add_argument("--moving", action="store_true",
                   help="only the moving-task part: run every applying formulation on pick-place into OUT/moving/,"
                        " draw its figures into OUT, rewrite results.md's moving part (about 15 min on 2 cores)")
    p.add_argument("--latency", action="store_true",
                   help="only the latency part: the perception-latency study (mpc_mass.paper_latency.PAPER_STUDY)"
                        " into OUT/latency.*, results.md's latency part")
    p.add_argument("--no-run", action="store_true", help="with --moving: redraw from the run already in OUT/moving/")
    p.add_argument("--sweeps", nargs="*", metavar="DIR",
                   help="only the sweeps part of results.md: import these finished sweep / tune folders into"
                        " sweeps/ beside it, then rewrite the part from every folder there (no comparison is run)")
    p.set_defaults(func=_cmd_paper)
    p = sub.add_parser("robots", help="list the shipped robots and their reflected-mass range at home")
    p.add_argument("names", nargs="*", help="robot names (default: all)")
    p.set_defaults(func=_cmd_robots)
    p = sub.add_parser("bench", help="benchmarks (medians and ratios measured in one run)")
    p.add_argument("what", choices=["dynamics", "sim", "mpc", "sweep", "all"],
                   help="what to benchmark (all: every benchmark, one JSON with the machine's description)")
    p.add_argument("--out", help="mpc, all: also write the JSON result to this file (atomically)")
    p.add_argument("--solvers", nargs="+", help="mpc: solver rows (default: all)")
    p.add_argument("--sweep", help="sweep: a sweep file (default studies/sweeps/smoke.toml)")
    p.add_argument("--workers", nargs="+", type=int, default=[1, 2], help="sweep: worker counts (default 1 2)")
    p.add_argument("--horizons", nargs="+", type=int, help="mpc: horizons N (default 10 20 40; all: 20)")
    p.add_argument("--robots", nargs="*", help="robot names (default: all)")
    p.add_argument("--batch", type=int, default=2000, help="configurations per batch (default 2000)")
    p.add_argument("--duration", type=float, default=5.0, help="sim: episode length in s (default 5; mpc: 1)")
    p.add_argument("--formulation", default="fixed", help="sim: formulation stem in formulations/ (default fixed)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_bench)
    p = sub.add_parser("sweep", help="run a sweep file's cells (robots x scenarios x formulations x seeds) on Dask")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (e.g. studies/sweeps/smoke.toml)")
    _engine_arguments(p, "sweep", "run only the cells whose cells/<id>.json is missing")
    p.set_defaults(func=_cmd_sweep)
    p = sub.add_parser("tune", help="tune formulations' parameters with one episode budget on train seeds; report"
                                     " on test seeds")
    p.add_argument("tune", metavar="TUNE.toml", help="tune file (e.g. studies/sweeps/tune_nullspace_gradient.toml)")
    _engine_arguments(p, "tune", "reuse the episodes already in OUT/cells/")
    p.set_defaults(func=_cmd_tune)

    from mpc_mass.clairvoyant_run import add_arguments

    p = sub.add_parser("clairvoyant", help="the clairvoyant bound: one offline OCP over the episode, human known")
    add_arguments(p)
    p.set_defaults(func=_cmd_clairvoyant)

    from mpc_mass.viewer.commands import add_view_commands

    add_view_commands(sub)  # view, animate
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:  # usage errors and unwritable outputs (FileNotFoundError is an OSError)
        print(f"mpc-mass: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
