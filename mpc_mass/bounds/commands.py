"""`mpc-mass clairvoyant` (a compare run folder, a scenario, or a finished sweep) and `mpc-mass fixed-best`: their
arguments and their runs.

The solver's modules (CasADi, Pinocchio) are imported by the run, not here: the command line's help and usage
errors stay light.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from mpc_mass.shipped.arguments import positive_float, positive_int, robot_name, scenario_name

KNOT_DT_S = 0.1  # s, the default of --knot-dt: `ClairvoyantSettings.knot_dt` (a test checks they agree)
# the defaults of `mpc-mass path-bound` (`path_dp.PathBoundSettings`'s; a test checks they agree)
PATH_BOUND = {"samples": 10, "postures": 25, "speeds": 30, "yaw_offsets_deg": (-30.0, -15.0, 15.0, 30.0),
              "time_step_s": 0.1, "wait_s": 2.0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add `mpc-mass clairvoyant`'s arguments to its subparser."""
    p.add_argument("run_dir", nargs="?", metavar="RUN_DIR",
                   help="a compare run folder: bound its scenario, add the gap columns to its summary.csv")
    p.add_argument("--scenario", metavar="NAME_OR_FILE", type=scenario_name,
                   help="bound this scenario instead (written into --out)")
    p.add_argument("--sweep", metavar="SWEEP_DIR", help="bound the first --humans seeds of a finished sweep folder and"
                   " score every variant's cell against them (clairvoyant.csv there; mpc_mass.bounds.sweep)")
    p.add_argument("--humans", type=positive_int, default=10, help="with --sweep: how many seeds (default 10)")
    p.add_argument("--robot", type=robot_name, help="with --scenario: robot name (default: the scenario's)")
    p.add_argument("--duration", type=positive_float,
                   help="with --scenario: episode length in s (default: the scenario's)")
    p.add_argument("--out", help="with --scenario: output folder (default results/clairvoyant-<scenario>)")
    p.add_argument("--knot-dt", type=positive_float, default=KNOT_DT_S, metavar="S",
                   help=f"s between knots (default {KNOT_DT_S:g})")
    p.add_argument("--objective", choices=["mean", "max"], default="mean", help="mean (default) or max m_u")
    p.add_argument("--warm-start", choices=["hold", "oracle"], default="hold",
                   help="hold: the starting posture at every knot (default); oracle: the oracle's postures")
    p.add_argument("--definition", choices=["khatib", "projected"],
                   help="reflected-mass definition (default: the run's, else khatib)")


def run_cli(args: argparse.Namespace, echo=print) -> int:
    """Run `mpc-mass clairvoyant`; return the exit code (ValueError on bad arguments, raised before the solver's
    imports)."""
    if sum(x is not None for x in (args.run_dir, args.scenario, args.sweep)) != 1:
        raise ValueError("give a compare RUN_DIR, --scenario NAME_OR_FILE or --sweep SWEEP_DIR (one of them)")
    if args.run_dir is not None and (args.robot or args.duration or args.out):
        raise ValueError("--robot, --duration and --out go with --scenario; a RUN_DIR gives them itself")
    if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
        raise ValueError(f"--out {args.out}: is an existing file, not a folder; give a folder")
    from mpc_mass.bounds.clairvoyant import ClairvoyantSettings
    from mpc_mass.bounds.files import add_gaps_to_run, csv_name, run_scenario, solve_into
    from mpc_mass.episode.scenarios import get_scenario

    if args.sweep is not None:
        from mpc_mass.bounds.sweep import FILE, gap_stats, sweep_clairvoyant

        settings = ClairvoyantSettings(knot_dt=args.knot_dt, objective="mean", definition=args.definition or "khatib",
                                       warm_start=args.warm_start)
        rows = sweep_clairvoyant(args.sweep, args.humans, settings, echo=echo)
        for s in gap_stats(rows):
            echo(f"  {s['variant']}: gap to clairvoyant {s['mean_pct']:.1f} % (95 % CI [{s['ci_low_pct']:.1f}, "
                 f"{s['ci_high_pct']:.1f}]) over {s['n']} humans")
        echo(f"wrote {Path(args.sweep) / FILE}")
        return 0
    if args.run_dir is not None:
        folder = Path(args.run_dir)
        scenario = run_scenario(folder)
        definition = args.definition or json.loads((folder / "config.json").read_text()).get("definition", "khatib")
    else:
        scenario = get_scenario(args.scenario).with_overrides(duration_s=args.duration, robot=args.robot)
        folder = Path(args.out) if args.out else Path("results") / f"clairvoyant-{scenario.name}"
        definition = args.definition or "khatib"
    settings = ClairvoyantSettings(knot_dt=args.knot_dt, objective=args.objective, definition=definition,
                                   warm_start=args.warm_start)
    solve_into(folder, scenario, settings, echo=echo)
    if args.run_dir is not None:
        for row in add_gaps_to_run(folder):
            gaps = {k: row[k] for k in ("gap_to_clairvoyant_pct", "gap_to_clairvoyant_max_pct", "oracle_gap_mean_pct")
                    if row.get(k) not in (None, "")}
            echo(f"  {row['formulation']}: " + ", ".join(f"{k} {float(v):.1f}" for k, v in gaps.items()))
        echo(f"wrote {folder / csv_name(settings.objective)} and updated {folder / 'summary.csv'}")
    else:
        echo(f"wrote {folder / csv_name(settings.objective)}")
    return 0


