"""The posture-path bound of a path task: dynamic programming over path samples, IK branches and path speeds, the
person's motion known (`mpc-mass path-bound`).

The clairvoyant NLP (`mpc_mass.bounds.path_clairvoyant`) frees the posture continuously but is local: IPOPT stops
where it stops, and its answer moves with the grid (on `side-pass-pfl` 4.4 % at 20 samples per segment, 0.1 % at
40). This bound states the same minimum-time problem on a finite set of choices and solves it globally by dynamic
programming:

* the path: `PathGrid` (every segment of every cycle, `samples` intervals each, at rest at the segment ends);
* the postures: `postures` IK branches, postures spread along the self-motion of the first pose through
  `fixed_best`'s posture (itself among them), each continued along the whole path by IK
  (`branch_following.ik_branch`); on a task whose yaw is free, the same again with the tool turned about its own
  axis by each of `yaw_offsets_deg`; a branch that leaves reach or the joint limits is dropped;
* the path speed: `speeds` levels in [0, the task's peak speed], evenly spaced in c², 0 at rest samples;
* a step from sample i on branch j at speed c_a to sample i + 1 on branch j' at speed c_b is allowed when
  |c_b² − c_a²| ≤ 2 a Δs (the task's path acceleration), c_a + c_b > 0, the joints' speed |D| c within v_max at
  both ends (D = (θ_j'[i+1] − θ_j[i]) / Δs, rad per m of path: a switch of branch is joint motion like any other),
  and every robot body's closing speed toward every capsule of the person, W_p D c, within (1 − margin) of the
  pair's allowed speed at both ends (the loop's compiled pair law, `mpc_mass.safety.kernel`: every body, every
  capsule, perfect perception, power and force limiting; the person at the step's departure time, read at the two
  points of a `time_step_s` grid around it, the lower); the step takes the shortest time from c_a to c_b with the
  path acceleration within its limit and the speed in between at most the lower of the two ends' caps
  (`interval_time`: accelerate, cruise, decelerate), so that a coarse grid does not crawl between samples;
* at rest (a segment's end, or a state from which every step is blocked) the plan may wait for the person, in
  steps of `time_step_s` up to `wait_s`;
* the value: the earliest arrival time at every (sample, branch, speed); the answer, the earliest at the last sample.

The branches must be about as dense as the samples: a switch to the next branch has to fit in one step at the
speeds reached (`postures` 25 at 10 samples per segment on the side pass of 0.8 m: about 0.1 rad between branches,
0.08 m between samples), so a finer path grid needs more postures; with the postures fixed, a finer grid makes
every switch dearer and the gain falls toward nothing, an artefact, not a result.

`branch_s` is the same program on `fixed_best`'s branch alone (a constant posture reference, followed exactly),
`constant_s` the best single branch, `free_s` with switching; `gain_pct` = 1 − free_s / branch_s is what a
posture strategy could buy over `fixed_best` within this model. What it is and is not: a global optimum on its
grid, not a bound of the loop. The postures are a finite set and the speeds a grid (both make it slower than the
continuous problem), the earliest arrival per state is kept (a later one could meet a person who has moved away),
the pairs are checked at the samples only, and joint accelerations and torques are not limited (a branch switch
is a jump of the joints' speed: faster than the loop); its absolute times are the grid's,
which is why a formulation's capture is measured against the ratio of two runs of the same program.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.bounds.path_clairvoyant import PathClairvoyant, PathClairvoyantSettings
from mpc_mass.bounds.self_motion import self_motion, spread

POSTURES = 25
SPEEDS = 30
# below this gain over fixed_best (%) a share of it says nothing (a formulation's noise is larger): none is given
MIN_GAIN_PCT = 1.0


@dataclass(frozen=True)
class PathBoundSettings:
    """The program's grid: samples per segment, branches, yaw offsets (yaw-free tasks), speed levels, time grid."""

    samples: int = 10
    postures: int = POSTURES
    yaw_offsets_deg: tuple[float, ...] = (-30.0, -15.0, 15.0, 30.0)  # besides 0, where the task frees the yaw
    speeds: int = SPEEDS
    time_step_s: float = 0.1
    wait_s: float = 2.0  # the longest wait at rest for the person to move (at a segment's end, or where blocked)

    def __post_init__(self) -> None:
        if self.samples < 2 or self.postures < 1 or self.speeds < 3 or not self.time_step_s > 0 \
                or not self.wait_s >= 0:
            raise ValueError(f"samples >= 2, postures >= 1, speeds >= 3, time_step_s > 0 and wait_s >= 0 are "
                             f"needed, got {self.samples}, {self.postures}, {self.speeds}, {self.time_step_s}, "
                             f"{self.wait_s}")


