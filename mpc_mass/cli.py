"""`mpc-mass` command line: compare | paper | robots | bench | sweep | tune | clairvoyant | path-clairvoyant |
path-bound | walk-bound | fixed-best | arm-bound | view | animate.

Dispatch only: each command's arguments and run live beside what it runs (each module's `add_commands`).
"""

from __future__ import annotations

import argparse
import sys

from mpc_mass import bench_cli, compare_cli
from mpc_mass.bounds import commands as bounds_commands
from mpc_mass.model import commands as model_commands
from mpc_mass.paper import commands as paper_commands
from mpc_mass.sweep import commands as sweep_commands
from mpc_mass.viewer.commands import add_view_commands

COMMANDS = (compare_cli, paper_commands, model_commands, bench_cli, sweep_commands, bounds_commands)


def package_version() -> str:
    """Return the installed distribution's version (importlib.metadata), else the package's `__version__`."""
    import importlib.metadata

    try:
        return importlib.metadata.version("mpc_mass")
    except importlib.metadata.PackageNotFoundError:  # a source tree on the path, not installed
        from mpc_mass import __version__

        return __version__


class _VersionAction(argparse.Action):
    """`--version`: print `mpc-mass <version>` and exit (the version is looked up only when asked)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog} {package_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """Return the `mpc-mass` argument parser."""
    parser = argparse.ArgumentParser(prog="mpc-mass", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action=_VersionAction, help="print the package's version and exit")
    sub = parser.add_subparsers(dest="command", required=True)
    for part in COMMANDS:
        part.add_commands(sub)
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
