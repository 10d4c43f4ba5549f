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
