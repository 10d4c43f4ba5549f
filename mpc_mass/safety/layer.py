"""The ISO/TS 15066 safety layer: candidate contacts, their limits, the path-speed cap, the QP rows.

Candidate contacts (`contact_pairs`): every robot body against every human capsule, whatever the perception
setting (perception says what the robot knows of the person, not which robot parts can touch): the tool (a sphere of
`tool_radius_m` about the end-effector frame's origin, the payload's declared extent; a point at 0; its contact area
may be declared) and every link capsule (`mpc_mass.model.link_capsules`). For a pair, the robot point is the
body's point closest to the capsule's axis (on the capsule or sphere surface), the human point the closest point of
the capsule's surface, and u the unit vector robot point → human point. Per pair, world frame, SI:

* w = uᵀ J_p (nv,): J_p the robot point's translational Jacobian (LOCAL_WORLD_ALIGNED, the point fixed in its
  link), so that the robot point's closing speed is v_robot = w v;
* m_R = (w M⁻¹ wᵀ)⁻¹ (kg): the Khatib reflected mass of the point along u, with the payload and the rotor inertia
  (`model.armature`) the model carries (this layer always uses the Khatib definition); with `robot_mass =
  "iso_constant"` instead ISO/TS 15066 Annex A's constant m_R = M/2 + m_L for every pair (`PairContext.iso_mass_kg`,
  `mpc_mass.safety.iso15066.iso_constant_mass`): v_c is then constant per region and contact type (the
  `iso_constant` baseline; the simulator scores its violations on pairs with the reflected mass);
* the region: the capsule's ISO region, or its back region when u points along the person's forward axis; the
  contact type (clamping against a declared surface, or free), E_max, μ and the allowed relative speed at contact
  v_c (`mpc_mass.safety.contact`);
* v_rel = u·(v_robot_point − v_human_point) (m/s): the human point's velocity is interpolated between the
  capsule's end-point velocities at the axis parameter of the closest point (the spin of the surface offset is
  ignored); only closing motion counts: E = ½ μ max(v_rel, 0)² (J), the energy a contact would transfer now;
* v_allowed (m/s): the largest robot closing speed from which the robot either stops before the person can reach
  it or touches within E_max (`mpc_mass.safety.ssm`): b, the braking deceleration, is `braking_fraction` of the
  largest deceleration of the point along u the torque limits give this tick (`Actuation.strongest_retreat`);
  with `clamped_approach = "free_contact"` a clamped pair holds the robot's own speed to its clamped v_c and the
  speed plus the person's approach to its free contact's v_c (`CLAMPED_APPROACHES`).

The binding pair is the one with the least slack v_allowed − v_robot (the closest one while nothing closes).

Mechanisms (both on for path tasks by default, off for hold tasks; hold tasks compute and log the pairs anyway):

* path-speed scaling (`speed_cap`): the robot point's closing speed one tick ahead is affine in the next path
  speed, v⁺ = w (N v + J⁺ ξ ṡ⁺) with J⁺ the pose task's damped pseudo-inverse and N = I − J⁺J (the task velocity
  becomes ṡ⁺ ξ, the null-space velocity stays); the cap is the largest ṡ⁺ keeping it within (1 − `margin`)
  v_allowed at every pair;
* the QP's rows (`qp_rows`): on the `rows` pairs with the least slack, one-sided,
  dt w a ≤ (1 − qp_margin) v_allowed − w v − dt u·(J̇_p v) (m/s), passed divided by dt
  (`mpc_mass.control.EnergyRows`). The ordinary row is kept whenever the robot can meet it in one tick (its largest
  deceleration along u within the torque limits and the QP's joint speed and range bounds,
  `Actuation.strongest_retreat`, exact over the torque box); where even that falls short the row asks for
  `RETREAT_FRACTION` of it (room for the QP's margins), never for a deceleration no torque gives.

Point clouds (`cloud_capsules`): every cloud point is a candidate contact, a zero-radius human capsule moving with
the cloud's velocity (`mpc_mass.human.recordings`: its centroid's); its region is unknown, so each pair gets the
ISO region allowing the lowest contact speed at its own m_R (`mpc_mass.safety.contact.pair_limits`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.human.perception import UNKNOWN_REGION
from mpc_mass.model.capsules import TINY, CapsuleSet, point_to_segments, segment_pairs
from mpc_mass.safety.contact import CONTACT_MODES, NO_BACK, Surface, capsule_regions, clamping, pair_limits_at
from mpc_mass.safety.ssm import allowed_closing_speed

CONTACTS = CONTACT_MODES
# The robot mass of the law: "reflected", the Khatib reflected mass of each pair's point along its u (the physics);
# "iso_constant", ISO/TS 15066 Annex A's constant robot model m_R = M/2 + m_L for every pair (`iso_constant_mass`).
ROBOT_MASSES = ("reflected", "iso_constant")
# What a clamped pair's limit holds: "added", the robot's closing speed plus the person's possible approach h(T)
# against the clamped v_c (every pair alike); "free_contact", the robot's own speed against the clamped v_c and the
# speed plus h(T) against the free contact's v_c (a part that closes toward the robot leaves the surface behind it).
CLAMPED_APPROACHES = ("added", "free_contact")
# The share of the robot point's deceleration capability (`Actuation.strongest_retreat`) a QP row asks for at most:
# below 1 so that the QP's own tightening of its bounds (`QPSettings.constraint_margin`) leaves the row feasible.
RETREAT_FRACTION = 0.9
# The clamping test's thickness of a body part the perception gives no radius (a point cloud's point), m.
CLOUD_THICKNESS_M = 0.10


@dataclass(frozen=True)
class SafetySettings:
    """A scenario's `[safety]`: which mechanisms run, the contact model and the speed-and-separation terms (SI)."""

    speed_scaling: bool | None = None  # None: on for path tasks, off for hold tasks
    qp_rows: bool | None = None  # None: on for path tasks, off for hold tasks
    contact: str = "geometry"  # contact type: from the scenario's surfaces, or forced "quasi_static" / "transient"
    margin: float = 0.02  # the cap aims at (1 - margin) of the allowed closing speed
    qp_margin: float = 0.01  # the QP rows at (1 - qp_margin)
    rows: int = 4  # QP rows: the pairs with the least slack
    braking_fraction: float = 0.5  # the share of the torque-limited deceleration along u the stop may count on
    braking_decel_m_s2: float = 1.0  # the deceleration assumed where the torque limits are not known (a planner)
    contact_range_m: float = math.inf  # pairs farther than this are not candidate contacts
    latency_margin: bool = True  # count the perception's age τ (the person moved since; `mpc_mass.safety.ssm`)
    human_speed_max_m_s: float = 1.6  # v_h,max: ISO 13855's whole-body approach speed
    human_accel_max_m_s2: float = 11.5  # a_h,max: a minimum-jerk reach of 0.5 m in 0.5 s (inf: v_h,max at once)
    distance_uncertainty_m: float | None = None  # Z; None: 3 sigma of the sensor's position noise
    tool_contact_area_cm2: float = math.inf  # the tool's (or payload's) contact area for the pressure limit
    tool_radius_m: float = 0.0  # the tool's (or payload's) extent: a sphere of this radius about the tool point
    contact_tolerance_m: float = 0.005  # a pair this close counts as in contact (the contact-violation count)
    # the m_R of the cap and rows: "reflected" (per pair) or "iso_constant" (M/2 + m_L for every pair, Annex A);
    # the violation counts always use the reflected mass (the simulator's true pairs)
    robot_mass: str = "reflected"
    clamped_approach: str = "added"  # CLAMPED_APPROACHES: whether a clamped pair's budget counts the person's approach

    def __post_init__(self):
        if self.contact not in CONTACTS:
            raise ValueError(f"contact: {self.contact!r} is not one of {list(CONTACTS)}")
        if self.robot_mass not in ROBOT_MASSES:
            raise ValueError(f"robot_mass: {self.robot_mass!r} is not one of {list(ROBOT_MASSES)}")
        if self.clamped_approach not in CLAMPED_APPROACHES:
            raise ValueError(f"clamped_approach: {self.clamped_approach!r} is not one of {list(CLAMPED_APPROACHES)}")
        for name in ("margin", "qp_margin"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name}: must be in [0, 1), got {getattr(self, name)}")
        if isinstance(self.rows, bool) or not isinstance(self.rows, int) or self.rows < 1:
            raise ValueError(f"rows: must be an integer >= 1, got {self.rows!r}")
        if not 0.0 <= self.braking_fraction <= 1.0:
            raise ValueError(f"braking_fraction: must be in [0, 1], got {self.braking_fraction}")
        for name in ("braking_decel_m_s2", "contact_tolerance_m", "tool_radius_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")
        if self.distance_uncertainty_m is not None and not self.distance_uncertainty_m >= 0:
            raise ValueError(f"distance_uncertainty_m: must be >= 0, got {self.distance_uncertainty_m}")
        for name in ("contact_range_m", "human_speed_max_m_s", "human_accel_max_m_s2", "tool_contact_area_cm2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")

    def resolved(self, task_kind: str) -> SafetySettings:
        """Return the settings with the defaults of a task kind filled in (on for "path", off for "hold")."""
        on = task_kind == "path"
        return SafetySettings(**{**self.__dict__,
                                 "speed_scaling": on if self.speed_scaling is None else self.speed_scaling,
                                 "qp_rows": on if self.qp_rows is None else self.qp_rows})


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Return the row-wise cross products of (P, 3) arrays (np.cross without its axis handling)."""
    out = np.empty(a.shape)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


@functools.lru_cache(maxsize=64)
def _all_pairs(n_bodies: int, n_capsules: int) -> tuple[np.ndarray, np.ndarray]:
    """Return the (body, capsule) indices (P,) of every pair, body-major, read-only."""
    body, capsule = np.divmod(np.arange(n_bodies * n_capsules), n_capsules)
    for arr in (body, capsule):
        arr.setflags(write=False)
    return body, capsule


def cloud_capsules(points: np.ndarray) -> CapsuleSet:
    """Return a point cloud (N, 3) (m, world) as N zero-radius human capsules of unknown region (candidates)."""
    pts = np.array(points, dtype=float).reshape(-1, 3)
    n = len(pts)
    return CapsuleSet(tuple(range(n)), (UNKNOWN_REGION,) * n, pts, pts.copy(), np.zeros(n), (None,) * n)


def perceived_candidates(human, cloud_velocity: np.ndarray) -> tuple[CapsuleSet, np.ndarray]:
    """Return the perceived person (a `PerceivedHuman`) as candidate capsules (world, m) and their (K, 2, 3) end
    velocities (m/s): its capsules with the sensor's end velocities, or a cloud's points as zero-radius capsules moving
    with the cloud at `cloud_velocity` (3,)."""
    if human.capsules is not None:
        return human.capsules, human.end_velocities
    capsules = cloud_capsules(human.points)
    return capsules, np.broadcast_to(cloud_velocity, (len(capsules), 2, 3))


@dataclass(frozen=True)
class RobotBodies:
    """The robot's candidate bodies at one tick: their world capsules (a point is a zero-length capsule), and per
    body the frame it moves with: its origin (3,), translational / angular Jacobians (3, nv) and a = 0 classical
    accelerations (3,), world axes."""

    capsules: CapsuleSet
    origin: np.ndarray  # (B, 3)
    J_lin: np.ndarray  # (B, 3, nv)
    J_ang: np.ndarray  # (B, 3, nv)
    acc_lin: np.ndarray  # (B, 3)
    acc_ang: np.ndarray  # (B, 3)
    omega: np.ndarray  # (B, 3)


def robot_bodies(model: pin.Model, data: pin.Data, v: np.ndarray, ee_frame: int,
                 links: CapsuleSet | None = None, link_frames: tuple[int, ...] = (),
                 tool_radius_m: float = 0.0) -> RobotBodies:
    """Return the tool (a sphere of `tool_radius_m` m about the tool point; a point at 0) and the link capsules with
    their carrying frames; needs the tick's kinematics on data.

    `data` must hold forwardKinematics(q, v, 0), frame placements and computeJointJacobians.
    """
    frames = (ee_frame,) + tuple(link_frames)
    J = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames])
    acc = np.array([pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).vector
                    for f in frames])
    origin = np.array([data.oMf[f].translation for f in frames])
    return bodies_of_frames(links, origin, J, acc, v, tool_radius_m)


def bodies_of_frames(links: CapsuleSet | None, origin: np.ndarray, J: np.ndarray, acc: np.ndarray, v: np.ndarray,
                     tool_radius_m: float = 0.0) -> RobotBodies:
    """Return the tool (about origin[0]) and the link capsules as `RobotBodies`, from their frames' world origins
    (B, 3), LOCAL_WORLD_ALIGNED Jacobians (B, 6, nv) and a = 0 classical accelerations (B, 6): the end-effector's
    frame first, then each link capsule's."""
    tool = origin[:1].copy()
    if links is None:
        caps = CapsuleSet.points(tool, tool_radius_m)
    else:
        caps = CapsuleSet(("tool",) + tuple(links.names), ("robot",) * (len(links) + 1),
                          np.vstack([tool, links.p0]), np.vstack([tool, links.p1]),
                          np.concatenate([[float(tool_radius_m)], links.radius]), (None,) * (len(links) + 1))
    return RobotBodies(caps, origin, J[:, :3], J[:, 3:], acc[:, :3], acc[:, 3:], np.einsum("bij,j->bi", J[:, 3:], v))


