"""Formulation files: shipped ones load; bad ones give clear errors naming the key and the choices."""

from __future__ import annotations

import pytest

from mpc_mass.formulations import load_formulation, shipped_formulations


def test_every_shipped_formulation_loads():
    names = {load_formulation(p).name for p in shipped_formulations()}
    assert {"fixed", "nullspace_gradient"} <= names


def _write(tmp_path, text):
    path = tmp_path / "f.toml"
    path.write_text(text)
    return path


def test_unknown_top_level_key(tmp_path):
    with pytest.raises(ValueError, match=r"unknown keys \['rate'\].*valid keys"):
        load_formulation(_write(tmp_path, 'generator = "fixed"\nrate = 10\n'))


def test_unknown_generator_lists_the_available_ones(tmp_path):
    with pytest.raises(ValueError, match="available.*nullspace_gradient"):
        load_formulation(_write(tmp_path, 'generator = "nullspace"\n'))


def test_unknown_setting_lists_the_valid_ones(tmp_path):
    with pytest.raises(ValueError, match=r"unknown keys \['alfa'\].*alpha"):
        load_formulation(_write(tmp_path, 'generator = "nullspace_gradient"\n[settings]\nalfa = 0.1\n'))


def test_wrong_type_names_the_key(tmp_path):
    with pytest.raises(TypeError, match=r"settings\]\.iterations: expected int"):
        load_formulation(_write(tmp_path, 'generator = "nullspace_gradient"\n[settings]\niterations = "two"\n'))
    with pytest.raises(ValueError, match=r"projector: 'dyn' is not one of"):
        load_formulation(_write(tmp_path, 'generator = "nullspace_gradient"\n[settings]\nprojector = "dyn"\n'))


def test_bad_qp_override_and_bad_toml(tmp_path):
    with pytest.raises(ValueError, match=r"\[qp\]: unknown keys \['kp'\]"):
        load_formulation(_write(tmp_path, 'generator = "fixed"\n[qp]\nkp = 1.0\n'))
    with pytest.raises(ValueError, match="not valid TOML"):
        load_formulation(_write(tmp_path, 'generator = "fixed\n'))
    with pytest.raises(FileNotFoundError, match="unknown formulation .*missing.toml'; known formulations: "):
        load_formulation(tmp_path / "missing.toml")


def test_name_defaults_to_the_stem_unless_set(tmp_path):
    assert load_formulation(_write(tmp_path, 'generator = "fixed"\n')).name == "f"
    assert load_formulation(_write(tmp_path, 'name = "baseline"\ngenerator = "fixed"\n')).name == "baseline"


def test_a_shipped_formulation_by_bare_name_or_file_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # away from the repository: the package's own copy is found
    by_name, by_file = load_formulation("fixed"), load_formulation("fixed.toml")
    assert by_name == by_file and by_name.generator == "fixed"
    with pytest.raises(FileNotFoundError, match=r"'fixd' \(did you mean 'fixed'\?\); known formulations: \[.*'fixed'"):
        load_formulation("fixd")


def test_qp_dt_is_refused_naming_the_file_the_key_and_why(tmp_path):
    """The control period is the simulator's (it passes dt to the QP): a formulation's `[qp] dt` is an error."""
    path = _write(tmp_path, 'generator = "fixed"\n[qp]\ndt = 0.002\nenergy_constraint = true\n')
    with pytest.raises(ValueError, match=r"f\.toml: \[qp\]: keys \['dt'\].*qp\.dt: the control period belongs to "
                                         r"the simulator \(SimSettings\.dt\)"):
        load_formulation(path)
    path.write_text('generator = "fixed"\n[qp]\nenergy_constraint = true\n')  # the other QP keys stay allowed
    assert load_formulation(path).qp_overrides == {"energy_constraint": True}
