"""mpc_mass: which use of a redundant arm's redundancy keeps its reflected mass toward a human lowest.

Public entry points: `load_robot`, `Robot`, `SymbolicRobot`, `reflected_mass`
(numeric, Pinocchio), and the `mpc_mass.safety.iso15066` module.

The public names are imported on first use (PEP 562), so that `import mpc_mass.cli` and the command line's help,
version and usage errors need neither CasADi nor Pinocchio; `from mpc_mass import load_robot` works as before.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__version__ = "0.1.0"

_PUBLIC = {  # public name -> the module defining it
    "DEFINITIONS": "mpc_mass.model.symbolic",
    "Robot": "mpc_mass.model.robots",
    "RobotError": "mpc_mass.model.robots",
    "SymbolicRobot": "mpc_mass.model.symbolic",
    "horizontal_directions": "mpc_mass.model.reflected_mass",
    "load_robot": "mpc_mass.model.robots",
    "reflected_mass": "mpc_mass.model.reflected_mass",
    "reflected_mass_directions": "mpc_mass.model.reflected_mass",
    "reflected_mass_gradient_fd": "mpc_mass.model.reflected_mass",
    "registry": "mpc_mass.model.robots",
}
__all__ = [
    "DEFINITIONS",
    "Robot",
    "RobotError",
    "SymbolicRobot",
    "horizontal_directions",
    "load_robot",
    "reflected_mass",
    "reflected_mass_directions",
    "reflected_mass_gradient_fd",
    "registry",
]  # = the keys of _PUBLIC (a test checks it)

if TYPE_CHECKING:  # what type checkers and editors see; at run time `__getattr__` imports them on first use
    from mpc_mass.model.reflected_mass import (
        horizontal_directions,
        reflected_mass,
        reflected_mass_directions,
        reflected_mass_gradient_fd,
    )
    from mpc_mass.model.robots import Robot, RobotError, load_robot, registry
    from mpc_mass.model.symbolic import DEFINITIONS, SymbolicRobot


def __getattr__(name: str):
    """Return a public name, importing its module on first use (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    """Return the module's names, the not yet imported public ones included."""
    return sorted(set(globals()) | set(__all__))
