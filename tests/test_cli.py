"""`mpc-mass robots` and `mpc-mass bench dynamics --json` from the command line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mpc_mass import load_robot
from mpc_mass.cli import main, robots_table
from mpc_mass.reflected_mass import reflected_mass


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


def test_bench_dynamics_json_has_the_documented_keys():
    command = [sys.executable, "-m", "mpc_mass.cli", "bench", "dynamics", "--json", "--robots", "ur5", "--batch", "50"]
    out = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    result = json.loads(out)
    (row,) = result["robots"]
    assert set(row) >= {"name", "nv", "pinocchio_mu_us", "compiled_mu_grad_us", "vm_mu_grad_us", "nodes_mu_grad",
                        "ratio"}
    assert row["name"] == "ur5" and row["nv"] == 6
    assert row["ratio"] == pytest.approx(row["compiled_mu_grad_us"] / row["pinocchio_mu_us"], rel=1e-2)


def test_unknown_robot_is_a_clear_cli_error(capsys):
    assert main(["robots", "kuka"]) == 2
    assert "known robots" in capsys.readouterr().err
