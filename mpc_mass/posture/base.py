"""The contract between the simulator and a posture generator (do-mpc style: they meet only at `make_step`).

A generator receives an `Observation` at its own rate and returns a
`PostureReference` for the shared QP's posture task; it reports named event
counts through `counters()` (the summary shows them generically).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from mpc_mass.human import HumanBody, Motion, PerceivedHuman
from mpc_mass.ocp.plan import Plan

CONTEXT_DEFINITION = "context"  # a generator setting meaning "the episode's reflected-mass definition"
# field metadata of a generator setting added after sweeps were committed, whose default reproduces the episodes of
# before: a sweep cell's id leaves the field out while it holds that default, so those cells keep their ids
ID_NEUTRAL_DEFAULT = "id_neutral_default"


@dataclass(frozen=True)
class Context:
    """What a generator may know of the episode besides the state: the task and the human's motion."""

    target: pin.SE3  # task pose of the end-effector, world
    q0: np.ndarray  # starting posture (nq)
    definition: str = "khatib"  # the episode's reflected-mass definition
    human_motion: Motion | None = None  # the scenario's motion (perfect-knowledge prediction only)
    human_body: HumanBody | None = None  # the scenario's body (with human_motion: the true future)
    period_s: float = 1e-3  # how often the generator is called (1 / its rate), s
    task_kind: str = "hold"  # the scenario's task: "hold" (target fixed) or "path" (target moves: Observation.target)
    # a path task's `mpc_mass.episode.path.PathProgress` (its `preview` predicts the target), or None
    path: Any = None
    safety: Any = None  # the episode's `mpc_mass.safety.layer.SafetySettings` (its path-speed cap can be predicted)
    free_axes: tuple[str, ...] = ()  # the tool rotations the task leaves free (`mpc_mass.control.TaskAxes`)
    surfaces: tuple = ()  # the scenario's rigid surfaces (`mpc_mass.safety.contact.Surface`): clamping contacts

    def reject_free_axes(self, generator: str) -> None:
        """Raise ValueError when the task frees a tool axis: generator `generator` does not support that yet."""
        if self.free_axes:
            raise ValueError(f"formulation {generator!r} does not support free_axes yet (the task frees "
                             f"{list(self.free_axes)}); use fixed, nullspace_gradient or oracle_tracking, or "
                             "free_axes = []")

    def resolve_definition(self, requested: str) -> str:
        """Return the definition a generator minimises: `requested`, or the episode's when it is "context"."""
        return self.definition if requested == CONTEXT_DEFINITION else requested


@dataclass(frozen=True)
class BindingPair:
    """The safety layer's binding contact pair at a tick (perceived; the least slack v_allowed − v_robot), world, SI."""

    link: str  # "tool" (the tool sphere about the end-effector point) or the link capsule's joint frame
    robot_point: np.ndarray  # the robot body's closest point to the person, m
    u: np.ndarray  # unit direction robot point → person
    m_robot: float  # the pair's reflected mass m_R, kg
    v_allowed: float  # its allowed robot closing speed, m/s


@dataclass(frozen=True)
class Observation:
    """State and perception at one control tick (world frame, SI)."""

    t: float  # s
    q: np.ndarray  # nq
    v: np.ndarray  # nv, rad/s
    u: np.ndarray  # unit direction robot point → human, world
    d: float  # human–robot distance, m
    robot_point: np.ndarray  # closest robot point, world, m
    human_point: np.ndarray  # closest human point, world, m
    human_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))  # m/s, world
    region: str = "unknown"  # ISO/TS 15066 body region facing the robot
    robot_link: str = "ee"  # the closest robot point's frame: "ee" (end-effector perception), else its joint frame
    human: PerceivedHuman | None = None  # the perceived human (capsules or a point cloud), world
    target: pin.SE3 | None = None  # a path task's pose target at this tick (None: hold, the context's target)
    motion_direction: np.ndarray | None = None  # a path task's unit direction of motion of the EE, world (None: hold)
    path_state: Any = None  # a path task's `mpc_mass.episode.path.PathState` at this tick (None: hold)
    binding: BindingPair | None = None  # a path task's binding contact pair this tick (None: no safety layer)


@dataclass(frozen=True)
class PostureReference:
    """A posture reference for the QP's posture task: q_des (nq) and v_des (nv, rad/s), or a plan to follow."""

    q_des: np.ndarray
    v_des: np.ndarray
    info: dict = field(default_factory=dict)  # generator-specific diagnostics (logged when numeric)
    plan: Plan | None = None  # when given, the reference at time t is the plan's state at t

    def at(self, t: float, q_from_angles: Callable[[np.ndarray], np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Return (q_des nq, v_des nv) at time t (s): the plan interpolated, or the fixed reference."""
        if self.plan is None:
            return self.q_des, self.v_des
        theta, v = self.plan.at(t)
        return q_from_angles(theta), v


class PostureGenerator(ABC):
    """A posture generator: `make_step(observation) -> PostureReference`, and the named counts it keeps."""

    @abstractmethod
    def make_step(self, obs: Observation) -> PostureReference:
        """Return the posture reference for this observation."""

    def counters(self) -> dict[str, int]:
        """Return named event counts of the episode so far (e.g. failed solves); reported in the summary."""
        return {}
