"""The shared torque controller: settings, the per-tick `TorqueQP.solve`, its result and its fallback."""

from __future__ import annotations

import functools
import math
import time
import types
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.control.backends import SOLVED_STATUSES, CvxpyBackend, QPError
from mpc_mass.control.codegen import CodegenBackend, structure_key
from mpc_mass.control.dense import DenseBackend
from mpc_mass.control.limits import (
    BoxLimit,
    EnergyLimit,
    EnergyRows,
    JointPositionLimit,
    JointVelocityLimit,
    TorqueLimit,
)
from mpc_mass.control.problem import QPProblem
from mpc_mass.control.state import ControlState, EnergyBound, TaskReference
from mpc_mass.control.tasks import PoseTask, PostureTask, TorqueRegularisation
from mpc_mass.model.robots import Robot

QP_BACKENDS = ("auto", "daqp", "cvxpygen", "osqp", "clarabel")  # the values of QPSettings.solver; auto: daqp


@dataclass(frozen=True)
class QPSettings:
    """Gains, weights, limit handling and solver of the torque QP (SI units)."""

    kp_pos: float = 400.0  # 1/s², end-effector position stiffness
    kd_pos: float = 40.0  # 1/s, position damping (2√kp_pos: critically damped)
    kp_rot: float = 400.0  # 1/s², orientation stiffness
    kd_rot: float = 40.0  # 1/s, orientation damping (2√kp_rot)
    weight_pose: float = 1.0  # pose residual weight, 1/(m/s²)² and 1/(rad/s²)²: high
    kp_posture: float = 100.0  # 1/s², joint posture stiffness
    kd_posture: float = 20.0  # 1/s, posture damping (2√kp_posture)
    weight_posture: float = 1e-3  # posture residual weight, 1/(rad/s²)²: low, so the pose task wins
    weight_torque: float = 1e-8  # torque regularisation weight, 1/(N m)²: tiny
    dt: float = 1e-3  # s, control period: turns joint position / velocity limits into acceleration bounds
    limit_horizon_steps: int = 10  # position-limit look-ahead T = limit_horizon_steps · dt
    energy_constraint: bool = False  # add the ISO/TS 15066 energy rows (then pass `energy=` to solve)
    energy_rows: int = 0  # > 0: that many one-sided contact-pair energy rows (`EnergyRows`, moving tasks)
    solver: str = "auto"  # one of QP_BACKENDS
    tolerance: float = 1e-8  # OSQP eps_abs = eps_rel (generated and plain)
    max_iter: int = 10000  # OSQP iteration cap (~10 ms generated, reached only near saturation; then fallback)
    constraint_margin: float = 1e-4  # the solver sees h − margin·(1 + |h|); its answer is checked against h
    fallback_damping: float = 10.0  # N m s/rad, joint damping K_d of the fallback torque g(q) − K_d v

    def __post_init__(self) -> None:
        for name in ("kp_pos", "kd_pos", "kp_rot", "kd_rot", "kp_posture", "kd_posture",
                     "weight_posture", "weight_torque", "fallback_damping", "constraint_margin"):
            _check_number(name, getattr(self, name), positive=False)
        for name in ("weight_pose", "dt", "tolerance"):
            _check_number(name, getattr(self, name), positive=True)
        for name in ("limit_horizon_steps", "max_iter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"QPSettings.{name} must be an integer >= 1, got {value!r}")
        if isinstance(self.energy_rows, bool) or not isinstance(self.energy_rows, int) or self.energy_rows < 0:
            raise ValueError(f"QPSettings.energy_rows must be an integer >= 0, got {self.energy_rows!r}")
        if not isinstance(self.energy_constraint, bool):
            raise ValueError(f"QPSettings.energy_constraint must be True or False, got {self.energy_constraint!r}")
        if self.solver not in QP_BACKENDS:
            raise ValueError(f"QPSettings.solver must be one of {QP_BACKENDS}, got {self.solver!r}")


def _check_number(name: str, value, positive: bool) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (positive and value == 0):
        raise ValueError(f"QPSettings.{name} must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")


@dataclass(frozen=True, eq=False)
class QPResult:
    """One tick's torque command and how it was obtained."""

    tau: np.ndarray  # (nv,) N m, the command
    a: np.ndarray  # (nv,) rad/s², accelerations the QP planned (fallback: M⁻¹ (τ − h), or 0)
    status: str  # "optimal" or "fallback"
    solve_time_s: float  # s, wall time of the `TorqueQP.solve` call (QP + checks; the state is the caller's)
    backend: str  # "daqp", "cvxpygen-osqp", "cvxpy-osqp" or "cvxpy-clarabel"
    solver_status: str = ""  # the solver's own status word, or why the fallback was used


@dataclass(frozen=True, eq=False)
class TickData:
    """Everything one tick feeds the QP: the state, each limit's untightened data and the parameter values."""

    state: ControlState
    limits: tuple  # per limit, in `TorqueQP.limits` order: (lo, hi) of a box limit, (G, h) of another
    values: dict[str, np.ndarray]  # QP parameter values (limits tightened by constraint_margin)


class TorqueQP:
    """The shared torque controller of one robot: build once, call `solve` every tick."""

    def __init__(self, robot: Robot, settings: QPSettings = QPSettings(), free_axes: tuple[str, ...] = ()) -> None:
        """`free_axes`: the tool rotations the pose task leaves free (`mpc_mass.control.tasks.FREE_AXES`)."""
        self.robot, self.settings = robot, settings
        s, nv = settings, robot.nv
        self._data = robot.model.createData()
        self.pose_task = PoseTask(s.kp_pos, s.kd_pos, s.kp_rot, s.kd_rot, s.weight_pose, tuple(free_axes))
        self.tasks = (self.pose_task,
                      PostureTask(robot.model, s.kp_posture, s.kd_posture, s.weight_posture),
                      TorqueRegularisation(nv, s.weight_torque))
        self.torque_limit = TorqueLimit(robot.tau_max)
        self.energy_limit = EnergyLimit(nv, s.dt) if s.energy_constraint else None
        self.energy_rows = EnergyRows(nv, s.energy_rows) if s.energy_rows else None
        self.limits = (self.torque_limit, JointPositionLimit(robot.q_min, robot.q_max, s.limit_horizon_steps * s.dt,
                                                                  robot.tau_max, s.dt),
                       JointVelocityLimit(robot.v_max, s.dt)) + ((self.energy_limit,) if self.energy_limit else ()) \
            + ((self.energy_rows,) if self.energy_rows else ())
        self.qp = QPProblem(nv, self.tasks, self.limits)
        self._boxes_of: ControlState | None = None  # the state whose box-limit data `_boxes` holds
        self._boxes: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._backend = self._make_backend()  # the generated backend's sample tick already asks for limit data

    def _make_backend(self) -> CvxpyBackend | CodegenBackend | DenseBackend:
        """Return the backend the settings ask for ("auto": the dense DAQP one; "cvxpygen": the generated OSQP,
        a QPError where it cannot be built)."""
        s = self.settings
        if s.solver in ("auto", "daqp"):
            return DenseBackend(self.qp, self.tasks, self.limits)
        if s.solver in ("osqp", "clarabel"):
            return CvxpyBackend(self.qp, s.solver, s.tolerance, s.max_iter)
        # the generated solver's scaling comes from this sample: key it by robot and weights too
        extra = ("pair-rows-sample-1",) if self.energy_rows else ()  # the rows' sample below shapes the scaling
        key = structure_key(self.qp, "OSQP", self.robot.name, s.weight_pose, s.weight_posture, s.weight_torque, s.dt,
                            *extra)
        home, rest = self.robot.q_home, np.zeros(self.robot.nv)
        try:
            state = self.state(home, rest)
            sample_energy = None
            if self.energy_rows:  # representative rows (u along the world axes at the EE), not all-zero ones
                rows = np.array([state.J[i % 3] for i in range(self.energy_rows.rows)])
                sample_energy = types.SimpleNamespace(G_a=rows, h=np.ones(self.energy_rows.rows))
            sample = self.prepare(state, TaskReference(state.placement, home, rest), sample_energy).values
            return CodegenBackend(self.qp, sample, key, s.tolerance, s.max_iter)
        except Exception as exc:  # no cvxpygen, no compiler, build or import failure: all mean "not here"
            raise QPError(f"cannot generate the QP solver with cvxpygen: {type(exc).__name__}: {exc}") from exc

    @property
    def backend(self) -> str:
        """Return the name of the solver in use ("daqp", "cvxpygen-osqp", "cvxpy-osqp" or "cvxpy-clarabel")."""
        return self._backend.name

    def state(self, q: np.ndarray, v: np.ndarray) -> ControlState:
        """Return the `ControlState` of configuration q (nq) and velocity v (nv, rad/s)."""
        return ControlState.compute(self.robot, self._data, q, v)

    def _box_data(self, state: ControlState) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Return the box limits' (lo, hi) at `state` by their index in `limits`: they depend on the state alone and
        are computed once per state (the safety layer's actuation and the QP both ask for them)."""
        if self._boxes_of is not state:
            self._boxes_of = state
            self._boxes = {i: limit.evaluate(state) for i, limit in enumerate(self.limits)
                           if isinstance(limit, BoxLimit)}
        return self._boxes

    def limit_data(self, state: ControlState, energy: EnergyBound | None = None) -> tuple:
        """Return each limit's untightened data at `state`, in `limits` order (`evaluate(state, energy)`; the box
        limits' once per state)."""
        boxes = self._box_data(state)
        return tuple(boxes[i] if i in boxes else limit.evaluate(state, energy) for i, limit in enumerate(self.limits))

    def acceleration_box(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """Return the intersection (lo, hi) of the box limits on the accelerations at `state`, untightened (rad/s²;
        ±inf without any)."""
        lo, hi = np.full(self.robot.nv, -np.inf), np.full(self.robot.nv, np.inf)
        for i, (l_lim, h_lim) in self._box_data(state).items():
            if self.limits[i].block == "a":
                lo, hi = np.maximum(lo, l_lim), np.minimum(hi, h_lim)
        return lo, hi

    def prepare(self, state: ControlState, reference: TaskReference, energy: EnergyBound | None = None) -> TickData:
        """Return this tick's state, untightened limit data and QP parameter values (arguments as in `solve`)."""
        values: dict[str, np.ndarray] = {}
        for task in self.tasks:
            values[f"A_{task.name}"], values[f"b_{task.name}"] = task.objective(state, reference)
        values["M"], values["nle"] = state.M, state.h
        evaluated = self.limit_data(state, energy)
        margin = self.settings.constraint_margin
        boxes: dict[str, list] = {}
        for limit, data in zip(self.limits, evaluated):
            if isinstance(limit, BoxLimit):
                lo, hi = data
                boxes.setdefault(limit.block, []).append((lo + margin * (1.0 + np.abs(lo)),
                                                          hi - margin * (1.0 + np.abs(hi))))
            else:
                G, h = data
                values[f"G_{limit.name}"], values[f"h_{limit.name}"] = G, h - margin * (1.0 + np.abs(h))
        for block, pairs in boxes.items():
            lo, hi = pairs[0]
            for other_lo, other_hi in pairs[1:]:
                lo, hi = np.maximum(lo, other_lo), np.minimum(hi, other_hi)
            values[f"lo_{block}"], values[f"hi_{block}"] = lo, hi
        return TickData(state=state, limits=evaluated, values=values)

    def solve(self, state: ControlState, reference: TaskReference, energy: EnergyBound | None = None) -> QPResult:
        """Return this tick's torque (N m) holding `reference.target` (world) and tracking its posture.

        `state`: this tick's `ControlState` (`TorqueQP.state(q, v)`, or the
        simulator's own, so the kinematics run once per tick). `energy` needs
        `QPSettings.energy_constraint`. Wrong shapes raise ValueError;
        numerical failures never raise.
        """
        start = time.perf_counter()
        self._check_inputs(state, reference, energy)
        tick = None
        try:
            tick = self.prepare(state, reference, energy)
            x, status = self._backend.solve(tick.values)
            reason = self._reject(tick, x, status)
        except Exception as exc:  # a solver or numerical failure must not stop a 1 kHz loop
            x, reason = None, f"{type(exc).__name__}: {exc}"
        backend = self.backend
        if reason is not None and tick is not None and isinstance(self._backend, (CodegenBackend, DenseBackend)):
            # the generated first-order solver or the active set gave up (hard, saturated states): the same QP, by
            # interior point
            try:
                x, status = self._rescue.solve(tick.values)
                reason, backend = self._reject(tick, x, status), self._rescue.name
            except Exception as exc:  # noqa: BLE001
                reason = f"{reason}; rescue {type(exc).__name__}: {exc}"
        if reason is None:
            a = x[: self.robot.nv]
            tau, status_out, solver_status = tick.state.M @ a + tick.state.h, "optimal", status
        else:
            tau = self.fallback_torque(state.q, state.v)
            a, status_out, solver_status = self._fallback_acceleration(tick, tau), "fallback", reason
        return QPResult(tau=tau, a=a, status=status_out, solve_time_s=time.perf_counter() - start,
                        backend=backend, solver_status=solver_status)

    @functools.cached_property
    def _rescue(self) -> CvxpyBackend:
        """Plain cvxpy + Clarabel on the same problem, for the ticks the generated solver cannot finish."""
        return CvxpyBackend(self.qp, "clarabel", self.settings.tolerance, self.settings.max_iter)

    def _check_inputs(self, state: ControlState, reference: TaskReference, energy: EnergyBound | None) -> None:
        nq, nv = self.robot.nq, self.robot.nv
        for name, x, n in (("q", state.q, nq), ("v", state.v, nv),
                           ("q_des", reference.q_des, nq), ("v_des", reference.v_des, nv)):
            if np.shape(x) != (n,):
                raise ValueError(f"TorqueQP.solve: {name} must have shape ({n},), got {np.shape(x)}")
        if energy is not None and not isinstance(energy, EnergyBound):
            if self.energy_rows is None:
                raise ValueError("TorqueQP.solve: contact-pair energy rows need QPSettings(energy_rows > 0)")
            if np.shape(energy.G_a) != (len(energy.h), nv) or len(energy.h) > self.energy_rows.rows:
                raise ValueError(f"energy rows: G_a must be r x {nv} with r <= {self.energy_rows.rows}")
        elif energy is not None:
            if self.energy_limit is None:
                raise ValueError("TorqueQP.solve: an energy bound needs QPSettings(energy_constraint=True)")
            if np.shape(energy.J_p) != (3, nv):
                raise ValueError(f"EnergyBound.J_p must be 3 x {nv}, got {np.shape(energy.J_p)}")

    def _reject(self, tick: TickData, x: np.ndarray | None, status: str) -> str | None:
        """Return why the solver's x cannot be used (None when it can): status, finiteness, limits."""
        if status not in SOLVED_STATUSES:
            return f"solver status {status!r}"
        if x is None or not np.isfinite(x).all():
            return "non-finite solution"
        a = x[: self.robot.nv]
        full = np.concatenate([a, tick.state.M @ a + tick.state.h])
        for limit, data in zip(self.limits, tick.limits):
            excess = limit.excess(data, full)
            if excess > 0.0:
                return f"{limit.name} violated by {excess:.3g}"
        return None

    def fallback_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return g(q) − K_d v saturated to ±tau_max (N m); non-finite entries become 0."""
        model = self.robot.model
        with np.errstate(all="ignore"):
            g = pin.computeGeneralizedGravity(model, self._data, q) if np.isfinite(q).all() else np.zeros(model.nv)
            tau = np.nan_to_num(g - self.settings.fallback_damping * v, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(tau, -self.torque_limit.tau_max, self.torque_limit.tau_max)

    def _fallback_acceleration(self, tick: TickData | None, tau: np.ndarray) -> np.ndarray:
        """Return M⁻¹ (τ − h) when the state is known and finite, else zeros (rad/s²)."""
        zeros = np.zeros(self.robot.nv)
        if tick is None:
            return zeros
        with np.errstate(all="ignore"):
            try:
                a = np.linalg.solve(tick.state.M, tau - tick.state.h)
            except np.linalg.LinAlgError:
                return zeros
        return a if np.isfinite(a).all() else zeros
