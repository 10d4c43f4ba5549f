"""The data folders shipped with the package are the repository's top-level folders, found by importlib.resources."""

from __future__ import annotations

from pathlib import Path

import pytest

from mpc_mass.shipped import shipped_dir

ROOT = Path(__file__).resolve().parents[1]


FOLDERS = {"robots": "robots", "formulations": "formulations", "scenarios": "scenarios", "sweeps": "studies/sweeps"}


@pytest.mark.parametrize("kind", list(FOLDERS))
def test_shipped_folder_holds_the_repository_files(kind):
    shipped = {p.name: p.read_bytes() for p in shipped_dir(kind).glob("*.toml")}
    assert shipped, f"no {kind} found through importlib.resources"
    if (ROOT / FOLDERS[kind]).is_dir():  # a source checkout (the wheel-installed CI run has no repository beside it)
        assert shipped == {p.name: p.read_bytes() for p in (ROOT / FOLDERS[kind]).glob("*.toml")}


def test_sweep_and_tune_files_share_the_sweeps_folder_by_prefix():
    """`mpc-mass sweep NAME` takes the sweep files, `mpc-mass tune NAME` the tune_* files of the same folder."""
    from mpc_mass.shipped import shipped_files

    sweeps, tunes = shipped_files("sweeps"), shipped_files("tunes")
    assert shipped_dir("tunes") == shipped_dir("sweeps")
    assert {"smoke", "lwr4plus", "pick_place", "paper_1000"} <= set(sweeps)
    assert set(tunes) == {"tune_mpc_path", "tune_nullspace_gradient", "tune_nullspace_gradient_motion",
                          "tune_side_pass_pfl"}
    assert set(sweeps) | set(tunes) == {p.stem for p in shipped_dir("sweeps").glob("*.toml")}
    assert (shipped_dir("sweeps") / "README.md").is_file()


def test_environment_variable_overrides_the_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("MPC_MASS_ROBOTS", str(tmp_path))
    assert shipped_dir("robots") == tmp_path
    with pytest.raises(ValueError, match="choose one of"):
        shipped_dir("robot")
