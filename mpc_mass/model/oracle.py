"""The oracle: the lowest (and highest) reflected mass reachable while holding a task pose exactly.

For a task pose T and a direction u, minimise m_u(q) over the self-motion
manifold {q : FK(q) = T} within the joint limits — an NLP solved by CasADi +
IPOPT from many starts on the manifold (random guesses projected by inverse
kinematics, plus any hint such as the previous optimum). The pose is an
equality constraint: position p(q) − p_T = 0 and orientation
vee(R_Tᵀ R − Rᵀ R_T)/2 = 0 (the sine of the rotation error; solutions at a
half-turn are rejected by checking the full error afterwards). Returned
optimum: the best converged start. Variables are per-DoF angles θ, so
continuous joints work too.

With `free_axis` = a (0 x, 1 y, 2 z: the task leaves the rotation about the tool's axis a free, e.g. the
yaw of a suction gripper), the orientation constraint keeps only the direction of that axis: E[k, a] = 0
for the two other axes k (R_T's axes k orthogonal to the tool's axis a: 2 equations, so the manifold has
nv − 5 dimensions; a flipped axis is rejected afterwards), and the random starts hold the target turned by a
random angle about its axis a.

For one degree of redundancy, `scan_self_motion` traces the manifold by
continuation (null-space steps re-projected by IK) as an independent check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
import pinocchio as pin

from mpc_mass.model.compile import compiled_nlpsol
from mpc_mass.model.kinematics import frame_pose, pose_error, solve_ik
from mpc_mass.model.reflected_mass import check_definition
from mpc_mass.model.robots import Robot
from mpc_mass.model.symbolic import SymbolicRobot

POSE_TOL = 1e-9  # m and rad: a start or solution farther than this from T is not on the manifold


@dataclass(frozen=True)
class OracleResult:
    """Best posture found: q (nq), its m_u (kg), how many starts converged on the manifold."""

    q: np.ndarray
    m_u: float
    converged: int
    starts: int

    @property
    def success(self) -> bool:
        return self.converged > 0


class Oracle:
    """Extremes of m_u over the self-motion manifold of one robot (NLPs built once, reused for any T, u).

    `compiled`: the NLPs' functions (m_u, the pose constraints and their derivatives) compiled to C and cached on
    disk (`mpc_mass.model.compile.compiled_nlpsol`); False evaluates them on the CasADi virtual machine (the same
    functions: the tests check that both give the same optima).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        definition: str = "khatib",
        frame: str | None = None,
        n_starts: int = 12,
        seed: int = 0,
        ipopt_options: dict | None = None,
        free_axis: int | None = None,
        compiled: bool = True,
    ):
        if free_axis not in (None, 0, 1, 2):
            raise ValueError(f"free_axis must be None or a tool axis 0, 1, 2 (x, y, z), got {free_axis!r}")
        self.robot, self.definition, self.frame = robot, check_definition(definition), frame
        self.free_axis, self.compiled = free_axis, compiled
        self.n_starts, self.seed = n_starts, seed
        self._ipopt = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-12,
            "ipopt.constr_viol_tol": 1e-11,
            "ipopt.max_iter": 300,
            **(ipopt_options or {}),
        }
        self._starts_cache: dict[bytes, list[np.ndarray]] = {}

    @cached_property
    def _problem(self) -> dict:
        sym = SymbolicRobot(self.robot)
        theta = ca.SX.sym("theta", self.robot.nv)
        u, p_T, R_T = ca.SX.sym("u", 3), ca.SX.sym("p_T", 3), ca.SX.sym("R_T", 3, 3)
        q = sym.q_of_angles(theta)
        m = ca.substitute(
            sym.reflected_mass_expr(sym.u, self.frame, self.definition), ca.vertcat(sym.q, sym.u), ca.vertcat(q, u)
        )
        R, p = sym.frame_placement_expr(self.frame)
        R, p = ca.substitute(R, sym.q, q), ca.substitute(p, sym.q, q)
        E = R_T.T @ R
        if self.free_axis is None:
            orient = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
        else:  # the tool's axis a orthogonal to the target's two other axes
            orient = ca.vertcat(*(E[k, self.free_axis] for k in range(3) if k != self.free_axis))
        g = ca.vertcat(p - p_T, orient)
        params = ca.vertcat(u, p_T, ca.vec(R_T))
        nlpsol = compiled_nlpsol if self.compiled else ca.nlpsol
        solvers = {
            sign: nlpsol(
                f"oracle_{'min' if sign > 0 else 'max'}",
                "ipopt",
                {"x": theta, "p": params, "f": sign * m, "g": g},
                self._ipopt,
            )
            for sign in (1.0, -1.0)
        }
        return {"solvers": solvers, "m": ca.Function("m", [theta, u], [m])}

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.where(np.isfinite(self.robot.q_min), self.robot.q_min, -1e20)
        hi = np.where(np.isfinite(self.robot.q_max), self.robot.q_max, 1e20)
        return lo, hi

    def manifold_starts(self, target: pin.SE3) -> list[np.ndarray]:
        """Return up to n_starts configurations (nq) holding `target`, from seeded random IK guesses."""
        key = target.homogeneous.tobytes()
        if key not in self._starts_cache:
            rng = np.random.default_rng(self.seed)
            lo, hi = self._bounds()
            starts = []
            for _ in range(self.n_starts * 20):
                if len(starts) >= self.n_starts:
                    break
                guess, turned = self.robot.random_q(rng), target
                if self.free_axis is not None:
                    turned = target * pin.SE3(pin.exp3(rng.uniform(-np.pi, np.pi) * np.eye(3)[self.free_axis]),
                                              np.zeros(3))
                try:
                    q = solve_ik(self.robot, turned, guess, self.frame, tol=1e-12, max_iter=100)
                except ValueError:
                    continue
                th = self.robot.angles(q)
                if np.all(th >= lo) and np.all(th <= hi):
                    starts.append(q)
            self._starts_cache[key] = starts
        return self._starts_cache[key]

    def _solve(self, sign: float, target: pin.SE3, u: np.ndarray, hints: list[np.ndarray],
               accept: Callable[[np.ndarray], bool] | None = None) -> OracleResult:
        u = np.asarray(u, dtype=float) / np.linalg.norm(u)
        solver = self._problem["solvers"][sign]
        params = np.concatenate([u, target.translation, target.rotation.reshape(-1, order="F")])
        lo, hi = self._bounds()
        best, best_val, converged = None, np.inf, 0
        starts = [np.asarray(h, dtype=float) for h in hints] + self.manifold_starts(target)
        for q0 in starts:
            sol = solver(x0=np.clip(self.robot.angles(q0), lo, hi), p=params, lbx=lo, ubx=hi, lbg=0, ubg=0)
            theta = np.array(sol["x"]).ravel()
            q = self.robot.q_from_angles(theta)
            dp, dR = self.task_error(q, target)
            if dp > POSE_TOL or dR > POSE_TOL or (accept is not None and not accept(q)):
                continue
            converged += 1
            if float(sol["f"]) < best_val:
                best, best_val = q, float(sol["f"])
        if best is None:
            return OracleResult(
                np.asarray(hints[0] if hints else self.robot.q_home, dtype=float), float("nan"), 0, len(starts)
            )
        return OracleResult(best, sign * best_val, converged, len(starts))

    def task_error(self, q: np.ndarray, target: pin.SE3) -> tuple[float, float]:
        """Return the position error (m) and orientation error (rad) of q from `target`: the whole rotation's, or
        with a free axis the angle between the tool's axis and the target's."""
        pose = frame_pose(self.robot, q, self.frame)
        if self.free_axis is None:
            return pose_error(pose, target)
        r, r_T = pose.rotation[:, self.free_axis], target.rotation[:, self.free_axis]
        angle = float(np.arctan2(np.linalg.norm(np.cross(r, r_T)), r @ r_T))
        return float(np.linalg.norm(pose.translation - target.translation)), angle

    def minimize(self, target: pin.SE3, u, hints: list[np.ndarray] = (),
                 accept: Callable[[np.ndarray], bool] | None = None) -> OracleResult:
        """Return the lowest m_u (kg) along u found on the manifold of `target`, and its posture.

        `accept(q)`: when given, a converged posture it rejects does not count (e.g. off a connected component).
        """
        return self._solve(1.0, target, u, list(hints), accept)

    def maximize(self, target: pin.SE3, u, hints: list[np.ndarray] = ()) -> OracleResult:
        """Return the highest m_u (kg) along u found on the manifold of `target` (the worst posture)."""
        return self._solve(-1.0, target, u, list(hints))