@dataclass(frozen=True)
class PairContext:
    """What the pairs' law needs besides the geometry: the environment's surfaces, what the robot can do this tick
    (None: `braking_decel_m_s2`), the perception's age τ (s), the robot's reaction time T (s), the distance
    uncertainty Z (m) and, for `robot_mass = "iso_constant"`, the constant robot mass M/2 + m_L (kg)."""

    surfaces: tuple[Surface, ...] = ()
    actuation: Actuation | None = None
    age_s: float = 0.0
    reaction_s: float = 1e-3
    uncertainty_m: float = 0.0
    iso_mass_kg: float | None = None


@dataclass(frozen=True, eq=False)
class Pairs:
    """Every (robot body, human capsule) candidate contact at one tick, as arrays over the P pairs (world, SI)."""

    body: np.ndarray  # (P,) robot body index (0: tool point)
    capsule: np.ndarray  # (P,) human capsule index
    u: np.ndarray  # (P, 3)
    d: np.ndarray  # (P,) surface distance, m
    robot_point: np.ndarray  # (P, 3) m
    human_point: np.ndarray  # (P, 3) m
    human_velocity: np.ndarray  # (P, 3) m/s
    W: np.ndarray  # (P, nv) uᵀ J_p
    drift_u: np.ndarray  # (P,) u·(J̇_p v), m/s²
    m_robot: np.ndarray  # (P,) kg
    m_human: np.ndarray  # (P,) kg
    mu: np.ndarray  # (P,) kg: m_R for a clamping pair, (1/m_H + 1/m_R)⁻¹ for a free one
    e_max: np.ndarray  # (P,) J, the region's limit for the pair's contact type
    clamping: np.ndarray  # (P,) bool
    v_contact: np.ndarray  # (P,) m/s, the allowed relative closing speed at contact, sqrt(2 E_max / μ)
    brake: np.ndarray  # (P,) m/s², the braking deceleration along u the stop counts on
    v_allowed: np.ndarray  # (P,) m/s, the allowed robot closing speed (`mpc_mass.safety.ssm`)
    v_stop: np.ndarray  # (P,) m/s, its stop-before-contact part (0: no stop possible)
    region: tuple[str, ...]
    v_rel: np.ndarray  # (P,) m/s, relative closing speed now (robot and person)
    v_robot: np.ndarray  # (P,) m/s, the robot point's own closing speed w v
    # (P,) m/s², ≤ 0: the lowest w a the robot surely reaches this tick, `Actuation.strongest_retreat`'s closed form
    # (None: the pairs were computed without the actuation)
    retreat: np.ndarray | None = None

    @functools.cached_property
    def energy(self) -> np.ndarray:
        """Return E = ½ μ max(v_rel, 0)² (P,), J."""
        return 0.5 * self.mu * np.maximum(self.v_rel, 0.0) ** 2

    @functools.cached_property
    def speed_ratio(self) -> np.ndarray:
        """Return max(v_robot, 0) / v_allowed (P,): above 1 the robot closes faster than the pair allows."""
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.maximum(self.v_robot, 0.0) / self.v_allowed
        return np.where(self.v_robot <= 0.0, 0.0, r)

    def binding(self) -> int:
        """Return the index of the pair with the least slack v_allowed − v_robot (the closest one if none closes)."""
        if not (self.v_robot > 0.0).any():
            return self.closest()
        return int(np.argmin(self.v_allowed - np.maximum(self.v_robot, 0.0)))

    def closest(self) -> int:
        """Return the index of the pair with the smallest surface distance."""
        return int(np.argmin(self.d))

    def in_contact_violations(self, tolerance_m: float) -> np.ndarray:
        """Return per pair (P,) whether it is in contact (d ≤ tolerance) with E > E_max (1e-6 relative)."""
        return (self.d <= tolerance_m) & (self.energy > self.e_max * (1.0 + 1e-6))

    def robot_share_exceeded(self) -> np.ndarray:
        """Return per pair (P,) whether the robot's own closing speed exceeds what the limit leaves it beside the
        person's closing speed now, v_c − max(−u·v_h, 0) (below that, an excess energy is the person's doing)."""
        person = np.maximum(-np.einsum("pj,pj->p", self.u, self.human_velocity), 0.0)
        return self.v_robot > np.maximum(self.v_contact - person, 0.0) * (1.0 + 1e-6)


