"""Scenario files: the shipped ones load, every key is validated with a clear error, the payload enters the model."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.scenarios import (
    HoldTask,
    HumanSpec,
    PathTask,
    ScenarioError,
    get_scenario,
    load_scenario,
    scenario_names,
    shipped_scenarios,
)
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.model.reflected_mass import inverse_apparent_mass, reflected_mass
from mpc_mass.model.robots import Payload, build_robot, load_robot, with_payload

ROOT = Path(__file__).resolve().parents[1]
LWR_URDF = ROOT / "robots" / "urdf" / "lwr4plus.urdf"

MINIMAL = """
robot = "lwr4plus"
duration_s = 1.0
[task]
kind = "hold"
q_deg = [0, 45, 0, -90, 0, 45, 0]
[human]
motion = "circle"
[human.params]
radius = 1.2
"""

PATH_TASK = """
robot = "lwr4plus"
[task]
kind = "path"
peak_speed_m_s = 0.2
accel_limit_m_s2 = 0.5
cycles = 2
mode = "loop"
[[task.waypoints]]
position_m = [0.5, 0.0, 0.6]
rpy_deg = [180, 0, 0]
[[task.waypoints]]
position_m = [0.5, 0.3, 0.6]
rpy_deg = [180, 0, 90]
[human]
motion = "circle"
"""

PAYLOAD = """
[payload]
mass_kg = 1.5
com_m = [0.01, -0.02, 0.08]
inertia_kg_m2 = [0.004, 0.0002, -0.0001, 0.005, 0.0003, 0.003]
"""


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------------ shipped files
def test_shipped_scenarios_are_the_repository_files():
    assert set(scenario_names()) == {"approach", "paper-circle", "pick-place", "pick-place-panda", "pick-place-pfl",
                                    "pick-place-walk", "side-pass-pfl", "xarm7-circle"}
    assert {p.name: p.read_bytes() for p in shipped_scenarios()} == {
        p.name: p.read_bytes() for p in (ROOT / "scenarios").glob("*.toml")}
    assert (ROOT / "mpc_mass" / "shipped" / "scenarios").is_symlink()


def test_every_shipped_scenario_and_formulation_runs_the_default_clamped_approach():
    """docs/safety.md: no shipped scenario (nor a formulation's [safety]) sets `clamped_approach` yet, so every
    committed result ran the default law, "added"."""
    from mpc_mass.formulations import shipped_formulations

    assert all(get_scenario(name).safety.clamped_approach == "added" for name in scenario_names())
    assert all(load_formulation(path).safety_overrides.get("clamped_approach", "added") == "added"
               for path in shipped_formulations())


def test_paper_circle_has_the_values_it_had_as_a_python_literal():
    """The literal of mpc_mass/episode/scenarios.py before the move to TOML, compared exactly."""
    import math

    s, a = get_scenario("paper-circle"), get_scenario("approach.toml")
    assert s == dataclasses.replace(s, robot="lwr4plus", duration_s=20.0, seed=0, perception="ee", payload=None)
    assert s.human.random and a.human.random  # the per-seed distributions, used only when asked (test_randomise)
    assert dataclasses.replace(s.human, random={}) == HumanSpec(
        "circle", {"radius": 1.2, "speed": 2 * math.pi * 1.2 / 20.0, "phase0": math.pi / 2})
    assert s.task == HoldTask(q_deg=(0, 45, 0, -90, 0, 45, 0))
    assert s.start_q_deg == (43.0, 79.0, -79.0, -90.0, 79.0, 80.0, -45.0)
    assert dataclasses.replace(a.human, random={}) == HumanSpec(
        "approach", {"start_distance": 2.2, "stop_distance": 0.9, "speed": 0.5, "dwell": 2.0, "bearing": math.pi / 2})
    assert (a.duration_s, a.task, a.start_q_deg) == (15.0, s.task, s.start_q_deg)


def test_a_path_loads_with_the_stem_as_default_name(tmp_path):
    s = get_scenario(write(tmp_path, MINIMAL, "my-scene.toml"))
    assert s.name == "my-scene" and s.duration_s == 1.0 and s.seed == 0 and s.perception == "ee"
    assert s.human.params == {"radius": 1.2} and s.start_q_deg is None and s.payload is None


def test_unknown_name_lists_the_shipped_scenarios():
    with pytest.raises(ScenarioError, match=r"unknown scenario 'nope'; known scenarios: \['approach', 'paper-circle'"):
        get_scenario("nope")


# ------------------------------------------------------------------------------------------------ path tasks
def test_path_task_is_parsed_into_a_frozen_dataclass(tmp_path):
    s = load_scenario(write(tmp_path, PATH_TASK))
    assert isinstance(s.task, PathTask)
    assert (s.task.peak_speed_m_s, s.task.accel_limit_m_s2, s.task.cycles, s.task.mode) == (0.2, 0.5, 2, "loop")
    assert s.task.waypoints[1].position_m == (0.5, 0.3, 0.6) and s.task.waypoints[1].rpy_deg == (180.0, 0.0, 90.0)
    assert np.allclose(s.task.waypoints[0].placement().rotation, np.diag([1.0, -1.0, -1.0]))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.task.cycles = 3  # type: ignore[misc]


def test_a_path_task_starts_on_its_first_waypoint(tmp_path):
    s = load_scenario(write(tmp_path, PATH_TASK, "walk.toml"))
    robot = s.load_robot()
    target, q0 = s.task_and_start(robot)
    assert np.allclose(target.homogeneous, s.task.waypoints[0].placement().homogeneous)
    log = run_episode(dataclasses.replace(s, duration_s=0.02), load_formulation("fixed"), SimSettings())
    assert log["path_sdot"][-1] > 0 and log.task["kind"] == "path"


# ------------------------------------------------------------------------------------------------ errors
BAD = [
    ("colour = 1\n", "colour", "valid keys"),
    ("perception = 'body'\n", "perception", r"not one of \['ee', 'arm'\]"),
    ("seed = 'zero'\n", "seed", "expected int"),
    ("duration_s = -2\n", "duration_s", "must be positive"),
    ("start_q_deg = 'home'\n", "start_q_deg", "expected"),
]


@pytest.mark.parametrize("line, key, message", BAD, ids=[b[1] for b in BAD])
def test_bad_top_level_key_names_file_key_and_choices(tmp_path, line, key, message):
    path = write(tmp_path, line + MINIMAL.replace("duration_s = 1.0\n", "") if "duration" in line else line + MINIMAL)
    with pytest.raises(ScenarioError, match=rf"{re.escape(str(path))}: .*{key}.*{message}"):
        load_scenario(path)


REPLACE = [
    ('kind = "hold"', 'kind = "orbit"', "task.kind", r"not one of \['hold', 'path'\]"),
    ('kind = "hold"', 'kind = "hold"\nspeed = 1', "task.speed", r"valid keys: \['kind', 'q_deg', 'free_axes'\]"),
    ('q_deg = [0, 45, 0, -90, 0, 45, 0]', 'q_deg = "zero"', "task.q_deg", "expected"),
    ('motion = "circle"', 'motion = "dance"', "human.motion", "valid kinds: circle, approach, random_walk"),
    ('motion = "circle"', 'motion = "circle"\nheight = 1.8', "human.height", "valid keys: .*height_m"),
    ('motion = "circle"', 'motion = "circle"\nlatency_s = "fast"', "human.latency_s", "expected float"),
    ('motion = "circle"', 'motion = "circle"\nnoise_std_m = -0.1', "human.noise_std_m", "must be >= 0"),
    ("radius = 1.2", "radius = 1.2\nwobble = 2", "human.params", "its parameters: radius"),
    ('robot = "lwr4plus"', 'robot = "kuka"', "robot", r"unknown robot 'kuka'; known robots: \["),
]


@pytest.mark.parametrize("old, new, key, message", REPLACE, ids=[r[2] for r in REPLACE])
def test_bad_table_key_names_file_dotted_key_and_choices(tmp_path, old, new, key, message):
    path = write(tmp_path, MINIMAL.replace(old, new))
    with pytest.raises(ScenarioError, match=rf"{re.escape(str(path))}: .*{re.escape(key)}.*{message}"):
        load_scenario(path)


BAD_PATHS = [
    ('mode = "loop"', 'mode = "zigzag"', "task.mode", r"not one of \['back_and_forth', 'loop'\]"),
    ("cycles = 2", "cycles = 0", "task.cycles", "must be positive"),
    ("peak_speed_m_s = 0.2", "peak_speed_m_s = -0.2", "task.peak_speed_m_s", "must be positive"),
    ("accel_limit_m_s2 = 0.5\n", "", "task.accel_limit_m_s2", "missing"),
    ("position_m = [0.5, 0.3, 0.6]", "position_m = [0.5, 0.3]", r"task.waypoints[1].position_m", "expected 3 numbers"),
    ("rpy_deg = [180, 0, 0]", "rpy = [180, 0, 0]", "task.waypoints[0].rpy", "valid keys"),
]


@pytest.mark.parametrize("old, new, key, message", BAD_PATHS, ids=[r[2] for r in BAD_PATHS])
def test_bad_path_task_names_the_dotted_key(tmp_path, old, new, key, message):
    assert old in PATH_TASK
    path = write(tmp_path, PATH_TASK.replace(old, new))
    with pytest.raises(ScenarioError, match=rf"{re.escape(str(path))}: .*{re.escape(key)}.*{message}"):
        load_scenario(path)


BAD_PAYLOADS = [
    ("mass_kg = 1.5", "mass_kg = -1.5", "payload.mass_kg", "must be a positive"),
    ("mass_kg = 1.5", "mass = 1.5", "payload.mass", "valid keys"),
    ("com_m = [0.01, -0.02, 0.08]", "com_m = [0.01, -0.02]", "payload.com_m", "expected 3 numbers"),
    ("[0.004, 0.0002, -0.0001, 0.005, 0.0003, 0.003]", "[0.004, 0.005, 0.003]", "payload.inertia_kg_m2",
     r"expected a 3x3 matrix .* or 6 values"),
    ("[0.004, 0.0002, -0.0001, 0.005, 0.0003, 0.003]", "[[0.004, 0, 0], [0, 0.005, 0], [0.1, 0, 0.003]]",
     "payload.inertia_kg_m2", "symmetric"),
    ("[0.004, 0.0002, -0.0001, 0.005, 0.0003, 0.003]", "[0.004, 0, 0, 0.005, 0, 0.02]", "payload.inertia_kg_m2",
     "triangle inequality"),
]


@pytest.mark.parametrize("old, new, key, message", BAD_PAYLOADS, ids=[f"payload-{i}" for i in range(len(BAD_PAYLOADS))])
def test_bad_payload_names_the_dotted_key(tmp_path, old, new, key, message):
    path = write(tmp_path, MINIMAL + PAYLOAD.replace(old, new))
    with pytest.raises(ScenarioError, match=rf"{re.escape(str(path))}: .*{re.escape(key)}.*{message}"):
        load_scenario(path)


def test_human_keys_follow_the_dataclass(tmp_path):
    """Every HumanSpec field is a [human] key (no hand-written list): a field another module adds is accepted."""
    s = load_scenario(write(tmp_path, MINIMAL.replace('motion = "circle"',
                                                      'motion = "circle"\nheight_m = 1.6\nlatency_s = 0.05')))
    assert (s.human.height_m, s.human.latency_s) == (1.6, 0.05)


# ------------------------------------------------------------------------------------------------ payload
def test_payload_forms_agree_and_load_onto_the_robot(tmp_path):
    six = load_scenario(write(tmp_path, MINIMAL + PAYLOAD, "six.toml"))
    matrix = PAYLOAD.replace("[0.004, 0.0002, -0.0001, 0.005, 0.0003, 0.003]",
                             "[[0.004, 0.0002, -0.0001], [0.0002, 0.005, 0.0003], [-0.0001, 0.0003, 0.003]]")
    assert load_scenario(write(tmp_path, MINIMAL + matrix, "matrix.toml")).payload == six.payload
    bare = load_robot("lwr4plus")
    loaded = six.load_robot()
    assert loaded.moving_mass == pytest.approx(bare.moving_mass + 1.5, abs=1e-12)
    assert bare.moving_mass == load_robot("lwr4plus").moving_mass  # the registry's robot is untouched


def _urdf_with_tool_and_payload(tmp_path: Path, payload: Payload | None) -> Path:
    """The LWR URDF plus a massless tool link (offset and rotated from link_7) and, if given, the payload as a
    fixed link on it: Pinocchio's own parser merges the payload into joint 7's body (the independent construction)."""
    tool = ('  <link name="tool"/>\n  <joint name="tool_joint" type="fixed">\n    <parent link="link_7"/>\n'
            '    <child link="tool"/>\n    <origin xyz="0.01 -0.02 0.05" rpy="0.3 -0.2 0.7"/>\n  </joint>\n')
    extra = tool
    if payload is not None:
        (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = payload.inertia_kg_m2
        extra += ('  <link name="payload">\n    <inertial>\n'
                  f'      <origin xyz="{" ".join(repr(c) for c in payload.com_m)}" rpy="0 0 0"/>\n'
                  f'      <mass value="{payload.mass_kg!r}"/>\n'
                  f'      <inertia ixx="{ixx!r}" ixy="{ixy!r}" ixz="{ixz!r}" '
                  f'iyy="{iyy!r}" iyz="{iyz!r}" izz="{izz!r}"/>\n'
                  '    </inertial>\n  </link>\n  <joint name="payload_joint" type="fixed">\n'
                  '    <parent link="tool"/>\n    <child link="payload"/>\n    <origin xyz="0 0 0" rpy="0 0 0"/>\n'
                  '  </joint>\n')
    text = LWR_URDF.read_text().replace("</robot>", extra + "</robot>")
    path = tmp_path / ("with_payload.urdf" if payload else "tool.urdf")
    path.write_text(text)
    return path


def test_payload_matches_pinocchios_own_model_of_the_same_body(tmp_path):
    from mpc_mass.model.symbolic import SymbolicRobot

    payload = load_scenario(write(tmp_path, MINIMAL + PAYLOAD)).payload
    ours = with_payload(build_robot(_urdf_with_tool_and_payload(tmp_path, None), name="lwr", ee_frame="tool"), payload)
    reference = build_robot(_urdf_with_tool_and_payload(tmp_path, payload), name="lwr_ref", ee_frame="tool")
    bare = build_robot(_urdf_with_tool_and_payload(tmp_path, None), name="lwr", ee_frame="tool")
    d_ours, d_ref = ours.model.createData(), reference.model.createData()
    M_sym = SymbolicRobot(ours).mass_matrix()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v, a = ours.random_q(rng), rng.normal(size=7), rng.normal(size=7)
        M = pin.crba(ours.model, d_ours, q)
        M_ref = pin.crba(reference.model, d_ref, q)
        np.testing.assert_allclose(np.triu(M), np.triu(M_ref), rtol=0, atol=1e-10)
        assert np.abs(M - pin.crba(bare.model, bare.model.createData(), q)).max() > 1e-3  # the payload matters
        np.testing.assert_allclose(np.triu(M_ref), np.triu(np.asarray(M_sym(q))), rtol=0, atol=1e-10)
        np.testing.assert_allclose(pin.rnea(ours.model, d_ours, q, v, a), pin.rnea(reference.model, d_ref, q, v, a),
                                   rtol=0, atol=1e-10)
        np.testing.assert_allclose(inverse_apparent_mass(ours, q), inverse_apparent_mass(reference, q), rtol=0,
                                   atol=1e-10)
        for u in rng.normal(size=(3, 3)):
            assert reflected_mass(ours, q, u) == pytest.approx(reflected_mass(reference, q, u), abs=1e-10)


def test_the_readme_example_loads(tmp_path):
    text = (ROOT / "scenarios" / "README.md").read_text(encoding="utf-8")
    example = re.search(r"```toml\n(.*?)```", text, re.DOTALL).group(1)
    s = load_scenario(write(tmp_path, example))
    assert s.name == "carry" and s.payload.mass_kg == 1.5 and s.payload.inertia_kg_m2[2][2] == 0.002
