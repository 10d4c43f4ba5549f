"""Scenarios: a robot holding a task pose from a starting posture while a human moves around it.

`paper-circle` is the seed's Fig. 2 experiment. The seed reports 2.6–4.3 kg
without minimisation, so its robot did not start in the best posture of the
pose's self-motion. We hold the flange pose of q = (0, 45, 0, −90, 0, 45, 0)°
on `lwr4plus` (ISIR inertias) with the elbow swivelled: the starting posture
is the inverse-kinematics solution of that same pose nearest to
q ≈ (43, 79, −79, −90, 79, 80, −45)°. Its Khatib reflected mass at the flange
along the human's direction spans about 2.3–4.6 kg over the circle (the
seed's band), while the best posture of the same pose stays at 2.2–2.9 kg.

Why this swivel and not the elbow at joint 3 ≈ −107°: a scan of the pose's
self-motion manifold (`mpc_mass.oracle.scan_self_motion`) shows that from
−107° the descent of m_u drives joint 6 (index 5) into its 120° limit, where a
gradient method stays stuck (measured: only 11 % lower maximum). From −79°
the way down to the best postures is free of limits, which is the situation
the seed's experiment shows (its robot reached 2.5–2.8 kg).

The human walks one full 1.2 m circle around the base in the default 20 s
(0.377 m/s), so every direction is visited once.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from mpc_mass.kinematics import frame_pose, solve_ik
from mpc_mass.robots import Robot


@dataclass(frozen=True)
class HumanSpec:
    """The human: its motion (a `mpc_mass.human` motion kind and parameters), height and sensing."""

    motion: str = "circle"
    params: dict = field(default_factory=dict)
    height_m: float = 1.75
    latency_s: float = 0.0
    noise_std_m: float = 0.0
    dropout_rate_hz: float = 0.0  # mean dropouts per s of sensed time (`mpc_mass.human.Sensor`)
    dropout_max_s: float = 0.0  # the longest dropout, s (durations uniform in (0, max], at most 0.5 s)


@dataclass(frozen=True)
class Scenario:
    """An episode's set-up: robot, task pose, starting posture, human, duration (s) and seed."""

    name: str
    robot: str
    duration_s: float
    seed: int
    human: HumanSpec
    task_q_deg: tuple[float, ...] | None = None  # posture whose EE placement is the task pose (None: home)
    start_q_deg: tuple[float, ...] | None = None  # guess for the starting posture holding that pose
    perception: str = "ee"  # "ee": closest point to the end-effector (the seed); "arm": whole arm
    description: str = ""

    def __post_init__(self):
        if self.perception not in ("ee", "arm"):
            raise ValueError(f"scenario {self.name!r}: perception must be 'ee' or 'arm', got {self.perception!r}")
        if not self.duration_s > 0:
            raise ValueError(f"scenario {self.name!r}: duration_s must be positive, got {self.duration_s}")

    def with_overrides(
        self, *, duration_s: float | None = None, seed: int | None = None, robot: str | None = None
    ) -> Scenario:
        """Return a copy with another duration, seed or robot (another robot holds its own home pose)."""
        changes: dict = {}
        if duration_s is not None:
            changes["duration_s"] = float(duration_s)
        if seed is not None:
            changes["seed"] = int(seed)
        if robot is not None and robot != self.robot:
            changes.update(robot=robot, task_q_deg=None, start_q_deg=None)
        return dataclasses.replace(self, **changes)

    def task_and_start(self, robot: Robot) -> tuple[pin.SE3, np.ndarray]:
        """Return the task pose (world placement of the EE) and the starting posture q0 (nq) that holds it."""
        task_q = robot.q_home if self.task_q_deg is None else robot.q_from_angles(np.radians(self.task_q_deg))
        target = frame_pose(robot, task_q)
        if self.start_q_deg is None:
            return target, task_q.copy()
        return target, solve_ik(robot, target, robot.q_from_angles(np.radians(self.start_q_deg)))


CIRCLE_RADIUS_M = 1.2
SCENARIOS: Mapping[str, Scenario] = MappingProxyType(
    {
        "paper-circle": Scenario(
            name="paper-circle",
            robot="lwr4plus",
            duration_s=20.0,
            seed=0,
            human=HumanSpec(
                "circle",
                {"radius": CIRCLE_RADIUS_M, "speed": 2 * math.pi * CIRCLE_RADIUS_M / 20.0, "phase0": math.pi / 2},
            ),
            task_q_deg=(0, 45, 0, -90, 0, 45, 0),
            start_q_deg=(43.0, 79.0, -79.0, -90.0, 79.0, 80.0, -45.0),
            description=(
                "seed Fig. 2: LWR 4+ holds a flange pose, elbow swivelled; "
                "the human walks a 1.2 m circle around the base"
            ),
        ),
        "approach": Scenario(
            name="approach",
            robot="lwr4plus",
            duration_s=15.0,
            seed=0,
            human=HumanSpec(
                "approach",
                {"start_distance": 2.2, "stop_distance": 0.9, "speed": 0.5, "dwell": 2.0, "bearing": math.pi / 2},
            ),
            task_q_deg=(0, 45, 0, -90, 0, 45, 0),
            start_q_deg=(43.0, 79.0, -79.0, -90.0, 79.0, 80.0, -45.0),
            description="the human walks toward the robot from +y, stops 0.9 m from the base, walks back",
        ),
    }
)


def get_scenario(name: str) -> Scenario:
    """Return the registered scenario `name`; raise listing the known ones."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known scenarios: {sorted(SCENARIOS)}")
    return SCENARIOS[name]
