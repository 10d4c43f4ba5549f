"""Contact types from the environment's geometry, and each contact pair's ISO/TS 15066 limit.

A scenario declares its environment's rigid surfaces (a bench top, a wall) as axis-aligned boxes (`Surface`,
`[[surfaces]]` in the scenario file). A robot pushing a body part along u at a human point is a **clamping**
contact when a surface lies behind that point along u within the body part's thickness (the ray from the human
point along u meets a box within `thickness`; a capsule's thickness is its diameter), else a **free** one:

* free: transient limits (twice the quasi-static force and pressure, Table A.2 note c), reduced mass
  μ = (1/m_H + 1/m_R)⁻¹ (the body part recoils);
* clamping: quasi-static limits, μ = m_R (a clamped part cannot recoil: the robot's whole energy goes into it).

The permissible force is F = min(F_region, p_region · A) (N) where the robot body declares a contact area A (the
tool or payload: `[safety] tool_contact_area_cm2`; a link capsule is blunt, A = inf); E_max = F² / (2 K) (J) and the
allowed relative closing speed at contact is v_c = sqrt(2 E_max / μ) = F / sqrt(μ K) (m/s). A region the perception
does not know (a point cloud) gets, per pair, the region allowing the lowest v_c at its m_R, contact type and A.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mpc_mass.safety.iso15066 import body_region, body_regions, contact_factor

# How the contact type of a pair is chosen: from the scenario's surfaces, or forced for every pair.
CONTACT_MODES: tuple[str, ...] = ("geometry", "quasi_static", "transient")


@dataclass(frozen=True)
class Surface:
    """A rigid surface of the environment: an axis-aligned box (world frame, m)."""

    name: str
    center_m: tuple[float, float, float]
    half_extents_m: tuple[float, float, float]

    def __post_init__(self) -> None:
        for key in ("center_m", "half_extents_m"):
            value = np.asarray(getattr(self, key), float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"surface {self.name!r}: {key} must be 3 finite numbers, got {getattr(self, key)!r}")
        if min(self.half_extents_m) <= 0.0:
            raise ValueError(f"surface {self.name!r}: half_extents_m must be > 0, got {self.half_extents_m!r}")

    @functools.cached_property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the box's lower and upper corners (3,), m, world."""
        return (np.asarray(self.center_m) - np.asarray(self.half_extents_m),
                np.asarray(self.center_m) + np.asarray(self.half_extents_m))


def clamping(human_point: np.ndarray, u: np.ndarray, thickness: np.ndarray, surfaces: tuple[Surface, ...]
             ) -> np.ndarray:
    """Return per pair (P,) whether a surface lies behind the human point (P, 3) along u (P, 3) within thickness (P,).

    The segment x(s) = human_point + s u, 0 ≤ s ≤ thickness, is tested against each box by the slab method.
    """
    hit = np.zeros(len(human_point), dtype=bool)
    for surface in surfaces:
        lo, hi = surface.bounds
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (lo - human_point) / u, (hi - human_point) / u
        near, far = np.minimum(t0, t1), np.maximum(t0, t1)
        parallel = np.abs(u) < 1e-12  # the ray runs parallel to a slab: inside it or never
        inside = (human_point >= lo) & (human_point <= hi)
        near = np.where(parallel, np.where(inside, -np.inf, np.inf), near)
        far = np.where(parallel, np.where(inside, np.inf, -np.inf), far)
        enter, leave = near.max(axis=1), far.min(axis=1)
        hit |= (enter <= leave) & (leave >= 0.0) & (enter <= thickness)
    return hit


@functools.lru_cache(maxsize=1)
def _table() -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the ISO regions' names and (R,) arrays of m_H (kg), K (N/m), quasi-static F (N) and p (N/m²)."""
    names = body_regions()
    rows = [body_region(r) for r in names]
    return (names, np.array([r.effective_mass_kg for r in rows]),
            np.array([r.spring_constant_N_per_m for r in rows]),
            np.array([r.force_quasi_static_N for r in rows]),
            np.array([r.pressure_quasi_static_N_per_m2 for r in rows]))


