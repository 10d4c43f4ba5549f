"""Speed and separation with power and force limiting: the largest robot closing speed a contact pair allows.

In the spirit of ISO/TS 15066 5.5.4 (S_p = S_h + S_r + S_s + C + Z_d + Z_r) combined with its power and force
limiting. Per pair, along its direction u (world frame, SI):

* the robot point closes at v = u·v_robot_point ≥ 0 now; it keeps v for its reaction time T (one control tick: the
  QP's torque acts the next tick), then brakes at b (m/s²), the deceleration it really has along u (a fraction of
  the one its torque limits give this tick, `Actuation.strongest_retreat`), and stops after t_s = T + v / b;
* the person's closing speed toward the robot point is c₀ = max(−u·v_h, 0) as perceived; the perception is τ old
  (latency and held dropouts), so now it is at most c = min(v_h,max, c₀ + a_h τ), and from now on at most
  h(t) = min(v_h,max, c + a_h t) (v_h,max: `human_speed_max_m_s`, a_h: `human_accel_max_m_s2`; never below c₀);
  within τ and later the person covers at most H(t) = ∫₀ᵗ h (a ramp, then v_h,max);
* the perceived surface distance d is uncertain by Z (`distance_uncertainty_m`, e.g. 3σ of the sensor noise), and
  the person may have come H_τ (H from c₀ over τ) closer since: d₀ = d − Z − H_τ.

Two ways to be allowed speed v:

* **stop before contact** (SSM): v T + v² / (2 b) + H(t_s) ≤ d₀. The left side grows with v, so the largest v is a
  root of a quadratic on one of H's two pieces (`stop_speed`); no such v ≥ 0 when d₀ < H(T).
* **touch within the limit** (PFL): whenever contact happens before the robot has stopped, the relative speed is at
  most v + h(T) (the robot's own speed only falls after T; the person's at most grows as h): v ≤ v_c − h(T), v_c
  the pair's allowed relative speed at contact (`mpc_mass.safety.contact`). This bound assumes a_h ≤ b (the robot
  slows faster than the person can speed up); where a_h > b the relative speed can grow after T, up to h(t_s) at
  the stop, and that excess is the person's own speed hitting a robot that has (almost) stopped.

A clamped pair may instead hold the robot's own speed to its clamped v_c and the speed plus the approach to the
free contact's v_c (`robot_only_limit`, `SafetySettings.clamped_approach = "free_contact"`): a body part that
closes toward the robot leaves the surface behind it, so it is clamped only at the robot's own speed.

The allowed speed is the larger of the two (each alone is sufficient). Far pairs impose nothing (the stop branch
allows any speed the robot can brake from), close pairs bind. What is not bounded: the person faster than v_h,max
or accelerating harder than a_h, the robot's braking capability changing during the stop (hence a fraction of it),
the contact's post-impact clamping force.
"""

from __future__ import annotations

import math

import numpy as np


