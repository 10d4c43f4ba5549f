"""The receding-horizon OCP stated as named, weighted cost terms and named constraint blocks (Crocoddyl's shape).

`OCPProblem` holds the terms (`add_cost(name, term, weight)`), the blocks
(`add_constraint(name, block)`), the parameter layout and the knot function
(every kinematic/dynamic output the terms and blocks need, in one SX function,
compiled once). `reflected_mass_problem` states the default problem of
`OCPSettings`:

Cost: Σ_{k=1..N} w_m m_u(q_k, u_k) + w_v ‖v_k‖² + Σ_{k<N} w_a ‖a_k‖² + w_vN ‖v_N‖²
(+ a penalised pose slack when asked). With w_m = 0 the optimum keeps the
current posture at rest.

Constraints: the exact double integrator q⁺ = q + v dt + ½ a dt², v⁺ = v + a dt
(per-DoF coordinates θ; continuous joints go through (cos θ, sin θ) inside the
kinematics); the task pose at every knot k ≥ 1 (a band: |p − p_T|∞ ≤ position_tol,
|vee(R_Tᵀ R − Rᵀ R_T)/2|∞ ≤ orientation_tol; or equality; or the band with a
penalised slack); joint position / velocity / acceleration bounds; torque limits
through the symbolic RNEA at k < N; ISO/TS 15066 at every knot k ≥ 1 and every
energy point j (the end-effector and the elbow by default): ½ μ_j (u_jᵀ J_j v + c_j)² ≤ E_j
with μ_j = (1/m_H + 1/m_u)⁻¹ (m_u for a clamped part) and c_j the person's closing speed,
written dimensionless as (u_jᵀ J_j v + c_j)² / (2 E_j (uⱼᵀ Λ_j⁻¹ u_j + 1/m_H)) − 1 ≤ 0 for
the Khatib definition (Λ⁻¹ from the Lᵀ D L factors, no inverse).

Parameters (changing every tick, no rebuild): measured θ, v; per knot the direction
u_dir of the human from the mass point, per energy point its direction, its limit E_j,
1/m_H and c_j, and the task pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np
import pinocchio as pin

from mpc_mass.model.compile import maybe_compile
from mpc_mass.model.robots import Robot
from mpc_mass.model.symbolic import SymbolicRobot
from mpc_mass.ocp.terms import (
    AccelerationCost,
    ConstraintBlock,
    ContinuityBlock,
    CostTerm,
    EnergyBlock,
    JointBounds,
    KnotSymbols,
    PoseBlock,
    PoseSlackCost,
    ReflectedMassCost,
    TorqueBlock,
    VelocityCost,
)


@dataclass(frozen=True)
class OCPSettings:
    """The OCP's horizon, weights and constraint options (SI units)."""

    horizon: int = 20  # N, intervals
    dt: float = 0.01  # s, interval length
    w_mass: float = 1.0  # 1/kg, weight on Σ m_u
    w_velocity: float = 0.02  # s²/rad², on Σ ‖v_k‖²
    w_acceleration: float = 1e-4  # s⁴/rad², on Σ ‖a_k‖²
    w_terminal_velocity: float = 0.2  # s²/rad², on ‖v_N‖²
    pose: Literal["band", "equality", "slack"] = "band"
    position_tol: float = 5e-4  # m
    orientation_tol: float = 5e-3  # rad
    slack_weight: float = 1e5  # per m (or rad) of pose slack, squared
    a_max: float = 20.0  # rad/s², joint acceleration bound
    joint_margin_deg: float = 5.0  # the plan keeps this far inside the joint position limits (deg)
    torque_limits: bool = True
    energy_limits: bool = True
    energy_points: tuple[str, ...] = ("ee", "elbow")  # "ee", "elbow" (auto-detected) or frame names
    definition: Literal["khatib", "projected"] = "khatib"

    def __post_init__(self):
        if self.horizon < 1 or not self.dt > 0:
            raise ValueError(f"horizon must be >= 1 and dt > 0, got {self.horizon}, {self.dt}")
        for name in ("w_mass", "w_velocity", "w_acceleration", "w_terminal_velocity", "slack_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not (self.position_tol >= 0 and self.orientation_tol >= 0 and self.a_max > 0):
            raise ValueError("position_tol, orientation_tol must be >= 0 and a_max > 0")


def elbow_frame(robot: Robot) -> str:
    """Return the elbow's joint frame: on a redundant arm the one whose origin moves most along the self-motion at
    home; on an arm of at most 6 DoF (no self-motion of the pose) the one farthest from the base–tool segment at home.

    The second rule exists because a non-redundant arm's position-only null space at home can leave every joint
    origin still, which picked the base joint's frame: a point that never moves, whose energy row is empty.
    """
    model, data = robot.model, robot.model.createData()
    q = robot.q_home
    if robot.nv <= 6:
        pin.framesForwardKinematics(model, data, q)
        base, tip = data.oMi[1].translation, data.oMf[robot.ee_frame_id].translation
        seg = tip - base

        def apex_distance(jid: int) -> float:
            p = data.oMi[jid].translation - base
            t = float(np.clip(p @ seg / max(float(seg @ seg), 1e-12), 0.0, 1.0))
            return float(np.linalg.norm(p - t * seg))

        return model.names[max(range(1, model.njoints), key=apex_distance)]
    J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
    n = np.linalg.svd(J)[2][-1]
    best, speed = robot.ee_frame, -1.0
    for jid in range(1, model.njoints):
        fid = model.getFrameId(model.names[jid])
        v = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3] @ n
        if np.linalg.norm(v) > speed + 1e-9:
            best, speed = model.names[jid], float(np.linalg.norm(v))
    return best


