"""The pair law of `mpc_mass.safety.layer.contact_pairs` as one compiled CasADi call per tick.

`contact_pairs` computes every (robot body, human capsule) pair's geometry, W, m_R, the torque-limited retreat,
the ISO limits and the speed-and-separation law with a few hundred small NumPy calls. `PairKernel` states the
same law once per pair as a CasADi SX expression (`_pair_law`), maps it over the human capsules and the robot
bodies, and compiles it to C (`mpc_mass.model.compile.maybe_compile`, cached on disk by expression hash), so a tick
pays one call. Same inputs (the bodies' Pinocchio kinematics, the person's capsules), same outputs (`Pairs`), same
formulas in the same order: tests compare both tick by tick on every shipped scenario (`tests/test_pair_kernel.py`).

What stays in NumPy (`contact_pairs`): point clouds (a region the perception does not know takes the strictest
region per pair) and robot models other than the simulator's, e.g. the planners' tool-point pairs.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np

from mpc_mass.model.buffered import BufferedCall
from mpc_mass.model.capsules import TINY, CapsuleSet
from mpc_mass.model.compile import maybe_compile
from mpc_mass.safety.contact import NO_BACK, _table, capsule_regions
from mpc_mass.safety.iso15066 import contact_factor
from mpc_mass.safety.layer import (
    CLOUD_THICKNESS_M,
    PairContext,
    Pairs,
    RobotBodies,
    SafetySettings,
    _all_pairs,
    contact_pairs,
)

# how the simulator evaluates the pair law: this module's compiled call, or `contact_pairs`' NumPy (the reference)
PAIR_LAWS = ("compiled", "numpy")

# the global scalars, in the order `_pair_law` reads them after the vectors
_SCALARS = ("contact_mode", "iso_mass", "use_iso_mass", "free_contact", "use_actuation", "retreat_ok",
            "braking_fraction", "braking_decel", "age_s", "reaction_s", "uncertainty_m", "v_h_max", "a_h_max")
_MODES = {"geometry": 0.0, "quasi_static": 1.0, "transient": 2.0}
_HUMAN_ROWS = 22  # p0, p1, radius, end velocities v0, v1, front and back (m_H, K, F, p), has a back region
# the output rows per pair, in order (W's nv rows after "human_velocity")
_OUT = ("u", 3), ("d", 1), ("robot_point", 3), ("human_point", 3), ("human_velocity", 3)
_OUT_TAIL = ("drift_u", "m_robot", "m_human", "mu", "e_max", "clamping", "v_contact", "brake", "v_allowed", "v_stop",
             "is_back", "v_rel", "v_robot", "retreat")


def _body_rows(nv: int) -> int:
    """Return the rows of one robot body's input column: p0, p1, radius, origin, J_linᵀ, J_angᵀ, a, α, ω, area."""
    return 10 + 6 * nv + 10


def _dot(a: ca.SX, b: ca.SX) -> ca.SX:
    """Return a·b of 3-vectors, summed left to right (as NumPy's small reductions)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    """Return a × b of 3-vectors (the components as `layer._cross`)."""
    return ca.vertcat(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _clip01(x: ca.SX) -> ca.SX:
    """Return x clipped to [0, 1]."""
    return ca.fmin(ca.fmax(x, 0.0), 1.0)


def _root(a2: ca.SX, a1: ca.SX, a0: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Return (the largest x ≥ 0 with a2 x² + a1 x + a0 ≤ 0, whether one exists) (`ssm._largest_root`)."""
    disc = ca.fmax(a1 * a1 - 4.0 * a2 * a0, 0.0)
    root = (-a1 + ca.sqrt(disc)) / (2.0 * a2)
    return ca.fmax(root, 0.0), a0 <= 0.0


