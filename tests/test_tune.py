"""Fair tuning: the reported test score is a re-run of the chosen values on the test seeds; train and test seeds
are disjoint; every formulation gets the budget; the tuned file loads as the chosen formulation; bad files are named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.formulations import load_formulation
from mpc_mass.sweep import SweepFileError
from mpc_mass.sweep.tune import candidates, load_tune, patch_toml, run_tune, tune_from_dict

ROOT = Path(__file__).resolve().parents[1]
TINY = {  # 2 candidates x 2 train seeds of 0.3 s; 2 test seeds
    "scenarios": ["paper-circle"], "duration_s": 0.3, "randomise": True, "budget": 4,
    "train_seeds": [0, 1], "test_seeds": [50, 51], "search_seed": 3,
    "parameters": {"nullspace_gradient": {"settings.alpha": {"log_uniform": [0.5, 20.0]},
                                          "qp.kp_posture": {"uniform": [10.0, 400.0]}}},
}


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune")
    return out, run_tune(tune_from_dict(TINY, "tiny.toml"), out, scheduler="serial", progress=False)


@pytest.mark.slow
def test_test_score_is_a_rerun_of_the_chosen_values_on_the_test_seeds(tuned):
    from mpc_mass.episode.randomise import randomised
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode

    out, records = tuned
    r = records["nullspace_gradient"]
    assert set(r["train_seeds"]).isdisjoint(r["test_seeds"]) and r["train_episodes"] == 4 <= r["budget"]
    tuned_f = load_formulation(out / "nullspace_gradient_tuned.toml")
    assert tuned_f.name == "nullspace_gradient_tuned"
    assert tuned_f.settings.alpha == r["chosen"].get("settings.alpha", 0.5)
    assert tuned_f.qp_overrides.get("kp_posture", 100.0) == r["chosen"].get("qp.kp_posture", 100.0)
    scores = {}
    untuned = load_formulation("nullspace_gradient")
    for name, formulation in (("test_score", tuned_f), ("untuned_test_score", untuned)):
        values = []
        for seed in r["test_seeds"]:  # a fresh episode from the written file, outside the sweep engine
            scenario, _ = randomised(get_scenario("paper-circle").with_overrides(duration_s=0.3, seed=seed))
            log = run_episode(scenario, formulation, SimSettings(progress=False))
            values.append(float(np.mean(log.columns["m_u"])))  # m_u_mean: the mean over the ticks
        scores[name] = float(np.mean(values))
    assert scores == {"test_score": r["test_score"], "untuned_test_score": r["untuned_test_score"]}
    best = min(r["candidates"], key=lambda c: c["train_score"])
    assert best["values"] == r["chosen"] and best["train_score"] == r["train_score"]
    assert r["candidates"][0]["values"] == {}  # candidate 0: the formulation as declared
    text = (out / "nullspace_gradient_tuned.toml").read_text()
    assert "# Tuned by `mpc-mass tune`" in text and f"test_score: {json.dumps(r['test_score'])}" in text
    saved = json.loads((out / "tune.json").read_text())["results"]["nullspace_gradient"]
    assert saved["test_score"] == r["test_score"] and saved["chosen"] == r["chosen"]


def test_random_search_is_seeded_and_inside_the_ranges():
    spec = tune_from_dict({**TINY, "budget": 40}, "t.toml")
    cands = candidates(spec, 0)
    assert len(cands) == 20 and cands == candidates(spec, 0) and cands[0] == ()
    alphas = [dict(c)["settings.alpha"] for c in cands[1:]]
    assert all(0.5 <= a <= 20.0 for a in alphas) and len(set(alphas)) == 19
    other = tune_from_dict({**TINY, "budget": 40, "search_seed": 4}, "t.toml")
    assert candidates(other, 0)[1:] != cands[1:]


def test_grid_search_spans_every_combination_within_the_budget():
    grid = {"nullspace_gradient": {"settings.alpha": {"choice": [0.25, 0.5, 1.0]},
                                   "settings.iterations": {"choice": [1, 2]}}}
    spec = tune_from_dict({**TINY, "search": "grid", "budget": 12, "parameters": grid}, "g.toml")
    cands = candidates(spec, 0)
    assert len(cands) == 6 and len(set(cands)) == 6
    assert all(isinstance(dict(c)["settings.iterations"], int) for c in cands)
    with pytest.raises(SweepFileError, match="needs 12 episodes, more than the budget of 10"):
        tune_from_dict({**TINY, "search": "grid", "budget": 10, "parameters": grid}, "g.toml")


@pytest.mark.parametrize("change, words", [
    ({"test_seeds": [1, 2]}, ["train_seeds and test_seeds must be disjoint", "[1]"]),
    ({"budget": 1}, ["budget", "fewer than one candidate costs (2"]),
    ({"metric": "cells"}, ["metric", "'cells'", "lower is better"]),
    ({"search": "bayes"}, ["search", "'bayes'", "random", "grid"]),
    ({"parameters": {"nullspace_gradient": {"settings.alpah": {"uniform": [0.1, 1.0]}}}},
     ["parameters.nullspace_gradient.settings.alpah", "settings.alpha"]),
    ({"parameters": {"nullspace_gradient": {"settings.alpha": {"uniform": [-1.0, 1.0]}}}},
     ["parameters.nullspace_gradient.settings.alpha", "-1.0", "not valid"]),
    ({"parameters": {"nullspace_gradient": {"settings.alpha": {"beta": [1, 2]}}}},
     ["settings.alpha", "uniform", "log_uniform", "choice"]),
    ({"budjet": 3}, ["unknown keys ['budjet']", "budget"]),
])
def test_bad_tune_file_names_the_key(change, words):
    with pytest.raises(SweepFileError) as info:
        tune_from_dict({**TINY, **change}, "bad_tune.toml")
    message = str(info.value)
    assert "bad_tune.toml" in message
    for word in words:
        assert word in message, (word, message)


def test_patch_toml_sets_existing_new_and_nested_keys():
    import tomllib

    text = 'generator = "mpc"\n\n[settings]\nalpha = 0.5  # c\n\n[settings.ocp]\nhorizon = 10\n'
    for key, value in (("settings.alpha", 0.7), ("settings.beta", True), ("settings.ocp.horizon", 20),
                       ("qp.kp_posture", 50.0), ("latency_s", 0.002), ("settings.ocp.w", "x")):
        text = patch_toml(text, key, value)
    assert tomllib.loads(text) == {"generator": "mpc", "latency_s": 0.002, "qp": {"kp_posture": 50.0},
                                   "settings": {"alpha": 0.7, "beta": True, "ocp": {"horizon": 20, "w": "x"}}}


def test_shipped_tune_files_are_fair_and_valid():
    """Both shipped tunes: randomised people, disjoint train and test seeds, the same budget and seeds; the moving
    one tunes on pick-place people other than the scored seed 0, by task time."""
    spec = load_tune(ROOT / "studies" / "sweeps" / "tune_nullspace_gradient.toml")
    assert set(spec.train_seeds).isdisjoint(spec.test_seeds) and spec.randomise
    assert spec.budget % spec.episodes_per_candidate == 0
    assert {p.key for p in spec.parameters[0]} == {"settings.alpha", "qp.kp_posture", "qp.weight_posture"}
    moving = load_tune(ROOT / "studies" / "sweeps" / "tune_nullspace_gradient_motion.toml")
    assert (moving.budget, moving.train_seeds, moving.test_seeds) == (spec.budget, spec.train_seeds, spec.test_seeds)
    assert moving.randomise and moving.metric == "task_time_s" and moving.scenarios == ("pick-place",)
    assert 0 not in moving.train_seeds + moving.test_seeds
    assert {p.key for p in moving.parameters[0]} == {"settings.alpha"}
    path_mpc = load_tune(ROOT / "studies" / "sweeps" / "tune_mpc_path.toml")
    assert (path_mpc.budget, path_mpc.train_seeds, path_mpc.test_seeds, path_mpc.metric, path_mpc.scenarios,
            path_mpc.duration_s, path_mpc.randomise) == (moving.budget, moving.train_seeds, moving.test_seeds,
                                                         moving.metric, moving.scenarios, moving.duration_s, True)
    assert {p.key for p in path_mpc.parameters[0]} == {"settings.ocp.w_velocity", "settings.ocp.w_acceleration"}


def test_cli_tune(tmp_path, capsys):
    from mpc_mass.cli import main

    path = tmp_path / "t.toml"
    path.write_text('scenarios = ["paper-circle"]\nduration_s = 0.2\nbudget = 2\ntrain_seeds = [0]\n'
                    'test_seeds = [1]\n[parameters.fixed]\n"qp.kp_posture" = { uniform = [10.0, 200.0] }\n')
    assert main(["tune", str(path), "--scheduler", "serial", "--out", str(tmp_path / "o")]) == 0
    printed = capsys.readouterr().out
    assert "fixed: chose" in printed and "2 training episodes" in printed
    assert (tmp_path / "o" / "fixed_tuned.toml").is_file()
    path.write_text(path.read_text().replace("test_seeds = [1]", "test_seeds = [0]"))
    assert main(["tune", str(path), "--scheduler", "serial"]) == 2
    assert "must be disjoint" in capsys.readouterr().err


def test_the_shipped_moving_gradient_is_its_committed_tuning():
    """`nullspace_gradient_motion.toml` carries the α its committed tuning chose (to 2 decimals); its tuning was
    scored on held-out people, none of them the scored seed."""
    record = json.loads((ROOT / "paper" / "sweeps" / "tune_nullspace_gradient_motion" / "tune.json").read_text())
    result = record["results"]["nullspace_gradient_motion"]
    assert result["metric"] == "task_time_s" and 0 not in result["train_seeds"] + result["test_seeds"]
    shipped = load_formulation("nullspace_gradient_motion")
    assert shipped.settings.alpha == round(result["chosen"]["settings.alpha"], 2)
    assert result["candidates"][0]["values"] == {}  # candidate 0: the file as it was, α = 3.0


def test_the_shipped_path_mpc_is_its_committed_tuning():
    """`mpc_path.toml` carries the weights its committed tuning chose (3 significant digits), and its best candidates
    lie at the lower edge of the searched `w_velocity` range (docs/sweeps.md says so)."""
    record = json.loads((ROOT / "paper" / "sweeps" / "tune_mpc_path" / "tune.json").read_text())
    result = record["results"]["mpc_path"]
    assert result["metric"] == "task_time_s" and 0 not in result["train_seeds"] + result["test_seeds"]
    ocp = load_formulation("mpc_path").settings.ocp
    for key, value in result["chosen"].items():
        assert getattr(ocp, key.rsplit(".", 1)[1]) == float(f"{value:.3g}"), key
    assert result["candidates"][0]["values"] == {}  # candidate 0: the file as it was (0.1, 1e-4)
    # "its best candidates lie at the lower edge of the searched w_velocity range": the two best, within 1.3 × its
    # lower end
    low = load_tune(ROOT / "studies" / "sweeps" / "tune_mpc_path.toml").parameters[0]
    low = next(p for p in low if p.key == "settings.ocp.w_velocity").distribution.args[0]
    best = sorted(result["candidates"][1:], key=lambda c: c["train_score"])[:2]
    assert all(c["values"]["settings.ocp.w_velocity"] < 1.3 * low for c in best)
