"""The QP's tasks: each returns the rows (A, b) of its weighted least-squares term ‖A y − b‖² on a block y of x.

x = [a; τ]; `block` names the part a task acts on ("a": rad/s², "tau": N m).
Every task reads the tick's `ControlState` and `TaskReference` and nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pinocchio as pin

from mpc_mass.control.state import ControlState, TaskReference


@dataclass(frozen=True)
class PoseTask:
    """End-effector pose: residual √w (J a + J̇v − ẍ*), ẍ* = ẍ_ff + kp e + kd (ẋ_des − ẋ), world axes."""

    name: ClassVar[str] = "pose"
    block: ClassVar[str] = "a"
    kp_pos: float
    kd_pos: float
    kp_rot: float
    kd_rot: float
    weight: float
    rows: int = 6

    def __post_init__(self) -> None:
        object.__setattr__(self, "_kp", np.repeat([self.kp_pos, self.kp_rot], 3))
        object.__setattr__(self, "_kd", np.repeat([self.kd_pos, self.kd_rot], 3))

    @staticmethod
    def error(state: ControlState, target: pin.SE3) -> np.ndarray:
        """Return e (6,): p_des − p (m) and log3(R_des Rᵀ) (rad), both in world axes."""
        pose = state.placement
        return np.concatenate([target.translation - pose.translation, pin.log3(target.rotation @ pose.rotation.T)])

    def commanded_acceleration(self, state: ControlState, reference: TaskReference) -> np.ndarray:
        """Return ẍ* (6,): m/s² and rad/s², world axes (target twist and feed-forward default to zero)."""
        twist, feed_forward = reference.target_twist, reference.target_acceleration
        twist_error = -state.twist if twist is None else twist - state.twist
        acc = self._kp * self.error(state, reference.target) + self._kd * twist_error
        return acc if feed_forward is None else acc + feed_forward

    def objective(self, state: ControlState, reference: TaskReference) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (6 × nv, 6) on a: √w J a − √w (ẍ* − J̇v)."""
        s = math.sqrt(self.weight)
        return s * state.J, s * (self.commanded_acceleration(state, reference) - state.drift)


@dataclass(frozen=True)
class PostureTask:
    """Posture regularisation: residual √w (a − a*), a* = kp (q_des ⊖ q) + kd (v_des − v), rad/s².

    This is the acceleration form of the seed's posture torque
    τ = kp (q_des − q) − kd v (there v_des = 0): a joint PD whose torque is
    M a*, i.e. the seed's law with its gains shaped by the mass matrix
    (K_p = M kp, K_d = M kd). The weight is low, so the QP realises a* only in
    the pose task's null space, which is where the seed applies it.
    """

    name: ClassVar[str] = "posture"
    block: ClassVar[str] = "a"
    model: pin.Model
    kp: float
    kd: float
    weight: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "_A", math.sqrt(self.weight) * np.eye(self.model.nv))

    @property
    def rows(self) -> int:
        """Return the number of residual rows (nv)."""
        return self.model.nv

    def reference_acceleration(self, state: ControlState, reference: TaskReference) -> np.ndarray:
        """Return a* (nv,), rad/s²; q_des ⊖ q is Pinocchio's `difference` (continuous joints wrap)."""
        return (self.kp * pin.difference(self.model, state.q, reference.q_des)
                + self.kd * (reference.v_des - state.v))

    def objective(self, state: ControlState, reference: TaskReference) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (nv × nv, nv) on a: √w a − √w a*."""
        return self._A, math.sqrt(self.weight) * self.reference_acceleration(state, reference)


@dataclass(frozen=True)
class TorqueRegularisation:
    """Torque regularisation: residual √w τ, N m (keeps the problem strictly convex in τ)."""

    name: ClassVar[str] = "torque"
    block: ClassVar[str] = "tau"
    nv: int
    weight: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rows", (math.sqrt(self.weight) * np.eye(self.nv), np.zeros(self.nv)))

    @property
    def rows(self) -> int:
        """Return the number of residual rows (nv)."""
        return self.nv

    def objective(self, state: ControlState, reference: TaskReference) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (nv × nv, nv) on τ: √w τ − 0."""
        return self._rows
