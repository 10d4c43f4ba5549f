"""An independent recomputation of the safety layer's law, for the tests (nothing of `mpc_mass.safety` is used).

Geometry by coal (`coal.distance` between the robot's link capsules / tool point and the person's capsules, its
witness points), masses from Pinocchio's `crba` and frame Jacobians at the witness point, the ISO table read from
the data file, the clamping test by sampling points along the ray, and the speed-and-separation law by a
brute-force time march and bisection instead of the layer's closed form. The law itself is the one
`mpc_mass/safety/ssm.py` and `scenarios/README.md` state.
"""

from __future__ import annotations

import functools
import importlib.resources
import math
import tomllib

import coal
import numpy as np
import pinocchio as pin

H_FD = 1e-5  # s, central difference of the person's capsule end points


@functools.cache
def iso_table() -> dict[str, dict]:
    """Return region → its row of the data file (N, N/mm, kg, N/cm²)."""
    text = importlib.resources.files("mpc_mass").joinpath("data", "iso_ts_15066_body_regions.toml").read_text()
    return {r["name"]: r for r in tomllib.loads(text)["region"]}


def contact_speed(region: str, clamped: bool, m_r: float, area_m2: float = math.inf) -> tuple[float, float, float]:
    """Return (E_max J, μ kg, v_c m/s) of a region by hand: F = k min(F_qs, p_qs A), k = 1 clamping, 2 free."""
    r = iso_table()[region]
    k = 1.0 if clamped else 2.0
    force = k * min(r["force_quasi_static_N"], r["pressure_quasi_static_N_per_cm2"] * 1e4 * area_m2)
    e_max = force**2 / (2.0 * r["spring_constant_N_per_mm"] * 1000.0)
    mu = m_r if clamped else 1.0 / (1.0 / r["effective_mass_kg"] + 1.0 / m_r)
    return e_max, mu, math.sqrt(2.0 * e_max / mu)


def ray_hits_box(point: np.ndarray, u: np.ndarray, length: float, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Return whether a point of the segment point + s u, 0 ≤ s ≤ length, lies in the box (sampled every 0.1 mm)."""
    s = np.linspace(0.0, length, max(2, int(length / 1e-4) + 1))
    pts = point[None, :] + s[:, None] * u[None, :]
    return bool(np.any(np.all((pts >= lo - 1e-12) & (pts <= hi + 1e-12), axis=1)))


def allowed_speed_bruteforce(d: float, c0: float, v_c: float, b: float, *, T: float, tau: float, Z: float,
                             v_max: float, a_max: float) -> float:
    """Return the largest robot closing speed v the law allows, by bisection on a time march (5 000 steps).

    v is allowed when v + h(T) ≤ v_c (h the person's closing-speed bound), or when the robot — v for T, then
    braking at b — stops before the gap, which the person closes at h(t) from d − Z − (the person's motion in τ),
    reaches zero.
    """
    v_max = max(v_max, c0)

    def human_speed(t):  # t from the perception's instant
        return np.minimum(v_max, c0 + a_max * t) if math.isfinite(a_max) else np.where(t > 0, v_max, c0)

    pfl = max(v_c - float(human_speed(np.array(tau + T))), 0.0)

    def stops(v: float) -> bool:
        if b <= 0.0:
            return False
        t_stop = T + v / b
        t = np.linspace(0.0, tau + t_stop, 5001)  # the gap is checked on 5 000 steps (trapezoidal person)
        hs = human_speed(t)
        person = np.concatenate([[0.0], np.cumsum(0.5 * (hs[1:] + hs[:-1]) * np.diff(t))])
        tr = np.clip(t - tau, 0.0, None)
        robot = np.where(tr <= T, v * tr, v * T + v * (tr - T) - 0.5 * b * (tr - T) ** 2)
        robot = np.where(tr >= t_stop, v * T + v * v / (2 * b), robot)
        return bool(np.all(d - Z - person - robot > 0.0))

    if not stops(0.0):
        return pfl
    lo, hi = 0.0, 1.0
    while stops(hi) and hi < 1e4:
        lo, hi = hi, 2 * hi
    for _ in range(26):  # the bracket [lo, 2 lo] to 1.5e-8 of lo, far below the tests' tolerances
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stops(mid) else (lo, mid)
    return max(pfl, lo)


def point_jacobian(model, data, frame: int, point: np.ndarray) -> np.ndarray:
    """Return the translational Jacobian (3, nv) of a world point fixed in `frame`'s link, from Pinocchio."""
    J = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    r = point - data.oMf[frame].translation
    return J[:3] - pin.skew(r) @ J[3:]


def coal_pairs(robot_caps, human_caps) -> list[tuple[int, int, float, np.ndarray, np.ndarray]]:
    """Return (robot body, human capsule, surface distance m, robot witness, human witness) of every pair, by coal."""
    out = []
    robot_objs, human_objs = robot_caps.coal_objects, human_caps.coal_objects
    for i, (ga, ta) in enumerate(robot_objs):
        for k, (gb, tb) in enumerate(human_objs):
            req, res = coal.DistanceRequest(), coal.DistanceResult()
            dist = coal.distance(ga, ta, gb, tb, req, res)
            out.append((i, k, float(dist), np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())))
    return out
