"""The closed loop, 1 kHz by default: perception → posture generator → shared QP → Pinocchio ABA.

Integrator: semi-implicit (symplectic) Euler on the configuration manifold,
v⁺ = v + a dt, q⁺ = integrate(q, v⁺ dt), with a = ABA(q, v, τ) and τ saturated
to ±τ_max first. The posture generator runs at its declared rate (its last
reference is held in between); the QP runs every tick. Every tick is logged
in an `EpisodeLog`. A generator exception keeps the last reference and is
counted; a QP failure is handled inside the QP (its fallback torque, counted).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.iso15066 import energy_limit
from mpc_mass.control import ControlState, EnergyBound, QPSettings, TorqueQP
from mpc_mass.formulations import Formulation
from mpc_mass.link_capsules import LinkCapsules
from mpc_mass.human import HumanBody, PerceivedHuman, Perception, Sensor, make_motion
from mpc_mass.kinematics import pose_error
from mpc_mass.logs import EpisodeLog
from mpc_mass.point_kinematics import point_kinematics
from mpc_mass.posture import Context, Observation, PostureReference, generator_module
from mpc_mass.reflected_mass import reflected_mass_from_inverse
from mpc_mass.robots import Robot, load_robot
from mpc_mass.scenarios import Scenario



@dataclass(frozen=True)
class SimSettings:
    """Simulator settings: control period (s), reflected-mass definition, progress bar."""

    dt: float = 1e-3  # s, control and integration period
    definition: str = "khatib"  # the definition the generator minimises and `m_u` reports
    progress: bool | None = None  # None: a bar only when stderr is a terminal and the episode is > 3 s

    def __post_init__(self):
        if not (0 < self.dt <= 0.01):
            raise ValueError(f"dt must be in (0, 0.01] s, got {self.dt}")
        if self.definition not in ("khatib", "projected"):
            raise ValueError(f"definition must be 'khatib' or 'projected', got {self.definition!r}")


class Episode:
    """One episode of one formulation on one scenario; `run()` returns its `EpisodeLog`."""

    def __init__(self, scenario: Scenario, formulation: Formulation, settings: SimSettings = SimSettings(), robot: Robot | None = None):
        self.scenario, self.formulation, self.settings = scenario, formulation, settings
        self.robot = robot or load_robot(scenario.robot)
        self.target, self.q0 = scenario.task_and_start(self.robot)
        spec = scenario.human
        self.motion = make_motion(spec.motion, **spec.params)
        self.sensor = Sensor(self.motion, HumanBody.adult(height=spec.height_m), latency=spec.latency_s, noise_std=spec.noise_std_m, seed=scenario.seed)
        self.geometry = LinkCapsules(self.robot)
        context = Context(target=self.target, q0=self.q0, definition=settings.definition, human_motion=self.motion,
                          human_body=self.sensor.body, period_s=1.0 / formulation.rate_hz)
        self.generator = generator_module(formulation.generator).make_generator(self.robot, formulation.settings, context)
        self.qp = TorqueQP(self.robot, QPSettings(dt=settings.dt, **formulation.qp_overrides))
        self.period = max(1, int(round(1.0 / (formulation.rate_hz * settings.dt))))

    def _progress(self, ticks: range):
        show = self.settings.progress
        if show is None:
            show = sys.stderr.isatty() and self.scenario.duration_s > 3
        if not show:
            return ticks
        from tqdm import tqdm

        return tqdm(ticks, desc=self.formulation.name, unit="tick", mininterval=0.5, leave=False)

    def _perceive(self, t: float, robot_shapes) -> tuple[Perception, PerceivedHuman]:
        """Closest human–robot pair at t, and the perceived human (capsules, or a recorded cloud: region unknown)."""
        human = self.sensor.perceived(t)
        return human.closest_to(robot_shapes), human

    def run(self) -> EpisodeLog:
        """Simulate the episode; return its per-tick log."""
        robot, model, st = self.robot, self.robot.model, self.settings
        data = model.createData()
        n = int(round(self.scenario.duration_s / st.dt))
        log = EpisodeLog.allocate(n, robot.nv)
        q, v = self.q0.copy(), np.zeros(robot.nv)
        fid = robot.ee_frame_id
        reference = PostureReference(self.q0.copy(), np.zeros(robot.nv))
        arm = self.scenario.perception == "arm"
        wall0 = time.perf_counter()
        for k in self._progress(range(n)):
            t = k * st.dt
            # one kinematics pass per tick, shared by perception, logging and the QP
            state = ControlState.compute(robot, data, q, v)
            pin.updateFramePlacements(model, data)
            chol = np.linalg.cholesky(state.M)
            perception, human = self._perceive(t, self.geometry.capsules(data) if arm else data.oMf[fid].translation.copy())
            u = perception.u
            ee = point_kinematics(model, data, chol, fid, None, v)
            m_kh, m_sd = (float(reflected_mass_from_inverse(ee.lam_inv, u, d)[0]) for d in ("khatib", "projected"))
            m_u = m_kh if st.definition == "khatib" else m_sd
            # the robot point facing the human: the EE (seed), or the closest point on the arm
            if arm:
                frame, offset = self.geometry.frame_and_offset(data, perception.robot_link, perception.robot_point)
                point = point_kinematics(model, data, chol, model.getFrameId(frame), offset, v)
                m_point = float(reflected_mass_from_inverse(point.lam_inv, u, st.definition)[0])
            else:
                point, m_point = ee, m_u
            e_max = energy_limit(perception.region)

            ran = k % self.period == 0
            gen_ms = 0.0
            if ran:
                obs = Observation(
                    t=t, q=q, v=v, u=u, d=perception.d, robot_point=perception.robot_point,
                    human_point=perception.human_point, human_velocity=self.sensor.velocity(t),
                    region=perception.region, robot_link=str(perception.robot_link), human=human,
                )
                t0 = time.perf_counter()
                try:
                    reference = self.generator.make_step(obs)
                except Exception as exc:  # noqa: BLE001 - an episode must survive its generator
                    log.generator_failures += 1
                    log.note(f"t={t:.3f}s generator failed: {exc!r}")
                gen_ms = (time.perf_counter() - t0) * 1e3

            energy = None
            if self.qp.settings.energy_constraint:
                energy = EnergyBound(J_p=point.J_v, drift=point.drift, u=u, m_u=m_point, e_max=e_max)
            q_des, v_des = reference.at(t, robot.q_from_angles)
            result = self.qp.solve(q, v, self.target, q_des, v_des, energy=energy, state=state)
            tau = np.clip(result.tau, -robot.tau_max, robot.tau_max)

            dp, dR = pose_error(data.oMf[fid], self.target)
            log.record(
                k, t=t, q=robot.angles(q), v=v, tau=tau, tau_requested=result.tau,
                pos_err_mm=dp * 1e3, ori_err_deg=math.degrees(dR),
                m_u=m_u, m_u_khatib=m_kh, m_u_projected=m_sd, m_u_point=m_point,
                d=perception.d, theta_deg=math.degrees(perception.theta), u=u,
                robot_point=perception.robot_point, human_point=perception.human_point,
                region=perception.region, robot_link=str(perception.robot_link),
                e_toward_human=0.5 * m_point * float(u @ (point.J_v @ v)) ** 2, e_max=e_max,
                gen_ms=gen_ms, gen_ran=ran, qp_ms=result.solve_time_s * 1e3, qp_status=result.status, qp_solver=result.backend,
                info=reference.info if ran else None,
            )
            a = pin.aba(model, data, q, v, tau)
            v = v + a * st.dt
            q = pin.integrate(model, q, v * st.dt)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                log.note(f"t={t:.3f}s state diverged; episode stopped")
                log.truncate(k + 1)
                break
        log.wall_time_s = time.perf_counter() - wall0
        log.qp_backend = self.qp.backend
        log.counters = dict(self.generator.counters())
        return log


def run_episode(scenario: Scenario, formulation: Formulation, settings: SimSettings = SimSettings(), robot: Robot | None = None) -> EpisodeLog:
    """Return the log of one episode of `formulation` on `scenario`."""
    return Episode(scenario, formulation, settings, robot).run()
