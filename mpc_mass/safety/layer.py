"""The ISO/TS 15066 safety layer of moving tasks: candidate contacts, their energy, the path-speed cap, the QP rows.

Candidate contacts (`contact_pairs`). Every robot body is paired with every human capsule: the tool point (the
end-effector frame's origin; the payload's own extent is not modelled) and, under arm perception, every link
capsule (`mpc_mass.model.link_capsules`). For a pair, the robot point is the body's point closest to the capsule's axis
(on the capsule surface for a link), the human point the closest point of the capsule's axis, and u the unit
vector robot point → human point. Per pair, world frame, SI:

* w = uᵀ J_p (nv,): J_p the robot point's translational Jacobian (LOCAL_WORLD_ALIGNED, the point fixed in its
  link), so that u·v_robot_point = w v;
* m_R = (w M⁻¹ wᵀ)⁻¹ (kg): the Khatib reflected mass of the point along u, with the payload if the model carries
  it (this layer always uses the Khatib definition, whatever the episode's `definition`);
* the region: the capsule's ISO region, or its back region when u points along the person's forward axis;
* μ = (1/m_H + 1/m_R)⁻¹ (kg), m_H the region's effective mass (`mpc_mass.safety.iso15066`);
* v_rel = u·(v_robot_point − v_human_point) (m/s): the human point's velocity is interpolated between the
  capsule's end-point velocities at the axis parameter of the closest point (the spin of the surface offset is
  ignored); only closing motion counts: E = ½ μ max(v_rel, 0)² (J);
* E_allowed = E_max(region, contact) + μ a_b Δd (J), Δd ≥ 0 the pair's distance beyond the body's closest pair.

Conservative choices, all stated here and in `scenarios/README.md`:

* every capsule of the human is a candidate contact, not only the closest one;
* the closest pair of each robot body gets no braking credit (Δd = 0), even when it is far away; farther pairs get
  the credit of braking at `braking_decel_m_s2` over their extra distance Δd only;
* the contact type defaults to quasi-static (a clamping contact: half the transient force);
* the cap aims at (1 − `margin`) of the allowed closing speed sqrt(2 E_allowed / μ), the QP rows at
  (1 − `qp_margin`);
* a point cloud has no regions: every pair gets the (m_H, E_max) of the region allowing the lowest closing speed
  at its m_R (the strictest region for that pair, a minimum over the ISO table).

Mechanisms (both on for path tasks by default, off for hold tasks):

* path-speed scaling (`speed_cap`): the predicted closing speed one tick ahead is affine in the next path speed,
  v_rel⁺ = w (N v + J⁺ ξ ṡ⁺) − u·v_h with J⁺ the pose task's damped pseudo-inverse and N = I − J⁺J (the task
  velocity becomes ṡ⁺ ξ, the null-space velocity stays); the cap is the largest ṡ⁺ keeping it within the allowed
  speed at every pair;
* the QP's energy rows (`qp_rows`): on the `rows` pairs with the least slack, one-sided,
  dt w a ≤ (1 − qp_margin) v_allowed + u·v_h − w v − dt u·(J̇_p v) (m/s), passed divided by dt
  (`mpc_mass.control.EnergyRows`). Where the human alone closes faster than allowed, (1 − qp_margin) v_allowed +
  u·v_h < 0 (a person walking into the arm), the row asks the robot point to retreat; it keeps that ordinary row
  whenever the robot can meet it in one tick, its largest deceleration along u within the torque limits and the
  QP's joint speed and range bounds (`Actuation.strongest_retreat`, exact over the torque box) being enough. Only
  where even that deceleration falls short does the row ask for it instead (`RETREAT_FRACTION` of it, room for the
  QP's margins): never for a retreat no torque gives (an infeasible QP), and never merely for braking the robot's
  own closing speed to 0 where it can do more (which would let a retreating robot stop retreating).
  Such a tick still counts as a violation against the true human when E exceeds E_allowed.

Point clouds (`cloud_capsules`): every cloud point is a candidate contact, a zero-radius human capsule moving with
the cloud's velocity (`mpc_mass.human.recordings`: its centroid's); its region is unknown, so each pair gets the
ISO region allowing the lowest closing speed at its own m_R (`strictest_region_data`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.human.perception import UNKNOWN_REGION
from mpc_mass.model.capsules import TINY, CapsuleSet, point_to_segments, segment_pairs
from mpc_mass.safety.iso15066 import CONTACT_TYPES, body_region, body_regions, max_transferred_energy

CONTACTS = CONTACT_TYPES
# The share of the robot point's deceleration capability (`Actuation.strongest_retreat`) a QP row asks for at most:
# below 1 so that the QP's own tightening of its bounds (`QPSettings.constraint_margin`) leaves the row feasible.
RETREAT_FRACTION = 0.9


@dataclass(frozen=True)
class SafetySettings:
    """A scenario's `[safety]`: which mechanisms run and their conservative margins (SI)."""

    speed_scaling: bool | None = None  # None: on for path tasks, off for hold tasks
    qp_rows: bool | None = None  # None: on for path tasks, off for hold tasks
    contact: str = "quasi_static"  # ISO/TS 15066 contact type of the limits: "quasi_static" or "transient"
    margin: float = 0.02  # the cap aims at (1 - margin) of the allowed closing speed
    qp_margin: float = 0.01  # the QP rows at (1 - qp_margin)
    rows: int = 4  # QP rows: the pairs with the least slack
    braking_decel_m_s2: float = 1.0  # a_b of the braking credit of farther pairs
    contact_range_m: float = math.inf  # pairs farther than this are not candidate contacts
    latency_margin: bool = False  # widen the pairs for the perception's age (`mpc_mass.safety.margin`)
    human_speed_max_m_s: float = 1.6  # v_h,max of the margin: ISO 13855's whole-body approach speed
    human_accel_max_m_s2: float = math.inf  # a_h,max of the margin: how fast the human's velocity can change

    def __post_init__(self):
        if self.contact not in CONTACTS:
            raise ValueError(f"contact: {self.contact!r} is not one of {list(CONTACTS)}")
        for name in ("margin", "qp_margin"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"{name}: must be in [0, 1), got {getattr(self, name)}")
        if isinstance(self.rows, bool) or not isinstance(self.rows, int) or self.rows < 1:
            raise ValueError(f"rows: must be an integer >= 1, got {self.rows!r}")
        if not self.braking_decel_m_s2 >= 0:
            raise ValueError(f"braking_decel_m_s2: must be >= 0, got {self.braking_decel_m_s2}")
        if not self.contact_range_m > 0:
            raise ValueError(f"contact_range_m: must be > 0, got {self.contact_range_m}")
        for name in ("human_speed_max_m_s", "human_accel_max_m_s2"):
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
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


