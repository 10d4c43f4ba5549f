"""`nullspace_gradient`: the seed's section II — a null-space gradient step on m_u, as a posture reference.

Eq. (3):  q(k+1) = q(k) − α (I − J⁺J)ᵀ ∇m_u(q) Δt,
with J the 6×nv LOCAL_WORLD_ALIGNED Jacobian of the pose task (the end-effector),
J⁺ its damped pseudo-inverse Jᵀ (J Jᵀ + λ² I)⁻¹ (λ = `damping`; λ → 0 is
Moore–Penrose, λ > 0 keeps the step bounded near singularities), ∇m_u from the
symbolic gradient (CasADi AD, compiled), u from perception at this tick.

Eq. (4): the QP's posture task turns q_des into τ = kp (q_des − q) − kd v
(v_des = 0, the seed's choice).

Options: `start` — iterate from the measured posture (`measured`) or from the
previous q_des (`previous`, default: the reference integrates the descent over
time); the reflected-mass `definition`; the `point` where m_u is taken (the
end-effector, as the seed, or the robot point closest to the human); the
`projector`: the seed's kinematic I − J⁺J or the dynamically consistent
I − J⁺_M J with J⁺_M = M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ (both satisfy J Δq = 0 up to λ).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from mpc_mass.link_capsules import offset_in_frame
from mpc_mass.point_kinematics import symmetric_from_upper
from mpc_mass.posture import Context, Observation, PostureGenerator, PostureReference
from mpc_mass.robots import Robot
from mpc_mass.symbolic import SymbolicRobot


@dataclass(frozen=True)
class Settings:
    """Parameters of eq. (3)."""

    alpha: float = 0.5  # step size α (seed: α < 1), rad² kg⁻¹ s⁻¹ per unit Δt
    step_dt: float = 1e-3  # Δt of eq. (3), s
    iterations: int = 1  # gradient iterations per generator call
    start: Literal["previous", "measured"] = "previous"
    damping: float = 1e-3  # λ of the damped pseudo-inverse (m or rad, as J's rows)
    projector: Literal["kinematic", "dynamic"] = "kinematic"
    point: Literal["ee", "closest"] = "ee"
    definition: Literal["context", "khatib", "projected"] = "context"  # "context": the episode's definition
    max_step: float = 0.05  # rad, cap on ‖Δq‖ per iteration
    compiled: bool = True  # compiled C for ∇m_u (CasADi VM when False)

    def __post_init__(self):
        if not self.alpha > 0 or not self.step_dt > 0:
            raise ValueError(f"alpha and step_dt must be positive, got {self.alpha}, {self.step_dt}")
        if self.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {self.iterations}")
        if self.damping < 0 or not self.max_step > 0:
            raise ValueError(f"damping must be >= 0 and max_step > 0, got {self.damping}, {self.max_step}")


def nullspace_projector(J: np.ndarray, damping: float, Minv: np.ndarray | None = None) -> np.ndarray:
    """Return N = I − J⁺_W J (nv×nv), J⁺_W = W Jᵀ (J W Jᵀ + λ² I)⁻¹ with W = I (kinematic) or M⁻¹ (dynamic)."""
    nv, m = J.shape[1], J.shape[0]
    W = np.eye(nv) if Minv is None else Minv
    WJt = W @ J.T
    return np.eye(nv) - WJt @ np.linalg.solve(J @ WJt + damping**2 * np.eye(m), J)


class NullspaceGradient(PostureGenerator):
    """The seed's generator: q_des ← q_des − α N ∇m_u Δt, iterated, held as the posture reference."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        self.robot, self.settings = robot, settings
        self.definition = context.resolve_definition(settings.definition)
        self._sym = SymbolicRobot(robot, compiled=settings.compiled)
        self._data = robot.model.createData()
        self._q_des = np.asarray(context.q0, dtype=float).copy()
        self._zero = np.zeros(robot.nv)

    def _gradient_function(self, obs: Observation):
        if self.settings.point == "closest" and obs.robot_link != "ee":
            return self._sym.reflected_mass_gradient_at_point(obs.robot_link, self.definition)
        return self._sym.reflected_mass_gradient(definition=self.definition)

    def step(self, q: np.ndarray, u: np.ndarray, obs: Observation) -> tuple[np.ndarray, float]:
        """Return one iteration of eq. (3) from q (nq), and m_u (kg) at q."""
        st, model, data = self.settings, self.robot.model, self._data
        J = pin.computeFrameJacobian(model, data, q, self.robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        Minv = None
        if st.projector == "dynamic":
            Minv = symmetric_from_upper(pin.computeMinverse(model, data, q))
        f = self._gradient_function(obs)
        if st.point == "closest" and obs.robot_link != "ee":
            offset = self._offset(q, obs)
            m, g = f(q, u, offset)
        else:
            m, g = f(q, u)
        N = nullspace_projector(J, st.damping, Minv)
        dq = -st.alpha * (N @ np.asarray(g).ravel()) * st.step_dt
        norm = np.linalg.norm(dq)
        if norm > st.max_step:
            dq *= st.max_step / norm
        return pin.integrate(model, q, dq), float(m)

    def _offset(self, q: np.ndarray, obs: Observation) -> np.ndarray:
        model, data = self.robot.model, self._data
        pin.framesForwardKinematics(model, data, q)
        return offset_in_frame(data.oMf[model.getFrameId(obs.robot_link)], obs.robot_point)

    def make_step(self, obs: Observation) -> PostureReference:
        """Return q_des after `iterations` steps of eq. (3) along the perceived u, with v_des = 0."""
        q = obs.q.copy() if self.settings.start == "measured" else self._q_des
        m = float("nan")
        for _ in range(self.settings.iterations):
            q, m = self.step(q, obs.u, obs)
        self._q_des = q
        return PostureReference(q.copy(), self._zero, {"m_u_ref": m})


def make_generator(robot: Robot, settings: Settings, context: Context) -> NullspaceGradient:
    """Return the seed's null-space gradient generator."""
    return NullspaceGradient(robot, settings, context)
