"""The QP's tasks: each returns the rows (A, b) of its weighted least-squares term ‖A y − b‖² on a block y of x.

x = [a; τ]; `block` names the part a task acts on ("a": rad/s², "tau": N m).
Every task reads the tick's `ControlState` and `TaskReference` and nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pinocchio as pin

from mpc_mass.control.state import ControlState, TaskReference

TOOL_AXES = {"roll": 0, "pitch": 1, "yaw": 2}  # a rotation's tool-frame axis: x, y, z
FREE_AXES = ("yaw",)  # the rotations a pose task may leave free (`[task] free_axes`); roll, pitch: not yet
TINY_SINE = 1e-12  # |r × r_des| below this: the tool axis is (anti)parallel to its target


def check_free_axes(free_axes) -> tuple[str, ...]:
    """Return `free_axes` as a tuple; ValueError naming the valid choices for an unknown or repeated entry."""
    axes = tuple(free_axes)
    bad = [a for a in axes if a not in FREE_AXES]
    if bad or len(set(axes)) != len(axes):
        raise ValueError(f"free_axes must list distinct entries of {list(FREE_AXES)}, got {list(axes)!r}")
    return axes


@dataclass(frozen=True)
class TaskAxes:
    """The pose coordinates a pose task constrains: all 6, or all but the rotation about a free tool axis.

    With the tool's axis a free (`yaw`: a = z), the task keeps the position (3 rows, world) and the direction of
    the tool axis r_a = R e_a (2 rows): S = blockdiag(I₃, R_kᵀ) (5 × 6), R_k the tool's two other axes (world
    columns of R), maps a world twist [v; ω] to [v; R_kᵀ ω] (ω's component along r_a is free), so the task
    Jacobian is S J and its drift S J̇v exactly (d/dt (r_kᵀ ω) = r_kᵀ ω̇ + (ω × r_k)ᵀ ω = r_kᵀ ω̇). The error is
    e = [p_des − p; R_kᵀ θ n]: θ n the smallest rotation turning r_a onto r_a,des (n ∥ r_a × r_a,des, θ their
    angle), orthogonal to r_a, so ė = −S J v at e = 0 as for the full pose's log3 (a first-order match).
    """

    free_axes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        axes = check_free_axes(self.free_axes)
        if len(axes) > 1:
            raise ValueError(f"at most one free axis is supported, got {list(axes)}")
        object.__setattr__(self, "free_axes", axes)

    @property
    def rows(self) -> int:
        """Return the number of constrained pose coordinates (6, or 5 with a free axis)."""
        return 6 - len(self.free_axes)

    @property
    def free_index(self) -> int | None:
        """Return the tool-frame index (0 x, 1 y, 2 z) of the free axis, None for the full pose."""
        return TOOL_AXES[self.free_axes[0]] if self.free_axes else None

    def selection(self, rotation: np.ndarray) -> np.ndarray | None:
        """Return S (rows × 6) at the tool rotation R (world), None for the full pose (S = I)."""
        if not self.free_axes:
            return None
        kept = [k for k in range(3) if k != self.free_index]
        S = np.zeros((5, 6))
        S[:3, :3], S[3:, 3:] = np.eye(3), rotation[:, kept].T
        return S

    def reduce(self, x: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """Return S x for a 6-vector or a 6-row matrix x (x itself for the full pose)."""
        S = self.selection(rotation)
        return x if S is None else S @ x

    def error(self, pose: pin.SE3, target: pin.SE3) -> np.ndarray:
        """Return e (rows,): p_des − p (m, world) and the orientation error (rad; see the class docstring)."""
        dp = target.translation - pose.translation
        R = pose.rotation
        if not self.free_axes:
            return np.concatenate([dp, pin.log3(target.rotation @ R.T)])
        a = self.free_index
        kept = [k for k in range(3) if k != a]
        r, r_des = R[:, a], target.rotation[:, a]
        c = np.cross(r, r_des)
        sine, cosine = float(np.linalg.norm(c)), float(r @ r_des)
        angle = math.atan2(sine, cosine)
        if sine > TINY_SINE:
            tilt = c * (angle / sine)
        else:  # aligned (no error) or opposite (a half-turn about any axis orthogonal to r)
            tilt = np.zeros(3) if cosine > 0 else math.pi * R[:, kept[0]]
        return np.concatenate([dp, R[:, kept].T @ tilt])


@dataclass(frozen=True)
class PoseTask:
    """End-effector pose: residual √w (S J a + S J̇v − ẍ*), ẍ* = S ẍ_ff + kp e + kd S (ẋ_des − ẋ), world axes.

    S selects the constrained coordinates (`TaskAxes`): the identity for a full pose (`free_axes = ()`).
    """

    name: ClassVar[str] = "pose"
    block: ClassVar[str] = "a"
    kp_pos: float
    kd_pos: float
    kp_rot: float
    kd_rot: float
    weight: float
    free_axes: tuple[str, ...] = ()
    rows: int = field(init=False, default=6)

    def __post_init__(self) -> None:
        axes = TaskAxes(self.free_axes)
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "free_axes", axes.free_axes)
        object.__setattr__(self, "rows", axes.rows)
        object.__setattr__(self, "_kp", np.repeat([self.kp_pos, self.kp_rot], [3, axes.rows - 3]))
        object.__setattr__(self, "_kd", np.repeat([self.kd_pos, self.kd_rot], [3, axes.rows - 3]))

    def error(self, state: ControlState, target: pin.SE3) -> np.ndarray:
        """Return e (rows,): p_des − p (m) and log3(R_des Rᵀ) (rad), world axes; a free axis: `TaskAxes.error`."""
        return self.axes.error(state.placement, target)

    def commanded_acceleration(self, state: ControlState, reference: TaskReference) -> np.ndarray:
        """Return ẍ* (rows,): m/s² and rad/s², world axes (target twist and feed-forward default to zero)."""
        twist, feed_forward = reference.target_twist, reference.target_acceleration
        twist_error = -state.twist if twist is None else twist - state.twist
        R = state.placement.rotation
        acc = self._kp * self.error(state, reference.target) + self._kd * self.axes.reduce(twist_error, R)
        return acc if feed_forward is None else acc + self.axes.reduce(feed_forward, R)

    def objective(self, state: ControlState, reference: TaskReference) -> tuple[np.ndarray, np.ndarray]:
        """Return (A, b) (rows × nv, rows) on a: √w S J a − √w (ẍ* − S J̇v)."""
        s = math.sqrt(self.weight)
        R = state.placement.rotation
        return (s * self.axes.reduce(state.J, R),
                s * (self.commanded_acceleration(state, reference) - self.axes.reduce(state.drift, R)))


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
