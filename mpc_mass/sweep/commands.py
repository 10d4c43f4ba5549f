"""`mpc-mass sweep` and `mpc-mass tune`: their arguments and runs on Dask."""

from __future__ import annotations

import argparse

from mpc_mass.shipped import shipped_files
from mpc_mass.shipped.arguments import positive_int, sweep_name, tune_name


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
    p.add_argument("--workers", type=positive_int, help="local cluster: worker processes (default: one per core)")
    p.add_argument("--out", help=f"output folder (default results/{kind}-<name>)")
    p.add_argument("--resume", action="store_true", help=resume_help)


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Add `sweep` and `tune` to the command line's subparsers."""
    p = sub.add_parser("sweep", help="run a sweep file's cells (robots x scenarios x formulations x seeds) on Dask")
    p.add_argument("sweep", metavar="SWEEP", type=sweep_name,
                   help=f"a shipped sweep ({', '.join(sorted(shipped_files('sweeps')))}) or a sweep TOML file")
    _engine_arguments(p, "sweep", "run only the cells whose cells/<id>.json is missing")
    p.set_defaults(func=_cmd_sweep)
    p = sub.add_parser("tune", help="tune formulations' parameters with one episode budget on train seeds; report"
                                     " on test seeds")
    p.add_argument("tune", metavar="TUNE", type=tune_name,
                   help=f"a shipped tune file ({', '.join(sorted(shipped_files('tunes')))}) or a tune TOML file")
    _engine_arguments(p, "tune", "reuse the episodes already in OUT/cells/")
    p.set_defaults(func=_cmd_tune)
