"""A path clairvoyant plan re-checked outside its NLP (Pinocchio's kinematics and the NumPy pair law,
`mpc_mass.safety.layer.contact_pairs`, at the samples and halfway along the intervals), and the free posture's gain
over the branch on one grid with both plans checked."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.bounds.path_clairvoyant import PathClairvoyant, PathClairvoyantSettings, PathPlan


@dataclass(frozen=True)
class PlanCheck:
    """A plan re-evaluated outside the NLP (Pinocchio, the NumPy pair law): the worst value of each constraint at
    the samples and at the intervals' midpoints (θ linear, c² linear in s, the time halfway)."""

    pose_error_m: float  # tool position error at the samples
    pose_error_rad: float  # tool orientation error at the samples (the tool axis' only with a free yaw)
    pose_error_mid_m: float  # the same halfway along the intervals, against the path there
    joint_range_rad: float  # how far the angles leave the joint limits (≤ 0: inside)
    joint_speed_ratio: float  # max |D| c / v_max at the intervals' ends
    accel_ratio: float  # max |c_{i+1}² − c_i²| / (2 Δs) / the task's limit
    timing_m: float  # min (t_{i+1} − t_i)(c_i + c_{i+1}) − 2 Δs (≥ 0: no faster than constant acceleration)
    pair_ratio: float  # max closing / ((1 − margin) allowed) at the samples, the person at the plan's times
    pair_ratio_mid: float  # the same at the intervals' midpoints (not a constraint of the NLP)


def _pose_errors(pc: PathClairvoyant, theta: np.ndarray, targets) -> tuple[float, float]:
    """Return the worst tool position (m) and orientation (rad) error of the angles `theta` (n, nv) against the
    placements `targets` by Pinocchio's forward kinematics."""
    model, robot = pc.robot.model, pc.robot
    data = model.createData()
    worst_p = worst_r = 0.0
    for th, target in zip(theta, targets):
        pin.framesForwardKinematics(model, data, robot.q_from_angles(th))
        M = data.oMf[robot.ee_frame_id]
        worst_p = max(worst_p, float(np.linalg.norm(M.translation - target.translation)))
        if "yaw" in pc.axes.free_axes:
            z = float(np.clip(M.rotation[:, 2] @ target.rotation[:, 2], -1.0, 1.0))
            worst_r = max(worst_r, math.acos(z))
        else:
            worst_r = max(worst_r, float(np.linalg.norm(pin.log3(target.rotation.T @ M.rotation))))
    return worst_p, worst_r


def check_plan(pc: PathClairvoyant, plan: PathPlan) -> PlanCheck:
    """Return `plan`'s constraints re-evaluated with Pinocchio and the NumPy pair law (`PlanCheck`)."""
    g, robot, task = pc.grid, pc.robot, pc.scenario.task
    theta, c, t = plan.theta, plan.c, plan.t
    tau = np.diff(t)
    D = (theta[1:] - theta[:-1]) / g.ds[:, None]
    speed = max(float(np.max(np.abs(D) * ends[:, None] / robot.v_max)) for ends in (c[:-1], c[1:]))
    pos, rot = _pose_errors(pc, theta, g.targets)
    mid_theta = 0.5 * (theta[1:] + theta[:-1])
    mid_pos, _ = _pose_errors(pc, mid_theta, g.midpoints)
    lo = np.where(np.isfinite(robot.q_min), robot.q_min - theta, -np.inf)
    hi = np.where(np.isfinite(robot.q_max), theta - robot.q_max, -np.inf)
    margin = 1.0 - pc.contact.settings.margin
    mid_ratio = 0.0
    for i in range(len(tau)):
        c_mid = math.sqrt(0.5 * (c[i] ** 2 + c[i + 1] ** 2))
        pairs = pc.pairs_at(robot.q_from_angles(mid_theta[i]), D[i] * c_mid, float(t[i] + 0.5 * tau[i]))
        mid_ratio = max(mid_ratio, float(np.max(pairs.v_robot / np.maximum(margin * pairs.v_allowed, 1e-12))))
    return PlanCheck(
        pose_error_m=pos, pose_error_rad=rot, pose_error_mid_m=mid_pos, joint_range_rad=float(max(lo.max(), hi.max())),
        joint_speed_ratio=speed,
        accel_ratio=float(np.max(np.abs(c[1:] ** 2 - c[:-1] ** 2) / (2.0 * g.ds)) / task.accel_limit_m_s2),
        timing_m=float(np.min(tau * (c[:-1] + c[1:]) - 2.0 * g.ds)),
        pair_ratio=float(np.nanmax(pc.ratios(theta, c, tau))), pair_ratio_mid=mid_ratio)


def posture_gain(scenario, settings: PathClairvoyantSettings = PathClairvoyantSettings()) -> dict:
    """Return the branch and free plans of `scenario` on one grid, their checks and the free plan's gain (%)."""
    branch_pc = PathClairvoyant(scenario, dataclasses.replace(settings, posture="branch"))
    free_pc = PathClairvoyant(scenario, dataclasses.replace(settings, posture="free"))
    branch, free = branch_pc.solve(), free_pc.solve()
    return {"branch": branch, "free": free, "arclength_m": np.r_[0.0, np.cumsum(free_pc.grid.ds)],
            "branch_check": check_plan(branch_pc, branch),
            "free_check": check_plan(free_pc, free),
            "gain_pct": 100.0 * (1.0 - free.task_time_s / branch.task_time_s)}


__all__ = ["PlanCheck", "check_plan", "posture_gain"]
