"""Episode log → one summary row (the comparison table's columns); the oracle's bounds along a log.

Oracle bounds: at sampled ticks of a log, the lowest (`m_u_oracle`) and the
highest (`m_u_worst`) reflected mass reachable along that tick's u while
holding the task pose exactly (`mpc_mass.model.oracle.Oracle`). They depend only on
(target, u(t)). Every formulation sees the same human, but u is the direction
from its own end-effector to the human, so it differs slightly between
formulations (through the pose error): the bounds are computed per
formulation, on its own logged u, and each formulation is compared with its
own bounds.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Mapping

import numpy as np
import pinocchio as pin

from mpc_mass.episode.columns import summary_columns
from mpc_mass.episode.logs import ONE_ROW_SUFFIX, EpisodeLog
from mpc_mass.model.oracle import Oracle
from mpc_mass.model.robots import Robot

BOUNDS_CSV_COLUMNS = ("t", "m_u", "m_u_oracle", "m_u_worst")  # then q_oracle_i, q_worst_i (rad), converged counts

SUMMARY_COLUMNS = summary_columns()  # summary.csv's documented columns, from the registry (`mpc_mass.episode.columns`)

LIMIT_TOL = 1e-9  # relative tolerance before a limit counts as violated
JOINT_SPEED_LIMIT_SHARE = 0.99  # a joint this close to its speed limit counts as at it


def joint_limit_violations(log: EpisodeLog, robot: Robot) -> int:
    """Return the number of ticks where a joint angle leaves [q_min, q_max] (rad)."""
    q = log["q"]
    span = robot.q_max - robot.q_min
    tol = LIMIT_TOL * np.where(np.isfinite(span), span, 1.0)
    return int(np.sum(np.any((q < robot.q_min - tol) | (q > robot.q_max + tol), axis=1)))


def joint_speed_limit_fraction(log: EpisodeLog, robot: Robot) -> float:
    """Return the share of ticks where some joint runs at ≥ 99 % of its speed limit (rad/s)."""
    return float(np.mean(np.any(np.abs(log["v"]) >= JOINT_SPEED_LIMIT_SHARE * robot.v_max, axis=1)))


def torque_limit_violations(log: EpisodeLog, robot: Robot) -> int:
    """Return the number of ticks where the QP asked for more than ±τ_max (the applied torque is saturated)."""
    return int(np.sum(np.any(np.abs(log["tau_requested"]) > robot.tau_max * (1 + LIMIT_TOL), axis=1)))


REALTIME_MISS_SHARE = 0.01  # a formulation is real time on this machine when at most 1 % of its calls miss


def realtime_columns(gen_ms: np.ndarray, latency_s: float, budget_s: float) -> dict:
    """Return latency_s (declared, s), budget_s, budget_misses (calls slower than budget_s), realtime_ok (≤ 1 %)."""
    misses = int(np.sum(gen_ms > budget_s * 1e3))
    return {"latency_s": latency_s, "budget_s": budget_s, "budget_misses": misses,
            "realtime_ok": bool(misses <= REALTIME_MISS_SHARE * gen_ms.size)}


FAILED_CALLS_FLAG_PCT = 5.0  # a run whose generator failed (raised or reported a failed solve) more often is flagged


def failure_columns(calls: int, raised: int, counters: Mapping[str, int]) -> dict:
    """Return generator_calls, failed_calls_pct (raised or a counter ending in `_failures`, % of calls) and its flag."""
    failed = raised + sum(int(v) for k, v in counters.items() if k.endswith("_failures"))
    pct = 100.0 * failed / calls if calls else 0.0
    return {"generator_calls": int(calls), "failed_calls_pct": pct,
            "failed_calls_flag": bool(pct > FAILED_CALLS_FLAG_PCT)}


def summarize(log: EpisodeLog, robot: Robot, *, formulation: str, scenario: str, definition: str, seed: int,
              bounds: Mapping[str, np.ndarray] | None = None) -> dict:
    """Return the summary row of one episode (masses kg, errors mm / deg, times ms; with `bounds`, oracle columns).

    Its keys are `mpc_mass.episode.columns`' summary columns, then the generator's counters (`log.counters`).
    """
    gen = log["gen_ms"][log["gen_ran"]]
    m_u = log["m_u"]
    m_u_true = log["m_u_true"]  # along the direction to the true human: what perception faults are scored on
    one_row = np.char.endswith(np.asarray(log["qp_solver"]).astype(str), ONE_ROW_SUFFIX)
    row = {
        "formulation": formulation, "robot": robot.name, "scenario": scenario, "definition": definition, "seed": seed,
        "duration_s": round(log.duration_s, 6),
        "m_u_min": float(np.min(m_u)), "m_u_max": float(np.max(m_u)), "m_u_mean": float(np.mean(m_u)),
        "m_u_true_max": float(np.max(m_u_true)), "m_u_true_mean": float(np.mean(m_u_true)),
        "pose_error_max_mm": float(np.max(log["pos_err_mm"])),
        "orientation_error_max_deg": float(np.max(log["ori_err_deg"])),
        "joint_limit_violations": joint_limit_violations(log, robot),
        "joint_speed_limit_fraction": joint_speed_limit_fraction(log, robot),
        "torque_limit_violations": torque_limit_violations(log, robot),
        "energy_violations": int(np.sum(log["e_toward_human"] > log["e_max"] * (1 + LIMIT_TOL))),
        "qp_failures": int(np.sum(log["qp_status"] != "optimal")),
        "qp_rescues": int(np.sum((log["qp_status"] == "optimal") & (log["qp_solver"] != log.qp_backend)
                                 & ~one_row)),
        "qp_one_row": int(np.sum(one_row)),
        "generator_failures": log.generator_failures,
        "generator_time_median_ms": float(np.median(gen)) if gen.size else 0.0,
        "generator_time_p99_ms": float(np.percentile(gen, 99)) if gen.size else 0.0,
        **realtime_columns(gen, log.latency_s, log.budget_s),
        "qp_time_median_ms": float(np.median(log["qp_ms"])),
        "realtime_factor": log.duration_s / log.wall_time_s if log.wall_time_s > 0 else float("inf"),
        "qp_backend": log.qp_backend,
    }
    row.update({name: int(count) for name, count in log.counters.items()})  # the generator's own counts
    row.update(failure_columns(gen.size, log.generator_failures, log.counters))
    if bounds is not None:
        row.update(bounds_summary(bounds))
    if log.task.get("kind") == "path":
        row.update(path_summary(log))
    if "contact_violation" in log.columns and np.any(np.isfinite(log["d_contact"])):
        row.update(safety_summary(log))
    return row


def safety_summary(log: EpisodeLog) -> dict:
    """Return the safety layer's columns of any episode (`mpc_mass.episode.columns`): violation ticks, ratio, m."""
    contact = log["contact_violation"]
    return {
        "min_distance_m": float(np.nanmin(log["d_contact"])),
        "contact_violations": int(np.sum(contact)),
        "contact_violations_person": int(np.sum(contact & log["contact_violation_person"])),
        "ssm_violations": int(np.sum(log["ssm_violation"])),
        "speed_ratio_max": float(np.nanmax(log["speed_ratio_true"])),
    }


