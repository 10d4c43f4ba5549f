"""The data folders shipped with the package are the repository's top-level folders, found by importlib.resources."""

from __future__ import annotations

from pathlib import Path

import pytest

from mpc_mass.shipped import shipped_dir

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("kind", ["robots", "formulations", "scenarios"])
def test_shipped_folder_holds_the_repository_files(kind):
    shipped = {p.name: p.read_bytes() for p in shipped_dir(kind).glob("*.toml")}
    assert shipped, f"no {kind} found through importlib.resources"
    if (ROOT / kind).is_dir():  # a source checkout (the wheel-installed CI run has no repository beside it)
        assert shipped == {p.name: p.read_bytes() for p in (ROOT / kind).glob("*.toml")}


def test_environment_variable_overrides_the_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("MPC_MASS_ROBOTS", str(tmp_path))
    assert shipped_dir("robots") == tmp_path
    with pytest.raises(ValueError, match="choose one of"):
        shipped_dir("robot")