def scan_self_motion(
    robot: Robot, q_start: np.ndarray, frame: str | None = None, step: float = 0.02, max_steps: int = 2000
) -> np.ndarray:
    """Return postures (k×nq) along the 1-D self-motion manifold through q_start, both ways, within limits.

    Continuation: a step of `step` rad along the null-space direction of the 6×nv Jacobian, re-projected
    onto the pose by IK; stops at a joint limit or when the loop closes. Needs exactly one redundant DoF.
    """
    model, data, fid = robot.model, robot.model.createData(), robot.frame_id(frame)
    if robot.nv - 6 != 1:
        raise ValueError(
            f"the manifold scan needs one degree of redundancy for a 6-D pose; {robot.name} has {robot.nv - 6}"
        )
    target = frame_pose(robot, q_start, frame)
    branches = []
    for direction in (1.0, -1.0):
        q, prev_n, path = np.asarray(q_start, dtype=float).copy(), None, []
        for _ in range(max_steps):
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            n = np.linalg.svd(J)[2][-1]
            n = n * direction if prev_n is None else n * np.sign(n @ prev_n)
            q = solve_ik(robot, target, pin.integrate(model, q, step * n), frame, tol=1e-12)
            th = robot.angles(q)
            if np.any(th < robot.q_min) or np.any(th > robot.q_max):
                break
            if path and len(path) > 10 and np.linalg.norm(pin.difference(model, q, q_start)) < step / 2:
                break
            path.append(q)
            prev_n = n
        branches.append(path)
    return np.array(branches[1][::-1] + [np.asarray(q_start, dtype=float)] + branches[0])
