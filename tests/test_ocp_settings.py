"""The MPC's nested settings: `[settings.ocp]` and `[settings.solver]` tables, with errors naming the dotted key."""

from __future__ import annotations

import dataclasses

import pytest

from mpc_mass.formulations import formulations_dir, load_formulation
from mpc_mass.ocp import OCPSettings, SolverSettings
from mpc_mass.posture.mpc import Settings


def _write(tmp_path, text: str):
    path = tmp_path / "m.toml"
    path.write_text('generator = "mpc"\n' + text)
    return path


def test_shipped_mpc_files_fill_the_nested_settings():
    s = load_formulation(formulations_dir() / "mpc.toml").settings
    assert s.ocp == OCPSettings(horizon=20, dt=0.05, w_velocity=0.1)
    assert s.solver == SolverSettings(solver="ipopt", hessian="gauss-newton", compiled=True, max_iter=50,
                                      q_regularization="minima")
    assert (s.prediction, s.definition, s.warm_start_gap) == ("constant_velocity", "context", 0.5)
    assert load_formulation(formulations_dir() / "mpc_fatrop.toml").settings.solver.solver == "fatrop"
    assert load_formulation(formulations_dir() / "mpc_rti.toml").settings.solver.max_iter == 1


def test_unknown_nested_key_names_the_file_the_dotted_key_and_the_valid_keys(tmp_path):
    path = _write(tmp_path, "[settings.ocp]\nhorizonn = 5\n")
    with pytest.raises(ValueError, match=r"m\.toml: \[settings\.ocp\]: unknown keys \['horizonn'\] "
                                         r"\(settings\.ocp\.horizonn\); valid keys: \['horizon', 'dt'"):
        load_formulation(path)
    with pytest.raises(TypeError, match=r"\[settings\.solver\]\.max_iter: expected int"):
        load_formulation(_write(tmp_path, '[settings.solver]\nmax_iter = "many"\n'))
    with pytest.raises(TypeError, match=r"\[settings\.ocp\]: expected a table of OCPSettings"):
        load_formulation(_write(tmp_path, "[settings]\nocp = 3\n"))
    with pytest.raises(ValueError, match=r"unknown keys \['horizon'\].*valid keys: \['ocp', 'solver'"):
        load_formulation(_write(tmp_path, "[settings]\nhorizon = 20\n"))  # the flat layout of before


def test_the_definition_lives_in_settings_not_in_the_ocp_table(tmp_path):
    with pytest.raises(ValueError, match=r"\[settings\] definition"):
        load_formulation(_write(tmp_path, '[settings.ocp]\ndefinition = "projected"\n'))
    s = Settings(definition="context")
    assert s.ocp_settings("projected").definition == "projected"
    assert Settings(definition="khatib").ocp_settings("projected").definition == "khatib"


def test_variants_are_built_by_replacing_the_nested_settings():
    base = load_formulation(formulations_dir() / "mpc.toml").settings
    s = dataclasses.replace(base, ocp=dataclasses.replace(base.ocp, horizon=10),
                            solver=dataclasses.replace(base.solver, solver="sqp_rti", max_iter=1))
    assert (s.ocp.horizon, s.ocp.dt, s.solver.solver, s.solver.hessian) == (10, 0.05, "sqp_rti", "gauss-newton")


def test_a_warm_start_gap_is_the_full_ocp_mpcs_and_the_reduced_mpc_refuses_it(tmp_path):
    """`warm_start_gap` must be > 0; the reduced MPC (its warm start is its own) refuses one rather than ignore it."""
    with pytest.raises(ValueError, match="warm_start_gap must be > 0"):
        load_formulation(_write(tmp_path, "[settings]\nwarm_start_gap = 0.0\n"))
    reduced = tmp_path / "r.toml"
    reduced.write_text('generator = "mpc_reduced"\n[settings]\nwarm_start_gap = 0.5\n')
    with pytest.raises(ValueError, match="the reduced MPC takes none"):
        load_formulation(reduced)
    assert load_formulation(formulations_dir() / "mpc_rti_fast.toml").settings.warm_start_gap == float("inf")
