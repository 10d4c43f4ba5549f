"""Progress reported while a comparison runs: by hand in-process, and through Dask's events from the workers."""

from __future__ import annotations

import pytest

from mpc_mass.compare import ORACLE_PHASE, CompareRequest, run_compare
from mpc_mass.compare_cli import ProgressBars
from mpc_mass.sweep.progress import listening, reporter


def _collect():
    seen: dict[str, list[float]] = {}
    return seen, lambda key, fraction: seen.setdefault(key, []).append(fraction)


def test_a_reporter_outside_any_listener_does_nothing_and_inside_calls_it():
    seen, listener = _collect()
    reporter("a")(0.5)  # nobody listens: no error, nothing recorded
    with listening(listener):
        reporter("a")(0.25)
        reporter("b")(1.0)
    reporter("a")(0.75)
    assert seen == {"a": [0.25], "b": [1.0]}


@pytest.mark.slow
def test_serial_compare_reports_every_hundredth_of_the_ticks_then_the_end(tmp_path):
    """0.2 s at 1 kHz = 200 ticks: fractions k/200 for k = 0, 2, …, 198 (every 1 %), then 1.0; the oracle's phase
    after it, one increasing report per sampled instant, ending at 1."""
    seen, listener = _collect()
    request = CompareRequest(formulations=("fixed",), duration_s=0.2, oracle=True, oracle_every_s=0.1, workers=1,
                             out=str(tmp_path / "run"))
    run_compare(request, echo=lambda line: None, on_progress=listener)
    assert seen["fixed"] == [k / 200 for k in range(0, 200, 2)] + [1.0]
    oracle = seen["fixed" + ORACLE_PHASE]
    assert oracle[-1] == 1.0 and all(b > a for a, b in zip(oracle, oracle[1:]))


@pytest.mark.slow
def test_dask_workers_report_their_progress_to_this_process(tmp_path):
    """Two formulations on a local cluster of two workers: both names report, in increasing order."""
    seen, listener = _collect()
    request = CompareRequest(formulations=("fixed", "nullspace_gradient"), duration_s=1.0, oracle=False, workers=2,
                             out=str(tmp_path / "run"))
    run_compare(request, echo=lambda line: None, on_progress=listener)
    assert set(seen) == {"fixed", "nullspace_gradient"}
    for fractions in seen.values():
        assert fractions == sorted(fractions) and 0.0 <= fractions[0] and fractions[-1] <= 1.0


def test_bars_stay_off_without_a_terminal_and_lines_still_print(capsys):
    bars = ProgressBars(enabled=False)
    bars.update("fixed", 0.5)
    bars.write("fixed: done")
    bars.close()
    assert capsys.readouterr().err == "fixed: done\n"