@functools.lru_cache(maxsize=64)
def region_data(region: str, contact: str) -> tuple[float, float]:
    """Return (m_H kg, E_max J) of a region; an unknown region (a point cloud): the largest m_H, the smallest E_max.

    The allowed closing speed sqrt(2 E_max / μ), μ = (1/m_H + 1/m_R)⁻¹, falls as m_H grows and as E_max falls, so
    the table's largest m_H with its smallest E_max (not necessarily one region's) allows at most every region's
    speed, whatever m_R: the bound for callers that do not know m_R. `contact_pairs`, which knows it, gives an
    unknown-region pair the exact strictest region instead (`strictest_region_data`).
    """
    if region in body_regions():
        return body_region(region).effective_mass_kg, max_transferred_energy(region, contact)
    return (max(body_region(r).effective_mass_kg for r in body_regions()),
            min(max_transferred_energy(r, contact) for r in body_regions()))


@functools.lru_cache(maxsize=4)
def _table(contact: str) -> tuple[np.ndarray, np.ndarray]:
    """Return (m_H kg, E_max J) of every ISO region (R,), in the table's order."""
    names = body_regions()
    return (np.array([body_region(r).effective_mass_kg for r in names]),
            np.array([max_transferred_energy(r, contact) for r in names]))


def strictest_region_data(m_robot: np.ndarray, contact: str) -> tuple[np.ndarray, np.ndarray]:
    """Return per reflected mass m_R (P,) kg the (m_H kg, E_max J) (P,) of the ISO region allowing the lowest speed.

    v_allowed² = 2 E_max (1/m_H + 1/m_R) + 2 a_b Δd: the braking credit does not depend on the region, so the
    region minimising 2 E_max (1/m_H + 1/m_R) gives the lowest allowed speed and the highest E / E_allowed of all
    regions for any closing speed (the face up to m_R ≈ 25 kg, the lower legs above, for either contact type).
    """
    m_h, e_max = _table(contact)
    speed_sq = 2.0 * e_max[None, :] * (1.0 / m_h[None, :] + 1.0 / np.asarray(m_robot, float)[:, None])
    pick = np.argmin(speed_sq, axis=1)
    return m_h[pick], e_max[pick]


