"""ISO/TS 15066:2016 Annex A body-region limits, and what they mean for a robot's reflected mass.

The numbers live in one place, `mpc_mass/data/iso_ts_15066_body_regions.toml`
(with its provenance note; check them against your copy of the standard, now
ISO 10218-2:2025 Annex A, before any safety claim). They are converted to SI at
load time: the file's spring constants in N/mm become N/m here.

Formulas (Annex A), for a body region with permissible force F, effective
spring constant K and effective mass m_H, hit by a robot of reflected mass m_R:

* reduced mass            mu = (1/m_H + 1/m_R)^-1                 [kg]
* transferred energy      E  = F^2 / (2 K)                        [J]
* max relative speed      v  = F / sqrt(mu K) = sqrt(2 E / mu)    [m/s]

Transient contact allows twice the quasi-static force (Table A.2, note c).

Hands: published tables of maximum transferable energy print 0.49 J for
hands/fingers, but the formula gives (2 * 140 N)^2 / (2 * 75 000 N/m) = 0.52 J.
This module uses the formula (0.52 J), consistently with every other region,
whose published rounded energies (face 0.11 J, lower arms 1.3 J, upper arms
1.5 J, chest 1.6 J, abdomen 2.4 J, back 2.5 J) the formula reproduces.

ISO's own robot mass model is m_R = M/2 + m_L (`iso_constant_mass`; the
`iso_constant` baseline's, `SafetySettings.robot_mass`); this project otherwise
substitutes the configuration-dependent reflected mass along the contact
direction for m_R.
"""

from __future__ import annotations

import difflib
import functools
import importlib.resources
import tomllib
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

DATA_FILE = "iso_ts_15066_body_regions.toml"
CONTACT_TYPES: tuple[str, ...] = ("transient", "quasi_static")
_TRANSIENT_FACTOR = 2.0  # Table A.2, note c
_N_PER_MM_TO_N_PER_M = 1000.0


@dataclass(frozen=True)
class BodyRegion:
    """One ISO/TS 15066 body region, in SI units (N, N/m, kg)."""

    name: str
    force_quasi_static_N: float
    spring_constant_N_per_m: float
    effective_mass_kg: float
    pressure_quasi_static_N_per_m2: float = float("inf")  # the smallest of the region's body locations


@functools.lru_cache(maxsize=1)
def _load_regions() -> tuple[BodyRegion, ...]:
    """Return the body regions parsed from the package data file, in file order (SI units)."""
    text = importlib.resources.files("mpc_mass").joinpath("data", DATA_FILE).read_text(encoding="utf-8")
    table = tomllib.loads(text)
    return tuple(
        BodyRegion(
            name=str(r["name"]),
            force_quasi_static_N=float(r["force_quasi_static_N"]),
            spring_constant_N_per_m=float(r["spring_constant_N_per_mm"]) * _N_PER_MM_TO_N_PER_M,
            effective_mass_kg=float(r["effective_mass_kg"]),
            pressure_quasi_static_N_per_m2=float(r.get("pressure_quasi_static_N_per_cm2", float("inf"))) * 1e4,
        )
        for r in table["region"]
    )


@functools.lru_cache(maxsize=1)
def body_regions() -> tuple[str, ...]:
    """Return the body-region names, in the data file's order."""
    return tuple(r.name for r in _load_regions())


def body_region(name: str | BodyRegion) -> BodyRegion:
    """Return the `BodyRegion` (SI units: N, N/m, kg) called `name`; ValueError if unknown."""
    if isinstance(name, BodyRegion):
        return name
    for r in _load_regions():
        if r.name == name:
            return r
    valid = body_regions()
    close = difflib.get_close_matches(str(name), valid, n=3, cutoff=0.5)
    hint = f" Did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    raise ValueError(f"unknown body region {name!r}.{hint} Valid regions: {', '.join(valid)}")


def _check_contact(contact: str) -> str:
    """Return `contact` unchanged if it is a valid contact type; ValueError otherwise."""
    if contact not in CONTACT_TYPES:
        raise ValueError(f"unknown contact type {contact!r}; valid contact types: {', '.join(CONTACT_TYPES)}")
    return contact


