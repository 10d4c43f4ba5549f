"""The perception's age τ: how old the perceived person can be when the torque it shaped acts.

    τ = latency_s + (dropout_max_s if dropouts are on) + one control tick (the QP's torque acts one tick later).

The safety layer's speed-and-separation law (`mpc_mass.safety.ssm`) counts the person's possible motion over τ
(the distance shrunk, the closing speed grown by a_h,max τ) when `[safety] latency_margin` is on (the default).
"""

from __future__ import annotations


def perception_age(latency_s: float, dropout_rate_hz: float, dropout_max_s: float, dt: float) -> float:
    """Return τ (s): how old the perceived human can be when the torque it shaped acts (module docstring)."""
    held = dropout_max_s if dropout_rate_hz > 0.0 else 0.0
    return float(latency_s + held + dt)


__all__ = ["perception_age"]
