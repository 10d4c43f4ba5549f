"""Episode log → one summary row (the comparison table's columns)."""

from __future__ import annotations

import numpy as np

from mpc_mass.logs import EpisodeLog
from mpc_mass.robots import Robot

SUMMARY_COLUMNS = (
    "formulation", "robot", "scenario", "definition", "seed", "duration_s",
    "m_u_min", "m_u_max", "m_u_mean",
    "pose_error_max_mm", "orientation_error_max_deg",
    "joint_limit_violations", "torque_limit_violations", "energy_violations",
    "qp_failures", "qp_rescues", "generator_failures",
    "generator_time_median_ms", "generator_time_p99_ms", "qp_time_median_ms", "realtime_factor", "qp_backend",
)

LIMIT_TOL = 1e-9  # relative tolerance before a limit counts as violated


def joint_limit_violations(log: EpisodeLog, robot: Robot) -> int:
    """Return the number of ticks where a joint angle leaves [q_min, q_max] (rad)."""
    q = log["q"]
    span = robot.q_max - robot.q_min
    tol = LIMIT_TOL * np.where(np.isfinite(span), span, 1.0)
    return int(np.sum(np.any((q < robot.q_min - tol) | (q > robot.q_max + tol), axis=1)))


def torque_limit_violations(log: EpisodeLog, robot: Robot) -> int:
    """Return the number of ticks where the QP asked for more than ±τ_max (the applied torque is saturated)."""
    return int(np.sum(np.any(np.abs(log["tau_requested"]) > robot.tau_max * (1 + LIMIT_TOL), axis=1)))


def summarize(log: EpisodeLog, robot: Robot, *, formulation: str, scenario: str, definition: str, seed: int) -> dict:
    """Return the summary row of one episode (masses kg, errors mm / deg, times ms)."""
    gen = log["gen_ms"][log["gen_ran"]]
    m_u = log["m_u"]
    return {
        "formulation": formulation, "robot": robot.name, "scenario": scenario, "definition": definition, "seed": seed,
        "duration_s": round(log.duration_s, 6),
        "m_u_min": float(np.min(m_u)), "m_u_max": float(np.max(m_u)), "m_u_mean": float(np.mean(m_u)),
        "pose_error_max_mm": float(np.max(log["pos_err_mm"])),
        "orientation_error_max_deg": float(np.max(log["ori_err_deg"])),
        "joint_limit_violations": joint_limit_violations(log, robot),
        "torque_limit_violations": torque_limit_violations(log, robot),
        "energy_violations": int(np.sum(log["e_toward_human"] > log["e_max"] * (1 + LIMIT_TOL))),
        "qp_failures": int(np.sum(log["qp_status"] != "optimal")),
        "qp_rescues": int(np.sum((log["qp_status"] == "optimal") & (log["qp_solver"] != log.qp_backend))),
        "generator_failures": log.generator_failures,
        "generator_time_median_ms": float(np.median(gen)) if gen.size else 0.0,
        "generator_time_p99_ms": float(np.percentile(gen, 99)) if gen.size else 0.0,
        "qp_time_median_ms": float(np.median(log["qp_ms"])),
        "realtime_factor": log.duration_s / log.wall_time_s if log.wall_time_s > 0 else float("inf"),
        "qp_backend": log.qp_backend,
    }