def cloud_capsules(points: np.ndarray) -> CapsuleSet:
    """Return a point cloud (N, 3) (m, world) as N zero-radius human capsules of unknown region (candidates)."""
    pts = np.array(points, dtype=float).reshape(-1, 3)
    n = len(pts)
    return CapsuleSet(tuple(range(n)), (UNKNOWN_REGION,) * n, pts, pts.copy(), np.zeros(n), (None,) * n)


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
                 links: CapsuleSet | None = None, link_frames: tuple[int, ...] = ()) -> RobotBodies:
    """Return the tool point (and the link capsules with their carrying frames); needs the tick's kinematics on data.

    `data` must hold forwardKinematics(q, v, 0), frame placements and computeJointJacobians.
    """
    frames = (ee_frame,) + tuple(link_frames)
    tool = CapsuleSet.points(data.oMf[ee_frame].translation[None, :].copy())
    if links is None:
        caps = tool
    else:
        caps = CapsuleSet(("tool",) + tuple(links.names), ("robot",) * (len(links) + 1),
                          np.vstack([tool.p0, links.p0]), np.vstack([tool.p1, links.p1]),
                          np.concatenate([[0.0], links.radius]), (None,) * (len(links) + 1))
    J = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames])
    acc = np.array([pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).vector
                    for f in frames])
    origin = np.array([data.oMf[f].translation for f in frames])
    return RobotBodies(caps, origin, J[:, :3], J[:, 3:], acc[:, :3], acc[:, 3:], np.einsum("bij,j->bi", J[:, 3:], v))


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
    e_max: np.ndarray  # (P,) J, the region's limit
    e_allowed: np.ndarray  # (P,) J, with the braking credit
    region: tuple[str, ...]
    v_rel: np.ndarray  # (P,) m/s, closing speed now

    @property
    def mu(self) -> np.ndarray:
        """Return the reduced masses (P,), kg."""
        return 1.0 / (1.0 / self.m_human + 1.0 / self.m_robot)

    @property
    def energy(self) -> np.ndarray:
        """Return E = ½ μ max(v_rel, 0)² (P,), J."""
        return 0.5 * self.mu * np.maximum(self.v_rel, 0.0) ** 2

    @property
    def allowed_speed(self) -> np.ndarray:
        """Return sqrt(2 E_allowed / μ) (P,), m/s."""
        return np.sqrt(2.0 * self.e_allowed / self.mu)

    def worst(self) -> int:
        """Return the index of the pair with the highest E / E_allowed (the closest pair on a tie at zero)."""
        ratio = self.energy / self.e_allowed
        if not np.any(ratio > 0):
            return int(np.argmin(self.d))
        return int(np.argmax(ratio))