@dataclass(frozen=True, eq=False)
class PathDPPlan:
    """One program's answer: its task time (s), and per sample the branch, the path speed (m/s), the arrival time
    (s) and the wait there before the next step (s; at rest only)."""

    task_time_s: float
    branch: np.ndarray
    speed: np.ndarray
    t: np.ndarray
    wait: np.ndarray


@dataclass(frozen=True, eq=False)
class PathBound:
    """The bound of one scenario: the branches' angles (B, S, nv) rad, fixed_best's index, the plans."""

    scenario: str
    robot: str
    settings: PathBoundSettings
    theta: np.ndarray
    fixed_best: int
    branch: PathDPPlan
    constant: tuple[PathDPPlan | None, ...]  # per branch held alone (None: it cannot reach the end)
    free: PathDPPlan
    wall_s: float

    def summary(self) -> dict:
        """Return the task times (s), the gain of the free plan over fixed_best's branch and over the best single
        branch (%), the branches' count and how often the free plan switches branch."""
        best = min((p for p in self.constant if p is not None), key=lambda p: p.task_time_s)
        return {"scenario": self.scenario, "robot": self.robot, "branches": len(self.theta),
                "branch_s": self.branch.task_time_s, "constant_s": best.task_time_s, "free_s": self.free.task_time_s,
                "gain_pct": 100.0 * (1.0 - self.free.task_time_s / self.branch.task_time_s),
                "gain_vs_constant_pct": 100.0 * (1.0 - self.free.task_time_s / best.task_time_s),
                "switches": int(np.count_nonzero(np.diff(self.free.branch))), "wall_s": self.wall_s}


@dataclass(frozen=True)
class _Turned:
    """A path segment with the tool turned about its own z axis by `yaw` rad (the placement's local frame)."""

    segment: object
    yaw: float

    @property
    def length(self) -> float:
        return self.segment.length

    def placement(self, s: float) -> pin.SE3:
        return self.segment.placement(s) * pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, self.yaw), np.zeros(3))


