"""What a result records of where it came from: the installed versions of the packages it depends on."""

from __future__ import annotations

import importlib.metadata
import platform

from mpc_mass.model.compile import compile_flags

PACKAGES = ("mpc_mass", "casadi", "pin", "example-robot-data", "numpy", "cvxpy", "cvxpygen", "matplotlib", "coal")


def package_versions() -> dict[str, str]:
    """Return the installed versions of the packages a result depends on, Python's, and the compiled functions'
    C flags (`mpc_mass.model.compile.compile_flags`)."""
    out = {"python": platform.python_version(), "compile_flags": " ".join(compile_flags())}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out
