"""What choosing postures could buy while the person moves around a held pose: the allowed contact speed of the
end-effector's pair over the pose's self-motion and the person's declared motion, the best constant posture against
the best posture path the joint speeds allow.

The contact model is the seed's: the end-effector alone (its flange point) against the person's closest capsule,
that capsule's ISO/TS 15066 region, the Khatib reflected mass along u (rotor inertia as the scenario says) and the
allowed relative speed F / sqrt(mu K) of `mpc_mass.safety.iso15066.max_relative_speed` (transient contact unless the
scenario forces quasi-static). The pose is held, so u and the region at time t are the same for every posture.

The score of a posture path is the mean over the samples of its allowed speed: the distance per second a tool whose
speed is capped there all the time could cover. `tracking` is the best path (dynamic programming over the sampled
postures) whose every joint moves at most its speed limit between samples; `free` lets the posture jump. Both are
upper bounds of what a posture strategy buys under this contact model (the cap binding at every instant, no joint
acceleration limits, the other robot bodies ignored), not a simulated result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc_mass.bounds.self_motion import self_motion, spread
from mpc_mass.human import HumanBody, Sensor, make_motion
from mpc_mass.model.reflected_mass import inverse_apparent_mass, reflected_mass_from_inverse
from mpc_mass.safety.iso15066 import max_relative_speed

STEP_S = 0.1  # s between time samples
POSTURES = 120  # postures spread along the self-motion


@dataclass(frozen=True)
class WalkBound:
    """The allowed speeds (m/s) of `postures` (K, nq; `theta` their joint angles, rad) at the sample `times_s` (T,),
    `speeds` (K, T), with the closest region per sample; `start` the index of the scenario's start posture, `path`
    the tracking path (T,)."""

    scenario: str
    robot: str
    rotor_inertia: bool
    times_s: np.ndarray
    postures: np.ndarray
    theta: np.ndarray
    speeds: np.ndarray
    regions: tuple[str, ...]
    start: int
    path: np.ndarray

    @property
    def start_mean(self) -> float:
        """Mean allowed speed (m/s) of the scenario's start posture held throughout."""
        return float(self.speeds[self.start].mean())

    @property
    def best_constant(self) -> int:
        """Index of the posture with the highest mean allowed speed when held throughout."""
        return int(np.argmax(self.speeds.mean(axis=1)))

    @property
    def constant_mean(self) -> float:
        """Mean allowed speed (m/s) of the best constant posture."""
        return float(self.speeds[self.best_constant].mean())

    @property
    def tracking_mean(self) -> float:
        """Mean allowed speed (m/s) along the best joint-speed-feasible posture path."""
        return float(self.speeds[self.path, np.arange(len(self.times_s))].mean())

    @property
    def free_mean(self) -> float:
        """Mean over the samples of the best posture's allowed speed (m/s), the posture free to jump."""
        return float(self.speeds.max(axis=0).mean())

    def summary(self) -> dict:
        """Return the means (m/s), the gains (%) and the regions' shares of the samples, for a record."""
        def pct(a: float, b: float) -> float:
            return 100.0 * (a / b - 1.0)

        names, counts = np.unique(np.array(self.regions), return_counts=True)
        return {"scenario": self.scenario, "robot": self.robot, "rotor_inertia": self.rotor_inertia,
                "samples": len(self.times_s), "postures": len(self.postures), "start_mean_m_s": self.start_mean,
                "constant_mean_m_s": self.constant_mean, "tracking_mean_m_s": self.tracking_mean,
                "free_mean_m_s": self.free_mean, "constant_vs_start_pct": pct(self.constant_mean, self.start_mean),
                "tracking_vs_constant_pct": pct(self.tracking_mean, self.constant_mean),
                "free_vs_constant_pct": pct(self.free_mean, self.constant_mean),
                "regions": {str(n): int(c) / len(self.regions) for n, c in zip(names, counts)}}


