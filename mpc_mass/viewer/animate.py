"""`mpc-mass animate`: an offline animation of a replayed run, the scene per formulation beside the m_u curves.

Frames are drawn by matplotlib: the robot as a skeleton through its link origins, the human's capsules as thick
segments coloured by ISO/TS 15066 region, u as an arrow at the robot point, the oracle posture as a grey dashed
skeleton (runs with oracle data); below, m_u over time with a cursor. `.gif` is written through Pillow, `.mp4`
through imageio-ffmpeg's ffmpeg binary (`pip install imageio-ffmpeg`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402

from mpc_mass.episode.logs import readable_mode  # noqa: E402
from mpc_mass.plots.style import formulation_colors, formulation_styles  # noqa: E402
from mpc_mass.viewer.geometry import region_color  # noqa: E402
from mpc_mass.viewer.replay import Replay  # noqa: E402
from mpc_mass.viewer.tracks import Track, human_body, make_tracks  # noqa: E402

FORMATS = (".gif", ".mp4")
ARROW_M = 0.35


def _writer(path: Path, fps: float) -> animation.AbstractMovieWriter:
    """Return the movie writer for the file's suffix; a clear error when mp4's ffmpeg is missing."""
    if path.suffix == ".gif":
        return animation.PillowWriter(fps=fps)
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise RuntimeError(f"{path}: writing .mp4 needs the package imageio-ffmpeg (pip install imageio-ffmpeg);"
                           " or write a .gif") from exc
    matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    return animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])


class _Scene:
    """The artists of one formulation's 3D axes, updated per frame."""

    def __init__(self, ax, track: Track, replay: Replay, color: str):
        self.track, self.ax = track, ax
        self.body = human_body(replay)
        self.robot = ax.plot([], [], [], "-o", color=color, lw=3, ms=3)[0]
        self.ghost = ax.plot([], [], [], "--", color="0.55", lw=2)[0] if track.ghost is not None else None
        self.capsules = [ax.plot([], [], [], "-", color=np.array(region_color(c.region)) / 255,
                                 lw=max(2.0, 60 * c.radius), solid_capstyle="round")[0] for c in self.body.capsules]
        path = track.ee_path
        ax.plot(path[:, 0], path[:, 1], path[:, 2], "-", color=color, lw=0.8, alpha=0.7)
        self.arrow = None
        ax.set(xlim=(-1.5, 1.5), ylim=(-1.5, 1.5), zlim=(0, 2.0), xlabel="x [m]", ylabel="y [m]", zlabel="z [m]")
        ax.set_box_aspect((1, 1, 0.67))
        ax.set_title(track.name)
        ax.tick_params(labelsize=6)

    def update(self, frame: int) -> None:
        tr = self.track
        pts = tr.links[frame, :, :3]
        self.robot.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
        if self.ghost is not None:
            g = tr.ghost[frame, :, :3]
            self.ghost.set_data_3d(g[:, 0], g[:, 1], g[:, 2])
        caps = self.body.in_world(tuple(tr.human[frame]))
        for line, p0, p1 in zip(self.capsules, caps.p0, caps.p1):
            line.set_data_3d([p0[0], p1[0]], [p0[1], p1[1]], [p0[2], p1[2]])
        if self.arrow is not None:
            self.arrow.remove()
            self.arrow = None
        u, p = tr.u[frame], tr.point[frame]
        if np.all(np.isfinite(u)) and np.all(np.isfinite(p)):
            self.arrow = self.ax.quiver(*p, *(ARROW_M * u), color="k", lw=1.5, arrow_length_ratio=0.3)


def animation_figure(replay: Replay, fps: float = 10.0, speed: float = 1.0):
    """Return (figure, update(frame), number of frames): the scene per formulation above its m_u curves."""
    if not speed > 0:
        raise ValueError(f"speed must be positive, got {speed}")
    tracks = make_tracks(replay, fps=fps / speed, layout="overlay")  # frames 1/fps of wall time = speed/fps of sim
    n = len(tracks)
    colors = formulation_colors(list(replay.names))
    styles = formulation_styles(list(replay.names))
    fig = plt.figure(figsize=(3.0 * max(n, 2), 5.2), dpi=80)
    grid = fig.add_gridspec(2, n, height_ratios=(2.2, 1.0), hspace=0.25, left=0.1, right=0.78)
    scenes = [_Scene(fig.add_subplot(grid[0, k], projection="3d"), tr, replay, colors[tr.name])
              for k, tr in enumerate(tracks)]
    ax = fig.add_subplot(grid[1, :])
    for tr in tracks:
        log = tr.episode.log
        ax.plot(log["t"], log["m_u"], color=colors[tr.name], label=tr.name, **styles[tr.name])
    ax.set(xlabel="t [s]", ylabel="m_u [kg]")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    cursor = ax.axvline(0.0, color="k", lw=0.8)
    fig.suptitle(f"{replay.robot.name} / {replay.scenario.name}: replay at {speed:g}x", fontsize=9)
    clock = fig.text(0.01, 0.01, "", fontsize=8)

    def update(frame: int):
        for scene in scenes:
            scene.update(frame)
        t = float(tracks[0].times[frame])
        cursor.set_xdata([t, t])
        clock.set_text(f"t = {t:.2f} s")
        return []

    return fig, update, len(tracks[0].times)


def write_animation(replay: Replay, out: str | Path, fps: float = 10.0, speed: float = 1.0) -> Path:
    """Write the replay's animation to `out` (.gif or .mp4), atomically; return the path."""
    out = Path(out)
    if out.suffix not in FORMATS:
        raise ValueError(f"{out}: the animation's file must end in {' or '.join(FORMATS)}")
    writer = _writer(out, fps)
    fig, update, n_frames = animation_figure(replay, fps, speed)
    anim = animation.FuncAnimation(fig, update, frames=n_frames, blit=False)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=out.suffix)
    os.close(fd)
    try:
        anim.save(tmp, writer=writer)
        os.chmod(tmp, readable_mode())
        os.replace(tmp, out)
    finally:
        Path(tmp).unlink(missing_ok=True)
        plt.close(fig)
    return out


__all__ = ["FORMATS", "animation_figure", "write_animation"]
