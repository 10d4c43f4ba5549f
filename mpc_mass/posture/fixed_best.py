"""`fixed_best`: the best constant posture, chosen offline — the posture reference is the episode's start posture.

The posture is the scenario's stored `[baselines] fixed_best_q_deg` (`mpc-mass fixed-best SCENARIO --write`): on a
path, the posture of the task pose's self-motion at t = 0 with the shortest time-optimal bound
(`mpc_mass.bounds.posture_scan`); on a hold task, the posture of the held pose's self-motion with the highest mean
allowed contact speed at the end-effector over the person's motion (`mpc_mass.bounds.walk_bound`), the person as
the scenario declares them. Its module's `START` makes every formulation of this generator start
there (`mpc_mass.formulations`), so the context's q0 is that posture; the generator holds it with zero velocity
for the whole task, like `fixed` holds the scenario's start posture.
"""

from __future__ import annotations

from dataclasses import dataclass

from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context
from mpc_mass.posture.fixed import Fixed

START = "fixed_best"  # the formulation's required `start` (`mpc_mass.episode.scenarios.Scenario.task_and_start`)


@dataclass(frozen=True)
class Settings:
    """`fixed_best` has no parameters."""


def make_generator(robot: Robot, settings: Settings, context: Context) -> Fixed:
    """Return `fixed`'s generator: it holds the context's q0, here the stored fixed_best posture the episode starts
    from."""
    return Fixed(robot, context)
