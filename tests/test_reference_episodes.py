"""Every shipped formulation on every shipped scenario reproduces its committed short-episode values.

The reference (`tests/data/reference_episodes.json`, written by `python tests/reference_episodes.py --write`) was
made on one machine; here the same episodes run again. Latencies are simulated and the compiled functions are
portable (`mpc_mass.model.compile`), so the masses must agree to `MASS_RTOL` on any machine of the architecture: a
formulation that amplifies round-off, or a dependency that changes a result, fails here.
"""

from __future__ import annotations

import json

import pytest
from reference_episodes import FILE, MASS_RTOL, PATH_ATOL_M, cases, values

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper

REFERENCE = json.loads(FILE.read_text())


def test_the_reference_covers_every_shipped_case():
    assert sorted(REFERENCE["values"]) == sorted(f"{s}/{f}" for s, f in cases())


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(REFERENCE["values"]))
def test_a_rerun_reproduces_the_reference(case):
    scenario, formulation = case.split("/")
    expected = REFERENCE["values"][case]
    got = values(scenario, formulation)
    assert set(got) == set(expected)
    for key, value in expected.items():
        tolerance = {"abs": PATH_ATOL_M} if key == "path_s_end" else {"rel": MASS_RTOL}
        assert got[key] == pytest.approx(value, **tolerance), (case, key, got[key], value)
