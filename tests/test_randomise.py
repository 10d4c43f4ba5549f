"""Per-seed randomisation of the human (`[human.random]`): reproducible per seed, different across seeds, inside the
declared support, with the declared distribution; off unless asked (the shipped experiment is unchanged); the
draws reach the episode's motion and the sweep's rows; bad tables are named."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.episode.randomise import Distribution, draw_params, human_rng, randomised
from mpc_mass.episode.scenarios import ScenarioError, get_scenario, load_scenario, scenario_path
from mpc_mass.episode.simulate import Episode, SimSettings, run_episode
from mpc_mass.formulations import load_formulation

ROOT = Path(__file__).resolve().parents[1]


def _without_random(tmp_path: Path, name: str) -> Path:
    """Return a copy of a shipped scenario file without its `[human.random]` table (the file as it was before)."""
    text = scenario_path(name).read_text()
    text = re.sub(r"\n\[human\.random\]\n(?:[^\[\n].*\n?)*", "\n", text)
    assert "[human.random]" not in text and "uniform" not in text
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", ["paper-circle", "approach"])
def test_draws_are_reproducible_different_across_seeds_and_inside_the_support(name):
    scenario = get_scenario(name)
    assert scenario.human.random, f"{name} declares [human.random]"
    draws = [randomised(scenario.with_overrides(seed=s))[1] for s in range(200)]
    assert draws[7] == randomised(scenario.with_overrides(seed=7))[1] == randomised(scenario, seed=7)[1]
    for key, dist in scenario.human.random.items():
        values = np.array([d[key] for d in draws])
        low, high = dist.support()
        assert np.all(values >= low) and np.all(values <= high), key
        assert len(set(values.tolist())) > 150, key  # different across seeds (clipping may repeat a bound)


def test_distributions_have_their_declared_moments():
    rng_draws = {  # 4000 seeds of each kind, checked against the distributions' textbook moments
        "u": Distribution("uniform", (1.0, 1.4)),
        "n": Distribution("normal", (0.38, 0.05)),
        "c": Distribution("choice", (1.0, 2.0, 5.0)),
    }
    draws = [draw_params(rng_draws, s) for s in range(4000)]
    u = np.array([d["u"] for d in draws])
    n = np.array([d["n"] for d in draws])
    c = np.array([d["c"] for d in draws])
    assert u.mean() == pytest.approx(1.2, abs=0.01) and u.var() == pytest.approx(0.4**2 / 12, rel=0.08)
    assert n.mean() == pytest.approx(0.38, abs=0.003) and n.std() == pytest.approx(0.05, rel=0.05)
    assert set(c.tolist()) == {1.0, 2.0, 5.0}
    assert [np.mean(c == v) for v in (1.0, 2.0, 5.0)] == pytest.approx([1 / 3] * 3, abs=0.03)
    clipped = Distribution("normal", (0.38, 0.05), clip=(0.35, 0.4))
    values = np.array([clipped.draw(human_rng(s, "x")) for s in range(2000)])
    assert values.min() == 0.35 and values.max() == 0.4  # both tails clipped to the bound
    assert np.mean(values == 0.4) == pytest.approx(1 - 0.6554, abs=0.03)  # P(z > 0.4) = 1 - Phi(0.4)


def test_each_key_has_its_own_stream_independent_of_the_sensor():
    one = draw_params({"a": Distribution("uniform", (0.0, 1.0))}, 3)
    two = draw_params({"a": Distribution("uniform", (0.0, 1.0)), "b": Distribution("uniform", (0.0, 1.0))}, 3)
    assert one["a"] == two["a"] and two["a"] != two["b"]  # adding a key does not change the others' draws
    ours = human_rng(3, "a").random(4)
    sensor = [np.random.default_rng((3, k)).random(4) for k in range(2000)]  # the sensor's (seed, tick) streams
    sensor += [np.random.default_rng((3, k, 0xD809)).random(4) for k in range(200)]  # its dropout streams
    sensor.append(np.random.default_rng(3).random(4))
    assert not any(np.array_equal(ours, s) for s in sensor)


@pytest.mark.parametrize("name", ["paper-circle", "approach"])
def test_an_unrandomised_run_is_the_declared_experiment_bit_identical(name, tmp_path):
    shipped = get_scenario(name).with_overrides(duration_s=0.2)
    before = load_scenario(_without_random(tmp_path, name)).with_overrides(duration_s=0.2)
    assert shipped.human.params == before.human.params and not before.human.random
    fixed = load_formulation("fixed")
    a = run_episode(shipped, fixed, SimSettings(progress=False))
    b = run_episode(before, fixed, SimSettings(progress=False))
    for key in a.columns:
        if key not in ("gen_ms", "qp_ms"):  # wall clock
            assert np.array_equal(a.columns[key], b.columns[key]), key


def test_the_drawn_parameters_drive_the_episodes_human():
    scenario, drawn = randomised(get_scenario("paper-circle").with_overrides(seed=5, duration_s=0.1))
    assert set(drawn) == {"radius", "speed", "phase0"} and drawn["radius"] != 1.2
    episode = Episode(scenario, load_formulation("fixed"), SimSettings(progress=False))
    r, v, p0 = drawn["radius"], drawn["speed"], drawn["phase0"]
    for t in (0.0, 3.0, 11.0):  # the circle by hand: angle p0 + v t / r
        x, y, _ = episode.motion.pose(t)
        assert (x, y) == pytest.approx((r * math.cos(p0 + v * t / r), r * math.sin(p0 + v * t / r)), abs=1e-12)


BASE = """robot = "lwr4plus"
[human]
motion = "circle"
[human.params]
radius = 1.2
speed = 0.3
[human.random]
"""


@pytest.mark.parametrize("line, words", [
    ("radius = { gauss = [1.0, 0.1] }", ["human.random.radius", "uniform", "normal", "choice"]),
    ("radious = { uniform = [1.0, 1.4] }", ["human.random", "radious", "[human.params]", "radius"]),
    ("radius = { uniform = [1.4, 1.0] }", ["human.random.radius.uniform", "low < high"]),
    ("radius = { uniform = [1.0, 1.4], clip = [1.0, 1.2] }", ["human.random.radius.clip", "only a normal"]),
    ("speed = { normal = [0.3, -0.1] }", ["human.random.speed.normal", "std > 0"]),
    ("radius = { uniform = [-1.0, 1.4] }", ["human.random.radius", "-1.0", "radius"]),
    ("radius = 1.3", ["human.random.radius", "inline table"]),
    ("speed = { choice = [] }", ["human.random.speed.choice", "list of numbers"]),
])
def test_bad_random_table_names_file_key_and_kinds(tmp_path, line, words):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + line + "\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message, (word, message)


def test_a_sweep_records_the_draws_of_each_seed(tmp_path):
    from mpc_mass.sweep import run_sweep, sweep_from_dict
    from mpc_mass.sweep.storage import read_cell

    spec = sweep_from_dict({"scenarios": ["paper-circle"], "formulations": ["fixed"], "seeds": [0, 1],
                            "duration_s": 0.2, "randomise": True}, "r.toml")
    result = run_sweep(spec, tmp_path, scheduler="serial", progress=False)
    scenario = get_scenario("paper-circle")
    for row in result.rows:
        drawn = randomised(scenario, seed=row["seed"])[1]
        assert {k: row[f"human_{k}"] for k in drawn} == drawn
        assert read_cell(tmp_path, row["cell_id"])["human_params"] == {**scenario.human.params, **drawn}
    assert result.rows[0]["m_u_mean"] != result.rows[1]["m_u_mean"]  # other humans, other masses
    plain = sweep_from_dict({"scenarios": ["paper-circle"], "formulations": ["fixed"], "seeds": [0],
                             "duration_s": 0.2}, "p.toml").cells()[0]
    assert plain.id != spec.cells()[0].id and "randomise" not in plain.describe()


def test_randomise_needs_distributions(tmp_path):
    from mpc_mass.sweep import SweepFileError, load_sweep

    scen = tmp_path / "plain.toml"
    scen.write_text(BASE.replace("[human.random]\n", ""))
    path = tmp_path / "s.toml"
    path.write_text(f'scenarios = ["{scen}"]\nformulations = ["fixed"]\nseeds = [0]\nrandomise = true\n')
    with pytest.raises(SweepFileError, match=r"randomise = true.*no \[human.random\]"):
        load_sweep(path)
    path.write_text('scenarios = ["paper-circle"]\nformulations = ["fixed"]\nseeds = [0]\nrandomise = "yes"\n')
    with pytest.raises(SweepFileError, match="randomise: expected true or false"):
        load_sweep(path)


def test_pick_place_draws_its_person_within_the_declared_ranges_and_runs_as_declared_otherwise():
    """pick-place's [human.random]: the person's place, reach azimuth and phase drawn per seed inside their ranges
    (by hand from the file), every other parameter as declared; the scenario itself keeps its declared values."""
    scenario = get_scenario("pick-place")
    declared = dict(scenario.human.params)
    assert declared["x"] == 0.95 and declared["y"] == 0.40 and declared["phase"] == 0.0
    ranges = {"x": (0.85, 1.05), "y": (0.30, 0.50), "azimuth": (-0.8, -0.4), "phase": (0.0, 8.0)}
    seen = []
    for seed in (20000, 20001, 10000):
        drawn_scenario, drawn = randomised(scenario, seed)
        assert set(drawn) == set(ranges)
        for key, (low, high) in ranges.items():
            assert low <= drawn[key] < high
        assert {k: v for k, v in drawn_scenario.human.params.items() if k not in ranges} == {
            k: v for k, v in declared.items() if k not in ranges}
        seen.append(drawn["x"])
    assert len(set(seen)) == 3 and scenario.human.params == declared
