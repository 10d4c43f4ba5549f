"""`mpc-mass compare` prints a rough expected duration before it starts (issue 10, CLI items)."""

from __future__ import annotations

import pytest

from mpc_mass.cli import main
from mpc_mass.compare import CompareRequest
from mpc_mass.estimate import WALL_PER_ORACLE_INSTANT_S, WALL_PER_SIM_S, expected_duration_s


@pytest.mark.slow
def test_the_expected_duration_is_printed_first_and_adds_up_by_hand(tmp_path, capsys, monkeypatch):
    """Bare formulation names, 0.2 s, no oracle, one worker: 0.2 x (fixed's + the gradient's wall per sim s), times
    the machine's measured speed (here made 1.5), plus the compilation (here none), printed first with its basis."""
    import mpc_mass.estimate as estimate

    monkeypatch.setattr(estimate, "machine_speed", lambda: (1.5, 0.6))
    monkeypatch.setattr(estimate, "compile_estimate_s", lambda: 0.0)
    out = tmp_path / "run"
    assert main(["compare", "--formulations", "fixed", "nullspace_gradient", "--duration", "0.2", "--no-oracle",
                 "--workers", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    by_hand = 1.5 * 0.2 * (0.74 + 0.78)
    assert (WALL_PER_SIM_S["fixed"], WALL_PER_SIM_S["nullspace_gradient"]) == (0.74, 0.78)
    assert err[0] == "timing 0.3 s of `fixed` here for the estimate …"
    assert err[1] == (f"expected duration: roughly {by_hand:.1f} s (the table of wall s per simulated s x 1.50:"
                      " `fixed` ticks here in 0.60 ms, in 0.50 ms when the table was measured)")
    assert err[2].startswith("running fixed")


def test_the_oracle_instants_count_per_formulation():
    """2 s with an oracle sample every 0.5 s: 5 instants (0, .5, 1, 1.5, 2) per formulation, 0.24 s each; on two
    workers the sum is halved and the cluster's start (20 s) added."""
    from mpc_mass.estimate import CLUSTER_START_S

    request = CompareRequest(formulations=("fixed", "mpc_rti"), duration_s=2.0, oracle=True, oracle_every_s=0.5)
    assert (WALL_PER_ORACLE_INSTANT_S, WALL_PER_SIM_S["mpc_rti"], CLUSTER_START_S) == (0.24, 1.61, 5.0)
    assert expected_duration_s(request) == pytest.approx(2.0 * (0.74 + 1.61) + 2 * 5 * 0.24)
    two = CompareRequest(formulations=("fixed", "mpc_rti"), duration_s=2.0, oracle=True, oracle_every_s=0.5,
                         workers=2)
    assert expected_duration_s(two) == pytest.approx((2.0 * (0.74 + 1.61) + 2 * 5 * 0.24) / 2 + 5.0)


def test_a_path_scenario_counts_only_the_applying_formulations_at_the_path_rate():
    """pick-place for 9 s: fixed and the gradient apply (mpc_rti is for hold tasks), 0.64 and 0.94 s of wall per sim
    s, on one worker (and no oracle on a path, even when asked)."""
    from mpc_mass.estimate import WALL_PER_SIM_S_PATH, WALL_PER_SIM_S_PATH_BY_GENERATOR

    request = CompareRequest(formulations=("fixed", "nullspace_gradient", "mpc_rti"), scenario="pick-place",
                             oracle=True)
    assert (WALL_PER_SIM_S_PATH, WALL_PER_SIM_S_PATH_BY_GENERATOR["nullspace_gradient"]) == (0.64, 0.94)
    assert expected_duration_s(request) == pytest.approx(9.0 * (0.64 + 0.94))
    mpcs = CompareRequest(formulations=("fixed", "mpc_path", "mpc_progress"), scenario="pick-place")
    assert expected_duration_s(mpcs) == pytest.approx(9.0 * (0.64 + 1.40 + 2.6))  # the path MPCs at their own rates


def test_the_calibration_times_fixed_here_and_an_empty_cache_adds_the_compilation(tmp_path, monkeypatch):
    """The speed is the measured tick over the table's 0.5 ms (by hand from the returned tick); the compile time is
    added only while the cache holds no library."""
    import mpc_mass.estimate as estimate
    from mpc_mass.estimate import COMPILE_S, compile_estimate_s, machine_speed

    class Clock:  # 3 ms of wall time per progress report: 3 ticks (1 % of the 300) per report, so 1 ms a tick
        now = 0.0

        def perf_counter(self):
            self.now += 3e-3
            return self.now

    monkeypatch.setattr(estimate, "time", Clock())
    speed, tick_ms = machine_speed()
    assert tick_ms == pytest.approx(1.0, rel=1e-9) and speed == pytest.approx(1.0 / 0.5, rel=1e-9)
    monkeypatch.setenv("MPC_MASS_CACHE", str(tmp_path))
    assert compile_estimate_s() == COMPILE_S
    (tmp_path / "some_function_0123.so").write_bytes(b"")
    assert compile_estimate_s() == 0.0


def test_the_speed_scales_the_whole_estimate():
    request = CompareRequest(formulations=("fixed", "mpc_rti"), duration_s=2.0, oracle=True, oracle_every_s=0.5,
                             workers=2)
    assert expected_duration_s(request, 2.0) == pytest.approx(2.0 * expected_duration_s(request))
