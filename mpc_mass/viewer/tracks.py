"""The replayed scene, sampled at display frames: per formulation, link placements, human pose, u, oracle ghost.

Shared by the browser viewer (`server`) and the offline animation (`animate`). The human is the episode's true
human: the scenario's motion at the logged time (`mpc_mass.human.make_motion`); the robot is the logged q;
the ghost is the oracle posture of the latest oracle sample at or before the frame. Side by side, the formulations'
scenes form a grid (`grid_shape`: 2 x 2 for 4) spaced by the scene's reach (`scene_radius`: the robot's reach and
the human's path), so that neither robots, humans nor their name labels overlap; the commands show the first
`MAX_SHOWN` formulations of a run unless told which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mpc_mass.human import HumanBody, make_motion
from mpc_mass.model.robots import Robot
from mpc_mass.viewer.geometry import ee_positions, link_placements
from mpc_mass.viewer.replay import Episode, Replay

LAYOUTS = ("side", "overlay")
MAX_SHOWN = 4  # formulations `mpc-mass view` and `mpc-mass animate` show unless --formulation names them
ANIMATE_FPS = 5.0  # `mpc-mass animate`'s frames per second of the file (a 20 s run at 1x: 100 frames)
SPACING_M = 3.2  # between neighbouring scenes when no reach is known
HUMAN_HALF_WIDTH_M = 0.45  # the human's body around its pose: shoulders, arms
GAP_M = 0.6  # between two neighbouring scenes' reaches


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


def grid_shape(n: int) -> tuple[int, int]:
    """Return (rows, columns) of a grid of n scenes: columns ceil(sqrt(n)), so 1 x 2 for 2, 2 x 2 for 4."""
    ncols = max(1, math.ceil(math.sqrt(n)))
    return math.ceil(n / ncols), ncols


def offsets(names: tuple[str, ...], layout: str, spacing_m: float = SPACING_M) -> dict[str, np.ndarray]:
    """Return each formulation's world offset (m): side by side a grid centred on the origin, in reading order as
    seen from +x (columns along +y, rows toward -x), `spacing_m` apart; overlaid all at the origin."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {', '.join(LAYOUTS)}, got {layout!r}")
    nrows, ncols = grid_shape(len(names))
    out = {}
    for k, name in enumerate(names):
        row, col = divmod(k, ncols)
        out[name] = (np.array([(row - 0.5 * (nrows - 1)) * spacing_m, (col - 0.5 * (ncols - 1)) * spacing_m, 0.0])
                     if layout == "side" else np.zeros(3))
    return out


def robot_reach(robot: Robot) -> float:
    """Return an upper bound of the robot's horizontal reach (m): its base offset plus the lengths between
    consecutive link origins (any posture stays within it)."""
    q = robot.q_from_angles(np.zeros(robot.model.nv))
    pts = np.vstack([link_placements(robot, q)[:, :3], ee_positions(robot, q[None])])
    return float(np.linalg.norm(pts[0, :2]) + np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def scene_radius(robot: Robot, human: np.ndarray) -> float:
    """Return the radius (m) around a scene's origin holding the robot (`robot_reach`) and the human's path
    (poses (F, 3): x, y, yaw) with its body."""
    human_r = float(np.max(np.linalg.norm(human[:, :2], axis=1))) + HUMAN_HALF_WIDTH_M if len(human) else 0.0
    return max(robot_reach(robot), human_r)


def human_body(replay: Replay) -> HumanBody:
    """Return the episode's human body (the scenario's height)."""
    return HumanBody.adult(height=replay.scenario.human.height_m)


def make_tracks(replay: Replay, fps: float = 25.0, layout: str = "side") -> tuple[Track, ...]:
    """Return one `Track` per replayed formulation at `frame_times(replay, fps)`; side by side, scenes
    2 `scene_radius` + `GAP_M` apart."""
    robot, times = replay.robot, frame_times(replay, fps)
    spec = replay.scenario.human
    motion = make_motion(spec.motion, **spec.params)
    human = np.array([motion.pose(float(t)) for t in times])
    where = offsets(replay.names, layout, 2.0 * scene_radius(robot, human) + GAP_M)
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


def generators(replay: Replay) -> dict[str, str]:
    """Return each replayed formulation's posture generator, as its run's config.json records it."""
    return {f["name"]: f["generator"] for f in replay.config.get("formulations", []) if "generator" in f}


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


__all__ = ["ANIMATE_FPS", "GAP_M", "LAYOUTS", "MAX_SHOWN", "SPACING_M", "Track", "frame_times", "generators",
           "grid_shape", "human_body", "make_tracks", "offsets", "readout", "robot_reach", "scene_radius"]
