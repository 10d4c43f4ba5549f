"""The data folders shipped with the package: `robots/`, `formulations/`, `scenarios/` (and `sweeps/`).

In the repository they are top-level folders (the project's layout; `sweeps/` is `studies/sweeps/`); this
package holds symbolic links to them, which setuptools follows when it builds a wheel, so the same
`importlib.resources` lookup finds them in a source checkout, an editable install and an installed wheel.

Light on purpose (the standard library only): the command line checks names against these folders before it
imports anything heavy. `unknown_name_message` is the one error text for a name that is neither a file nor a
shipped one, with "did you mean" suggestions, used by the loaders and by the command line alike.
"""

from __future__ import annotations

import difflib
import importlib.resources
import os
from pathlib import Path

# kind -> folder: the tune files (`tune_*.toml`) live beside the sweep files, in sweeps/
FOLDERS = {"robots": "robots", "formulations": "formulations", "scenarios": "scenarios", "sweeps": "sweeps",
           "tunes": "sweeps"}
KINDS = tuple(FOLDERS)
TUNE_PREFIX = "tune_"  # a file of sweeps/ whose stem starts with it is a tune file, the others are sweep files
# e.g. MPC_MASS_ROBOTS=/my/robots overrides the folder (MPC_MASS_SWEEPS: the sweep and tune files' folder)
ENV = {kind: f"MPC_MASS_{folder.upper()}" for kind, folder in FOLDERS.items()}
# kind -> (the noun of one, the other files it accepts besides the shipped names)
NOUNS = {
    "robots": ("robot", "a path to a .urdf or .toml file"),
    "formulations": ("formulation", "a path to a formulation .toml file"),
    "scenarios": ("scenario", "a path to a scenario .toml file"),
    "sweeps": ("sweep", "a path to a sweep .toml file"),
    "tunes": ("tune", "a path to a tune .toml file"),
}


def shipped_dir(kind: str) -> Path:
    """Return the folder of shipped `kind` files (the environment variable `MPC_MASS_<FOLDER>` overrides it)."""
    if kind not in KINDS:
        raise ValueError(f"unknown data folder {kind!r}; choose one of {KINDS}")
    env = os.environ.get(ENV[kind])
    if env:
        return Path(env)
    return Path(str(importlib.resources.files(__name__).joinpath(FOLDERS[kind])))


def shipped_files(kind: str) -> dict[str, Path]:
    """Return the shipped `kind` TOML files by name (file stem), sorted by name (sweeps: not the `tune_*` files)."""
    files = {p.stem: p for p in sorted(shipped_dir(kind).glob("*.toml"))}
    if FOLDERS[kind] == "sweeps":
        files = {k: p for k, p in files.items() if k.startswith(TUNE_PREFIX) == (kind == "tunes")}
    return files


def find_file(kind: str, name_or_path: str | os.PathLike) -> Path | None:
    """Return the file `name_or_path` names: an existing path, or a shipped `kind` file by bare name (`x`, `x.toml`).

    None when it is neither (the caller raises its own error, with `unknown_name_message`).
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_files(kind)
    stem = path.name.removesuffix(".toml")
    return shipped[stem] if path.parent == Path(".") and stem in shipped else None


def close_names(name: str | os.PathLike, choices) -> list[str]:
    """Return up to three of `choices` close to `name` (its file stem, without `.toml`), closest first."""
    stem = Path(name).name.removesuffix(".toml")
    return difflib.get_close_matches(stem, list(choices), n=3, cutoff=0.6)


def did_you_mean(name: str | os.PathLike, choices) -> str:
    """Return " (did you mean 'a'?)" or " (did you mean 'a' or 'b'?)" for the `choices` close to `name`, else ""."""
    close = [repr(c) for c in close_names(name, choices)]
    if not close:
        return ""
    listed = close[0] if len(close) == 1 else f"{', '.join(close[:-1])} or {close[-1]}"
    return f" (did you mean {listed}?)"


def unknown_name_message(kind: str, name_or_path: str | os.PathLike) -> str:
    """Return the error for a `kind` name that is neither a file nor shipped: suggestions, then the valid names."""
    noun, other = NOUNS[kind]
    key = os.fspath(name_or_path)
    known = sorted(shipped_files(kind))
    return (f"unknown {noun} {key!r}{did_you_mean(key, known)}; known {noun}s: {known} (in {shipped_dir(kind)}),"
            f" or {other}")