@dataclass(frozen=True)
class WeightedCost:
    """A registered cost term and its weight."""

    name: str
    term: CostTerm
    weight: float


class OCPProblem:
    """The problem over N intervals of dt (s): named weighted costs, named constraint blocks, the parameter layout."""

    def __init__(self, robot: Robot, horizon: int, dt: float, points: tuple[str, ...] = (),
                 definition: str = "khatib", n_slack: int = 0):
        self.robot, self.horizon, self.dt = robot, horizon, dt
        self.points, self.definition, self.n_slack = tuple(points), definition, n_slack
        for p in self.points:
            robot.frame_id(p)  # clear error on an unknown frame
        self.sym = SymbolicRobot(robot)
        self.costs: list[WeightedCost] = []
        self.constraints: dict[str, ConstraintBlock] = {}
        self.variable_bounds: dict[str, JointBounds] = {}

    def add_cost(self, name: str, term: CostTerm, weight: float = 1.0) -> None:
        """Add `weight · Σ_k term(k)` to the objective under `name` (logged per solve as `cost_<name>`)."""
        if any(c.name == name for c in self.costs):
            raise ValueError(f"cost {name!r} already added")
        if weight < 0:
            raise ValueError(f"cost {name!r}: weight must be >= 0, got {weight}")
        self.costs.append(WeightedCost(name, term, float(weight)))
        self.__dict__.pop("knot", None)

    def add_constraint(self, name: str, block: ConstraintBlock | JointBounds) -> None:
        """Add a constraint block (rows of g) or bounds on the variables (`JointBounds`) under `name`."""
        if name in self.constraints or name in self.variable_bounds:
            raise ValueError(f"constraint {name!r} already added")
        if isinstance(block, JointBounds):
            self.variable_bounds[name] = block
        else:
            self.constraints[name] = block
        self.__dict__.pop("knot", None)

    # ---------------------------------------------------------------- parameters
    @property
    def n_knot_params(self) -> int:
        """Return the per-knot parameter count: u_dir (3), U_pts (3·npts), E_pts, 1/m_H, c_h (npts each), p_T (3),
        R_T (9)."""
        return 3 + 6 * len(self.points) + 12

    @property
    def n_params(self) -> int:
        """Return the parameter vector's length: θ, v (measured), then every knot's parameters."""
        return 2 * self.robot.nv + (self.horizon + 1) * self.n_knot_params

    def pack_params(self, q: np.ndarray, v: np.ndarray, target: pin.SE3 | list[pin.SE3], directions: np.ndarray,
                    point_directions: np.ndarray, energy_max: np.ndarray, human_mass: np.ndarray | None = None,
                    human_closing: np.ndarray | None = None) -> np.ndarray:
        """Return the parameter vector: θ, v (measured), then per knot k: u_dir,k, U_pts,k, E, 1/m_H, c_h,k, p_T,
        R_T (column-major).

        target: the task pose (world) of every knot, or one per knot (N+1, a moving target); directions: (N+1)×3
        unit directions of the human from the mass point; point_directions: npts×(N+1)×3; energy_max: npts (J);
        human_mass: m_H per point (kg, npts; inf for a clamped part; None: all inf, μ = m_u); human_closing: the
        person's closing speed toward each point (m/s, npts or npts×(N+1); None: 0).
        """
        N, npts = self.horizon, len(self.points)
        directions = np.asarray(directions, dtype=float).reshape(N + 1, 3)
        point_directions = np.asarray(point_directions, dtype=float).reshape(npts, N + 1, 3)
        E = np.asarray(energy_max, dtype=float).reshape(npts)
        inv_mh = np.zeros(npts) if human_mass is None else 1.0 / np.asarray(human_mass, dtype=float).reshape(npts)
        closing = np.zeros((npts, N + 1))
        if human_closing is not None and npts:
            closing = np.broadcast_to(np.asarray(human_closing, dtype=float).reshape(npts, -1), (npts, N + 1))
        if isinstance(target, pin.SE3):
            poses = np.broadcast_to(np.r_[target.translation, target.rotation.reshape(-1, order="F")], (N + 1, 12))
        else:
            if len(target) != N + 1:
                raise ValueError(f"pack_params: {len(target)} targets for {N + 1} knots")
            poses = np.array([np.r_[T.translation, T.rotation.reshape(-1, order="F")] for T in target])
        # one row per knot: u_dir, every point's direction (point by point), E, 1/m_H, c_h, p_T, R_T
        knots = np.hstack([directions, point_directions.transpose(1, 0, 2).reshape(N + 1, 3 * npts),
                           np.broadcast_to(E, (N + 1, npts)), np.broadcast_to(inv_mh, (N + 1, npts)), closing.T, poses])
        return np.concatenate([self.robot.angles(q), np.asarray(v, dtype=float), knots.ravel()])

    # ---------------------------------------------------------------- the knot function
    def _knot_outputs(self) -> list:
        """Return the terms and blocks with a knot-function output (costs first, in registration order)."""
        return [c.term for c in self.costs if c.term.output] + [b for b in self.constraints.values() if b.output]

    def knot_symbols(self, pk: ca.SX) -> KnotSymbols:
        """Return the knot's symbols with the per-knot parameters read from `pk` (the layout of `pack_params`)."""
        npts = len(self.points)
        return KnotSymbols(self.sym, self.definition, self.points, direction=pk[:3],
                           point_directions=ca.reshape(pk[3:3 + 3 * npts], 3, npts),
                           energy_max=pk[3 + 3 * npts:3 + 4 * npts], human_inv_mass=pk[3 + 4 * npts:3 + 5 * npts],
                           human_closing=pk[3 + 5 * npts:3 + 6 * npts], p_T=pk[3 + 6 * npts:6 + 6 * npts],
                           R_T=ca.reshape(pk[6 + 6 * npts:], 3, 3))

    @cached_property
    def knot(self) -> ca.Function:
        """Return (z = [θ; v; a] (3nv), p_knot) → every term's and block's knot output (m_u kg, pose m/rad, τ N m…)."""
        sym, nv = self.sym, self.robot.nv
        z, pk = ca.SX.sym("z", 3 * nv), ca.SX.sym("p_knot", self.n_knot_params)
        theta, v, a = z[:nv], z[nv:2 * nv], z[2 * nv:]
        ks = self.knot_symbols(pk)
        owners = self._knot_outputs()
        names = [o.output for o in owners]
        if len(set(names)) != len(names):
            raise ValueError(f"two terms or blocks claim the same knot output: {names}")
        state = ca.vertcat(sym.q, sym.v, sym.a)
        outs = [ca.substitute(o.knot_expr(ks), state, ca.vertcat(sym.q_of_angles(theta), v, a)) for o in owners]
        return ca.Function(f"{self.robot.name}_ocp_knot", [z, pk], outs, ["z", "p_knot"], names)

    def knot_function(self, compiled: bool) -> ca.Function:
        """Return the knot function: SX in the CasADi VM, or compiled C carrying its Jacobian (first derivatives).

        The compiled library holds the knot and a `jac_<name>` with the Jacobian blocks with respect to z
        (those with respect to the parameters are structural zeros: the NLP never differentiates them),
        which is all that first-order AD (gradients, constraint Jacobians) needs through `Function.map`.
        """
        knot = self.knot
        if not compiled:
            return knot
        z, pk = ca.SX.sym("z", knot.size1_in(0)), ca.SX.sym("p_knot", knot.size1_in(1))
        outs = knot(z, pk)
        outs = [outs] if knot.n_out() == 1 else outs
        dummies = [ca.SX.sym(f"out_{n}", *knot.size_out(i)) for i, n in enumerate(knot.name_out())]
        blocks, names = [], []
        for o, name in zip(outs, knot.name_out()):
            blocks += [ca.jacobian(o, z), ca.SX(o.numel(), pk.numel())]
            names += [f"jac_{name}_z", f"jac_{name}_p_knot"]
        jac = ca.Function(f"jac_{knot.name()}", [z, pk] + dummies, blocks,
                          ["z", "p_knot"] + [f"out_{n}" for n in knot.name_out()], names)
        return maybe_compile(knot, (jac,))


