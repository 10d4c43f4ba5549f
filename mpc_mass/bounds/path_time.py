"""The time-optimal bound of a path task: the fastest rest-to-rest speed profile under the chest's energy limit.

Shared by the paper's moving part (`mpc_mass.paper.moving.task_time_bound`) and the `fixed_best` baseline's posture
scan (`mpc_mass.bounds.posture_scan`).

Allowed closing speed at a pose (the safety layer's law, `mpc_mass.safety.layer`): v = sqrt(2 E_max / μ), μ =
(1/m_H + 1/m_R)⁻¹, m_R the reflected mass at the end-effector along u (the unit vector from the tool point to the
closest point of the chest capsule's axis, the person standing as the scenario declares them at t = 0, payload
included), m_H and E_max the chest's under transient limits (the chest is a free contact). No braking credit:
this is the speed at contact. Per path sample the bound on ṡ is v(m_R) / max(t·u, 0) (t the leg's unit tangent;
inf where the leg does not close on the chest), capped at the nominal peak; the postures along the path are those
IK reaches by continuation from a start posture (what a constant posture reference holds), or the lowest-mass
posture of every point (the oracle's).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAP_REGION = "chest"


@dataclass(frozen=True)
class ChestContact:
    """A scenario's robot, the person's chest as at t = 0 and its ISO data: the allowed closing speed at a pose."""

    robot: object
    oracle: object
    chest_a: np.ndarray  # the chest capsule's axis: start (3,) and vector (3,), world m
    chest_axis: np.ndarray
    m_h: float  # kg
    e_max: float  # J

    @classmethod
    def of(cls, scenario) -> ChestContact:
        """Return the contact model of `scenario` (its robot with payload and base, its human at t = 0)."""
        from mpc_mass.human import HumanBody, body_at, make_motion
        from mpc_mass.model.oracle import Oracle
        from mpc_mass.safety.iso15066 import body_region, max_transferred_energy

        robot = scenario.load_robot()
        human = body_at(HumanBody.adult(height=scenario.human.height_m),
                        make_motion(scenario.human.motion, **scenario.human.params), 0.0)
        k = human.regions.index(MAP_REGION)
        # the chest is a free contact (nothing lies behind it): transient limits, μ = (1/m_H + 1/m_R)⁻¹
        m_h, e_max = body_region(MAP_REGION).effective_mass_kg, max_transferred_energy(MAP_REGION, "transient")
        return cls(robot, Oracle(robot, n_starts=6), human.p0[k], human.p1[k] - human.p0[k], m_h, e_max)

    def speed(self, m_r: float) -> float:
        """Return the allowed closing speed (m/s) of a reflected mass m_r (kg): sqrt(2 E_max (1/m_H + 1/m_R))."""
        return float(np.sqrt(2.0 * self.e_max * (1.0 / self.m_h + 1.0 / m_r)))

    def direction(self, p: np.ndarray) -> np.ndarray:
        """Return the unit vector from the point p (3,) to the closest point of the chest capsule's axis."""
        a, axis = self.chest_a, self.chest_axis
        closest = a + np.clip((p - a) @ axis / (axis @ axis), 0.0, 1.0) * axis
        return (closest - p) / np.linalg.norm(closest - p)

    def at(self, target, q_guess: np.ndarray, lowest: bool = True
           ) -> tuple[np.ndarray, np.ndarray, float, float] | None:
        """Return (q, u, m_R at q, lowest m_R on the pose's self-motion) for the pose `target`, q by IK from
        `q_guess`, u the unit vector to the chest; None when IK fails or leaves the joint limits. `lowest=False`
        skips the oracle (the last value is then m_R at q)."""
        from mpc_mass.model.kinematics import frame_pose, solve_ik
        from mpc_mass.model.reflected_mass import reflected_mass

        robot = self.robot
        try:
            q = solve_ik(robot, target, q_guess, tol=1e-10, max_iter=200)
        except ValueError:
            return None
        theta = robot.angles(q)
        if np.any(theta < robot.q_min) or np.any(theta > robot.q_max):
            return None
        u = self.direction(frame_pose(robot, q).translation)
        m_q = float(reflected_mass(robot, q, u))
        if not lowest:
            return q, u, m_q, m_q
        best = self.oracle.minimize(target, u, hints=[q])
        return q, u, m_q, (min(best.m_u, m_q) if np.isfinite(best.m_u) else m_q)