def _cmd_clairvoyant(args: argparse.Namespace) -> int:
    return run_cli(args)


def run_fixed_best(args: argparse.Namespace, echo=print) -> int:
    """Run `mpc-mass fixed-best`: scan the scenario's start pose's self-motion, print the table; `--write` stores the
    best posture in the scenario file's `[baselines]` (a hold task: the walk bound's best constant posture)."""
    from mpc_mass.episode.logs import write_atomic
    from mpc_mass.episode.scenarios import get_scenario, scenario_path

    scenario = get_scenario(args.scenario)
    if scenario.task.kind == "hold":
        from mpc_mass.bounds.walk_bound import POSTURES, walk_bound, with_hold_baselines

        result = walk_bound(scenario, postures=args.postures or POSTURES)
        echo(f"fixed_best of {scenario.name} (a hold task, mpc_mass.bounds.walk_bound): {len(result.postures)} "
             "postures of the held pose's self-motion, the mean allowed contact speed at the end-effector over the "
             "declared motion [m/s], q [deg]")
        for label, k, speed in (("start posture", result.start, result.start_mean),
                                ("best constant", result.best_constant, result.constant_mean)):
            angles = ", ".join(f"{math.degrees(v):.1f}" for v in result.theta[k])
            echo(f"  {label:<14} {speed:.4f}  [{angles}]")
        update = with_hold_baselines
    else:
        from mpc_mass.bounds.posture_scan import format_scan, scan_fixed_best, with_baselines

        result = scan_fixed_best(scenario, postures=args.postures or 21, samples=args.samples, bound=args.bound)
        echo(format_scan(result))
        update = with_baselines
    if args.write:
        path = scenario_path(args.scenario)
        write_atomic(path, update(path.read_text(encoding="utf-8"), result))
        echo(f"wrote [baselines] fixed_best_q_deg into {path.resolve()}")
    return 0


def run_arm_bound(args: argparse.Namespace, echo=print) -> int:
    """Run `mpc-mass arm-bound`: print the scenario's whole-arm power-and-force-limiting bound task times."""
    from mpc_mass.bounds.arm_bound import scenario_arm_bound
    from mpc_mass.episode.scenarios import ScenarioError, get_scenario

    scenario = get_scenario(args.scenario)
    if scenario.task.kind != "path":
        raise ScenarioError(f"scenario {scenario.name!r} ({scenario.source}): arm-bound needs a path task "
                            f"(task.kind = 'path'), got {scenario.task.kind!r}")
    times = scenario_arm_bound(scenario, samples=args.samples, postures=args.postures)
    echo(f"{scenario.name}: whole-arm bound under power and force limiting (every body x every capsule at t = 0, "
         "no stop credit, mpc_mass.bounds.arm_bound)")
    labels = {"nominal_s": "nominal profile (no limit)", "start_s": "start posture's branch",
              "fixed_best_s": "fixed_best's branch", "iso_constant_s": "fixed_best's branch, ISO's M/2 + m_L",
              "best_s": f"per-sample best of {args.postures} self-motion postures"}
    for key, label in labels.items():
        echo(f"  {label:<48} {times[key]:8.3f} s")
    echo(f"  per-sample best against fixed_best: {times['gain_pct']:.1f} % faster")
    return 0


