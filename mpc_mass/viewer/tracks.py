"""The replayed scene, sampled at display frames: per formulation, link placements, human pose, u, oracle ghost.

Shared by the browser viewer (`server`) and the offline animation (`animate`). The human is the episode's true
human: the scenario's motion at the logged time (`mpc_mass.human.make_motion`); the robot is the logged q;
the ghost is the oracle posture of the latest oracle sample at or before the frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc_mass.human import HumanBody, make_motion
from mpc_mass.viewer.geometry import ee_positions, link_placements
from mpc_mass.viewer.replay import Episode, Replay

LAYOUTS = ("side", "overlay")
SPACING_M = 3.2  # between formulations side by side, along world y (the human walks a 1.2 m circle in paper-circle)


@dataclass(frozen=True, eq=False)
class Track:
    """One formulation at frame times (s): rows of its log, link placements (F, L, 7: xyz, wxyz) in its world,
    human pose (F, 3: x, y, yaw), u (F, 3), robot point (F, 3) m, ghost placements (F, L, 7) or None; the EE
    path (F, 3) m; `offset` (3,) m where its world sits in the viewer's."""

    episode: Episode
    offset: np.ndarray
    times: np.ndarray
    rows: np.ndarray
    links: np.ndarray
    human: np.ndarray
    u: np.ndarray
    point: np.ndarray
    ghost: np.ndarray | None
    ee_path: np.ndarray

    @property
    def name(self) -> str:
        return self.episode.name


def frame_times(replay: Replay, fps: float) -> np.ndarray:
    """Return the display frame times (s), 1/fps apart, covering the episode."""
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return np.arange(0.0, replay.duration_s + 1e-9, 1.0 / fps)


def offsets(names: tuple[str, ...], layout: str) -> dict[str, np.ndarray]:
    """Return each formulation's world offset (m): along y, centred, side by side; all at the origin overlaid."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    n = len(names)
    return {name: np.array([0.0, (k - 0.5 * (n - 1)) * SPACING_M if layout == "side" else 0.0, 0.0])
            for k, name in enumerate(names)}


def human_body(replay: Replay) -> HumanBody:
    """Return the episode's human body (the scenario's height)."""
    return HumanBody.adult(height=replay.scenario.human.height_m)


def make_tracks(replay: Replay, fps: float = 25.0, layout: str = "side") -> tuple[Track, ...]:
    """Return one `Track` per replayed formulation at `frame_times(replay, fps)`."""
    robot, times = replay.robot, frame_times(replay, fps)
    spec = replay.scenario.human
    motion = make_motion(spec.motion, **spec.params)
    human = np.array([motion.pose(float(t)) for t in times])
    where = offsets(replay.names, layout)
    out = []
    for ep in replay.episodes:
        rows = np.array([replay.index_at(ep, float(t)) for t in times])
        q = np.array([robot.q_from_angles(a) for a in ep.log["q"][rows]])
        links = np.array([link_placements(robot, qk) for qk in q])
        ghost = None
        if ep.oracle is not None and len(ep.oracle.t):
            k = np.clip(np.searchsorted(ep.oracle.t, ep.t[rows] + 1e-9, side="right") - 1, 0, len(ep.oracle.t) - 1)
            samples = np.array([link_placements(robot, robot.q_from_angles(a)) for a in ep.oracle.q_angles])
            ghost = samples[k]
        out.append(Track(ep, where[ep.name], times, rows, links, human, ep.log["u"][rows], ep.log["robot_point"][rows],
                         ghost, ee_positions(robot, q)))
    return tuple(out)


def readout(track: Track, frame: int) -> dict[str, str]:
    """Return the read-outs of a track at a frame, as label → formatted value with unit."""
    ep, k = track.episode, int(track.rows[frame])
    log = ep.log
    values = {
        "t": f"{log['t'][k]:.3f} s",
        "m_u": f"{log['m_u'][k]:.3f} kg",
        "d": f"{log['d'][k]:.3f} m",
        "speed along u": f"{ep.speed_along_u[k]:.3f} m/s",
        "allowed speed": f"{ep.allowed_speed[k]:.3f} m/s",
        "θ (u vs world y)": f"{log['theta_deg'][k]:.1f}°",
        "region": str(log["region"][k]) if "region" in log.columns else "",
    }
    if ep.oracle is not None and len(ep.oracle.t):
        j = int(np.clip(np.searchsorted(ep.oracle.t, log["t"][k] + 1e-9, side="right") - 1, 0, len(ep.oracle.t) - 1))
        values["oracle m_u"] = f"{ep.oracle.m_u_oracle[j]:.3f} kg (t = {ep.oracle.t[j]:g} s)"
    return values


__all__ = ["LAYOUTS", "SPACING_M", "Track", "frame_times", "human_body", "make_tracks", "offsets", "readout"]
