"""`fixed_best`'s posture: the constant posture of the start pose's self-motion with the shortest bound task time.

The scan (`scan_fixed_best`) uses only what the time-optimal bound uses (`mpc_mass.bounds.path_time`): the
scenario's path, its robot (payload, base) and its person as the file declares them at t = 0 (never a random
draw). It

1. follows the self-motion manifold of the task pose at t = 0 (the first waypoint's placement; a 1-D curve for a
   7-DoF arm holding a 6-D pose) by null-space continuation from the scenario's start posture in both directions
   (`self_motion`: a step of `step_rad` along the Jacobian's null vector, then Newton IK back onto the pose), until
   a joint comes within `margin_rad` of its limit, the curve closes on itself, or `max_steps` steps;
2. spreads `postures` samples evenly along the curve's arc length (joint space), and adds the start posture;
3. per sample, runs the bound from that posture, IK by continuation along the path and `bound_times`'
   time-optimal profile over the task's cycles, under one of three speed limits (`BOUNDS`): `chest`, the chest's
   allowed closing speed at the tool (`bound_legs(..., q_start=q, lowest=False)`), or `arm`, the whole-arm law
   of power and force limiting (`mpc_mass.bounds.arm_bound`: every robot body against every capsule, each
   pair's contact type and region; the person as at t = 0), or `path`, the posture-path program on the
   posture's IK branch alone against the person's declared motion (`path_posture_bounds`,
   `mpc_mass.bounds.path_dp` at its default grid: the same law, the person moving, waits allowed; its grid, not
   `samples`). `auto` (the default) takes `arm` where the scenario's law gives no credit
   for stopping before contact (`braking_fraction = 0`, the law the whole-arm bound is the bound of) and
   `chest` elsewhere; a sample from which the path leaves reach or the joint limits scores inf.

The answer is the sample with the smallest bound task time (the start posture included, so it is never worse than
the start; among ties the start posture, else the lowest m_R: where the limit never binds, every posture ties).
`mpc-mass fixed-best SCENARIO --write` stores it in the scenario file as `[baselines] fixed_best_q_deg`, which an
episode of a formulation with `start = "fixed_best"` starts from and holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpc_mass.bounds.arm_bound import ArmContact, arm_bound_legs, arm_bound_times
from mpc_mass.bounds.path_time import ChestContact, bound_legs, bound_times
from mpc_mass.bounds.self_motion import MARGIN_RAD, STEP_RAD, null_direction, self_motion, spread

POSTURES = 21
BOUNDS = ("auto", "chest", "arm", "path")  # the speed limit the scan's bound uses (module docstring, step 3)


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
    bound: str = "chest"  # the speed limit of the bound (`BOUNDS`, resolved: "chest" or "arm")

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


def arm_posture_bound(scenario, q: np.ndarray, contact, samples: int = 41) -> float:
    """Return the whole-arm bound task time (s) of the path from the constant posture q (`arm_bound`'s branch; inf
    when the path leaves reach or the joint limits from it)."""
    task = scenario.task
    try:
        legs = arm_bound_legs(scenario, q, samples, None, contact)
    except ValueError:
        return math.inf
    return arm_bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)["branch_s"]


def resolve_bound(scenario, bound: str = "auto") -> str:
    """Return the scan's speed limit for `scenario` ("chest" or "arm"; `auto`: module docstring, step 3)."""
    if bound not in BOUNDS:
        raise ValueError(f"fixed_best bound {bound!r} is not one of {list(BOUNDS)}")
    if bound != "auto":
        return bound
    return "arm" if scenario.safety.resolved("path").braking_fraction == 0 else "chest"


def scan_fixed_best(scenario, postures: int = POSTURES, samples: int = 41, step_rad: float = STEP_RAD,
                    margin_rad: float = MARGIN_RAD, bound: str = "auto") -> ScanResult:
    """Return the scan of `scenario`'s start pose's self-motion under `bound` (`BOUNDS`; module docstring); raises
    ValueError for a hold task (no path: no bound to minimise)."""
    from mpc_mass.episode.scenarios import PathTask

    if not isinstance(scenario.task, PathTask):
        raise ValueError(f"scenario {scenario.name!r}: fixed_best needs a path task (the bound it minimises is a "
                         "path's task time); this one holds a pose")
    bound = resolve_bound(scenario, bound)
    contact = ChestContact.of(scenario)
    arm = ArmContact.of(scenario) if bound == "arm" else None
    robot = contact.robot
    target, q_start = scenario.task_and_start(robot)
    curve, closed = self_motion(robot, target, q_start, step_rad, margin_rad)
    start_index = int(np.argmin([np.linalg.norm(robot.angles(q) - robot.angles(q_start)) for q in curve]))
    picked = sorted(set(spread(curve, robot, postures, closed).tolist()) | {start_index})
    moving = path_posture_bounds(scenario, [curve[i] for i in picked]) if bound == "path" else None
    rows = []
    for n, i in enumerate(picked):
        q = curve[i]
        m_r = contact.at(target, q, lowest=False)[2]
        if moving is not None:
            time = moving[n]
        else:
            time = posture_bound(scenario, q, contact, samples) if arm is None else arm_posture_bound(scenario, q, arm,
                                                                                                        samples)
        rows.append(ScanRow(tuple(float(v) for v in np.degrees(robot.angles(q))), time, float(m_r), i == start_index))
    return ScanResult(scenario.name, tuple(rows), best_index(rows), len(curve), closed, bound)