def _largest_root(a2: np.ndarray, a1: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """Return the largest x ≥ 0 with a2 x² + a1 x + a0 ≤ 0 (a2 > 0, a1 ≥ 0), NaN where even x = 0 fails (a0 > 0)."""
    disc = np.maximum(a1 * a1 - 4.0 * a2 * a0, 0.0)
    root = (-a1 + np.sqrt(disc)) / (2.0 * a2)
    return np.where(a0 <= 0.0, np.maximum(root, 0.0), np.nan)


def covered(t: np.ndarray | float, c: np.ndarray, v_max: np.ndarray, a_max: float) -> np.ndarray:
    """Return H(t) = ∫₀ᵗ min(v_max, c + a_max s) ds (m): the most the person closes in t seconds from speed c."""
    t = np.asarray(t, float)
    if not math.isfinite(a_max):
        return v_max * t
    t_star = (v_max - c) / a_max  # when the person reaches v_max
    ramp = c * t + 0.5 * a_max * t * t
    return np.where(t <= t_star, ramp, v_max * t - (v_max - c) ** 2 / (2.0 * a_max))


def stop_speed(d0: np.ndarray, c: np.ndarray, v_max: np.ndarray, b: np.ndarray, reaction_s: float,
               a_max: float) -> np.ndarray:
    """Return the largest v ≥ 0 (P,) m/s with v T + v²/(2b) + H(T + v/b) ≤ d₀ (NaN where none).

    H is piecewise (`covered`): a ramp until t* = (v_max − c)/a_max, then v_max t − (v_max − c)²/(2 a_max); each
    piece gives a quadratic in v, and the root whose stop time t_s = T + v/b lies on its piece is the answer (D(v)
    grows with v and is continuous, so exactly one piece holds it).
    """
    T = reaction_s
    b = np.maximum(b, 1e-9)
    # the v_max piece: v²/(2b) + v (T + v_max/b) + v_max T − offset − d₀ ≤ 0
    offset = 0.0 if not math.isfinite(a_max) else (v_max - c) ** 2 / (2.0 * a_max)
    v_cruise = _largest_root(1.0 / (2.0 * b), T + v_max / b, v_max * T - offset - d0)
    if not math.isfinite(a_max):
        return v_cruise
    # the ramp piece, t = T + v/b: v² (1/(2b) + a/(2b²)) + v (T + (c + a T)/b) + c T + ½ a T² − d₀ ≤ 0
    v_ramp = _largest_root(1.0 / (2.0 * b) + a_max / (2.0 * b * b), T + (c + a_max * T) / b,
                           c * T + 0.5 * a_max * T * T - d0)
    t_star = (v_max - c) / a_max
    on_ramp = T + np.where(np.isnan(v_ramp), np.inf, v_ramp) / b <= t_star
    on_cruise = T + np.where(np.isnan(v_cruise), -np.inf, v_cruise) / b >= t_star
    return np.where(on_ramp, v_ramp, np.where(on_cruise, v_cruise, np.nan))


def allowed_closing_speed(d: np.ndarray, closing_h: np.ndarray, v_contact: np.ndarray, brake: np.ndarray, *,
                          reaction_s: float, age_s: float, uncertainty_m: float, human_speed_max: float,
                          human_accel_max: float, robot_only_limit: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return per pair (P,) (allowed robot closing speed, its PFL part, its stop part; m/s) (module docstring).

    d: perceived surface distances (m); closing_h: the person's perceived closing speed −u·v_h (m/s); v_contact:
    allowed relative speed at contact (m/s); brake: the robot point's braking deceleration along u (m/s², ≥ 0);
    robot_only_limit: a limit (P,) m/s on the robot's own closing speed, the person's approach not added (inf: none).
    The stop part is 0 where no stop is possible (then the PFL part alone holds).
    """
    c0 = np.maximum(closing_h, 0.0)
    v_max = np.maximum(human_speed_max, c0)
    c = np.maximum(c0, np.minimum(v_max, c0 + human_accel_max * age_s)) if age_s > 0 else c0
    d0 = d - uncertainty_m - covered(age_s, c0, v_max, human_accel_max)
    h_T = np.minimum(v_max, c + human_accel_max * reaction_s) if math.isfinite(human_accel_max) else v_max
    pfl = np.maximum(v_contact - h_T, 0.0)
    if robot_only_limit is not None:
        pfl = np.minimum(pfl, robot_only_limit)
    if np.all(brake <= 0.0):  # no braking counted (power and force limiting alone): no stop part
        stop = np.zeros(np.shape(d))
    else:
        stop = stop_speed(d0, c, v_max, brake, reaction_s, human_accel_max)
        stop = np.where(np.isnan(stop) | (brake <= 0.0), 0.0, stop)
    return np.maximum(pfl, stop), pfl, stop


__all__ = ["allowed_closing_speed", "covered", "stop_speed"]
