"""The robot's kinematics and dynamics of one closed-loop tick, computed once and read by every phase.

`RobotTick` holds what the tick's phases read about the robot at (q, v): M, h(q, v), the lower Cholesky factor of M
and its inverse, and per candidate body frame (the end-effector first, then the frame carrying each link capsule)
its world placement, LOCAL_WORLD_ALIGNED Jacobian and a = 0 classical acceleration, and the link capsules' end
points. Perception, the masses, the safety layer, the QP and the log read it (as pink's `Configuration`: the
kinematics once, every task reads them) instead of querying Pinocchio's `Data` phase by phase.

Two producers compute the same quantities (`KINEMATICS`):

* "compiled" (the loop's default): one call of a CasADi function generated from the project's own transcription
  (`mpc_mass.model.symbolic`: CRBA, RNEA, the frames' Jacobians, the drifts by forward-mode AD of J(q) v along
  q̇ = T(q) v, a dense Cholesky factor and its triangular inverse), compiled to C once per robot and cached
  (`mpc_mass.model.compile`); in a process, every episode of the same robot reuses the loaded function;
* "pinocchio": Pinocchio's algorithms (forwardKinematics with a = 0, crba, nonLinearEffects,
  computeJointJacobians, getFrameJacobian, getFrameClassicalAcceleration) and NumPy's Cholesky: the reference
  the compiled call is tested against (`tests/test_tick_kinematics.py`, to 1e-9 on the states of a short
  episode of every shipped scenario).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from mpc_mass.model.buffered import BufferedCall
from mpc_mass.model.compile import maybe_compile
from mpc_mass.model.link_capsules import LinkCapsules
from mpc_mass.model.point_kinematics import symmetric_from_upper
from mpc_mass.model.robots import Robot

KINEMATICS = ("compiled", "pinocchio")


@dataclass(frozen=True, eq=False)
class RobotTick:
    """The robot at one tick (world frame, SI; B body frames: the end-effector, then each link capsule's frame).

    `frame_R` (B, 3, 3) and `frame_p` (B, 3, m) are the frames' world placements, `frame_J` (B, 6, nv) their
    LOCAL_WORLD_ALIGNED Jacobians [linear; angular], `frame_acc` (B, 6) their classical accelerations at a = 0
    (m/s², rad/s²); `link_p0`, `link_p1` (S, 3) the link capsules' end points (m).
    """

    q: np.ndarray  # (nq,)
    v: np.ndarray  # (nv,) rad/s
    M: np.ndarray  # (nv, nv) kg m²
    h: np.ndarray  # (nv,) N m, Coriolis, centrifugal and gravity torques
    chol_M: np.ndarray  # (nv, nv) lower L with M = L Lᵀ
    chol_inv: np.ndarray  # (nv, nv) L⁻¹
    frame_R: np.ndarray
    frame_p: np.ndarray
    frame_J: np.ndarray
    frame_acc: np.ndarray
    link_p0: np.ndarray
    link_p1: np.ndarray

    def placement(self, body: int = 0) -> pin.SE3:
        """Return body frame `body`'s world placement (0: the end-effector)."""
        return pin.SE3(self.frame_R[body], self.frame_p[body])


@dataclass(frozen=True)
class TickFrames:
    """Which frames a tick reads: the body frames (end-effector first, then per link capsule its carrying joint's
    frame) and the link capsules' start and end frames (Pinocchio frame ids)."""

    body: tuple[int, ...]
    link_start: tuple[int, ...]
    link_end: tuple[int, ...]

    @classmethod
    def of(cls, robot: Robot, geometry: LinkCapsules) -> TickFrames:
        """Return the frames of `robot`'s end-effector and of `geometry`'s link capsules."""
        segments = geometry.segments
        return cls((robot.ee_frame_id,) + tuple(robot.model.getFrameId(s.joint) for s in segments),
                   tuple(s.start_frame for s in segments), tuple(s.end_frame for s in segments))


def pinocchio_tick(robot: Robot, data: pin.Data, frames: TickFrames, q: np.ndarray, v: np.ndarray) -> RobotTick:
    """Return the tick's `RobotTick` by Pinocchio's algorithms (the reference), using `data` as scratch."""
    model = robot.model
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    acc = np.array([pin.getFrameClassicalAcceleration(model, data, f, pin.LOCAL_WORLD_ALIGNED).vector
                    for f in frames.body])
    M = pin.crba(model, data, q)
    if M[-1, 0] == 0.0 and M[0, -1] != 0.0:  # only the upper triangle filled (older bindings)
        M = symmetric_from_upper(M)
    M = M.copy()
    h = pin.nonLinearEffects(model, data, q, v).copy()
    pin.computeJointJacobians(model, data, q)
    J = np.array([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED) for f in frames.body])
    chol = np.linalg.cholesky(M)
    oMf = data.oMf
    return RobotTick(q, v, M, h, chol, np.linalg.inv(chol),
                     np.array([oMf[f].rotation for f in frames.body]),
                     np.array([oMf[f].translation for f in frames.body]), J, acc,
                     np.array([oMf[f].translation for f in frames.link_start]).reshape(-1, 3),
                     np.array([oMf[f].translation for f in frames.link_end]).reshape(-1, 3))