def contact_pairs(bodies: RobotBodies, chol_M: np.ndarray, v: np.ndarray, human: CapsuleSet,
                  end_velocities: np.ndarray, settings: SafetySettings, context: PairContext = PairContext()
                  ) -> Pairs:
    """Return every candidate contact pair between the robot bodies and the human capsules (see the module doc).

    end_velocities: (K, 2, 3) world velocities (m/s) of each human capsule's end points p0, p1.
    """
    robot = bodies.capsules
    n_b, n_k = len(robot), len(human)
    if n_b == 1 and robot.axis_sq[0] <= TINY:
        t, dist = point_to_segments(robot.p0[0], human)
        s = np.zeros((1, n_k))
        t, dist = t[None, :], dist[None, :]
    else:
        s, t, dist2 = segment_pairs(robot, human)
        dist = np.sqrt(np.maximum(dist2, 0.0))
    body, capsule = _all_pairs(n_b, n_k)
    s, t, dist = s.ravel(), t.ravel(), dist.ravel()
    if math.isfinite(settings.contact_range_m):
        gap = dist - robot.radius[body] - human.radius[capsule]
        keep = gap <= settings.contact_range_m
        sel = np.flatnonzero(keep if keep.any() else gap == gap.min())
        body, capsule, s, t, dist = body[sel], capsule[sel], s[sel], t[sel], dist[sel]
    n_pairs = len(body)
    p_axis = robot.p0[body] + s[:, None] * robot.axis[body]
    q_axis = human.p0[capsule] + t[:, None] * human.axis[capsule]
    u = (q_axis - p_axis) / np.maximum(dist, TINY)[:, None]
    u[dist <= TINY] = np.array([1.0, 0.0, 0.0])  # axes meet: any direction (a deep penetration, never expected)
    d = dist - robot.radius[body] - human.radius[capsule]
    robot_point = p_axis + robot.radius[body][:, None] * u
    human_point = q_axis - human.radius[capsule][:, None] * u
    r = robot_point - bodies.origin[body]
    W = (np.einsum("pj,pjn->pn", u, bodies.J_lin[body])
         - np.einsum("pj,pjn->pn", _cross(u, r), bodies.J_ang[body]))
    om = bodies.omega[body]
    drift = bodies.acc_lin[body] + _cross(bodies.acc_ang[body], r) + _cross(om, _cross(om, r))
    Z = np.linalg.inv(chol_M) @ W.T  # L⁻¹ wᵀ: w M⁻¹ wᵀ = ‖L⁻¹ wᵀ‖² (one 7×7 inverse beats a solve per call)
    m_robot = 1.0 / np.maximum(np.einsum("np,np->p", Z, Z), 1e-12)
    if settings.robot_mass == "iso_constant":  # ISO/TS 15066 Annex A: one constant m_R for every pair
        if context.iso_mass_kg is None or not context.iso_mass_kg > 0:
            raise ValueError("robot_mass = 'iso_constant' needs PairContext.iso_mass_kg (M/2 + m_L, kg), got "
                             f"{context.iso_mass_kg!r}")
        m_robot = np.full(n_pairs, float(context.iso_mass_kg))
    vh = (1.0 - t)[:, None] * end_velocities[capsule, 0] + t[:, None] * end_velocities[capsule, 1]
    front, back = capsule_regions(human.regions, human.back_regions)
    back_k = back[capsule]
    region = np.where((u @ human.forward > 0.0) & (back_k != NO_BACK), back_k, front[capsule])
    if settings.contact == "geometry":
        thickness = np.where(human.radius[capsule] > 0.0, 2.0 * human.radius[capsule], CLOUD_THICKNESS_M)
        clamp = clamping(human_point, u, thickness, context.surfaces)
    else:
        clamp = np.full(n_pairs, settings.contact == "quasi_static")
    area = np.where(body == 0, settings.tool_contact_area_cm2 * 1e-4, np.inf)
    limits = pair_limits_at(region, clamp, m_robot, area)
    v_robot = W @ v
    retreat = None
    if context.actuation is not None:
        retreat = context.actuation.strongest_retreat(W)
        brake = (-settings.braking_fraction * retreat if settings.braking_fraction > 0
                 else np.zeros(n_pairs))  # no stop counted: nothing to brake with
    else:
        brake = np.full(n_pairs, settings.braking_decel_m_s2)
    closing_h = -np.einsum("pj,pj->p", u, vh)
    v_contact, robot_only = limits.v_contact, None
    if settings.clamped_approach == "free_contact" and np.any(clamp):  # the approach against the free contact's
        free = pair_limits_at(region, np.zeros(n_pairs, dtype=bool), m_robot, area)
        v_contact, robot_only = np.where(clamp, free.v_contact, limits.v_contact), np.where(clamp, limits.v_contact,
                                                                                             np.inf)
    v_allowed, _, v_stop = allowed_closing_speed(
        d, closing_h, v_contact, brake, reaction_s=context.reaction_s,
        age_s=context.age_s if settings.latency_margin else 0.0, uncertainty_m=context.uncertainty_m,
        human_speed_max=settings.human_speed_max_m_s, human_accel_max=settings.human_accel_max_m_s2,
        robot_only_limit=robot_only)
    # a robot point that cannot move along u (the base link: w = 0) has no closing speed to limit; the person
    # walking into it is the person's doing (its energy is still computed, with μ of an immovable body)
    immobile = np.linalg.norm(W, axis=1) < 1e-9
    v_allowed = np.where(immobile, np.inf, v_allowed)
    v_stop = np.where(immobile, np.inf, v_stop)
    return Pairs(body, capsule, u, d, robot_point, human_point, vh, W, np.einsum("pj,pj->p", u, drift), m_robot,
                 limits.m_human, limits.mu, limits.e_max, clamp, limits.v_contact, brake, v_allowed, v_stop,
                 limits.region, v_robot - np.einsum("pj,pj->p", u, vh), v_robot, retreat)


