"""Tests for mpc_mass.human.bvh: a hand-written BVH file, its forward kinematics by hand, the map, errors, a scenario.

The reference chain is written here with explicit rotation matrices (not the reader's, not scipy's): a joint's
world position is its parent's plus the parent's world rotation times its OFFSET, each joint's Euler angles applied
in its CHANNELS order; then the importer's declared transform p = Rz(yaw) (s A p_bvh - c) + (x, y, 0).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.human import (
    DEFAULT_JOINT_MAP,
    KEYPOINTS,
    REQUIRED_KEYPOINTS,
    HumanBody,
    RecordingError,
    body_at,
    make_motion,
    read_bvh,
)

# name, parent, OFFSET (cm, Y up, facing +Z, left +X), rotation channel order; None order: an End Site
JOINTS = [
    ("Hips", None, (0.0, 0.0, 0.0), "ZXY"),
    ("Spine", "Hips", (0.0, 12.0, -1.0), "ZXY"),
    ("Neck", "Spine", (0.0, 40.0, 0.0), "ZYX"),
    ("Head", "Neck", (0.0, 10.0, 2.0), "ZXY"),
    ("EndSiteHead", "Head", (0.0, 18.0, 0.0), None),
    ("LeftArm", "Spine", (18.0, 36.0, 0.0), "ZXY"),
    ("LeftForeArm", "LeftArm", (28.0, 0.0, 0.0), "ZXY"),
    ("LeftHand", "LeftForeArm", (25.0, 0.0, 0.0), "ZXY"),
    ("EndSiteLeftHand", "LeftHand", (8.0, 0.0, 0.0), None),
    ("RightArm", "Spine", (-18.0, 36.0, 0.0), "ZXY"),
    ("RightForeArm", "RightArm", (-28.0, 0.0, 0.0), "ZXY"),
    ("RightHand", "RightForeArm", (-25.0, 0.0, 0.0), "ZXY"),
    ("EndSiteRightHand", "RightHand", (-8.0, 0.0, 0.0), None),
    ("LeftUpLeg", "Hips", (9.0, -5.0, 0.0), "ZXY"),
    ("LeftLeg", "LeftUpLeg", (0.0, -42.0, 0.0), "ZXY"),
    ("LeftFoot", "LeftLeg", (0.0, -43.0, 0.0), "ZXY"),
    ("EndSiteLeftFoot", "LeftFoot", (0.0, -5.0, 12.0), None),
    ("RightUpLeg", "Hips", (-9.0, -5.0, 0.0), "ZXY"),
    ("RightLeg", "RightUpLeg", (0.0, -42.0, 0.0), "ZXY"),
    ("RightFoot", "RightLeg", (0.0, -43.0, 0.0), "ZXY"),
    ("EndSiteRightFoot", "RightFoot", (0.0, -5.0, 12.0), None),
]
ROTATED = [j[0] for j in JOINTS if j[3] is not None]
ROOT = np.array([[10.0, 95.0, -20.0], [12.0, 95.5, -15.0], [15.0, 96.0, -9.0]])  # Hips position per frame (cm)
ANGLES = np.zeros((3, len(ROTATED), 3))  # degrees, in each joint's channel order
ANGLES[1] = np.random.default_rng(3).uniform(-40.0, 40.0, (len(ROTATED), 3))
ANGLES[2] = np.random.default_rng(4).uniform(-60.0, 60.0, (len(ROTATED), 3))
FRAME_TIME = 0.04
BVH_TO_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # (x, y, z)_world = (z, x, y)_bvh
MAP = {"neck": ["Neck"], "head": ["Head", "EndSiteHead"], "left_shoulder": ["LeftArm"],
       "left_elbow": ["LeftForeArm"], "left_wrist": ["LeftHand"], "right_shoulder": ["RightArm"],
       "right_elbow": ["RightForeArm"], "right_wrist": ["RightHand"], "left_hip": ["LeftUpLeg"],
       "left_knee": ["LeftLeg"], "left_ankle": ["LeftFoot"], "right_hip": ["RightUpLeg"],
       "right_knee": ["RightLeg"], "right_ankle": ["RightFoot"]}


def _bvh_text(names: dict[str, str] | None = None, frame_time: float = FRAME_TIME) -> str:
    """Return the BVH file of JOINTS / ROOT / ANGLES (joint names renamed by `names`)."""
    rename = names or {}
    children: dict[str | None, list] = {}
    for j in JOINTS:
        children.setdefault(j[1], []).append(j)
    lines = ["HIERARCHY"]

    def block(j, depth):
        name, _, off, order = j
        pad = "\t" * depth
        if order is None:
            lines.extend([f"{pad}End Site", f"{pad}{{", f"{pad}\tOFFSET {off[0]} {off[1]} {off[2]}", f"{pad}}}"])
            return
        head = "ROOT" if j[1] is None else "JOINT"
        chans = " ".join(f"{a}rotation" for a in order)
        pos = "Xposition Yposition Zposition " if j[1] is None else ""
        lines.extend([f"{pad}{head} {rename.get(name, name)}", f"{pad}{{", f"{pad}\tOFFSET {off[0]} {off[1]} {off[2]}",
                      f"{pad}\tCHANNELS {6 if pos else 3} {pos}{chans}"])
        for c in children.get(name, []):
            block(c, depth + 1)
        lines.append(f"{pad}}}")

    block(JOINTS[0], 0)
    lines += ["MOTION", f"Frames: {len(ROOT)}", f"Frame Time: {frame_time}"]
    for f in range(len(ROOT)):
        lines.append(" ".join(repr(float(v)) for v in np.concatenate((ROOT[f], ANGLES[f].reshape(-1)))))
    return "\n".join(lines) + "\n"


def _write(tmp_path: Path, text: str, name: str = "walk.bvh") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _rot(axis: str, deg: float) -> np.ndarray:
    """Return the rotation matrix about x, y or z by `deg` degrees, written out."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]), "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _fk(frame: int) -> dict[str, np.ndarray]:
    """Return every node's position (cm, file axes) at `frame`: the chain by hand."""
    pos, rot = {}, {}
    for name, parent, off, order in JOINTS:  # parents come first in JOINTS
        if parent is None:
            pos[name] = ROOT[frame].copy()
            base = np.eye(3)
        else:
            pos[name] = pos[parent] + rot[parent] @ np.array(off)
            base = rot[parent]
        if order is not None:
            a = ANGLES[frame, ROTATED.index(name)]
            rot[name] = base @ _rot(order[0], a[0]) @ _rot(order[1], a[1]) @ _rot(order[2], a[2])
    return pos


