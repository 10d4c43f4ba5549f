"""Shared fixtures: the seed's robot and scenario, a static human, the shipped formulation files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

# imported by the tests/test_control*.py files, and loaded by them as a fixture plugin: rewrite its asserts too
pytest.register_assert_rewrite("control_support")

from mpc_mass import load_robot  # noqa: E402
from mpc_mass.episode.scenarios import Baselines, HumanSpec, PathTask, Waypoint, get_scenario  # noqa: E402
from mpc_mass.formulations import shipped_formulations  # noqa: E402


@pytest.fixture(scope="session")
def lwr4plus():
    """The seed's robot (ISIR inertias)."""
    return load_robot("lwr4plus")


@pytest.fixture(scope="session")
def paper_circle():
    """The seed's experiment: lwr4plus holds a flange pose while the human walks a 1.2 m circle (20 s)."""
    return get_scenario("paper-circle")


@pytest.fixture(scope="session")
def static_human_scenario(paper_circle):
    """The seed's pose and start with a human standing still 1.2 m from the base at +y (0.4 s)."""
    human = HumanSpec("circle", {"radius": 1.2, "speed": 0.0, "phase0": 1.5707963267948966})
    return dataclasses.replace(paper_circle, name="static-human", human=human, duration_s=0.4)


@pytest.fixture(scope="session")
def short_leg():
    """Return a builder: a path scenario cut to one `length` m leg from its first waypoint toward its second (one
    cycle back and forth, no stored baselines)."""

    def build(name: str, length: float = 0.15):
        base = get_scenario(name)
        a, b = (np.array(w.position_m) for w in base.task.waypoints)
        end = a + length * (b - a) / np.linalg.norm(b - a)
        task = PathTask((base.task.waypoints[0], Waypoint(tuple(end), base.task.waypoints[0].rpy_deg)),
                        base.task.peak_speed_m_s, base.task.accel_limit_m_s2, cycles=1)
        return dataclasses.replace(base, task=task, baselines=Baselines())

    return build


def pytest_configure(config):
    """Register the `slow` marker here too: the wheel's CI stage runs tests away from pyproject.toml."""
    config.addinivalue_line("markers", "slow: episodes, sweeps, notebooks and the paper (`-m 'not slow'` skips them)")


def pytest_generate_tests(metafunc):
    """Parametrise `shipped_formulation` over every formulation file shipped with the package (by stem)."""
    if "shipped_formulation" in metafunc.fixturenames:
        paths = shipped_formulations()
        metafunc.parametrize("shipped_formulation", paths, ids=[p.stem for p in paths], scope="module")