def closing_rates(pairs: Pairs, J: np.ndarray, v: np.ndarray, tangent: np.ndarray, damping: float = 1e-3
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Return (α, β) per pair (P,): the robot closing speed one tick ahead is α + β ṡ⁺ (m/s; β in m/s per m/s of
    path speed), α = w N v from the null-space velocity and β = w J⁺ ξ from the task (J, ξ: the task's rows)."""
    JJt = J @ J.T + damping**2 * np.eye(J.shape[0])
    task = J.T @ np.linalg.solve(JJt, tangent)  # J⁺ ξ, rad per m of path
    null = v - J.T @ np.linalg.solve(JJt, J @ v)  # N v
    return pairs.W @ null, pairs.W @ task


def speed_cap(pairs: Pairs, J: np.ndarray, v: np.ndarray, tangent: np.ndarray, settings: SafetySettings,
              damping: float = 1e-3) -> float:
    """Return the largest path speed ṡ⁺ ≥ 0 (m/s, inf if none binds) keeping every pair's robot closing speed
    one tick ahead within (1 − margin) of its allowed speed (see the module docstring)."""
    alpha, beta = closing_rates(pairs, J, v, tangent, damping)
    limit = (1.0 - settings.margin) * pairs.v_allowed
    binding = beta > 1e-12
    if not np.any(binding):
        return math.inf
    return float(max(0.0, np.min((limit[binding] - alpha[binding]) / beta[binding])))


@dataclass(frozen=True, eq=False)
class EnergyRowsBound:
    """The QP's one-sided energy rows of one tick: G_a a ≤ h (m/s²), G_a (r, nv), h (r,): the rows over dt."""

    G_a: np.ndarray
    h: np.ndarray


@dataclass(frozen=True, eq=False)
class Actuation:
    """What the robot can do at one tick: M (nv, nv) kg m², h = C v + g (nv,) N m, |τ| ≤ tau_max (nv,) N m, and the
    QP's acceleration box a_lo ≤ a ≤ a_hi (nv,) rad/s² (its joint speed and range limits; ±inf: none)."""

    M: np.ndarray
    nle: np.ndarray
    tau_max: np.ndarray
    a_lo: np.ndarray | None = None
    a_hi: np.ndarray | None = None

    def strongest_retreat(self, W: np.ndarray, exact: bool = False) -> np.ndarray:
        """Return per row w of W (r, nv) the lowest w a (m/s², ≤ 0) an acceleration within every limit surely gives.

        With a = M⁻¹ (τ − h) and c = M⁻¹ wᵀ (M symmetric), w a = c·τ − c·h is linear in τ, so over the box
        |τ_i| ≤ τ_max,i its minimum −c·h − Σ_i |c_i| τ_max,i is reached at the vertex τ* = −sign(c) τ_max: the
        exact largest deceleration of the robot point along u that the torque limits allow (no linear program
        needed). The acceleration box (joint speed and range) may cut a* = M⁻¹ (τ* − h) off; when a = 0 is
        feasible (|h| ≤ τ_max, a_lo ≤ 0 ≤ a_hi), every λ a*, 0 ≤ λ ≤ 1, has the torque h + λ (τ* − h) inside the
        torque box (a convex combination), and the largest λ keeping λ a* inside the acceleration box gives
        w (λ a*) = λ w a*: reachable, so a sound lower bound on the capability, exact when the box does not cut.
        `exact`: the rows the box cuts get the linear program's optimum instead, min w a over both boxes (HiGHS;
        a few ms, so only where a row needs it). Where a = 0 itself is not feasible no retreat is claimed (0).
        Any fraction f ∈ [0, 1] of the value is reachable too (f a, between 0 and a reachable a: convexity).
        """
        W = np.atleast_2d(W)
        nv = W.shape[1]
        lo = np.full(nv, -np.inf) if self.a_lo is None else np.asarray(self.a_lo, float)
        hi = np.full(nv, np.inf) if self.a_hi is None else np.asarray(self.a_hi, float)
        if (np.abs(self.nle) > self.tau_max).any() or (lo > 0.0).any() or (hi < 0.0).any():
            return np.zeros(len(W))
        C = np.linalg.solve(self.M, W.T).T  # (r, nv): rows c = M⁻¹ wᵀ
        A = np.linalg.solve(self.M, (-np.sign(C) * self.tau_max[None, :] - self.nle[None, :]).T).T  # a* per row
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(A > 0.0, hi[None, :] / A, np.where(A < 0.0, lo[None, :] / A, np.inf))
        lam = np.minimum(1.0, np.min(room, axis=1))
        reach = np.minimum(lam * np.einsum("rn,rn->r", W, A), 0.0)
        if exact:
            for i in np.flatnonzero(lam < 1.0):
                reach[i] = min(reach[i], self._linear_program(W[i], lo, hi))
        return reach

    def _linear_program(self, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
        """Return min w a over lo ≤ a ≤ hi and |M a + h| ≤ τ_max (m/s²); 0 if the solver does not finish."""
        from scipy.optimize import linprog

        A_ub = np.vstack([self.M, -self.M])
        b_ub = np.concatenate([self.tau_max - self.nle, self.tau_max + self.nle])
        bounds = [(None if not np.isfinite(a) else a, None if not np.isfinite(b) else b) for a, b in zip(lo, hi)]
        result = linprog(w, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
        return float(min(result.fun, 0.0)) if result.status == 0 else 0.0


def qp_rows(pairs: Pairs, v: np.ndarray, dt: float, settings: SafetySettings,
            actuation: Actuation | None = None) -> EnergyRowsBound:
    """Return the QP's rows on the `rows` pairs with the least slack (see the module docstring).

    Row i is w a ≤ h_i, h_i = ((1 − qp_margin) v_allowed,i − w v⁺(a = 0)) / dt the ordinary row, kept whenever the
    robot can meet it: h_i ≥ r_i, r_i ≤ 0 the lowest w a it surely reaches this tick
    (`Actuation.strongest_retreat`; the pairs' own `retreat` where they carry it, so they must have been computed
    with this `actuation`). Only where even r_i cannot meet it does the row ask for the most the robot can do
    instead, w a ≤ f r_i (f = `RETREAT_FRACTION`, room for the QP's margins). Without `actuation` the capability
    is unknown and the ordinary rows are returned.
    """
    limit = (1.0 - settings.qp_margin) * pairs.v_allowed
    robot_free = pairs.v_robot + dt * pairs.drift_u  # the robot point's closing speed one tick ahead with a = 0
    slack = limit - robot_free
    pick = np.argsort(slack, kind="stable")[: settings.rows]
    h = np.minimum((limit[pick] - robot_free[pick]) / dt, 1e9)  # an immobile pair's row (inf) never binds
    if actuation is not None:
        reach = (actuation.strongest_retreat(pairs.W[pick]) if pairs.retreat is None
                 else pairs.retreat[pick].copy())
        short = h < reach
        if np.any(short):  # the closed form may undervalue a row the acceleration box cuts: its exact optimum
            reach[short] = actuation.strongest_retreat(pairs.W[pick][short], exact=True)
        h = np.where(h >= reach, h, RETREAT_FRACTION * reach)
    return EnergyRowsBound(pairs.W[pick], h)


__all__ = ["CLAMPED_APPROACHES", "CLOUD_THICKNESS_M", "CONTACTS", "RETREAT_FRACTION", "ROBOT_MASSES", "Actuation",
           "EnergyRowsBound", "PairContext", "Pairs", "RobotBodies", "SafetySettings", "closing_rates",
           "cloud_capsules", "contact_pairs", "perceived_candidates", "qp_rows", "robot_bodies", "speed_cap"]
