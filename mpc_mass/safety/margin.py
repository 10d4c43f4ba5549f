"""The latency margin of the safety layer: contact pairs widened for what a late (or held) frame can hide.

In the spirit of ISO/TS 15066's speed-and-separation formula (5.5.4: the human's contribution is the human's speed
times the time the system needs to react), the perceived human is treated as τ old (`perception_age`):

    τ = latency_s + (dropout_max_s if dropouts are on) + one control tick (the QP's torque acts one tick later).

Within τ every point of the human moves at most δ = v_h,max τ, v_h,max = `human_speed_max_m_s` (default 1.6 m/s,
ISO 13855:2010's approach speed K of the whole body; 2.0 m/s is its K for the hand and arm). Each perceived pair is
widened (`widen_pairs`), and the path-speed cap and the QP rows then run on the widened pairs unchanged:

* distance and braking credit: a pair's true distance lies in [d − δ, d + δ] (a capsule whose end points moved at
  most δ stays within δ of where it was, and the distance to a set is 1-Lipschitz), so the distance beyond the
  body's closest pair, Δd, is at least Δd − 2δ; the credit is μ a_b max(Δd − 2δ, 0); the logged d is d − δ;
* region: the human may have turned, so each capsule gets the strictest of its front and back regions (the lower
  E_max, the higher m_H); a cloud point keeps its pair's region data, already the strictest of the whole table;
* the human's closing speed: the perceived velocity is τ old. The true closing speed −u·v_h is at most v_h,max
  (the speed bound) and at most −u·v_h,perceived + a_h,max τ (`human_accel_max_m_s2`, the bound on how much the
  human's velocity changes per second; default inf: the speed bound alone). The pair's human velocity is
  replaced by one whose closing component is the smaller of the two bounds (never less than the perceived one).

With the speed bound alone (a_h,max = inf) the human's closing speed counts as v_h,max: where the allowed closing
speed sqrt(2 E_allowed / μ) is below v_h,max (0.72 m/s for a hand against a 2 kg m_R, quasi-static), the cap is 0
and the path stops, as ISO's protective stop would. A finite a_h,max lets the path move; it is an assumption about
the person that the scenario's motion must satisfy (the tests check it on theirs).

What this does not bound: the direction u of a pair is the perceived one, so the robot point's speed along the
true direction and m_R along it are taken along u (exact when the human point moved along u, first order in
δ / distance otherwise).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.safety.iso15066 import body_regions
from mpc_mass.safety.layer import Pairs, SafetySettings, region_data


def perception_age(latency_s: float, dropout_rate_hz: float, dropout_max_s: float, dt: float) -> float:
    """Return τ (s): how old the perceived human can be when the torque it shaped acts (module docstring)."""
    held = dropout_max_s if dropout_rate_hz > 0.0 else 0.0
    return float(latency_s + held + dt)


def human_closing_bound(perceived_closing: np.ndarray, tau: float, settings: SafetySettings) -> np.ndarray:
    """Return the bound (P,) m/s on the true human's closing speed −u·v_h, given the perceived one (P,) τ s old."""
    bound = np.minimum(settings.human_speed_max_m_s, perceived_closing + settings.human_accel_max_m_s2 * tau)
    return np.maximum(bound, perceived_closing)


def widen_pairs(pairs: Pairs, human: CapsuleSet, tau: float, settings: SafetySettings) -> Pairs:
    """Return the pairs widened for a human perceived τ s ago (module docstring); world frame, SI."""
    delta = settings.human_speed_max_m_s * tau
    region, m_human, e_max = [], np.empty(len(pairs.d)), np.empty(len(pairs.d))
    for i, k in enumerate(pairs.capsule.tolist()):
        if human.regions[k] not in body_regions():  # a cloud point: already the strictest region at its m_R
            region.append(pairs.region[i])
            m_human[i], e_max[i] = pairs.m_human[i], pairs.e_max[i]
            continue
        names = [human.regions[k]] + ([human.back_regions[k]] if human.back_regions[k] is not None else [])
        data = [region_data(name, settings.contact) for name in names]
        j = int(np.argmin([e for _, e in data]))
        region.append(names[j])
        m_human[i], e_max[i] = max(m for m, _ in data), data[j][1]
    d_min = np.array([pairs.d[pairs.body == b].min() for b in pairs.body])
    credit_distance = np.maximum(pairs.d - d_min - 2.0 * delta, 0.0)
    mu = 1.0 / (1.0 / m_human + 1.0 / pairs.m_robot)
    e_allowed = e_max + mu * settings.braking_decel_m_s2 * credit_distance
    closing = -np.einsum("pj,pj->p", pairs.u, pairs.human_velocity)
    extra = human_closing_bound(closing, tau, settings) - closing
    human_velocity = pairs.human_velocity - extra[:, None] * pairs.u
    return dataclasses.replace(pairs, d=pairs.d - delta, human_velocity=human_velocity, m_human=m_human,
                               e_max=e_max, e_allowed=e_allowed, region=tuple(region), v_rel=pairs.v_rel + extra)


__all__ = ["human_closing_bound", "perception_age", "widen_pairs"]
