"""The committed paper numbers are what the current code computes: parts of them rerun here and compared.

This replaces a digest of the sources (which failed on any edit, and whose remedy re-blessed whatever the code did):
the seed's time series (`paper/figures/timeseries.csv`, 8 significant digits at 50 Hz) for the first second of
four formulations, and the moving part's task time of `fixed` on pick-place (results.md's json), rerun in full.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.episode.metrics import path_summary
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.paper.results import parse_results_json

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper

ROOT = Path(__file__).resolve().parents[1]
RERUN_S = 1.0
SERIES = ("fixed", "nullspace_gradient", "nullspace_gradient_motion", "mpc_rti_fast")


def _series(name: str) -> tuple[np.ndarray, np.ndarray]:
    with open(ROOT / "paper" / "figures" / "timeseries.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["t"]) for r in rows])
    return t, np.array([float(r[f"{name}_m_u_khatib"]) for r in rows])


@pytest.mark.slow
@pytest.mark.parametrize("name", SERIES)
def test_the_seed_time_series_reruns_to_its_committed_digits(name):
    t, committed = _series(name)
    scenario = get_scenario("paper-circle").with_overrides(duration_s=RERUN_S)
    log = run_episode(scenario, load_formulation(name), SimSettings(progress=False))
    ticks = np.rint(t[t < RERUN_S - 1e-9] / 1e-3).astype(int)
    np.testing.assert_allclose(log["m_u_khatib"][ticks], committed[: ticks.size], rtol=1e-7)


@pytest.mark.slow
def test_the_moving_task_time_of_fixed_reruns():
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    log = run_episode(get_scenario("pick-place"), load_formulation("fixed"), SimSettings(progress=False))
    assert path_summary(log)["task_time_s"] == pytest.approx(values["moving_fixed_task_time_s"], rel=1e-9)