def interval_time(c0, c1, top, accel: float, ds: float):
    """Return the shortest time (s) over ds (m) from path speed c0 to c1 (m/s) with |path acceleration| ≤ accel
    (m/s²) and speeds ≤ top (m/s) in between: accelerate, cruise at the top if reached, decelerate; inf where no
    such motion exists (c0 = c1 = 0, or an end above the top or out of the acceleration's reach). Broadcasts."""
    c0, c1, top = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (c0, c1, top)))
    v = np.minimum(top, np.sqrt(np.maximum(accel * ds + 0.5 * (c0**2 + c1**2), 0.0)))
    feasible = (v > 0.0) & (c0 <= v + 1e-12) & (c1 <= v + 1e-12) & (np.abs(c1**2 - c0**2) <= 2 * accel * ds + 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        cruise = np.maximum(ds - (2.0 * v**2 - c0**2 - c1**2) / (2.0 * accel), 0.0)
        t = (2.0 * v - c0 - c1) / accel + cruise / v
    return np.where(feasible, t, np.inf)


@dataclass(frozen=True, eq=False)
class _Step:
    """The steps from sample i on branch j to the branches `to` of sample i + 1: their joint motion D (B', nv; rad
    per m of path), its speed cap (B',; m/s), the levels allowed on arrival (L,; bool) and the sample spacing (m)."""

    i: int
    j: int
    to: np.ndarray
    D: np.ndarray
    joint_cap: np.ndarray
    end: np.ndarray
    ds: float


class PathDP:
    """One scenario's program (module docstring): its branches, its cached pair tables and the forward pass."""

    def __init__(self, scenario, settings: PathBoundSettings = PathBoundSettings(),
                 branches: tuple[np.ndarray, int] | None = None) -> None:
        """`branches`: the branches' angles (B, S, nv) rad and the start's index, instead of `self.branches()`."""
        self.scenario, self.settings = scenario, settings
        self.nlp = PathClairvoyant(scenario, PathClairvoyantSettings(samples=settings.samples), pair_law="compiled")
        self.robot, self.grid = self.nlp.robot, self.nlp.grid
        levels = np.linspace(0.0, 1.0, settings.speeds)
        self.levels = scenario.task.peak_speed_m_s * np.sqrt(levels)  # evenly spaced in c²
        self._tables: dict[tuple[int, int], tuple[dict, dict]] = {}  # (sample, time step) → per branch W, allowed
        self._bodies: dict[tuple[int, int], tuple] = {}
        self._people: dict[int, tuple] = {}
        self._still = np.zeros(self.robot.nv)
        self._keep = 1.0 - self.nlp.contact.settings.margin
        self.theta, self.fixed_best = self.branches() if branches is None else branches

    def branches(self) -> tuple[np.ndarray, int]:
        """Return the branches' angles (B, S, nv) rad in curve order per yaw offset, and fixed_best's index."""
        from mpc_mass.episode.path import segments_of
        from mpc_mass.posture.branch_following import ik_branch

        sc, robot, st = self.scenario, self.robot, self.settings
        stored = sc.baselines.fixed_best_q_deg is not None
        _, q0 = sc.task_and_start(robot, start="fixed_best" if stored else "scenario")
        segments = segments_of(sc.task) * sc.task.cycles
        yaws = [0.0] + ([math.radians(y) for y in st.yaw_offsets_deg] if sc.task.free_axes else [])
        out, fixed = [], -1
        for yaw in yaws:
            turned = [_Turned(s, yaw) for s in segments]
            target = turned[0].placement(0.0)
            start = q0 if yaw == 0.0 else self._solve(target, q0)
            if start is None:
                continue
            curve, closed = self_motion(robot, target, start)
            picks = set(spread(curve, robot, st.postures, closed).tolist())
            own = int(np.argmin([np.linalg.norm(robot.angles(q) - robot.angles(start)) for q in curve]))
            for k in sorted(picks | {own}):
                try:
                    theta = ik_branch(robot, turned, curve[k], st.samples).theta
                except ValueError:
                    continue
                if np.any(theta < robot.q_min) or np.any(theta > robot.q_max):
                    continue
                if yaw == 0.0 and k == own:
                    fixed = len(out)
                out.append(theta)
        if fixed < 0:
            raise ValueError(f"{sc.name}: fixed_best's branch leaves reach or the joint limits along the path")
        return np.array(out), fixed

    def _solve(self, target: pin.SE3, q: np.ndarray) -> np.ndarray | None:
        from mpc_mass.model.kinematics import solve_ik

        try:
            return solve_ik(self.robot, target, q, tol=1e-12, max_iter=200)
        except ValueError:
            return None

    def table(self, i: int, j: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Return (W (P, nv): every pair's uᵀ J_p, (1 − margin) v_allowed (P,) m/s) at sample i on branch j against
        the person at k time steps (the loop's compiled pair law; the bodies cached per sample and branch)."""
        if (i, j) not in self._bodies:
            self._bodies[(i, j)] = self.nlp.bodies_at(self.robot.q_from_angles(self.theta[j, i]), self._still)
        if k not in self._people:
            self._people[k] = self.nlp.human_at(k * self.settings.time_step_s)
        bodies, chol, context = self._bodies[(i, j)]
        pairs = self.nlp._law(bodies, chol, self._still, *self._people[k], context)
        return pairs.W, self._keep * pairs.v_allowed

    def _stacked(self, i: int, k: int, branches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return `table` of sample i at time step k stacked over `branches` ((B', P, nv), (B', P)); cached."""
        if (i, k) not in self._tables:
            self._tables[(i, k)] = ({}, {})
        Ws, allowed = self._tables[(i, k)]
        for j in branches:
            if int(j) not in Ws:
                Ws[int(j)], allowed[int(j)] = self.table(i, int(j), k)
        return np.array([Ws[int(j)] for j in branches]), np.array([allowed[int(j)] for j in branches])

    def caps(self, i: int, branches: np.ndarray, t: float, D: np.ndarray) -> np.ndarray:
        """Return per row b of D the largest path speed (m/s) at sample i on branch `branches[b]` (one branch: the
        same for every row) with its joints moving at D[b] (rad per m of path) at which every pair keeps
        (1 − margin) of its allowed speed against the person at the two time-grid points around t (s), the lower;
        inf where nothing closes."""
        k = int(math.floor(t / self.settings.time_step_s))
        out = np.full(len(D), np.inf)
        for kk in (k, k + 1):
            W, allowed = self._stacked(i, kk, branches)
            beta = (W @ D[:, :, None])[:, :, 0]  # (B', P): one branch's tables broadcast over the rows
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(beta > 1e-12, allowed / beta, np.inf)
            out = np.minimum(out, ratio.min(axis=1))
        return out

    def _relax(self, T: np.ndarray, parent: np.ndarray, step: _Step, group: np.ndarray, t0: np.ndarray, wait: int
               ) -> bool:
        """Relax the steps of `step` from its levels `group` departing at the times t0 (s, within one time step):
        lower T and set parent where they arrive earlier; return whether any reaches the next sample."""
        c, h, i, j, to = self.levels, self.settings.time_step_s, step.i, step.j, step.to
        t_mid = (math.floor(t0[0] / h) + 0.5) * h
        dep = np.minimum(self.caps(i, np.array([j]), t_mid, step.D), step.joint_cap)  # (B',)
        arr = np.minimum(self.caps(i + 1, to, t_mid, step.D), step.joint_cap)
        # both ends and the way between within the lower end's cap (`interval_time`: inf where not)
        top = np.minimum(np.minimum(dep, arr), self.scenario.task.peak_speed_m_s)
        tau = interval_time(c[group][:, None, None], c[None, None, :], top[None, :, None],
                            self.scenario.task.accel_limit_m_s2, step.ds)
        t1 = np.where(step.end[None, None, :], t0[:, None, None] + tau, np.inf)  # (A, B', L)
        arrive = t1.min(axis=0)
        better = arrive < T[i + 1, to]
        if np.any(better):
            rows, cols = np.nonzero(better)
            T[i + 1, to[rows], cols] = arrive[rows, cols]
            parent[i + 1, to[rows], cols] = np.stack(
                [np.full(len(rows), j), group[t1.argmin(axis=0)][rows, cols], np.full(len(rows), wait)], axis=1)
        return bool(np.isfinite(arrive).any())

    def solve(self, allowed: np.ndarray | None = None) -> PathDPPlan | None:
        """Return the earliest plan over the branches `allowed` (default: all), the forward pass of the docstring,
        from rest on fixed_best's branch (where it is allowed; else on the first allowed); None where no plan
        reaches the path's end (a branch through a singular posture, whose joints would need unbounded speed)."""
        g, v_max = self.grid, self.robot.v_max
        B, S = self.theta.shape[:2]
        allowed = np.arange(B) if allowed is None else np.asarray(allowed)
        c, L, h = self.levels, len(self.levels), self.settings.time_step_s
        T = np.full((S, B, L), np.inf)
        # at rest at t = 0 on fixed_best's branch (the episode's start posture), or on the one branch allowed
        T[0, self.fixed_best if self.fixed_best in allowed else int(allowed[0]), 0] = 0.0
        parent = np.full((S, B, L, 3), -1, dtype=int)  # (branch, level, wait steps) of the step that arrived
        waits = int(round(self.settings.wait_s / h))
        for i in range(S - 1):
            ds = float(g.ds[i])
            end = np.arange(L) == 0 if g.rest[i + 1] else np.ones(L, dtype=bool)
            for j in np.flatnonzero(np.isfinite(T[i]).any(axis=1)):
                D = (self.theta[allowed, i + 1] - self.theta[j, i]) / ds  # (B', nv) rad per m of path
                with np.errstate(divide="ignore"):
                    joint_cap = np.min(np.where(np.abs(D) > 1e-12, v_max / np.abs(D), np.inf), axis=1)
                near = joint_cap >= c[1]  # a step needs a nonzero speed at one end: below c[1] no level moves
                to, D, joint_cap = allowed[near], D[near], joint_cap[near]

                step = _Step(i, j, to, D, joint_cap, end, ds)
                levels = np.flatnonzero(np.isfinite(T[i, j]))
                ks = np.floor(T[i, j, levels] / h).astype(int)
                moved = {int(k): self._relax(T, parent, step, levels[ks == k], T[i, j, levels[ks == k]], 0)
                         for k in np.unique(ks)}
                if np.isfinite(T[i, j, 0]) and (g.rest[i] or not moved[int(math.floor(T[i, j, 0] / h))]):
                    for m in range(1, waits + 1):  # at rest: wait for the person (at a segment's end, or blocked)
                        self._relax(T, parent, step, np.array([0]), np.array([T[i, j, 0] + m * h]), m)
        j, a = np.unravel_index(np.argmin(T[-1]), T[-1].shape)
        total = float(T[-1, j, a])
        if not math.isfinite(total):
            return None
        branch, speed, times, wait = np.zeros(S, dtype=int), np.zeros(S), np.zeros(S), np.zeros(S)
        for i in range(S - 1, -1, -1):
            branch[i], speed[i], times[i] = j, c[a], T[i, j, a]
            j, a, m = parent[i, j, a]
            if i > 0:
                wait[i - 1] = m * h
        return PathDPPlan(total, branch, speed, times, wait)


def path_bound(scenario, settings: PathBoundSettings = PathBoundSettings()) -> PathBound:
    """Return the posture-path bound of `scenario` (a path task under power and force limiting)."""
    start = time.perf_counter()
    dp = PathDP(scenario, settings)
    constant = tuple(dp.solve(np.array([j])) for j in range(len(dp.theta)))
    free = dp.solve()
    if constant[dp.fixed_best] is None or free is None:
        raise ValueError(f"{scenario.name}: no plan of the program reaches the path's end from fixed_best's posture")
    return PathBound(scenario.name, scenario.robot, settings, dp.theta, dp.fixed_best, constant[dp.fixed_best],
                     constant, free, time.perf_counter() - start)


def score_run(bound: PathBound, run_dir) -> list[dict]:
    """Return per formulation of a `mpc-mass compare` run of the bound's scenario its task time (s; NaN where the task
    did not finish), its contact and SSM violation ticks, its gain over the run's own `fixed_best` (%) and the share
    of the bound's gain over `fixed_best` it captures (%; None where the bound gains less than `MIN_GAIN_PCT`).
    ValueError for a run of another scenario or robot, or one without `fixed_best`."""
    import csv
    import json
    from pathlib import Path

    run_dir = Path(run_dir)
    config = json.loads((run_dir / "config.json").read_text(encoding="utf-8"))
    if (config["scenario"]["name"], config["robot"]) != (bound.scenario, bound.robot):
        raise ValueError(f"{run_dir}: a run of {config['scenario']['name']!r} on {config['robot']!r}, not of the "
                         f"bound's {bound.scenario!r} on {bound.robot!r}")
    with open(run_dir / "summary.csv", newline="", encoding="utf-8") as f:
        rows = {r["formulation"]: r for r in csv.DictReader(f)}
    if "fixed_best" not in rows:
        raise ValueError(f"{run_dir}: the run has no fixed_best (formulations: {sorted(rows)}); the capture is "
                         "measured against it")

    def task_time(row: dict) -> float:
        return math.nan if row["task_unfinished"] == "True" else float(row["task_time_s"])

    base, gain = task_time(rows["fixed_best"]), bound.summary()["gain_pct"]
    out = []
    for name, row in rows.items():
        t = task_time(row)
        vs = 100.0 * (1.0 - t / base)
        out.append({"formulation": name, "task_time_s": t, "contact_violations": int(row["contact_violations"]),
                    "ssm_violations": int(row["ssm_violations"]), "vs_fixed_best_pct": vs,
                    "capture_pct": 100.0 * vs / gain if gain >= MIN_GAIN_PCT else None})
    return out


__all__ = ["PathBound", "PathBoundSettings", "PathDP", "PathDPPlan", "interval_time", "path_bound", "score_run"]
