"""Reflected (projected) mass of a robot point along a direction: numeric, through Pinocchio.

Definitions (u a unit vector in world axes, J_v the 3×nv translational
Jacobian of the point, LOCAL_WORLD_ALIGNED, Λ⁻¹ = J_v M⁻¹ J_vᵀ in 1/kg):

* ``khatib`` (default): m_u = 1 / (uᵀ Λ⁻¹ u) — Khatib 1995, the mass a point
  impact along u feels;
* ``projected``: m_u = uᵀ Λ u = uᵀ (J_v M⁻¹ J_vᵀ)⁻¹ u — the seed paper's eq. (2).

For unit u, projected ≥ khatib (Cauchy–Schwarz on Λ^{1/2}), with equality when u
is an eigenvector of Λ⁻¹.

Singular configurations: where uᵀ Λ⁻¹ u → 0 (u along a direction the point
cannot move in) the Khatib value grows without bound; it is returned as
1 / max(uᵀ Λ⁻¹ u, 1e-12), i.e. capped at 1e12 kg, never NaN, never an
exception. The projected value is computed with the adjugate, uᵀ adj(Λ⁻¹) u /
max(det Λ⁻¹, 1e-36), and never below the Khatib value (where Λ⁻¹ is rank
deficient the projected value is unbounded: it is then reported as at least the
Khatib cap). The symbolic functions of
`mpc_mass.model.symbolic` use the same formulas, so both paths agree everywhere.

This module is the independent numeric reference for `SymbolicRobot.reflected_mass`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpc_mass.model.point_kinematics import inverse_apparent_mass_from, offset_jacobian, symmetric_from_upper
from mpc_mass.model.robots import Robot
from mpc_mass.model.symbolic import DEFINITIONS, MIN_DENOMINATOR


def check_direction(u) -> np.ndarray:
    """Return u normalised to a unit vector (world axes); raise on a zero, non-finite or non-3D u."""
    u = np.asarray(u, dtype=float)
    if u.shape[-1] != 3:
        raise ValueError(f"direction u must have 3 components (world x, y, z), got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise ValueError(f"direction u must be finite, got {u}")
    norm = np.linalg.norm(u, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValueError(f"direction u must be non-zero (it is normalised to a unit vector), got {u}")
    return u / norm


def check_definition(definition: str) -> str:
    """Return `definition` if it is known; raise listing the valid ones."""
    if definition not in DEFINITIONS:
        raise ValueError(f"unknown reflected-mass definition {definition!r}; choose one of {DEFINITIONS}")
    return definition


def point_jacobian(robot: Robot, q: np.ndarray, frame: str | None = None, offset=None) -> np.ndarray:
    """Return the 6×nv LOCAL_WORLD_ALIGNED Jacobian of a frame or of a point at `offset` (m, frame axes)."""
    model, data = robot.model, robot.model.createData()
    fid = robot.frame_id(frame)
    J = pin.computeFrameJacobian(model, data, np.asarray(q, dtype=float), fid, pin.LOCAL_WORLD_ALIGNED)
    if offset is not None:
        J = J.copy()
        J[:3] = offset_jacobian(J, data.oMf[fid].rotation, offset)
    return J


def inverse_apparent_mass(robot: Robot, q: np.ndarray, frame: str | None = None, offset=None) -> np.ndarray:
    """Return Λ⁻¹ = J_v M⁻¹ J_vᵀ (3×3, 1/kg, world axes) by CRBA + frame Jacobian + a Cholesky solve."""
    q = np.asarray(q, dtype=float)
    data = robot.model.createData()
    M = symmetric_from_upper(pin.crba(robot.model, data, q))
    return inverse_apparent_mass_from(point_jacobian(robot, q, frame, offset)[:3], np.linalg.cholesky(M))


def _adjugate3(A: np.ndarray) -> np.ndarray:
    return np.array(
        [
            [
                A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1],
                A[0, 2] * A[2, 1] - A[0, 1] * A[2, 2],
                A[0, 1] * A[1, 2] - A[0, 2] * A[1, 1],
            ],
            [
                A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2],
                A[0, 0] * A[2, 2] - A[0, 2] * A[2, 0],
                A[0, 2] * A[1, 0] - A[0, 0] * A[1, 2],
            ],
            [
                A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0],
                A[0, 1] * A[2, 0] - A[0, 0] * A[2, 1],
                A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0],
            ],
        ]
    )


def reflected_mass_from_inverse(Lambda_inv: np.ndarray, U: np.ndarray, definition: str = "khatib") -> np.ndarray:
    """Return m_u (kg) for each unit row of U (k×3, or one 3-vector) given Λ⁻¹ (3×3, 1/kg)."""
    check_definition(definition)
    U = np.atleast_2d(U)
    khatib = 1.0 / np.maximum(np.einsum("ki,ij,kj->k", U, Lambda_inv, U), MIN_DENOMINATOR)
    if definition == "khatib":
        return khatib
    adj = _adjugate3(Lambda_inv)
    det = float(Lambda_inv[0] @ adj[:, 0])
    return np.maximum(np.einsum("ki,ij,kj->k", U, adj, U) / max(det, MIN_DENOMINATOR**3), khatib)


def reflected_masses_along(Lambda_inv: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """Return (Khatib, projected) m_u (kg) along one unit 3-vector u given Λ⁻¹ (3×3, 1/kg): both definitions of
    `reflected_mass_from_inverse` at once, without its batch machinery (the simulator's per-tick call)."""
    khatib = 1.0 / max(float(u @ Lambda_inv @ u), MIN_DENOMINATOR)
    adj = _adjugate3(Lambda_inv)
    det = float(Lambda_inv[0] @ adj[:, 0])
    return khatib, max(float(u @ adj @ u) / max(det, MIN_DENOMINATOR**3), khatib)


def reflected_mass(
    robot: Robot, q: np.ndarray, u, frame: str | None = None, definition: str = "khatib", offset=None
) -> float:
    """Return the reflected mass m_u (kg) of a frame (default end-effector) or attached point along world u."""
    u = check_direction(u)
    return float(reflected_mass_from_inverse(inverse_apparent_mass(robot, q, frame, offset), u, definition)[0])


def reflected_mass_directions(
    robot: Robot, q: np.ndarray, U, frame: str | None = None, definition: str = "khatib", offset=None
) -> np.ndarray:
    """Return m_u (kg) along each row of U (k×3, world), with Λ⁻¹ computed once."""
    return reflected_mass_from_inverse(inverse_apparent_mass(robot, q, frame, offset), check_direction(U), definition)


def horizontal_directions(n: int = 360) -> np.ndarray:
    """Return n unit vectors in the world horizontal plane (n×3), at angles 2πk/n from +x."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)


def reflected_mass_gradient_fd(
    robot: Robot,
    q: np.ndarray,
    u,
    frame: str | None = None,
    definition: str = "khatib",
    step: float = 1e-6,
    offset=None,
) -> np.ndarray:
    """Return ∇_q m_u (kg/rad, tangent space nv) by central finite differences through `pin.integrate`."""
    q = np.asarray(q, dtype=float)
    grad = np.empty(robot.nv)
    for i in range(robot.nv):
        dv = np.zeros(robot.nv)
        dv[i] = step
        plus = reflected_mass(robot, pin.integrate(robot.model, q, dv), u, frame, definition, offset)
        minus = reflected_mass(robot, pin.integrate(robot.model, q, -dv), u, frame, definition, offset)
        grad[i] = (plus - minus) / (2 * step)
    return grad