def run_path_clairvoyant(args: argparse.Namespace, echo=print) -> int:
    """Run `mpc-mass path-clairvoyant`: print the path task's branch and free-posture plan times and the gain between
    them (`mpc_mass.bounds.path_clairvoyant`); `--json FILE` writes them with their checks."""
    import dataclasses

    from mpc_mass.bounds.path_clairvoyant import PathClairvoyantSettings
    from mpc_mass.bounds.path_plan_check import posture_gain
    from mpc_mass.episode.logs import write_atomic
    from mpc_mass.episode.provenance import package_versions
    from mpc_mass.episode.scenarios import ScenarioError, get_scenario

    scenario = get_scenario(args.scenario)
    if scenario.task.kind != "path":
        raise ScenarioError(f"scenario {scenario.name!r} ({scenario.source}): path-clairvoyant needs a path task "
                            f"(task.kind = 'path'), got {scenario.task.kind!r}; a hold task: mpc-mass clairvoyant")
    settings = PathClairvoyantSettings(samples=args.samples)
    result = posture_gain(scenario, settings)
    echo(f"{scenario.name}: the clairvoyant path NLP ({args.samples} samples per segment, the person known, "
         "mpc_mass.bounds.path_clairvoyant)")
    for key in ("branch", "free"):
        plan, check = result[key], result[f"{key}_check"]
        echo(f"  {key:<7} {plan.task_time_s:8.3f} s  {plan.status} ({plan.iterations} iterations, {plan.wall_s:.0f} s)"
             f"  pair ratio {check.pair_ratio:.4f} at the samples, {check.pair_ratio_mid:.4f} halfway")
    echo(f"  free posture against the branch: {result['gain_pct']:.2f} % faster")
    if args.json:
        record = {"scenario": scenario.name, "robot": scenario.robot, "settings": dataclasses.asdict(settings),
                  "gain_pct": result["gain_pct"], "arclength_m": result["arclength_m"].tolist(),
                  "versions": package_versions()}
        for key in ("branch", "free"):
            plan = result[key]
            record[key] = {"task_time_s": plan.task_time_s, "status": plan.status, "iterations": plan.iterations,
                           "wall_s": plan.wall_s, "pairs_kept": plan.pairs_kept, "t": plan.t.tolist(),
                           "c": plan.c.tolist(), "theta": plan.theta.tolist(),
                           "check": dataclasses.asdict(result[f"{key}_check"])}
        write_atomic(Path(args.json), json.dumps(record, indent=1))
        echo(f"wrote {args.json}")
    return 0


