"""The latency margin (`mpc_mass.safety.margin`) on hand-solvable pairs: the widened pairs and the path-speed cap,
computed here by hand from the ISO table (`mpc_mass.safety.iso15066`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.safety.iso15066 import body_region, max_transferred_energy
from mpc_mass.safety.layer import Pairs, SafetySettings, cloud_capsules, speed_cap
from mpc_mass.safety.margin import perception_age, widen_pairs

EX = np.array([1.0, 0.0, 0.0])


def human(regions, back):
    n = len(regions)
    return CapsuleSet(tuple(f"c{i}" for i in range(n)), tuple(regions), np.zeros((n, 3)), np.zeros((n, 3)),
                      np.full(n, 0.05), tuple(back))


def pairs(capsule, d, closing, m_robot=2.0, region="hands_fingers"):
    """Pairs of the tool point (body 0, nv = 1, W = 1 along x) with capsules moving toward it at `closing` m/s."""
    n = len(d)
    u = np.tile(EX, (n, 1))
    vh = -np.asarray(closing, float)[:, None] * u
    m_h = body_region(region).effective_mass_kg
    e = max_transferred_energy(region, "quasi_static")
    return Pairs(np.zeros(n, int), np.asarray(capsule), u, np.asarray(d, float), np.zeros((n, 3)), u.copy(), vh,
                 np.ones((n, 1)), np.zeros(n), np.full(n, m_robot), np.full(n, m_h), np.full(n, e), np.full(n, e),
                 (region,) * n, np.asarray(closing, float))


def test_perception_age_adds_the_longest_dropout_only_when_dropouts_are_on():
    assert perception_age(0.05, 0.0, 0.5, 0.001) == pytest.approx(0.051)
    assert perception_age(0.05, 2.0, 0.3, 0.001) == pytest.approx(0.351)


def test_one_pair_cap_by_hand():
    settings = SafetySettings(latency_margin=True, human_speed_max_m_s=1.6, human_accel_max_m_s2=2.0)
    tau = perception_age(0.05, 0.0, 0.0, 0.001)  # 0.051 s
    p = pairs([0], [0.5], [0.1])
    wide = widen_pairs(p, human(["hands_fingers"], [None]), tau, settings)
    closing = 0.1 + 2.0 * 0.051  # the accel bound is the smaller one: 0.202 m/s
    np.testing.assert_allclose(-wide.u[0] @ wide.human_velocity[0], closing, rtol=1e-12)
    np.testing.assert_allclose(wide.v_rel, [closing], rtol=1e-12)
    np.testing.assert_allclose(wide.d, [0.5 - 1.6 * 0.051], rtol=1e-12)
    mu = 1.0 / (1.0 / 0.6 + 1.0 / 2.0)
    v_allowed = math.sqrt(2.0 * (140.0**2 / (2.0 * 75e3)) / mu)  # hands: 140 N, 75 N/mm (ISO/TS 15066 Table A.2)
    J, tangent, v = np.array([[1.0]]), np.array([1.0]), np.zeros(1)
    beta = 1.0 / (1.0 + 1e-6)  # the damped pseudo-inverse of J = 1 (damping 1e-3)
    cap = speed_cap(wide, J, v, tangent, settings)
    assert cap == pytest.approx((0.98 * v_allowed - closing) / beta, rel=1e-9)
    assert speed_cap(p, J, v, tangent, settings) == pytest.approx((0.98 * v_allowed - 0.1) / beta, rel=1e-9)
    # the speed bound is the smaller one when the person may accelerate fast: then the cap is 0 here
    fast = widen_pairs(p, human(["hands_fingers"], [None]), tau,
                       SafetySettings(latency_margin=True, human_speed_max_m_s=1.6))
    np.testing.assert_allclose(fast.v_rel, [1.6], rtol=1e-12)
    assert speed_cap(fast, J, v, tangent, settings) == 0.0


def test_credit_shrinks_by_twice_the_hidden_distance_and_the_strictest_region_counts():
    settings = SafetySettings(latency_margin=True, human_speed_max_m_s=2.0, braking_decel_m_s2=1.0)
    tau = 0.1
    # capsule 0: chest with a back region; capsule 1: a hand 0.5 m beyond; capsule 2: a hand 0.3 m beyond
    p = pairs([0, 1, 2], [0.2, 0.7, 0.5], [0.0, 0.0, 0.0], region="chest")
    wide = widen_pairs(p, human(["chest", "hands_fingers", "hands_fingers"], ["back_shoulders", None, None]),
                       tau, settings)
    assert wide.region == ("chest", "hands_fingers", "hands_fingers")  # chest 0.392 J < back 0.630 J
    np.testing.assert_allclose(wide.m_human, [40.0, 0.6, 0.6])
    np.testing.assert_allclose(wide.e_max, [0.392, 140.0**2 / 150e3, 140.0**2 / 150e3], rtol=2e-3)
    mu = 1.0 / (1.0 / np.array([40.0, 0.6, 0.6]) + 1.0 / 2.0)
    credit = np.array([0.0, 0.5 - 0.4, 0.0])  # Δd − 2 v_h τ = Δd − 0.4 m, never below 0
    np.testing.assert_allclose(wide.e_allowed, wide.e_max + mu * credit, rtol=1e-12)
    # a back region stricter than the front one is taken instead
    back = widen_pairs(pairs([0], [0.2], [0.0], region="back_shoulders"),
                       human(["back_shoulders"], ["chest"]), tau, settings)
    assert back.region == ("chest",)


def test_a_cloud_point_keeps_its_strictest_region_under_the_margin():
    # two cloud points (unknown region) at 0.2 and 0.9 m; `contact_pairs` gave them the strictest region at their
    # m_R (here the face: 4.4 kg, 65² / 150 000 J). The margin keeps that (it is already the strictest of the whole
    # table, whatever the person's turn), rather than the m_R-free bound (75 kg, the same E_max); it still
    # shifts d by δ and cuts the credit by 2δ: δ = 2 m/s · 0.1 s = 0.2 m, Δd = 0.7 m, credit 0.3 m.
    settings = SafetySettings(latency_margin=True, human_speed_max_m_s=2.0, braking_decel_m_s2=1.0)
    p = dataclasses.replace(pairs([0, 1], [0.2, 0.9], [0.0, 0.0], m_robot=4.0, region="face"),
                            region=("unknown", "unknown"))
    wide = widen_pairs(p, cloud_capsules(np.zeros((2, 3))), 0.1, settings)
    np.testing.assert_allclose(wide.m_human, [4.4, 4.4])
    np.testing.assert_allclose(wide.e_max, [65.0**2 / 150e3] * 2, rtol=1e-12)
    np.testing.assert_allclose(wide.d, [0.0, 0.7], atol=1e-12)
    mu = 1.0 / (1.0 / 4.4 + 1.0 / 4.0)
    np.testing.assert_allclose(wide.e_allowed, 65.0**2 / 150e3 + mu * np.array([0.0, 0.3]), rtol=1e-12)
    assert wide.region == ("unknown", "unknown")


def test_the_margin_keys_are_read_from_a_scenario_and_bad_values_name_the_key(tmp_path):
    from mpc_mass.episode.scenarios import ScenarioError, load_scenario, scenario_path

    text = scenario_path("pick-place").read_text()
    assert text.count("\n[safety]\n") == 1

    def with_safety(lines: str) -> str:  # the keys go into the file's own [safety] table, wherever it is
        return text.replace("\n[safety]\n", "\n[safety]\n" + lines)

    good = tmp_path / "good.toml"
    good.write_text(with_safety("latency_margin = true\nhuman_speed_max_m_s = 2.0\nhuman_accel_max_m_s2 = inf\n"))
    safety = load_scenario(good).safety
    assert (safety.latency_margin, safety.human_speed_max_m_s, safety.human_accel_max_m_s2) == (True, 2.0, math.inf)
    bad = tmp_path / "bad.toml"
    bad.write_text(with_safety("human_speed_max_m_s = -1.0\n"))
    with pytest.raises(ScenarioError, match=r"bad\.toml: safety\.human_speed_max_m_s: must be > 0"):
        load_scenario(bad)