def _expected(frame: int, scale=0.01, x=0.0, y=0.0, yaw=0.0, center=True, first=0) -> dict[str, np.ndarray]:
    """Return each mapped keypoint's world position (m) by the declared transform of the hand FK (centred on frame
    `first`'s mid-hip point)."""
    def world(f):
        nodes = _fk(f)
        return {k: scale * BVH_TO_WORLD @ np.mean([nodes[n] for n in v], axis=0) for k, v in MAP.items()}

    c = np.zeros(3)
    if center:
        w0 = world(first)
        c[:2] = 0.5 * (w0["left_hip"] + w0["right_hip"])[:2]
    rz = _rot("Z", math.degrees(yaw))
    return {k: rz @ (v - c) + np.array([x, y, 0.0]) for k, v in world(frame).items()}


def _rise_error(rec, height_m: float) -> float:
    """Return (the first frame's head height above its mean ankle) / (`HumanBody.adult(height_m)`'s) − 1."""
    rest = HumanBody.adult(height_m).skeleton.rest_keypoints
    k = {n: i for i, n in enumerate(rec.keypoint_names)}
    rise = rec.keypoints[0, k["head"], 2] - 0.5 * (rec.keypoints[0, k["left_ankle"], 2]
                                                   + rec.keypoints[0, k["right_ankle"], 2])
    return rise / (rest[KEYPOINTS.index("head"), 2] - rest[KEYPOINTS.index("left_ankle"), 2]) - 1.0


