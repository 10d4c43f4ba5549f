"""`fixed_best`'s posture: the constant posture of the start pose's self-motion with the shortest bound task time.

The scan (`scan_fixed_best`) uses only what the time-optimal bound uses (`mpc_mass.bounds.path_time`): the
scenario's path, its robot (payload, base) and its person as the file declares them at t = 0 (never a random
draw). It

1. follows the self-motion manifold of the task pose at t = 0 (the first waypoint's placement; a 1-D curve for a
   7-DoF arm holding a 6-D pose) by null-space continuation from the scenario's start posture in both directions
   (`self_motion`: a step of `step_rad` along the Jacobian's null vector, then Newton IK back onto the pose), until
   a joint comes within `margin_rad` of its limit, the curve closes on itself, or `max_steps` steps;
2. spreads `postures` samples evenly along the curve's arc length (joint space), and adds the start posture;
3. per sample, runs the bound from that posture (`bound_legs(..., q_start=q, lowest=False)`: IK by continuation
   along the path, the chest's allowed closing speed, `bound_times`' time-optimal profile over the task's cycles);
   a sample from which the path leaves reach or the joint limits scores inf.

The answer is the sample with the smallest bound task time (the start posture included, so it is never worse than
the start; among ties the start posture, else the lowest m_R: where the limit never binds, every posture ties).
`mpc-mass fixed-best SCENARIO --write` stores it in the scenario file as `[baselines] fixed_best_q_deg`, which an
episode of a formulation with `start = "fixed_best"` starts from and holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.bounds.path_time import ChestContact, bound_legs, bound_times
from mpc_mass.model.kinematics import solve_ik

POSTURES = 21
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


@dataclass(frozen=True)
class ScanRow:
    """One scanned posture: its angles (deg), its bound task time (s; inf: the path leaves reach from it), m_R at the
    first waypoint toward the chest (kg), and whether it is the scenario's start posture."""

    q_deg: tuple[float, ...]
    bound_s: float
    m_r_kg: float
    start: bool = False


@dataclass(frozen=True)
class ScanResult:
    """The scan's table (curve order, the start posture among it), the best row's index, and the curve's facts."""

    scenario: str
    rows: tuple[ScanRow, ...]
    best: int
    curve_points: int
    closed: bool

    @property
    def best_row(self) -> ScanRow:
        return self.rows[self.best]

    @property
    def start_row(self) -> ScanRow:
        return next(r for r in self.rows if r.start)

    @property
    def gain_pct(self) -> float:
        """Return how much shorter the best posture's bound is than the start posture's (%)."""
        return 100.0 * (1.0 - self.best_row.bound_s / self.start_row.bound_s)


def posture_bound(scenario, q: np.ndarray, contact: ChestContact, samples: int = 41) -> float:
    """Return the bound task time (s) of the path from the constant posture q (inf when the path leaves reach)."""
    task = scenario.task
    try:
        legs = bound_legs(scenario, samples, q_start=q, lowest=False, contact=contact)
    except ValueError:
        return math.inf
    return bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)["fixed_s"]


def scan_fixed_best(scenario, postures: int = POSTURES, samples: int = 41, step_rad: float = STEP_RAD,
                    margin_rad: float = MARGIN_RAD) -> ScanResult:
    """Return the scan of `scenario`'s start pose's self-motion (module docstring); raises ValueError for a hold
    task (no path: no bound to minimise)."""
    from mpc_mass.episode.scenarios import PathTask

    if not isinstance(scenario.task, PathTask):
        raise ValueError(f"scenario {scenario.name!r}: fixed_best needs a path task (the bound it minimises is a "
                         "path's task time); this one holds a pose")
    contact = ChestContact.of(scenario)
    robot = contact.robot
    target, q_start = scenario.task_and_start(robot)
    curve, closed = self_motion(robot, target, q_start, step_rad, margin_rad)
    start_index = int(np.argmin([np.linalg.norm(robot.angles(q) - robot.angles(q_start)) for q in curve]))
    picked = sorted(set(spread(curve, robot, postures, closed).tolist()) | {start_index})
    rows = []
    for i in picked:
        q = curve[i]
        m_r = contact.at(target, q, lowest=False)[2]
        rows.append(ScanRow(tuple(float(v) for v in np.degrees(robot.angles(q))),
                            posture_bound(scenario, q, contact, samples), float(m_r), i == start_index))
    return ScanResult(scenario.name, tuple(rows), best_index(rows), len(curve), closed)


def best_index(rows) -> int:
    """Return the index of the row with the smallest bound time; among ties (1e-9 s) the start posture (nothing to
    gain by moving), else the lowest m_R."""
    shortest = min(r.bound_s for r in rows)
    tied = [i for i, r in enumerate(rows) if r.bound_s <= shortest + 1e-9]
    return min(tied, key=lambda i: (not rows[i].start, rows[i].m_r_kg))


def format_scan(result: ScanResult) -> str:
    """Return the scan's table as text: one posture per line, the best and the start marked."""
    lines = [f"fixed_best scan of {result.scenario}: {len(result.rows)} postures of a self-motion curve of "
             f"{result.curve_points} points ({'closed' if result.closed else 'ended at joint limits'})",
             f"{'':3} {'bound [s]':>9} {'m_R [kg]':>8}  q [deg]"]
    for i, r in enumerate(result.rows):
        mark = ("*" if i == result.best else " ") + ("s" if r.start else " ")
        lines.append(f"{mark:3} {r.bound_s:9.3f} {r.m_r_kg:8.3f}  [{', '.join(f'{v:.1f}' for v in r.q_deg)}]")
    lines.append(f"best (*): {result.best_row.bound_s:.3f} s; start posture (s): {result.start_row.bound_s:.3f} s "
                 f"({result.gain_pct:.1f} % shorter)")
    return "\n".join(lines)


def with_baselines(text: str, result: ScanResult) -> str:
    """Return a scenario file's text with its `[baselines]` table (replaced if there is one, else appended) holding
    the scan's best posture; the rest of the file, comments included, is kept."""
    lines = text.splitlines()
    out, inside = [], False
    for line in lines:
        header = line.strip().startswith("[")
        if header:
            inside = line.strip() == "[baselines]"
        if not inside:
            out.append(line)
    while out and not out[-1].strip():
        out.pop()
    best, start = result.best_row, result.start_row
    angles = ", ".join(f"{v:.6f}" for v in best.q_deg)
    out += ["", "[baselines]",
            f"# fixed_best (`mpc-mass fixed-best {result.scenario} --write`, mpc_mass.bounds.posture_scan): the",
            "# constant posture of the first waypoint's self-motion with the shortest time-optimal bound, "
            f"{best.bound_s:.3f} s",
            f"# (the start posture's: {start.bound_s:.3f} s; m_R toward the chest {best.m_r_kg:.2f} kg, "
            f"start {start.m_r_kg:.2f} kg)",
            f"fixed_best_q_deg = [{angles}]"]
    return "\n".join(out) + "\n"


__all__ = ["ScanResult", "ScanRow", "best_index", "format_scan", "null_direction", "posture_bound", "scan_fixed_best",
           "self_motion", "spread", "with_baselines"]