def max_contact_force(region: str | BodyRegion, contact: str = "transient") -> float:
    """Return the maximum permissible contact force (N); transient = 2 x quasi-static."""
    f = body_region(region).force_quasi_static_N
    return _TRANSIENT_FACTOR * f if _check_contact(contact) == "transient" else f


def contact_factor(contact: str) -> float:
    """Return the factor of the quasi-static force and pressure limits a contact type allows (transient: 2)."""
    return _TRANSIENT_FACTOR if _check_contact(contact) == "transient" else 1.0


def _check_robot_mass(m_robot: float | npt.ArrayLike) -> np.ndarray:
    """Return `m_robot` as a float array; ValueError if any entry is NaN or <= 0 (inf is allowed)."""
    m = np.asarray(m_robot, dtype=float)
    if np.any(np.isnan(m)) or np.any(m <= 0.0):
        raise ValueError(f"robot reflected mass must be > 0 kg (inf allowed), got {m_robot!r}")
    return m


def _as_output(x: np.ndarray) -> float | np.ndarray:
    """Return a Python float for a 0-d array, the array otherwise."""
    return float(x) if x.ndim == 0 else x


def reduced_mass(m_robot: float | npt.ArrayLike, region: str | BodyRegion) -> float | np.ndarray:
    """Return the two-body reduced mass mu = (1/m_H + 1/m_R)^-1 (kg), vectorised over m_robot."""
    m_h = body_region(region).effective_mass_kg
    m_r = _check_robot_mass(m_robot)
    return _as_output(1.0 / (1.0 / m_h + 1.0 / m_r))


def max_transferred_energy(region: str | BodyRegion, contact: str = "transient") -> float:
    """Return the maximum transferable energy E = F^2 / (2K) (J)."""
    r = body_region(region)
    f = max_contact_force(r, contact)
    return f * f / (2.0 * r.spring_constant_N_per_m)


def max_relative_speed(
    region: str | BodyRegion, m_robot: float | npt.ArrayLike, contact: str = "transient"
) -> float | np.ndarray:
    """Return the maximum relative speed v = F / sqrt(mu K) (m/s), vectorised over m_robot."""
    r = body_region(region)
    f = max_contact_force(r, contact)
    mu = np.asarray(reduced_mass(m_robot, r), dtype=float)
    return _as_output(f / np.sqrt(mu * r.spring_constant_N_per_m))


def allowed_speed_table(m_robot: float) -> dict[str, float]:
    """Return region name -> maximum relative speed (m/s) at robot reflected mass m_robot (kg), transient contact."""
    if np.ndim(m_robot) != 0:
        raise ValueError(f"allowed_speed_table takes a scalar robot mass, got shape {np.shape(m_robot)}")
    return {name: float(max_relative_speed(name, m_robot, "transient")) for name in body_regions()}


__all__ = (
    "BodyRegion",
    "CONTACT_TYPES",
    "allowed_speed_table",
    "body_region",
    "body_regions",
    "contact_factor",
    "iso_constant_mass",
    "max_contact_force",
    "max_relative_speed",
    "max_transferred_energy",
    "reduced_mass",
)


def energy_limit(region: str, contact: str = "transient") -> float:
    """Return the transferable energy (J) of `region`; for an unknown region (a point cloud), the strictest one's."""
    if region in body_regions():
        return max_transferred_energy(region, contact)
    return min(max_transferred_energy(r, contact) for r in body_regions())


def iso_constant_mass(moving_mass_kg: float, payload_kg: float = 0.0) -> float:
    """Return ISO/TS 15066 Annex A's robot mass m_R = M/2 + m_L (kg): M the total mass of the robot's moving parts
    (kg; `Robot.moving_mass` without the payload: every body a joint carries, the fixed base excluded, rotor
    inertia not counted), m_L the effective payload (kg)."""
    if not (moving_mass_kg > 0 and payload_kg >= 0):
        raise ValueError(f"iso_constant_mass: M must be > 0 and m_L >= 0 kg, got {moving_mass_kg}, {payload_kg}")
    return 0.5 * float(moving_mass_kg) + float(payload_kg)

