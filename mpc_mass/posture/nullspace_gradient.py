"""`nullspace_gradient`: the seed's section II — a null-space gradient step on m_u, as a posture reference.

Eq. (3):  q(k+1) = q(k) − α (I − J⁺J)ᵀ ∇m_u(q) Δt,
with J the 6×nv LOCAL_WORLD_ALIGNED Jacobian of the pose task (the end-effector; with the task's yaw free,
`Context.free_axes`, its 5 constrained rows S J, `mpc_mass.control.TaskAxes`: two redundant DoF on a 7-DoF arm),
J⁺ its damped pseudo-inverse Jᵀ (J Jᵀ + λ² I)⁻¹ (λ = `damping`; λ → 0 is
Moore–Penrose, λ > 0 keeps the step bounded near singularities), ∇m_u from the
symbolic gradient (CasADi AD, compiled), u from perception at this tick.

Eq. (4): the QP's posture task turns q_des into τ = kp (q_des − q) − kd v
(v_des = 0, the seed's choice).

Options: `start` — iterate from the measured posture (`measured`) or from the
previous q_des (`previous`, default: the reference integrates the descent over
time); the reflected-mass `definition`; the `point` where m_u is taken (the
end-effector, as the seed, or the robot point closest to the human: under
end-effector perception that point is the end-effector, `Observation.robot_link
== "ee"`; or, on a path task, the safety layer's binding pair this tick, `Observation.binding`: the robot body
whose allowed closing speed has the least slack, m_u at its point along its own u, which lowers the mass that
limits the speed rather than the tool's); the `projector` and `normalize` (below).

Projectors. g = ∇m_u is a covector (kg/rad), Δq a displacement (rad); a step
must satisfy J Δq = 0 (the pose is held to first order) and gᵀ Δq < 0 (m_u
decreases to first order).

* `kinematic` (the seed): Δq = −α N g Δt, N = I − J⁺J. N is symmetric
  positive semi-definite and J N = 0, so both hold (up to λ).
* `dynamic`: N_M = I − J⁺_M J with J⁺_M = M⁻¹Jᵀ(J M⁻¹ Jᵀ + λ² I)⁻¹ projects
  velocities (J N_M = 0); its transpose N_Mᵀ = I − Jᵀ J⁺_Mᵀ projects covectors.
  Neither −N_M g (N_M is not symmetric, gᵀ N_M g is indefinite: it can climb)
  nor −N_Mᵀ g (a covector: J N_Mᵀ g ≠ 0, the pose moves) is a valid step. The
  step is the covector projected by N_Mᵀ, then mapped to a displacement by M⁻¹:
  Δq = −α M⁻¹ N_Mᵀ g Δt = −α N_M M⁻¹ g Δt. Then J Δq = 0 (J N_M = 0), and with
  A = M^(−½) Jᵀ, N_M M⁻¹ = M^(−½) (I − A (AᵀA + λ² I)⁻¹ Aᵀ) M^(−½) is symmetric
  positive semi-definite, so gᵀ Δq ≤ 0 (< 0 unless g lies in the span of Jᵀ).
  It is the steepest descent in the kinetic-energy metric:
  argmin gᵀΔq + ΔqᵀMΔq / (2 α Δt) subject to J Δq = 0. Here α multiplies M⁻¹
  (kg⁻¹ m⁻²), so its scale differs from the kinematic α by the robot's inertia.

Moving tasks (`Observation.target` given). `direction = "motion"` minimises m_u along the end-effector's
direction of motion on the path (`Observation.motion_direction`, the choice of Mansfeld et al. [7]) instead of
u toward the human. With `start = "previous"` and `follow_target`, each call first moves q_des onto the
current target by one damped Gauss–Newton step q_des ← q_des ⊕ J⁺ log6(T(q_des)⁻¹ T*) (LOCAL), so that the
descent integrates along the path's poses rather than on the first waypoint's self-motion.

Step size. Eq. (3)'s step scales with ‖N g‖, which depends on the robot and
its posture (where m_u is flat along the self-motion, ‖N g‖ is small): an α
tuned on the LWR moves another arm's posture little. `normalize = true` takes
Δq = α Δt d / ‖d‖ instead, d the descent direction above (α in rad/s: the
self-motion speed of the reference, the same on every robot; the direction is
unchanged). Every step is capped at ‖Δq‖ ≤ `max_step`. A unit step has no
fixed point: at the minimum d/‖d‖ flips from one tick to the next, and the
reference chatters by ±α Δt around it, a loop that amplifies round-off (the
same episode then differs between two CPUs). `normalize_floor` = d₀ (kg/rad)
takes Δq = α Δt d / max(‖d‖, d₀) instead: full speed where ‖d‖ ≥ d₀, a
step proportional to the gradient (gain α/d₀) near the minimum, which it then
approaches without overshoot while α Δt κ / d₀ < 1 (κ the curvature of m_u
along the self-motion).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from mpc_mass.control import TaskAxes
from mpc_mass.model.link_capsules import offset_in_frame
from mpc_mass.model.point_kinematics import symmetric_from_upper
from mpc_mass.model.robots import Robot
from mpc_mass.model.symbolic import SymbolicRobot
from mpc_mass.posture import ID_NEUTRAL_DEFAULT, Context, Observation, PostureGenerator, PostureReference


@dataclass(frozen=True)
class Settings:
    """Parameters of eq. (3)."""

    alpha: float = 0.5  # step size α (seed: α < 1), rad² kg⁻¹ s⁻¹ per unit Δt (rad/s when `normalize`)
    step_dt: float = 1e-3  # Δt of eq. (3), s
    iterations: int = 1  # gradient iterations per generator call
    start: Literal["previous", "measured"] = "previous"
    damping: float = 1e-3  # λ of the damped pseudo-inverse (m or rad, as J's rows)
    projector: Literal["kinematic", "dynamic"] = "kinematic"
    point: Literal["ee", "closest", "binding"] = "ee"
    definition: Literal["context", "khatib", "projected"] = "context"  # "context": the episode's definition
    max_step: float = 0.05  # rad, cap on ‖Δq‖ per iteration
    normalize: bool = False  # True: ‖Δq‖ = α Δt along the descent direction, whatever ‖∇m_u‖ (robot-independent)
    # kg/rad, with normalize: steps shrink where ‖d‖ < this (0: a unit step always; at 0 a sweep cell keeps its id)
    normalize_floor: float = field(default=0.0, metadata={ID_NEUTRAL_DEFAULT: True})
    compiled: bool = True  # compiled C for ∇m_u (CasADi VM when False)
    direction: Literal["human", "motion"] = "human"  # m_u along u toward the human, or along the path's motion
    follow_target: bool = True  # path tasks, start "previous": first move q_des onto the moving target (one step)

    def __post_init__(self):
        if not self.alpha > 0 or not self.step_dt > 0:
            raise ValueError(f"alpha and step_dt must be positive, got {self.alpha}, {self.step_dt}")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if self.damping < 0 or not self.max_step > 0:
            raise ValueError(f"damping must be >= 0 and max_step > 0, got {self.damping}, {self.max_step}")
        if self.normalize_floor < 0:
            raise ValueError(f"normalize_floor must be >= 0, got {self.normalize_floor}")


def nullspace_projector(J: np.ndarray, damping: float, Minv: np.ndarray | None = None) -> np.ndarray:
    """Return N = I − J⁺_W J (nv×nv), J⁺_W = W Jᵀ (J W Jᵀ + λ² I)⁻¹ with W = I (kinematic) or M⁻¹ (dynamic)."""
    nv, m = J.shape[1], J.shape[0]
    W = np.eye(nv) if Minv is None else Minv
    WJt = W @ J.T
    return np.eye(nv) - WJt @ np.linalg.solve(J @ WJt + damping**2 * np.eye(m), J)


def nullspace_descent(J: np.ndarray, g: np.ndarray, damping: float, Minv: np.ndarray | None = None) -> np.ndarray:
    """Return the null-space descent direction (nv, rad per unit α Δt): −N g (kinematic) or −N_M M⁻¹ g (dynamic)."""
    g = np.asarray(g, dtype=float).ravel()
    if Minv is None:
        return -(nullspace_projector(J, damping) @ g)
    return -(nullspace_projector(J, damping, Minv) @ (Minv @ g))  # = −M⁻¹ N_Mᵀ g, see the module docstring


def onto_target(robot: Robot, data: pin.Data, axes: TaskAxes, q: np.ndarray, target: pin.SE3, damping: float
                ) -> np.ndarray:
    """Return q (nq) moved by one damped Gauss–Newton step toward the EE placement `target` (world; a free axis: the
    task's constrained coordinates only, `TaskAxes.error` and S J); `data` is scratch."""
    model, fid = robot.model, robot.ee_frame_id
    pin.framesForwardKinematics(model, data, q)
    if axes.free_axes:
        pose = data.oMf[fid].copy()
        err = axes.error(pose, target)
        J = axes.reduce(pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED), pose.rotation)
    else:
        err = pin.log6(data.oMf[fid].actInv(target)).vector
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
    dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(len(err)), err)
    return pin.integrate(model, q, dq)


