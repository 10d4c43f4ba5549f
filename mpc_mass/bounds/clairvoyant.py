"""The clairvoyant bound: one offline OCP over the whole episode, knowing the true human motion in advance.

The MPC's problem (`mpc_mass.ocp` blocks) stated once over the full episode on a coarse grid of N knots
t_k = k·dt (k = 0…N, dt = `knot_dt`), solved once by IPOPT with the exact Hessian (the knot function in
the CasADi VM, not expanded: its derivatives are built once and mapped over the knots; IPOPT's L-BFGS on
the compiled first-order knot ended in restoration failures):

* variables: per knot θ_k (rad), v_k (rad/s), and a_k (rad/s², k < N), the exact double integrator
  between knots (piecewise-constant joint acceleration); x₀ = (θ₀, 0) the episode's starting state at rest;
* the true human direction u_k at every knot, known in advance: the unit vector from the held EE position to
  the closest point of the true human body (`Sensor(motion, body)` without latency, noise or dropouts, which
  is what the closed loop logs as `u_true` while it holds the pose);
* cost `mean`: (1/N) Σ_{k=1..N} m_u(θ_k, u_k); or `max`: an epigraph variable s, min s with m_u(θ_k, u_k) ≤ s;
* constraints: the task pose held exactly at every knot k ≥ 1 (equality), θ within the joint limits (no margin),
  |v_k| ≤ v_max, |a_k| ≤ a_max, |τ_k| ≤ τ_max with τ_k = RNEA(θ_k, v_k, a_k) at k < N. No ISO energy rows.

What the number is: the lowest mean (or max) m_u at the knots over trajectories of piecewise-constant joint
acceleration on the knot grid that meet these constraints at the knots, as found by IPOPT. It is not a
strict lower bound on every controller, for three reasons that pull both ways: (1) restricting trajectories
to the knot class can only raise the optimum (a continuous-time trajectory's knot states need not be joined
by one constant acceleration); (2) imposing the pose, the limits and the torques at the knots only, and
dropping the energy rows and the MPC's joint margin, can only lower it (`check_plan` re-checks the plan with
Pinocchio on a finer grid and reports how far it is off between knots); (3) it is a local optimum of a
non-convex NLP (from the held starting posture, or from the oracle's postures): a better one would lower it.
The closed loop is scored against it on the same knots (`m_u_true` there).

Unlike the instantaneous oracle, the plan moves continuously while holding the pose, so it stays on the
branch of the self-motion manifold through the start: with the human standing still it settles at the
lowest m_u of that branch, and the oracle's minimum may lie lower, on a branch no motion holding the pose
reaches (on paper-circle's pose and the human at +y: 2.2228 kg against the oracle's 2.2195 kg).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar, Literal

import casadi as ca
import numpy as np
import pinocchio as pin

from mpc_mass.episode.scenarios import Scenario
from mpc_mass.human import HumanBody, Sensor, make_motion
from mpc_mass.model.kinematics import frame_pose, pose_error
from mpc_mass.model.oracle import Oracle
from mpc_mass.model.reflected_mass import check_definition, reflected_mass
from mpc_mass.model.robots import Robot
from mpc_mass.ocp import (
    ConstraintBlock,
    ContinuityBlock,
    JointBounds,
    KnotSymbols,
    MultipleShooting,
    OCPProblem,
    PoseBlock,
    ReflectedMassCost,
    TorqueBlock,
    knots_of,
)

CSV_NAME = "clairvoyant.csv"  # the plan of the mean objective in a compare run folder
CSV_COLUMNS = ("t", "m_u", "u_x", "u_y", "u_z")  # then q_i (rad, per-DoF angles)
_IPOPT_OK = {"Solve_Succeeded", "Solved_To_Acceptable_Level"}
MU_INIT_ATTEMPTS = (0.1, 1e-4)  # IPOPT's initial barrier, in the order tried (see `ClairvoyantProblem.solve`)


@dataclass(frozen=True)
class ClairvoyantSettings:
    """The offline problem's grid (s), objective, definition, acceleration bound (rad/s²), start and IPOPT options."""

    knot_dt: float = 0.1
    objective: Literal["mean", "max"] = "mean"
    definition: Literal["khatib", "projected"] = "khatib"
    a_max: float = 200.0  # rad/s²: a box that keeps IPOPT's steps sane; the torque limits are the physical bound
    warm_start: Literal["hold", "oracle"] = "hold"  # "hold": every knot at the starting posture (the `fixed` run)
    max_iter: int = 3000
    tol: float = 1e-8
    oracle_starts: int = 4  # random manifold starts per knot for the oracle warm start

    def __post_init__(self):
        if not self.knot_dt > 0 or not self.a_max > 0:
            raise ValueError(f"knot_dt and a_max must be positive, got {self.knot_dt}, {self.a_max}")
        if self.objective not in ("mean", "max"):
            raise ValueError(f"objective must be 'mean' or 'max', got {self.objective!r}")
        if self.warm_start not in ("hold", "oracle"):
            raise ValueError(f"warm_start must be 'hold' or 'oracle', got {self.warm_start!r}")
        check_definition(self.definition)