def run_path_bound(args: argparse.Namespace, echo=print) -> int:
    """Run `mpc-mass path-bound`: print a path scenario's posture-path bound (`mpc_mass.bounds.path_dp`), with
    `--run` a compare run's capture of it; `--json FILE` writes them with the free plan and the versions."""
    import dataclasses

    from mpc_mass.bounds.path_dp import PathBoundSettings, path_bound, score_run
    from mpc_mass.episode.logs import write_atomic
    from mpc_mass.episode.provenance import package_versions
    from mpc_mass.episode.scenarios import ScenarioError, get_scenario

    if (args.scenario is None) == (args.sweep is None):
        raise ValueError("give a SCENARIO or --sweep SWEEP_DIR (one of them)")
    settings = PathBoundSettings(samples=args.samples, postures=args.postures, speeds=args.speeds,
                                 yaw_offsets_deg=tuple(args.yaw_offsets), time_step_s=args.time_step,
                                 wait_s=args.wait)
    if args.sweep is not None:
        from mpc_mass.bounds.path_sweep import FILE, path_stats, sweep_path_bound

        rows = sweep_path_bound(args.sweep, settings, humans=args.humans, echo=echo)
        for r in path_stats(rows):
            share = "" if r["share_pct"] is None else (f": {r['share_pct']:.0f} % of it (95 % CI "
                                                       f"{r['share_ci_low_pct']:.0f} to {r['share_ci_high_pct']:.0f})")
            echo(f"  {r['variant']:<28} {r['n']:3d} people  {r['gain_mean_pct']:+6.2f} % vs fixed_best, bound "
                 f"{r['bound_mean_pct']:.2f} %{share}, {r['contact_people']} people with a contact violation")
        echo(f"wrote {Path(args.sweep) / FILE}")
        return 0
    scenario = get_scenario(args.scenario)
    if scenario.task.kind != "path":
        raise ScenarioError(f"scenario {scenario.name!r} ({scenario.source}): path-bound needs a path task "
                            f"(task.kind = 'path'), got {scenario.task.kind!r}; a hold task: mpc-mass walk-bound")
    bound = path_bound(scenario, settings)
    s = bound.summary()
    echo(f"{scenario.name}: the posture-path bound ({s['branches']} IK branches, {args.samples} samples per segment, "
         f"{args.speeds} speed levels, the person known, every pair under power and force limiting; "
         f"mpc_mass.bounds.path_dp; {s['wall_s']:.0f} s)")
    for key, label in (("branch_s", "fixed_best's branch alone"), ("constant_s", "the best single branch"),
                       ("free_s", "branches switched freely")):
        echo(f"  {label:<28} {s[key]:8.3f} s")
    echo(f"  free against fixed_best's branch: {s['gain_pct']:.2f} % faster ({s['switches']} switches)")
    scored = score_run(bound, args.run) if args.run else None
    for r in scored or ():
        echo(f"    {r['formulation']:<28} {r['task_time_s']:7.3f} s  {r['vs_fixed_best_pct']:+6.2f} % vs fixed_best  "
             + ("" if r["capture_pct"] is None else f"{r['capture_pct']:6.0f} % of the bound's gain  ")
             + f"contact/SSM violation ticks {r['contact_violations']}/{r['ssm_violations']}")
    if args.json:
        plan = bound.free
        record = {**s, "settings": dataclasses.asdict(settings), "versions": package_versions(),
                  "free_plan": {"branch": plan.branch.tolist(), "speed": plan.speed.tolist(), "t": plan.t.tolist(),
                                "wait": plan.wait.tolist()}}
        if scored is not None:
            record["run"] = {"dir": str(args.run), "formulations": scored}
        write_atomic(Path(args.json), json.dumps(record, indent=1))
        echo(f"wrote {args.json}")
    return 0


