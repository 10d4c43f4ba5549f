"""ISO/TS 15066 Annex A limits: checked against hand calculations from the standard's formulas.

The reference numbers below are typed from the table (F in N, K in N/mm -> N/m
written out as N/m, m_H in kg), independently of the data file.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mpc_mass.safety import iso15066 as iso

# Published rounded maximum transferable energies (transient contact), J.
PUBLISHED_ENERGY_J = {
    "face": 0.11,
    "lower_arms_wrists": 1.3,
    "upper_arms_elbows": 1.5,
    "chest": 1.6,
    "abdomen": 2.4,
    "back_shoulders": 2.5,
}


def test_region_names_in_file_order():
    assert iso.body_regions() == (
        "skull_forehead", "face", "neck", "back_shoulders", "chest", "abdomen",
        "pelvis", "upper_arms_elbows", "lower_arms_wrists", "hands_fingers",
        "thighs_knees", "lower_legs",
    )


def test_body_region_si_units_and_frozen():
    chest = iso.body_region("chest")
    assert chest == iso.BodyRegion("chest", 140.0, 25_000.0, 40.0, 1.2e6)  # 25 N/mm = 25 000 N/m; 120 N/cm²
    assert iso.body_region("hands_fingers").spring_constant_N_per_m == 75_000.0
    assert iso.body_region("neck").effective_mass_kg == 1.2
    with pytest.raises(dataclasses.FrozenInstanceError):
        chest.force_quasi_static_N = 1.0  # type: ignore[misc]


def test_max_contact_force():
    assert iso.max_contact_force("chest", "quasi_static") == 140.0
    assert iso.max_contact_force("chest") == 280.0  # transient = 2 x quasi-static (Table A.2 note c)
    assert iso.max_contact_force("face", "transient") == 130.0


def test_energy_hand_calculations():
    assert iso.max_transferred_energy("chest") == pytest.approx(280**2 / (2 * 25_000))
    assert iso.max_transferred_energy("chest") == pytest.approx(1.568)
    assert iso.max_transferred_energy("hands_fingers", "transient") == pytest.approx(280**2 / (2 * 75_000))
    assert iso.max_transferred_energy("face", "quasi_static") == pytest.approx(65**2 / (2 * 75_000))


@pytest.mark.parametrize("region, published", sorted(PUBLISHED_ENERGY_J.items()))
def test_published_energies_reproduced_to_rounding(region, published):
    assert iso.max_transferred_energy(region, "transient") == pytest.approx(published, abs=0.05)


def test_hands_energy_uses_formula_not_published_value():
    # Published tables print 0.49 J; (2*140)^2 / (2*75 000) = 0.5227 J. The module uses the formula.
    e = iso.max_transferred_energy("hands_fingers")
    assert e == pytest.approx(0.5227, abs=5e-4)
    assert abs(e - 0.49) > 0.025
    assert "0.52 J" in iso.__doc__ and "0.49 J" in iso.__doc__


def test_reduced_mass_hand_calculation():
    assert iso.reduced_mass(3.0, "chest") == pytest.approx(1 / (1 / 40 + 1 / 3))
    assert iso.reduced_mass(math.inf, "chest") == pytest.approx(40.0)
    assert isinstance(iso.reduced_mass(3.0, "chest"), float)


def test_reduced_mass_vectorised():
    m = np.array([0.5, 3.0, 10.0, np.inf])
    mu = iso.reduced_mass(m, "face")
    assert isinstance(mu, np.ndarray) and mu.shape == (4,)
    np.testing.assert_allclose(mu, [1 / (1 / 4.4 + 1 / 0.5), 1 / (1 / 4.4 + 1 / 3), 1 / (1 / 4.4 + 1 / 10), 4.4])


def test_max_speed_hand_calculation():
    mu = 1 / (1 / 40 + 1 / 3)
    assert iso.max_relative_speed("chest", 3.0) == pytest.approx(280 / math.sqrt(mu * 25_000))
    assert iso.max_relative_speed("chest", 3.0, "quasi_static") == pytest.approx(140 / math.sqrt(mu * 25_000))


@pytest.mark.parametrize("region", iso.body_regions())
@pytest.mark.parametrize("contact", iso.CONTACT_TYPES)
def test_speed_energy_consistency(region, contact):
    r = iso.body_region(region)
    for m_r in (0.3, 3.0, 25.0):
        mu = iso.reduced_mass(m_r, region)
        e = iso.max_transferred_energy(region, contact)
        f = iso.max_contact_force(region, contact)
        v = iso.max_relative_speed(region, m_r, contact)
        assert v == pytest.approx(math.sqrt(2 * e / mu), rel=1e-12)
        assert v == pytest.approx(f / math.sqrt(mu * r.spring_constant_N_per_m), rel=1e-12)


def test_speed_decreases_with_robot_mass():
    m = np.geomspace(0.1, 1000.0, 50)
    for region in iso.body_regions():
        v = iso.max_relative_speed(region, m)
        assert np.all(np.diff(v) < 0), region


def test_vectorised_speed_equals_scalar_calls():
    m = np.array([[0.5, 1.0], [4.0, 20.0]])
    v = iso.max_relative_speed("lower_arms_wrists", m)
    assert v.shape == m.shape
    expected = [[iso.max_relative_speed("lower_arms_wrists", float(x)) for x in row] for row in m]
    np.testing.assert_allclose(v, expected, rtol=1e-14)


def test_allowed_speed_table():
    table = iso.allowed_speed_table(3.0)
    assert tuple(table) == iso.body_regions()
    assert table["chest"] == pytest.approx(280 / math.sqrt(1 / (1 / 40 + 1 / 3) * 25_000))
    assert all(isinstance(v, float) and v > 0 for v in table.values())


def test_unknown_region_error_lists_valid_and_close_matches():
    with pytest.raises(ValueError) as exc:
        iso.body_region("chestt")
    msg = str(exc.value)
    assert "chestt" in msg
    assert all(name in msg for name in iso.body_regions())
    assert "Did you mean 'chest'" in msg
    for call in (
        lambda: iso.max_contact_force("elbow"),
        lambda: iso.max_transferred_energy("elbow"),
        lambda: iso.reduced_mass(3.0, "elbow"),
        lambda: iso.max_relative_speed("elbow", 3.0),
    ):
        with pytest.raises(ValueError, match="elbow"):
            call()


def test_unknown_contact_error_lists_valid():
    for call in (
        lambda: iso.max_contact_force("chest", "impact"),
        lambda: iso.max_transferred_energy("chest", "impact"),
        lambda: iso.max_relative_speed("chest", 3.0, "impact"),
    ):
        with pytest.raises(ValueError) as exc:
            call()
        msg = str(exc.value)
        assert "impact" in msg and "transient" in msg and "quasi_static" in msg


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, np.array([1.0, 0.0]), np.array([2.0, np.nan])])
def test_invalid_robot_mass(bad):
    with pytest.raises(ValueError, match="> 0"):
        iso.reduced_mass(bad, "chest")
    with pytest.raises(ValueError, match="> 0"):
        iso.max_relative_speed("chest", bad)
