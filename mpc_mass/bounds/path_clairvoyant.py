"""The clairvoyant bound of a path task: one minimum-time NLP over the whole task, knowing the person's motion.

The hold task's clairvoyant bound (`mpc_mass.bounds.clairvoyant`) knows the person and frees the posture on a time
grid; a path task's time is what posture buys, so this one is stated on the path (a TOPP-style grid) and solved
once by IPOPT:

* grid: every segment of every cycle (`mpc_mass.episode.path.segments_of`, run rest to rest as the loop runs them)
  sampled at `samples` + 1 points s_i, Δs = L / samples apart; the samples where two segments meet are shared;
* variables: per sample the joint angles θ_i (rad), the path speed c_i = ṡ(s_i) ≥ 0 (m/s), c = 0 at every
  segment's ends, and its time t_i (s, t_0 = 0); an interval may take longer than at constant path acceleration,
  (t_{i+1} − t_i)(c_i + c_{i+1}) ≥ 2 Δs, so the plan can slow down and wait between samples;
* the task pose (its free axes free) held exactly at every sample; θ within the joint limits; per interval the joint
  velocity D c with D = (θ_{i+1} − θ_i) / Δs (rad per m of path) at both ends' speeds: |D| c ≤ v_max; at every
  interior sample every robot body's closing speed toward every capsule of the person, w_p(θ) · D c, at most
  (1 − margin) of the pair's allowed speed v_allowed,p(θ, person at t_i) (`mpc_mass.safety.kernel`'s pair law, the
  loop's, on the symbolic model, with perfect perception: no age, no uncertainty; the person a B-spline of time
  through the true motion at 100 Hz); |path acceleration| ≤ the task's limit, c ≤ its peak speed;
* objective: the task time t_S.

`posture = "free"` frees θ (the clairvoyant bound); `posture = "branch"` fixes θ to the branch IK reaches from
the start posture by continuation (what a constant posture reference holds: `fixed_best`'s with its stored
posture), which leaves the speed alone to choose. Their ratio on the same grid is what any posture strategy could
buy under this model: `gain_pct`. Their absolute times are not bounds of the loop's: the grid's speed is piecewise
constant-acceleration between samples while the loop's is not (at 20 samples per segment the branch is slower than
the loop on the same posture), which is why a formulation's capture is measured against the same-grid ratio.

What the number is, and is not. A local optimum of a non-convex NLP (warm-started at the branch and its
time-optimal profile), with the posture free from the first sample on and the loop's limits imposed at the samples
only: `check_plan` re-evaluates the plan with Pinocchio and the NumPy pair law (`contact_pairs`) at the samples and
at the intervals' midpoints (θ linear, c² linear) and reports how far it is off. Near-parallel axes get a floored
closest-point denominator (`kernel._pair_law(parallel=…)`: the exact law's derivative is unbounded there). Not
modelled: torque limits and joint accelerations (the loop's QP has both) and tracking error. Pairs that never come
within `keep_ratio` of their limit on the warm start are left out of the NLP; every pair is re-checked after the
solve and a violated one is added and the NLP solved again (`max_rounds`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np
import pinocchio as pin

from mpc_mass.control import TaskAxes
from mpc_mass.model.symbolic import SymbolicRobot
from mpc_mass.safety import kernel
from mpc_mass.safety import layer as iso_safety

POSTURES = ("free", "branch")
_IPOPT_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
ALLOWED_CEILING_M_S = 100.0  # an immobile body's pairs allow inf: a finite row for IPOPT, never binding
MIN_SPEED_M_S = 1e-3  # c at an interior sample: keeps every interval's time finite (the plan cannot wait)


@dataclass(frozen=True)
class PathClairvoyantSettings:
    """The NLP's grid (samples per segment), posture (`POSTURES`), pair pruning and IPOPT's options."""

    samples: int = 20
    posture: Literal["free", "branch"] = "free"
    keep_ratio: float = 0.2  # a pair enters the NLP where its closing speed reaches this share of its limit
    max_rounds: int = 3
    hessian: Literal["exact", "limited-memory"] = "exact"
    mu_init: float = 1e-4  # IPOPT's first barrier: small, as the warm start is near the optimum's active set
    interior: float = 0.97  # the warm start's speeds scaled by this: strictly inside the safety rows
    max_iter: int = 300
    tol: float = 1e-6
    # the law's kinks (closest points, region switches, min) keep IPOPT's dual infeasibility near 1e-2 at the
    # optimum: it stops "acceptable" once the task time has not moved by 1e-7 relative for 5 iterations
    acceptable_tol: float = 0.1
    parallel: float = 1e-3  # the closest-point denominator's floor (module doc)
    person_dt_s: float = 0.01  # s: the person's B-spline knots

    def __post_init__(self) -> None:
        if self.posture not in POSTURES:
            raise ValueError(f"posture: {self.posture!r} is not one of {list(POSTURES)}")
        if self.samples < 2:
            raise ValueError(f"samples must be at least 2 per segment, got {self.samples}")


@dataclass(frozen=True, eq=False)
class PathGrid:
    """The samples of a whole path task: per sample its segment, placement and path step before it (m)."""

    segment: np.ndarray  # (S,) index of the segment a sample belongs to (a shared end: the later one)
    targets: tuple[pin.SE3, ...]
    ds: np.ndarray  # (S − 1,) m: the interval lengths
    tangents: np.ndarray  # (S − 1, 6): unit-speed twist of each interval's segment (world)
    rest: np.ndarray  # (S,) bool: a segment end (c = 0)
    midpoints: tuple[pin.SE3, ...]  # (S − 1) the placements halfway along each interval

    @classmethod
    def of(cls, task, samples: int) -> PathGrid:
        """Return the grid of `task` (a `PathTask`): its segments over all cycles, `samples` intervals each."""
        from mpc_mass.episode.path import segments_of

        segs = segments_of(task) * task.cycles
        targets, seg_of, ds, tangents, rest, mids = [], [], [], [], [], []
        for j, seg in enumerate(segs):
            for i in range(samples + (1 if j == len(segs) - 1 else 0)):
                targets.append(seg.placement(seg.length * i / samples))
                seg_of.append(j)
                rest.append(i == 0 or i == samples)
            ds += [seg.length / samples] * samples
            tangents += [seg.tangent] * samples
            mids += [seg.placement(seg.length * (i + 0.5) / samples) for i in range(samples)]
        return cls(np.array(seg_of), tuple(targets), np.array(ds), np.array(tangents), np.array(rest), tuple(mids))


@dataclass(frozen=True, eq=False)
class PathPlan:
    """A solved plan: per sample the time t (s), angles θ (S, nv) rad, path speed c (m/s); its task time (s)."""

    t: np.ndarray
    theta: np.ndarray
    c: np.ndarray
    task_time_s: float
    posture: str
    status: str
    iterations: int
    wall_s: float
    pairs_kept: int
    rounds: int

    @property
    def ok(self) -> bool:
        """Return whether IPOPT reported success."""
        return self.status in _IPOPT_OK


def interval_times(c: np.ndarray, ds: np.ndarray) -> np.ndarray:
    """Return per interval its time (s) at constant path acceleration between the samples' speeds c (m/s)."""
    return 2.0 * ds / np.maximum(c[:-1] + c[1:], 1e-300)


