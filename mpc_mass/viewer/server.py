"""`mpc-mass view`: a viser server replaying a compare run in the browser (its client ships in viser's package).

Scene tree (node names), per formulation F: `/F/robot/<link>` one frame per Pinocchio link with its meshes below,
`/F/ghost/<link>` the oracle posture (runs with oracle data), `/F/u` the arrow along u at the robot point,
`/F/ee_path` the end-effector path, `/F/label` its name; the human's capsules `/F/human/<capsule>` side by side, or one
`/human/<capsule>` overlaid. Side by side the scenes form a grid (2 x 2 for 4; `mpc-mass view` shows the first 4 of a
run unless `--formulation` names others) spaced by their reach, so robots, humans and names do not overlap. GUI: a
time slider, play, speed, the read-outs per formulation.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from mpc_mass.plots.style import formulation_colors
from mpc_mass.viewer.geometry import GHOST_RGB, human_parts, link_names, robot_parts
from mpc_mass.viewer.replay import Replay
from mpc_mass.viewer.tracks import Track, generators, human_body, make_tracks, readout, scene_radius

ARROW_M = 0.35
SPEEDS = ("0.25", "0.5", "1", "2", "4")
LABEL_Z_M = 2.1  # a scene's name, above the human's head and the robot
OVERLAY_LABEL_STEP_M = 0.15  # overlaid, the names stack upwards


def _wxyz_x_to(u: np.ndarray) -> np.ndarray:
    """Return the quaternion (w, x, y, z) turning the x axis onto the unit vector u."""
    q = pin.Quaternion.FromTwoVectors(np.array([1.0, 0.0, 0.0]), np.asarray(u, float))
    return np.array([q.w, q.x, q.y, q.z])


def _yaw_wxyz(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def label_position(k: int, overlay: bool) -> tuple[float, float, float]:
    """Return the k-th formulation's name position in its scene's frame (m): above its scene's centre (scenes
    side by side are a grid spaced by their reach, `tracks.offsets`), overlaid stacked upwards."""
    return (0.0, 0.0, LABEL_Z_M + (OVERLAY_LABEL_STEP_M * k if overlay else 0.0))


def _rgb(color: str) -> tuple[int, int, int]:
    from matplotlib.colors import to_rgb

    return tuple(int(round(255 * c)) for c in to_rgb(color))


@dataclass(frozen=True)
class ViewSettings:
    """Display: frames per second of the replay, layout ("side" or "overlay")."""

    fps: float = 25.0
    layout: str = "side"


class Viewer:
    """A running viser server showing a `Replay`; `show(frame)` poses the scene, `stop()` ends it."""

    def __init__(self, replay: Replay, host: str = "127.0.0.1", port: int = 8080,
                 settings: ViewSettings = ViewSettings()):
        import viser

        self.replay, self.settings = replay, settings
        self.tracks: tuple[Track, ...] = make_tracks(replay, settings.fps, settings.layout)
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.scene.set_up_direction("+z")
        self._handles: dict[str, dict] = {}
        self.labels: dict[str, tuple[float, float, float]] = {}  # each name's position in its scene's frame, m
        self._syncing = False  # True while show() moves the slider itself
        self._build_scene()
        self._build_gui()
        self._stop = threading.Event()
        self._frame = 0
        self.show(0)
        self._player = threading.Thread(target=self._play_loop, daemon=True)
        self._player.start()

    @property
    def url(self) -> str:
        return f"http://{self.server.get_host()}:{self.server.get_port()}"

    @property
    def n_frames(self) -> int:
        return len(self.tracks[0].times)

    # ----------------------------------------------------------------------------------------------- scene
    def _add_robot(self, root: str, tint: tuple[int, int, int] | None, opacity: float | None) -> dict:
        scene, robot = self.server.scene, self.replay.robot
        parts, _ = robot_parts(robot)
        frames = {}
        for link in link_names(robot):
            frames[link] = scene.add_frame(f"{root}/{link}", show_axes=False)
            for part in parts.get(link, []):
                scene.add_mesh_simple(f"{root}/{link}/{part.name}", part.vertices, part.faces,
                                      color=tint or part.color, opacity=opacity, cast_shadow=False,
                                      receive_shadow=False)
        return frames

    def _add_human(self, root: str) -> object:
        scene = self.server.scene
        frame = scene.add_frame(root, show_axes=False)
        for part in human_parts(human_body(self.replay)):
            scene.add_mesh_simple(f"{root}/{part.name}", part.vertices, part.faces, color=part.color,
                                  cast_shadow=False, receive_shadow=False)
        return frame

    def _build_scene(self) -> None:
        scene = self.server.scene
        overlay = self.settings.layout == "overlay"
        colors = formulation_colors(list(self.replay.names), generators(self.replay))
        centres = np.array([tr.offset for tr in self.tracks])
        radius = scene_radius(self.replay.robot, self.tracks[0].human)
        lo, hi = centres.min(axis=0) - radius, centres.max(axis=0) + radius  # the scenes' footprint
        scene.add_grid("/floor", width=float(hi[0] - lo[0]), height=float(hi[1] - lo[1]), cell_size=0.5,
                       position=(float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2, 0.0))
        shared_human = self._add_human("/human") if overlay else None
        for tr in self.tracks:
            name, color = tr.name, _rgb(colors[tr.name])
            scene.add_frame(f"/{name}", show_axes=False, position=tr.offset)
            h = {"robot": self._add_robot(f"/{name}/robot", color if overlay else None, None)}
            if tr.ghost is not None:
                h["ghost"] = self._add_robot(f"/{name}/ghost", GHOST_RGB, 0.3)
            h["human"] = shared_human or self._add_human(f"/{name}/human")
            h["u"] = scene.add_arrows(f"/{name}/u", np.array([[[0.0, 0.0, 0.0], [ARROW_M, 0.0, 0.0]]]), color,
                                      shaft_radius=0.012, head_radius=0.03, head_length=0.07)
            path = tr.ee_path
            if len(path) > 1:
                scene.add_line_segments(f"/{name}/ee_path", np.stack([path[:-1], path[1:]], axis=1), color,
                                        thickness=0.008)
            k = len(self._handles)
            self.labels[name] = label_position(k, overlay)
            scene.add_label(f"/{name}/label", name, position=self.labels[name])
            self._handles[name] = h
        size = float(max(hi[0] - lo[0], hi[1] - lo[1]))  # seen from +x, above: the whole grid in view
        cx, cy = float(centres[:, 0].mean()), float(centres[:, 1].mean())
        self.server.initial_camera.position = (3.2, 0.0, 1.8) if overlay else (cx + 1.0 * size, cy, 0.6 * size + 0.8)
        self.server.initial_camera.look_at = (0.0, 0.0, 0.6) if overlay else (cx, cy, 0.4)

    def _build_gui(self) -> None:
        gui = self.server.gui
        dt = 1.0 / self.settings.fps
        self.slider = gui.add_slider("time [s]", min=0.0, max=float(self.tracks[0].times[-1]), step=dt,
                                     initial_value=0.0)
        self.playing = gui.add_checkbox("play", False)
        self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1")
        legend = ["robot orange (meshes or link capsules), human capsules coloured by ISO/TS 15066 region,",
                  "arrow: u (robot point toward the human); line: end-effector path"]
        if any(tr.ghost is not None for tr in self.tracks):
            legend.append("grey: the oracle posture (latest oracle sample)")
        gui.add_markdown("  \n".join(legend))
        self.readouts = {tr.name: gui.add_markdown("") for tr in self.tracks}

        @self.slider.on_update
        def _(_event) -> None:
            if not self._syncing:
                self.show(int(round(self.slider.value / dt)))

    # ------------------------------------------------------------------------------------------- playback
    def show(self, frame: int) -> None:
        """Pose the scene at display frame `frame` (clipped to the replay) and update the read-outs."""
        frame = int(np.clip(frame, 0, self.n_frames - 1))
        self._frame = frame
        t = float(self.tracks[0].times[frame])
        if abs(self.slider.value - t) > 1e-9:
            self._syncing = True
            try:
                self.slider.value = t
            finally:
                self._syncing = False
        with self.server.atomic():
            for tr in self.tracks:
                h = self._handles[tr.name]
                for k, handle in enumerate(h["robot"].values()):
                    handle.position, handle.wxyz = tr.links[frame, k, :3], tr.links[frame, k, 3:]
                if tr.ghost is not None:
                    for k, handle in enumerate(h["ghost"].values()):
                        handle.position, handle.wxyz = tr.ghost[frame, k, :3], tr.ghost[frame, k, 3:]
                x, y, yaw = tr.human[frame]
                h["human"].position, h["human"].wxyz = (x, y, 0.0), _yaw_wxyz(yaw)
                u = tr.u[frame]
                if np.all(np.isfinite(u)) and np.linalg.norm(u) > 0:
                    h["u"].position, h["u"].wxyz, h["u"].visible = tr.point[frame], _wxyz_x_to(u), True
                else:
                    h["u"].visible = False
                values = readout(tr, frame)
                self.readouts[tr.name].content = f"**{tr.name}**  \n" + "  \n".join(
                    f"{k}: {v}" for k, v in values.items())

    def _play_loop(self) -> None:
        dt, position = 1.0 / self.settings.fps, 0.0
        while not self._stop.wait(dt):
            if not self.playing.value:
                position = float(self._frame)
                continue
            position = (position + float(self.speed.value)) % self.n_frames  # `speed` frames per frame time
            if int(position) != self._frame:
                self.show(int(position))

    def stop(self) -> None:
        """Stop playback and the server."""
        self._stop.set()
        self._player.join(timeout=2.0)
        self.server.stop()


__all__ = ["ARROW_M", "SPEEDS", "ViewSettings", "Viewer"]