def run_walk_bound(args: argparse.Namespace, echo=print) -> int:
    """Run `mpc-mass walk-bound`: print a hold scenario's walk bound (`mpc_mass.bounds.walk_bound`); `--json FILE`
    writes its summary with the settings and versions."""
    from mpc_mass.bounds.walk_bound import contact_of, score_run, walk_bound
    from mpc_mass.episode.logs import write_atomic
    from mpc_mass.episode.provenance import package_versions
    from mpc_mass.episode.scenarios import ScenarioError, get_scenario

    if (args.sweep is None) == (args.scenario is None):
        raise ValueError("give a SCENARIO or --sweep SWEEP_DIR (one of them)")
    if args.sweep is not None:
        from mpc_mass.bounds.walk_sweep import FILE, sweep_walk_bound, walk_stats

        rows = sweep_walk_bound(args.sweep, step_s=args.step, postures=args.postures, echo=echo)
        for s in walk_stats(rows):
            echo(f"  {s['variant']:<26} {s['n']} humans: {s['gain_mean_pct']:+.1f} % over the best constant posture "
                 f"(room {s['room_mean_pct']:.1f} %), {s['share_mean_pct']:.0f} % of the room, lowest speed "
                 f"{s['lowest_mean_m_s']:.3f} m/s on average")
        echo(f"wrote {Path(args.sweep) / FILE}")
        return 0
    scenario = get_scenario(args.scenario)
    if scenario.task.kind != "hold":
        raise ScenarioError(f"scenario {scenario.name!r} ({scenario.source}): walk-bound needs a hold task "
                            f"(task.kind = 'hold'), got {scenario.task.kind!r}; a path task: mpc-mass arm-bound")
    rotor = None if args.rotor is None else args.rotor == "on"
    scenario = scenario.with_overrides(robot=args.robot, rotor_inertia=rotor)
    bound = walk_bound(scenario, step_s=args.step, postures=args.postures)
    summary = bound.summary()
    echo(f"{scenario.name} on {summary['robot']} (rotor inertia {'on' if summary['rotor_inertia'] else 'off'}): the "
         "end-effector's allowed contact speed, mean over the person's declared motion (mpc_mass.bounds.walk_bound)")
    for key, label in (("start_mean_m_s", "start posture held"), ("constant_mean_m_s", "best constant posture"),
                       ("tracking_mean_m_s", "best posture path within the joint speeds"),
                       ("free_mean_m_s", "best posture at every sample (free)")):
        echo(f"  {label:<44} {summary[key]:7.3f} m/s")
    echo(f"  posture path against the best constant posture: {summary['tracking_vs_constant_pct']:.1f} % faster")
    echo("  closest regions: " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in summary["regions"].items()))
    scored = None
    if args.run:
        scored = score_run(bound, args.run, contact_of(scenario))
        echo(f"  the run {args.run}: mean allowed speed at the end-effector, its gain over the best constant posture "
             "and its share of the posture path's room")
        for r in scored:
            echo(f"    {r['formulation']:<26} {r['mean_speed_m_s']:7.3f} m/s  {r['vs_constant_pct']:+6.1f} %  "
                 f"{r['share_of_room_pct']:6.0f} % of the room, lowest {r['lowest_speed_m_s']:.3f} m/s")
    if args.json:
        record = {**summary, "settings": {"step_s": args.step, "postures": args.postures},
                  "versions": package_versions()}
        if scored is not None:
            record["run"] = {"dir": str(args.run), "formulations": scored}
        write_atomic(Path(args.json), json.dumps(record, indent=1))
        echo(f"wrote {args.json}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `clairvoyant`, `fixed-best`, `arm-bound`, `path-clairvoyant`, `path-bound` and `walk-bound` to the command
    line's subparsers."""
    p = sub.add_parser("clairvoyant", help="the clairvoyant bound: one offline OCP over the episode, human known")
    add_arguments(p)
    p.set_defaults(func=_cmd_clairvoyant)
    p = sub.add_parser("fixed-best", help="the fixed_best baseline's posture: scan the start pose's self-motion for "
                       "the shortest time-optimal bound (path tasks) or the highest mean allowed speed (hold tasks)")
    p.add_argument("scenario", metavar="SCENARIO", type=scenario_name, help="a shipped scenario's name or a file")
    p.add_argument("--write", action="store_true", help="store the best posture in the scenario file ([baselines] "
                   "fixed_best_q_deg, which formulations with start = 'fixed_best' start from)")
    p.add_argument("--postures", type=positive_int, help="postures spread along the self-motion (default 21 on a "
                   "path, 120 on a hold task; the start posture is added)")
    p.add_argument("--samples", type=positive_int, default=41, help="bound samples per path leg (default 41)")
    p.add_argument("--bound", choices=("auto", "chest", "arm", "path"), default="auto", help="the speed limit of "
                   "the bound: chest (the chest's contact speed at the tool), arm (the whole arm under power and force "
                   "limiting, as arm-bound, the person as at t = 0), path (path-bound's program on the posture's "
                   "branch alone, the person's declared motion), auto (default: arm where the scenario's "
                   "braking_fraction is 0, else chest)")
    p.set_defaults(func=run_fixed_best)
    p = sub.add_parser("arm-bound", help="the whole-arm time-optimal bound of a path task under power and force "
                       "limiting (every robot body, every region, no stop credit)")
    p.add_argument("scenario", metavar="SCENARIO", type=scenario_name, help="a shipped scenario's name or a file")
    p.add_argument("--postures", type=positive_int, default=15, help="self-motion postures per sample for the "
                   "per-sample best (default 15)")
    p.add_argument("--samples", type=positive_int, default=41, help="bound samples per path leg (default 41)")
    p.set_defaults(func=run_arm_bound)
    p = sub.add_parser("path-clairvoyant", help="a path task's clairvoyant NLP: the free posture against the start "
                       "posture's branch on one grid, the person's motion known (minutes per solve)")
    p.add_argument("scenario", metavar="SCENARIO", type=scenario_name, help="a shipped scenario's name or a file")
    p.add_argument("--samples", type=positive_int, default=20, help="samples per path segment (default 20)")
    p.add_argument("--json", metavar="FILE", help="write both plans, their checks and the gain to FILE")
    p.set_defaults(func=run_path_clairvoyant)
    p = sub.add_parser("path-bound", help="a path task's posture-path bound: dynamic programming over IK branches, "
                       "path samples and speeds, the person's motion known (a minute or two)")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", type=scenario_name,
                   help="a shipped scenario's name or a file (or --sweep)")
    p.add_argument("--sweep", metavar="SWEEP_DIR", help="instead: bound every person of a finished path sweep and "
                   "score its cells against their fixed_best (path_bound.csv there; mpc_mass.bounds.path_sweep)")
    p.add_argument("--humans", type=positive_int, help="with --sweep: only the first n seeds (default all)")
    p.add_argument("--samples", type=positive_int, default=PATH_BOUND["samples"],
                   help=f"samples per path segment (default {PATH_BOUND['samples']})")
    p.add_argument("--postures", type=positive_int, default=PATH_BOUND["postures"], help="IK branches spread along "
                   f"the first pose's self-motion per yaw offset (default {PATH_BOUND['postures']}; fixed_best's too)")
    p.add_argument("--speeds", type=positive_int, default=PATH_BOUND["speeds"],
                   help=f"path-speed levels (default {PATH_BOUND['speeds']})")
    p.add_argument("--yaw-offsets", type=float, nargs="*", default=list(PATH_BOUND["yaw_offsets_deg"]),
                   metavar="DEG", help="on a yaw-free task, the tool turned about its axis by these besides 0 "
                   f"(default {' '.join(f'{y:g}' for y in PATH_BOUND['yaw_offsets_deg'])})")
    p.add_argument("--time-step", type=positive_float, default=PATH_BOUND["time_step_s"], metavar="S",
                   help=f"s between the person's samples (default {PATH_BOUND['time_step_s']:g})")
    p.add_argument("--wait", type=float, default=PATH_BOUND["wait_s"], metavar="S", help="the longest wait at rest "
                   f"for the person to move, s (default {PATH_BOUND['wait_s']:g}; at a segment's end or where blocked)")
    p.add_argument("--run", metavar="RUN_DIR", help="also score a `mpc-mass compare` run of the scenario: each "
                   "formulation's task time against its fixed_best and its share of the bound's gain")
    p.add_argument("--json", metavar="FILE", help="write the summary, the free plan, settings, versions (and --run's "
                   "scores) to FILE")
    p.set_defaults(func=run_path_bound)
    p = sub.add_parser("walk-bound", help="a hold task's bound while the person moves: the end-effector's allowed "
                       "contact speed, best constant posture against the best posture path (seconds)")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", type=scenario_name,
                   help="a shipped scenario's name or a file (or --sweep)")
    p.add_argument("--sweep", metavar="SWEEP_DIR", help="instead: bound every human of a finished hold sweep and score "
                   "its cells (walk_bound.csv there; mpc_mass.bounds.walk_sweep)")
    p.add_argument("--robot", type=robot_name, help="robot name (default: the scenario's; another robot holds its "
                   "home pose)")
    p.add_argument("--rotor", choices=("on", "off"), help="rotor inertia (default: the robot file's)")
    p.add_argument("--step", type=positive_float, default=0.1, metavar="S", help="s between samples (default 0.1)")
    p.add_argument("--postures", type=positive_int, default=120, help="postures spread along the self-motion "
                   "(default 120; the start posture is added)")
    p.add_argument("--run", metavar="RUN_DIR", help="also score a `mpc-mass compare` run of the scenario: each "
                   "formulation's mean allowed speed at the end-effector from its log, and its share of the room")
    p.add_argument("--json", metavar="FILE", help="write the summary, settings, versions (and --run's scores) to FILE")
    p.set_defaults(func=run_walk_bound)