def _clamping(point: ca.SX, u: ca.SX, thickness: ca.SX, lo: ca.SX, hi: ca.SX) -> ca.SX:
    """Return whether the segment point + s u, 0 ≤ s ≤ thickness, meets any box [lo_j, hi_j] (`contact.clamping`)."""
    hit = ca.SX(0)
    for j in range(lo.shape[1]):
        near, far = [], []
        for i in range(3):
            t0, t1 = (lo[i, j] - point[i]) / u[i], (hi[i, j] - point[i]) / u[i]
            parallel = ca.fabs(u[i]) < 1e-12
            inside = ca.logic_and(point[i] >= lo[i, j], point[i] <= hi[i, j])
            near.append(ca.if_else(parallel, ca.if_else(inside, -ca.inf, ca.inf), ca.fmin(t0, t1)))
            far.append(ca.if_else(parallel, ca.if_else(inside, ca.inf, -ca.inf), ca.fmax(t0, t1)))
        enter = ca.fmax(ca.fmax(near[0], near[1]), near[2])
        leave = ca.fmin(ca.fmin(far[0], far[1]), far[2])
        hit = ca.logic_or(hit, ca.logic_and(ca.logic_and(enter <= leave, leave >= 0.0), enter <= thickness))
    return hit


def _limits(clamp: ca.SX, F: ca.SX, p: ca.SX, K: ca.SX, m_h: ca.SX, m_r: ca.SX, area: ca.SX
            ) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Return (E_max J, μ kg, v_c m/s) of one pair (`contact._limits`)."""
    factor = ca.if_else(clamp, contact_factor("quasi_static"), contact_factor("transient"))
    force = factor * ca.fmin(F, p * area)
    e_max = force**2 / (2.0 * K)
    mu = ca.if_else(clamp, m_r, 1.0 / (1.0 / m_h + 1.0 / m_r))
    return e_max, mu, ca.sqrt(2.0 * e_max / mu)


def _stop_speed(d0, c, v_max, b, T, a_max, accel_finite: bool):
    """Return (the stop-before-contact speed, whether one exists) (`ssm.stop_speed`)."""
    b = ca.fmax(b, 1e-9)
    offset = (v_max - c) ** 2 / (2.0 * a_max) if accel_finite else 0.0
    v_cruise, ok_cruise = _root(1.0 / (2.0 * b), T + v_max / b, v_max * T - offset - d0)
    if not accel_finite:
        return v_cruise, ok_cruise
    v_ramp, ok_ramp = _root(1.0 / (2.0 * b) + a_max / (2.0 * b * b), T + (c + a_max * T) / b,
                            c * T + 0.5 * a_max * T * T - d0)
    t_star = (v_max - c) / a_max
    on_ramp = ca.logic_and(ok_ramp, T + v_ramp / b <= t_star)
    on_cruise = ca.logic_and(ok_cruise, T + v_cruise / b >= t_star)
    return ca.if_else(on_ramp, v_ramp, v_cruise), ca.logic_or(on_ramp, on_cruise)


def _pair_law(nv: int, n_surfaces: int, accel_finite: bool, parallel: float = 0.0) -> ca.Function:
    """Return the SX function (body column, human column, globals) → one pair's output column (module doc).

    `parallel` > 0 floors the axes' closest-point denominator at that share of |d1|² |d2|² (near-parallel axes
    then take nearly the same closest points as parallel ones): bounded derivatives for an optimiser. 0 is the exact
    law the loop uses."""
    body = ca.SX.sym("body", _body_rows(nv))
    human = ca.SX.sym("human", _HUMAN_ROWS)
    n_glob = 5 * nv + nv * nv + 3 + 6 * n_surfaces + len(_SCALARS)
    g = ca.SX.sym("glob", n_glob)
    rp0, rp1, rr, origin = body[0:3], body[3:6], body[6], body[7:10]
    Jt_lin = ca.reshape(body[10:10 + 3 * nv], nv, 3)  # J_linᵀ (nv, 3): the rows of J_lin, one after another
    Jt_ang = ca.reshape(body[10 + 3 * nv:10 + 6 * nv], nv, 3)
    k = 10 + 6 * nv
    acc_lin, acc_ang, omega, area = body[k:k + 3], body[k + 3:k + 6], body[k + 6:k + 9], body[k + 9]
    hp0, hp1, hr, hv0, hv1 = human[0:3], human[3:6], human[6], human[7:10], human[10:13]
    front, back, has_back = human[13:17], human[17:21], human[21]
    v = g[0:nv]
    Linv = ca.reshape(g[nv:nv + nv * nv], nv, nv)
    k = nv + nv * nv
    nle, tau, lo, hi = (g[k + i * nv:k + (i + 1) * nv] for i in range(4))
    k += 4 * nv
    forward = g[k:k + 3]
    k += 3
    s_lo = ca.reshape(g[k:k + 3 * n_surfaces], 3, n_surfaces)
    s_hi = ca.reshape(g[k + 3 * n_surfaces:k + 6 * n_surfaces], 3, n_surfaces)
    sc = dict(zip(_SCALARS, ca.vertsplit(g[k + 6 * n_surfaces:], 1)))

    # closest points of the two axes (`capsules.segment_pairs`, Ericson 5.1.9)
    d1, d2 = rp1 - rp0, hp1 - hp0
    aa, ee = _dot(d1, d1), _dot(d2, d2)
    inv_a, inv_e = ca.if_else(aa > TINY, 1.0 / aa, 0.0), ca.if_else(ee > TINY, 1.0 / ee, 0.0)
    bb = _dot(d1, d2)
    c = _dot(d1, rp0) - _dot(d1, hp0)
    f = _dot(rp0, d2) - _dot(d2, hp0)
    floor = 1e-18 if parallel == 0.0 else parallel * aa * ee + 1e-18
    s = _clip01((bb * f - c * ee) / ca.fmax(aa * ee - bb * bb, floor))
    t = _clip01((bb * s + f) * inv_e)
    s = _clip01((bb * t - c) * inv_a)
    pq2 = _dot(rp0, rp0) + _dot(hp0, hp0) - 2.0 * _dot(rp0, hp0)
    dist = ca.sqrt(ca.fmax(pq2 + s * (s * aa + 2.0 * (c - t * bb)) + t * (t * ee - 2.0 * f), 0.0))
    p_axis, q_axis = rp0 + s * d1, hp0 + t * d2
    u = ca.if_else(dist <= TINY, ca.DM([1.0, 0.0, 0.0]), (q_axis - p_axis) / ca.fmax(dist, TINY))
    d = dist - rr - hr
    robot_point, human_point = p_axis + rr * u, q_axis - hr * u
    r = robot_point - origin
    W = ca.mtimes(Jt_lin, u) - ca.mtimes(Jt_ang, _cross(u, r))
    drift = acc_lin + _cross(acc_ang, r) + _cross(omega, _cross(omega, r))
    Z = ca.mtimes(Linv, W)  # L⁻¹ wᵀ
    m_reflected = 1.0 / ca.fmax(ca.sumsqr(Z), 1e-12)
    m_r = ca.if_else(sc["use_iso_mass"], sc["iso_mass"], m_reflected)
    vh = (1.0 - t) * hv0 + t * hv1
    is_back = ca.logic_and(_dot(u, forward) > 0.0, has_back)
    m_h, K, F, p = (ca.if_else(is_back, back[i], front[i]) for i in range(4))
    thickness = ca.if_else(hr > 0.0, 2.0 * hr, CLOUD_THICKNESS_M)
    geometric = _clamping(human_point, u, thickness, s_lo, s_hi) if n_surfaces else ca.SX(0)
    mode = sc["contact_mode"]
    clamp = ca.if_else(mode == 0.0, geometric, mode == 1.0)
    e_max, mu, v_c = _limits(clamp, F, p, K, m_h, m_r, area)
    v_robot = ca.dot(W, v)
    # the torque-limited retreat (`Actuation.strongest_retreat`, its closed form)
    C = ca.mtimes(Linv.T, Z)  # M⁻¹ wᵀ
    A = ca.mtimes(Linv.T, ca.mtimes(Linv, -ca.sign(C) * tau - nle))
    room = ca.if_else(A > 0.0, hi / A, ca.if_else(A < 0.0, lo / A, ca.inf))
    lam = ca.fmin(1.0, ca.mmin(room))
    reach = ca.if_else(sc["retreat_ok"], ca.fmin(lam * ca.dot(W, A), 0.0), 0.0)
    retreat = ca.if_else(sc["braking_fraction"] > 0.0, -sc["braking_fraction"] * reach, 0.0)
    brake = ca.if_else(sc["use_actuation"], retreat, sc["braking_decel"])
    closing_h = -_dot(u, vh)
    free_v_c = _limits(ca.SX(0), F, p, K, m_h, m_r, area)[2]
    clamped_free = ca.logic_and(sc["free_contact"], clamp)
    v_contact = ca.if_else(clamped_free, free_v_c, v_c)
    robot_only = ca.if_else(clamped_free, v_c, ca.inf)
    # speed and separation (`ssm.allowed_closing_speed`)
    a_max, T, age = sc["a_h_max"], sc["reaction_s"], sc["age_s"]
    c0 = ca.fmax(closing_h, 0.0)
    v_max = ca.fmax(sc["v_h_max"], c0)
    if accel_finite:
        c_now = ca.fmax(c0, ca.fmin(v_max, c0 + a_max * age))
        t_star = (v_max - c0) / a_max
        covered = ca.if_else(age <= t_star, c0 * age + 0.5 * a_max * age * age,
                             v_max * age - (v_max - c0) ** 2 / (2.0 * a_max))
        h_T = ca.fmin(v_max, c_now + a_max * T)
    else:
        c_now, covered, h_T = c0, v_max * age, v_max
    d0 = d - sc["uncertainty_m"] - covered
    pfl = ca.fmin(ca.fmax(v_contact - h_T, 0.0), robot_only)
    stop, stop_ok = _stop_speed(d0, c_now, v_max, brake, T, a_max, accel_finite)
    stop = ca.if_else(ca.logic_and(stop_ok, brake > 0.0), stop, 0.0)
    v_allowed = ca.fmax(pfl, stop)
    immobile = ca.norm_2(W) < 1e-9
    out = ca.vertcat(u, d, robot_point, human_point, vh, W, _dot(u, drift), m_r, m_h, mu, e_max, clamp,
                     v_c, brake, ca.if_else(immobile, ca.inf, v_allowed), ca.if_else(immobile, ca.inf, stop),
                     is_back, v_robot - _dot(u, vh), v_robot, reach)
    return ca.Function("pair_law", [body, human, g], [out])


@functools.lru_cache(maxsize=16)
def _compiled(nv: int, n_bodies: int, n_capsules: int, n_surfaces: int, accel_finite: bool) -> ca.Function:
    """Return the pair law mapped over n_capsules then n_bodies (body-major columns), compiled once (disk cache)."""
    per_body = _pair_law(nv, n_surfaces, accel_finite).map(n_capsules)  # MX calls: the pair law is coded once
    body = ca.MX.sym("body", _body_rows(nv))
    human = ca.MX.sym("human", _HUMAN_ROWS, n_capsules)
    g = ca.MX.sym("glob", per_body.size1_in(2))
    outer = ca.Function("pairs_of_body", [body, human, g], [per_body(body, human, g)]).map(n_bodies)
    name = f"pair_kernel_{nv}_{n_bodies}x{n_capsules}_s{n_surfaces}{'' if accel_finite else '_inf'}"
    bodies = ca.MX.sym("bodies", _body_rows(nv), n_bodies)
    humans = ca.MX.sym("humans", _HUMAN_ROWS, n_capsules)
    return maybe_compile(ca.Function(name, [bodies, humans, g], [outer(bodies, humans, g)]))


@functools.lru_cache(maxsize=64)
def _human_params(regions: tuple[str, ...], back_regions: tuple[str | None, ...]) -> np.ndarray | None:
    """Return per capsule (K, 9) its front and back (m_H, K, F, p) and whether it has a back region; None when a
    region is unknown to the ISO table (the NumPy law then picks the strictest region per pair)."""
    front, back = capsule_regions(regions, back_regions)
    if np.any(front < 0) or np.any(back == -1):
        return None
    _, m_h, k, f, p = _table()
    cols = [np.stack([m_h[i], k[i], f[i], p[i]], axis=1) for i in (front, np.where(back == NO_BACK, 0, back))]
    return np.concatenate(cols + [(back != NO_BACK).astype(float)[:, None]], axis=1)


@functools.lru_cache(maxsize=64)
def _packed_surfaces(surfaces: tuple) -> np.ndarray:
    """Return the surfaces' lower corners then upper corners (6 S,), m, world."""
    if not surfaces:
        return np.zeros(0)
    return np.concatenate([np.concatenate([s.bounds[0] for s in surfaces]),
                           np.concatenate([s.bounds[1] for s in surfaces])])