def path_posture_bounds(scenario, postures: list[np.ndarray]) -> list[float]:
    """Return per constant posture the posture-path program's task time (s) on its IK branch alone, against the
    person's declared motion (`mpc_mass.bounds.path_dp`, its default grid; inf where the branch leaves reach or
    the joint limits, or no plan on it reaches the end)."""
    from mpc_mass.bounds.path_dp import PathBoundSettings, PathDP
    from mpc_mass.episode.path import segments_of
    from mpc_mass.posture.branch_following import ik_branch

    settings, robot, task = PathBoundSettings(), scenario.load_robot(), scenario.task
    thetas, index = [], []
    for q in postures:
        try:
            theta = ik_branch(robot, segments_of(task) * task.cycles, q, settings.samples).theta
        except ValueError:
            index.append(None)
            continue
        ok = np.all(theta >= robot.q_min) and np.all(theta <= robot.q_max)
        index.append(len(thetas) if ok else None)
        if ok:
            thetas.append(theta)
    if not thetas:
        return [math.inf] * len(postures)
    dp = PathDP(scenario, settings, branches=(np.array(thetas), 0))
    times = [dp.solve(np.array([j])) for j in range(len(thetas))]
    return [math.inf if k is None or times[k] is None else times[k].task_time_s for k in index]


def best_index(rows) -> int:
    """Return the index of the row with the smallest bound time; among ties (1e-9 s) the start posture (nothing to
    gain by moving), else the lowest m_R."""
    shortest = min(r.bound_s for r in rows)
    tied = [i for i, r in enumerate(rows) if r.bound_s <= shortest + 1e-9]
    return min(tied, key=lambda i: (not rows[i].start, rows[i].m_r_kg))


def format_scan(result: ScanResult) -> str:
    """Return the scan's table as text: one posture per line, the best and the start marked."""
    lines = [f"fixed_best scan of {result.scenario}: {len(result.rows)} postures of a self-motion curve of "
             f"{result.curve_points} points ({'closed' if result.closed else 'ended at joint limits'}), "
             f"bound: {_BOUND_NAMES[result.bound]}",
             f"{'':3} {'bound [s]':>9} {'m_R [kg]':>8}  q [deg]"]
    for i, r in enumerate(result.rows):
        mark = ("*" if i == result.best else " ") + ("s" if r.start else " ")
        lines.append(f"{mark:3} {r.bound_s:9.3f} {r.m_r_kg:8.3f}  [{', '.join(f'{v:.1f}' for v in r.q_deg)}]")
    lines.append(f"best (*): {result.best_row.bound_s:.3f} s; start posture (s): {result.start_row.bound_s:.3f} s "
                 f"({result.gain_pct:.1f} % shorter)")
    return "\n".join(lines)


_BOUND_NAMES = {"chest": "the chest's contact speed at the tool", "arm": "the whole arm under power and force limiting",
                "path": "the posture-path program on the branch alone, the person's declared motion"}


def replace_baselines(text: str, q_deg, comments: list[str]) -> str:
    """Return a scenario file's text with its `[baselines]` table (replaced if there is one, else appended) holding
    `fixed_best_q_deg = q_deg` (deg) under the `comments` lines; the rest of the file, comments included, is kept."""
    out, inside = [], False
    for line in text.splitlines():
        if line.strip().startswith("["):
            inside = line.strip() == "[baselines]"
        if not inside:
            out.append(line)
    while out and not out[-1].strip():
        out.pop()
    angles = ", ".join(f"{v:.6f}" for v in q_deg)
    out += ["", "[baselines]", *(f"# {c}" for c in comments), f"fixed_best_q_deg = [{angles}]"]
    return "\n".join(out) + "\n"


def with_baselines(text: str, result: ScanResult) -> str:
    """Return a scenario file's text with its `[baselines]` holding the scan's best posture (`replace_baselines`)."""
    best, start = result.best_row, result.start_row
    return replace_baselines(text, best.q_deg, [
        f"fixed_best (`mpc-mass fixed-best {result.scenario} --write`, mpc_mass.bounds.posture_scan): the",
        "constant posture of the first waypoint's self-motion with the shortest time-optimal bound, "
        f"{best.bound_s:.3f} s",
        f"(bound: {_BOUND_NAMES[result.bound]})",
        f"(the start posture's: {start.bound_s:.3f} s; m_R toward the chest {best.m_r_kg:.2f} kg, "
        f"start {start.m_r_kg:.2f} kg)"])


__all__ = ["BOUNDS", "ScanResult", "ScanRow", "arm_posture_bound", "best_index", "format_scan", "null_direction",
           "posture_bound", "replace_baselines", "resolve_bound", "scan_fixed_best", "self_motion", "spread",
           "with_baselines"]
