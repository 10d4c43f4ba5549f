"""The self-motion of a pose: the postures of a redundant arm that hold it (`self_motion`), followed by null-space
continuation, and postures spread evenly along it (`spread`); what `fixed_best`'s scan (`posture_scan`) and the
whole-arm bound's per-sample best (`arm_bound`) search over. Angles in rad, joint space."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from mpc_mass.model.kinematics import solve_ik

STEP_RAD = 0.02
MARGIN_RAD = math.radians(2.0)
MAX_STEPS = 2000


def null_direction(robot, q: np.ndarray) -> np.ndarray:
    """Return a unit vector (nv) spanning the end-effector Jacobian's null space at q (its last right singular
    vector; for a 7-DoF arm away from singularities the null space is 1-D)."""
    model, data = robot.model, robot.model.createData()
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL)
    return np.linalg.svd(J)[2][-1]


def _within(robot, q: np.ndarray, margin: float) -> bool:
    theta = robot.angles(q)
    return bool(np.all(theta >= robot.q_min + margin) and np.all(theta <= robot.q_max - margin))


def self_motion(robot, target: pin.SE3, q0: np.ndarray, step_rad: float = STEP_RAD, margin_rad: float = MARGIN_RAD,
                max_steps: int = MAX_STEPS) -> tuple[np.ndarray, bool]:
    """Return (postures (K, nq) along the self-motion of `target` through q0, in order along the curve; whether the
    curve closed on itself). Every posture holds `target` (IK to 1e-12) and keeps `margin_rad` from the joint
    limits (q0 is kept wherever it is)."""
    q0 = solve_ik(robot, target, q0)
    branches, closed = [], False
    for sign in (1.0, -1.0):
        q, n_prev, chain = q0, sign * null_direction(robot, q0), []
        for k in range(max_steps):
            n = null_direction(robot, q)
            n = n if n @ n_prev >= 0.0 else -n
            try:
                q_next = solve_ik(robot, target, pin.integrate(robot.model, q, step_rad * n))
            except ValueError:
                break
            dist = np.linalg.norm(robot.angles(q_next) - robot.angles(q))
            if not _within(robot, q_next, margin_rad) or dist > 3.0 * step_rad:
                break  # a limit, or the IK jumped off the curve (a singularity)
            if k > 5 and np.linalg.norm(robot.angles(q_next) - robot.angles(q0)) < 0.75 * step_rad:
                closed = True  # back at the start: the whole curve is in this branch
                break
            chain.append(q_next)
            q, n_prev = q_next, n
        branches.append(chain)
        if closed:
            break
    if closed:
        return np.array([q0] + branches[0]), True
    back = branches[1][::-1] if len(branches) > 1 else []
    return np.array(back + [q0] + branches[0]), False


def spread(postures: np.ndarray, robot, count: int, closed: bool = False) -> np.ndarray:
    """Return the indices of `count` postures spread evenly along the arc length of the ordered `postures`."""
    theta = np.array([robot.angles(q) for q in postures])
    pts = np.vstack([theta, theta[:1]]) if closed else theta
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    marks = np.linspace(0.0, arc[-1], count, endpoint=not closed)
    idx = np.minimum(np.searchsorted(arc, marks), len(postures) - 1)
    return np.unique(idx)


__all__ = ["MARGIN_RAD", "MAX_STEPS", "STEP_RAD", "null_direction", "self_motion", "spread"]
