"""Numeric kinematics helpers on a `Robot` (Pinocchio): placements, pose errors, inverse kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mpc_mass.model.robots import Robot


def frame_pose(robot: Robot, q: np.ndarray, frame: str | None = None) -> pin.SE3:
    """Return the world placement of `frame` (default: end-effector) at configuration q."""
    model, data = robot.model, robot.model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[robot.frame_id(frame)].copy()


def pose_error(current: pin.SE3, target: pin.SE3) -> tuple[float, float]:
    """Return (position error m, orientation error rad) between two world placements."""
    dp = float(np.linalg.norm(current.translation - target.translation))
    dR = float(np.linalg.norm(pin.log3(target.rotation.T @ current.rotation)))
    return dp, dR


def solve_ik(
    robot: Robot,
    target: pin.SE3,
    q_guess: np.ndarray,
    frame: str | None = None,
    tol: float = 1e-12,
    max_iter: int = 100,
    damping: float = 1e-10,
) -> np.ndarray:
    """Return q near `q_guess` whose frame placement is `target` (Newton on log6, damped least squares).

    Raises ValueError if the pose is not reached to `tol` (the pose is out of reach from this guess).
    """
    model, data = robot.model, robot.model.createData()
    fid = robot.frame_id(frame)
    q = np.asarray(q_guess, dtype=float).copy()
    for _ in range(max_iter):
        pin.framesForwardKinematics(model, data, q)
        iMd = data.oMf[fid].actInv(target)
        err = pin.log6(iMd).vector
        if np.linalg.norm(err) < tol:
            return q
        J = -pin.Jlog6(iMd.inverse()) @ pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        dq = -J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
        q = pin.integrate(model, q, dq)
    raise ValueError(
        f"inverse kinematics did not reach the target pose (residual {np.linalg.norm(err):.2e}) from {q_guess}"
    )