@dataclass(frozen=True)
class ClairvoyantResult:
    """The plan at the knots: t (s, N+1), θ (rad, (N+1)×nv), v (rad/s), a (rad/s², N×nv), u (true directions),
    m_u (kg, Pinocchio, at θ_k along u_k), its mean and max over k = 1…N, solver status, iterations, wall time (s)."""

    t: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    m_u: np.ndarray
    mean: float
    max: float
    objective: str
    definition: str
    success: bool
    status: str
    iterations: int
    wall_time_s: float

    @property
    def knot_dt(self) -> float:
        """Return the knot spacing (s)."""
        return float(self.t[1] - self.t[0])


@dataclass(frozen=True)
class MassCeiling(ConstraintBlock):
    """m_u(θ_k, u_k) − s ≤ 0 at k ≥ 1 (kg), s the epigraph variable added by `ClairvoyantProblem` (max objective)."""

    output: ClassVar[str] = "m_u"

    def knot_expr(self, ks: KnotSymbols) -> ca.SX:
        return ReflectedMassCost().knot_expr(ks)


def true_directions(scenario: Scenario, target: pin.SE3, times: np.ndarray) -> np.ndarray:
    """Return the unit directions (k×3, world) from the held EE position to the closest point of the true human."""
    if scenario.perception != "ee":
        raise ValueError(f"scenario {scenario.name!r}: the clairvoyant bound needs perception = 'ee' (the direction"
                         f" from the held end-effector), got {scenario.perception!r}")
    spec = scenario.human
    truth = Sensor(make_motion(spec.motion, **spec.params), HumanBody.adult(height=spec.height_m))
    p = target.translation.copy()
    return np.array([truth.perceived(float(t)).closest_to(p).u for t in times])


def clairvoyant_problem(robot: Robot, N: int, settings: ClairvoyantSettings) -> OCPProblem:
    """Return the OCP of the module docstring over N intervals of knot_dt (s), from the existing ocp blocks."""
    st = settings
    problem = OCPProblem(robot, N, st.knot_dt, (), st.definition)
    if st.objective == "mean":
        problem.add_cost("mass", ReflectedMassCost(), weight=1.0 / N)
    problem.add_constraint("continuity", ContinuityBlock.of(robot.nv, st.knot_dt))
    problem.add_constraint("pose", PoseBlock.of("equality", 0.0, 0.0))
    problem.add_constraint("torque", TorqueBlock.of(robot.tau_max))
    if st.objective == "max":
        problem.add_constraint("mass_ceiling", MassCeiling("states", (-np.inf,), (0.0,)))
    problem.add_constraint("joints", JointBounds(tuple(robot.q_min), tuple(robot.q_max), tuple(robot.v_max),
                                                 st.a_max, margin_deg=0.0, hair_deg=0.0))
    return problem


