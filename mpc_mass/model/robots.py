"""Robot registry: `robots/*.toml` or a user's URDF → `Robot` (reduced Pinocchio model + limits).

Joint coordinates. Pinocchio stores a continuous (unbounded revolute) joint as
nq = 2 numbers, (cos θ, sin θ). Everything the user writes in a TOML file or
passes as `q_home` is per degree of freedom (one angle θ per continuous joint,
length nv); `Robot.q_home` is in Pinocchio's nq layout. `Robot.q_min/q_max`
are per degree of freedom (length nv, ±inf for continuous joints);
`Robot.angles(q)` converts a Pinocchio configuration back to that layout.

Rotor inertia. A robot file's `[rotor] armature_kg_m2` (per DoF: motor rotor inertia × gear ratio², seen at the
joint) becomes `model.armature`, which Pinocchio's `crba`/`rnea`/`aba` and the symbolic transcription add on the
diagonal of M. The loader applies it unless the file says `[rotor] include = false` (of the shipped files only
jaco2's, see robots/README.md) or `load_robot(..., rotor_inertia=False)`; `rotor_inertia=True` applies it regardless.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib.metadata
import math
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from mpc_mass.shipped import shipped_dir, unknown_name_message

# Joint models the symbolic transcription (`mpc_mass.model.symbolic`) handles.
REVOLUTE = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2, "JointModelRevoluteUnaligned": None}
CONTINUOUS = {
    "JointModelRUBX": 0,
    "JointModelRUBY": 1,
    "JointModelRUBZ": 2,
    "JointModelRevoluteUnboundedUnaligned": None,
}
PRISMATIC = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2, "JointModelPrismaticUnaligned": None}
SUPPORTED_JOINTS = {**REVOLUTE, **CONTINUOUS, **PRISMATIC}


class RobotError(ValueError):
    """A robot description or request that cannot be honoured (the message says why and what is valid)."""


def robots_dir() -> Path:
    """Return the folder holding the robot TOMLs (env `MPC_MASS_ROBOTS`, else the package's `robots/`)."""
    return shipped_dir("robots")


def example_robot_data_dir() -> Path:
    """Return example-robot-data's `robots/` folder inside site-packages."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:  # pragma: no cover - dependency
        raise RobotError("example-robot-data is not installed (pip install example-robot-data)") from exc
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))


def registry() -> dict[str, Path]:
    """Return the known robot names mapped to their TOML files."""
    return {p.stem: p for p in sorted(robots_dir().glob("*.toml"))}


@dataclass(frozen=True, eq=False)
class Robot:
    """A fixed-base arm: reduced Pinocchio model, end-effector frame, home posture and limits (SI, rad)."""

    name: str
    model: pin.Model
    ee_frame: str
    q_home: np.ndarray  # Pinocchio configuration (nq)
    q_min: np.ndarray  # per DoF, rad or m (nv); ±inf for continuous joints
    q_max: np.ndarray
    v_max: np.ndarray  # rad/s or m/s (nv)
    tau_max: np.ndarray  # N m or N (nv)
    urdf_path: Path | None = None
    description: str = ""
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    q_regularization: float | None = None  # kg/rad², Gauss–Newton MPC ρ_q (`[ocp]`); None: measured at the start
    rotor_source: str = ""  # where the armature values come from (`[rotor] source`); "" when there are none

    @property
    def armature(self) -> np.ndarray:
        """Return the rotor inertia seen at each joint (kg m² or kg, nv): a copy of `model.armature`."""
        return np.array(self.model.armature, dtype=float)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @functools.cached_property
    def ee_frame_id(self) -> int:
        """Return the end-effector frame's Pinocchio id (looked up once: frames are only ever appended)."""
        return self.model.getFrameId(self.ee_frame)

    @functools.cached_property
    def fingerprint(self) -> str:
        """Return a digest of everything the robot's numbers depend on: every field (limits, home posture, ρ_q, …)
        and the model's tree, joint types and placements, inertias, armature, gravity and frames; two robots with the
        same fingerprint compute the same kinematics, dynamics and limits (a key for compiled and built objects)."""
        import hashlib

        model, h = self.model, hashlib.sha256()
        for f in dataclasses.fields(self):
            if f.name != "model":
                value = getattr(self, f.name)
                h.update(f.name.encode() + (np.asarray(value).tobytes() if isinstance(value, np.ndarray)
                                            else repr(value).encode()))
        h.update(repr((model.nq, model.nv, tuple(model.parents), tuple(model.names))).encode())
        for i in range(model.njoints):
            h.update(model.joints[i].shortname().encode() + model.jointPlacements[i].homogeneous.tobytes()
                     + np.asarray(model.inertias[i].matrix()).tobytes())
        for fr in model.frames:
            h.update(repr((fr.name, fr.parentJoint, int(fr.type))).encode() + fr.placement.homogeneous.tobytes())
        h.update(np.asarray(model.armature).tobytes() + np.asarray(model.gravity.linear).tobytes())
        return h.hexdigest()[:24]

    @functools.cached_property
    def _angle_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return `angle_layout(self.model)`, computed once."""
        return angle_layout(self.model)

    @property
    def joint_names(self) -> list[str]:
        """Return the names of the moving joints, in model order."""
        return list(self.model.names[1:])

    @property
    def moving_mass(self) -> float:
        """Return the mass of every body carried by a joint (kg), the base excluded."""
        return float(sum(self.model.inertias[j].mass for j in range(1, self.model.njoints)))

    def frame_id(self, frame: str | None) -> int:
        """Return the Pinocchio id of `frame` (default: the end-effector), with close matches on error."""
        return self.model.getFrameId(check_frame(self.model, frame or self.ee_frame))

    def q_from_angles(self, theta: np.ndarray) -> np.ndarray:
        """Return the Pinocchio configuration (nq) of per-DoF joint coordinates `theta` (nv)."""
        return q_from_angles(self.model, theta, self._angle_layout)

    def angles(self, q: np.ndarray) -> np.ndarray:
        """Return per-DoF joint coordinates (nv; atan2 for continuous joints) of configuration `q` (nq)."""
        q = np.asarray(q, dtype=float)
        v0, q0, v1, q1 = self._angle_layout
        out = np.empty(self.nv)
        out[v0] = q[q0]
        if v1.size:
            out[v1] = np.arctan2(q[q1 + 1], q[q1])
        return out

    def random_q(self, rng: np.random.Generator) -> np.ndarray:
        """Return a configuration drawn uniformly inside the position limits (±π for continuous joints)."""
        lo = np.where(np.isfinite(self.q_min), self.q_min, -math.pi)
        hi = np.where(np.isfinite(self.q_max), self.q_max, math.pi)
        return self.q_from_angles(rng.uniform(lo, hi))


@dataclass(frozen=True)
class Payload:
    """A rigid body carried at the end-effector: mass (kg), CoM (m) and inertia about the CoM (kg m²), EE frame."""

    mass_kg: float
    com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia_kg_m2: tuple[tuple[float, float, float], ...] = ((0.0, 0.0, 0.0),) * 3

    def inertia(self) -> pin.Inertia:
        """Return the payload's spatial inertia, expressed in the EE frame."""
        return pin.Inertia(float(self.mass_kg), np.asarray(self.com_m, dtype=float),
                           np.asarray(self.inertia_kg_m2, dtype=float))


def with_payload(robot: Robot, payload: Payload) -> Robot:
    """Return a new `Robot` whose model carries `payload` rigidly at the end-effector frame.

    The payload's inertia is appended to the EE frame's parent joint at the EE frame's placement
    (`pin.Model.appendBodyToJoint`), so every quantity computed from the model (M, m_u, RNEA, ABA, and the
    symbolic transcription of `mpc_mass.model.symbolic`) includes it. The original robot is unchanged.
    """
    model = pin.Model(robot.model)
    frame = model.frames[robot.ee_frame_id]
    model.appendBodyToJoint(frame.parentJoint, payload.inertia(), frame.placement)
    return dataclasses.replace(robot, model=model)


def angle_layout(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return (idx_v, idx_q) of the one-coordinate joints and (idx_v, idx_q of cos θ) of the continuous ones."""
    plain, cont = [], []
    for j in model.joints[1:]:
        (cont if j.nq == 2 else plain).append((j.idx_v, j.idx_q))
    v0, q0 = (np.array(c, dtype=int) for c in zip(*plain)) if plain else (np.zeros(0, int),) * 2
    v1, q1 = (np.array(c, dtype=int) for c in zip(*cont)) if cont else (np.zeros(0, int),) * 2
    return v0, q0, v1, q1


def q_from_angles(model: pin.Model, theta: np.ndarray, layout: tuple | None = None) -> np.ndarray:
    """Return the nq configuration of per-DoF coordinates `theta` (nv) for `model` (`layout`: its
    `angle_layout`, when already known)."""
    theta = np.asarray(theta, dtype=float).reshape(-1)
    if theta.size != model.nv:
        raise RobotError(f"expected {model.nv} joint coordinates (one per DoF), got {theta.size}")
    v0, q0, v1, q1 = angle_layout(model) if layout is None else layout
    q = np.empty(model.nq)
    q[q0] = theta[v0]
    if v1.size:
        q[q1], q[q1 + 1] = np.cos(theta[v1]), np.sin(theta[v1])
    return q


def check_frame(model: pin.Model, frame: str) -> str:
    """Return `frame` if the model has it; otherwise raise naming close matches."""
    if not model.existFrame(frame):
        names = [f.name for f in model.frames]
        close = difflib.get_close_matches(frame, names, n=5, cutoff=0.4)
        hint = f"close matches: {close}" if close else f"frames: {names}"
        raise RobotError(f"unknown frame {frame!r} in model {model.name!r}; {hint}")
    return frame


def check_supported(model: pin.Model) -> None:
    """Raise if a joint of `model` is of a type the symbolic transcription does not support."""
    for jid in range(1, model.njoints):
        kind = model.joints[jid].shortname()
        if kind not in SUPPORTED_JOINTS:
            raise RobotError(
                f"joint {model.names[jid]!r} has type {kind}, which mpc_mass does not support; "
                "supported: revolute, continuous and prismatic joints about any axis "
                "(fixed joints are merged; lock other joints with locked_joints=...)"
            )


def _per_dof(values, model: pin.Model, what: str, scale: float = 1.0) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1) * scale
    if arr.size != model.nv:
        raise RobotError(
            f"{what} has {arr.size} values but the model has {model.nv} degrees of freedom ({list(model.names[1:])})"
        )
    return arr


def check_armature(values, model: pin.Model, what: str = "armature") -> np.ndarray:
    """Return `values` (per DoF, or one number for all) as the armature (kg m²; kg for prismatic joints); raise
    naming `what` if it has the wrong length, or is negative or not finite."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise RobotError(f"{what} must be a list of numbers (kg m², one per DoF), got {values!r}") from None
    arr = np.full(model.nv, float(arr)) if arr.ndim == 0 else _per_dof(arr, model, what)
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise RobotError(f"{what} must be finite and >= 0 (kg m², one per DoF), got {arr.tolist()}")
    return arr


def _default_ee_frame(model: pin.Model) -> str:
    """The deepest BODY frame: the last body frame attached to the last joint."""
    last = model.njoints - 1
    bodies = [f.name for f in model.frames if f.parentJoint == last and f.type == pin.FrameType.BODY]
    return bodies[-1] if bodies else model.frames[-1].name


def _urdf_limits(model: pin.Model) -> tuple[np.ndarray, ...]:
    q_min, q_max = np.full(model.nv, -np.inf), np.full(model.nv, np.inf)
    for j in model.joints[1:]:
        if j.nq == 1:
            q_min[j.idx_v] = model.lowerPositionLimit[j.idx_q]
            q_max[j.idx_v] = model.upperPositionLimit[j.idx_q]
    return q_min, q_max, model.velocityLimit.copy(), model.effortLimit.copy()


def build_robot(
    urdf_path: Path,
    *,
    name: str,
    ee_frame: str | None = None,
    locked_joints: Mapping[str, float] | Iterable[str] = (),
    q_home: np.ndarray | None = None,
    limits: Mapping[str, np.ndarray] | None = None,
    description: str = "",
    q_regularization: float | None = None,
    armature: np.ndarray | None = None,
    armature_label: str = "armature",
    rotor_source: str = "",
) -> Robot:
    """Return a `Robot` from a URDF file, locking joints (name → rad or m) and overriding limits (per DoF).

    `armature` (per DoF, or one number for every DoF; kg m²) sets `model.armature`; None keeps the URDF's (zero).
    Errors name `armature_label`.
    """
    urdf_path = Path(urdf_path)
    if not urdf_path.is_file():
        raise RobotError(f"URDF file not found: {urdf_path}")
    full = pin.buildModelFromUrdf(str(urdf_path))
    locked = dict(locked_joints) if isinstance(locked_joints, Mapping) else {n: 0.0 for n in locked_joints}
    if locked:
        unknown = [n for n in locked if not full.existJointName(n)]
        if unknown:
            raise RobotError(f"cannot lock unknown joints {unknown}; joints: {list(full.names[1:])}")
        q_ref = pin.neutral(full)
        for jname, value in locked.items():
            j = full.joints[full.getJointId(jname)]
            if j.nq == 2:
                q_ref[j.idx_q : j.idx_q + 2] = (math.cos(value), math.sin(value))
            elif j.nq == 1:
                q_ref[j.idx_q] = value
        model = pin.buildReducedModel(full, [full.getJointId(n) for n in locked], q_ref)
    else:
        model = full
    model.name = name
    check_supported(model)
    if armature is not None:
        model.armature = check_armature(armature, model, armature_label)
    ee = check_frame(model, ee_frame) if ee_frame else _default_ee_frame(model)
    q_min, q_max, v_max, tau_max = _urdf_limits(model)
    for key, arr in (limits or {}).items():
        value = _per_dof(arr, model, f"limit {key!r}")
        {"q_min": q_min, "q_max": q_max, "v_max": v_max, "tau_max": tau_max}[key][:] = value
    home = pin.neutral(model) if q_home is None else q_from_angles(model, _per_dof(q_home, model, "q_home"))
    for arr in (q_min, q_max, v_max, tau_max, home):
        arr.setflags(write=False)
    return Robot(
        name=name,
        model=model,
        ee_frame=ee,
        q_home=home,
        q_min=q_min,
        q_max=q_max,
        v_max=v_max,
        tau_max=tau_max,
        urdf_path=urdf_path,
        description=description,
        locked_joints=locked,
        q_regularization=q_regularization,
        rotor_source=rotor_source if np.any(model.armature > 0) else "",
    )


_LIMIT_KEYS = {  # TOML key → (Robot field, scale to SI)
    "q_min_deg": ("q_min", math.pi / 180),
    "q_max_deg": ("q_max", math.pi / 180),
    "q_min": ("q_min", 1.0),
    "q_max": ("q_max", 1.0),
    "v_max_deg_s": ("v_max", math.pi / 180),
    "v_max": ("v_max", 1.0),
    "tau_max_Nm": ("tau_max", 1.0),
    "tau_max": ("tau_max", 1.0),
}
_TOML_KEYS = {"name", "description", "urdf", "ee_frame", "locked_joints", "q_home_deg", "q_home", "limits", "ocp",
              "rotor"}
_OCP_KEYS = {"q_regularization"}
_ROTOR_KEYS = {"armature_kg_m2", "source", "estimated", "include"}


def _urdf_from_spec(spec: dict, toml_path: Path) -> Path:
    src = spec.get("urdf")
    if not isinstance(src, dict) or "path" not in src:
        raise RobotError(f"{toml_path}: [urdf] needs 'path' (and 'source' = 'project' or 'example-robot-data')")
    source = src.get("source", "project")
    if source == "project":
        return (toml_path.parent / src["path"]).resolve()
    if source == "example-robot-data":
        return example_robot_data_dir() / src["path"]
    raise RobotError(f"{toml_path}: unknown urdf source {source!r}; choose 'project' or 'example-robot-data'")


def _rotor_from_spec(spec: dict, path: Path, rotor_inertia: bool | None) -> dict:
    """Return build_robot's armature keywords from the file's `[rotor]` table (checked) and the switch."""
    rotor = spec.get("rotor")
    if rotor is None:
        return {"armature": None if rotor_inertia is not False else 0.0}
    if not isinstance(rotor, dict) or set(rotor) - _ROTOR_KEYS:
        extra = sorted(set(rotor) - _ROTOR_KEYS) if isinstance(rotor, dict) else rotor
        raise RobotError(f"{path}: [rotor] takes only {sorted(_ROTOR_KEYS)}, got {extra!r}")
    if "armature_kg_m2" not in rotor:
        raise RobotError(f"{path}: [rotor] needs armature_kg_m2 (kg m², one per DoF: rotor inertia × gear ratio²)")
    include = rotor.get("include", True)
    if not isinstance(include, bool):
        raise RobotError(f"{path}: [rotor] include must be true or false, got {include!r}")
    source = rotor.get("source", "")
    if not isinstance(source, str):
        raise RobotError(f"{path}: [rotor] source must be a string, got {source!r}")
    values = rotor["armature_kg_m2"]
    if not isinstance(values, list):
        raise RobotError(f"{path}: [rotor] armature_kg_m2 must be a list (kg m², one per DoF), got {values!r}")
    estimated = rotor.get("estimated", [])
    if not isinstance(estimated, list) or not all(isinstance(e, bool) for e in estimated) or (
            estimated and len(estimated) != len(values)):
        raise RobotError(f"{path}: [rotor] estimated must be a list of true/false, one per armature_kg_m2 entry, "
                         f"got {estimated!r}")
    label = f"{path}: [rotor] armature_kg_m2"
    on = include if rotor_inertia is None else rotor_inertia
    return {"armature": values if on else 0.0, "armature_label": label, "rotor_source": source}


def load_robot_toml(path: Path, *, rotor_inertia: bool | None = None, **overrides) -> Robot:
    """Return the `Robot` a robot TOML file describes; keyword overrides win over the file.

    `rotor_inertia`: None follows the file (`[rotor] include`, default true); False gives zero armature; True
    uses the file's `armature_kg_m2` even where `include = false`.
    """
    spec = tomllib.loads(Path(path).read_text())
    unknown = set(spec) - _TOML_KEYS
    if unknown:
        raise RobotError(f"{path}: unknown keys {sorted(unknown)}; valid: {sorted(_TOML_KEYS)}")
    limits = {}
    for key, value in spec.get("limits", {}).items():
        if key not in _LIMIT_KEYS:
            raise RobotError(f"{path}: unknown limit {key!r}; valid: {sorted(_LIMIT_KEYS)}")
        field_name, scale = _LIMIT_KEYS[key]
        limits[field_name] = np.asarray(value, dtype=float) * scale
    ocp = spec.get("ocp", {})
    if not isinstance(ocp, dict) or set(ocp) - _OCP_KEYS:
        raise RobotError(f"{path}: [ocp] takes only {sorted(_OCP_KEYS)}, got {ocp!r}")
    rho = ocp.get("q_regularization")
    if rho is not None and (isinstance(rho, bool) or not isinstance(rho, (int, float)) or not rho >= 0):
        raise RobotError(f"{path}: [ocp] q_regularization must be a number >= 0 (kg/rad²), got {rho!r}")
    q_home = spec.get("q_home")
    if "q_home_deg" in spec:
        q_home = np.radians(np.asarray(spec["q_home_deg"], dtype=float))
    kwargs = dict(
        name=spec.get("name", Path(path).stem),
        ee_frame=spec.get("ee_frame"),
        locked_joints=spec.get("locked_joints", {}),
        q_home=q_home,
        limits=limits,
        description=spec.get("description", ""),
        q_regularization=None if rho is None else float(rho),
        **_rotor_from_spec(spec, Path(path), rotor_inertia),
    )
    kwargs.update({k: v for k, v in overrides.items() if v is not None and v != ()})
    return build_robot(_urdf_from_spec(spec, Path(path)), **kwargs)


def load_robot(
    name_or_urdf_path: str | os.PathLike,
    *,
    ee_frame: str | None = None,
    locked_joints: Mapping[str, float] | Iterable[str] = (),
    q_home: np.ndarray | None = None,
    rotor_inertia: bool | None = None,
) -> Robot:
    """Return a `Robot` from a registry name (`mpc-mass robots`), a robot TOML or any URDF file.

    `rotor_inertia`: None follows the robot file's `[rotor]` table (on unless `include = false`); False loads the
    model without rotor inertia (zero `model.armature`), for comparison; True uses the file's values regardless.
    """
    key = os.fspath(name_or_urdf_path)
    known = registry()
    kwargs = dict(ee_frame=ee_frame, locked_joints=locked_joints, q_home=q_home)
    if key in known:
        return load_robot_toml(known[key], rotor_inertia=rotor_inertia, **kwargs)
    path = Path(key)
    if path.suffix == ".toml" and path.is_file():
        return load_robot_toml(path, rotor_inertia=rotor_inertia, **kwargs)
    if path.suffix == ".urdf":
        return build_robot(path, name=path.stem, armature=0.0 if rotor_inertia is False else None, **kwargs)
    raise RobotError(unknown_name_message("robots", key))