def test_imported_keypoints_are_the_joints_world_positions_by_hand(tmp_path):
    path = _write(tmp_path, _bvh_text())
    rec = read_bvh(path, units="cm", x=1.2, y=-0.4, yaw=0.5)
    assert rec.kind == "keypoints" and set(rec.keypoint_names) == set(REQUIRED_KEYPOINTS)
    np.testing.assert_allclose(rec.t, [0.0, FRAME_TIME, 2 * FRAME_TIME], rtol=0, atol=1e-15)
    for f in range(3):
        want = _expected(f, x=1.2, y=-0.4, yaw=0.5)
        for k, name in enumerate(rec.keypoint_names):
            np.testing.assert_allclose(rec.keypoints[f, k], want[name], atol=1e-9, rtol=0, err_msg=f"{name} {f}")
    # the first frame's mid-hip point is placed at (x, y), on the file's floor height
    hips = 0.5 * (rec.keypoints[0, rec.keypoint_names.index("left_hip")]
                  + rec.keypoints[0, rec.keypoint_names.index("right_hip")])
    np.testing.assert_allclose(hips[:2], (1.2, -0.4), atol=1e-12)
    assert hips[2] == pytest.approx(0.90)  # Hips at 95 cm, hip joints 5 cm below


def test_first_frame_drops_a_leading_rest_frame_and_recentres_on_the_first_kept_one(tmp_path):
    """Frame 0 of the hand-made file has no rotation (a reference pose, like CMU's); `first_frame = 1` keeps
    frames 1 and 2 at t = 0 and one frame time, centred on frame 1's mid-hip point, and a scenario takes the key."""
    path = _write(tmp_path, _bvh_text())
    rec = read_bvh(path, units="cm", x=0.3, yaw=-0.7, first_frame=1)
    np.testing.assert_allclose(rec.t, [0.0, FRAME_TIME], rtol=0, atol=1e-15)
    for kept, f in enumerate((1, 2)):
        want = _expected(f, x=0.3, yaw=-0.7, first=1)
        for k, name in enumerate(rec.keypoint_names):
            np.testing.assert_allclose(rec.keypoints[kept, k], want[name], atol=1e-9, rtol=0, err_msg=f"{name} {f}")
    scaled = read_bvh(path, height_m=1.6, first_frame=2)  # the height scale from the first kept frame
    assert _rise_error(scaled, 1.6) == pytest.approx(0.0, abs=1e-12)
    motion = make_motion("recorded", path=path, units="cm", first_frame=1)
    np.testing.assert_allclose(motion.keypoints, read_bvh(path, units="cm", first_frame=1).keypoints, atol=0)
    for bad, pattern in ((3, r"key 'first_frame': 3 is not below the file's 3 frame"),
                         (-1, r"key 'first_frame': expected an integer >= 0"),
                         (1.0, r"key 'first_frame': expected an integer >= 0"),
                         (True, r"key 'first_frame': expected an integer >= 0")):
        with pytest.raises(RecordingError, match=pattern):
            read_bvh(path, first_frame=bad)