class PairKernel:
    """`contact_pairs` through the compiled pair law, for one safety setting and one scenario's surfaces; a human the
    kernel does not take (`supports`: a point cloud) goes to `contact_pairs` itself."""

    def __init__(self, settings: SafetySettings) -> None:
        self.settings = settings
        self._calls: dict[tuple, BufferedCall] = {}  # one buffer per body and capsule count, this instance's own
        self._regions: dict[bytes, tuple[str, ...]] = {}  # the pairs' region names by their table indices
        self._accel_finite = math.isfinite(settings.human_accel_max_m_s2)

    def supports(self, human: CapsuleSet) -> bool:
        """Return whether the kernel can take these human capsules (every region known to the ISO table)."""
        return _human_params(human.regions, human.back_regions) is not None

    def __call__(self, bodies: RobotBodies, chol_M: np.ndarray, v: np.ndarray, human: CapsuleSet,
                 end_velocities: np.ndarray, context: PairContext, chol_inv: np.ndarray | None = None) -> Pairs:
        """Return `contact_pairs(bodies, chol_M, v, human, end_velocities, settings, context)` (module doc);
        `chol_inv`: chol_M⁻¹ when the caller has it (else computed here)."""
        st, robot = self.settings, bodies.capsules
        if not self.supports(human):
            return contact_pairs(bodies, chol_M, v, human, end_velocities, st, context)
        n_b, n_k, nv = len(robot), len(human), len(v)
        area = np.full(n_b, np.inf)
        area[0] = st.tool_contact_area_cm2 * 1e-4
        body_in = np.concatenate([robot.p0, robot.p1, robot.radius[:, None], bodies.origin,
                                  bodies.J_lin.reshape(n_b, -1), bodies.J_ang.reshape(n_b, -1), bodies.acc_lin,
                                  bodies.acc_ang, bodies.omega, area[:, None]], axis=1)
        human_in = np.concatenate([human.p0, human.p1, human.radius[:, None], end_velocities.reshape(n_k, 6),
                                   _human_params(human.regions, human.back_regions)], axis=1)
        act = context.actuation
        if act is not None:
            lo = np.full(nv, -np.inf) if act.a_lo is None else np.asarray(act.a_lo, float)
            hi = np.full(nv, np.inf) if act.a_hi is None else np.asarray(act.a_hi, float)
            ok = not ((np.abs(act.nle) > act.tau_max).any() or (lo > 0.0).any() or (hi < 0.0).any())
            vectors = [act.nle, act.tau_max, lo, hi]
        else:
            ok, vectors = False, [np.zeros(nv)] * 4
        iso = st.robot_mass == "iso_constant"
        if iso and (context.iso_mass_kg is None or not context.iso_mass_kg > 0):
            raise ValueError("robot_mass = 'iso_constant' needs PairContext.iso_mass_kg (M/2 + m_L, kg), got "
                             f"{context.iso_mass_kg!r}")
        scalars = [_MODES[st.contact], context.iso_mass_kg if iso else 0.0, float(iso),
                   float(st.clamped_approach == "free_contact"), float(act is not None), float(ok),
                   st.braking_fraction, st.braking_decel_m_s2, context.age_s if st.latency_margin else 0.0,
                   context.reaction_s, context.uncertainty_m, st.human_speed_max_m_s,
                   st.human_accel_max_m_s2 if self._accel_finite else 0.0]
        surfaces = _packed_surfaces(context.surfaces)
        chol_inv = np.linalg.inv(chol_M) if chol_inv is None else chol_inv
        glob = np.concatenate([v, chol_inv.ravel(order="F"), *vectors, human.forward, surfaces, scalars])
        n_s = len(surfaces) // 6
        key = (nv, n_b, n_k, n_s, self._accel_finite)
        if key not in self._calls:
            self._calls[key] = BufferedCall(_compiled(*key))
        out = self._calls[key](body_in.T, human_in.T, glob)[0]
        return _unpack(out, n_b, n_k, nv, human, st.contact_range_m, self._regions, act is not None)


