"""`mpc-mass paper`: regenerate the paper's figures and results.md, or one of its parts."""

from __future__ import annotations

import argparse
import sys


def _part_results_md(args: argparse.Namespace, part: str):
    """Return the results.md a `mpc-mass paper --<part>` rewrites; exit with a message when there is none yet."""
    from pathlib import Path

    from mpc_mass.paper.build import default_results_md

    results_md = Path(args.results) if args.results else default_results_md(Path(args.out))
    if not results_md.is_file():
        raise SystemExit(f"{results_md}: no results.md to add the {part} part to; run `mpc-mass paper` first")
    return results_md


def _cmd_paper(args: argparse.Namespace) -> int:
    from pathlib import Path

    from mpc_mass.paper.build import write_paper

    figures = Path(args.out)
    if args.sweeps is not None:
        from mpc_mass.paper.sweeps import write_sweeps

        results_md = _part_results_md(args, "sweeps")
        values = write_sweeps(results_md, tuple(args.sweeps))
        print(f"wrote the sweeps part ({len(values)} values) of {results_md}")
        return 0
    if args.path_clairvoyant is not None:
        from mpc_mass.paper.path_clairvoyant import write_path_clairvoyant

        results_md = _part_results_md(args, "path-clairvoyant")
        values = write_path_clairvoyant(results_md, tuple(args.path_clairvoyant))
        print(f"wrote the path-clairvoyant part ({len(values)} values) of {results_md}")
        return 0
    if args.path_bound is not None:
        from mpc_mass.paper.path_bound import write_path_bound

        results_md = _part_results_md(args, "path-bound")
        values = write_path_bound(results_md, tuple(args.path_bound))
        print(f"wrote the path-bound part ({len(values)} values) of {results_md}")
        return 0
    if args.latency:
        from mpc_mass.paper.latency import write_paper_latency

        results_md = _part_results_md(args, "latency")
        values = write_paper_latency(figures, results_md)
        print(f"wrote the latency part ({len(values)} values) of {results_md} and latency.png in {figures}/")
        return 0
    if args.moving:
        from mpc_mass.paper.moving import RUN_FOLDER, draw_moving, run_moving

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


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `paper` to the command line's subparsers."""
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
                   help="only the latency part: the perception-latency study (mpc_mass.paper.latency.PAPER_STUDY)"
                        " into OUT/latency.*, results.md's latency part")
    p.add_argument("--no-run", action="store_true", help="with --moving: redraw from the run already in OUT/moving/")
    p.add_argument("--sweeps", nargs="*", metavar="DIR",
                   help="only the sweeps part of results.md: import these finished sweep / tune folders into"
                        " sweeps/ beside it, then rewrite the part from every folder there (no comparison is run)")
    p.add_argument("--path-clairvoyant", nargs="*", metavar="FILE",
                   help="only the path-clairvoyant part: import these `mpc-mass path-clairvoyant --json` records into"
                        " path_clairvoyant/ beside results.md, replay every record's plans in the loop (three"
                        " episodes each) and rewrite the part")
    p.add_argument("--path-bound", nargs="*", metavar="FILE",
                   help="only the path-bound part: import these `mpc-mass path-bound --json` records into path_bound/"
                        " beside results.md and rewrite the part from every record there (nothing is run)")
    p.set_defaults(func=_cmd_paper)
