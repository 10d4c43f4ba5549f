"""`mpc-mass robots`, `mpc-mass bench dynamics --json` and the compare table from the command line."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from types import MappingProxyType

import numpy as np
import pytest

from mpc_mass import load_robot
from mpc_mass.cli import main
from mpc_mass.model.commands import robots_table
from mpc_mass.model.reflected_mass import reflected_mass


def test_robots_table_range_is_the_min_max_over_horizontal_directions():
    """Independent check: a dense scan with the scalar Pinocchio reference brackets the table's range."""
    row = robots_table(["lwr4plus"])[0]
    robot = load_robot("lwr4plus")
    values = [reflected_mass(robot, robot.q_home, [np.cos(a), np.sin(a), 0.0]) for a in np.linspace(0, 2 * np.pi, 73)]
    assert row["m_u_khatib_min"] <= min(values) + 1e-12 and max(values) <= row["m_u_khatib_max"] + 1e-12
    assert min(values) == pytest.approx(row["m_u_khatib_min"], rel=2e-3)
    assert max(values) == pytest.approx(row["m_u_khatib_max"], rel=2e-3)
    assert row["dof"] == 7 and row["ee_frame"] == "link_7"


def test_robots_command_prints_every_robot(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ("lwr4plus", "lwr4plus_cad", "panda", "xarm7", "jaco2", "ur5"):
        assert name in out


@pytest.mark.slow
def test_bench_dynamics_json_has_the_documented_keys():
    command = [sys.executable, "-m", "mpc_mass.cli", "bench", "dynamics", "--json", "--robots", "ur5", "--batch", "50"]
    out = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    result = json.loads(out)
    (row,) = result["robots"]
    assert set(row) >= {"name", "nv", "pinocchio_mu_us", "compiled_mu_grad_us", "vm_mu_grad_us", "nodes_mu_grad",
                        "ratio"}
    assert row["name"] == "ur5" and row["nv"] == 6
    assert {"ratio_min", "ratio_max"} <= set(row)  # the definition is checked by hand in tests/test_bench.py


def test_unknown_robot_is_a_clear_cli_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["robots", "kuka"])
    assert exc.value.code == 2
    assert "error: argument NAME: unknown robot 'kuka'; known robots: [" in capsys.readouterr().err


def test_compare_table_takes_headers_formats_and_counters_from_the_registry(monkeypatch, capsys, tmp_path):
    """A changed registry label / format shows in `mpc-mass compare`'s table; counters print generically."""
    from mpc_mass import compare as compare_module
    from mpc_mass.episode import columns

    base = {"robot": "lwr4plus", "scenario": "paper-circle", "duration_s": 1.0, "seed": 0, "definition": "khatib"}
    rows = [{**base, "formulation": "fixed", "m_u_min": 2.0, "m_u_max": 3.0, "m_u_mean": 2.5},
            {**base, "formulation": "mpc", "m_u_min": 1.5, "m_u_max": 2.123456, "m_u_mean": 2.0,
             "mpc_failures": 12, "oracle_search_failures": 399, "widget_resets": 2}]
    monkeypatch.setattr(compare_module, "run_compare", lambda request, echo, on_progress=None: (rows, {}, tmp_path))
    changed = dataclasses.replace(columns.REGISTRY["m_u_max"], label="highest m_u [kg]", fmt=".5f")
    monkeypatch.setattr(columns, "REGISTRY", MappingProxyType({**columns.REGISTRY, "m_u_max": changed}))
    assert main(["compare", "--no-oracle"]) == 0
    out = capsys.readouterr().out
    header = next(line for line in out.splitlines() if line.startswith("formulation"))
    assert header.split()[:6] == ["formulation", "m_u", "min", "[kg]", "highest", "m_u"]
    assert "2.12346*" in out and "3.00000 " in out
    assert "mpc: 12 failed MPC solves, 399 failed oracle searches, 2 widget resets" in out
    assert not any(line.startswith("fixed: ") for line in out.splitlines())  # no counters, no line
    assert f"  failed oracle searches: {columns.REGISTRY['oracle_search_failures'].description}" in out


@pytest.mark.slow
def test_compare_by_bare_name_without_oracle_writes_relative_paths(tmp_path, monkeypatch, capsys):
    """`--formulations fixed.toml` (a shipped file name) and `--no-oracle`: the message and config.json say so."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    assert main(["compare", "--formulations", "fixed.toml", "--duration", "0.2", "--no-oracle", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    wrote = next(line for line in printed.splitlines() if line.startswith("wrote "))
    assert "oracle/" not in wrote and "summary.csv" in wrote and not (out / "oracle").exists()
    assert "*" not in printed.split("\n\n")[1]  # one formulation: no "best of its column" marks
    assert "lowest of its column" not in printed
    config = (out / "config.json").read_text(encoding="utf-8")
    assert str(tmp_path) not in config and '"source": "formulations/fixed.toml"' in config


@pytest.mark.parametrize(
    "argv, message",
    [
        (["compare", "--formulations", "mpc_rti", "--scenario", "pick-place", "--no-oracle"],
         "do not apply to a 'path' task"),
    ],
    ids=["compare-formulation-task"],
)
def test_unknown_names_and_bad_values_exit_2_with_a_message(argv, message, tmp_path, capsys):
    """Errors found once the files are read (a bad name or number is argparse's: tests/test_cli_errors.py)."""
    out = tmp_path / "out"
    argv = argv + (["--out", str(out)] if argv[0] == "compare" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.splitlines()[-1].startswith("mpc-mass: error: ") and message in err, err
    assert "Traceback" not in err and not out.exists()  # nothing ran, nothing written


@pytest.mark.parametrize("argv", [["compare", "--definition", "seed"], ["bench", "nosuch"],
                                  ["compare", "--duration", "soon"], ["paper", "--unknown-flag"]])
def test_bad_choices_are_argparse_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "usage: mpc-mass" in err and "error:" in err


def test_paper_output_errors_exit_2_before_running(tmp_path, capsys, monkeypatch):
    """An existing file as the figures' folder, a folder as results.md, an unwritable folder: exit 2, no episode."""
    import mpc_mass.paper.build

    def no_episodes(*args, **kwargs):
        raise AssertionError("the paper's episodes ran before the output paths were checked")

    monkeypatch.setattr(mpc_mass.paper.build, "run_compare", no_episodes)
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    for argv, message in [
        (["paper", "--fast", "--out", str(a_file)], "is an existing file"),
        (["paper", "--fast", "--out", str(tmp_path / "figs"), "--results", str(tmp_path)], "is a folder"),
        (["paper", "--fast", "--out", str(a_file / "below")], "Not a directory"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("mpc-mass: error: ") and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]  # no compare/ folder, no figure

