"""The closed loop, 1 kHz by default: perception → posture generator → shared QP → Pinocchio ABA.

Each tick runs seven phases over one `TickRecord`: sense (the robot's kinematics
and dynamics once, `mpc_mass.model.tick_kinematics`: one compiled call by default,
Pinocchio's algorithms with `SimSettings(kinematics="pinocchio")`; perception),
masses, safety (moving tasks: the ISO/TS 15066 contact pairs, the path-speed cap
and the path's next speed; `mpc_mass.safety.layer`, `mpc_mass.episode.path`),
replan (the generator, at its rate), control (the QP), record (the log row),
integrate (ABA).

The generator and the QP see the perceived human (the `Sensor`'s: latency, noise,
dropouts); the true human (`HumanBody.in_world(motion.pose(t))`, or the recorded
cloud at t) is perceived too against the same robot shape, and logged as
`m_u_true`, `d_true`, `u_true`, which the metrics score. With perfect perception
the true pair is the perceived one (no second query). The true contact pairs (the
violation counts) always use the reflected mass: under a formulation's `[safety]
robot_mass = "iso_constant"` (ISO's constant M/2 + m_L in the cap and the rows) they
are computed a second time with it. The start posture is the formulation's `start`
(`Scenario.task_and_start`): the scenario's, or its stored `fixed_best` posture.

Integrator: semi-implicit (symplectic) Euler on the configuration manifold,
v⁺ = v + a dt, q⁺ = integrate(q, v⁺ dt), with a = ABA(q, v, τ) and τ saturated
to ±τ_max first. The posture generator runs at its declared rate (its last
reference is held in between); the QP runs every tick. Every tick is logged
in an `EpisodeLog`. A generator exception keeps the last reference and is
counted; a generator that fails on most of its calls (more than
`GENERATOR_FAILURE_FRACTION` of at least `GENERATOR_FAILURE_MIN_CALLS` calls)
stops the episode with a RuntimeError instead, since its episode would quietly
be the held reference's (`fixed`'s). A QP failure is handled inside the QP (its
fallback torque, counted).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.control import ControlState, QPSettings, TaskReference, TorqueQP
from mpc_mass.episode.logs import ONE_ROW_SUFFIX, EpisodeLog
from mpc_mass.episode.path import PathProgress, PathState, TaskTarget
from mpc_mass.episode.scenarios import PathTask, Scenario
from mpc_mass.episode.tick import Controlled, Masses, PhaseClock, Replanned, Safe, Sensed, TickRecord
from mpc_mass.formulations import Formulation
from mpc_mass.human import HumanBody, Sensor, make_motion
from mpc_mass.model.kinematics import pose_error
from mpc_mass.model.link_capsules import LinkCapsules, offset_in_frame
from mpc_mass.model.point_kinematics import point_kinematics_of
from mpc_mass.model.reflected_mass import reflected_masses_along
from mpc_mass.model.robots import Robot
from mpc_mass.model.tick_kinematics import KINEMATICS, tick_kinematics
from mpc_mass.posture import BindingPair, Context, Observation, PostureReference, generator_module
from mpc_mass.safety import layer as iso_safety
from mpc_mass.safety.iso15066 import energy_limit, iso_constant_mass
from mpc_mass.safety.kernel import PAIR_LAWS, pair_law
from mpc_mass.safety.margin import perception_age

TIMINGS = ("simulated", "wall-clock")
# A generator failing on more than this fraction of its calls, once it has been called this often, stops the
# episode: an occasional failure (up to every other call) is survived and counted.
GENERATOR_FAILURE_FRACTION = 0.8
GENERATOR_FAILURE_MIN_CALLS = 20


@dataclass(frozen=True)
class SimSettings:
    """Simulator settings: control period (s), reflected-mass definition, timing mode, progress bar.

    timing "simulated" (default): a generator's reference takes effect its formulation's declared `latency_s`
    after the observation it was computed from, in simulated time: results never depend on the machine.
    "wall-clock": it takes effect after the measured wall time of the call instead (real-time experiments;
    results then depend on the machine and its load).
    """

    dt: float = 1e-3  # s, control and integration period
    definition: str = "khatib"  # the definition the generator minimises and `m_u` reports
    progress: bool | None = None  # None: a bar only when stderr is a terminal and the episode is > 3 s
    timing: str = "simulated"  # or "wall-clock"
    pair_law: str = "compiled"  # `PAIR_LAWS`: the pair law's compiled call, or its NumPy reference (same law)
    kinematics: str = "compiled"  # `KINEMATICS`: the robot's tick in one compiled call, or Pinocchio's (reference)

    def __post_init__(self):
        if not (0 < self.dt <= 0.01):
            raise ValueError(f"dt must be in (0, 0.01] s, got {self.dt}")
        if self.definition not in ("khatib", "projected"):
            raise ValueError(f"definition must be 'khatib' or 'projected', got {self.definition!r}")
        if self.timing not in TIMINGS:
            raise ValueError(f"timing must be one of {TIMINGS}, got {self.timing!r}")
        if self.pair_law not in PAIR_LAWS:
            raise ValueError(f"pair_law must be one of {PAIR_LAWS}, got {self.pair_law!r}")
        if self.kinematics not in KINEMATICS:
            raise ValueError(f"kinematics must be one of {KINEMATICS}, got {self.kinematics!r}")


class Episode:
    """One episode of one formulation on one scenario; `run()` returns its `EpisodeLog`."""

    def __init__(
        self,
        scenario: Scenario,
        formulation: Formulation,
        settings: SimSettings = SimSettings(),
        robot: Robot | None = None,
    ):
        self.scenario, self.formulation, self.settings = scenario, formulation, settings
        self.robot = robot or scenario.load_robot()  # with the scenario's payload, if any
        # the start posture: the scenario's, or the stored `fixed_best` posture (the formulation's `start`)
        self.target, self.q0 = scenario.task_and_start(self.robot, formulation.start)
        self.task_kind = scenario.task.kind
        self.path = PathProgress(scenario.task, settings.dt) if isinstance(scenario.task, PathTask) else None
        # the scenario's [safety], under the formulation's [safety] overrides (e.g. iso_constant's robot_mass)
        self.safety = dataclasses.replace(scenario.safety, **formulation.safety_overrides).resolved(self.task_kind)
        # the violation counts always score the physics: the true pairs use the reflected mass
        self._true_safety = dataclasses.replace(self.safety, robot_mass="reflected")
        self._pairs, self._true_pairs = (pair_law(law, settings.pair_law) for law in (self.safety, self._true_safety))
        self.iso_mass_kg = None  # ISO/TS 15066 Annex A's M/2 + m_L (kg), for robot_mass = "iso_constant"
        if self.safety.robot_mass == "iso_constant":
            payload = scenario.payload.mass_kg if scenario.payload is not None else 0.0
            self.iso_mass_kg = iso_constant_mass(self.robot.moving_mass - payload, payload)
        self._perception_age = perception_age(scenario.human.latency_s, scenario.human.dropout_rate_hz,
                                              scenario.human.dropout_max_s, settings.dt)
        spec = scenario.human
        self.motion = make_motion(spec.motion, **spec.params)
        self.sensor = Sensor(
            self.motion,
            HumanBody.adult(height=spec.height_m),
            latency=spec.latency_s,
            noise_std=spec.noise_std_m,
            seed=scenario.seed,
            dropout_rate_hz=spec.dropout_rate_hz,
            dropout_max_s=spec.dropout_max_s,
        )
        # the true human: the same motion and body, perceived without latency, noise or dropouts
        self.truth = Sensor(self.motion, self.sensor.body)
        self.perfect = self.sensor.perfect
        self.geometry = LinkCapsules(self.robot)
        context = Context(
            target=self.target,
            q0=self.q0,
            definition=settings.definition,
            human_motion=self.motion,
            human_body=self.sensor.body,
            period_s=1.0 / formulation.rate_hz,
            task_kind=self.task_kind,
            path=self.path,
            safety=self.safety,
            free_axes=scenario.task.free_axes,
            surfaces=scenario.surfaces,
        )
        self.generator = generator_module(formulation.generator).make_generator(
            self.robot, formulation.settings, context
        )
        overrides = dict(formulation.qp_overrides)
        if overrides.pop("energy_constraint", False):  # a hold task's energy rows: the safety layer's, on every pair
            self.safety = dataclasses.replace(self.safety, qp_rows=True)
        rows = {"energy_rows": self.safety.rows} if self.safety.qp_rows else {}
        self.qp = TorqueQP(self.robot, QPSettings(dt=settings.dt, **{**rows, **overrides}),
                           free_axes=scenario.task.free_axes)
        # the seed's energy at the EE (`e_toward_human`): transient limits unless the scenario forces quasi-static
        self._ee_contact = "quasi_static" if self.safety.contact == "quasi_static" else "transient"
        noise = 3.0 * spec.noise_std_m  # Z of the speed-and-separation law: 3 sigma of the position noise
        self._uncertainty = noise if self.safety.distance_uncertainty_m is None else self.safety.distance_uncertainty_m
        self._kinematics = tick_kinematics(self.robot, self.geometry, settings.kinematics)
        # the body frame carrying each link capsule (the tick's body 0 is the end-effector)
        self._link_body: dict[str, int] = {}
        for i, seg in enumerate(self.geometry.segments):
            self._link_body.setdefault(seg.joint, i + 1)
        self.period = max(1, int(round(1.0 / (formulation.rate_hz * settings.dt))))
        self._pending: deque[tuple[int, PostureReference]] = deque()  # (tick it takes effect, reference)
        self._generator_calls, self._first_failure = 0, ""

    def _progress(self, ticks: range):
        show = self.settings.progress
        if show is None:
            show = sys.stderr.isatty() and self.scenario.duration_s > 3
        if not show:
            return ticks
        from tqdm import tqdm

        return tqdm(ticks, desc=self.formulation.name, unit="tick", mininterval=0.5, leave=False)

    # ------------------------------------------------------------------ the phases of one tick

    def sense(self, t: float, q: np.ndarray, v: np.ndarray, data: pin.Data) -> Sensed:
        """Phase 1: one kinematics pass (shared by perception, the masses, the log and the QP), then perception."""
        kin = self._kinematics(q, v, data)
        state = ControlState.of_tick(self.robot, kin)
        links = self.geometry.capsules_at(kin.link_p0, kin.link_p1)
        shapes = links if self.scenario.perception == "arm" else kin.frame_p[0].copy()
        human = self.sensor.perceived(t)  # capsules, or a recorded cloud (region unknown)
        perception = human.closest_to(shapes)
        true_human = human if self.perfect else self.truth.perceived(t)
        truth = perception if self.perfect else true_human.closest_to(shapes)
        return Sensed(t, state, kin.chol_M, perception, human, truth, true_human, kin, links)

    def masses(self, sensed: Sensed) -> Masses:
        """Phase 2: m_u at the EE (both definitions) and at the robot point facing the human, its ISO energy limit."""
        st, v, kin = self.settings, sensed.state.v, sensed.kin
        perception, u = sensed.perception, sensed.perception.u
        ee = point_kinematics_of(kin.frame_J[0], kin.frame_R[0], kin.frame_acc[0], None, v, sensed.chol_M)
        m_kh, m_pr = reflected_masses_along(ee.lam_inv, u)
        pick = 0 if st.definition == "khatib" else 1
        m_u = (m_kh, m_pr)[pick]
        truth = sensed.truth
        m_true = m_u if truth is perception else reflected_masses_along(ee.lam_inv, truth.u)[pick]
        # the robot point facing the human: the EE (seed), or the closest point on the arm
        if self.scenario.perception == "arm":
            b = self._link_body[perception.robot_link]  # the frame carrying the facing link, the point in its axes
            offset = offset_in_frame(kin.placement(b), perception.robot_point)
            point = point_kinematics_of(kin.frame_J[b], kin.frame_R[b], kin.frame_acc[b], offset, v, sensed.chol_M)
            m_point = reflected_masses_along(point.lam_inv, u)[pick]
        else:
            point, m_point = ee, m_u
        return Masses(m_kh, m_pr, m_u, point, m_point, energy_limit(perception.region, self._ee_contact), m_true)

    def safe(self, sensed: Sensed, path: PathState) -> Safe:
        """Phase 3: the contact pairs of every robot body (perceived and true human; a point cloud's every point,
        `cloud_capsules`), the path-speed cap, the next path speed and the QP's energy rows (when on)."""
        st, v, kin = sensed.state, sensed.state.v, sensed.kin
        bodies = iso_safety.bodies_of_frames(sensed.links, kin.frame_p, kin.frame_J, kin.frame_acc, v,
                                             self.safety.tool_radius_m)
        actuation = self._actuation(st)
        context = iso_safety.PairContext(self.scenario.surfaces, actuation, self._perception_age - self.settings.dt,
                                         self.settings.dt, self._uncertainty, self.iso_mass_kg)
        # capsules with the motion's end-point velocities at the sensed time (noise has none), or a point cloud's
        # points moving with the cloud (its held frame's velocity)
        human, velocities = iso_safety.perceived_candidates(sensed.human, self.sensor.velocity(sensed.t))
        pairs = self._pairs(bodies, sensed.chol_M, v, human, velocities, context, kin.chol_inv)
        true_pairs = pairs
        if self.perfect and self.safety.robot_mass != "reflected":  # the same pairs with the reflected mass
            true_pairs = self._true_pairs(bodies, sensed.chol_M, v, human, velocities, context, kin.chol_inv)
        elif not self.perfect:
            if sensed.true_human.capsules is not None:
                true_human, true_velocities = sensed.true_human.capsules, sensed.true_human.end_velocities
            else:
                true_human = iso_safety.cloud_capsules(self.truth.points(sensed.t))
                true_velocities = np.broadcast_to(self.truth.velocity(sensed.t), (len(true_human), 2, 3))
            # the truth as it is now: no perception age, no distance uncertainty
            truth = dataclasses.replace(context, age_s=0.0, uncertainty_m=0.0)
            true_pairs = self._true_pairs(bodies, sensed.chol_M, v, true_human, true_velocities, truth, kin.chol_inv)
        if self.path is None:
            target = TaskTarget(self.target, np.zeros(6), np.zeros(6), np.zeros(6))
            sdot_next, cap, limited = 0.0, math.inf, False
        else:
            tangent = self.path.segment(path).tangent
            cap = math.inf
            if self.safety.speed_scaling and not self.path.finished(path):
                axes, R = self.qp.pose_task.axes, st.placement.rotation  # the task's constrained rows of J and ξ
                cap = iso_safety.speed_cap(pairs, axes.reduce(st.J, R), v, axes.reduce(tangent, R), self.safety)
            free = self.path.next_speed(path)
            sdot_next = self.path.next_speed(path, cap)
            limited = sdot_next < free - 1e-12
            target = self.path.target(path, sdot_next)
        rows = None
        if self.safety.qp_rows:
            rows = iso_safety.qp_rows(pairs, v, self.settings.dt, self.safety, actuation)
        return Safe(target, sdot_next, cap, limited, pairs, true_pairs, rows)

    def _actuation(self, state: ControlState) -> iso_safety.Actuation:
        """Return what the robot can do this tick: M, h, its torque limits and the QP's joint acceleration box."""
        lo, hi = self.qp.acceleration_box(state)
        return iso_safety.Actuation(state.M, state.h, self.robot.tau_max, lo, hi)

    def replan(self, k: int, sensed: Sensed, previous: PostureReference, log: EpisodeLog,
               safe: Safe | None = None, path: PathState | None = None) -> Replanned:
        """Phase 3: the generator at its own rate; its reference takes effect `latency` later (see `SimSettings`).

        An exception keeps the references already computed and is counted; more than
        GENERATOR_FAILURE_FRACTION of at least GENERATOR_FAILURE_MIN_CALLS calls failing raises RuntimeError.
        """
        computed = self._call_generator(k, sensed, log, safe, path) if k % self.period == 0 else None
        reference = previous
        while self._pending and self._pending[0][0] <= k:
            reference = self._pending.popleft()[1]
        if computed is None:
            return Replanned(reference, False, 0.0)
        return Replanned(reference, True, computed[0], computed[1])

    def _delay_ticks(self, gen_ms: float) -> int:
        """Return after how many ticks a reference computed now takes effect (0: this tick)."""
        latency = self.formulation.latency_s if self.settings.timing == "simulated" else gen_ms * 1e-3
        return math.ceil(latency / self.settings.dt - 1e-9)

    def _call_generator(self, k: int, sensed: Sensed, log: EpisodeLog, safe: Safe | None = None,
                        path: PathState | None = None) -> tuple[float, dict]:
        """Call the generator at tick k and queue its reference; return (wall ms, its info; {} if it raised)."""
        p, state = sensed.perception, sensed.state
        obs = Observation(
            t=sensed.t,
            q=state.q,
            v=state.v,
            u=p.u,
            d=p.d,
            robot_point=p.robot_point,
            human_point=p.human_point,
            human_velocity=self.sensor.velocity(sensed.t),
            region=p.region,
            # under EE perception the closest robot point is the end-effector ("ee" in the generator contract)
            robot_link=str(p.robot_link) if self.scenario.perception == "arm" else "ee",
            human=sensed.human,
            target=safe.target.placement if safe is not None else None,
            motion_direction=safe.target.tangent[:3] if safe is not None and self.path is not None else None,
            path_state=path,
            binding=self._binding(safe.pairs) if safe is not None and safe.pairs is not None else None,
        )
        t0 = time.perf_counter()
        self._generator_calls += 1
        try:
            reference = self.generator.make_step(obs)
        except Exception as exc:  # noqa: BLE001 - an episode must survive an occasional generator failure
            log.generator_failures += 1
            failure = f"t={sensed.t:.3f}s generator failed: {exc!r}"
            log.note(failure)
            self._first_failure = self._first_failure or failure
            self._check_failures(log.generator_failures, exc)
            return (time.perf_counter() - t0) * 1e3, {}
        gen_ms = (time.perf_counter() - t0) * 1e3
        self._pending.append((k + self._delay_ticks(gen_ms), reference))
        return gen_ms, reference.info

    def _check_failures(self, failures: int, exc: Exception) -> None:
        """Raise RuntimeError (naming the formulation, the counts, the first error) if the generator mostly fails."""
        calls = self._generator_calls
        if calls >= GENERATOR_FAILURE_MIN_CALLS and failures > GENERATOR_FAILURE_FRACTION * calls:
            raise RuntimeError(
                f"formulation {self.formulation.name!r} ({self.formulation.generator}): the posture generator failed "
                f"on {failures} of its {calls} calls (more than {GENERATOR_FAILURE_FRACTION:.0%} of at least "
                f"{GENERATOR_FAILURE_MIN_CALLS}); episode stopped. First failure: {self._first_failure}"
            ) from exc

    def control(self, sensed: Sensed, masses: Masses, replanned: Replanned, safe: Safe | None = None) -> Controlled:
        """Phase 5: the shared QP at this tick's state, posture reference and (if on) ISO energy rows; τ saturated."""
        energy = safe.rows if safe is not None else None
        q_des, v_des = replanned.reference.at(sensed.t, self.robot.q_from_angles)
        state = sensed.state
        if safe is not None:
            reference = TaskReference(safe.target.placement, q_des, v_des, safe.target.twist, safe.target.acceleration)
        else:
            reference = TaskReference(self.target, q_des, v_des)
        result = self.qp.solve(state, reference, energy=energy)
        if result.status != "optimal" and isinstance(energy, iso_safety.EnergyRowsBound) and len(energy.h) > 1:
            # each row alone is reachable (`qp_rows`), several together with the torque box may not be: keep the
            # least-slack pair's row rather than drop to the fallback torque, which would brake nothing; counted
            one = self.qp.solve(state, reference, energy=iso_safety.EnergyRowsBound(energy.G_a[:1], energy.h[:1]))
            if one.status == "optimal":
                result = dataclasses.replace(one, backend=one.backend + ONE_ROW_SUFFIX)
        return Controlled(result, np.clip(result.tau, -self.robot.tau_max, self.robot.tau_max))

    def record(self, k: int, tick: TickRecord, log: EpisodeLog, path: PathState | None = None) -> None:
        """Phase 6: the tick's log row."""
        sensed, masses, replanned, controlled = tick.sensed, tick.masses, tick.replanned, tick.controlled
        p, v, point = sensed.perception, sensed.state.v, masses.point
        target = tick.safe.target.placement if tick.safe is not None else self.target
        dp, dR = pose_error(sensed.state.placement, target)
        result = controlled.result
        log.record(
            k,
            t=sensed.t,
            q=sensed.state.theta,
            v=v,
            tau=controlled.tau,
            tau_requested=result.tau,
            pos_err_mm=dp * 1e3,
            ori_err_deg=math.degrees(dR),
            m_u=masses.m_u,
            m_u_khatib=masses.m_u_khatib,
            m_u_projected=masses.m_u_projected,
            m_u_point=masses.m_point,
            m_u_true=masses.m_u_true,
            d=p.d,
            d_true=sensed.truth.d,
            u_true=sensed.truth.u,
            theta_deg=math.degrees(p.theta),
            u=p.u,
            robot_point=p.robot_point,
            human_point=p.human_point,
            region=p.region,
            robot_link=str(p.robot_link),
            e_toward_human=0.5 * masses.m_point * float(p.u @ (point.J_v @ v)) ** 2,
            e_max=masses.e_max,
            gen_ms=replanned.gen_ms,
            gen_ran=replanned.ran,
            qp_ms=result.solve_time_s * 1e3,
            qp_status=result.status,
            qp_solver=result.backend,
            info=replanned.info,
        )
        if tick.safe is not None:
            self._record_safety(k, tick.safe, target, path, log)

    def _link_name(self, body: int) -> str:
        """Return the name of robot body `body` of the pairs: "tool" (0) or the link capsule's joint."""
        return "tool" if body == 0 else str(self.geometry.segments[body - 1].joint)

    def _binding(self, pairs: iso_safety.Pairs) -> BindingPair:
        """Return the perceived binding pair of this tick as a generator sees it."""
        i = pairs.binding()
        return BindingPair(self._link_name(int(pairs.body[i])), pairs.robot_point[i].copy(), pairs.u[i].copy(),
                           float(pairs.m_robot[i]), float(pairs.v_allowed[i]))

    def _pair_values(self, family: str, pairs: iso_safety.Pairs, i: int) -> dict:
        """Return the log values of pair i as the `family`_* columns (`mpc_mass.episode.logs.PAIR_FAMILIES`)."""
        return {f"{family}_d": pairs.d[i], f"{family}_m_R": pairs.m_robot[i], f"{family}_mu": pairs.mu[i],
                f"{family}_v_rel": pairs.v_rel[i], f"{family}_v_robot": pairs.v_robot[i],
                f"{family}_v_allowed": pairs.v_allowed[i], f"{family}_E": pairs.energy[i],
                f"{family}_E_max": pairs.e_max[i], f"{family}_robot_point": pairs.robot_point[i],
                f"{family}_u": pairs.u[i], f"{family}_link": self._link_name(int(pairs.body[i])),
                f"{family}_region": pairs.region[i],
                f"{family}_contact": "clamping" if pairs.clamping[i] else "free"}

    def _record_safety(self, k: int, safe: Safe, target: pin.SE3, path: PathState | None, log: EpisodeLog) -> None:
        """Log the safety layer's columns (the binding perceived pair, the closest true pair, the violation flags)
        and, on a path, its progress."""
        values: dict = {}
        if path is not None:
            values.update(path_s=self.path.progress(path), path_sdot=path.sdot, target_position=target.translation,
                          path_cap=min(safe.cap, 1e9), speed_limited=safe.limited)
        pairs, truth = safe.pairs, safe.true_pairs
        hit = truth.in_contact_violations(self.safety.contact_tolerance_m)
        values.update(self._pair_values("binding", pairs, pairs.binding()))
        values.update(self._pair_values("closest", truth, truth.closest()))
        values.update(
            speed_ratio=float(pairs.speed_ratio.max()), speed_ratio_true=float(truth.speed_ratio.max()),
            d_contact=float(truth.d.min()), contact_violation=bool(hit.any()),
            contact_violation_person=bool(hit.any() and not (hit & truth.robot_share_exceeded()).any()),
            ssm_violation=bool((truth.speed_ratio > 1.0 + 1e-6).any()),
        )
        log.record(k, **values)

    def integrate(self, sensed: Sensed, tau: np.ndarray, data: pin.Data) -> tuple[np.ndarray, np.ndarray]:
        """Phase 6: forward dynamics (ABA) and semi-implicit Euler on the configuration manifold."""
        model, dt, q, v = self.robot.model, self.settings.dt, sensed.state.q, sensed.state.v
        a = pin.aba(model, data, q, v, tau)
        v = v + a * dt
        return pin.integrate(model, q, v * dt), v

    def run(self, on_progress: Callable[[float], None] | None = None) -> EpisodeLog:
        """Simulate the episode; return its per-tick log. `on_progress(fraction)` is told the share of ticks done
        every 1 % of them (it only reports: nothing simulated depends on it)."""
        robot, st = self.robot, self.settings
        data = robot.model.createData()
        n = int(round(self.scenario.duration_s / st.dt))
        log = EpisodeLog.allocate(n, robot.nv, moving=self.path is not None)
        self._generator_calls, self._first_failure = 0, ""
        q, v = self.q0.copy(), np.zeros(robot.nv)
        reference = PostureReference(self.q0.copy(), np.zeros(robot.nv))
        self._pending.clear()
        path = PathState() if self.path is not None else None
        wall0 = time.perf_counter()
        every = max(1, n // 100)
        clock = PhaseClock()
        for k in self._progress(range(n)):
            if on_progress is not None and k % every == 0:
                on_progress(k / n)
            sensed = clock.run("sense", self.sense, k * st.dt, q, v, data)
            masses = clock.run("masses", self.masses, sensed)
            safe = clock.run("safety", self.safe, sensed, path)
            replanned = clock.run("generator", self.replan, k, sensed, reference, log, safe, path)
            reference = replanned.reference
            controlled = clock.run("qp", self.control, sensed, masses, replanned, safe)
            tick = TickRecord(sensed, masses, replanned, controlled, safe)
            clock.run("record", self.record, k, tick, log, path)
            q, v = clock.run("integrate", self.integrate, sensed, controlled.tau, data)
            if path is not None:
                path = self.path.advance(path, safe.sdot_next, (k + 1) * st.dt)
            if not (np.isfinite(q).all() and np.isfinite(v).all()):
                log.note(f"t={sensed.t:.3f}s state diverged; episode stopped")
                log.truncate(k + 1)
                break
        log.wall_time_s, log.phase_wall_s = time.perf_counter() - wall0, clock.total
        if on_progress is not None:
            on_progress(1.0)
        log.qp_backend = self.qp.backend
        log.counters = dict(self.generator.counters())
        log.timing, log.latency_s = st.timing, self.formulation.latency_s
        # a call's wall-time budget: its declared latency (simulated) or its period (wall-clock), at least a tick
        declared = self.formulation.latency_s if st.timing == "simulated" else 1.0 / self.formulation.rate_hz
        log.budget_s = max(declared, st.dt)
        if path is not None:
            log.task = {"kind": "path", "finished_at_s": path.finished_at, "total_length_m": self.path.total_length,
                        "covered_m": self.path.progress(path), "hard_brakes": path.hard_brakes}
        return log


def run_episode(
    scenario: Scenario, formulation: Formulation, settings: SimSettings = SimSettings(), robot: Robot | None = None,
    on_progress: Callable[[float], None] | None = None,
) -> EpisodeLog:
    """Return the log of one episode of `formulation` on `scenario` (`on_progress`: see `Episode.run`)."""
    return Episode(scenario, formulation, settings, robot).run(on_progress)
