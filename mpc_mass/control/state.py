"""What one control tick feeds the QP: the robot's state, the task reference and the optional energy bound."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.model.point_kinematics import symmetric_from_upper
from mpc_mass.model.robots import Robot
from mpc_mass.model.tick_kinematics import RobotTick


@dataclass(frozen=True, eq=False)
class ControlState:
    """Kinematics and dynamics of one tick, computed once with Pinocchio (world frame, LOCAL_WORLD_ALIGNED)."""

    q: np.ndarray  # (nq,) Pinocchio configuration
    v: np.ndarray  # (nv,) rad/s
    theta: np.ndarray  # (nv,) per-DoF joint coordinates (atan2 for continuous joints), rad
    M: np.ndarray  # (nv, nv) joint-space mass matrix, kg m²
    h: np.ndarray  # (nv,) N m, Coriolis, centrifugal and gravity torques h(q, v)
    placement: pin.SE3  # end-effector pose in the world
    J: np.ndarray  # (6, nv) end-effector Jacobian [linear; angular], LOCAL_WORLD_ALIGNED
    drift: np.ndarray  # (6,) J̇ v: classical end-effector acceleration at a = 0, m/s² and rad/s², world axes

    @classmethod
    def compute(cls, robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray) -> ControlState:
        """Return the state of configuration q (nq) and velocity v (nv, rad/s), using `data` as scratch."""
        model, frame = robot.model, robot.ee_frame_id
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
        drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED).vector.copy()
        placement = pin.updateFramePlacement(model, data, frame).copy()
        M = pin.crba(model, data, q)
        if M[-1, 0] == 0.0 and M[0, -1] != 0.0:  # only the upper triangle filled (older bindings)
            M = symmetric_from_upper(M)
        h = pin.nonLinearEffects(model, data, q, v).copy()
        pin.computeJointJacobians(model, data, q)
        J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        theta = q if model.nq == model.nv else robot.angles(q)
        return cls(q=q, v=v, theta=theta, M=M, h=h, placement=placement, J=J, drift=drift)

    @classmethod
    def of_tick(cls, robot: Robot, tick: RobotTick) -> ControlState:
        """Return the state read from a tick's `RobotTick` (its body frame 0 is the end-effector)."""
        q = tick.q
        theta = q if robot.model.nq == robot.model.nv else robot.angles(q)
        return cls(q=q, v=tick.v, theta=theta, M=tick.M, h=tick.h, placement=tick.placement(0), J=tick.frame_J[0],
                   drift=tick.frame_acc[0])

    @property
    def twist(self) -> np.ndarray:
        """Return the end-effector twist J v (6,): m/s and rad/s, world axes."""
        return self.J @ self.v


@dataclass(frozen=True, eq=False)
class TaskReference:
    """What the tasks track this tick: an end-effector pose (world) and a posture (q_des: nq, v_des: rad/s).

    `target_twist` (6: m/s, rad/s, world axes) and `target_acceleration` (6,
    feed-forward: m/s², rad/s²) track a moving pose; None means zero.
    """

    target: pin.SE3
    q_des: np.ndarray
    v_des: np.ndarray
    target_twist: np.ndarray | None = None
    target_acceleration: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_des", np.asarray(self.q_des, dtype=float))
        object.__setattr__(self, "v_des", np.asarray(self.v_des, dtype=float))
        for name in ("target_twist", "target_acceleration"):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, dtype=float)
                if value.shape != (6,):
                    raise ValueError(f"TaskReference.{name} must have shape (6,), got {value.shape}")
                object.__setattr__(self, name, value)


@dataclass(frozen=True, eq=False)
class EnergyBound:
    """ISO/TS 15066 transferred-energy bound at one robot point for one tick (world frame, SI)."""

    J_p: np.ndarray  # (3, nv) point Jacobian, LOCAL_WORLD_ALIGNED (point velocity in world axes)
    drift: np.ndarray  # (3,) m/s², J̇_p v: the point's classical acceleration at a = 0
    u: np.ndarray  # (3,) unit vector, world, from the robot point toward the human
    m_u: float  # kg, reflected mass at that point along u
    e_max: float  # J, energy limit of the body region

    def __post_init__(self) -> None:
        if np.ndim(self.J_p) != 2 or np.shape(self.J_p)[0] != 3:
            raise ValueError(f"EnergyBound.J_p must be 3 x nv, got shape {np.shape(self.J_p)}")
        if np.shape(self.drift) != (3,) or np.shape(self.u) != (3,):
            raise ValueError("EnergyBound.drift and EnergyBound.u must have 3 entries each")
        if not self.m_u > 0 or not self.e_max >= 0:
            raise ValueError(f"EnergyBound needs m_u > 0 and e_max >= 0, got m_u={self.m_u}, e_max={self.e_max}")

    @property
    def speed_limit(self) -> float:
        """Return sqrt(2 E_max / m_u), m/s: the speed along u whose energy ½ m_u s² is E_max."""
        return math.sqrt(2.0 * self.e_max / self.m_u)

    def predicted_speed(self, v: np.ndarray, a: np.ndarray, dt: float) -> float:
        """Return uᵀ v_p⁺, m/s, with v_p⁺ = J_p (v + a dt) + J̇_p v dt the point velocity one tick ahead."""
        return float(self.u @ (self.J_p @ (v + a * dt) + self.drift * dt))
