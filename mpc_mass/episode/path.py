"""Path tasks: straight Cartesian segments between waypoints, run rest to rest with a trapezoidal speed profile.

Geometry. A segment from placement A to B is parametrised by its path parameter s ∈ [0, L] (m), L = ‖p_B − p_A‖:
position linear, p(s) = p_A + (s/L)(p_B − p_A); orientation on the geodesic, R(s) = R_A exp((s/L) ω) with
ω = log3(R_Aᵀ R_B). Its path tangent ξ = d(pose)/ds = [(p_B − p_A)/L; R_A ω / L] (m/m and rad/m, world axes) is
constant along the segment (R_A ω is the world axis of the rotation), so the target twist is exactly ṡ ξ and its
acceleration s̈ ξ (`TaskReference.target_twist`, `target_acceleration`).

Order. `back_and_forth`: w0 → … → wn → … → w0 per cycle; `loop`: w0 → … → wn → w0 per cycle.

Progress (`PathProgress.advance`, one call per control tick of length dt): each segment runs rest to rest. The next
speed is ṡ⁺ = min(ṡ + a dt, v_nom, v_brake, cap), where v_brake = sqrt((a dt/2)² + 2a(L − s)) − a dt/2 is the largest
speed from which braking by a dt per tick (s⁺ = s + ṡ⁺ dt, semi-implicit) still stops at L, and `cap` is the
safety layer's speed cap (m/s; `mpc_mass.safety.layer`). A segment ends when s⁺ reaches L; the speed then drops to 0
from the last one, which the discrete bound keeps at most 2 a dt (the one step that may exceed a dt). Otherwise the
profile never decelerates faster than a dt per tick except when the cap asks for it: then safety wins and the tick
is counted in `PathState.hard_brakes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.episode.scenarios import PathTask

TINY_LENGTH = 1e-9  # m: a segment shorter than this has no position to follow


@dataclass(frozen=True, eq=False)
class Segment:
    """One straight segment: start placement, position step (m), local rotation vector ω (rad), length L (m)."""

    start: pin.SE3
    end: pin.SE3
    length: float
    omega: np.ndarray  # log3(R_Aᵀ R_B), rad, in A's axes

    @classmethod
    def between(cls, a: pin.SE3, b: pin.SE3) -> Segment:
        """Return the segment from placement a to b; ValueError if their positions coincide."""
        length = float(np.linalg.norm(b.translation - a.translation))
        if length < TINY_LENGTH:
            raise ValueError("a path segment needs two distinct waypoint positions")
        return cls(a.copy(), b.copy(), length, pin.log3(a.rotation.T @ b.rotation))

    @property
    def tangent(self) -> np.ndarray:
        """Return ξ (6,): d(position)/ds (unit, world) and d(rotation)/ds (rad/m, world axes)."""
        return np.concatenate([(self.end.translation - self.start.translation) / self.length,
                               self.start.rotation @ self.omega / self.length])

    def placement(self, s: float) -> pin.SE3:
        """Return the world placement at path parameter s (m, clipped to [0, L])."""
        r = min(max(s / self.length, 0.0), 1.0)
        position = self.start.translation + r * (self.end.translation - self.start.translation)
        return pin.SE3(self.start.rotation @ pin.exp3(r * self.omega), position)


def segments_of(task: PathTask) -> tuple[Segment, ...]:
    """Return the segments of one cycle of `task`, in order (see the module docstring)."""
    poses = [w.placement() for w in task.waypoints]
    if task.mode == "back_and_forth":
        order = poses + poses[-2::-1]
    else:
        order = poses + [poses[0]]
    return tuple(Segment.between(a, b) for a, b in zip(order[:-1], order[1:]))


def anticipated_caps(caps: np.ndarray, dv: float) -> np.ndarray:
    """Return the caps (m/s) lowered backward so that no cap drops by more than dv (m/s) from one step to the next:
    ĉ_{n−1} = c_{n−1}, ĉ_k = min(c_k, ĉ_{k+1} + dv)."""
    out = np.array(caps, dtype=float)
    if out.ndim != 1 or np.any(np.isnan(out)) or np.any(out < 0):
        raise ValueError(f"caps must be a 1-D array of speeds >= 0 (inf: none), got {caps!r}")
    for k in range(len(out) - 2, -1, -1):
        out[k] = min(out[k], out[k + 1] + dv)
    return out


@dataclass(frozen=True)
class PathState:
    """Where the path is: segment index (over all cycles), s (m) in it, ṡ (m/s)."""

    index: int = 0
    s: float = 0.0
    sdot: float = 0.0
    done_length: float = 0.0  # m, length of the finished segments
    finished_at: float | None = None  # s, simulated time the last segment ended
    hard_brakes: int = 0  # ticks where the safety cap asked for more than the acceleration limit's braking


@dataclass(frozen=True, eq=False)
class TaskTarget:
    """The pose task's reference at one tick: placement (world), twist ṡ ξ and feed-forward s̈ ξ (6,), ξ (6,)."""

    placement: pin.SE3
    twist: np.ndarray
    acceleration: np.ndarray
    tangent: np.ndarray