def test_the_rest_pose_by_hand_faces_world_x_with_the_left_on_y(tmp_path):
    rec = read_bvh(_write(tmp_path, _bvh_text()), units="m", center=False)
    k = {n: i for i, n in enumerate(rec.keypoint_names)}
    # frame 0: no rotation; left ankle = Hips + (9, -5, 0) + (0, -42, 0) + (0, -43, 0) = (19, 5, -20) in the file
    np.testing.assert_allclose(rec.keypoints[0, k["left_ankle"]], (-20.0, 19.0, 5.0), atol=1e-12)
    # head: the middle of Head (10, 95+12+40+10, -20+(-1)+2) and its End Site 18 above
    np.testing.assert_allclose(rec.keypoints[0, k["head"]], (-19.0, 10.0, 166.0), atol=1e-12)
    assert rec.pose(0.0)[2] == pytest.approx(0.0, abs=1e-12)  # an actor facing +Z faces world +x: yaw 0
    turned = read_bvh(_write(tmp_path, _bvh_text()), yaw=math.pi / 2)
    assert turned.pose(0.0)[2] == pytest.approx(math.pi / 2, abs=1e-12)
    flat = read_bvh(_write(tmp_path, _bvh_text()), up="z", units="m", center=False)  # A = I
    np.testing.assert_allclose(flat.keypoints[0, k["left_ankle"]], (19.0, 5.0, -20.0), atol=1e-12)


def test_the_default_map_is_cmu_style_and_an_override_map_replaces_entries(tmp_path):
    assert {k: list(v) for k, v in DEFAULT_JOINT_MAP.items()} == MAP
    assert set(DEFAULT_JOINT_MAP) == set(REQUIRED_KEYPOINTS)
    renamed = {"LeftUpLeg": "L_Thigh", "Neck": "Neck1"}
    path = _write(tmp_path, _bvh_text(renamed))
    with pytest.raises(RecordingError, match=r"walk\.bvh: key 'joint_map\.neck': no joint 'Neck'.*"
                                             r"the default map.*the file's joints: Hips, Spine, Neck1"):
        read_bvh(path)
    with pytest.raises(RecordingError, match=r"key 'joint_map\.left_hip': no joint 'LeftUpLeg'"):
        read_bvh(path, joint_map={"neck": "Neck1"})
    rec = read_bvh(path, joint_map={"left_hip": "L_Thigh", "neck": ["Neck1"], "left_hand": ["EndSiteLeftHand"],
                                    "pelvis": ["L_Thigh", "RightUpLeg"]})
    assert {"left_hand", "pelvis"} <= set(rec.keypoint_names)
    k = {n: i for i, n in enumerate(rec.keypoint_names)}
    want = _expected(2)
    np.testing.assert_allclose(rec.keypoints[2, k["left_hip"]], want["left_hip"], atol=1e-9)
    np.testing.assert_allclose(rec.keypoints[2, k["pelvis"]], 0.5 * (want["left_hip"] + want["right_hip"]), atol=1e-9)
    # a namespaced skeleton (e.g. mixamorig:LeftArm) matches the default names by their tail
    prefixed = _write(tmp_path, _bvh_text({j[0]: f"mixamorig:{j[0]}" for j in JOINTS if j[3]}), "ns.bvh")
    np.testing.assert_allclose(read_bvh(prefixed).keypoints, read_bvh(path, joint_map={
        "left_hip": "L_Thigh", "neck": "Neck1"}).keypoints, atol=1e-12)


def test_height_scaling_and_the_frame_time_from_the_file(tmp_path):
    rec = read_bvh(_write(tmp_path, _bvh_text(frame_time=0.0083333)), height_m=1.6)
    assert _rise_error(rec, 1.6) == pytest.approx(0.0, abs=1e-12)
    assert rec.t[1] == pytest.approx(1 / 120, rel=1e-12)  # 0.0083333: 120 Hz truncated, read as 1/120 s
    assert read_bvh(_write(tmp_path, _bvh_text(frame_time=0.05), "b.bvh")).t[2] == pytest.approx(0.1, rel=1e-12)


