"""The summary's violation counters on synthetic logs: hand-placed violations count, values at the limit do not."""

from __future__ import annotations

import numpy as np
import pytest

from mpc_mass import load_robot
from mpc_mass.episode.logs import EpisodeLog
from mpc_mass.episode.metrics import joint_limit_violations, summarize, torque_limit_violations

N = 12
BACKEND = "cvxpygen-osqp"


@pytest.fixture(scope="module")
def robot():
    return load_robot("lwr4plus")


def clean_log(robot) -> EpisodeLog:
    """N ticks at the home pose, no torque, no energy toward the human, every QP solved by the episode's backend."""
    log = EpisodeLog.allocate(N, robot.nv)
    cols = log.columns
    cols["t"][:] = np.arange(N) * 1e-3
    cols["q"][:] = robot.angles(robot.q_home)
    cols["v"][:] = 0.0
    cols["tau"][:] = 0.0
    cols["tau_requested"][:] = 0.0
    for key in ("m_u", "m_u_khatib", "m_u_projected", "m_u_point"):
        cols[key][:] = 5.0
    cols["pos_err_mm"][:] = 0.1
    cols["ori_err_deg"][:] = 0.01
    cols["e_toward_human"][:] = 0.0
    cols["e_max"][:] = 0.4
    cols["gen_ms"][:] = 0.2
    cols["qp_ms"][:] = 0.1
    cols["gen_ran"][:] = True
    cols["qp_status"][:] = "optimal"
    cols["qp_solver"][:] = BACKEND
    log.qp_backend = BACKEND
    log.wall_time_s = 1.0
    return log


def row_of(log, robot) -> dict:
    return summarize(log, robot, formulation="fixed", scenario="synthetic", definition="khatib", seed=0)


def test_clean_log_counts_nothing(robot):
    row = row_of(clean_log(robot), robot)
    for key in ("joint_limit_violations", "torque_limit_violations", "energy_violations", "qp_failures",
                "qp_rescues"):
        assert row[key] == 0, key


def test_joint_limit_violations_count_ticks_outside_the_limits(robot):
    log = clean_log(robot)
    q = log.columns["q"]
    q[2, 3] = robot.q_max[3] + 1e-3  # out: one joint
    q[5, 0] = robot.q_min[0] - 1e-3  # out: two joints in one tick count once
    q[5, 6] = robot.q_max[6] + 0.2
    q[7, 1] = robot.q_max[1]  # exactly at the limits: inside
    q[7, 2] = robot.q_min[2]
    q[8, 4] = robot.q_max[4] - 1e-6  # just inside
    q[9, 5] = robot.q_min[5] + 1e-6
    expected = int(np.sum(np.any((q < robot.q_min) | (q > robot.q_max), axis=1)))  # the plain definition
    assert expected == 2
    assert joint_limit_violations(log, robot) == 2
    assert row_of(log, robot)["joint_limit_violations"] == 2


def test_torque_limit_violations_read_the_requested_torque(robot):
    """The applied torque is the clipped request: the counter must read the request, which the clip hides."""
    log = clean_log(robot)
    req, applied = log.columns["tau_requested"], log.columns["tau"]
    req[1, 0] = 1.01 * robot.tau_max[0]  # over
    req[6, 6] = -1.5 * robot.tau_max[6]  # over on two joints in one tick: counts once
    req[6, 2] = 2.0 * robot.tau_max[2]
    req[8] = robot.tau_max  # exactly at ±τ_max: not over
    req[9] = -robot.tau_max
    req[10, 3] = robot.tau_max[3] * (1 - 1e-6)  # just inside
    applied[:] = np.clip(req, -robot.tau_max, robot.tau_max)
    assert np.all(np.abs(applied) <= robot.tau_max)  # what a check on the applied torque sees: nothing
    assert int(np.sum(np.any(np.abs(req) > robot.tau_max, axis=1))) == 2  # by hand
    assert torque_limit_violations(log, robot) == 2
    assert row_of(log, robot)["torque_limit_violations"] == 2


def test_energy_violations_and_qp_rescues_and_failures(robot):
    log = clean_log(robot)
    cols = log.columns
    e_max = cols["e_max"]
    cols["e_toward_human"][2] = 1.001 * e_max[2]  # over
    cols["e_toward_human"][9] = 2.0 * e_max[9]  # over
    cols["e_toward_human"][4] = e_max[4]  # at the limit: not over
    cols["e_toward_human"][5] = e_max[5] * (1 - 1e-6)  # just inside
    # the generated solver gave up and Clarabel solved the tick: a rescue (optimal, another solver)
    cols["qp_solver"][3] = "cvxpy-clarabel"
    cols["qp_solver"][6] = "cvxpy-clarabel"
    # no solver succeeded: a failure (the fallback torque), not a rescue
    cols["qp_status"][8] = "fallback"
    cols["qp_solver"][8] = "cvxpy-clarabel"
    cols["qp_status"][10] = "fallback"
    row = row_of(log, robot)
    assert row["energy_violations"] == 2
    assert row["qp_rescues"] == 2
    assert row["qp_failures"] == 2
    assert row["joint_limit_violations"] == 0 and row["torque_limit_violations"] == 0


def test_failed_calls_are_a_share_of_the_calls_and_flagged_above_5_percent():
    from mpc_mass.episode.metrics import failure_columns

    # by hand: 3 raised + 4 failed solves of 100 calls = 7 % (flagged); 2 + 3 of 100 = 5 % (not above 5 %)
    assert failure_columns(100, 3, {"mpc_failures": 4, "mpc_iterations": 50}) == {
        "generator_calls": 100, "failed_calls_pct": 7.0, "failed_calls_flag": True}
    assert failure_columns(100, 2, {"oracle_search_failures": 3})["failed_calls_flag"] is False
    assert failure_columns(0, 0, {})["failed_calls_pct"] == 0.0