def path_summary(log: EpisodeLog) -> dict:
    """Return the moving-task columns of a path episode's log (`mpc_mass.episode.columns`): times s, speeds m/s, mm.

    The ticks until the task ended count for the speed and binding columns.
    """
    task = log.task
    finished = task["finished_at_s"]
    if finished is None:
        covered = max(task["covered_m"], 1e-12)
        task_time, end = log.duration_s * task["total_length_m"] / covered, log.n
    else:
        task_time = float(finished)
        end = min(log.n, int(np.searchsorted(log["t"], finished - 1e-9)))
    limited = log["speed_limited"][:end]
    bound_contact = log["binding_contact"][:end][limited]
    return {
        "task_time_s": float(task_time), "task_unfinished": finished is None,
        "path_speed_mean": float(np.mean(log["path_sdot"][:end])) if end else 0.0,
        "speed_limited_fraction": float(np.mean(limited)) if end else 0.0,
        "binding_clamping_fraction": float(np.mean(bound_contact == "clamping")) if bound_contact.size else 0.0,
        "binding_links": int(len(set(log["binding_link"][:end][limited].tolist()))),
        "path_error_max_mm": float(np.max(log["pos_err_mm"])),
    }


def sample_ticks(t: np.ndarray, every_s: float) -> np.ndarray:
    """Return the tick indices nearest to 0, every_s, 2·every_s, … (s) of the time column t, first and last too."""
    if not every_s > 0:
        raise ValueError(f"every_s must be positive, got {every_s}")
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    grid = t[0] + np.arange(0.0, t[-1] - t[0] + 1e-12, every_s)
    idx = np.clip(np.searchsorted(t, grid - 1e-9), 0, t.size - 1)
    return np.unique(np.concatenate([[0], idx, [t.size - 1]]))


