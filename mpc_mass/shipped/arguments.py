"""`type=` functions for the command line's arguments: numbers in their range, names of shipped files.

argparse reports what they raise with the flag the user typed (`argument --duration: must be a positive number,
got '-1'`) and exit code 2, before any heavy import: this module needs only the standard library and
`mpc_mass.shipped` (the names are checked against the shipped folders, with "did you mean" suggestions).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

from mpc_mass.shipped import find_file, unknown_name_message


def _parse(text: str, kind: type, what: str):
    """Return `kind(text)`; raise an ArgumentTypeError saying `what` was expected."""
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def positive_float(text: str) -> float:
    """Return `text` as a finite number > 0."""
    value = _parse(text, float, "a number")
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """Return `text` as an integer >= 1."""
    value = _parse(text, int, "an integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """Return `text` as an integer >= 0 (a random seed)."""
    value = _parse(text, int, "an integer")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return value


def shipped_name(kind: str, suffixes: tuple[str, ...] = (".toml",)) -> Callable[[str], str]:
    """Return a type accepting a shipped `kind` name (`x`, `x.toml`) or an existing file ending in one of `suffixes`.

    The value stays the text the user gave (the loader reads the file later); an unknown name is refused with the
    loaders' message (`mpc_mass.shipped.unknown_name_message`: close matches, then the valid names).
    """

    def check(text: str) -> str:
        path = find_file(kind, text)
        if path is None or (Path(text).is_file() and path.suffix not in suffixes):
            raise argparse.ArgumentTypeError(unknown_name_message(kind, text))
        return text

    check.__name__ = kind.removesuffix("s")  # argparse's own messages name the type
    return check


robot_name = shipped_name("robots", (".toml", ".urdf"))
formulation_name = shipped_name("formulations")
scenario_name = shipped_name("scenarios")
sweep_name = shipped_name("sweeps")
tune_name = shipped_name("tunes")
