"""`mpc-mass animate`: an offline animation of a replayed run, a scene per formulation above the m_u curves.

Frames are drawn by matplotlib: the robot as a skeleton through its link origins (its formulation family's colour,
`mpc_mass.plots.style`), the human's capsules as thick segments coloured by ISO/TS 15066 region, u as an arrow at
the robot point, the oracle posture as a grey dashed skeleton (runs with oracle data); below, m_u over time with a
cursor. The scenes form a grid (2 x 2 for up to 4 formulations; `mpc-mass animate` shows the first `MAX_PANELS` of
a run unless `--formulation` names others). Frames are written one at a time (`mpc_mass.viewer.frames`): `.gif`
through Pillow with one palette and delta frames, `.mp4` through imageio-ffmpeg's ffmpeg binary
(`pip install imageio-ffmpeg`); a progress bar on stderr when it is a terminal.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mpc_mass.episode.logs import readable_mode  # noqa: E402
from mpc_mass.plots.style import formulation_colors, formulation_styles  # noqa: E402
from mpc_mass.viewer.frames import GifWriter, ffmpeg_writer, figure_rgb, palette_of  # noqa: E402
from mpc_mass.viewer.geometry import region_color  # noqa: E402
from mpc_mass.viewer.replay import Replay  # noqa: E402
from mpc_mass.viewer.tracks import (  # noqa: E402
    ANIMATE_FPS,
    MAX_SHOWN,
    Track,
    generators,
    grid_shape,
    human_body,
    make_tracks,
)

FORMATS = (".gif", ".mp4")
ARROW_M = 0.35
MAX_PANELS = MAX_SHOWN  # formulations `mpc-mass animate` draws unless --formulation names them
DEFAULT_FPS = ANIMATE_FPS  # frames per second of the file
DPI = 80
SCENE_IN = (3.0, 2.5)  # one scene's cell (width, height), in
CURVES_IN = 1.9  # the m_u panel's row
MIN_WIDTH_IN = 4.8  # one scene: room for the m_u curves and their legend
TITLE_PT = (8.0, 7.0, 6.0)  # a scene's title, shrunk to fit its panel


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
        ax.set(xlim=(-1.5, 1.5), ylim=(-1.5, 1.5), zlim=(0, 2.0))
        ax.set_box_aspect((1, 1, 0.67), zoom=1.08)
        ax.set(xticks=(-1, 0, 1), yticks=(-1, 0, 1), zticks=(0, 1, 2))
        for axis, label in ((ax.xaxis, "x [m]"), (ax.yaxis, "y [m]"), (ax.zaxis, "z [m]")):
            axis.set_label_text(label, fontsize=6)
            axis.labelpad = -6
        ax.set_title(track.name, fontsize=TITLE_PT[0], pad=0, y=0.94)
        ax.tick_params(labelsize=6, pad=-3)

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


def fit_title(ax, renderer) -> None:
    """Shrink the axes' title (down to the last of TITLE_PT, then cut with …) until it is no wider than the axes."""
    title, width = ax.title, ax.get_window_extent(renderer).width
    text = title.get_text()
    for pt in TITLE_PT:
        title.set_fontsize(pt)
        if title.get_window_extent(renderer).width <= width:
            return
    while len(text) > 2 and title.get_window_extent(renderer).width > width:
        text = text[:-2]
        title.set_text(text + "…")


