"""The episode viewer: the replay read back against Pinocchio, and the viewer in a real headless Chromium.

The run folder is a real 1 s `compare` of `fixed` without oracle, made here. The browser test fails (it does not
skip) without Chromium: `apt-get install chromium`.
"""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from mpc_mass.cli import main
from mpc_mass.human import HumanBody
from mpc_mass.model.robots import load_robot
from mpc_mass.viewer.browser import MOUNTED_JS, SCENE_TREE_JS, BrowserError, Chromium, find_chromium
from mpc_mass.viewer.geometry import link_names, link_placements, robot_parts, visual_parts
from mpc_mass.viewer.replay import load_replay
from mpc_mass.viewer.tracks import make_tracks

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("view") / "run"
    assert main(["compare", "--formulations", "fixed", "--duration", "1", "--no-oracle", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def replay(run_dir):
    return load_replay(run_dir)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_replayed_robot_point_and_speeds_match_pinocchio_at_the_logged_state(replay):
    """Pinocchio's EE position and u·J v at the logged q, v reproduce the logged point and the derived speeds."""
    robot, ep = replay.robot, replay.episodes[0]
    model, data = robot.model, robot.model.createData()
    rows = np.argsort(ep.speed_along_u)[-12:]  # a held pose barely moves: compare where it moves most
    assert ep.speed_along_u[rows].min() > 0
    for k in rows:
        q, v = robot.q_from_angles(ep.log["q"][k]), ep.log["v"][k]
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        J = pin.getFrameJacobian(model, data, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(data.oMf[robot.ee_frame_id].translation, ep.log["robot_point"][k], atol=1e-8)
        assert ep.speed_along_u[k] == pytest.approx(abs(ep.log["u"][k] @ J @ v), rel=1e-5, abs=0)
        # allowed speed: E_max = ½ m v_max² with the ISO energy limit of the logged region
        assert 0.5 * ep.log["m_u_point"][k] * ep.allowed_speed[k] ** 2 == pytest.approx(ep.log["e_max"][k], rel=1e-9)


def test_replayed_human_carries_the_logged_closest_point_on_its_surface(replay):
    """The human replayed at the logged times has the logged closest point on one capsule's surface."""
    tracks = make_tracks(replay, fps=10.0)
    body = HumanBody.adult(height=replay.scenario.human.height_m)
    tr = tracks[0]
    for frame in range(len(tr.times)):
        x, y, yaw = tr.human[frame]
        capsules = body.in_world((x, y, yaw))
        p = tr.episode.log["human_point"][tr.rows[frame]]
        a, b = capsules.p0, capsules.p1
        s = np.clip(np.einsum("ij,ij->i", p - a, b - a) / np.maximum(np.einsum("ij,ij->i", b - a, b - a), 1e-12), 0, 1)
        gap = np.linalg.norm(p - (a + s[:, None] * (b - a)), axis=1) - capsules.radius
        assert np.min(np.abs(gap)) < 1e-6


def test_panda_meshes_sit_where_pinocchio_places_its_visual_geometry():
    """Link-frame meshes placed by the link's frame equal Pinocchio's updateGeometryPlacements of the raw mesh."""
    robot = load_robot("panda")
    parts = visual_parts(robot)
    assert parts is not None and set(parts) <= set(link_names(robot))
    from mpc_mass.model.robots import example_robot_data_dir

    erd = example_robot_data_dir()
    geom = pin.buildGeomFromUrdf(robot.model, str(robot.urdf_path), pin.GeometryType.VISUAL,
                                 package_dirs=[str(erd.parent.parent)])
    gdata = geom.createData()
    q = robot.random_q(np.random.default_rng(3))
    data = robot.model.createData()
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, q)
    placements = dict(zip(link_names(robot), link_placements(robot, q)))
    for i, obj in enumerate(geom.geometryObjects):
        part = next(p for p in parts[robot.model.frames[obj.parentFrame].name] if p.name == obj.name)
        raw = np.array(obj.geometry.vertices())[:50]
        expected = raw @ gdata.oMg[i].rotation.T + gdata.oMg[i].translation
        xyz, wxyz = placements[robot.model.frames[obj.parentFrame].name][:3], placements[
            robot.model.frames[obj.parentFrame].name][3:]
        R = pin.Quaternion(*wxyz).matrix()  # (w, x, y, z) constructor
        np.testing.assert_allclose(part.vertices[:50] @ R.T + xyz, expected, atol=1e-5)


def test_unknown_formulation_is_refused_naming_the_valid_ones(run_dir):
    with pytest.raises(ValueError, match="valid: fixed"):
        load_replay(run_dir, ["mpc"])


def _scene_pixels(path: Path) -> np.ndarray:
    """Return the 3D scene's part of the screenshot (left of the GUI panel, below the notification), RGB."""
    img = np.asarray(Image.open(path).convert("RGB")).astype(int)
    h, w, _ = img.shape
    return img[int(0.25 * h): int(0.95 * h), int(0.25 * w): int(0.72 * w)]


def _colour_share(pixels: np.ndarray) -> float:
    """Return the share of saturated pixels (the grid is grey: colour is the robot or the human)."""
    return float(np.mean(pixels.max(axis=2) - pixels.min(axis=2) > 60))


def test_view_in_headless_chromium(replay, tmp_path):
    """The viewer in a real browser: its scene tree holds Pinocchio's links and the human's capsules, nothing
    is fetched from outside 127.0.0.1, and the screenshot shows coloured geometry, not a blank page."""
    try:
        find_chromium()
    except BrowserError as exc:
        pytest.fail(str(exc))
    from mpc_mass.viewer.server import Viewer

    port = _free_port()
    viewer = Viewer(replay, host="127.0.0.1", port=port)
    body = HumanBody.adult(height=replay.scenario.human.height_m)
    robot_nodes = sorted(f"/fixed/robot/{name}" for name in link_names(replay.robot))
    human_nodes = sorted(f"/fixed/human/{c.name}" for c in body.capsules)
    shot = tmp_path / "view.png"
    try:
        with Chromium(tmp_path, width=1280, height=800, timeout_s=60.0) as browser:
            blank = browser.screenshot(tmp_path / "blank.png")
            browser.goto(viewer.url)
            tree = browser.wait_for(SCENE_TREE_JS, lambda t: bool(t) and "/fixed/human" in t and len(
                t.get("/fixed/human", [])) == len(human_nodes), timeout_s=120.0)
            parts, _ = robot_parts(replay.robot)
            meshes = [f"/fixed/robot/{link}/{p.name}" for link, ps in parts.items() for p in ps]
            browser.wait_for(MOUNTED_JS, lambda m: bool(m) and set(meshes + human_nodes) <= set(m), timeout_s=120.0)
            # the meshes fade in over a few rendered frames: in software WebGL on a loaded machine that takes
            # longer, so wait for the rendered scene (up to 60 s), not for a fixed time
            for _ in range(60):
                browser.evaluate("new Promise(r => setTimeout(r, 1000))")
                browser.screenshot(shot)
                if _colour_share(_scene_pixels(shot)) > 0.002:
                    break
            requests, errors = list(browser.requests), list(browser.errors)
    finally:
        viewer.stop()
    print(f"screenshot: {shot}")
    assert sorted(tree["/fixed/robot"]) == robot_nodes
    assert sorted(tree["/fixed/human"]) == human_nodes
    local = (f"http://127.0.0.1:{port}", f"ws://127.0.0.1:{port}", "data:", "blob:")
    outside = [u[:120] for u in requests if not u.startswith(local)]
    assert requests and not outside, outside
    assert not errors, errors
    scene, empty = _scene_pixels(shot), _scene_pixels(blank)
    background = np.median(scene.reshape(-1, 3), axis=0)
    differs = np.mean(np.abs(scene - background).sum(axis=2) > 30)
    saturated = _colour_share(scene)
    assert empty.std() < 1.0  # the blank page is uniform
    assert differs > 0.01 and saturated > 0.002, (differs, saturated)


def test_animate_writes_a_gif_of_the_expected_frames_and_size(run_dir, tmp_path):
    """1 s at 4 frames/s of simulated time: frames at t = 0, .25, .5, .75 (the log ends at 0.999 s), 384x412 px
    (one scene: a 4.8 x 5.15 in figure at 80 dpi); the human walks, so the first and last frames differ."""
    out = tmp_path / "replay.gif"
    assert main(["animate", str(run_dir), "--out", str(out), "--fps", "4"]) == 0
    with Image.open(out) as im:
        assert (im.n_frames, im.size) == (4, (384, 412))
        im.seek(0)
        first = np.asarray(im.convert("RGB")).astype(int)
        im.seek(3)
        last = np.asarray(im.convert("RGB")).astype(int)
    assert np.abs(first - last).sum(axis=2).astype(bool).mean() > 0.001


def test_animate_mp4_frame_count(run_dir, tmp_path):
    """Twice real time at 4 frames/s: frames at t = 0, .5 → 2 frames in the mp4 (counted by ffmpeg)."""
    import imageio_ffmpeg  # in the dev and video extras
    out = tmp_path / "replay.mp4"
    assert main(["animate", str(run_dir), "--out", str(out), "--fps", "4", "--speed", "2"]) == 0
    assert imageio_ffmpeg.count_frames_and_secs(str(out))[0] == 2


def test_animate_refuses_an_unknown_suffix(run_dir, tmp_path, capsys):
    assert main(["animate", str(run_dir), "--out", str(tmp_path / "replay.avi")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err


def test_viewer_readouts_and_slider_follow_the_shown_frame(replay):
    """At frame k (25 frames/s) the slider reads k/25 s and the read-out shows the log's row at that time."""
    from mpc_mass.viewer.server import Viewer

    viewer = Viewer(replay, host="127.0.0.1", port=_free_port())
    try:
        log = replay.episodes[0].log
        for k in (0, 7, 24):
            viewer.show(k)
            row = int(round(k / 25.0 / 0.001))  # 1 kHz log rows
            assert viewer.slider.value == pytest.approx(k / 25.0)
            text = viewer.readouts["fixed"].content
            assert f"m_u: {log['m_u'][row]:.3f} kg" in text and f"d: {log['d'][row]:.3f} m" in text
            pose = viewer._handles["fixed"]["robot"]["link_7"].position
            np.testing.assert_allclose(pose, link_placements(replay.robot, replay.robot.q_from_angles(
                log["q"][row]))[-1, :3], atol=1e-9)
    finally:
        viewer.stop()


def test_a_moving_task_replays_its_robot_on_its_bench_at_the_path_start(tmp_path):
    """pick-place's arm stands on a 0.75 m bench (`base_position_m`): the replayed robot's EE at the logged q is the
    first waypoint (the episode starts there), to the logged pose error; the bare robot would be 0.75 m off."""
    from mpc_mass.episode.scenarios import get_scenario

    out = tmp_path / "pp"
    assert main(["compare", "--scenario", "pick-place", "--formulations", "fixed", "--duration", "0.01",
                 "--no-oracle", "--workers", "1", "--out", str(out)]) == 0
    replay = load_replay(out)
    scenario = get_scenario("pick-place")
    assert replay.scenario.base_position_m == scenario.base_position_m and replay.scenario.safety == scenario.safety
    robot, log = replay.robot, replay.episodes[0].log
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.q_from_angles(log["q"][0]))
    ee = data.oMf[robot.ee_frame_id].translation
    np.testing.assert_allclose(ee, scenario.task.waypoints[0].position_m, atol=1e-3)


FIVE = ("fixed", "nullspace_gradient", "mpc_rti", "mpc_fast", "oracle_tracking")  # more than MAX_SHOWN


@pytest.fixture(scope="module")
def run_five(run_dir, tmp_path_factory) -> Path:
    """The 1 s run with its `fixed` log copied under five formulations' names (the replay reads config and logs)."""
    import json
    import shutil

    out = tmp_path_factory.mktemp("five") / "run"
    (out / "logs").mkdir(parents=True)
    config = json.loads((run_dir / "config.json").read_text())
    entry = config["formulations"][0]
    config["formulations"] = [{**entry, "name": n} for n in FIVE]
    (out / "config.json").write_text(json.dumps(config))
    for n in FIVE:
        shutil.copy(run_dir / "logs" / "fixed.parquet", out / "logs" / f"{n}.parquet")
    return out


def test_animate_shows_the_first_four_of_five_in_a_grid_with_fitting_titles(run_five, tmp_path, monkeypatch,
                                                                              capsys):
    """Five logged, none named: the GIF draws the first four (2 x 2 scenes), says which one was left out, and has
    fps x duration / speed frames: 1 s (the log ends at 0.999 s) at the default 5 frames/s and 1x, frames at
    t = 0, .2, .4, .6, .8, 5 by hand; each scene's title fits its panel and meets no other title."""
    from mpc_mass.viewer import animate

    seen = {}

    def spy(replay, fps, speed):
        fig, update, n = animate.animation_figure.__wrapped__(replay, fps, speed)
        scenes = [ax for ax in fig.axes if ax.name == "3d"]
        renderer = fig.canvas.get_renderer()
        fig.canvas.draw()
        seen.update(names=[ax.get_title() for ax in scenes], fps=fps,
                    titles=[ax.title.get_window_extent(renderer) for ax in scenes],
                    panels=[ax.get_window_extent(renderer) for ax in scenes])
        return fig, update, n

    spy.__wrapped__ = animate.animation_figure
    monkeypatch.setattr(animate, "animation_figure", spy)
    out = tmp_path / "five.gif"
    assert main(["animate", str(run_five), "--out", str(out)]) == 0
    assert "left out: oracle_tracking" in capsys.readouterr().err
    assert seen["names"] == list(FIVE[:4])
    xs = sorted({round(b.x0) for b in seen["panels"]})
    ys = sorted({round(b.y0) for b in seen["panels"]})
    assert (len(xs), len(ys)) == (2, 2)  # a 2 x 2 grid
    for title, panel in zip(seen["titles"], seen["panels"]):
        assert panel.x0 - 1 <= title.x0 and title.x1 <= panel.x1 + 1
    boxes = seen["titles"]
    assert not [(i, j) for i in range(4) for j in range(i + 1, 4) if boxes[i].overlaps(boxes[j])]
    with Image.open(out) as im:
        assert im.n_frames == 5 == int(seen["fps"] * 0.999 / 1.0) + 1


def test_default_gif_of_a_20_s_run_stays_under_5_mb(run_five):
    """The GIF's largest frame (the first, drawn whole; later ones store only the rectangle that changed) times
    the frames of a 20 s run at the defaults (5 frames/s, 1x: 100) stays under 5 MB; the palette is one for all."""
    from mpc_mass.viewer.animate import DEFAULT_FPS, MAX_PANELS, animation_figure
    from mpc_mass.viewer.frames import GifWriter, figure_rgb, palette_of

    replay = load_replay(run_five, list(FIVE[:MAX_PANELS]))
    fig, update, n = animation_figure(replay, DEFAULT_FPS, 1.0)
    frames = []
    for k in range(n):
        update(k)
        frames.append(figure_rgb(fig))
    path = Path(replay.run_dir).parent / "size.gif"
    writer = GifWriter(path, DEFAULT_FPS, palette_of([frames[0], frames[-1]]))
    sizes, last = [], 0
    for rgb in frames:
        writer.add(rgb)
        writer._fp.flush()
        sizes.append(path.stat().st_size - last)
        last = path.stat().st_size
    writer.close()
    frames_20s = int(DEFAULT_FPS * 19.999) + 1
    assert frames_20s == 100
    assert max(sizes) == sizes[0] and max(sizes) * frames_20s <= 5_000_000, sizes
    with Image.open(path) as im:
        assert im.n_frames == n and im.info["duration"] == 200


def test_viewer_lays_out_four_of_five_in_a_grid_spaced_by_the_reach(run_five):
    """`view` without --formulation: four of the five in a 2 x 2 grid, neighbours 2 scene radii + a gap apart (the
    robot's reach and the human's path), so their names, above each scene's centre, are as far apart."""
    from mpc_mass.viewer.replay import select_formulations
    from mpc_mass.viewer.server import Viewer
    from mpc_mass.viewer.tracks import GAP_M, MAX_SHOWN, robot_reach, scene_radius

    shown, left_out = select_formulations(run_five, None, MAX_SHOWN)
    assert (shown, left_out) == (list(FIVE[:4]), ["oracle_tracking"])
    viewer = Viewer(load_replay(run_five, shown), host="127.0.0.1", port=_free_port())
    try:
        offsets = np.array([tr.offset for tr in viewer.tracks])
        labels = np.array([tr.offset + viewer.labels[tr.name] for tr in viewer.tracks])
        radius = scene_radius(viewer.replay.robot, viewer.tracks[0].human)
    finally:
        viewer.stop()
    assert radius >= robot_reach(viewer.replay.robot) > 0.5  # the lwr4plus reaches about 1.1 m
    assert len(np.unique(offsets[:, 0])) == 2 and len(np.unique(offsets[:, 1])) == 2
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(labels) for b in labels[i + 1:]]
    assert min(gaps) == pytest.approx(2 * radius + GAP_M)