class NullspaceGradient(PostureGenerator):
    """The seed's generator: q_des ← q_des − α N ∇m_u Δt, iterated, held as the posture reference."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        self.robot, self.settings = robot, settings
        self.definition = context.resolve_definition(settings.definition)
        self._sym = SymbolicRobot(robot, compiled=settings.compiled)
        self._data = robot.model.createData()
        self._q_des = np.asarray(context.q0, dtype=float).copy()
        self._zero = np.zeros(robot.nv)
        self._axes = TaskAxes(context.free_axes)

    def _point(self, obs: Observation) -> tuple[str, np.ndarray] | None:
        """Return (link frame, world point m) where m_u is taken, None for the end-effector point (`point`)."""
        if self.settings.point == "closest" and obs.robot_link != "ee":
            return obs.robot_link, obs.robot_point
        if self.settings.point == "binding" and obs.binding is not None and obs.binding.link != "tool":
            return obs.binding.link, obs.binding.robot_point
        return None

    def step(self, q: np.ndarray, u: np.ndarray, obs: Observation) -> tuple[np.ndarray, float]:
        """Return one iteration of eq. (3) from q (nq), and m_u (kg) at q."""
        st, model, data = self.settings, self.robot.model, self._data
        fid = self.robot.ee_frame_id
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)  # also updates data.oMf[fid]
        J = self._axes.reduce(J, data.oMf[fid].rotation)
        Minv = None
        if st.projector == "dynamic":
            Minv = symmetric_from_upper(pin.computeMinverse(model, data, q))
        point = self._point(obs)
        if point is not None:
            f = self._sym.reflected_mass_gradient_at_point(point[0], self.definition)
            m, g = f(q, u, self._offset(q, *point))
        else:
            m, g = self._sym.reflected_mass_gradient(definition=self.definition)(q, u)
        direction = nullspace_descent(J, g, st.damping, Minv)
        if st.normalize:
            size = max(float(np.linalg.norm(direction)), st.normalize_floor)
            direction = direction / size if size > 0 else direction
        dq = st.alpha * direction * st.step_dt
        norm = np.linalg.norm(dq)
        if norm > st.max_step:
            dq *= st.max_step / norm
        return pin.integrate(model, q, dq), float(m)

    def _offset(self, q: np.ndarray, link: str, point: np.ndarray) -> np.ndarray:
        model, data = self.robot.model, self._data
        pin.framesForwardKinematics(model, data, q)
        return offset_in_frame(data.oMf[model.getFrameId(link)], point)

    def make_step(self, obs: Observation) -> PostureReference:
        """Return q_des after `iterations` steps of eq. (3) along the perceived u (or the motion), v_des = 0."""
        st = self.settings
        q = obs.q.copy() if st.start == "measured" else self._q_des
        if obs.target is not None and st.start == "previous" and st.follow_target:
            q = onto_target(self.robot, self._data, self._axes, q, obs.target, st.damping)
        u = obs.u
        if st.direction == "motion" and obs.motion_direction is not None:
            u = np.asarray(obs.motion_direction, dtype=float)
        if st.point == "binding" and obs.binding is not None:
            u = obs.binding.u  # the binding pair's own direction: its m_R sets its allowed speed
        m = float("nan")
        for _ in range(st.iterations):
            q, m = self.step(q, u, obs)
        self._q_des = q
        return PostureReference(q.copy(), self._zero, {"m_u_ref": m})


def make_generator(robot: Robot, settings: Settings, context: Context) -> NullspaceGradient:
    """Return the seed's null-space gradient generator."""
    return NullspaceGradient(robot, settings, context)
