"""Scenario files (`scenarios/*.toml`): a robot holding a task pose from a starting posture while a human moves.

Every key is documented in `scenarios/README.md`. `get_scenario(name_or_path)` loads a shipped scenario by name
(`paper-circle`, `paper-circle.toml`) or any TOML file. Unknown keys, wrong types and invalid values are errors
that name the file, the dotted key (e.g. `task.kind`) and the valid choices.

A scenario's optional `[payload]` (a rigid body carried at the end-effector) is added to the robot's Pinocchio
model by `Scenario.load_robot()` (see `mpc_mass.model.robots.with_payload`), so the mass matrix, m_u, RNEA and the
symbolic transcription all include it.

`[task] kind = "path"` (waypoints the end-effector follows) is run by `mpc_mass.episode.path`; `[safety]`
(`mpc_mass.safety.layer.SafetySettings`) configures the ISO/TS 15066 safety layer (on for path tasks by default).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from mpc_mass.episode.baselines import BASELINE_KEYS, BaselineError, Baselines, fixed_best_start
from mpc_mass.formulations import _check_type, display_path
from mpc_mass.model.kinematics import frame_pose, solve_ik
from mpc_mass.model.robots import Payload, Robot, load_robot, registry, with_payload
from mpc_mass.safety.contact import Surface
from mpc_mass.safety.layer import SafetySettings
from mpc_mass.shipped import did_you_mean, find_file, shipped_dir, shipped_files, unknown_name_message

PERCEPTIONS = ("ee", "arm")
TASK_KINDS = ("hold", "path")
PATH_MODES = ("back_and_forth", "loop")
TOP_KEYS = ("name", "description", "robot", "duration_s", "seed", "perception", "task", "start_q_deg", "human",
            "payload", "safety", "base_position_m", "surfaces", "rotor_inertia", "baselines")
STARTS = ("scenario", "fixed_best")  # where an episode starts: `Scenario.task_and_start(robot, start)`


class ScenarioError(ValueError):
    """A scenario file or name that cannot be honoured (the message names the file, the key and what is valid)."""


@dataclass(frozen=True)
class HumanSpec:
    """The human: its motion (a `mpc_mass.human` motion kind and parameters), height and sensing."""

    motion: str = "circle"
    params: dict = field(default_factory=dict)
    height_m: float = 1.75
    latency_s: float = 0.0
    noise_std_m: float = 0.0
    dropout_rate_hz: float = 0.0  # mean dropouts per s of sensed time (`mpc_mass.human.Sensor`)
    dropout_max_s: float = 0.0  # the longest dropout, s (durations uniform in (0, max], at most 0.5 s)
    # `[human.random]`: distributions of `params` keys, drawn per seed only when asked (`mpc_mass.episode.randomise`)
    random: dict = field(default_factory=dict)


@dataclass(frozen=True)
class HoldTask:
    """Hold the world placement of the end-effector at posture `q_deg` (per DoF, deg; None: the robot's home)."""

    q_deg: tuple[float, ...] | None = None
    kind: str = "hold"
    free_axes: tuple[str, ...] = ()  # tool rotations left free (`mpc_mass.control.FREE_AXES`): a 5-D task


@dataclass(frozen=True)
class Waypoint:
    """One end-effector placement of a path: position (m) and roll-pitch-yaw orientation (deg), world frame."""

    position_m: tuple[float, float, float]
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def placement(self) -> pin.SE3:
        """Return the waypoint as a world placement."""
        return pin.SE3(pin.rpy.rpyToMatrix(*np.radians(self.rpy_deg)), np.asarray(self.position_m, dtype=float))


@dataclass(frozen=True)
class PathTask:
    """Follow `waypoints` with a trapezoidal speed profile (peak speed, acceleration limit) for `cycles` cycles.

    `mode = "back_and_forth"` runs first → last → first; `"loop"` runs first → last → first along the closing
    segment. `mpc_mass.episode.path` runs it.
    """

    waypoints: tuple[Waypoint, ...]
    peak_speed_m_s: float
    accel_limit_m_s2: float
    cycles: int = 1
    mode: Literal["back_and_forth", "loop"] = "back_and_forth"
    kind: str = "path"
    free_axes: tuple[str, ...] = ()  # tool rotations left free (`mpc_mass.control.FREE_AXES`): a 5-D task


Task = HoldTask | PathTask


@dataclass(frozen=True)
class Scenario:
    """An episode's set-up: robot, task, starting posture, human, duration (s), seed and optional payload."""

    name: str
    robot: str
    duration_s: float
    seed: int
    human: HumanSpec
    task: HoldTask | PathTask = HoldTask()
    start_q_deg: tuple[float, ...] | None = None  # guess for the starting posture holding the task pose
    perception: str = "ee"  # "ee": closest point to the end-effector (the seed); "arm": whole arm
    description: str = ""
    payload: Payload | None = None  # a rigid body carried at the end-effector
    source: str = ""  # the file it was loaded from (relative to the working directory when inside it)
    safety: SafetySettings = SafetySettings()  # the ISO/TS 15066 safety layer (`[safety]`)
    base_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # the robot base in the world (e.g. on a bench)
    surfaces: tuple[Surface, ...] = ()  # the environment's rigid surfaces (`[[surfaces]]`): clamping contacts
    rotor_inertia: bool | None = None  # None: the robot file's `[rotor] include`; False: rigid links alone
    baselines: Baselines = Baselines()  # `[baselines]`: the offline answers of the baseline formulations

    def __post_init__(self):
        if self.perception not in PERCEPTIONS:
            raise ScenarioError(f"scenario {self.name!r}: perception must be 'ee' or 'arm', got {self.perception!r}")
        if not self.duration_s > 0:
            raise ScenarioError(f"scenario {self.name!r}: duration_s must be positive, got {self.duration_s}")

    @property
    def task_q_deg(self) -> tuple[float, ...] | None:
        """The posture whose EE placement is the held pose (None: home, or a path task)."""
        return self.task.q_deg if isinstance(self.task, HoldTask) else None

    def with_overrides(
        self, *, duration_s: float | None = None, seed: int | None = None, robot: str | None = None,
        rotor_inertia: bool | None = None,
    ) -> Scenario:
        """Return a copy with another duration, seed, robot (another robot holds its own home pose) or rotor switch."""
        changes: dict = {} if rotor_inertia is None else {"rotor_inertia": bool(rotor_inertia)}
        if duration_s is not None:
            changes["duration_s"] = float(duration_s)
        if seed is not None:
            changes["seed"] = int(seed)
        if robot is not None and robot != self.robot:
            changes.update(robot=robot, start_q_deg=None, baselines=Baselines())  # postures of another robot
            if isinstance(self.task, HoldTask):
                changes["task"] = HoldTask(free_axes=self.task.free_axes)
        return dataclasses.replace(self, **changes)

    def load_robot(self) -> Robot:
        """Return the scenario's robot, carrying the payload if the scenario has one, on its base position."""
        return build_robot(self.robot, self.payload, self.base_position_m, self.rotor_inertia)

    def task_and_start(self, robot: Robot, start: str = "scenario") -> tuple[pin.SE3, np.ndarray]:
        """Return the task pose (world placement of the EE) and the starting posture q0 (nq) that holds it.

        `start` (a formulation's `start`): "scenario", the posture `start_q_deg` (or the task's) gives; "fixed_best",
        the stored `[baselines] fixed_best_q_deg` (`fixed_best_start`).
        """
        if start not in STARTS:
            raise ScenarioError(f"start: {start!r} is not one of {list(STARTS)}")
        if start == "fixed_best":
            return self.fixed_best_start(robot)
        if isinstance(self.task, PathTask):
            return self._path_start(robot)
        task_q = robot.q_home if self.task.q_deg is None else robot.q_from_angles(np.radians(self.task.q_deg))
        target = frame_pose(robot, task_q)
        if self.start_q_deg is None:
            return target, task_q.copy()
        return target, solve_ik(robot, target, robot.q_from_angles(np.radians(self.start_q_deg)))


    def fixed_best_start(self, robot: Robot) -> tuple[pin.SE3, np.ndarray]:
        """Return the task pose at t = 0 and the stored `fixed_best` posture holding it (`baselines.fixed_best_start`:
        a ScenarioError naming the file, the key and the command that writes it when it is missing or stale)."""
        try:
            return fixed_best_start(self, robot)
        except BaselineError as exc:
            raise ScenarioError(str(exc)) from None

    def _path_start(self, robot: Robot) -> tuple[pin.SE3, np.ndarray]:
        """Return the first waypoint's placement and the IK posture reaching it nearest to `start_q_deg` (or home)."""
        first = self.task.waypoints[0].placement()
        guess = robot.q_home if self.start_q_deg is None else robot.q_from_angles(np.radians(self.start_q_deg))
        try:
            q0 = solve_ik(robot, first, guess)
        except ValueError as exc:
            raise ScenarioError(f"scenario {self.name!r} ({self.source or 'no file'}): task.waypoints[0] "
                                f"{list(self.task.waypoints[0].position_m)} is not reachable by {robot.name} from "
                                f"start_q_deg: {exc}") from None
        theta = robot.angles(q0)
        if np.any(theta < robot.q_min - 1e-9) or np.any(theta > robot.q_max + 1e-9):
            raise ScenarioError(f"scenario {self.name!r} ({self.source or 'no file'}): the posture reaching "
                                f"task.waypoints[0] nearest to start_q_deg leaves the joint limits "
                                f"({np.round(np.degrees(theta), 1).tolist()} deg)")
        return first, q0


def with_base(robot: Robot, position_m) -> Robot:
    """Return a copy of `robot` whose base stands at `position_m` (m, world; no rotation): every root joint's
    placement in the universe is translated (frames fixed to the universe stay where they are)."""
    model = pin.Model(robot.model)
    for jid in range(1, model.njoints):
        if model.parents[jid] == 0:
            placement = model.jointPlacements[jid].copy()
            placement.translation = placement.translation + np.asarray(position_m, dtype=float)
            model.jointPlacements[jid] = placement
    return dataclasses.replace(robot, model=model)


# ---------------------------------------------------------------------------------------------------- loading
def build_robot(name: str, payload: Payload | None = None, base_position_m: tuple[float, float, float] = (0, 0, 0),
                rotor_inertia: bool | None = None) -> Robot:
    """Return robot `name` carrying `payload` (if any), its base at `base_position_m` (world, m); `rotor_inertia`
    None follows the robot file, False loads it without rotor inertia."""
    robot = load_robot(name, rotor_inertia=rotor_inertia)
    robot = robot if payload is None else with_payload(robot, payload)
    return robot if not any(base_position_m) else with_base(robot, base_position_m)


def scenarios_dir() -> Path:
    """Return the folder of shipped scenario files (env `MPC_MASS_SCENARIOS`, else the package's)."""
    return shipped_dir("scenarios")


def shipped_scenarios() -> list[Path]:
    """Return the scenario files shipped in `scenarios/`, sorted."""
    return list(shipped_files("scenarios").values())


def scenario_names() -> list[str]:
    """Return the names of the shipped scenarios (their file stems), sorted."""
    return [p.stem for p in shipped_scenarios()]


def scenario_path(name_or_path: str | os.PathLike) -> Path:
    """Return the file of a scenario given as a path, or as a shipped name (`approach` or `approach.toml`)."""
    path = find_file("scenarios", name_or_path)
    if path is None:
        raise ScenarioError(unknown_name_message("scenarios", name_or_path))
    return path


def get_scenario(name_or_path: str | os.PathLike) -> Scenario:
    """Return the `Scenario` a shipped name or a TOML file describes; raise a clear error on bad content."""
    return load_scenario(scenario_path(name_or_path))


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Return the `Scenario` of a TOML file; errors name the file, the dotted key and the valid choices."""
    path = Path(path)
    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    _unknown(spec, TOP_KEYS, path, "")
    for key in ("robot", "human"):
        if key not in spec:
            raise ScenarioError(f"{path}: missing key {key!r}")

    def get(key, expected, default):
        return _typed(spec.get(key, default), expected, path, key)

    perception = get("perception", str, "ee")
    if perception not in PERCEPTIONS:
        raise ScenarioError(f"{path}: perception: {perception!r} is not one of {list(PERCEPTIONS)}")
    duration = get("duration_s", float, 20.0)
    if not duration > 0:
        raise ScenarioError(f"{path}: duration_s: must be positive, got {duration}")
    start = get("start_q_deg", tuple[float, ...] | None, None)
    return Scenario(
        name=get("name", str, path.stem), robot=_robot(get("robot", str, None), path), duration_s=duration,
        seed=get("seed", int, 0), human=_human(spec["human"], path), task=_task(spec.get("task", {}), path),
        start_q_deg=start, perception=perception, description=get("description", str, ""),
        payload=_payload(spec["payload"], path) if "payload" in spec else None, source=display_path(path),
        safety=_safety(spec.get("safety", {}), path),
        base_position_m=_vector(spec.get("base_position_m", [0.0, 0.0, 0.0]), 3, path, "base_position_m"),
        surfaces=_surfaces(spec.get("surfaces", []), path),
        rotor_inertia=get("rotor_inertia", bool | None, None),
        baselines=_baselines(spec.get("baselines", {}), path),
    )


def _baselines(table, path: Path) -> Baselines:
    """Return the `[baselines]`: `fixed_best_q_deg`, a list of finite angles (deg)."""
    table = _table(table, path, "baselines")
    _unknown(table, BASELINE_KEYS, path, "baselines.")
    q = table.get("fixed_best_q_deg")
    if q is None:
        return Baselines()
    q = _typed(q, tuple[float, ...], path, "baselines.fixed_best_q_deg")
    if not q or not all(math.isfinite(v) for v in q):
        raise ScenarioError(f"{path}: baselines.fixed_best_q_deg: expected finite angles in deg, one per DoF, got "
                            f"{list(q)}")
    return Baselines(fixed_best_q_deg=q)


def _surfaces(items, path: Path) -> tuple[Surface, ...]:
    """Return the `[[surfaces]]`: axis-aligned boxes (world, m) with a name, `center_m` and `half_extents_m`."""
    if not isinstance(items, list):
        raise ScenarioError(f"{path}: surfaces: expected an array of tables ([[surfaces]]), got {items!r}")
    out = []
    for i, table in enumerate(items):
        key = f"surfaces[{i}]"
        table = _table(table, path, key)
        _unknown(table, ("name", "center_m", "half_extents_m"), path, f"{key}.")
        for name in ("center_m", "half_extents_m"):
            if name not in table:
                raise ScenarioError(f"{path}: {key}.{name}: missing")
        half = _vector(table["half_extents_m"], 3, path, f"{key}.half_extents_m")
        if min(half) <= 0:
            raise ScenarioError(f"{path}: {key}.half_extents_m: every half extent must be > 0 m, got {list(half)}")
        out.append(Surface(_typed(table.get("name", f"surface_{i}"), str, path, f"{key}.name"),
                           _vector(table["center_m"], 3, path, f"{key}.center_m"), half))
    return tuple(out)


def _safety(table, path: Path) -> SafetySettings:
    """Return the `[safety]` settings: every field of `SafetySettings` is a key, checked against its type."""
    table = _table(table, path, "safety")
    fields = [f.name for f in dataclasses.fields(SafetySettings)]
    _unknown(table, fields, path, "safety.")
    hints = typing.get_type_hints(SafetySettings)
    values = {k: _typed(v, hints[k], path, f"safety.{k}") for k, v in table.items()}
    try:
        return SafetySettings(**values)
    except ValueError as exc:
        raise ScenarioError(f"{path}: safety.{exc}") from None


def _typed(value, expected, path: Path, key: str):
    """Return `value` checked against the type `expected`; raise naming the file and the dotted key."""
    try:
        return _check_type(value, expected, f"{path}: {key}")
    except (TypeError, ValueError) as exc:
        raise ScenarioError(str(exc)) from None


def _unknown(table: dict, valid, path: Path, prefix: str) -> None:
    unknown = sorted(set(table) - set(valid))
    if unknown:
        keys = ", ".join(prefix + k for k in unknown)
        where = f"[{prefix.rstrip('.')}]" if prefix else "top level"
        raise ScenarioError(f"{path}: unknown key(s) {keys} ({where}); valid keys: {list(valid)}")


def _table(value, path: Path, key: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{path}: {key}: expected a table ([{key}]), got {type(value).__name__} {value!r}")
    return value


def _robot(name: str, path: Path) -> str:
    """Return the robot reference: a registry name, or a .toml/.urdf path (relative to the scenario's folder)."""
    known = registry()
    if name in known:
        return name
    for candidate in (Path(name), path.parent / name):
        if candidate.suffix in (".toml", ".urdf") and candidate.is_file():
            return os.fspath(candidate)
    raise ScenarioError(f"{path}: robot: unknown robot {name!r}{did_you_mean(name, known)}; known robots:"
                        f" {sorted(known)}, or a path to a .urdf or robot .toml file")


def _human(table, path: Path) -> HumanSpec:
    """Return the `HumanSpec` of `[human]`: every field of the dataclass is a key, checked against its type."""
    from mpc_mass.human import make_motion

    table = dict(_table(table, path, "human"))
    fields = {f.name: f for f in dataclasses.fields(HumanSpec)}
    _unknown(table, fields, path, "human.")
    random = table.pop("random", {})
    hints = typing.get_type_hints(HumanSpec)
    values = {k: _typed(v, hints[k], path, f"human.{k}") for k, v in table.items()}
    if "params" in values:
        params = dict(values["params"])
        if isinstance(params.get("path"), str) and not Path(params["path"]).is_absolute():
            params["path"] = os.fspath(path.parent / params["path"])  # a recording beside the scenario file
        values["params"] = params
    spec = HumanSpec(**values)
    try:
        make_motion(spec.motion, **spec.params)
    except ValueError as exc:
        key = "human.motion" if str(exc).startswith("unknown motion kind") else "human.params"
        raise ScenarioError(f"{path}: {key}: {exc}") from None
    except TypeError as exc:
        raise ScenarioError(f"{path}: human.params: {exc}") from None
    if random:
        from mpc_mass.episode.randomise import DistributionError, check_random

        try:
            random = check_random(random, spec.motion, spec.params, f"{path}: human.random")
        except DistributionError as exc:
            raise ScenarioError(str(exc)) from None
        spec = dataclasses.replace(spec, random=random)
    for key in ("height_m",):
        if not getattr(spec, key) > 0:
            raise ScenarioError(f"{path}: human.{key}: must be positive, got {getattr(spec, key)}")
    for key in ("latency_s", "noise_std_m"):
        if not getattr(spec, key) >= 0:
            raise ScenarioError(f"{path}: human.{key}: must be >= 0, got {getattr(spec, key)}")
    return spec


def _task(table, path: Path) -> HoldTask | PathTask:
    table = _table(table, path, "task")
    kind = _typed(table.get("kind", "hold"), str, path, "task.kind")
    if kind not in TASK_KINDS:
        raise ScenarioError(f"{path}: task.kind: {kind!r} is not one of {list(TASK_KINDS)}")
    free = _free_axes(table["free_axes"], path) if "free_axes" in table else ()
    if kind == "hold":
        _unknown(table, ("kind", "q_deg", "free_axes"), path, "task.")
        return HoldTask(q_deg=_typed(table.get("q_deg"), tuple[float, ...] | None, path, "task.q_deg"),
                        free_axes=free)
    valid = ("kind", "waypoints", "peak_speed_m_s", "accel_limit_m_s2", "cycles", "mode", "free_axes")
    _unknown(table, valid, path, "task.")
    for key in ("waypoints", "peak_speed_m_s", "accel_limit_m_s2"):
        if key not in table:
            raise ScenarioError(f"{path}: task.{key}: missing (a path task needs {list(valid[1:4])})")
    raw = table["waypoints"]
    if not isinstance(raw, list) or len(raw) < 2:
        raise ScenarioError(f"{path}: task.waypoints: expected at least 2 waypoints ([[task.waypoints]] tables "
                            f"with position_m and rpy_deg), got {raw!r}")
    waypoints = []
    for i, wp in enumerate(raw):
        key = f"task.waypoints[{i}]"
        wp = _table(wp, path, key)
        _unknown(wp, ("position_m", "rpy_deg"), path, f"{key}.")
        if "position_m" not in wp:
            raise ScenarioError(f"{path}: {key}.position_m: missing")
        waypoints.append(Waypoint(position_m=_vector(wp["position_m"], 3, path, f"{key}.position_m"),
                                  rpy_deg=_vector(wp.get("rpy_deg", [0.0, 0.0, 0.0]), 3, path, f"{key}.rpy_deg")))
    speed = _typed(table["peak_speed_m_s"], float, path, "task.peak_speed_m_s")
    accel = _typed(table["accel_limit_m_s2"], float, path, "task.accel_limit_m_s2")
    cycles = _typed(table.get("cycles", 1), int, path, "task.cycles")
    mode = _typed(table.get("mode", "back_and_forth"), str, path, "task.mode")
    for key, value in (("peak_speed_m_s", speed), ("accel_limit_m_s2", accel), ("cycles", cycles)):
        if not value > 0:
            raise ScenarioError(f"{path}: task.{key}: must be positive, got {value}")
    if mode not in PATH_MODES:
        raise ScenarioError(f"{path}: task.mode: {mode!r} is not one of {list(PATH_MODES)}")
    return PathTask(waypoints=tuple(waypoints), peak_speed_m_s=speed, accel_limit_m_s2=accel, cycles=cycles,
                    mode=mode, free_axes=free)


def _free_axes(value, path: Path) -> tuple[str, ...]:
    """Return `task.free_axes` checked: a list of distinct entries of `mpc_mass.control.FREE_AXES`."""
    from mpc_mass.control.tasks import FREE_AXES, check_free_axes  # deferred: the QP's imports are slow

    axes = _typed(value, tuple[str, ...], path, "task.free_axes")
    try:
        return check_free_axes(axes)
    except ValueError:
        raise ScenarioError(f"{path}: task.free_axes: {list(axes)!r} is not a list of distinct entries of "
                            f"{list(FREE_AXES)} (the tool rotations a task may leave free)") from None


def _vector(value, n: int, path: Path, key: str) -> tuple[float, ...]:
    out = _typed(value, tuple[float, ...], path, key)
    if len(out) != n:
        raise ScenarioError(f"{path}: {key}: expected {n} numbers, got {len(out)}: {list(value)}")
    if not all(math.isfinite(v) for v in out):
        raise ScenarioError(f"{path}: {key}: expected finite numbers, got {list(value)}")
    return out


def _payload(table, path: Path) -> Payload:
    """Return the `[payload]`: mass (kg), CoM (m, EE frame), inertia about the CoM (kg m², EE frame axes)."""
    table = _table(table, path, "payload")
    _unknown(table, ("mass_kg", "com_m", "inertia_kg_m2"), path, "payload.")
    if "mass_kg" not in table:
        raise ScenarioError(f"{path}: payload.mass_kg: missing")
    mass = _typed(table["mass_kg"], float, path, "payload.mass_kg")
    if not (mass > 0 and math.isfinite(mass)):
        raise ScenarioError(f"{path}: payload.mass_kg: must be a positive number of kg, got {mass}")
    com = _vector(table.get("com_m", [0.0, 0.0, 0.0]), 3, path, "payload.com_m")
    raw = table.get("inertia_kg_m2", [0.0] * 6)
    key = "payload.inertia_kg_m2"
    shape = ("a 3x3 matrix [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]] "
             "or 6 values [ixx, ixy, ixz, iyy, iyz, izz]")
    if isinstance(raw, list) and len(raw) == 3 and all(isinstance(r, list) for r in raw):
        rows = [_vector(r, 3, path, f"{key}[{i}]") for i, r in enumerate(raw)]
        inertia = np.array(rows)
        if not np.allclose(inertia, inertia.T, rtol=0, atol=1e-12 * max(1.0, np.abs(inertia).max())):
            raise ScenarioError(f"{path}: {key}: the 3x3 inertia must be symmetric, got {raw}")
    elif isinstance(raw, list) and len(raw) == 6 and not any(isinstance(r, list) for r in raw):
        ixx, ixy, ixz, iyy, iyz, izz = _vector(raw, 6, path, key)
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    else:
        raise ScenarioError(f"{path}: {key}: expected {shape}, got {raw!r}")
    eig = np.linalg.eigvalsh(inertia)
    tol = 1e-12 * max(1.0, abs(eig).max())
    if eig.min() < -tol or any(eig[i] > eig[(i + 1) % 3] + eig[(i + 2) % 3] + tol for i in range(3)):
        raise ScenarioError(f"{path}: {key}: not a physical inertia (principal moments {eig.tolist()} must be >= 0 "
                            "and satisfy the triangle inequality)")
    return Payload(mass_kg=mass, com_m=com, inertia_kg_m2=tuple(tuple(float(v) for v in r) for r in inertia))