def time_optimal_segment(ds: float, v_max: np.ndarray, accel: float) -> float:
    """Return the shortest time (s) over a rest-to-rest segment sampled every `ds` m with the speed bound `v_max`
    (m/s, per sample) and the acceleration limit `accel` (m/s²): forward and backward passes of v² ≤ v_prev² + 2 a ds,
    then the time of each interval at its mean speed."""
    v = np.array(v_max, dtype=float)
    v[0] = v[-1] = 0.0
    for i in range(1, len(v)):
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * accel * ds))
    for i in range(len(v) - 2, -1, -1):
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * accel * ds))
    return float(np.sum(2.0 * ds / (v[1:] + v[:-1])))


def path_legs(task) -> list[tuple[np.ndarray, np.ndarray]]:
    """Return the (start, end) points (m, world) of the legs of one cycle of a path task."""
    points = [np.array(w.position_m, dtype=float) for w in task.waypoints]
    legs = list(zip(points[:-1], points[1:]))
    legs += [(b, a) for a, b in reversed(legs)] if task.mode == "back_and_forth" else [(points[-1], points[0])]
    return legs


def bound_legs(scenario, samples: int = 41, q_start: np.ndarray | None = None, *, lowest: bool = True,
               contact: ChestContact | None = None) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Return per leg of one cycle of `scenario`'s path (sample spacing ds in m, allowed ṡ in m/s per sample at the
    postures IK reaches by continuation from `q_start` (None: the scenario's start posture), the same at the
    lowest-mass posture of every point): the closing-speed bound over the closing part of the tangent,
    v(m_R) / max(t·u, 0) (inf where the leg does not close on the chest), no nominal cap. `lowest=False` skips
    the oracle (the third array is then the second's). Raises ValueError when a pose is out of reach."""
    import pinocchio as pin

    contact = contact or ChestContact.of(scenario)
    target0, q = scenario.task_and_start(contact.robot)
    q = q if q_start is None else np.asarray(q_start, dtype=float).copy()
    out = []
    for a, b in path_legs(scenario.task):
        length = float(np.linalg.norm(b - a))
        tangent = (b - a) / length
        fixed, low = np.full(samples, np.inf), np.full(samples, np.inf)
        for i, f in enumerate(np.linspace(0.0, 1.0, samples)):
            found = contact.at(pin.SE3(target0.rotation, a + f * (b - a)), q, lowest=lowest)
            if found is None:
                raise ValueError(f"{scenario.name}: a pose of the path is out of reach from the start posture")
            q, u, m_q, m_low = found
            closing = float(tangent @ u)
            if closing > 1e-9:
                fixed[i], low[i] = contact.speed(m_q) / closing, contact.speed(m_low) / closing
        out.append((length / (samples - 1), fixed, low))
    return out


def bound_times(legs: list[tuple[float, np.ndarray, np.ndarray]], cycles: int, peak_speed_m_s: float,
                accel_limit_m_s2: float) -> dict[str, float]:
    """Return the time-optimal task time (s) over `cycles` of `legs` (`bound_legs`) at both kinds of posture under
    a nominal peak and an acceleration limit, and the gain of the lowest-mass postures (%)."""
    times = {"fixed": 0.0, "lowest": 0.0}
    for ds, fixed, lowest in legs:
        for key, allowed in (("fixed", fixed), ("lowest", lowest)):
            times[key] += time_optimal_segment(ds, np.minimum(allowed, peak_speed_m_s), accel_limit_m_s2)
    return {"fixed_s": cycles * times["fixed"], "lowest_s": cycles * times["lowest"],
            "gain_pct": 100.0 * (1.0 - times["lowest"] / times["fixed"])}


__all__ = ["MAP_REGION", "ChestContact", "bound_legs", "bound_times", "path_legs", "time_optimal_segment"]
