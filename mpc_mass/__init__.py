"""mpc_mass: which use of a redundant arm's redundancy keeps its reflected mass toward a human lowest.

Public entry points: `load_robot`, `Robot`, `SymbolicRobot`, `reflected_mass`
(numeric, Pinocchio), and the `iso15066` module.
"""

from mpc_mass.model.reflected_mass import (
    horizontal_directions,
    reflected_mass,
    reflected_mass_directions,
    reflected_mass_gradient_fd,
)
from mpc_mass.model.robots import Robot, RobotError, load_robot, registry
from mpc_mass.model.symbolic import DEFINITIONS, SymbolicRobot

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
]
__version__ = "0.1.0"
