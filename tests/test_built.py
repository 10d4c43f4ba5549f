"""`mpc_mass.posture.built`: an MPC's transcription built once per process and settings, reused by later episodes
without changing them (against a fresh build), and never handed to other settings or another robot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import load_formulation
from mpc_mass.posture.built import built_once, clear_built

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("name", ["mpc_rti_fast", "mpc"])
def test_a_reused_transcription_gives_the_fresh_builds_episode(name):
    scenario = get_scenario("paper-circle").with_overrides(duration_s=0.25)
    formulation = load_formulation(name)
    clear_built()
    first = Episode(scenario, formulation, SimSettings(progress=False))
    second = Episode(scenario, formulation, SimSettings(progress=False))
    assert second.generator.solver is first.generator.solver  # reused, not rebuilt
    logs = [first.run(), second.run()]
    clear_built()
    fresh = Episode(scenario, formulation, SimSettings(progress=False))
    assert fresh.generator.solver is not first.generator.solver
    logs.append(fresh.run())
    for column in ("q", "v", "tau", "m_u"):
        for log in logs[1:]:
            assert np.array_equal(log[column], logs[0][column]), column


def test_other_settings_or_another_robot_build_anew():
    scenario = get_scenario("paper-circle")
    robot = scenario.load_robot()
    other = get_scenario("pick-place").load_robot()  # the same arm with pick-place's payload
    assert robot.fingerprint != other.fingerprint
    clear_built()
    calls = []

    def build():
        calls.append(1)
        return object()

    a = built_once("kind", robot, (1.0,), build)
    assert built_once("kind", robot, (1.0,), build) is a and len(calls) == 1
    assert built_once("kind", robot, (2.0,), build) is not a
    assert built_once("kind", other, (1.0,), build) is not a
    assert built_once("kind", dataclasses.replace(robot, v_max=robot.v_max * 0.5), (1.0,), build) is not a
    assert len(calls) == 4
    clear_built()
