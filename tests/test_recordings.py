"""Tests for mpc_mass.human.recordings: npz/csv round trips, sampling, and errors naming the key or line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from human_reference import DATA

from mpc_mass.human import REQUIRED_KEYPOINTS, HumanBody, Recorded, RecordingError, perceive_points, save_recording


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_recorded_poses_follow_the_spline_through_three_frames(tmp_path, suffix):
    t = [0.0, 1.0, 3.0]
    pose = [[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [3.0, 2.0, -0.5]]
    rec = Recorded.from_file(save_recording(tmp_path / f"poses{suffix}", t, pose=pose))
    assert rec.kind == "pose"
    np.testing.assert_array_equal(rec.poses, pose)  # exact round trip
    # three frames, not-a-knot ends: one parabola per coordinate through them, by hand
    # x = t; y = -2/3 t^2 + 8/3 t; yaw = -1/3 t^2 + 5/6 t
    assert rec.pose(0.5) == pytest.approx((0.5, 7 / 6, 1 / 3), abs=1e-12)
    assert rec.pose(2.0) == pytest.approx((2.0, 8 / 3, 1 / 3), abs=1e-12)
    assert rec.velocity(0.5) == pytest.approx((1.0, 2.0), abs=1e-12)
    assert rec.velocity(2.0) == pytest.approx((1.0, 0.0), abs=1e-12)
    assert rec.yaw_rate(0.5) == pytest.approx(0.5, abs=1e-12)
    assert rec.pose(-1.0) == pytest.approx((0.0, 0.0, 0.0)) and rec.pose(9.0) == pytest.approx((3.0, 2.0, -0.5))
    assert rec.velocity(9.0) == (0.0, 0.0) and rec.velocity(-1.0) == (0.0, 0.0) and rec.yaw_rate(9.0) == 0.0


def test_recorded_yaw_turns_the_short_way():
    rec = Recorded(t=[0.0, 1.0], poses=[[0, 0, 3.0], [0, 0, -3.0]])
    assert abs(rec.pose(0.5)[2]) == pytest.approx(math.pi)
    assert rec.pose(0.25)[2] == pytest.approx(3.0 + 0.25 * (2 * math.pi - 6.0))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_recorded_keypoints(tmp_path, suffix):
    others = [n for n in REQUIRED_KEYPOINTS if n not in ("left_hip", "right_hip", "head")]
    names = ["left_hip", "right_hip", "head"] + others
    # person at (1.0, 0.5) facing -x (yaw pi): their left (+y body) is world -y; the other keypoints at the waist
    kp0 = [[1.0, 0.4, 0.9], [1.0, 0.6, 0.9], [1.0, 0.5, 1.7]] + [[1.0, 0.5, 1.0]] * len(others)
    kp1 = [[2.0, 0.4, 0.9], [2.0, 0.6, 0.9], [2.0, 0.5, 1.7]] + [[2.0, 0.5, 1.0]] * len(others)
    path = save_recording(tmp_path / f"kp{suffix}", [0.0, 2.0], keypoints=[kp0, kp1], keypoint_names=names)
    rec = Recorded.from_file(path)
    assert rec.kind == "keypoints" and rec.keypoint_names == tuple(names)
    x, y, yaw = rec.pose(1.0)
    assert (x, y, abs(yaw)) == pytest.approx((1.5, 0.5, math.pi))
    np.testing.assert_allclose(rec.keypoints_at(1.0)[2], (1.5, 0.5, 1.7))
    assert rec.velocity(1.0) == pytest.approx((0.5, 0.0))


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_recorded_point_cloud_holds_frames_and_drives_perceive_points(tmp_path, suffix):
    frames = [
        [[1.0, 0.0, 1.0], [1.2, 0.1, 1.3]],
        [[0.8, 0.0, 1.0], [0.9, -0.1, 1.1], [0.6, 0.0, 0.4]],
        [[2.0, 2.0, 1.0]],
    ]
    rec = Recorded.from_file(save_recording(tmp_path / f"cloud{suffix}", [0.0, 0.1, 0.2], points=frames))
    assert rec.kind == "points" and list(rec.counts) == [2, 3, 1]
    np.testing.assert_array_equal(rec.points_at(0.15), frames[1])
    np.testing.assert_array_equal(rec.points_at(0.1), frames[1])  # at or before t
    np.testing.assert_array_equal(rec.points_at(0.0999), frames[0])
    np.testing.assert_array_equal(rec.points_at(-1.0), frames[0])
    np.testing.assert_array_equal(rec.points_at(5.0), frames[2])
    assert rec.pose(0.15)[:2] == pytest.approx((np.mean([0.8, 0.9, 0.6]), np.mean([0.0, -0.1, 0.0])))
    # nearest point of frame 1 to the end effector (0, 0, 1): (0.8, 0, 1), 0.8 m along +x
    p = perceive_points(rec.points_at(0.15), np.array([0.0, 0.0, 1.0]))
    assert (p.d, p.region, p.theta) == (pytest.approx(0.8), "unknown", pytest.approx(math.pi / 2))
    np.testing.assert_allclose(p.human_point, (0.8, 0.0, 1.0))
    np.testing.assert_allclose(p.u, (1.0, 0.0, 0.0))
    # against a robot capsule lying along z at the origin, radius 0.1: the low point (0.6, 0, 0.4) wins
    p = perceive_points(rec.points_at(0.15), [("link1", (0, 0, 0), (0, 0, 0.5), 0.1)])
    assert p.robot_link == "link1" and p.d == pytest.approx(0.5)
    np.testing.assert_allclose(p.robot_point, (0.1, 0.0, 0.4))
    # with a body placed there, the region is that of the nearest body capsule
    body = HumanBody.adult().in_world((1.0, 0.0, math.pi))
    assert perceive_points(rec.points_at(0.15), np.array([0.0, 0.0, 1.0]), body).region == "pelvis"


def test_example_files_in_tests_data():
    poses = Recorded.from_file(DATA / "human_poses.csv")
    assert poses.pose(0.5)[:2] == pytest.approx((1.35, 0.15))
    cloud = Recorded.from_file(DATA / "human_cloud.csv")
    assert list(cloud.counts) == [2, 3] and cloud.points_at(0.7).shape == (3, 3)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("t,x,yaw\n0,1,0\n", r"line 1: missing column\(s\) 'y' for a pose file"),
        ("t,x,y,yaw\n0,1,0,0\n1,1,0,0\n0.5,1,0,0\n", r"line 4: t=0.5 after t=1.0 on line 3"),
        ("t,x,y,yaw\n0,1,0,0\n1,1,0,0\n1,1,0,0\n", r"line 4: .*strictly increasing"),
        ("t,x,y,yaw\n0,1,0,0\n1,nan,0,0\n", r"line 3, column 'x': non-finite value 'nan'"),
        ("t,x,y,yaw\n0,1,0,0\n1,abc,0,0\n", r"line 3, column 'x': cannot parse 'abc'"),
        ("t,x,y,yaw\n0,1,0,0\n1,1,0\n", r"line 3: expected 4 fields"),
        ("# comment\nt,x,y,z\n0,1,0,0\n0,1,1,0\n-1,1,0,0\n", r"line 5: t=-1.0 after t=0.0 on line 4 \(point rows"),
        ("t,a_x,a_y\n0,1,0\n", r"line 1: missing column\(s\) 'a_z' for a keypoints file"),
        ("time,x,y\n0,1,0\n", r"line 1: missing column\(s\) 't', 'yaw or z'"),
        ("t,x,y,yaw\n", r"no data rows"),
    ],
)
def test_bad_csv_files_name_the_line(tmp_path, text, pattern):
    path = _write(tmp_path / "bad.csv", text)
    with pytest.raises(RecordingError, match=pattern) as err:
        Recorded.from_file(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize(
    "arrays, pattern",
    [
        ({"pose": np.zeros((2, 3))}, r"missing key 't'"),
        ({"t": [0.0, 1.0]}, r"missing key 'pose'"),
        ({"t": [0.0, 1.0], "pose": np.zeros((2, 2))}, r"key 'pose' has shape \(2, 2\), expected \(2, 3\)"),
        ({"t": [0.0, 1.0, 0.5], "pose": np.zeros((3, 3))}, r"key 't' must be strictly increasing: t\[2\]=0.5"),
        (
            {"t": [0.0, 1.0], "pose": [[0, 0, 0], [0, np.inf, 0]]},
            r"key 'pose' has a non-finite value inf at index \(1, 1\)",
        ),
        ({"t": [0.0, np.nan], "pose": np.zeros((2, 3))}, r"key 't' has a non-finite value nan"),
        (
            {"t": [0.0, 1.0], "points": np.zeros((3, 3)), "counts": [1, 1]},
            r"key 'counts' must be >= 1 per frame and sum",
        ),
        ({"t": [0.0, 1.0], "points": np.zeros((3, 3))}, r"missing key 'counts'"),
        ({"t": [0.0, 1.0], "points": np.zeros((3, 2)), "counts": [1, 2]}, r"key 'points' has shape \(3, 2\)"),
        ({"t": [0.0], "keypoints": np.zeros((1, 2, 3)), "keypoint_names": ["a"]}, r"key 'keypoint_names' must hold 2"),
    ],
)
def test_bad_npz_files_name_the_key(tmp_path, arrays, pattern):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(RecordingError, match=pattern) as err:
        Recorded.from_file(path)
    assert str(path) in str(err.value)


def test_unknown_recording_suffix(tmp_path):
    with pytest.raises(RecordingError, match="use .npz or .csv"):
        Recorded.from_file(tmp_path / "x.json")