def oracle_bounds(log: EpisodeLog, robot: Robot, target: pin.SE3, definition: str = "khatib",
                  every_s: float = 0.5, oracle: Oracle | None = None,
                  on_progress: Callable[[float], None] | None = None) -> dict[str, np.ndarray]:
    """Return the oracle's bounds at sampled ticks: t (s), m_u, m_u_oracle, m_u_worst (kg), their postures, counts.

    Keys: tick, t, m_u (logged, `definition`), m_u_oracle, m_u_worst, q_oracle and q_worst (k×nv per-DoF angles,
    rad, as the log's q), converged_oracle and converged_worst (starts that converged on the manifold).

    Each sample's NLPs are warm-hinted with the previous sample's optimum and the logged posture (continuation),
    besides the oracle's own random starts on the manifold. A sample where no start converged gives NaN.
    `on_progress(fraction)` is told the share of samples done after each one (it only reports).
    """
    oracle = oracle or Oracle(robot, definition=definition)
    if oracle.definition != definition:
        raise ValueError(f"the oracle minimises the {oracle.definition!r} m_u, the bounds asked for {definition!r}")
    idx = sample_ticks(log["t"], every_s)
    k = idx.size
    out = {"tick": idx, "t": log["t"][idx], "m_u": log[f"m_u_{definition}"][idx],
           "m_u_oracle": np.full(k, np.nan), "m_u_worst": np.full(k, np.nan),
           "q_oracle": np.full((k, robot.nv), np.nan), "q_worst": np.full((k, robot.nv), np.nan),
           "converged_oracle": np.zeros(k, dtype=int), "converged_worst": np.zeros(k, dtype=int)}
    previous = {"oracle": [], "worst": []}
    for i, tick in enumerate(idx):
        q_log = robot.q_from_angles(log["q"][tick])
        u = log["u"][tick]
        for key, solve in (("oracle", oracle.minimize), ("worst", oracle.maximize)):
            res = solve(target, u, previous[key] + [q_log])
            out[f"converged_{key}"][i] = res.converged
            if res.success:
                out[f"m_u_{key}"][i], out[f"q_{key}"][i] = res.m_u, robot.angles(res.q)
                previous[key] = [res.q]
        if on_progress is not None:
            on_progress((i + 1) / k)
    return out


def bounds_summary(bounds: Mapping[str, np.ndarray]) -> dict:
    """Return m_u_oracle_mean (kg), oracle_gap_mean_pct (%), range_position_mean (0 best … 1 worst), failures."""
    m_u, best, worst = (np.asarray(bounds[k], dtype=float) for k in ("m_u", "m_u_oracle", "m_u_worst"))
    ok = np.isfinite(best) & np.isfinite(worst)
    span = worst - best
    position = np.divide(m_u - best, span, out=np.full_like(span, np.nan), where=ok & (span > 1e-12))
    return {
        "m_u_oracle_mean": _nanmean(best),
        "oracle_gap_mean_pct": _nanmean(100.0 * (m_u - best) / best),
        "range_position_mean": _nanmean(position),
        "oracle_failures": int(np.sum(~ok)),
    }


def _nanmean(x: np.ndarray) -> float:
    """Return the mean of the finite entries of x, NaN if there are none."""
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else float("nan")


def reduction_pct(baseline: float, value: float) -> float:
    """Return 100·(baseline − value)/baseline (%): how much lower `value` is than `baseline`."""
    return 100.0 * (baseline - value) / baseline


def add_reductions(rows: list[dict], baseline: str) -> list[dict]:
    """Return copies of rows with m_u_reduction_vs_fixed_{max,mean}_pct (%) against the row named `baseline` and,
    when a `fixed_best` row is there too, m_u_reduction_vs_fixed_best_{max,mean}_pct (%) against it."""
    matches = [r for r in rows if r["formulation"] == baseline]
    if len(matches) != 1:
        names = [r["formulation"] for r in rows]
        raise ValueError(f"baseline {baseline!r} must name exactly one row; formulations: {names}")
    bases = {"fixed": matches[0]}
    best = [r for r in rows if r["formulation"] == "fixed_best"]
    if len(best) == 1 and "m_u_max" in best[0]:
        bases["fixed_best"] = best[0]
    return [{**r, **{f"m_u_reduction_vs_{name}_{stat}_pct": reduction_pct(base[f"m_u_{stat}"], r[f"m_u_{stat}"])
                     for name, base in bases.items() for stat in ("max", "mean")}} for r in rows]


def bounds_csv_text(bounds: Mapping[str, np.ndarray]) -> str:
    """Return the bounds as CSV: t (s), m_u, m_u_oracle, m_u_worst (kg), q_oracle_i, q_worst_i (rad), converged."""
    oracle_angles, worst_angles = (np.asarray(bounds[k]) for k in ("q_oracle", "q_worst"))
    header = list(BOUNDS_CSV_COLUMNS) + [f"q_oracle_{i}" for i in range(oracle_angles.shape[1])] \
        + [f"q_worst_{i}" for i in range(worst_angles.shape[1])] + ["converged_oracle", "converged_worst"]
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(header)
    for i in range(len(bounds["t"])):
        values = [bounds[k][i] for k in BOUNDS_CSV_COLUMNS] + list(oracle_angles[i]) + list(worst_angles[i])
        converged = [int(bounds["converged_oracle"][i]), int(bounds["converged_worst"][i])]
        writer.writerow([f"{float(x):.12g}" for x in values] + converged)
    return buf.getvalue()
