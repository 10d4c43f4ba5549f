"""Simulated compute latency: a reference computed at t takes effect at t + latency_s, whatever the wall clock did."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from mpc_mass.episode import simulate
from mpc_mass.episode.metrics import realtime_columns, summarize
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import load_formulation
from mpc_mass.posture import PostureGenerator, PostureReference

TIMING = ("gen_ms", "qp_ms")


class Numbered(PostureGenerator):
    """Returns q0 with a reference numbered by its call (in `info`), and sleeps `cost_s` of fake wall clock."""

    def __init__(self, q0, nv, clock=None, cost_s=0.0):
        self.q0, self.nv, self.calls, self.clock, self.cost_s = q0, nv, 0, clock, cost_s

    def make_step(self, obs):
        self.calls += 1
        if self.clock is not None:
            self.clock.advance(self.cost_s)
        return PostureReference(self.q0, np.zeros(self.nv), {"call": self.calls, "t_obs": obs.t})


class InForce(Episode):
    """An episode that records, per tick, which reference the QP was given."""

    def control(self, sensed, masses, replanned, safe=None):
        self.in_force.append(replanned.reference.info.get("call", 0))
        return super().control(sensed, masses, replanned, safe)


def _episode(static_human_scenario, rate_hz, latency_s, timing="simulated", clock=None, cost_s=0.0):
    formulation = dataclasses.replace(load_formulation("fixed"), rate_hz=rate_hz, latency_s=latency_s)
    episode = InForce(dataclasses.replace(static_human_scenario, duration_s=0.1), formulation,
                      SimSettings(progress=False, timing=timing))
    episode.in_force = []
    episode.generator = Numbered(episode.q0, episode.robot.nv, clock, cost_s)
    return episode


@pytest.mark.parametrize(("rate_hz", "latency_s"), [(100.0, 0.0), (100.0, 0.01), (100.0, 0.025), (50.0, 0.003)])
def test_reference_takes_effect_after_the_declared_latency(static_human_scenario, rate_hz, latency_s):
    episode = _episode(static_human_scenario, rate_hz, latency_s)
    episode.run()
    period, delay = round(1e-3 ** -1 / rate_hz), round(latency_s / 1e-3)
    for k, call in enumerate(episode.in_force):  # by hand: the last call made at or before tick k - delay
        expected = 0 if k < delay else (k - delay) // period + 1
        assert call == expected, (k, call, expected)


class FakeClock:
    """A perf_counter that only moves when told to (a machine of any speed)."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now

    def advance(self, seconds):
        self.now += seconds


@pytest.mark.parametrize("cost_s", [1e-4, 0.05])
def test_simulated_latency_gives_the_same_log_on_a_fast_and_a_slow_machine(static_human_scenario, monkeypatch, cost_s):
    clock = FakeClock()
    monkeypatch.setattr(simulate.time, "perf_counter", clock)
    logs = []
    for cost in (cost_s, 10 * cost_s):
        episode = _episode(static_human_scenario, 100.0, 0.01, clock=clock, cost_s=cost)
        logs.append(episode.run())
    fast, slow = logs
    for key in fast.columns:
        if key not in TIMING:
            np.testing.assert_array_equal(fast[key], slow[key], err_msg=key)
    assert not np.array_equal(fast["gen_ms"], slow["gen_ms"])  # the wall times do differ, and are reported


def test_wall_clock_mode_applies_a_reference_after_its_measured_time(static_human_scenario, monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(simulate.time, "perf_counter", clock)
    episode = _episode(static_human_scenario, 100.0, 0.0, timing="wall-clock", clock=clock, cost_s=0.0042)
    episode.run()
    for k, call in enumerate(episode.in_force):  # 4.2 ms of compute: in force 5 ticks after its call
        assert call == (0 if k < 5 else (k - 5) // 10 + 1), (k, call)


def test_budget_misses_and_realtime_ok_count_the_calls_slower_than_the_latency():
    gen_ms = np.array([1.0, 9.9, 10.0, 10.1, 30.0, 50.0] + [2.0] * 194)  # 3 of 200 calls slower than 10 ms
    assert realtime_columns(gen_ms, 0.01, 0.01) == {"latency_s": 0.01, "budget_s": 0.01, "budget_misses": 3,
                                                     "realtime_ok": False}
    assert realtime_columns(gen_ms[:-1], 0.01, 0.01)["budget_misses"] == 3  # 3 of 199: still above 1 %
    assert realtime_columns(np.r_[gen_ms, [2.0] * 100], 0.01, 0.01)["realtime_ok"]  # 3 of 300: within 1 %


def test_summary_reports_the_declared_latency_and_the_misses(static_human_scenario, monkeypatch):
    clock = FakeClock()
    monkeypatch.setattr(simulate.time, "perf_counter", clock)
    costs = itertools.cycle([0.002, 0.02])  # every other call slower than the declared 10 ms
    episode = _episode(static_human_scenario, 100.0, 0.01, clock=clock)
    episode.generator.make_step = (lambda inner: lambda obs: (clock.advance(next(costs)), inner(obs))[1])(
        episode.generator.make_step)
    log = episode.run()
    row = summarize(log, episode.robot, formulation="f", scenario="s", definition="khatib", seed=0)
    assert row["latency_s"] == 0.01 and row["budget_misses"] == 5 and row["realtime_ok"] is False