def _cholesky(M: ca.SX) -> ca.SX:
    """Return the lower Cholesky factor L of the SPD matrix M (M = L Lᵀ), column by column."""
    n = M.shape[0]
    L = ca.SX.zeros(n, n)
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s = s - L[j, k] * L[j, k]
        L[j, j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s = s - L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    return L


def _lower_inverse(L: ca.SX) -> ca.SX:
    """Return L⁻¹ of a lower-triangular L by forward substitution (lower triangular)."""
    n = L.shape[0]
    X = ca.SX.zeros(n, n)
    for c in range(n):
        X[c, c] = 1.0 / L[c, c]
        for i in range(c + 1, n):
            s = 0
            for k in range(c, i):
                s = s - L[i, k] * X[k, c]
            X[i, c] = s / L[i, i]
    return X


def _layout(nv: int, n_body: int, n_link: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """Return the compiled output's blocks, in order: (name, shape as stored column-major)."""
    return (("M", (nv, nv)), ("h", (nv,)), ("chol_M", (nv, nv)), ("chol_inv", (nv, nv)),
            ("frame_R", (3, 3, n_body)), ("frame_p", (3, n_body)), ("frame_J", (nv, 6, n_body)),
            ("frame_acc", (6, n_body)), ("link_p0", (3, n_link)), ("link_p1", (3, n_link)))


def _tick_function(robot: Robot, frames: TickFrames, name: str) -> ca.Function:
    """Return the SX function (q, v) → every `RobotTick` array, flattened in `_layout`'s order (one column)."""
    from mpc_mass.model.symbolic import SymbolicRobot

    sym = SymbolicRobot(robot)
    q, v = sym.q, sym.v
    M = sym.mass_matrix_expr()
    h = sym.rnea_expr(ca.SX.zeros(robot.model.nv), v)
    L = _cholesky(M)
    parts = [M, h, L, _lower_inverse(L)]
    Rs, ps, Js, accs = [], [], [], []
    for f in frames.body:
        R, p = sym.frame_id_placement_expr(f)
        J = sym.frame_id_jacobian_expr(f)
        Rs.append(R)
        ps.append(p)
        Js.append(J)
        accs.append(sym.rate_at_rest_expr(J @ v))
    ends = [[sym.frame_id_placement_expr(f)[1] for f in group] for group in (frames.link_start, frames.link_end)]
    parts += [ca.vertcat(*[ca.vec(R.T) for R in Rs]), ca.vertcat(*ps),
              ca.vertcat(*[ca.vec(J.T) for J in Js]), ca.vertcat(*accs)]
    parts += [ca.vertcat(*group) if group else ca.SX(0, 1) for group in ends]
    out = ca.vertcat(*[ca.vec(p) for p in parts])
    return ca.Function(name, [q, v], [out], ["q", "v"], ["tick"])


_LOADED: dict[str, ca.Function] = {}  # fingerprint → compiled function: the episodes of one robot share it


def compiled_tick_function(robot: Robot, frames: TickFrames) -> ca.Function:
    """Return the compiled tick function of `robot` and `frames` (built and compiled once; cached on disk and in
    this process)."""
    key = f"{robot.fingerprint}_{frames}"
    if key not in _LOADED:
        name = f"tick_{robot.name}_{len(frames.body)}b".replace("-", "_")
        _LOADED[key] = maybe_compile(_tick_function(robot, frames, name))
    return _LOADED[key]


class CompiledTick:
    """`RobotTick`s of one robot by its compiled tick function (one call per tick, through its buffer)."""

    def __init__(self, robot: Robot, frames: TickFrames) -> None:
        self.frames = frames
        self._call = BufferedCall(compiled_tick_function(robot, frames))
        nv = robot.model.nv
        self._blocks = []
        i = 0
        for name, shape in _layout(nv, len(frames.body), len(frames.link_start)):
            n = int(np.prod(shape))
            self._blocks.append((name, i, i + n, shape))
            i += n

    def __call__(self, q: np.ndarray, v: np.ndarray) -> RobotTick:
        """Return the `RobotTick` at configuration q (nq) and velocity v (nv, rad/s)."""
        out = self._call(q, v)[0]
        arrays = {name: out[a:b].reshape(shape, order="F") for name, a, b, shape in self._blocks}
        return RobotTick(
            np.asarray(q, dtype=float), np.asarray(v, dtype=float), arrays["M"], arrays["h"], arrays["chol_M"],
            arrays["chol_inv"], arrays["frame_R"].transpose(2, 1, 0), arrays["frame_p"].T,
            arrays["frame_J"].transpose(2, 1, 0), arrays["frame_acc"].T, arrays["link_p0"].T, arrays["link_p1"].T)


def tick_kinematics(robot: Robot, geometry: LinkCapsules, kinematics: str = "compiled"):
    """Return the callable (q, v, data) → `RobotTick` of a `KINEMATICS` name for `robot` and its link capsules."""
    if kinematics not in KINEMATICS:
        raise ValueError(f"kinematics must be one of {list(KINEMATICS)}, got {kinematics!r}")
    frames = TickFrames.of(robot, geometry)
    if kinematics == "compiled":
        call = CompiledTick(robot, frames)
        return lambda q, v, data: call(q, v)
    return functools.partial(_pinocchio_call, robot, frames)


def _pinocchio_call(robot: Robot, frames: TickFrames, q: np.ndarray, v: np.ndarray, data: pin.Data) -> RobotTick:
    """Return `pinocchio_tick` with the tick's arguments last (the "pinocchio" callable)."""
    return pinocchio_tick(robot, data, frames, q, v)


__all__ = ["KINEMATICS", "CompiledTick", "RobotTick", "TickFrames", "compiled_tick_function", "pinocchio_tick",
           "tick_kinematics"]
