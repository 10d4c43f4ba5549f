"""Usage errors name the flag the user typed and suggest the shipped name meant; `compare --out` refuses a folder it
would mix runs in (issue "A newcomer's first hour", items 5 and 6)."""

from __future__ import annotations

import json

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
     "argument --scenario: unknown scenario 'paper-circel' (did you mean 'paper-circle' or 'xarm7-circle'?); "
     "known scenarios: ["),
    (["compare", "--formulations", "fixed", "nulspace_gradient"],
     "argument --formulations: unknown formulation 'nulspace_gradient' (did you mean 'nullspace_gradient'"),
    (["compare", "--formulations", "no_such_formulation.toml"],
     "argument --formulations: unknown formulation 'no_such_formulation.toml'; known formulations: "
     "['branch_following', "),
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
    (["sweep", "smok"], "argument SWEEP: unknown sweep 'smok' (did you mean 'smoke'?); known sweeps: ['lwr4plus', "),
    (["sweep", "tune_mpc_path"], "argument SWEEP: unknown sweep 'tune_mpc_path'; known sweeps: ['lwr4plus', "),
    (["sweep", "smoke.toml", "--workers", "-2"], "argument --workers: must be an integer >= 1, got '-2'"),
    (["tune", "tune_mpc_pat"], "argument TUNE: unknown tune 'tune_mpc_pat' (did you mean 'tune_mpc_path'?); known"
     " tunes: ['tune_mpc_path', 'tune_nullspace_gradient', 'tune_nullspace_gradient_motion', 'tune_side_pass_pfl']"),
    (["bench", "sweep", "--sweep", "pick-place"],
     "argument --sweep: unknown sweep 'pick-place' (did you mean 'pick_place' or 'pick_place_pfl'?)"),
    (["animate", "run", "--out", "x.gif", "--fps", "0"], "argument --fps: must be a positive number, got '0'"),
    (["path-clairvoyant", "side-pass-pfl", "--samples", "0"], "argument --samples: must be an integer >= 1, got '0'"),
    (["path-clairvoyant", "side-pass-pf"],
     "argument SCENARIO: unknown scenario 'side-pass-pf' (did you mean 'side-pass-pfl'"),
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
    ("scenario", "paper-circel", "unknown scenario 'paper-circel' (did you mean 'paper-circle' or 'xarm7-circle'?); "
                                 "known scenarios: ['approach', 'paper-circle', "),
    ("robot", "pandaa", f"unknown robot 'pandaa' (did you mean 'panda'?); {ROBOTS}"),
    ("robot", "lwr4plus-cad", "unknown robot 'lwr4plus-cad' (did you mean 'lwr4plus_cad' or 'lwr4plus'?)"),
    ("sweep", "pandas.toml", "unknown sweep 'pandas.toml' (did you mean 'panda'?); known sweeps: ['lwr4plus', "),
    ("tune", "tune_nullspace", "unknown tune 'tune_nullspace' (did you mean 'tune_nullspace_gradient'"),
])
def test_the_loaders_suggest_the_shipped_name_meant(load, name, message):
    """The suggestion is in the loaders' own errors, so a notebook gets it too."""
    from mpc_mass import load_robot
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.formulations import load_formulation
    from mpc_mass.sweep import load_sweep
    from mpc_mass.sweep.tune import load_tune

    loader = {"formulation": load_formulation, "scenario": get_scenario, "robot": load_robot, "sweep": load_sweep,
              "tune": load_tune}[load]
    with pytest.raises((ValueError, OSError)) as info:
        loader(name)
    assert message in str(info.value)


# ------------------------------------------------------------------------------------------------------ --out
@pytest.fixture
def no_run(monkeypatch):
    """Make a compare that gets past its checks fail loudly: the refusals below must come first."""
    import mpc_mass.compare
    import mpc_mass.estimate

    def boom(*args, **kwargs):
        raise AssertionError("compare got past its --out check")

    monkeypatch.setattr(mpc_mass.estimate, "expected_duration_s", boom)
    monkeypatch.setattr(mpc_mass.compare, "run_compare", boom)


def _previous_run(folder, formulations=("fixed", "nullspace_gradient")):
    """Write what a compare run leaves in `folder` (its config.json, logs, oracle, figures, summary)."""
    (folder / "logs").mkdir(parents=True)
    (folder / "oracle").mkdir()
    (folder / "figures").mkdir()
    for name in formulations:
        (folder / "logs" / f"{name}.csv").write_text("t\n0\n")
        (folder / "oracle" / f"{name}.csv").write_text("t\n0\n")
    (folder / "figures" / "tradeoff.png").write_bytes(b"png")
    (folder / "config.json").write_text(json.dumps({"formulations": [], "oracle": {}, "sim": {}}))
    (folder / "summary.csv").write_text("formulation\n" + "\n".join(formulations) + "\n")
    (folder / "clairvoyant.csv").write_text("t\n")