class ClairvoyantProblem:
    """The transcribed offline problem and its IPOPT solver (built once for one robot, N and settings)."""

    def __init__(self, robot: Robot, N: int, settings: ClairvoyantSettings = ClairvoyantSettings()):
        self.robot, self.N, self.settings = robot, N, settings
        self.ocp = MultipleShooting(clairvoyant_problem(robot, N, settings))
        # exact Hessian: the knot function in the CasADi VM, not expanded (its derivatives built once, mapped);
        # IPOPT's L-BFGS on the compiled first-order knot ended in restoration failures after thousands of iterations
        nlp = self.ocp.build_nlp(compiled=False)
        x, f, g = nlp["x"], nlp["f"], nlp["g"]
        self.lbg, self.ubg = nlp["lbg"], nlp["ubg"]
        if settings.objective == "max":
            s = ca.MX.sym("s")
            rows = self._ceiling_rows()
            g = g - ca.DM(rows.astype(float)) * s
            x, f = ca.vertcat(x, s), s
        self._nlp = {"x": x, "p": nlp["p"], "f": f, "g": g}
        self._solvers: dict[float, ca.Function] = {}

    def solver(self, mu_init: float) -> ca.Function:
        """Return the IPOPT solver with initial barrier mu_init (built on first use)."""
        if mu_init not in self._solvers:
            st = self.settings
            opts = {"print_time": False, "error_on_fail": False, "expand": False,
                    "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": st.max_iter,
                    "ipopt.tol": st.tol, "ipopt.constr_viol_tol": 1e-9, "ipopt.acceptable_tol": 1e-6,
                    "ipopt.acceptable_constr_viol_tol": 1e-8, "ipopt.acceptable_iter": 15, "ipopt.mu_init": mu_init}
            if mu_init < 0.1:  # near the feasible start: keep the first iterates close to it
                opts.update({"ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6})
            self._solvers[mu_init] = ca.nlpsol(f"{self.robot.name}_clairvoyant_{st.objective}", "ipopt", self._nlp,
                                               opts)
        return self._solvers[mu_init]

    def _ceiling_rows(self) -> np.ndarray:
        """Return the mask of g's rows that belong to the mass ceiling (stage-wise block order of `build_nlp`)."""
        rows = []
        for k in range(self.N + 1):
            for name, block in self.ocp.problem.constraints.items():
                if k in knots_of(block.span, self.N):
                    rows += [name == "mass_ceiling"] * block.size
        return np.array(rows)

    def solve(self, q0: np.ndarray, target: pin.SE3, directions: np.ndarray, w0: np.ndarray) -> tuple[dict, dict]:
        """Return IPOPT's solution (w, and s for the max objective) and its stats, from guess w0 (never raises)."""
        params = self.ocp.pack_params(q0, np.zeros(self.robot.nv), target, directions, np.zeros((0, self.N + 1, 3)),
                                      np.zeros(0))
        lbw, ubw = self.ocp.bounds(q0, np.zeros(self.robot.nv))
        if self.settings.objective == "max":
            theta, _, _ = self.ocp.trajectory(w0)
            m0 = max(reflected_mass(self.robot, self.robot.q_from_angles(th), u, definition=self.settings.definition)
                     for th, u in zip(theta[1:], directions[1:]))
            w0, lbw, ubw = np.r_[w0, m0], np.r_[lbw, 0.0], np.r_[ubw, np.inf]
        # IPOPT's default barrier (0.1) solved the 20 s / 0.1 s problem in 37 iterations but ended "locally
        # infeasible" on 0.2 s knots after 1e3-rad steps; a small one (1e-4) solved those and failed on 10 s:
        # the second is tried when the first fails, both attempts reported
        tried, iterations = [], 0
        for mu_init in MU_INIT_ATTEMPTS:
            solver = self.solver(mu_init)
            try:
                sol = solver(x0=w0, p=params, lbx=lbw, ubx=ubw, lbg=self.lbg, ubg=self.ubg)
                stats, x = dict(solver.stats()), np.array(sol["x"]).ravel()
            except RuntimeError as exc:  # an evaluation error: a failed attempt, reported
                stats, x = {"return_status": f"exception: {exc}"[:200], "iter_count": 0}, np.asarray(w0)
            iterations += int(stats.get("iter_count", 0))
            tried.append(f"{stats.get('return_status', '')} (mu_init {mu_init:g})")
            ok = stats.get("success", False) or stats.get("return_status") in _IPOPT_OK
            if ok and np.all(np.isfinite(x)):
                break
        stats.update(return_status=stats.get("return_status", ""), attempts="; ".join(tried), iter_count=iterations)
        return {"x": x}, stats


def oracle_guess(robot: Robot, target: pin.SE3, q0: np.ndarray, directions: np.ndarray, dt: float,
                 settings: ClairvoyantSettings, oracle: Oracle | None = None) -> np.ndarray:
    """Return knot angles (rad, (N+1)×nv): θ₀ = q0's, then the oracle's lowest-m_u posture at every knot's u."""
    oracle = oracle or Oracle(robot, definition=settings.definition, n_starts=settings.oracle_starts)
    theta, hints = [robot.angles(q0)], [q0]
    for u in directions[1:]:
        res = oracle.minimize(target, u, hints)
        q = res.q if res.success else hints[0]
        theta.append(robot.angles(q))
        hints = [q]
    return np.array(theta)


def guess_from_angles(ocp: MultipleShooting, theta: np.ndarray, dt: float) -> np.ndarray:
    """Return a solution vector through the knot angles θ (rad): v by differences, a by differences of v."""
    v = np.vstack([np.zeros(theta.shape[1]), np.diff(theta, axis=0) / dt])
    v[1:] = 0.5 * (v[1:] + np.vstack([v[2:], np.zeros(theta.shape[1])]))
    a = np.diff(v, axis=0) / dt
    return ocp.pack_trajectory(theta, v, a)


def clairvoyant_bound(scenario: Scenario, robot: Robot | None = None,
                      settings: ClairvoyantSettings = ClairvoyantSettings(),
                      problem: ClairvoyantProblem | None = None) -> ClairvoyantResult:
    """Return the clairvoyant plan of a hold-task scenario over its whole duration (m_u in kg, angles in rad)."""
    robot = robot or scenario.load_robot()
    N = int(round(scenario.duration_s / settings.knot_dt))
    if N < 1 or abs(N * settings.knot_dt - scenario.duration_s) > 1e-9:
        raise ValueError(f"scenario {scenario.name!r}: duration_s = {scenario.duration_s} s is not a whole number "
                         f"of knot_dt = {settings.knot_dt} s intervals")
    target, q0 = scenario.task_and_start(robot)
    times = settings.knot_dt * np.arange(N + 1)
    directions = true_directions(scenario, target, times)
    t0 = time.perf_counter()
    problem = problem or ClairvoyantProblem(robot, N, settings)
    if problem.N != N or problem.settings != settings:
        raise ValueError(f"the given problem has N = {problem.N} and {problem.settings}; asked N = {N}, {settings}")
    ocp = problem.ocp
    if settings.warm_start == "oracle":
        w0 = guess_from_angles(ocp, oracle_guess(robot, target, q0, directions, settings.knot_dt, settings),
                               settings.knot_dt)
    else:
        w0 = ocp.initial_guess(q0, np.zeros(robot.nv))
    sol, stats = problem.solve(q0, target, directions, w0)
    wall = time.perf_counter() - t0
    theta, v, a = ocp.trajectory(sol["x"][: ocp.layout.n_w])
    m_u = np.array([reflected_mass(robot, robot.q_from_angles(th), u, definition=settings.definition)
                    for th, u in zip(theta, directions)])
    status = str(stats.get("attempts", stats.get("return_status", "")))
    success = bool((stats.get("success", False) or stats.get("return_status") in _IPOPT_OK)
                   and np.all(np.isfinite(sol["x"])))
    return ClairvoyantResult(times, theta, v, a, directions, m_u, float(np.mean(m_u[1:])), float(np.max(m_u[1:])),
                             settings.objective, settings.definition, success, status,
                             int(stats.get("iter_count", 0)), wall)


# ------------------------------------------------------------------------------------------------ re-check
@dataclass(frozen=True)
class PlanCheck:
    """The plan re-checked with Pinocchio, at the knots and on a finer grid between them (step_s apart).

    pose: largest position (m) and orientation (rad) error from the task pose; joints: largest excursion beyond
    [q_min, q_max] (rad, 0 inside); velocity, torque: largest |v|/v_max and |τ|/τ_max with τ = `pin.rnea`
    (θ, v, a) (≤ 1 is within the limits); at the knots τ at k < N (the knots the torque rows constrain).
    m_u_fine_mean: mean m_u (kg) on the fine grid along the true direction there (None without a scenario).
    """

    step_s: float
    knot_pose_m: float
    knot_pose_rad: float
    knot_joint_excess_rad: float
    knot_velocity_ratio: float
    knot_torque_ratio: float
    fine_pose_m: float
    fine_pose_rad: float
    fine_joint_excess_rad: float
    fine_velocity_ratio: float
    fine_torque_ratio: float
    m_u_fine_mean: float | None = None


def plan_states(result: ClairvoyantResult, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return θ (rad), v (rad/s), a (rad/s²) of the plan at `times` (s): θ_k + v_k τ + ½ a_k τ² on interval k."""
    dt, N = result.knot_dt, len(result.t) - 1
    k = np.clip(np.floor(np.asarray(times) / dt + 1e-9).astype(int), 0, N - 1)
    tau = (np.asarray(times) - result.t[k])[:, None]
    a = result.a[k]
    return result.theta[k] + result.v[k] * tau + 0.5 * a * tau**2, result.v[k] + a * tau, a


def _limits(robot: Robot, target: pin.SE3, theta: np.ndarray, v: np.ndarray, a: np.ndarray | None) -> list[float]:
    """Return [max pose error m, rad, joint excess rad, |v|/v_max, |τ|/τ_max (0 without a)] over the rows."""
    model, data = robot.model, robot.model.createData()
    pose = np.array([pose_error(frame_pose(robot, robot.q_from_angles(th)), target) for th in theta])
    excess = np.maximum(np.maximum(robot.q_min - theta, theta - robot.q_max), 0.0)
    tau = 0.0 if a is None else max(
        float(np.max(np.abs(pin.rnea(model, data, robot.q_from_angles(th), vk, ak)) / robot.tau_max))
        for th, vk, ak in zip(theta, v, a))
    return [float(pose[:, 0].max()), float(pose[:, 1].max()), float(excess.max()),
            float(np.max(np.abs(v) / robot.v_max)), tau]


def check_plan(result: ClairvoyantResult, robot: Robot, target: pin.SE3, step_s: float = 0.01,
               scenario: Scenario | None = None) -> PlanCheck:
    """Return the plan's pose, joint, velocity and torque margins re-checked with Pinocchio (see `PlanCheck`)."""
    fine = np.arange(0.0, result.t[-1] + 1e-12, step_s)
    theta, v, a = plan_states(result, fine)
    knots = _limits(robot, target, result.theta[1:], result.v[1:], None)
    knots[4] = _limits(robot, target, result.theta[:-1], result.v[:-1], result.a)[4]
    m_fine = None
    if scenario is not None:
        U = true_directions(scenario, target, fine)
        m_fine = float(np.mean([reflected_mass(robot, robot.q_from_angles(th), u, definition=result.definition)
                                for th, u in zip(theta, U)]))
    return PlanCheck(step_s, *knots, *_limits(robot, target, theta, v, a), m_u_fine_mean=m_fine)
