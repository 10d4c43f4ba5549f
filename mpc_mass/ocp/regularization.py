"""ρ_q of the Gauss–Newton Hessian, sized to the robot: the curvature of m_u along the self-motion of the pose.

The Gauss–Newton Hessian replaces the (indefinite) curvature of the reflected mass on the
joint angles by ρ_q I. Each interior-point iteration is then a proximal step, and along the
self-motion of the held pose (the only way m_u can change) it contracts the error by about
1 − κ/ρ_q, κ the true curvature there. A ρ_q far above κ makes every solve slow. Measured
with ρ_q = 2 kg/rad² (once tuned on `lwr4plus`): on `panda` holding its home pose the
generalised eigenvalues of the reduced exact vs Gauss–Newton Hessian bottom out at 0.18
(0.82 contraction per iteration, every solve at the 50-iteration cap); on `lwr4plus` at 0.37
at the paper-circle start, but its posture then moves to where κ is 3× lower and 7 of 80
solves of a 20 s episode hit the cap.

`self_motion_curvature` measures κ at a posture by central differences of the reflected mass
(Pinocchio) along an orthonormal basis of the null space of the end-effector's 6×nv Jacobian.
`manifold_q_regularization` sizes ρ_q on the whole self-motion of the held pose (one redundant
DoF; `mpc_mass.model.oracle.scan_self_motion`): the median over its postures of the largest |κ| over
horizontal human directions (0.75 kg/rad² on `lwr4plus`, 0.35 on `panda`), floored at
`FLOOR_FRACTION` of the largest m_u at the start per rad² (a flat landscape never gives ρ_q = 0).
With more redundancy it is the largest |eig| at the start posture.

That rule bounds the curvature from above: right for a solver that takes every step whole (SQP-RTI, no line
search). For IPOPT the bound costs convergence: with rotor inertia the rule gives 7.98 kg/rad² on `lwr4plus` at
`paper-circle`'s start, and IPOPT's first solve there needs 77 iterations (2.0: 27, 1.0: 23; the same optimum), so
the 50-iteration cap of `mpc` failed nearly every solve. Too low a ρ_q fails the other way: where κ > 2 ρ_q the
iterates overshoot and oscillate (the median |κ| over postures and directions, 0.54 kg/rad² on `panda`, left 8 of
20 randomised Panda episodes with failed solves; 1.12: at most one failed solve in four of them). `"minima"`
(`minima_q_regularization`) takes the curvature where a solve converges: at the local minima of m_u along the
self-motion, the median over the horizontal directions and their minima (1.67 kg/rad² on `lwr4plus`, 1.12 on
`panda`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpc_mass.model.oracle import scan_self_motion
from mpc_mass.model.reflected_mass import horizontal_directions, reflected_mass_directions
from mpc_mass.model.robots import Robot

DEFAULT_Q_REGULARIZATION = 2.0  # kg/rad²: a robot without self-motion (nv ≤ 6) has nothing to size it on
FLOOR_FRACTION = 0.02  # ρ_q ≥ 2 % of the largest m_u (kg) per rad²
N_DIRECTIONS = 36  # horizontal directions of the human, every 10°
STEP = 1e-3  # rad, central-difference step along the self-motion
SCAN_STEP = 0.1  # rad, spacing of the postures sampled along the self-motion manifold


def self_motion_basis(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Return an orthonormal basis (nv×r, joint space) of the null space of the EE's 6×nv Jacobian at q (r = nv − 6)."""
    data = robot.model.createData()
    J = pin.computeFrameJacobian(robot.model, data, np.asarray(q, dtype=float), robot.ee_frame_id,
                                 pin.LOCAL_WORLD_ALIGNED)
    r = robot.nv - 6
    return np.linalg.svd(J)[2][robot.nv - r:].T if r > 0 else np.zeros((robot.nv, 0))