def energy_point_frames(robot: Robot, settings: OCPSettings) -> tuple[str, ...]:
    """Return the frames of the energy points ("ee" and "elbow" resolved), none without energy limits."""
    if not settings.energy_limits:
        return ()
    named = {"elbow": lambda: elbow_frame(robot), "ee": lambda: robot.ee_frame}
    return tuple(named[p]() if p in named else p for p in settings.energy_points)


def reflected_mass_problem(robot: Robot, settings: OCPSettings = OCPSettings()) -> OCPProblem:
    """Return the default problem of the settings (module docstring); add a term here with one `add_cost` line."""
    st = settings
    problem = OCPProblem(robot, st.horizon, st.dt, energy_point_frames(robot, st), st.definition,
                         n_slack=6 if st.pose == "slack" else 0)
    # registration order is summation order (terms sharing a span are summed first): keep it to keep results
    problem.add_cost("acceleration", AccelerationCost(), weight=st.w_acceleration)
    problem.add_cost("mass", ReflectedMassCost(), weight=st.w_mass)
    problem.add_cost("velocity", VelocityCost(), weight=st.w_velocity)
    if st.pose == "slack":
        problem.add_cost("pose_slack", PoseSlackCost(), weight=st.slack_weight)
    problem.add_cost("terminal_velocity", VelocityCost(span="terminal"), weight=st.w_terminal_velocity)

    # block order is row order within a stage: the dynamics first (fatrop and hpipm read the stage structure)
    problem.add_constraint("continuity", ContinuityBlock.of(robot.nv, st.dt))
    problem.add_constraint("pose", PoseBlock.of(st.pose, st.position_tol, st.orientation_tol))
    if st.torque_limits:
        problem.add_constraint("torque", TorqueBlock.of(robot.tau_max))
    if problem.points:
        problem.add_constraint("energy", EnergyBlock.of(len(problem.points)))
    problem.add_constraint("joints", JointBounds(tuple(robot.q_min), tuple(robot.q_max), tuple(robot.v_max),
                                                 st.a_max, st.joint_margin_deg))
    return problem