def contact_pairs(bodies: RobotBodies, chol_M: np.ndarray, v: np.ndarray, human: CapsuleSet,
                  end_velocities: np.ndarray, settings: SafetySettings) -> Pairs:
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
    body, capsule = np.divmod(np.arange(n_b * n_k), n_k)
    s, t, dist = s.ravel(), t.ravel(), dist.ravel()
    p_axis = robot.p0[body] + s[:, None] * robot.axis[body]
    q_axis = human.p0[capsule] + t[:, None] * human.axis[capsule]
    w = q_axis - p_axis
    u = w / np.maximum(dist, TINY)[:, None]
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
    vh = (1.0 - t)[:, None] * end_velocities[capsule, 0] + t[:, None] * end_velocities[capsule, 1]
    behind = u @ human.forward > 0.0
    region = tuple(human.back_regions[k] if (b and human.back_regions[k] is not None) else human.regions[k]
                   for k, b in zip(capsule.tolist(), behind.tolist()))
    data = np.array([region_data(reg, settings.contact) for reg in region])
    m_human, e_max = data[:, 0], data[:, 1]
    unknown = np.array([reg not in body_regions() for reg in region])
    if np.any(unknown):  # a point cloud: per pair the region that is strictest at its m_R
        m_human[unknown], e_max[unknown] = strictest_region_data(m_robot[unknown], settings.contact)
    d_min = d.reshape(n_b, n_k).min(axis=1)[body]
    mu = 1.0 / (1.0 / m_human + 1.0 / m_robot)
    e_allowed = e_max + mu * settings.braking_decel_m_s2 * (d - d_min)
    keep = d <= settings.contact_range_m
    if not np.any(keep):
        keep = d == d.min()
    v_rel = W @ v - np.einsum("pj,pj->p", u, vh)
    sel = np.flatnonzero(keep)
    return Pairs(body[sel], capsule[sel], u[sel], d[sel], robot_point[sel], human_point[sel], vh[sel], W[sel],
                 np.einsum("pj,pj->p", u, drift)[sel], m_robot[sel], m_human[sel], e_max[sel], e_allowed[sel],
                 tuple(region[i] for i in sel), v_rel[sel])


def speed_cap(pairs: Pairs, J: np.ndarray, v: np.ndarray, tangent: np.ndarray, settings: SafetySettings,
              damping: float = 1e-3) -> float:
    """Return the largest path speed ṡ⁺ ≥ 0 (m/s, inf if none binds) keeping every pair's predicted closing speed
    within (1 − margin) of its allowed speed one tick ahead (see the module docstring)."""
    JJt = J @ J.T + damping**2 * np.eye(J.shape[0])
    task = J.T @ np.linalg.solve(JJt, tangent)  # J⁺ ξ, rad per m of path
    null = v - J.T @ np.linalg.solve(JJt, J @ v)  # N v
    vh_u = np.einsum("pj,pj->p", pairs.u, pairs.human_velocity)
    alpha = pairs.W @ null - vh_u
    beta = pairs.W @ task
    limit = (1.0 - settings.margin) * pairs.allowed_speed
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
        if np.any(np.abs(self.nle) > self.tau_max) or np.any(lo > 0.0) or np.any(hi < 0.0):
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
    """Return the energy rows on the `rows` pairs with the least slack (see the module docstring).

    Row i is w a ≤ h_i, h_i = (own_i − w v⁺(a = 0)) / dt the ordinary row (own_i the closing speed the human's
    motion leaves to the robot point, negative when the person alone closes too fast), kept whenever the robot can
    meet it: h_i ≥ r_i, r_i ≤ 0 the lowest w a it surely reaches this tick (`Actuation.strongest_retreat`),
    however hard the retreat it asks. Only where even r_i cannot meet it does the row ask for the most the robot
    can do instead, w a ≤ f r_i (f = `RETREAT_FRACTION`, room for the QP's margins). Without `actuation` the
    capability is unknown and the ordinary rows are returned.
    """
    limit = (1.0 - settings.qp_margin) * pairs.allowed_speed
    vh_u = np.einsum("pj,pj->p", pairs.u, pairs.human_velocity)
    robot_free = pairs.W @ v + dt * pairs.drift_u  # the robot point's closing speed one tick ahead with a = 0
    slack = limit - (robot_free - vh_u)
    pick = np.argsort(slack, kind="stable")[: settings.rows]
    own = limit + vh_u  # the closing speed the human's own motion leaves to the robot point
    h = (own[pick] - robot_free[pick]) / dt
    if actuation is not None:
        reach = actuation.strongest_retreat(pairs.W[pick])
        short = h < reach
        if np.any(short):  # the closed form may undervalue a row the acceleration box cuts: its exact optimum
            reach[short] = actuation.strongest_retreat(pairs.W[pick][short], exact=True)
        h = np.where(h >= reach, h, RETREAT_FRACTION * reach)
    return EnergyRowsBound(pairs.W[pick], h)


__all__ = ["CONTACTS", "RETREAT_FRACTION", "Actuation", "EnergyRowsBound", "Pairs", "RobotBodies", "SafetySettings",
           "cloud_capsules", "contact_pairs", "qp_rows", "region_data", "robot_bodies", "speed_cap",
           "strictest_region_data"]
