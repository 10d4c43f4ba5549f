"""The data folders shipped with the package: `robots/`, `formulations/` (and `scenarios/`).

In the repository they are top-level folders (the project's layout); this
package holds symbolic links to them, which setuptools follows when it builds
a wheel, so the same `importlib.resources` lookup finds them in a source
checkout, an editable install and an installed wheel.
"""

from __future__ import annotations

import importlib.resources
import os
from pathlib import Path

KINDS = ("robots", "formulations", "scenarios")
ENV = {kind: f"MPC_MASS_{kind.upper()}" for kind in KINDS}  # e.g. MPC_MASS_ROBOTS=/my/robots overrides the folder


def shipped_dir(kind: str) -> Path:
    """Return the folder of shipped `kind` files (the environment variable `MPC_MASS_<KIND>` overrides it)."""
    if kind not in KINDS:
        raise ValueError(f"unknown data folder {kind!r}; choose one of {KINDS}")
    env = os.environ.get(ENV[kind])
    if env:
        return Path(env)
    return Path(str(importlib.resources.files(__name__).joinpath(kind)))


def shipped_files(kind: str) -> dict[str, Path]:
    """Return the shipped `kind` TOML files by name (file stem), sorted by name."""
    return {p.stem: p for p in sorted(shipped_dir(kind).glob("*.toml"))}


def find_file(kind: str, name_or_path: str | os.PathLike) -> Path | None:
    """Return the file `name_or_path` names: an existing path, or a shipped `kind` file by bare name (`x`, `x.toml`).

    None when it is neither (the caller raises its own error, listing `shipped_files(kind)`).
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_files(kind)
    stem = path.name.removesuffix(".toml")
    return shipped[stem] if path.parent == Path(".") and stem in shipped else None