def topp_speeds(caps: np.ndarray, ds: np.ndarray, rest: np.ndarray, peak: float, accel: float) -> np.ndarray:
    """Return the largest speeds c (m/s) under per-sample caps, the peak speed, c = 0 at rest samples and
    |c_{i+1}² − c_i²| ≤ 2 accel Δs: the time-optimal profile of this grid (the forward and backward passes)."""
    c = np.where(rest, 0.0, np.minimum(caps, peak))
    for i in range(1, len(c)):
        c[i] = min(c[i], math.sqrt(c[i - 1] ** 2 + 2.0 * accel * ds[i - 1]))
    for i in range(len(c) - 2, -1, -1):
        c[i] = min(c[i], math.sqrt(c[i + 1] ** 2 + 2.0 * accel * ds[i]))
    return c


class PathClairvoyant:
    """One scenario's path-task NLP: the grid, the symbolic robot bodies, the person's table and the pair law."""

    def __init__(self, scenario, settings: PathClairvoyantSettings = PathClairvoyantSettings(),
                 dt: float = 1e-3, pair_law: str = "numpy") -> None:
        from mpc_mass.bounds.arm_bound import ArmContact
        from mpc_mass.human import HumanBody, make_motion

        self.scenario, self.settings = scenario, settings
        self.contact = ArmContact.of(scenario)
        law = self.contact.settings
        if math.isfinite(law.contact_range_m):
            raise ValueError(f"{scenario.name}: [safety] contact_range_m = {law.contact_range_m} is not supported by "
                             "the path clairvoyant bound (every pair is a candidate); valid: inf (the default)")
        if law.braking_fraction > 0.0:
            raise ValueError(f"{scenario.name}: [safety] braking_fraction = {law.braking_fraction}: the path "
                             "clairvoyant bound states power and force limiting alone; valid: 0")
        self.robot = self.contact.robot
        self.context = dataclasses.replace(self.contact.context, reaction_s=dt)
        self._law = kernel.pair_law(law, pair_law)  # `kernel.PAIR_LAWS`: the NumPy reference or the compiled kernel
        self.body = HumanBody.adult(height=scenario.human.height_m)
        self.motion = make_motion(scenario.human.motion, **scenario.human.params)
        self.grid = PathGrid.of(scenario.task, settings.samples)
        self.axes = TaskAxes(scenario.task.free_axes)
        self._sym = SymbolicRobot(self.robot)

    # ---------------------------------------------------------------- numeric (Pinocchio, the NumPy law)
    def human_at(self, t: float):
        """Return the true person's capsules (world, m) and their end velocities (K, 2, 3) at t (s)."""
        from mpc_mass.human.posing import body_and_velocities

        return body_and_velocities(self.body, self.motion, t)

    def bodies_at(self, q: np.ndarray, qdot: np.ndarray) -> tuple:
        """Return (the robot bodies at posture q moving at qdot (rad/s), chol(M), the pair context with the
        actuation known, as in the loop: with braking_fraction = 0 the law gives no stop credit)."""
        c = self.contact
        model = self.robot.model
        data = model.createData()
        pin.forwardKinematics(model, data, q, qdot, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        bodies = iso_safety.robot_bodies(model, data, qdot, self.robot.ee_frame_id, c.geometry.capsules(data),
                                         c.link_frames, c.settings.tool_radius_m)
        M = pin.crba(model, data, q)
        context = dataclasses.replace(self.context, actuation=iso_safety.Actuation(M, np.zeros(model.nv),
                                                                                   self.robot.tau_max))
        return bodies, np.linalg.cholesky(M), context

    def pairs_at(self, q: np.ndarray, qdot: np.ndarray, t: float) -> iso_safety.Pairs:
        """Return every pair at posture q moving at qdot (rad/s) against the true person at t (the law this
        instance was built with: NumPy by default, `pair_law = "compiled"` the loop's compiled kernel)."""
        bodies, chol, context = self.bodies_at(q, qdot)
        human, vel = self.human_at(t)
        return self._law(bodies, chol, qdot, human, vel, context)

    def branch(self, q_start: np.ndarray) -> np.ndarray:
        """Return the angles (S, nv) rad IK reaches at every sample by continuation from q_start (`branch_following`'s
        `ik_branch` over the grid's segments); ValueError when the path leaves reach or the joint limits."""
        from mpc_mass.episode.path import segments_of
        from mpc_mass.posture.branch_following import ik_branch

        task = self.scenario.task
        theta = ik_branch(self.robot, segments_of(task) * task.cycles, q_start, self.settings.samples).theta
        if np.any(theta < self.robot.q_min) or np.any(theta > self.robot.q_max):
            raise ValueError(f"{self.scenario.name}: the path leaves the joint limits from the start posture")
        return theta

    def ratios(self, theta: np.ndarray, c: np.ndarray, tau: np.ndarray | None = None) -> np.ndarray:
        """Return per interior sample and pair closing / ((1 − margin) allowed) at the plan (2 per sample: the
        intervals before and after), shape (S, 2, P); NaN at rest samples."""
        g, margin = self.grid, 1.0 - self.contact.settings.margin
        tau = interval_times(np.maximum(c, MIN_SPEED_M_S * ~g.rest), g.ds) if tau is None else tau
        t = np.concatenate([[0.0], np.cumsum(tau)])
        out = None
        for i in range(len(c)):
            if g.rest[i]:
                continue
            q = self.robot.q_from_angles(theta[i])
            for k, (a, b, ds) in enumerate(((i - 1, i, g.ds[i - 1]), (i, i + 1, g.ds[i]))):
                pairs = self.pairs_at(q, (theta[b] - theta[a]) / ds * c[i], t[i])
                if out is None:
                    out = np.full((len(c), 2, len(pairs.v_robot)), np.nan)
                out[i, k] = pairs.v_robot / np.maximum(margin * pairs.v_allowed, 1e-12)
        return out

    def caps(self, theta: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Return per sample the largest path speed (m/s) at which every pair and joint keeps its limit with the
        posture fixed to `theta` (S, nv), against the person at the samples' times t (s); inf at rest samples."""
        g = self.grid
        margin = 1.0 - self.contact.settings.margin
        out = np.full(len(theta), np.inf)
        for i in np.flatnonzero(~g.rest):
            q = self.robot.q_from_angles(theta[i])
            for a, b, ds in ((i - 1, i, g.ds[i - 1]), (i, i + 1, g.ds[i])):
                D = (theta[b] - theta[a]) / ds
                pairs = self.pairs_at(q, D, t[i])  # v_robot: per m/s of path
                closing = pairs.v_robot > 1e-12
                if np.any(closing):
                    out[i] = min(out[i], float(np.min(margin * pairs.v_allowed[closing] / pairs.v_robot[closing])))
                moving = np.abs(D) > 1e-12
                if np.any(moving):
                    out[i] = min(out[i], float(np.min(self.robot.v_max[moving] / np.abs(D[moving]))))
        return out

    def branch_profile(self, theta: np.ndarray, iterations: int = 20) -> np.ndarray:
        """Return the time-optimal speeds (m/s) on the fixed postures `theta`: the TOPP passes, the person's
        times updated from the profile until they settle (or `iterations` passes)."""
        g, task = self.grid, self.scenario.task
        t = np.zeros(len(theta))
        for _ in range(iterations):
            c = topp_speeds(self.caps(theta, t), g.ds, g.rest, task.peak_speed_m_s, task.accel_limit_m_s2)
            t_new = np.concatenate([[0.0], np.cumsum(interval_times(np.maximum(c, MIN_SPEED_M_S * ~g.rest), g.ds))])
            if np.max(np.abs(t_new - t)) < 1e-9:
                break
            t = t_new
        return c

    # ---------------------------------------------------------------- symbolic (the NLP)
    def _sample_function(self, pairs: np.ndarray) -> ca.Function:
        """Return (θ, D_before, D_after, c, human columns (22, K), forward) → (closing − (1 − margin) allowed for
        the `pairs` (indices of the body-major pairs) before and after the sample, m/s)."""
        sym, robot, c = self._sym, self.robot, self.contact
        model, nv = robot.model, robot.model.nv
        theta = ca.SX.sym("theta", nv)
        D0, D1 = ca.SX.sym("D0", nv), ca.SX.sym("D1", nv)
        speed = ca.SX.sym("c")
        k_caps = len(self.human_at(0.0)[0])
        human = ca.SX.sym("human", 12, k_caps)  # the time-varying rows: p0, p1, v0, v1
        const = self._human_constants()
        forward = ca.SX.sym("forward", 3)
        q = sym.q
        frames = (robot.ee_frame_id,) + tuple(c.link_frames)
        ends = [(robot.ee_frame_id, robot.ee_frame_id)] + [(s.start_frame, s.end_frame) for s in c.geometry.segments]
        radii = [c.settings.tool_radius_m] + [s.radius for s in c.geometry.segments]
        name = lambda f: model.frames[f].name  # noqa: E731
        columns = []
        for b, f in enumerate(frames):
            p0 = sym.frame_placement_expr(name(ends[b][0]))[1]
            p1 = sym.frame_placement_expr(name(ends[b][1]))[1]
            origin = sym.frame_placement_expr(name(f))[1]
            J = sym.frame_jacobian_expr(name(f))
            area = c.settings.tool_contact_area_cm2 * 1e-4 if b == 0 else math.inf
            columns.append(ca.vertcat(p0, p1, radii[b], origin, ca.vec(J[:3, :].T), ca.vec(J[3:, :].T),
                                      ca.SX.zeros(9), area))
        _, D = sym._ltdl
        G = ca.vertcat(*[sym._solve_Lt(ca.SX.eye(nv))[i, :] / ca.sqrt(D[i]) for i in range(nv)])  # GᵀG = M⁻¹
        st, ctx = c.settings, self.context
        iso = st.robot_mass == "iso_constant"
        # the loop's law with its actuation known and no stop credit (braking_fraction = 0): brake = 0
        scalars = [kernel._MODES[st.contact], ctx.iso_mass_kg if iso else 0.0, float(iso),
                   float(st.clamped_approach == "free_contact"), 1.0, 0.0, st.braking_fraction,
                   st.braking_decel_m_s2, 0.0, ctx.reaction_s, 0.0, st.human_speed_max_m_s,
                   st.human_accel_max_m_s2 if math.isfinite(st.human_accel_max_m_s2) else 0.0]
        surfaces = kernel._packed_surfaces(ctx.surfaces)
        glob = ca.vertcat(ca.SX.zeros(nv), ca.vec(G), ca.SX.zeros(4 * nv), forward, ca.DM(surfaces), ca.DM(scalars))
        law = kernel._pair_law(nv, len(surfaces) // 6, math.isfinite(st.human_accel_max_m_s2),
                               parallel=self.settings.parallel)
        w_row = 3 + 1 + 3 + 3 + 3  # W's rows follow u, d, robot point, human point, human velocity
        allowed_row = w_row + nv + kernel._OUT_TAIL.index("v_allowed")
        margin = 1.0 - st.margin
        out0, out1 = [], []
        for p in pairs:
            b, k = divmod(int(p), k_caps)
            h = human[:, k]
            col = law(columns[b], ca.vertcat(h[0:6], const[6, k], h[6:12], ca.DM(const[13:, k])), glob)
            W, allowed = col[w_row:w_row + nv], ca.fmin(col[allowed_row], ALLOWED_CEILING_M_S)
            out0.append(ca.dot(W, D0) * speed - margin * allowed)
            out1.append(ca.dot(W, D1) * speed - margin * allowed)
        expr = ca.vertcat(*out0, *out1)
        inner = ca.Function("pairs_q", [q, D0, D1, speed, human, forward], [expr])
        return ca.Function("sample", [theta, D0, D1, speed, human, forward],
                           [inner(sym.q_of_angles(theta), D0, D1, speed, human, forward)])

    def _pose_function(self) -> ca.Function:
        """Return (θ, p_T, R_T) → the task pose error (position m; the constrained rotation rows, rad)."""
        sym = self._sym
        theta = ca.SX.sym("theta", self.robot.model.nv)
        p_T, R_T = ca.SX.sym("p_T", 3), ca.SX.sym("R_T", 3, 3)
        R, p = sym.frame_placement_expr()
        E = R_T.T @ R
        rot = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
        rows = [0, 1] if "yaw" in self.axes.free_axes else [0, 1, 2]
        err = ca.Function("pose_q", [sym.q, p_T, R_T], [ca.vertcat(p - p_T, rot[rows])])
        return ca.Function("pose", [theta, p_T, R_T], [err(sym.q_of_angles(theta), p_T, R_T)])

    def _human_constants(self) -> np.ndarray:
        """Return the person's constant pair-law rows (22, K): radius and region parameters, zeros elsewhere."""
        caps = self.human_at(0.0)[0]
        const = np.zeros((kernel._HUMAN_ROWS, len(caps)))
        const[6] = caps.radius
        const[13:] = kernel._human_params(caps.regions, caps.back_regions).T
        return const

    def _human_rows(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the person's time-varying pair-law rows at `times` (s): (12 K, n) (p0, p1, v0, v1 per capsule,
        capsule-major) and `forward` (3, n)."""
        rows, forward = [], []
        for t in times:
            caps, vel = self.human_at(float(t))
            rows.append(np.concatenate([caps.p0, caps.p1, vel[:, 0], vel[:, 1]], axis=1).ravel())
            forward.append(caps.forward)
        return np.array(rows).T, np.array(forward).T

    def solve(self, q_start: np.ndarray | None = None) -> PathPlan:
        """Return the plan (module doc) from the branch of `q_start` (None: `fixed_best`'s stored posture, else the
        scenario's start); the pairs re-checked after each solve, violated ones added (`max_rounds`)."""
        st = self.settings
        if q_start is None:
            start = "fixed_best" if self.scenario.baselines.fixed_best_q_deg is not None else "scenario"
            q_start = self.scenario.task_and_start(self.robot, start=start)[1]
        tic = time.perf_counter()
        theta0 = self.branch(q_start)
        c0 = self.branch_profile(theta0)
        tau0 = interval_times(np.maximum(c0, MIN_SPEED_M_S * ~self.grid.rest), self.grid.ds)
        person = self._person_spline(2.0 * float(np.sum(tau0)) + 5.0)
        ratios = self.ratios(theta0, c0)
        keep = set(np.flatnonzero(np.nanmax(ratios, axis=(0, 1)) >= st.keep_ratio).tolist())
        theta, c, tau, iters, rounds, status = theta0, c0, tau0, 0, 0, ""
        while rounds < st.max_rounds:
            rounds += 1
            solver = self._nlp(np.array(sorted(keep)), person)
            theta, c, tau, status, n = self._solve_nlp(solver, theta, c, tau)
            iters += n
            worst = np.nanmax(self.ratios(theta, c, tau), axis=(0, 1))
            missing = set(np.flatnonzero(worst > 1.0 + 1e-6).tolist()) - keep
            if not missing or status not in _IPOPT_OK:
                break
            keep |= missing
        t = np.concatenate([[0.0], np.cumsum(tau)])
        return PathPlan(t, theta, c, float(t[-1]), st.posture, status, iters, time.perf_counter() - tic, len(keep),
                        rounds)

    def _person_spline(self, horizon_s: float) -> ca.Function:
        """Return the person's pair-law rows (12 K + 3: `_human_rows`) as a B-spline of time (s) over [0, horizon_s]."""
        dt = self.settings.person_dt_s
        times = np.arange(0.0, horizon_s + dt, dt)
        rows, forward = self._human_rows(times)
        return ca.interpolant("person", "bspline", [times], np.vstack([rows, forward]).ravel(order="F"))

    def _nlp(self, pairs: np.ndarray, person_of_t: ca.Function) -> tuple[ca.Function, int, int]:
        """Return IPOPT on the NLP of the kept `pairs` (module doc) and its numbers of pose and safety rows; with the
        posture fixed (`branch`) θ is the NLP's parameter and the pose rows are left out (IK holds them)."""
        g, robot = self.grid, self.robot
        S, nv = len(g.targets), robot.model.nv
        inner = np.flatnonzero(~g.rest)
        n, K = len(inner), self._human_constants().shape[1]
        X = ca.MX.sym("theta", nv, S)
        C = ca.MX.sym("c", S)
        t = ca.MX.sym("t", S)  # s: the samples' times (t_0 = 0 by its bounds); sparse, unlike a sum of intervals
        person = person_of_t.map(n)(t[inner].T)  # (12 K + 3, n)
        Dm = (X[:, 1:] - X[:, :-1]) / ca.repmat(ca.DM(g.ds).T, nv, 1)  # (nv, S − 1), rad per m
        human = ca.horzcat(*[ca.reshape(person[:12 * K, j], 12, K) for j in range(n)])
        sample = self._sample_function(pairs).map(n)
        safety = sample(X[:, inner], Dm[:, inner - 1], Dm[:, inner], C[inner].T, human, person[12 * K:, :])
        fixed = self.settings.posture == "branch"
        pose_err = ca.MX(0, 1)
        if not fixed:
            p_T = ca.DM(np.array([x.translation for x in g.targets]).T)
            R_T = ca.DM(np.hstack([x.rotation for x in g.targets]))
            pose_err = ca.vec(self._pose_function().map(S)(X, p_T, R_T))
        vmax = ca.DM(robot.v_max)
        speed = [sign * ca.vec(Dm * ca.repmat(ends.T, nv, 1)) - ca.repmat(vmax, S - 1, 1)
                 for ends in (C[:-1], C[1:]) for sign in (1.0, -1.0)]  # |D| c <= v_max as two smooth rows
        accel = (C[1:] ** 2 - C[:-1] ** 2) / (2.0 * ca.DM(g.ds))
        timing = (t[1:] - t[:-1]) * (C[:-1] + C[1:]) - 2.0 * ca.DM(g.ds)  # >= 0: no faster than constant accel
        st = self.settings
        opts = {"ipopt.print_level": int(os.environ.get("MPC_MASS_IPOPT_PRINT", "0")), "print_time": False,
                "ipopt.max_iter": st.max_iter, "ipopt.tol": st.tol, "ipopt.sb": "yes", "ipopt.mu_init": st.mu_init,
                "ipopt.warm_start_init_point": "yes", "ipopt.hessian_approximation": st.hessian,
                "ipopt.acceptable_tol": st.acceptable_tol, "ipopt.acceptable_iter": 5,
                "ipopt.acceptable_obj_change_tol": 1e-7, "ipopt.acceptable_compl_inf_tol": 1e-6}
        x = ca.vertcat(C, t) if fixed else ca.vertcat(ca.vec(X), C, t)
        nlp = {"x": x, "p": ca.vec(X) if fixed else ca.MX(0, 1), "f": t[-1],
               "g": ca.vertcat(pose_err, ca.vec(safety), *speed, accel, timing)}
        return ca.nlpsol("path_clairvoyant", "ipopt", nlp, opts), pose_err.numel(), safety.numel()

    def _solve_nlp(self, nlp: tuple[ca.Function, int, int], theta0: np.ndarray, c0: np.ndarray, tau0: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, int]:
        """Return (θ (S, nv) rad, c (S,) m/s, τ (S − 1,) s, IPOPT's status, iterations) from the warm start (with
        the posture fixed, θ = theta0)."""
        solver, n_pose, n_safe = nlp
        g, task, robot = self.grid, self.scenario.task, self.robot
        S, nv = len(g.targets), robot.model.nv
        a = task.accel_limit_m_s2
        lbg = np.r_[np.zeros(n_pose), np.full(n_safe + 4 * nv * (S - 1), -np.inf), np.full(S - 1, -a),
                    np.zeros(S - 1)]
        ubg = np.r_[np.zeros(n_pose), np.zeros(n_safe + 4 * nv * (S - 1)), np.full(S - 1, a), np.full(S - 1, np.inf)]
        lbx = np.r_[np.zeros(S), 0.0, np.zeros(S - 1)]
        ubx = np.r_[np.where(g.rest, 0.0, task.peak_speed_m_s), 0.0, np.full(S - 1, np.inf)]
        x0 = np.r_[np.where(g.rest, 0.0, self.settings.interior * c0),
                   np.concatenate([[0.0], np.cumsum(tau0 / self.settings.interior)])]
        fixed = self.settings.posture == "branch"
        if fixed:
            sol = solver(x0=x0, p=theta0.ravel(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        else:
            lo_q = np.where(np.isfinite(robot.q_min), robot.q_min, -1e3)
            hi_q = np.where(np.isfinite(robot.q_max), robot.q_max, 1e3)
            sol = solver(x0=np.r_[theta0.ravel(), x0], lbx=np.r_[np.tile(lo_q, S), lbx],
                         ubx=np.r_[np.tile(hi_q, S), ubx], lbg=lbg, ubg=ubg)
        stats = solver.stats()
        xs = np.asarray(sol["x"]).ravel()
        theta, xs = (theta0, xs) if fixed else (xs[:nv * S].reshape(S, nv), xs[nv * S:])
        return theta, xs[:S], np.diff(xs[S:]), stats["return_status"], int(stats["iter_count"])


__all__ = ["POSTURES", "PathClairvoyant", "PathClairvoyantSettings", "PathGrid", "PathPlan", "interval_times",
           "topp_speeds"]
