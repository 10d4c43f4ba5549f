"""`mpc`: receding-horizon minimisation of the human-facing reflected mass (`mpc_mass.ocp`).

Every call: predict the human's closest point over the horizon (constant
velocity by default; `perfect` reads the scenario's true future; `static`
holds it), turn it into the direction u_k of the human from the end-effector
(the mass point) and from every energy point (EE, elbow) with that point's
ISO/TS 15066 limit, solve the OCP warm-started from the previous solution
moved one generator period ahead along its own plan (any period, not only
whole intervals; `warm_start = "cold"`: every knot at the measured state,
zero accelerations; `warm_start_gap`: a cold start whenever the shifted plan's first knot is farther than that from
the measured state, counted `mpc_cold_starts`), and hand its plan to the QP: the posture reference at
time t is the plan's state at t (exact for the double integrator), so between
calls the QP follows the plan.

On a path task (`Context.path`) the task pose of every knot is the target the path's own speed profile predicts
for that knot (`PathProgress.preview` from the observed `PathState`: no safety cap, so a prediction the
replanning corrects), the human is seen from each knot's target, and with `direction = "motion"` m_u is taken
along each knot's direction of motion. The path speed itself is not planned: it stays the safety layer's
(`mpc_progress` plans the knots' progress under the predicted cap).

Failure is never fatal: on a failed solve the previous plan keeps being
followed (it is already shifted, being a function of time) and the event is
counted (`mpc_failures`). How long a solve takes does not change what is
applied: the simulator applies each plan after the formulation's declared
`latency_s` of simulated time, and reports the solves slower than that
(`budget_misses`) beside the results.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from mpc_mass.human import body_at, perceive
from mpc_mass.model.reflected_mass import reflected_mass
from mpc_mass.model.robots import Robot
from mpc_mass.ocp import OCPSettings, OCPSolver, ReflectedMassOCP, SolverSettings
from mpc_mass.posture import ID_NEUTRAL_DEFAULT, Context, Observation, Plan, PostureGenerator, PostureReference
from mpc_mass.posture.built import built_once
from mpc_mass.safety.contact import clamping, pair_limits
from mpc_mass.safety.layer import CLOUD_THICKNESS_M


@dataclass(frozen=True)
class Settings:
    """The OCP (`[settings.ocp]`), its solver (`[settings.solver]`), the human prediction and the m_u definition."""

    ocp: OCPSettings = field(default_factory=OCPSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    prediction: Literal["constant_velocity", "perfect", "static"] = "constant_velocity"
    definition: Literal["context", "khatib", "projected"] = "context"  # the OCP's, "context": the episode's
    # "shift": start each solve from the previous solution moved one period ahead (and its multipliers);
    # "cold": every solve from every knot at the measured state with zero accelerations
    warm_start: Literal["shift", "cold"] = "shift"
    # rad and rad/s (largest |θ|, |v| difference): a shifted start this far from the measured state is replaced by a
    # cold one. With a latency longer than the period the previous plan may not have taken effect when the next
    # observation is taken (the robot still holds its start posture at the second solve), and an interior point
    # started that far off the continuity rows with a small barrier can stall at its cap
    warm_start_gap: float = field(default=float("inf"), metadata={ID_NEUTRAL_DEFAULT: True})
    # m_u along u toward the predicted human, or (path tasks) along each knot's predicted direction of motion
    direction: Literal["human", "motion"] = field(default="human", metadata={ID_NEUTRAL_DEFAULT: True})

    def __post_init__(self):
        if self.ocp.definition != OCPSettings.definition:
            raise ValueError("set the reflected-mass definition as [settings] definition, not in [settings.ocp]")
        if not self.warm_start_gap > 0:
            raise ValueError(f"warm_start_gap must be > 0 (rad, rad/s), got {self.warm_start_gap!r}")
        if self.direction not in ("human", "motion"):
            raise ValueError(f"direction must be 'human' or 'motion', got {self.direction!r}")

    def ocp_settings(self, definition: str) -> OCPSettings:
        """Return the OCP's settings with the definition resolved against the episode's (`definition`)."""
        return dataclasses.replace(self.ocp, definition=definition if self.definition == "context" else self.definition)


def _unit(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else fallback


def free_axes_refusal(settings: Settings) -> str | None:
    """Return why a formulation of this generator refuses a task that frees a tool axis (`Context.reject_free_axes`;
    `mpc-mass compare` skips it on such a scenario): its OCP holds the full 6-D tool pose."""
    return "its OCP holds the full 6-D tool pose"


class MPC(PostureGenerator):
    """Receding-horizon posture planner; `make_step` solves once and returns the plan as the reference."""

    # what `_transcribe` builds: the OCP from (robot, OCP settings), its solver from (OCP, solver settings, q_start)
    ocp_class: type = ReflectedMassOCP
    solver_class: type = OCPSolver

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        context.reject_free_axes(type(self).__module__.rsplit(".", 1)[-1])  # its OCP holds the full 6-D pose
        self.robot, self.settings, self.context = robot, settings, context
        self.ocp, self.solver = self._transcribe()
        self.period_s = context.period_s
        self._data = robot.model.createData()
        self._point_ids = [robot.model.getFrameId(p) for p in self.ocp.points]
        self._w: np.ndarray | None = None
        self._lam: tuple[np.ndarray, np.ndarray] | None = None
        self._reference = PostureReference(np.asarray(context.q0, dtype=float).copy(), np.zeros(robot.nv))
        self.failures = self.solves = self.cold_starts = 0

    def _transcribe(self):
        """Return the `ocp_class` OCP and its `solver_class` solver (built once per process and settings,
        `built_once`)."""
        ocp_settings, q0 = self.settings.ocp_settings(self.context.definition), np.asarray(self.context.q0, float)

        def build():
            ocp = self.ocp_class(self.robot, ocp_settings)
            return ocp, self.solver_class(ocp, self.settings.solver, q_start=q0)

        kind = f"{self.ocp_class.__qualname__}/{self.solver_class.__qualname__}"
        return built_once(kind, self.robot, (ocp_settings, self.settings.solver, q0), build)

    def _human_points(self, obs: Observation, point: np.ndarray) -> tuple[np.ndarray, str]:
        """Predicted closest human point to `point` at every knot ((N+1)×3, m) and the body region facing it."""
        N, dt = self.settings.ocp.horizon, self.settings.ocp.dt
        steps = np.arange(N + 1)[:, None] * dt
        perfect = self.context.human_motion is not None and self.context.human_body is not None
        if self.settings.prediction == "perfect" and perfect:
            body, motion = self.context.human_body, self.context.human_motion
            # the true future body, limbs included (a recording or an articulated motion moves them)
            found = [perceive(body_at(body, motion, obs.t + s), point) for s in steps.ravel()]
            return np.array([p.human_point for p in found]), found[0].region
        if obs.human is None:
            closest, region = obs.human_point, obs.region
        else:
            found = obs.human.closest_to(point)
            closest, region = found.human_point, found.region
        velocity = obs.human_velocity if self.settings.prediction == "constant_velocity" else np.zeros(3)
        return closest + steps * velocity, region

    def knot_targets(self, obs: Observation) -> list[tuple[pin.SE3, np.ndarray | None]]:
        """Return per knot (N+1) the task pose (world) and the path tangent ξ (6,; None on a hold task): the
        context's target, or on a path the target `PathProgress.preview` predicts knot by knot."""
        if self.context.path is None or obs.path_state is None:
            return [(self.context.target, None)] * (self.settings.ocp.horizon + 1)
        return self.context.path.preview(obs.path_state, self.settings.ocp.dt, self.settings.ocp.horizon)

    def parameters(self, obs: Observation) -> np.ndarray:
        """Return the OCP's parameter vector for this observation (directions, limits, task pose per knot)."""
        model, data = self.robot.model, self._data
        pin.framesForwardKinematics(model, data, obs.q)
        knots = self.knot_targets(obs)
        if knots[0][1] is None:  # a hold task: the human seen from the one target
            ee = self.context.target.translation
            human_ee, _ = self._human_points(obs, ee)
            directions = np.array([_unit(h - ee, obs.u) for h in human_ee])
        else:
            human_ee, _ = self._human_points(obs, knots[0][0].translation)
            directions = np.array([_unit(h - T.translation, obs.u) for h, (T, _) in zip(human_ee, knots)])
            if self.settings.direction == "motion":
                directions = np.array([_unit(xi[:3], d) for d, (_, xi) in zip(directions, knots)])
        U_pts, E, m_h, closing = [], [], [], []
        for fid in self._point_ids:
            p = data.oMf[fid].translation.copy()
            human, region = self._human_points(obs, p)
            U_pts.append([_unit(h - p, obs.u) for h in human])
            e_max, m_human = self._point_limit(obs.q, fid, human[0], U_pts[-1][0], region)
            E.append(e_max)
            m_h.append(m_human)
            closing.append(max(-float(np.dot(U_pts[-1][0], obs.human_velocity)), 0.0))
        targets = self.context.target if knots[0][1] is None else self.pose_slots([T for T, _ in knots])
        U = np.array(U_pts, dtype=float).reshape(len(E), self.settings.ocp.horizon + 1, 3)  # (0, N+1, 3): no point
        return self.ocp.pack_params(obs.q, obs.v, targets, directions, U, np.array(E, dtype=float),
                                    np.array(m_h, dtype=float), np.array(closing, dtype=float))

    def _point_limit(self, q: np.ndarray, frame: int, human_point: np.ndarray, u: np.ndarray, region: str
                     ) -> tuple[float, float]:
        """Return the safety layer's ISO limit of an energy point facing `human_point` along u: E_max (J) and m_H
        (kg; inf for a clamped part, whose row then uses μ = m_R), the contact type from the episode's
        `[safety] contact` and surfaces, an unknown region's the strictest at the point's m_R."""
        safety = self.context.safety
        mode = "transient" if safety is None else safety.contact
        if mode == "geometry":  # the perception gives no body-part radius here: a point cloud's thickness
            clamp = clamping(human_point[None, :], u[None, :], np.array([CLOUD_THICKNESS_M]), self.context.surfaces)
        else:
            clamp = np.array([mode == "quasi_static"])
        m_r = reflected_mass(self.robot, q, u, frame=self.robot.model.frames[frame].name)
        limit = pair_limits((region,), clamp, np.array([m_r]), np.array([np.inf]))
        return float(limit.e_max[0]), (np.inf if clamp[0] else float(limit.m_human[0]))

    def pose_slots(self, targets: list[pin.SE3]) -> list[pin.SE3]:
        """Return the task pose each knot's parameters carry for a moving target: knot k's own (the pose band)."""
        return targets

    def counters(self) -> dict[str, int]:
        """Return the failed solves so far (their plan is not used; the previous one is followed) and, with a
        finite `warm_start_gap`, the solves started cold because the shifted plan was that far off."""
        out = {"mpc_failures": self.failures}
        if self.settings.warm_start_gap < float("inf"):
            out["mpc_cold_starts"] = self.cold_starts
        return out

    def make_step(self, obs: Observation) -> PostureReference:
        """Solve the OCP once from the measured state; return the plan (or keep the previous one, counted)."""
        params = self.parameters(obs)
        lbw, ubw = self.ocp.bounds(obs.q, obs.v)
        shift = self._w is not None and self.settings.warm_start == "shift"
        x0 = self.ocp.layout.x(0)
        if shift:
            w0 = self.ocp.time_shift(self._w, self.period_s)
            if np.max(np.abs(w0[x0] - lbw[x0])) > self.settings.warm_start_gap:
                shift, self.cold_starts = False, self.cold_starts + 1
        if not shift:
            w0 = self.ocp.initial_guess(obs.q, obs.v)
        w0[x0] = lbw[x0]
        lam_g, lam_x = self._lam if shift and self._lam is not None else (None, None)
        result = self.solver.solve(params, lbw, ubw, w0, lam_g, lam_x)
        self.solves += 1
        self.failures += not result.success
        if result.success or (self.settings.solver.solver == "sqp_rti" and np.all(np.isfinite(result.w))):
            # an RTI step that is not yet feasible enough to follow is still the best next linearisation point
            self._w, self._lam = result.w, (result.lam_g, result.lam_x)
        if result.success:
            theta, v, a = self.ocp.trajectory(result.w)
            plan = Plan(obs.t, self.settings.ocp.dt, theta, v, a)
            self._reference = PostureReference(self.robot.q_from_angles(theta[0]), v[0], plan=plan)
        info = {"mpc_failures": self.failures, "mpc_iterations": result.iterations,
                "mpc_solve_ms": result.solve_time_s * 1e3, "mpc_eval_ms": result.eval_time_s * 1e3,
                "mpc_cost": result.f, **{f"cost_{name}": value for name, value in result.costs.items()}}
        return dataclasses.replace(self._reference, info=info)


def make_generator(robot: Robot, settings: Settings, context: Context) -> MPC:
    """Return the MPC posture generator."""
    return MPC(robot, settings, context)
