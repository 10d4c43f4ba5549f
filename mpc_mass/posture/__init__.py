"""Posture generators: one module per formulation, each proposing (q_des, v_des) to the shared QP.

A generator module `mpc_mass.posture.<name>` defines

* `Settings`: a frozen dataclass of its parameters (units in the field comments),
  validated in `__post_init__`, filled from the formulation TOML's `[settings]`;
* `make_generator(robot, settings, context) -> PostureGenerator`.

The simulator calls `make_step(observation)` at the generator's own rate and
holds the last reference in between (do-mpc style: the generator and the
simulator meet only there).
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from types import ModuleType
from typing import Protocol

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class Context:
    """What a generator may know of the episode besides the state: the task and the human's motion."""

    target: pin.SE3  # task pose of the end-effector, world
    q0: np.ndarray  # starting posture (nq)
    definition: str = "khatib"  # reflected-mass definition the generator minimises
    human_motion: object | None = None  # the scenario's motion (perfect-knowledge prediction only)
    human_body: object | None = None  # the scenario's HumanBody (with human_motion: the true future)
    dt: float = 1e-3  # control period of the simulator, s
    period: float = 1e-3  # s, how often the generator is called (1 / its rate)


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
    robot_link: str = "ee"  # which robot capsule/point is closest
    human: object | None = None  # the perceived human: world CapsuleSet (or an N×3 point cloud)


@dataclass(frozen=True)
class Plan:
    """A planned joint trajectory from time t0 (s): per-DoF angles θ and v at N+1 knots dt apart, a on N intervals."""

    t0: float
    dt: float
    theta: np.ndarray  # (N+1)×nv, rad
    v: np.ndarray  # (N+1)×nv, rad/s
    a: np.ndarray  # N×nv, rad/s²

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Return (θ, v) at time t, exact for the double integrator inside the horizon, held at rest beyond it."""
        s = t - self.t0
        n = len(self.a)
        if s >= n * self.dt:
            return self.theta[-1], np.zeros_like(self.v[-1])
        k = max(0, min(n - 1, int(s // self.dt)))
        r = s - k * self.dt
        return (self.theta[k] + self.v[k] * r + 0.5 * self.a[k] * r * r, self.v[k] + self.a[k] * r)


@dataclass(frozen=True)
class PostureReference:
    """A posture reference for the QP's posture task: q_des (nq) and v_des (nv, rad/s), or a plan to follow."""

    q_des: np.ndarray
    v_des: np.ndarray
    info: dict = field(default_factory=dict)  # generator-specific diagnostics (logged when numeric)
    plan: Plan | None = None  # when given, the reference at time t is the plan's state at t

    def at(self, t: float, q_from_angles) -> tuple[np.ndarray, np.ndarray]:
        """Return (q_des nq, v_des nv) at time t (s): the plan interpolated, or the fixed reference."""
        if self.plan is None:
            return self.q_des, self.v_des
        theta, v = self.plan.at(t)
        return q_from_angles(theta), v


class PostureGenerator(Protocol):
    """Anything with `make_step(observation) -> PostureReference`."""

    def make_step(self, obs: Observation) -> PostureReference: ...


def available() -> tuple[str, ...]:
    """Return the names of the generator modules shipped in `mpc_mass.posture`."""
    return tuple(sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")))


def generator_module(name: str) -> ModuleType:
    """Return the module of generator `name`; raise listing the available generators."""
    if name not in available():
        raise ValueError(f"unknown posture generator {name!r}; available: {list(available())}")
    return importlib.import_module(f"{__name__}.{name}")