def self_motion_curvature(robot: Robot, q: np.ndarray, directions: np.ndarray, definition: str = "khatib",
                          step: float = STEP) -> np.ndarray:
    """Return Zᵀ ∇²_θ m_u Z (k×r×r, kg/rad²) at q for each of k world directions (rows), Z the self-motion basis."""
    theta = robot.angles(q)
    Z = self_motion_basis(robot, q)
    U = np.atleast_2d(np.asarray(directions, dtype=float))

    def m(delta: np.ndarray) -> np.ndarray:
        return reflected_mass_directions(robot, robot.q_from_angles(theta + delta), U, definition=definition)

    r = Z.shape[1]
    H = np.zeros((len(U), r, r))
    m0 = m(np.zeros(robot.nv))
    for i in range(r):
        zi = step * Z[:, i]
        H[:, i, i] = (m(zi) - 2 * m0 + m(-zi)) / step**2
        for j in range(i):
            zj = step * Z[:, j]
            H[:, i, j] = H[:, j, i] = (m(zi + zj) - m(zi - zj) - m(zj - zi) + m(-zi - zj)) / (4 * step**2)
    return H


def largest_curvature(robot: Robot, q: np.ndarray, definition: str = "khatib") -> float:
    """Return max |eig Zᵀ∇²m_u Z| (kg/rad²) at q over horizontal human directions."""
    H = self_motion_curvature(robot, q, horizontal_directions(N_DIRECTIONS), definition)
    return float(np.max(np.abs(np.linalg.eigvalsh(H))))


def _floored(robot: Robot, q: np.ndarray, definition: str, curvature: float) -> float:
    U = horizontal_directions(N_DIRECTIONS)
    floor = FLOOR_FRACTION * float(np.max(reflected_mass_directions(robot, q, U, definition=definition)))
    return max(curvature, floor)


def manifold_q_regularization(robot: Robot, q: np.ndarray, definition: str = "khatib") -> float:
    """Return ρ_q (kg/rad²) for a Gauss–Newton MPC holding the pose of q: the median over the self-motion's postures
    of the largest |κ| over horizontal directions (module docstring)."""
    if robot.nv <= 6:
        return DEFAULT_Q_REGULARIZATION
    postures = scan_self_motion(robot, q, step=SCAN_STEP) if robot.nv == 7 else [q]
    curvature = float(np.median([largest_curvature(robot, p, definition) for p in postures]))
    return _floored(robot, q, definition, curvature)


def minima_q_regularization(robot: Robot, q: np.ndarray, definition: str = "khatib") -> float:
    """Return ρ_q (kg/rad²) for a Gauss–Newton solver with a line search (IPOPT): the median κ at the local minima of
    m_u along the self-motion of q's pose, over the horizontal directions and their minima (module docstring); with
    more than one redundant DoF, `manifold_q_regularization`'s."""
    if robot.nv != 7:
        return manifold_q_regularization(robot, q, definition)
    postures = scan_self_motion(robot, q, step=SCAN_STEP)
    U = horizontal_directions(N_DIRECTIONS)
    masses = np.array([reflected_mass_directions(robot, p, U, definition=definition) for p in postures])
    inner = masses[1:-1]
    minima = np.argwhere((inner < masses[:-2]) & (inner < masses[2:])) + [1, 0]  # (posture, direction) pairs
    kappa = [self_motion_curvature(robot, postures[i], U[d], definition)[0, 0, 0] for i, d in minima]
    if not kappa:  # a monotone landscape along every direction: nothing to converge to inside the scan
        return manifold_q_regularization(robot, q, definition)
    return _floored(robot, q, definition, float(np.median(kappa)))


RULES = ("robot", "minima")  # the measured ρ_q: the median of the largest |κ|, or the median κ at the minima


def is_q_regularization(value: object) -> bool:
    """Return whether `value` is a valid `q_regularization` setting: one of `RULES` or a number >= 0 (kg/rad²)."""
    return value in RULES or (not isinstance(value, str) and value >= 0)


def resolve_q_regularization(requested: float | str, robot: Robot, q: np.ndarray | None,
                             definition: str = "khatib") -> float:
    """Return ρ_q (kg/rad²): a number as given; "robot" / "minima": the robot file's value, else measured at q (or
    home) by `manifold_q_regularization` / `minima_q_regularization`."""
    if requested not in RULES:
        return float(requested)
    if robot.q_regularization is not None:
        return float(robot.q_regularization)
    measure = manifold_q_regularization if requested == "robot" else minima_q_regularization
    return measure(robot, robot.q_home if q is None else q, definition)
