"""The project's licence, citation and changelog agree with pyproject (a source checkout only: the wheel-installed
CI run has no repository beside its tests)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(not (ROOT / "pyproject.toml").is_file(), reason="not a source checkout")


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def test_the_licence_is_bsd_3_clause_as_an_spdx_expression():
    """PEP 639: an SPDX string and the licence file (setuptools >= 77 reads them; a table is deprecated)."""
    pyproject = _pyproject()
    assert pyproject["project"]["license"] == "BSD-3-Clause"
    assert pyproject["project"]["license-files"] == ["LICENSE"]
    assert "setuptools>=77" in pyproject["build-system"]["requires"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("BSD 3-Clause License\n\nCopyright (c) 2026, the mpc_mass authors\n")
    assert "3. Neither the name of the copyright holder nor the names of its" in text


def test_the_citation_is_this_version_and_cites_the_seed_paper():
    import yaml  # PyYAML: a dependency of dask
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == _pyproject()["project"]["version"] and cff["license"] == "BSD-3-Clause"
    (seed,) = cff["references"]
    assert seed["title"] == ("Online minimization of the projected mass of a robot for safe workspace sharing with a"
                             " human")
    assert [a["family-names"] for a in seed["authors"]] == ["Joseph", "Padois", "Morel"] and seed["year"] == 2019


def test_the_changelog_has_an_entry_for_this_version():
    version = _pyproject()["project"]["version"]
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert f"\n## [{version}] - " in text


def test_the_wheel_carries_the_sweep_files():
    """The sweeps link is package data, like the other shipped folders."""
    data = _pyproject()["tool"]["setuptools"]["package-data"]["mpc_mass.shipped"]
    assert {"sweeps/*.toml", "sweeps/*.md"} <= set(data)
    link = ROOT / "mpc_mass" / "shipped" / "sweeps"
    assert link.is_symlink() and link.resolve() == (ROOT / "studies" / "sweeps").resolve()