def _unpack(out: np.ndarray, n_b: int, n_k: int, nv: int, human: CapsuleSet, contact_range_m: float,
            region_names: dict[bytes, tuple[str, ...]], actuated: bool) -> Pairs:
    """Return the kernel's output rows (rows, P) as `Pairs`, keeping the pairs within `contact_range_m` (the
    retreat only when the actuation was given)."""
    body, capsule = _all_pairs(n_b, n_k)
    if math.isfinite(contact_range_m):
        gap = out[3]
        keep = gap <= contact_range_m
        sel = np.flatnonzero(keep if keep.any() else gap == gap.min())
        body, capsule, out = body[sel], capsule[sel], out[:, sel]
    rows, i = {}, 0
    for name, n in _OUT:
        rows[name] = out[i:i + n].T if n > 1 else out[i]
        i += n
    W = out[i:i + nv].T
    i += nv
    for name in _OUT_TAIL:
        rows[name] = out[i]
        i += 1
    front, back = capsule_regions(human.regions, human.back_regions)
    idx = np.where(rows.pop("is_back") > 0.0, back[capsule], front[capsule])
    key = idx.tobytes()
    if key not in region_names:  # a person's pairs keep their regions over many ticks
        names = _table()[0]
        region_names[key] = tuple(names[j] for j in idx.tolist())
    clamp = rows.pop("clamping") > 0.0
    return Pairs(body, capsule, rows["u"], rows["d"], rows["robot_point"], rows["human_point"],
                 rows["human_velocity"], W, rows["drift_u"], rows["m_robot"], rows["m_human"], rows["mu"],
                 rows["e_max"], clamp, rows["v_contact"], rows["brake"], rows["v_allowed"], rows["v_stop"],
                 region_names[key], rows["v_rel"], rows["v_robot"], rows["retreat"] if actuated else None)


def pair_law(settings: SafetySettings, law: str = "compiled"):
    """Return the callable (bodies, chol_M, v, human, end_velocities, context[, chol_inv]) → `Pairs` of a
    `PAIR_LAWS` name."""
    if law not in PAIR_LAWS:
        raise ValueError(f"pair_law: {law!r} is not one of {list(PAIR_LAWS)}")
    if law == "compiled":
        return PairKernel(settings)
    return functools.partial(_numpy_law, settings)


def _numpy_law(settings: SafetySettings, bodies: RobotBodies, chol_M: np.ndarray, v: np.ndarray, human: CapsuleSet,
               end_velocities: np.ndarray, context: PairContext, chol_inv: np.ndarray | None = None) -> Pairs:
    """Return `contact_pairs` with the settings first (the `pair_law` "numpy" callable; `chol_inv` unused)."""
    return contact_pairs(bodies, chol_M, v, human, end_velocities, settings, context)


__all__ = ["PAIR_LAWS", "PairKernel", "pair_law"]
