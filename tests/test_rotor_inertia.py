"""Rotor inertia (`[rotor]` → `model.armature`): Pinocchio, the symbolic transcription and m_u against hand
calculations; the switch that turns it off; clear errors for a bad table."""

from __future__ import annotations

import dataclasses
import re
import tomllib
import zlib

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from mpc_mass import RobotError, SymbolicRobot, load_robot, registry
from mpc_mass.model.reflected_mass import reflected_mass
from mpc_mass.model.robots import Payload, robots_dir, with_payload

ROBOTS = sorted(registry())
REFERENCE = tomllib.loads((robots_dir() / "reference" / "rotor_inertia.toml").read_text())
N_CONFIGS = 12


def _rng(name: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32(name.encode()))  # stable across processes


def _full(M: np.ndarray) -> np.ndarray:
    """Pinocchio fills the upper triangle of M (crba) and of M⁻¹: symmetrise."""
    return np.triu(M) + np.triu(M, 1).T


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    u = rng.normal(size=3)
    return u / np.linalg.norm(u)


def _hand_khatib(bare, armature: np.ndarray, q: np.ndarray, u: np.ndarray) -> float:
    """1 / (uᵀ J (M + diag(a))⁻¹ Jᵀ u) with M from Pinocchio's CRBA of the model *without* armature."""
    model = bare.model
    data = model.createData()
    M = _full(pin.crba(model, data, q)) + np.diag(armature)
    J = pin.computeFrameJacobian(model, data, q, bare.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    Ju = J.T @ u
    return 1.0 / float(Ju @ np.linalg.solve(M, Ju))


def _toml(tmp_path, name: str, text: str):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def _with_rotor_table(base: str, table: str) -> str:
    """Return robot file text `base` with its `[rotor]` table replaced by `table`."""
    text = (robots_dir() / f"{base}.toml").read_text()
    return text[: text.index("[rotor]")] + table


# ------------------------------------------------------------------------------------------------ the data
@pytest.mark.parametrize("name", ROBOTS)
def test_shipped_armature_is_the_reference_files(name):
    spec = tomllib.loads((robots_dir() / f"{name}.toml").read_text())["rotor"]
    ref = REFERENCE[name]
    robot = load_robot(name, rotor_inertia=True)
    np.testing.assert_array_equal(robot.armature, ref["armature_kg_m2"])
    assert spec["estimated"] == ref["estimated"] and len(ref["estimated"]) == robot.nv
    assert np.all(robot.armature > 0) and spec["source"] and ref["source"] and robot.rotor_source == spec["source"]
    assert ref["links_absorb_rotors"] is False  # else the armature would count the rotors twice


# ------------------------------------------------------------------------------- (a) Pinocchio with armature
@pytest.mark.parametrize("name", ROBOTS)
def test_crba_with_armature_is_crba_without_plus_the_diagonal(name):
    """Independent reference: Pinocchio's CRBA of the same model loaded without rotor inertia."""
    robot, bare = load_robot(name, rotor_inertia=True), load_robot(name, rotor_inertia=False)
    assert np.all(bare.model.armature == 0)
    a = np.asarray(REFERENCE[name]["armature_kg_m2"], dtype=float)
    rng = _rng(name)
    for _ in range(N_CONFIGS):
        q = robot.random_q(rng)
        M = _full(pin.crba(robot.model, robot.model.createData(), q))
        M0 = _full(pin.crba(bare.model, bare.model.createData(), q))
        np.testing.assert_allclose(M - M0, np.diag(a), rtol=0, atol=1e-12)
        Minv = _full(pin.computeMinverse(robot.model, robot.model.createData(), q))
        np.testing.assert_allclose(Minv, np.linalg.inv(M0 + np.diag(a)), rtol=0, atol=1e-9 * np.abs(Minv).max())


# ------------------------------------------------------------- (b) the symbolic model against Pinocchio's
@pytest.fixture(scope="module", params=["lwr4plus", "panda", "jaco2"])
def random_armature_case(request):
    """A shipped robot with a random armature (distinct per joint), its symbolic model, configurations."""
    robot = load_robot(request.param, rotor_inertia=True)
    rng = _rng(request.param + "-armature")
    model = pin.Model(robot.model)
    model.armature = rng.uniform(0.05, 3.0, robot.nv)
    robot = dataclasses.replace(robot, model=model)
    Q = [robot.random_q(rng) for _ in range(N_CONFIGS)]
    return robot, SymbolicRobot(robot), Q, rng


def _close(actual, expected, rtol: float = 1e-9) -> None:
    expected = np.asarray(expected, dtype=float)
    np.testing.assert_allclose(np.asarray(actual, dtype=float).reshape(expected.shape), expected, rtol=0,
                               atol=rtol * max(1.0, float(np.abs(expected).max())))


def test_symbolic_mass_matrix_rnea_aba_match_pinocchio_with_armature(random_armature_case):
    robot, sym, Q, rng = random_armature_case
    model, data = robot.model, robot.model.createData()
    M_f, rnea_f, aba_f, Minv_f = sym.mass_matrix(), sym.rnea(), sym.aba(), sym.mass_matrix_inverse()
    for q in Q:
        v, a, tau = rng.normal(size=(3, robot.nv))
        M = _full(pin.crba(model, data, q))
        _close(M_f(q), M)
        _close(Minv_f(q), np.linalg.inv(M))
        _close(rnea_f(q, v, a), pin.rnea(model, data, q, v, a))
        _close(aba_f(q, v, tau), pin.aba(model, data, q, v, tau))
    assert float(ca.DM(M_f(Q[0]))[0, 0]) > model.armature[0]  # the armature is in there


# ----------------------------------------------------------------------------------- (c) the reflected mass
@pytest.mark.parametrize("name", ROBOTS)
def test_reflected_mass_with_rotors_is_the_hand_value_and_never_lower(name):
    robot, bare = load_robot(name, rotor_inertia=True), load_robot(name, rotor_inertia=False)
    a = robot.armature
    sym_mu = SymbolicRobot(robot).reflected_mass()
    rng = _rng(name + "-mu")
    for _ in range(N_CONFIGS):
        q, u = robot.random_q(rng), _random_unit(rng)
        hand = _hand_khatib(bare, a, q, u)
        with_rotor, without = reflected_mass(robot, q, u), reflected_mass(bare, q, u)
        assert with_rotor == pytest.approx(hand, rel=1e-9)
        assert float(sym_mu(q, u)) == pytest.approx(hand, rel=1e-9)
        assert without == pytest.approx(_hand_khatib(bare, np.zeros(robot.nv), q, u), rel=1e-9)
        assert with_rotor >= without * (1 - 1e-12)


# ------------------------------------------------------------------------------------------- (d) the switch
def test_keyword_and_file_switch_give_zero_armature(tmp_path):
    assert np.all(load_robot("panda", rotor_inertia=False).armature == 0)
    assert np.all(load_robot("panda", rotor_inertia=True).armature == REFERENCE["panda"]["armature_kg_m2"])
    text = (robots_dir() / "panda.toml").read_text()  # shipped with include = true
    assert np.all(load_robot("panda").armature == REFERENCE["panda"]["armature_kg_m2"])
    assert np.all(load_robot("jaco2").armature == 0)  # the one shipped file with include = false
    off = _toml(tmp_path, "panda_off", re.sub(r"(?m)^include = true.*$", "include = false", text))
    assert np.all(load_robot(off).armature == 0) and load_robot(off).rotor_source == ""
    assert np.all(load_robot(off, rotor_inertia=True).armature == REFERENCE["panda"]["armature_kg_m2"])
    on = _toml(tmp_path, "panda_on", text)
    assert np.all(load_robot(on).armature == REFERENCE["panda"]["armature_kg_m2"])
    no_table = _toml(tmp_path, "panda_bare", text[: text.index("[rotor]")])
    assert np.all(load_robot(no_table).armature == 0)
    urdf = str(load_robot("panda").urdf_path)
    assert np.all(load_robot(urdf, locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
                             rotor_inertia=False).armature == 0)


def test_payload_and_scenario_robots_keep_the_armature():
    from mpc_mass.episode.scenarios import get_scenario

    robot = load_robot("lwr4plus", rotor_inertia=True)
    carried = with_payload(robot, Payload(mass_kg=1.0))
    np.testing.assert_array_equal(carried.armature, robot.armature)
    scenario_robot = get_scenario("paper-circle").load_robot()  # the existing call, unchanged: the file's switch
    np.testing.assert_array_equal(scenario_robot.armature, load_robot(scenario_robot.name).armature)


# --------------------------------------------------------------------------------------------- (e) errors
@pytest.mark.parametrize(
    "table,message",
    [
        ("[rotor]\narmature_kg_m2 = [0.1, 0.1, 0.1]\n", "has 3 values but the model has 7 degrees of freedom"),
        ("[rotor]\narmature_kg_m2 = [0.1, 0.1, 0.1, -0.1, 0.1, 0.1, 0.1]\n", "must be finite and >= 0"),
        ("[rotor]\narmature_kg_m2 = 0.1\n", "must be a list"),
        ("[rotor]\narmature_kg_m2 = ['a', 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n", "must be a list of numbers"),
    ],
)
def test_bad_armature_names_the_file_and_key(tmp_path, table, message):
    path = _toml(tmp_path, "panda_bad", _with_rotor_table("panda", table))
    with pytest.raises(RobotError) as err:
        load_robot(path)
    assert f"{path}: [rotor] armature_kg_m2" in str(err.value) and message in str(err.value)


@pytest.mark.parametrize(
    "table,message",
    [
        ("[rotor]\narmature = [0.1]\n", "[rotor] takes only"),
        ("[rotor]\nsource = 'x'\n", "[rotor] needs armature_kg_m2"),
        ("[rotor]\narmature_kg_m2 = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\ninclude = 'no'\n", "include must be"),
        ("[rotor]\narmature_kg_m2 = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\nestimated = [true]\n", "estimated must"),
    ],
)
def test_bad_rotor_table_names_the_file_and_key(tmp_path, table, message):
    path = _toml(tmp_path, "panda_bad", _with_rotor_table("panda", table))
    with pytest.raises(RobotError) as err:
        load_robot(path)
    assert str(path) in str(err.value) and message in str(err.value)
