"""`nullspace_progress`: a null-space ascent on the path speed the safety layer allows, over every contact pair.

The tool-mass minimisers lower m_u of one point along one direction; what sets a moving task's time is the path-
speed cap of the loop's safety layer, the minimum over every (robot body, human capsule) pair the motion closes of
c_i = (1 − margin) v_allowed,i / β_i (`mpc_mass.safety.progress`: β_i the pair's closing speed per unit path speed,
v_allowed,i its allowed closing speed from its reflected mass, region and contact type). A posture changes both:
the mass through M(q), the closing rate through which link moves toward the person.

Each call ascends Φ(q) = soft-min(c_1, …, c_P, v_peak) (`soft_min`, temperature τ in m/s; the path's peak speed
joins the minimum so that where no pair binds Φ is flat and the reference only follows the target), the caps at
rest at posture q against the person as perceived now, in the task's null space:

    q_des ← q_des ⊕ α Δt g / max(‖g‖, g₀),   g = Σ_j n_j (Φ(q ⊕ h n_j) − Φ(q)) / h,

n_j an orthonormal basis of the null space of the task's rows of J (one direction on a 7-DoF arm with the full
pose, two with the tool's yaw free), h = `fd_step`. The derivative is a forward difference of the loop's own pair
law (one pair evaluation per null-space direction): the stop credit, the closest points and the contact types
move with q as they do in the loop. With `follow_target` the reference first moves onto the current target
(`nullspace_gradient.onto_target`). On a hold task (no path speed) the reference stays at the start posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.control import TaskAxes
from mpc_mass.model.robots import Robot
from mpc_mass.posture import Context, Observation, PostureGenerator, PostureReference
from mpc_mass.posture.nullspace_gradient import onto_target
from mpc_mass.safety.progress import PostureProbe, soft_min


@dataclass(frozen=True)
class Settings:
    """Parameters of the ascent (module docstring)."""

    alpha: float = 5.0  # rad/s: the reference's speed along the self-motion where ‖g‖ ≥ g₀
    step_dt: float = 0.01  # s, Δt of one call (the generator's period)
    normalize_floor: float = 0.1  # (m/s)/rad, g₀: steps proportional to g where ‖g‖ < g₀
    temperature: float = 0.02  # m/s, τ of the soft minimum
    fd_step: float = 1e-3  # rad, h
    damping: float = 1e-3  # λ of the damped pseudo-inverses (m or rad)
    max_step: float = 0.05  # rad, cap on ‖Δq‖ per call
    follow_target: bool = True  # move q_des onto the moving target first (one Gauss–Newton step)

    def __post_init__(self):
        for name in ("alpha", "step_dt", "normalize_floor", "temperature", "fd_step", "max_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.damping < 0:
            raise ValueError(f"damping must be >= 0, got {self.damping}")


def null_basis(J: np.ndarray) -> np.ndarray:
    """Return an orthonormal basis (nv, nv − rank) of the null space of J (the rows the task constrains)."""
    _, sigma, Vt = np.linalg.svd(J)
    rank = int(np.sum(sigma > 1e-9 * max(sigma[0], 1.0)))
    return Vt[rank:].T


class NullspaceProgress(PostureGenerator):
    """q_des ascends the soft minimum of the pairs' path-speed caps in the task's null space, held as the reference."""

    def __init__(self, robot: Robot, settings: Settings, context: Context):
        self.robot, self.settings, self._path = robot, settings, context.path
        self._axes = TaskAxes(context.free_axes)
        self._probe = None  # a hold task has no path speed to raise: the reference stays at the start posture
        if context.path is not None and context.safety is not None:
            self._peak = float(context.path.task.peak_speed_m_s)
            self._probe = PostureProbe(robot, context.safety, context.surfaces, self._axes.reduce)
        self._data = robot.model.createData()
        self._q_des = np.asarray(context.q0, dtype=float).copy()
        self._zero = np.zeros(robot.nv)

    def objective(self, q: np.ndarray, obs: Observation) -> float:
        """Return Φ(q) (m/s): the soft minimum of the pairs' path-speed caps at rest and the path's peak speed."""
        tangent = self._path.segment(obs.path_state).tangent
        caps = self._probe.caps(q, tangent, obs.human, obs.human_velocity, self.settings.damping)
        return soft_min(caps, self._peak, self.settings.temperature)

    def ascent(self, q: np.ndarray, obs: Observation) -> tuple[np.ndarray, float]:
        """Return (g (nv), the forward-difference gradient of Φ in the null space, (m/s)/rad; Φ(q), m/s)."""
        model, fid = self.robot.model, self.robot.ee_frame_id
        J = pin.computeFrameJacobian(model, self._data, q, fid, pin.LOCAL_WORLD_ALIGNED)  # also updates oMf[fid]
        basis = null_basis(self._axes.reduce(J, self._data.oMf[fid].rotation))
        h = self.settings.fd_step
        phi = self.objective(q, obs)
        g = np.zeros(self.robot.nv)
        for n in basis.T:
            g += n * (self.objective(pin.integrate(model, q, h * n), obs) - phi) / h
        return g, phi

    def make_step(self, obs: Observation) -> PostureReference:
        """Return q_des after one ascent step (module docstring), v_des = 0; info: Φ at the reference."""
        st = self.settings
        q = self._q_des
        if self._probe is None or obs.path_state is None:
            return PostureReference(q.copy(), self._zero, {"path_cap_ref": float("nan")})
        if obs.target is not None and st.follow_target:
            q = onto_target(self.robot, self._data, self._axes, q, obs.target, st.damping)
        g, phi = self.ascent(q, obs)
        dq = st.alpha * st.step_dt * g / max(float(np.linalg.norm(g)), st.normalize_floor)
        norm = float(np.linalg.norm(dq))
        if norm > st.max_step:
            dq *= st.max_step / norm
        self._q_des = pin.integrate(self.robot.model, q, dq)
        return PostureReference(self._q_des.copy(), self._zero, {"path_cap_ref": phi})


def make_generator(robot: Robot, settings: Settings, context: Context) -> NullspaceProgress:
    """Return the null-space ascent on the safety layer's path-speed cap."""
    return NullspaceProgress(robot, settings, context)