class PathProgress:
    """The progress of one path task: `target(state)` is the pose reference, `advance(state, cap, t)` one tick."""

    def __init__(self, task: PathTask, dt: float):
        self.task, self.dt = task, dt
        self.cycle = segments_of(task)
        self.n_segments = len(self.cycle) * task.cycles
        self.total_length = task.cycles * sum(seg.length for seg in self.cycle)

    def segment(self, state: PathState) -> Segment:
        """Return the segment the state is on (the last one once finished)."""
        return self.cycle[min(state.index, self.n_segments - 1) % len(self.cycle)]

    def finished(self, state: PathState) -> bool:
        """Return whether every cycle is done."""
        return state.index >= self.n_segments

    def target(self, state: PathState, sdot_next: float) -> TaskTarget:
        """Return the pose reference of `state` when the next speed is `sdot_next`: s̈ = (ṡ⁺ − ṡ)/dt.

        Once finished: at rest at the last placement.
        """
        seg = self.segment(state)
        xi = seg.tangent
        if self.finished(state):
            return TaskTarget(seg.end.copy(), np.zeros(6), np.zeros(6), xi)
        return TaskTarget(seg.placement(state.s), state.sdot * xi, (sdot_next - state.sdot) / self.dt * xi, xi)

    def brake_speed(self, remaining: float) -> float:
        """Return the largest speed (m/s) from which braking by a dt per tick stops within `remaining` (m)."""
        a, dt = self.task.accel_limit_m_s2, self.dt
        return math.sqrt((0.5 * a * dt) ** 2 + 2.0 * a * max(remaining, 0.0)) - 0.5 * a * dt

    def next_speed(self, state: PathState, cap: float = math.inf) -> float:
        """Return ṡ⁺ (m/s) of the next tick under the safety cap (m/s): see the module docstring."""
        if self.finished(state):
            return 0.0
        a, dt = self.task.accel_limit_m_s2, self.dt
        remaining = self.segment(state).length - state.s
        return max(0.0, min(state.sdot + a * dt, self.task.peak_speed_m_s, self.brake_speed(remaining), cap))

    def advance(self, state: PathState, sdot_next: float, t_next: float) -> PathState:
        """Return the state one tick later when the next speed is `sdot_next` (m/s); t_next is its time (s)."""
        if self.finished(state):
            return state
        a, dt = self.task.accel_limit_m_s2, self.dt
        hard = state.hard_brakes + int(sdot_next < state.sdot - a * dt * (1 + 1e-9))
        seg = self.segment(state)
        s = state.s + sdot_next * dt
        if s >= seg.length - 1e-12:  # the segment ends at rest; the next one starts at rest
            index = state.index + 1
            done = state.done_length + seg.length
            finished_at = t_next if index >= self.n_segments else None
            return PathState(index, 0.0, 0.0, done, finished_at, hard)
        return PathState(state.index, s, sdot_next, state.done_length, None, hard)

    def preview(self, state: PathState, dt: float, steps: int,
                caps: np.ndarray | None = None) -> list[tuple[pin.SE3, np.ndarray]]:
        """Return (placement (world), tangent ξ (6,)) at `steps` + 1 instants dt (s) apart from `state` (the first is
        the state's own): the profile run ahead in steps of dt at its own speeds (semi-implicit as `advance`, the
        acceleration limit; no safety cap unless `caps` gives one, see `preview_states`), so a prediction of where
        the target will be, not a promise."""
        return [self.pose(st) for st in self.preview_states(state, dt, steps, caps)]

    def pose(self, state: PathState) -> tuple[pin.SE3, np.ndarray]:
        """Return the placement (world) and the tangent ξ (6,) of `state` (the last placement once finished)."""
        seg = self.segment(state)
        return (seg.end.copy() if self.finished(state) else seg.placement(state.s)), seg.tangent

    def preview_states(self, state: PathState, dt: float, steps: int,
                       caps: np.ndarray | None = None) -> list[PathState]:
        """Return the `steps` + 1 path states dt (s) apart from `state` of the profile run ahead in steps of dt.

        caps (steps,): a cap (m/s) on the speed leaving each instant but the last (inf: none), met with
        anticipation: the caps are first lowered to ĉ_k = min(c_k, ĉ_{k+1} + a dt), so that the profile brakes within
        the acceleration limit a ahead of a lower cap instead of at it: of the profiles within the caps that never
        brake harder than a, the one with the largest speed at every step.
        """
        coarse = PathProgress(self.task, dt)
        if caps is not None and len(caps) != steps:
            raise ValueError(f"preview_states: {len(caps)} caps for {steps} steps")
        bound = np.full(steps, math.inf) if caps is None else anticipated_caps(caps, self.task.accel_limit_m_s2 * dt)
        out = [state]
        for k in range(steps):
            state = coarse.advance(state, coarse.next_speed(state, float(bound[k])), 0.0)
            out.append(state)
        return out

    def progress(self, state: PathState) -> float:
        """Return the path length covered (m) over all cycles."""
        return self.total_length if self.finished(state) else state.done_length + state.s