def person_seen_from(scenario, point: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
    """Return, at each time (s), the unit direction (world) from `point` (m, world) to the scenario's declared person
    (no latency, noise or dropouts) and the region of the closest capsule: (T, 3), T names."""
    spec = scenario.human
    sensor = Sensor(make_motion(spec.motion, **spec.params), HumanBody.adult(height=spec.height_m))
    seen = [sensor.perceived(float(t)).closest_to(np.array(point, dtype=float)) for t in times]
    return np.array([p.u for p in seen]), tuple(str(p.region) for p in seen)


def contact_of(scenario) -> str:
    """Return the contact type of the end-effector's limit: quasi-static where the scenario forces it, else
    transient (as the loop's `e_toward_human`)."""
    return "quasi_static" if scenario.safety.contact == "quasi_static" else "transient"


def logged_speeds(m_u: np.ndarray, regions, contact: str = "transient") -> np.ndarray:
    """Return per tick the allowed contact speed (m/s) at logged reflected masses `m_u` (kg) toward the logged
    `regions` (the bound's law at the episode's own masses)."""
    m_u, regions = np.asarray(m_u, dtype=float), np.asarray(regions, dtype=object)
    speeds = np.empty(len(m_u))
    for region in set(regions.tolist()):
        cols = regions == region
        speeds[cols] = max_relative_speed(str(region), m_u[cols], contact)
    return speeds


def logged_mean_speed(m_u: np.ndarray, regions, contact: str = "transient") -> float:
    """Return the mean over ticks of `logged_speeds` (m/s)."""
    return float(logged_speeds(m_u, regions, contact).mean())


def score_run(bound: WalkBound, run_dir, contact: str = "transient") -> list[dict]:
    """Return per formulation of a `mpc-mass compare` run of the bound's scenario its mean allowed speed at the
    end-effector (m/s; its log's `m_u_true`, the Khatib mass along the true u, and `region`), its lowest (m/s: the
    speed a constant limit would have to keep) and its share of the bound's room, 100 (speed − best constant) /
    (tracking − best constant) (%). ValueError for a run of another scenario, robot or duration, another
    definition, or a perceived person that is not the true one."""
    import json
    from pathlib import Path

    from mpc_mass.episode.logs import log_path, read_log

    run_dir = Path(run_dir)
    config = json.loads((run_dir / "config.json").read_text(encoding="utf-8"))
    scenario, human = config["scenario"], config["scenario"]["human"]
    if (scenario["name"], config["robot"]) != (bound.scenario, bound.robot):
        raise ValueError(f"{run_dir}: a run of {scenario['name']!r} on {config['robot']!r}, not of the bound's "
                         f"{bound.scenario!r} on {bound.robot!r}")
    if config["definition"] != "khatib" or human.get("latency_s") or human.get("noise_std_m") \
            or human.get("dropout_rate_hz"):
        raise ValueError(f"{run_dir}: the bound scores the Khatib mass of a perfectly perceived person; this run has "
                         f"definition {config['definition']!r} and latency/noise/dropouts {human.get('latency_s')}/"
                         f"{human.get('noise_std_m')}/{human.get('dropout_rate_hz')}")
    span = len(bound.times_s) * (bound.times_s[1] - bound.times_s[0]) if len(bound.times_s) > 1 else 0.0
    if abs(float(scenario["duration_s"]) - span) > 1e-6:
        raise ValueError(f"{run_dir}: a run of {scenario['duration_s']} s, the bound covers {span:g} s (give the bound "
                         "the run's duration)")
    room = bound.tracking_mean - bound.constant_mean
    rows = []
    for entry in config["formulations"]:
        log = read_log(log_path(run_dir / "logs", entry["name"]))
        speeds = logged_speeds(log["m_u_true"], log["region"], contact)
        speed = float(speeds.mean())
        rows.append({"formulation": entry["name"], "mean_speed_m_s": speed, "lowest_speed_m_s": float(speeds.min()),
                     "vs_constant_pct": 100.0 * (speed / bound.constant_mean - 1.0),
                     "share_of_room_pct": 100.0 * (speed - bound.constant_mean) / room if room > 0 else float("nan")})
    return rows


def with_hold_baselines(text: str, bound: WalkBound) -> str:
    """Return a hold scenario file's text with `[baselines] fixed_best_q_deg`: the walk bound's best constant
    posture (deg), the highest mean allowed speed at the end-effector over the declared motion."""
    from mpc_mass.bounds.posture_scan import replace_baselines

    return replace_baselines(text, [float(v) for v in np.degrees(bound.theta[bound.best_constant])], [
        f"fixed_best (`mpc-mass fixed-best {bound.scenario} --write`, mpc_mass.bounds.walk_bound): the constant",
        "posture of the held pose's self-motion with the highest mean allowed contact speed at the end-effector over",
        f"the declared motion, {bound.constant_mean:.4f} m/s (the start posture's: {bound.start_mean:.4f} m/s)"])


def best_path(speeds: np.ndarray, reachable: np.ndarray) -> np.ndarray:
    """Return the posture indices (T,) maximising the summed `speeds` (K, T) over paths whose consecutive indices
    i -> j have `reachable[i, j]` (any start)."""
    K, T = speeds.shape
    value, back = speeds[:, 0].copy(), np.zeros((T, K), dtype=int)
    for t in range(1, T):
        options = np.where(reachable, value[:, None], -np.inf)  # (from i, to j)
        back[t] = np.argmax(options, axis=0)
        value = options[back[t], np.arange(K)] + speeds[:, t]
    path = np.zeros(T, dtype=int)
    path[-1] = int(np.argmax(value))
    for t in range(T - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return path


def walk_bound(scenario, robot=None, step_s: float = STEP_S, postures: int = POSTURES) -> WalkBound:
    """Return the walk bound of a hold scenario (module doc): its pose's self-motion through the start posture, the
    person's declared motion (no perception latency, noise or randomisation) sampled every `step_s` s."""
    if scenario.task.kind != "hold":
        raise ValueError(f"scenario {scenario.name!r}: walk-bound needs a hold task, got {scenario.task.kind!r}")
    robot = robot or scenario.load_robot()
    target, q0 = scenario.task_and_start(robot)
    curve, closed = self_motion(robot, target, q0)
    theta = np.array([robot.angles(q) for q in curve])
    nearest = int(np.argmin(np.linalg.norm(theta - robot.angles(q0), axis=1)))  # the start posture itself
    keep = np.union1d(spread(curve, robot, postures, closed), [nearest])
    curve, theta = curve[keep], theta[keep]
    start = int(np.argmin(np.linalg.norm(theta - robot.angles(q0), axis=1)))
    times = np.arange(0.0, scenario.duration_s, step_s)
    U, regions = person_seen_from(scenario, target.translation, times)
    contact = contact_of(scenario)
    speeds = np.array([logged_speeds(reflected_mass_from_inverse(inverse_apparent_mass(robot, q), U, "khatib"),
                                     regions, contact) for q in curve])
    step = np.abs(theta[:, None, :] - theta[None, :, :])  # (from, to, joint)
    reachable = np.all(step <= robot.v_max * step_s + 1e-12, axis=2)
    rotor = bool(np.any(robot.model.armature > 0))
    path = best_path(speeds, reachable)
    return WalkBound(scenario.name, robot.name, rotor, times, curve, theta, speeds, regions, start, path)


__all__ = ["POSTURES", "STEP_S", "WalkBound", "best_path", "contact_of", "logged_mean_speed", "logged_speeds",
           "person_seen_from", "score_run", "walk_bound", "with_hold_baselines"]
