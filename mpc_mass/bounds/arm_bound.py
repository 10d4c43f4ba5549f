"""The whole-arm time-optimal bound of a path task under power and force limiting (every robot body, every region).

`mpc_mass.bounds.path_time` bounds the tool point against the chest; this module generalises it to the safety
layer's pairs: every robot body (the tool sphere and every link capsule) against every capsule of the person as the
scenario declares them at t = 0, each pair's contact type from the scenario's surfaces and its region's limits
(`mpc_mass.safety.layer.contact_pairs`, rotor inertia in m_R, or ISO's constant mass for `robot_mass =
"iso_constant"`), the task's free axes in the pseudo-inverse.

Per path sample at posture q, following the path at unit speed moves the joints at q̇/ṡ = J⁺ ξ (ξ the leg's unit
twist; J⁺ the damped pseudo-inverse of the task rows, no null-space motion) and closes pair p at β_p = w_p J⁺ ξ
(m/s per m/s of path). The pair allows the robot closing speed v_c,p at contact (the person still, no stop-before-
contact credit: the power and force limiting of a cell without separation monitoring, `pick-place-pfl`), so
ṡ ≤ min over closing pairs of v_c,p / β_p (inf where no pair closes). Two kinds of posture per sample:

* `branch`: the posture IK reaches by continuation from a start posture (what a constant posture reference holds,
  e.g. `fixed_best`'s);
* `best`: the posture of the sample pose's self-motion (`posture_scan.self_motion`, spread to `postures` samples)
  with the largest ṡ bound, chosen per sample independently (transitions and the speed of reconfiguring ignored).

`bound_times` of `path_time` then gives the time-optimal rest-to-rest profile. Neither is a strict bound of the
closed loop: the loop's null-space motion can change β, and the person here stands as at t = 0; the loop also
keeps (1 − margin) of v_c − h(T) (h the person's closing-speed bound one tick on), so on a standing person it is
slower than `branch` on its own branch.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.bounds.path_time import bound_times, path_legs
from mpc_mass.bounds.self_motion import self_motion, spread
from mpc_mass.control import ControlState, TaskAxes
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.kinematics import solve_ik
from mpc_mass.model.link_capsules import LinkCapsules
from mpc_mass.safety import layer as iso_safety

POSTURES = 15


@dataclass(frozen=True, eq=False)
class ArmContact:
    """A scenario's robot bodies, its person at t = 0 and its safety law: the path-speed bound at a posture."""

    robot: object
    geometry: LinkCapsules
    link_frames: tuple[int, ...]
    human: CapsuleSet
    settings: iso_safety.SafetySettings
    context: iso_safety.PairContext
    axes: TaskAxes

    @classmethod
    def of(cls, scenario, robot_mass: str | None = None) -> ArmContact:
        """Return the contact model of `scenario` (payload, base, rotor switch; its person at t = 0); `robot_mass`
        overrides the law's `robot_mass` ("reflected" or "iso_constant")."""
        from mpc_mass.human import HumanBody, body_at, make_motion
        from mpc_mass.safety.iso15066 import iso_constant_mass

        robot = scenario.load_robot()
        geometry = LinkCapsules(robot)
        frames = tuple(robot.model.getFrameId(seg.joint) for seg in geometry.segments)
        human = body_at(HumanBody.adult(height=scenario.human.height_m),
                        make_motion(scenario.human.motion, **scenario.human.params), 0.0)
        settings = scenario.safety.resolved("path")
        if robot_mass is not None:
            settings = dataclasses.replace(settings, robot_mass=robot_mass)
        payload = scenario.payload.mass_kg if scenario.payload is not None else 0.0
        iso = iso_constant_mass(robot.moving_mass - payload, payload) if settings.robot_mass == "iso_constant" else None
        context = iso_safety.PairContext(scenario.surfaces, None, 0.0, 1e-3, 0.0, iso)
        return cls(robot, geometry, frames, human, settings, context, TaskAxes(scenario.task.free_axes))

    def pairs(self, q: np.ndarray, xi: np.ndarray, data: pin.Data | None = None
              ) -> tuple[iso_safety.Pairs, np.ndarray]:
        """Return (every pair at q with the joints moving at J⁺ ξ, that joint velocity (nv, rad per m of path))."""
        robot = self.robot
        model = robot.model
        data = data or model.createData()
        state = ControlState.compute(robot, data, q, np.zeros(model.nv))
        J = self.axes.reduce(state.J, state.placement.rotation)
        task = self.axes.reduce(xi[:, None], state.placement.rotation)[:, 0]
        qdot = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(J.shape[0]), task)
        pin.forwardKinematics(model, data, q, qdot, np.zeros(model.nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        bodies = iso_safety.robot_bodies(model, data, qdot, robot.ee_frame_id, self.geometry.capsules(data),
                                         self.link_frames, self.settings.tool_radius_m)
        still = np.zeros((len(self.human), 2, 3))
        return iso_safety.contact_pairs(bodies, np.linalg.cholesky(state.M), qdot, self.human, still, self.settings,
                                        self.context), qdot

    def sdot_limit(self, q: np.ndarray, xi: np.ndarray) -> tuple[float, int]:
        """Return (the largest path speed ṡ (m/s) at which no pair closes faster than its contact speed v_c at q,
        inf where none closes; the index of the pair that sets it, -1 for none)."""
        pairs, _ = self.pairs(q, xi)
        beta = pairs.v_robot
        closing = beta > 1e-12
        if not np.any(closing):
            return math.inf, -1
        ratio = np.where(closing, pairs.v_contact / np.where(closing, beta, 1.0), np.inf)
        i = int(np.argmin(ratio))
        return float(ratio[i]), i


def leg_twist(a: pin.SE3, b: pin.SE3) -> np.ndarray:
    """Return the unit-speed twist (6,: per m of path; linear along the leg, the geodesic's angular rate; world)."""
    length = float(np.linalg.norm(b.translation - a.translation))
    omega = a.rotation @ pin.log3(a.rotation.T @ b.rotation) / length
    return np.concatenate([(b.translation - a.translation) / length, omega])


def arm_bound_legs(scenario, q_start: np.ndarray, samples: int = 41, postures: int | None = None,
                   contact: ArmContact | None = None) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Return per leg of one cycle (spacing ds m, ṡ bound (m/s) per sample on the branch IK reaches from `q_start`,
    the same at each sample's best self-motion posture: `postures` of them, None skips it (then the second array
    is the first)). Raises ValueError when a pose leaves reach or the joint limits from `q_start`."""
    contact = contact or ArmContact.of(scenario)
    robot = contact.robot
    target0, _ = scenario.task_and_start(robot)
    rotations = {tuple(w.position_m): pin.rpy.rpyToMatrix(*np.radians(w.rpy_deg)) for w in scenario.task.waypoints}
    q = np.asarray(q_start, dtype=float).copy()
    out = []
    for a, b in path_legs(scenario.task):
        pa, pb = pin.SE3(rotations[tuple(a)], a), pin.SE3(rotations[tuple(b)], b)
        xi = leg_twist(pa, pb)
        length = float(np.linalg.norm(b - a))
        branch, best = np.full(samples, np.inf), np.full(samples, np.inf)
        for i, f in enumerate(np.linspace(0.0, 1.0, samples)):
            target = pin.SE3.Interpolate(pa, pb, f)
            try:
                q = solve_ik(robot, target, q, tol=1e-10, max_iter=200)
            except ValueError as exc:
                raise ValueError(f"{scenario.name}: a pose of the path is out of reach from the start posture") from exc
            theta = robot.angles(q)
            if np.any(theta < robot.q_min) or np.any(theta > robot.q_max):
                raise ValueError(f"{scenario.name}: the path leaves the joint limits from the start posture")
            branch[i] = contact.sdot_limit(q, xi)[0]
            best[i] = branch[i]
            if postures:
                curve, closed = self_motion(robot, target, q)
                for qk in curve[spread(curve, robot, postures, closed)]:
                    best[i] = max(best[i], contact.sdot_limit(qk, xi)[0])
        out.append((length / (samples - 1), branch, best))
    return out


def arm_bound_times(legs, cycles: int, peak_speed_m_s: float, accel_limit_m_s2: float) -> dict[str, float]:
    """Return the time-optimal task time (s) over `cycles` of `legs` (`arm_bound_legs`) on the branch and at the
    per-sample best postures, and the gain of the latter (%): `path_time.bound_times` under this module's names."""
    times = bound_times(legs, cycles, peak_speed_m_s, accel_limit_m_s2)
    return {"branch_s": times["fixed_s"], "best_s": times["lowest_s"], "gain_pct": times["gain_pct"]}


def scenario_arm_bound(scenario, samples: int = 41, postures: int = POSTURES) -> dict[str, float]:
    """Return `scenario`'s whole-arm bound task times (s): on the branch of `fixed_best`'s stored posture
    (`fixed_best_s`; the start posture's when none is stored), of the start posture (`start_s`), of
    `fixed_best`'s under ISO's constant mass (`iso_constant_s`), at the per-sample best postures (`best_s`), the
    nominal profile's (`nominal_s`), and the per-sample best's gain over `fixed_best_s` (`gain_pct`)."""
    task = scenario.task
    contact = ArmContact.of(scenario)
    _, q_start = scenario.task_and_start(contact.robot)
    stored = scenario.baselines.fixed_best_q_deg is not None
    q_best = scenario.task_and_start(contact.robot, start="fixed_best")[1] if stored else q_start
    times = {}
    for key, q, model, count in (("start", q_start, None, None), ("fixed_best", q_best, None, postures),
                                 ("iso_constant", q_best, "iso_constant", None)):
        legs = arm_bound_legs(scenario, q, samples, count,
                              contact if model is None else ArmContact.of(scenario, robot_mass=model))
        r = arm_bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)
        times[f"{key}_s"] = r["branch_s"]
        if count:
            times["best_s"] = r["best_s"]
            nominal = [(ds, np.full_like(b, np.inf), np.full_like(b, np.inf)) for ds, b, _ in legs]
            times["nominal_s"] = arm_bound_times(nominal, task.cycles, task.peak_speed_m_s,
                                                 task.accel_limit_m_s2)["branch_s"]
    times["gain_pct"] = 100.0 * (1.0 - times["best_s"] / times["fixed_best_s"])
    return times


__all__ = ["ArmContact", "arm_bound_legs", "arm_bound_times", "leg_twist", "scenario_arm_bound"]
