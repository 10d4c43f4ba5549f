"""Usage errors name the flag the user typed and suggest the shipped name meant (issue "A newcomer's first hour",
items 5 and 6)."""

from __future__ import annotations

import pytest

from mpc_mass.cli import main

ROBOTS = "known robots: ['jaco2', 'lwr4plus', 'lwr4plus_cad', 'panda', 'ur5', 'xarm7']"


@pytest.mark.parametrize("argv, error", [
    (["compare", "--duration", "-1"], "argument --duration: must be a positive number, got '-1'"),
    (["compare", "--duration", "0"], "argument --duration: must be a positive number, got '0'"),
    (["compare", "--duration", "nan"], "argument --duration: must be a positive number, got 'nan'"),
    (["compare", "--seed", "-3"], "argument --seed: must be an integer >= 0, got '-3'"),
    (["compare", "--seed", "1.5"], "argument --seed: expected an integer, got '1.5'"),
    (["compare", "--oracle-every", "0"], "argument --oracle-every: must be a positive number, got '0'"),
    (["compare", "--workers", "0"], "argument --workers: must be an integer >= 1, got '0'"),
    (["compare", "--robot", "pandaa"], f"argument --robot: unknown robot 'pandaa' (did you mean 'panda'?); {ROBOTS}"),
    (["compare", "--robot", "kuka"], f"argument --robot: unknown robot 'kuka'; {ROBOTS}"),
    (["compare", "--scenario", "paper-circel"],
     "argument --scenario: unknown scenario 'paper-circel' (did you mean 'paper-circle'?); known scenarios: ["),
    (["compare", "--formulations", "fixed", "nulspace_gradient"],
     "argument --formulations: unknown formulation 'nulspace_gradient' (did you mean 'nullspace_gradient'"),
    (["compare", "--formulations", "no_such_formulation.toml"],
     "argument --formulations: unknown formulation 'no_such_formulation.toml'; known formulations: ['fixed', "),
    (["bench", "sim", "--formulation", "fixd"],
     "argument --formulation: unknown formulation 'fixd' (did you mean 'fixed'?)"),
    (["bench", "sim", "--duration", "-5"], "argument --duration: must be a positive number, got '-5'"),
    (["bench", "dynamics", "--robots", "ur5", "kuka"], f"argument --robots: unknown robot 'kuka'; {ROBOTS}"),
    (["bench", "mpc", "--horizons", "0"], "argument --horizons: must be an integer >= 1, got '0'"),
    (["bench", "sweep", "--workers", "1", "0"], "argument --workers: must be an integer >= 1, got '0'"),
    (["clairvoyant", "--scenario", "aproach"],
     "argument --scenario: unknown scenario 'aproach' (did you mean 'approach'?)"),
    (["clairvoyant", "--sweep", "x", "--humans", "0"], "argument --humans: must be an integer >= 1, got '0'"),
    (["clairvoyant", "--scenario", "approach", "--knot-dt", "-0.1"],
     "argument --knot-dt: must be a positive number, got '-0.1'"),
    (["robots", "lwr4plus", "pandaa"], "argument NAME: unknown robot 'pandaa' (did you mean 'panda'?)"),
    (["animate", "run", "--out", "x.gif", "--fps", "0"], "argument --fps: must be a positive number, got '0'"),
])
def test_a_bad_value_is_a_usage_error_naming_the_flag(argv, error, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith(f"usage: mpc-mass {argv[0]}"), err
    assert f"mpc-mass {argv[0]}: error: {error}" in err, err


def test_a_file_path_is_still_accepted_where_a_name_is(tmp_path, capsys):
    """--robot takes a URDF or robot TOML, --formulations and --scenario a TOML file: only unknown names are refused."""
    from mpc_mass.shipped import shipped_dir
    from mpc_mass.shipped.arguments import formulation_name, robot_name, scenario_name

    urdf = tmp_path / "arm.urdf"
    urdf.write_text("<robot/>")
    assert robot_name(str(urdf)) == str(urdf) and robot_name("panda") == "panda"
    assert formulation_name(str(shipped_dir("formulations") / "fixed.toml")).endswith("fixed.toml")
    assert scenario_name("approach.toml") == "approach.toml"
    with pytest.raises(SystemExit):
        main(["compare", "--robot", str(tmp_path / "notes.txt")])
    assert "unknown robot" in capsys.readouterr().err  # neither a name nor a .urdf / .toml file


@pytest.mark.parametrize("load, name, message", [
    ("formulation", "nulspace_gradient", "unknown formulation 'nulspace_gradient' (did you mean 'nullspace_gradient'"),
    ("scenario", "paper-circel", "unknown scenario 'paper-circel' (did you mean 'paper-circle'?); known scenarios: "
                                 "['approach', 'paper-circle', "),
    ("robot", "pandaa", f"unknown robot 'pandaa' (did you mean 'panda'?); {ROBOTS}"),
    ("robot", "lwr4plus-cad", "unknown robot 'lwr4plus-cad' (did you mean 'lwr4plus_cad' or 'lwr4plus'?)"),
])
def test_the_loaders_suggest_the_shipped_name_meant(load, name, message):
    """The suggestion is in the loaders' own errors, so a notebook gets it too."""
    from mpc_mass import load_robot
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.formulations import load_formulation

    loader = {"formulation": load_formulation, "scenario": get_scenario, "robot": load_robot}[load]
    with pytest.raises((ValueError, OSError)) as info:
        loader(name)
    assert message in str(info.value)