@pytest.mark.parametrize(
    "edit, options, pattern",
    [
        (lambda s: s, {"units": "furlong"}, r"key 'units': unknown unit 'furlong'; valid choices: 'm', 'cm'"),
        (lambda s: s, {"units": -1.0}, r"key 'units': expected one of .* or a number > 0"),
        (lambda s: s, {"up": "x"}, r"key 'up': unknown up axis 'x'; valid choices: 'y', 'z'"),
        (lambda s: s, {"joint_map": {"nose": "Head"}}, r"key 'joint_map\.nose': unknown keypoint 'nose'; valid"),
        (lambda s: s, {"joint_map": {"head": []}}, r"key 'joint_map\.head': expected a joint name"),
        (lambda s: s, {"yaw": float("nan")}, r"key 'yaw': expected a finite number"),
        (lambda s: s, {"height_m": 0.0}, r"key 'height_m': expected a finite number > 0"),
        (lambda s: "hello\n", {}, r"walk\.bvh: cannot read as BVH \(No ROOT"),
        (lambda s: s.replace("Frames: 3", "Frames: 4"), {}, r"cannot read as BVH \(BVH declares 4 frames"),
        (lambda s: s.rsplit(" ", 1)[0] + "\n", {}, r"cannot read as BVH \(.*columns"),
        (lambda s: s.replace("Xrotation", "Wrotation", 1), {}, r"cannot read as BVH .*Wrotation"),
    ],
)
def test_bad_files_and_options_name_the_file_and_key(tmp_path, edit, options, pattern):
    path = _write(tmp_path, edit(_bvh_text()))
    with pytest.raises(RecordingError, match=pattern):
        read_bvh(path, **options)


def test_missing_files_and_options_on_other_formats(tmp_path):
    with pytest.raises(RecordingError, match=r"nowhere\.bvh: cannot open"):
        read_bvh(tmp_path / "nowhere.bvh")
    with pytest.raises(ValueError, match=r"motion 'recorded' has no parameter\(s\) scale; its parameters: path, "
                                         r"joint_map, units, height_m, up, x, y, yaw, center, first_frame"):
        make_motion("recorded", path=tmp_path / "a.bvh", scale=2.0)
    with pytest.raises(RecordingError, match=r"a\.npz: key\(s\) 'units' apply to \.bvh recordings only"):
        make_motion("recorded", path=tmp_path / "a.npz", units="cm")
    path = _write(tmp_path, _bvh_text())
    assert make_motion("recorded", path=path, units="m").keypoints.shape == (3, len(REQUIRED_KEYPOINTS), 3)


def _scenario_text(params: str) -> str:
    text = Path(__file__).resolve().parents[1].joinpath("scenarios", "paper-circle.toml").read_text()
    head = text[: text.index("[human]")]
    return head + f'[human]\nmotion = "recorded"\n[human.params]\npath = "walk.bvh"\n{params}\n'


def test_a_scenario_names_a_bvh_person_and_a_short_episode_runs(tmp_path):
    from mpc_mass.episode.scenarios import ScenarioError, load_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import load_formulation
    from mpc_mass.human import perceive

    _write(tmp_path, _bvh_text())
    bad = tmp_path / "bad.toml"
    bad.write_text(_scenario_text('units = "furlong"'))
    with pytest.raises(ScenarioError, match=r"bad\.toml: human\.params: .*walk\.bvh: key 'units': unknown unit"):
        load_scenario(bad)
    good = tmp_path / "bvh.toml"
    good.write_text(_scenario_text('units = "cm"\nx = 0.9\ny = 0.3\nyaw = 3.0\n'
                                   'joint_map = { head = ["Head", "EndSiteHead"] }'))
    scenario = load_scenario(good)
    assert scenario.human.params["path"] == str(tmp_path / "walk.bvh")
    scenario = dataclasses.replace(scenario, duration_s=0.05)
    log = run_episode(scenario, load_formulation("fixed"), SimSettings(progress=False))
    motion = read_bvh(tmp_path / "walk.bvh", x=0.9, y=0.3, yaw=3.0)
    assert motion.articulated
    # the logged distance at the first tick is the one to the BVH person's posed capsules
    from mpc_mass import load_robot
    from mpc_mass.model.kinematics import frame_pose

    robot = load_robot("lwr4plus")
    ee = frame_pose(robot, robot.q_from_angles(log["q"][0])).translation
    body = HumanBody.adult(scenario.human.height_m)
    assert log["d"][0] == pytest.approx(perceive(body_at(body, motion, 0.0), ee).d, abs=1e-9)
    assert np.all(np.isfinite(log["d"]))


