"""`mpc-mass bench`: its arguments, and the tables it prints of `mpc_mass.bench`'s results."""

from __future__ import annotations

import argparse
import json

from mpc_mass.shipped.arguments import (
    formulation_name,
    positive_float,
    positive_int,
    robot_name,
    scenario_name,
    sweep_name,
)
from mpc_mass.tables import format_table


def _cmd_bench(args: argparse.Namespace) -> int:
    from mpc_mass.bench import bench_dynamics, write_json

    if args.what == "all":
        from mpc_mass.bench import bench_all
        from mpc_mass.paper.bench_page import markdown_tables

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
        rows = result["rows"]
        phases = list(rows[0]["phase_ms"])
        table = [{**r, **{f"phase_{p}": v for p, v in r["phase_ms"].items()}} for r in rows]
        print(format_table(table, [
            ("scenario", "scenario", "s"), ("task", "task", "s"), ("realtime_factor", "RT factor", ".2f"),
            ("tick_ms", "tick [ms]", ".3f")] + [(f"phase_{p}", p, ".3f") for p in phases] + [
            ("tick_over_bare_dynamics", "x bare", ".0f"), ("tick_over_floor", "x floor", ".1f"),
            ("numpy_pairs_over_compiled", "x NumPy pairs", ".2f"),
            ("pinocchio_kinematics_over_compiled", "x Pinocchio kin.", ".2f"),
        ]))
        print(f"\n{rows[0]['formulation']} on {rows[0]['robot']}, {rows[0]['duration_s']:g} s at 1 kHz per scenario;"
              " RT factor = simulated s per wall s; phases in ms per tick; x bare / x floor: the tick over the bare"
              " dynamics / over the fewest Python calls a tick needs, both timed right after the episode; x NumPy"
              " pairs / x Pinocchio kin.: the same episode's tick with the pair law's NumPy reference / with"
              " Pinocchio's kinematics, over the shipped tick")
        return 0
    if args.what == "counts":
        from mpc_mass.bench.counts import bench_counts

        result = bench_counts(args.formulation, tuple(args.scenarios) if args.scenarios else None)
        if args.out:
            write_json(result, args.out)
        if args.json:
            print(json.dumps(result))
            return 0
        print(format_table(result["rows"], [
            ("scenario", "scenario", "s"), ("tick_instructions", "tick [instr]", ",d"),
            ("bare_dynamics_instructions", "bare dynamics [instr]", ",d"),
            ("floor_instructions", "floor [instr]", ",d"),
            ("tick_over_bare_dynamics", "x bare", ".1f"), ("tick_over_floor", "x floor", ".2f"),
        ]))
        lengths = result["rows"][0]["lengths"]
        print(f"\n{result['rows'][0]['formulation']}; {result['counter']}: per tick, the difference of episodes of"
              f" {lengths[0]} and {lengths[1]} ticks; per call / state, of as many bare-dynamics calls and floor"
              " states (mpc_mass.bench.counts); repeatable to within 1 %, not a time")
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
    if args.what == "oracle":
        from mpc_mass.bench.oracle import bench_oracle

        result = bench_oracle()
        if args.json:
            print(json.dumps(result))
            return 0
        print(format_table([result], [
            ("scenario", "scenario", "s"), ("starts", "starts", "d"),
            ("compiled_ms_per_instant", "compiled [ms]", ".1f"), ("vm_ms_per_instant", "VM [ms]", ".1f"),
            ("vm_over_compiled", "VM / compiled", ".2f"), ("max_m_u_diff_kg", "max |dm_u| [kg]", ".1e"),
        ]))
        print(f"\nthe oracle's lowest and highest m_u at one instant (ms: median over {result['rounds']} rounds of"
              f" {result['instants']} directions), its NLP compiled to C against the CasADi virtual machine")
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


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `bench` to the command line's subparsers."""
    p = sub.add_parser("bench", help="benchmarks (medians and ratios measured in one run)")
    p.add_argument("what", choices=["dynamics", "sim", "counts", "mpc", "oracle", "sweep", "all"],
                   help="what to benchmark (counts: the tick's instructions under valgrind's callgrind; all: every"
                        " benchmark but counts, one JSON with the machine's description)")
    p.add_argument("--out", help="counts, mpc, all: also write the JSON result to this file (atomically)")
    p.add_argument("--scenarios", nargs="+", type=scenario_name, metavar="SCENARIO",
                   help="counts: scenario names or files (default paper-circle pick-place)")
    p.add_argument("--solvers", nargs="+", help="mpc: solver rows (default: all)")
    p.add_argument("--sweep", type=sweep_name, metavar="NAME_OR_FILE",
                   help="sweep: a shipped sweep name or a sweep file (default smoke)")
    p.add_argument("--workers", nargs="+", type=positive_int, default=[1, 2], help="sweep: worker counts (default 1 2)")
    p.add_argument("--horizons", nargs="+", type=positive_int, help="mpc: horizons N (default 10 20 40; all: 20)")
    p.add_argument("--robots", nargs="*", type=robot_name, help="robot names (default: all)")
    p.add_argument("--batch", type=positive_int, default=2000, help="configurations per batch (default 2000)")
    p.add_argument("--duration", type=positive_float, default=5.0,
                   help="sim: episode length in s (default 5; mpc: 1)")
    p.add_argument("--formulation", default="fixed", type=formulation_name,
                   help="sim, counts: shipped formulation name or formulation file (default fixed)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_bench)
