"""Episode log files: Parquet keeps every value to the bit, CSV to 10 digits; both read back into the same columns."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_mass.episode.logs import EpisodeLog, log_path, read_log


def _log() -> EpisodeLog:
    """A 5-tick moving-task log of a 7-DoF arm with values that 10 digits cannot hold, a generator column, text."""
    rng = np.random.default_rng(0)
    log = EpisodeLog.allocate(5, 7, moving=True)
    for k in range(5):
        log.record(k, {"step": np.pi * k}, t=k * 1e-3, m_u=1.0 / 3.0 + k, q=rng.normal(size=7), v=rng.normal(size=7),
                   u=rng.normal(size=3), region="chest" if k % 2 else "hand", robot_link="ee", qp_status="solved",
                   qp_solver="daqp", gen_ran=bool(k % 2), speed_limited=k > 2, path_s=0.1 * k)
    return log


def test_parquet_round_trip_is_exact_and_csv_holds_ten_digits(tmp_path):
    log = _log()
    log.write(tmp_path / "a.parquet")
    log.write(tmp_path / "a.csv")
    exact, text = read_log(tmp_path / "a.parquet"), read_log(tmp_path / "a.csv")
    assert set(exact.columns) == set(log.columns) == set(text.columns)
    for key, column in log.columns.items():
        if column.dtype.kind == "f":
            np.testing.assert_array_equal(exact[key], column)  # NaN where the episode left a column empty
            np.testing.assert_allclose(text[key], column, rtol=1e-9, atol=0)
            assert np.all(np.isnan(exact[key]) == np.isnan(column))
        else:
            assert list(exact[key]) == list(column) == list(text[key]), key
    assert exact["gen_step"][3] == 3 * np.pi and text["gen_step"][3] != 3 * np.pi  # 10 digits lose the rest
    assert exact.n == text.n == 5


def test_log_path_prefers_parquet_and_names_both_when_there_is_none(tmp_path):
    _log().write(tmp_path / "fixed.csv")
    assert log_path(tmp_path, "fixed") == tmp_path / "fixed.csv"
    _log().write(tmp_path / "fixed.parquet")
    assert log_path(tmp_path, "fixed") == tmp_path / "fixed.parquet"
    with pytest.raises(FileNotFoundError, match=r"mpc\.parquet or mpc\.csv"):
        log_path(tmp_path, "mpc")
    with pytest.raises(ValueError, match=r"\.parquet', '\.csv'"):
        _log().write(tmp_path / "fixed.txt")