RECORDED = Path(__file__).resolve().parents[1] / "studies" / "recorded"


@pytest.mark.parametrize("clip", ["07_01", "02_02"])
def test_the_recorded_studies_clips_match_their_checksums_start_at_rest_and_outrun_the_laws_person(clip):
    """studies/recorded/README.md's clips (not committed: skipped without them): their sha256 is the README's, their
    frame 0 is a reference pose of whole-degree angles from which every keypoint jumps to frame 1 (why the
    scenarios set `first_frame = 1`): the largest keypoint step 0 → 1 is many times the one 1 → 2; once imported
    as the scenarios do, the person's capsule ends move faster than the law's bound on the person
    (`human_speed_max_m_s`) while the clip plays (docs/scenarios.md), and stand still after it; on the side pass
    every placement's walker ends beyond the bench's end."""
    import hashlib
    import re

    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.human.posing import body_and_velocities

    path = RECORDED / "clips" / f"{clip}.bvh"
    if not path.is_file():
        pytest.skip(f"{path} is not here (studies/recorded/README.md says where to get it)")
    digest = re.search(rf"([0-9a-f]{{64}})  clips/{clip}\.bvh", (RECORDED / "README.md").read_text()).group(1)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest
    lines = path.read_text().splitlines()
    frames = int(next(ln for ln in lines if ln.startswith("Frames:")).split()[1])
    first = np.array([float(v) for v in lines[lines.index("MOTION") + 3].split()])
    assert np.all(first[3:] == np.round(first[3:])) and np.mean(first[3:] == 0) > 0.8  # rotations after the position
    scenario = get_scenario(RECORDED / f"pick-place-pfl-cmu{clip}.toml")
    assert scenario.human.params["first_frame"] == 1
    raw = read_bvh(path, **{**{k: v for k, v in scenario.human.params.items() if k != "path"}, "first_frame": 0})
    steps = np.linalg.norm(np.diff(raw.keypoints[:3], axis=0), axis=-1).max(axis=1)  # m per frame
    assert steps[0] > 10 * steps[1] and steps[0] * 120 > 20.0  # m/s at 120 Hz: tens of metres per second
    motion = make_motion(scenario.human.motion, **scenario.human.params)
    assert motion.t[-1] == pytest.approx((frames - 2) / 120, rel=1e-12) and motion.t[-1] < 3.0  # 120 Hz, frame 0 gone
    body = HumanBody.adult(scenario.human.height_m)
    playing = max(np.linalg.norm(body_and_velocities(body, motion, t)[1], axis=-1).max()
                  for t in np.arange(0.1, motion.t[-1], 0.05))  # m/s, the fastest capsule end
    assert playing > scenario.safety.resolved("path").human_speed_max_m_s
    assert np.abs(body_and_velocities(body, motion, motion.t[-1] + 1.0)[1]).max() == 0.0
    side = get_scenario(RECORDED / f"side-pass-pfl-cmu{clip}.toml")
    walk = make_motion(side.human.motion, **side.human.params)
    k = list(walk.keypoint_names)
    hips = 0.5 * (walk.keypoints[:, k.index("left_hip")] + walk.keypoints[:, k.index("right_hip")])
    dx, dy = hips[-1, :2] - hips[0, :2]  # the walk at the declared yaw
    turn = max(abs(a - side.human.params["yaw"]) for a in side.human.random["yaw"].args)  # the draws' largest turn
    lowest_start = side.human.random["y"].args[0]
    bench_end = max(s.center_m[1] + s.half_extents_m[1] for s in side.surfaces)
    assert lowest_start + dy * math.cos(turn) - abs(dx) * math.sin(turn) > bench_end + 1.0  # least end y
