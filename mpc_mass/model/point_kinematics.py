"""Kinematics of one robot point with Pinocchio: its translational Jacobian (with an offset), drift and Λ⁻¹.

Shared by the numeric reflected mass, the simulator and the gradient step, so
that every part of the toolkit computes the same point the same way:
J_v = J_lin − [r]× J_ang for the point at r = R·offset from the frame origin
(LOCAL_WORLD_ALIGNED), Λ⁻¹ = J_v M⁻¹ J_vᵀ through a Cholesky factor of M.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


def symmetric_from_upper(A: np.ndarray) -> np.ndarray:
    """Return the symmetric matrix whose upper triangle is A's (Pinocchio's CRBA and M⁻¹ fill only that part)."""
    return np.triu(A) + np.triu(A, 1).T


def offset_jacobian(J: np.ndarray, rotation: np.ndarray, offset: np.ndarray | None) -> np.ndarray:
    """Return the 3×nv translational Jacobian (world axes) of the point at `offset` (m, frame axes) from frame J."""
    if offset is None:
        return J[:3].copy()
    r = rotation @ np.asarray(offset, dtype=float)
    return J[:3] - pin.skew(r) @ J[3:]


def inverse_apparent_mass_from(J_v: np.ndarray, chol_M: np.ndarray) -> np.ndarray:
    """Return Λ⁻¹ = J_v M⁻¹ J_vᵀ (3×3, 1/kg) from J_v (3×nv) and the lower Cholesky factor of M."""
    Y = np.linalg.solve(chol_M, J_v.T)
    return Y.T @ Y


@dataclass(frozen=True)
class PointKinematics:
    """A robot point at one tick: translational Jacobian J_v (3×nv), drift J̇_v v (m/s²), Λ⁻¹ (3×3, 1/kg)."""

    J_v: np.ndarray
    drift: np.ndarray
    lam_inv: np.ndarray


def point_kinematics(
    model: pin.Model, data: pin.Data, chol_M: np.ndarray, frame_id: int, offset: np.ndarray | None, v: np.ndarray
) -> PointKinematics:
    """Return the kinematics of frame `frame_id`'s origin, or of the point at `offset` (m, frame axes).

    Needs forwardKinematics(q, v, 0), updateFramePlacements and computeJointJacobians on `data`.
    """
    J = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
    acc = pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED).vector
    return point_kinematics_of(J, data.oMf[frame_id].rotation, acc, offset, v, chol_M)


def point_kinematics_of(J: np.ndarray, rotation: np.ndarray, acc: np.ndarray, offset: np.ndarray | None,
                        v: np.ndarray, chol_M: np.ndarray) -> PointKinematics:
    """Return the kinematics of a frame's origin, or of the point at `offset` (m, frame axes), from the frame's
    LOCAL_WORLD_ALIGNED Jacobian J (6×nv), world rotation and a = 0 classical acceleration (6,)."""
    J_v, drift = offset_jacobian(J, rotation, offset), np.array(acc[:3], dtype=float)
    if offset is not None:
        r = rotation @ offset
        w = J[3:] @ v
        drift += np.cross(acc[3:], r) + np.cross(w, np.cross(w, r))
    return PointKinematics(J_v, drift, inverse_apparent_mass_from(J_v, chol_M))