def _tree(folder) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_out_naming_a_file_is_refused_naming_out(tmp_path, capsys, no_run, overwrite):
    a_file = tmp_path / "results.txt"
    a_file.write_text("x")
    for out, why in [(a_file, "is an existing file, not a folder"),
                     (a_file / "run", f"is below {a_file}, an existing file, not a folder")]:
        assert main(["compare", "--out", str(out), *overwrite]) == 2
        err = capsys.readouterr().err
        assert err == f"mpc-mass: error: --out {out}: {why}; give a folder\n"  # nothing before: no duration line
    assert a_file.read_text() == "x"


def test_out_naming_a_filled_folder_is_refused_without_overwrite(tmp_path, capsys, no_run):
    run = tmp_path / "run"
    _previous_run(run)
    before = _tree(run)
    assert main(["compare", "--out", str(run)]) == 2
    assert capsys.readouterr().err == (f"mpc-mass: error: --out {run}: the folder exists and is not empty; give"
                                       " --overwrite to replace the compare run in it, or choose another folder\n")
    assert _tree(run) == before


def test_overwrite_refuses_a_folder_that_holds_no_compare_run(tmp_path, capsys, no_run):
    """--overwrite never empties a folder compare did not write: `--out . --overwrite` in a project is refused."""
    folder = tmp_path / "project"
    (folder / "figures").mkdir(parents=True)
    (folder / "figures" / "mine.png").write_bytes(b"png")
    (folder / "config.json").write_text('{"not": "a compare run"}')
    before = _tree(folder)
    assert main(["compare", "--out", str(folder), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mpc-mass: error: --out {folder}: --overwrite replaces a previous compare run, and this"
                          " folder holds none"), err
    assert _tree(folder) == before


def test_an_empty_existing_folder_is_accepted(tmp_path, monkeypatch, capsys):
    import mpc_mass.compare

    empty = tmp_path / "empty"
    empty.mkdir()
    row = {"robot": "lwr4plus", "scenario": "paper-circle", "duration_s": 0.2, "seed": 0, "definition": "khatib",
           "formulation": "fixed"}
    monkeypatch.setattr(mpc_mass.compare, "run_compare", lambda request, echo, on_progress=None: ([row], {}, empty))
    assert main(["compare", "--formulations", "fixed", "--duration", "0.2", "--no-oracle", "--out", str(empty)]) == 0
    assert "expected duration" in capsys.readouterr().err


@pytest.mark.slow
def test_overwrite_replaces_the_previous_run_and_keeps_other_files(tmp_path, capsys):
    """A run of fixed alone over a run of fixed and the gradient: no stale log, oracle or bound is left behind (a
    replay would show them); a file of the user's stays."""
    run = tmp_path / "run"
    _previous_run(run)
    (run / "notes.md").write_text("mine")
    assert main(["compare", "--formulations", "fixed", "--duration", "0.2", "--no-oracle", "--workers", "1",
                 "--out", str(run), "--overwrite"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("timing 0.3 s of `fixed`") and err[1].startswith("expected duration: roughly")
    assert err[2] == (f"--overwrite: removed the previous run's summary.csv, figures, oracle, logs, clairvoyant.csv,"
                      f" config.json from {run}")
    assert sorted(p.name for p in (run / "logs").iterdir()) == ["fixed.parquet"]
    assert not (run / "oracle").exists() and not (run / "clairvoyant.csv").exists()
    assert (run / "notes.md").read_text() == "mine"
    assert (run / "summary.csv").read_text().splitlines()[1].startswith("fixed,")
    assert json.loads((run / "config.json").read_text())["formulations"][0]["name"] == "fixed"


def test_path_clairvoyant_refuses_a_hold_task_naming_the_command_for_it(capsys):
    assert main(["path-clairvoyant", "paper-circle"]) == 2
    err = capsys.readouterr().err
    assert "scenario 'paper-circle'" in err and "path-clairvoyant needs a path task (task.kind = 'path'), got 'hold'" \
        in err and "a hold task: mpc-mass clairvoyant" in err, err


def test_clairvoyant_out_naming_a_file_is_refused_naming_out(tmp_path, capsys, monkeypatch):
    """`clairvoyant --scenario X --out FILE`: refused before the bound is solved (its folder is meant to be
    rewritten, so an existing folder is fine)."""
    import mpc_mass.bounds.files

    monkeypatch.setattr(mpc_mass.bounds.files, "solve_into", lambda *a, **k: pytest.fail("the bound was solved"))
    a_file = tmp_path / "bound.csv"
    a_file.write_text("x")
    assert main(["clairvoyant", "--scenario", "approach", "--out", str(a_file)]) == 2
    err = capsys.readouterr().err
    assert err == f"mpc-mass: error: --out {a_file}: is an existing file, not a folder; give a folder\n"