@functools.lru_cache(maxsize=1)
def _lookup() -> dict[str, int]:
    """Return region name → its index in the ISO table."""
    return {name: i for i, name in enumerate(_table()[0])}


def region_index(regions: tuple[str, ...]) -> np.ndarray:
    """Return each region's index in the ISO table (P,), −1 for a region the perception does not know."""
    lookup = _lookup()
    return np.array([lookup.get(r, -1) for r in regions], dtype=int)


NO_BACK = -2  # `capsule_regions`' index of a capsule without a back region


@functools.lru_cache(maxsize=64)
def capsule_regions(regions: tuple[str, ...], back_regions: tuple[str | None, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Return per capsule (K,) the ISO table index of its region and of its back region (−1: a region the
    perception does not know; `NO_BACK`: none), read-only (a person's capsule set keeps its names every tick)."""
    lookup = _lookup()
    front = np.array([lookup.get(r, -1) for r in regions], dtype=int)
    back = np.array([NO_BACK if r is None else lookup.get(r, -1) for r in back_regions], dtype=int)
    for arr in (front, back):
        arr.setflags(write=False)
    return front, back


@dataclass(frozen=True, eq=False)
class PairLimits:
    """Per pair (P,): m_H (kg), E_max (J), μ (kg), the allowed relative closing speed at contact v_c (m/s), and the
    ISO region actually used (a point cloud's: the strictest at its m_R)."""

    m_human: np.ndarray
    e_max: np.ndarray
    mu: np.ndarray
    v_contact: np.ndarray
    region: tuple[str, ...]


def _limits(idx: np.ndarray, clamp: np.ndarray, m_robot: np.ndarray, area_m2: np.ndarray) -> tuple[np.ndarray, ...]:
    """Return (m_H, E_max, μ, v_c) (P,) for known region indices (P,) (see the module docstring)."""
    _, m_h_all, k_all, f_all, p_all = _table()
    factor = np.where(clamp, contact_factor("quasi_static"), contact_factor("transient"))
    with np.errstate(invalid="ignore"):
        force = factor * np.minimum(f_all[idx], p_all[idx] * area_m2)
    m_h = m_h_all[idx]
    e_max = force**2 / (2.0 * k_all[idx])
    mu = np.where(clamp, m_robot, 1.0 / (1.0 / m_h + 1.0 / m_robot))
    return m_h, e_max, mu, np.sqrt(2.0 * e_max / mu)


def pair_limits(regions: tuple[str, ...], clamp: np.ndarray, m_robot: np.ndarray, area_m2: np.ndarray
                ) -> PairLimits:
    """Return each pair's ISO limit from its region (P,), contact type (clamping (P,) bool), m_R (P,) kg and the
    robot body's contact area (P,) m² (inf: none declared)."""
    return pair_limits_at(region_index(regions), clamp, m_robot, area_m2)


def pair_limits_at(idx: np.ndarray, clamp: np.ndarray, m_robot: np.ndarray, area_m2: np.ndarray) -> PairLimits:
    """Return `pair_limits` for regions given by their ISO table index (P,) (−1: unknown, `region_index`)."""
    names = _table()[0]
    unknown = idx < 0
    if np.any(unknown):  # every region at once: the lowest v_c per pair
        n_r = len(names)
        cand = [_limits(np.full(int(unknown.sum()), r), clamp[unknown], m_robot[unknown], area_m2[unknown])[3]
                for r in range(n_r)]
        idx = idx.copy()
        idx[unknown] = np.argmin(np.stack(cand, axis=1), axis=1)
    m_h, e_max, mu, v_c = _limits(idx, clamp, m_robot, area_m2)
    return PairLimits(m_h, e_max, mu, v_c, tuple(names[i] for i in idx.tolist()))


__all__ = ["CONTACT_MODES", "NO_BACK", "PairLimits", "Surface", "capsule_regions", "clamping", "pair_limits",
           "pair_limits_at", "region_index"]
