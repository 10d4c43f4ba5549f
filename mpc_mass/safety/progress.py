"""The safety layer's path-speed cap as a function of the posture: what a posture buys the task's progress.

`speed_cap` (`mpc_mass.safety.layer`) caps the next path speed so that every pair's robot closing speed stays within
(1 − margin) of its allowed speed. At rest (v = 0: no null-space velocity, no robot closing speed) pair i caps the
path speed at c_i = (1 − margin) v_allowed,i / β_i, β_i = w_i J⁺ ξ the robot point's closing speed per unit path
speed (`pair_caps`), for the pairs the path's motion closes (β_i > 0). `PostureProbe` evaluates these caps at any
posture q against the person as perceived now, with the loop's own pair law (`mpc_mass.safety.kernel`, the
robot's real reflected masses, rotor inertia included); `soft_min` joins them with the path's peak speed into
one smooth value, the objective of `mpc_mass.posture.nullspace_progress`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from mpc_mass.model.link_capsules import LinkCapsules
from mpc_mass.model.point_kinematics import symmetric_from_upper
from mpc_mass.model.robots import Robot
from mpc_mass.safety.layer import (
    Actuation,
    PairContext,
    Pairs,
    SafetySettings,
    closing_rates,
    perceived_candidates,
    robot_bodies,
)


def pair_caps(pairs: Pairs, J: np.ndarray, tangent: np.ndarray, margin: float, damping: float = 1e-3
              ) -> np.ndarray:
    """Return per pair (P,) the path speed (m/s) at which it binds from rest, (1 − margin) v_allowed / β; inf
    where the path's motion does not close it (β ≤ 1e-12, as `speed_cap`)."""
    _, beta = closing_rates(pairs, J, np.zeros(J.shape[1]), tangent, damping)
    caps = np.full(len(beta), math.inf)
    closing = beta > 1e-12
    caps[closing] = (1.0 - margin) * pairs.v_allowed[closing] / beta[closing]
    return caps


def soft_min(values: np.ndarray, ceiling: float, temperature: float) -> float:
    """Return −τ log(Σ exp(−x/τ)) over `values` and `ceiling` (same unit): below min(values, ceiling) by at most
    τ log(n + 1), equal to it as τ → 0; infinite values drop out."""
    x = np.append(np.asarray(values, dtype=float), ceiling)
    x = x[np.isfinite(x)]
    low = float(np.min(x))
    return low - temperature * math.log(float(np.sum(np.exp(-(x - low) / temperature))))


class PostureProbe:
    """The per-pair path-speed caps (`pair_caps`) of a posture of `robot` against a perceived person, with the
    episode's safety settings and surfaces; its own Pinocchio data, the loop's compiled pair law. `reduce(x, R)`
    keeps the task's rows of a 6-vector or 6-row matrix at the tool rotation R (`mpc_mass.control.TaskAxes.reduce`;
    None: the full pose)."""

    def __init__(self, robot: Robot, settings: SafetySettings, surfaces: tuple = (),
                 reduce: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None, dt: float = 1e-3):
        from mpc_mass.safety.kernel import PairKernel

        # the robot's own reflected masses: what a posture changes (ISO's constant mass would not move)
        self.settings = dataclasses.replace(settings, robot_mass="reflected")
        self.robot, self._data = robot, robot.model.createData()
        self._geometry = LinkCapsules(robot)
        self._link_frames = tuple(robot.model.getFrameId(s.joint) for s in self._geometry.segments)
        self._law = PairKernel(self.settings)
        self._reduce = reduce or (lambda x, R: x)
        self._surfaces, self._dt = tuple(surfaces), dt

    def pairs(self, q: np.ndarray, human, human_velocity: np.ndarray) -> Pairs:
        """Return the pairs at posture q (nq) at rest (v = 0) against `human` (a `PerceivedHuman`: capsules with their
        end velocities, or a cloud moving at `human_velocity`, m/s), the stop credit from the torque limits at q."""
        model, data, robot = self.robot.model, self._data, self.robot
        zero = np.zeros(model.nv)
        pin.forwardKinematics(model, data, q, zero, zero)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        M = symmetric_from_upper(pin.crba(model, data, q))
        actuation = Actuation(M, pin.computeGeneralizedGravity(model, data, q).copy(), robot.tau_max)
        bodies = robot_bodies(model, data, zero, robot.ee_frame_id, self._geometry.capsules(data), self._link_frames,
                              self.settings.tool_radius_m)
        capsules, velocities = perceived_candidates(human, human_velocity)
        context = PairContext(self._surfaces, actuation, 0.0, self._dt, 0.0)
        return self._law(bodies, np.linalg.cholesky(M), zero, capsules, velocities, context)

    def caps(self, q: np.ndarray, tangent: np.ndarray, human, human_velocity: np.ndarray, damping: float = 1e-3
             ) -> np.ndarray:
        """Return `pair_caps` (P,) m/s at posture q for the path tangent ξ (6,: m/m, rad/m, world axes)."""
        pairs = self.pairs(q, human, human_velocity)
        fid = self.robot.ee_frame_id
        R = self._data.oMf[fid].rotation
        J = self._reduce(pin.getFrameJacobian(self.robot.model, self._data, fid, pin.LOCAL_WORLD_ALIGNED), R)
        return pair_caps(pairs, J, self._reduce(np.asarray(tangent, dtype=float), R), self.settings.margin, damping)


__all__ = ["PostureProbe", "pair_caps", "soft_min"]