def animation_figure(replay: Replay, fps: float = DEFAULT_FPS, speed: float = 1.0):
    """Return (figure, update(frame), number of frames): the scenes in a grid above the m_u curves."""
    if not speed > 0:
        raise ValueError(f"speed must be positive, got {speed}")
    tracks = make_tracks(replay, fps=fps / speed, layout="overlay")  # frames 1/fps of wall time = speed/fps of sim
    nrows, ncols = grid_shape(len(tracks))
    names = list(replay.names)
    colors, styles = formulation_colors(names, generators(replay)), formulation_styles(names, generators(replay))
    width = max(ncols * SCENE_IN[0], MIN_WIDTH_IN)
    height = nrows * SCENE_IN[1] + CURVES_IN + 0.75
    fig = plt.figure(figsize=(width, height), dpi=DPI)
    grid = fig.add_gridspec(nrows + 1, 1, height_ratios=(*[SCENE_IN[1]] * nrows, CURVES_IN), hspace=0.2,
                            left=0.6 / width, right=1 - 0.1 / width, top=1 - 0.3 / height, bottom=0.45 / height)
    cells = grid[:nrows, 0].subgridspec(nrows, ncols, wspace=0.0, hspace=0.05)
    scenes = [_Scene(fig.add_subplot(cells[k // ncols, k % ncols], projection="3d"), tr, replay, colors[tr.name])
              for k, tr in enumerate(tracks)]
    ax = fig.add_subplot(grid[nrows, 0].subgridspec(1, 2, width_ratios=(2.3, 1.0), wspace=0.02)[0])
    for tr in tracks:
        log = tr.episode.log
        ax.plot(log["t"], log["m_u"], color=colors[tr.name], label=tr.name, lw=1.0, **styles[tr.name])
    ax.set_xlabel("t [s]", fontsize=7, labelpad=1)
    ax.set_ylabel("m_u [kg]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=6.5, frameon=False, borderaxespad=0.0)
    cursor = ax.axvline(0.0, color="k", lw=0.8)
    fig.suptitle(f"{replay.robot.name} / {replay.scenario.name}: replay at {speed:g}x", fontsize=9)
    clock = fig.text(0.01, 0.01, "", fontsize=8)
    renderer = fig.canvas.get_renderer()
    for scene in scenes:
        fit_title(scene.ax, renderer)

    def update(frame: int):
        for scene in scenes:
            scene.update(frame)
        t = float(tracks[0].times[frame])
        cursor.set_xdata([t, t])
        clock.set_text(f"t = {t:.2f} s")
        return []

    return fig, update, len(tracks[0].times)


def _progress(n: int, label: str, progress: bool | None):
    """Return a tqdm bar over n frames on stderr; `progress` None: shown only when stderr is a terminal."""
    from tqdm import tqdm

    return tqdm(range(n), desc=label, unit="frame", file=sys.stderr, disable=None if progress is None else not progress,
                mininterval=0.5, leave=False)


def _sample_frames(n: int, k: int = 4) -> list[int]:
    """Return up to k frame indices spread over n frames (first and last included): the GIF palette's samples."""
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, k)})


def write_animation(replay: Replay, out: str | Path, fps: float = DEFAULT_FPS, speed: float = 1.0,
                    progress: bool | None = None) -> Path:
    """Write the replay's animation to `out` (.gif or .mp4) frame by frame, atomically; return the path."""
    out = Path(out)
    if out.suffix not in FORMATS:
        raise ValueError(f"{out}: the animation's file must end in {' or '.join(FORMATS)}")
    try:
        movie = ffmpeg_writer(fps) if out.suffix == ".mp4" else None
    except RuntimeError as exc:
        raise RuntimeError(f"{out}: {exc}") from exc
    fig, update, n_frames = animation_figure(replay, fps, speed)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.stem}.", suffix=out.suffix)
    os.close(fd)
    try:
        frames = _progress(n_frames, f"animating {out.name}", progress)
        if movie is None:
            samples = []
            for k in _sample_frames(n_frames):
                update(k)
                samples.append(figure_rgb(fig))
            writer = GifWriter(tmp, fps, palette_of(samples))
            del samples
            try:
                for k in frames:
                    update(k)
                    writer.add(figure_rgb(fig))
            finally:
                writer.close()
        else:
            with movie.saving(fig, tmp, dpi=fig.dpi):
                for k in frames:
                    update(k)
                    movie.grab_frame()
        frames.close()
        os.chmod(tmp, readable_mode())
        os.replace(tmp, out)
    finally:
        Path(tmp).unlink(missing_ok=True)
        plt.close(fig)
    return out


__all__ = ["DEFAULT_FPS", "FORMATS", "MAX_PANELS", "animation_figure", "fit_title", "write_animation"]
