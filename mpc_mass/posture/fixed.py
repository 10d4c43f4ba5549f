"""`fixed`: the baseline — the posture reference is the starting posture; no mass minimisation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context, Observation, PostureGenerator, PostureReference


@dataclass(frozen=True)
class Settings:
    """`fixed` has no parameters."""


class Fixed(PostureGenerator):
    """Returns (q0, 0) at every step."""

    def __init__(self, robot: Robot, context: Context):
        self._reference = PostureReference(np.asarray(context.q0, dtype=float).copy(), np.zeros(robot.nv))

    def make_step(self, obs: Observation) -> PostureReference:
        """Return the starting posture with zero velocity."""
        return self._reference


def make_generator(robot: Robot, settings: Settings, context: Context) -> Fixed:
    """Return the `fixed` generator."""
    return Fixed(robot, context)
