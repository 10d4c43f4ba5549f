"""Robot registry: shipped robots, the LWR URDFs against the reference data, clear errors."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from random_urdf import random_urdf

from mpc_mass import RobotError, load_robot, registry
from mpc_mass.model.robots import robots_dir
from mpc_mass.model.urdf_writer import lwr_urdf

REFERENCE = tomllib.loads((robots_dir() / "reference" / "kuka_lwr4plus.toml").read_text())


def test_registry_ships_the_six_robots():
    assert set(registry()) >= {"lwr4plus", "lwr4plus_cad", "panda", "xarm7", "jaco2", "ur5"}


@pytest.mark.parametrize(
    "name,dof", [("lwr4plus", 7), ("lwr4plus_cad", 7), ("panda", 7), ("xarm7", 7), ("jaco2", 6), ("ur5", 6)]
)
def test_shipped_robot_loads_with_consistent_limits(name, dof):
    robot = load_robot(name)
    assert robot.nv == dof
    assert robot.model.existFrame(robot.ee_frame)
    for arr in (robot.q_min, robot.q_max, robot.v_max, robot.tau_max):
        assert arr.shape == (robot.nv,)
    assert np.all(robot.q_min < robot.q_max)
    assert np.all(robot.v_max > 0) and np.all(robot.tau_max > 0)
    theta = robot.angles(robot.q_home)
    assert np.all(theta >= robot.q_min) and np.all(theta <= robot.q_max)


def test_panda_fingers_are_locked_and_their_mass_kept():
    full = pin.buildModelFromUrdf(str(load_robot("panda").urdf_path))
    panda = load_robot("panda")
    assert full.nv == 9 and panda.nv == 7
    assert "panda_finger_joint1" not in panda.model.names
    total = sum(full.inertias[j].mass for j in range(1, full.njoints))
    assert panda.moving_mass == pytest.approx(total, rel=1e-12)


def test_lwr_limits_match_the_reference_file():
    robot = load_robot("lwr4plus")
    joints = REFERENCE["joint"]
    np.testing.assert_allclose(robot.q_max, [math.radians(j["position_limit_deg"]) for j in joints])
    np.testing.assert_allclose(robot.v_max, [math.radians(j["velocity_limit_deg_s"]) for j in joints])
    np.testing.assert_allclose(robot.tau_max, [j["torque_limit_Nm"] for j in joints])


@pytest.mark.parametrize("variant,stem", [("isir", "lwr4plus"), ("cad", "lwr4plus_cad")])
def test_committed_lwr_urdf_is_the_generated_one(variant, stem):
    assert (robots_dir() / "urdf" / f"{stem}.urdf").read_text() == lwr_urdf(REFERENCE, variant)


@pytest.mark.parametrize("variant,name", [("isir", "lwr4plus"), ("cad", "lwr4plus_cad")])
def test_lwr_inertias_are_the_reference_values(variant, name):
    """Pinocchio's parsed inertias (joint frames = link frames here) equal the reference tables."""
    model = load_robot(name).model
    cad = {c["link"]: c["inertia"] for c in REFERENCE["cad_inertia"]}
    for jid, link in zip(range(1, model.njoints), REFERENCE["link"][1:]):
        Y = model.inertias[jid]
        ixx, ixy, ixz, iyy, iyz, izz = cad.get(link["name"], link["inertia"]) if variant == "cad" else link["inertia"]
        assert Y.mass == pytest.approx(link["mass"], rel=1e-14)
        np.testing.assert_allclose(Y.lever, link["com"], atol=1e-15)
        np.testing.assert_allclose(Y.inertia, [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], atol=1e-15)


def test_user_urdf_with_overrides(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(random_urdf(4, n_links=5, branching=False, kinds=("revolute",)))
    robot = load_robot(path, ee_frame="l5", q_home=np.full(5, 0.3))
    assert robot.nv == 5 and robot.ee_frame == "l5"
    np.testing.assert_allclose(robot.angles(robot.q_home), 0.3)


def test_locking_a_user_urdf_joint(tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(random_urdf(4, n_links=5, branching=False, kinds=("revolute",)))
    robot = load_robot(path, locked_joints={"j5": 0.4})
    assert robot.nv == 4 and "j5" not in robot.model.names


def test_unknown_robot_lists_the_known_ones():
    with pytest.raises(RobotError) as err:
        load_robot("lwr5")
    assert "lwr4plus" in str(err.value) and "panda" in str(err.value)


def test_missing_urdf_file_is_named(tmp_path):
    with pytest.raises(RobotError, match="not found"):
        load_robot(tmp_path / "nope.urdf")


def test_unknown_frame_lists_close_matches():
    with pytest.raises(RobotError) as err:
        load_robot("lwr4plus", ee_frame="link7")
    assert "link_7" in str(err.value)


def test_unsupported_joint_type_names_joint_and_type(tmp_path):
    path = tmp_path / "planar.urdf"
    path.write_text(
        '<robot name="p"><link name="base"/><link name="a"><inertial><mass value="1"/>'
        '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<joint name="slider" type="planar"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/></joint></robot>'
    )
    with pytest.raises(RobotError) as err:
        load_robot(path)
    assert "slider" in str(err.value) and "Planar" in str(err.value)


def test_limits_of_the_wrong_length_are_refused(tmp_path):
    spec = (robots_dir() / "ur5.toml").read_text().replace("[0, -90, 90, -90, -90, 0]", "[0, -90, 90]")
    path = tmp_path / "ur5_bad.toml"
    path.write_text(spec)
    with pytest.raises(RobotError, match="6 degrees of freedom"):
        load_robot(path)
    spec = (
        (robots_dir() / "ur5.toml")
        .read_text()
        .replace("tau_max_Nm = [150, 150, 150, 28, 28, 28]", "tau_max_Nm = [150, 150]")
    )
    path.write_text(spec)
    with pytest.raises(RobotError, match="tau_max"):
        load_robot(path)


def test_unknown_toml_key_is_refused(tmp_path):
    path = tmp_path / "typo.toml"
    path.write_text((robots_dir() / "ur5.toml").read_text() + '\nee_fram = "tool0"\n')
    with pytest.raises(RobotError, match="ee_fram"):
        load_robot(path)


def test_random_trees_cover_every_supported_joint_type(tmp_path):
    kinds = set()
    for seed in (1, 2, 3):
        path = Path(tmp_path) / f"r{seed}.urdf"
        path.write_text(random_urdf(seed, n_links=8, branching=seed > 1))
        kinds |= {j.shortname() for j in load_robot(path).model.joints[1:]}
    assert {
        "JointModelRevoluteUnaligned",
        "JointModelPrismaticUnaligned",
        "JointModelRevoluteUnboundedUnaligned",
    } <= kinds
    assert any(k in kinds for k in ("JointModelRX", "JointModelRY", "JointModelRZ"))
    assert any(
        k in kinds
        for k in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ")
    )
