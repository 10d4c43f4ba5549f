"""The records of one closed-loop tick, one per phase (`mpc_mass.episode.simulate`): what was sensed, the masses,
the reference, the torque, the safety layer's pairs and cap, and the whole tick as logged."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from mpc_mass.control import ControlState, QPResult
from mpc_mass.episode.path import TaskTarget
from mpc_mass.human import PerceivedHuman, Perception
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.point_kinematics import PointKinematics
from mpc_mass.model.tick_kinematics import RobotTick
from mpc_mass.posture import PostureReference
from mpc_mass.safety import layer as iso_safety


@dataclass(frozen=True)
class Sensed:
    """Phase 1 of a tick: time (s), the control state (kinematics once), chol(M), the perception and the human.

    `truth` is the closest pair to the true human and `true_human` that human (the perceived `perception` and
    `human` themselves under perfect perception); `kin` the robot's tick (every phase reads the robot there) and
    `links` its link capsules (world, m).
    """

    t: float
    state: ControlState
    chol_M: np.ndarray
    perception: Perception
    human: PerceivedHuman
    truth: Perception
    true_human: PerceivedHuman
    kin: RobotTick
    links: CapsuleSet


@dataclass(frozen=True)
class Masses:
    """Phase 2: m_u at the EE (kg: both definitions, the episode's); the facing point's kinematics, m_u; E_max (J).

    m_u_true: the episode's m_u at the EE along the true direction u (kg), what the metrics score.
    """

    m_u_khatib: float
    m_u_projected: float
    m_u: float
    point: PointKinematics
    m_point: float
    e_max: float
    m_u_true: float


@dataclass(frozen=True)
class Replanned:
    """Phase 3: the posture reference in force, whether the generator ran this tick, its wall time (ms)."""

    reference: PostureReference
    ran: bool
    gen_ms: float
    info: dict | None = None  # the diagnostics of the reference computed this tick (it may take effect later)


@dataclass(frozen=True)
class Controlled:
    """Phase 4: the QP's result and the applied (saturated) torque (N m)."""

    result: QPResult
    tau: np.ndarray


@dataclass(frozen=True)
class Safe:
    """Phase 3 (moving tasks): the tick's pose target, next path speed (m/s), cap (m/s), contact pairs.

    `pairs` are against the perceived human, `true_pairs` against the true one (the same object under perfect
    perception); `limited`: the cap cut the next speed below what the profile alone allowed.
    """

    target: TaskTarget
    sdot_next: float
    cap: float
    limited: bool
    pairs: iso_safety.Pairs | None
    true_pairs: iso_safety.Pairs | None
    rows: iso_safety.EnergyRowsBound | None


@dataclass(frozen=True)
class TickRecord:
    """One tick, phase by phase: what the log row is made of."""

    sensed: Sensed
    masses: Masses
    replanned: Replanned
    controlled: Controlled
    safe: Safe | None = None


# The tick's phases in the order the loop runs them (`PhaseClock`, `EpisodeLog.phase_wall_s`).
PHASES = ("sense", "masses", "safety", "generator", "qp", "record", "integrate")


class PhaseClock:
    """The wall time of each phase of the tick, summed over an episode (s): reported beside the results (`mpc-mass
    bench sim`), never read by the simulation."""

    def __init__(self) -> None:
        self.total = dict.fromkeys(PHASES, 0.0)

    def run(self, phase: str, fn, *args):
        """Return fn(*args), its wall time added to `phase`."""
        start = time.perf_counter()
        out = fn(*args)
        self.total[phase] += time.perf_counter() - start
        return out
