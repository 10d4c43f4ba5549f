"""Path tasks: the tangent ξ against finite differences, the trapezoid's time by hand, the start posture."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.path import PathProgress, PathState, Segment, segments_of
from mpc_mass.episode.scenarios import PathTask, ScenarioError, Waypoint, get_scenario

DT = 1e-3


def _task(length: float, speed: float, accel: float, cycles: int = 1, mode: str = "back_and_forth") -> PathTask:
    return PathTask(waypoints=(Waypoint((0.5, 0.0, 0.6), (180.0, 0.0, 0.0)),
                               Waypoint((0.5, length, 0.6), (180.0, 20.0, 90.0))),
                    peak_speed_m_s=speed, accel_limit_m_s2=accel, cycles=cycles, mode=mode)


def test_tangent_is_the_derivative_of_the_placement_along_s():
    seg = segments_of(_task(0.3, 0.5, 2.0))[0]
    h = 1e-6
    for s in (0.0 + 2 * h, 0.1, 0.2, 0.3 - 2 * h):
        a, b = seg.placement(s - h), seg.placement(s + h)
        dp = (b.translation - a.translation) / (2 * h)
        w = pin.log3(b.rotation @ a.rotation.T) / (2 * h)  # world angular rate
        np.testing.assert_allclose(np.concatenate([dp, w]), seg.tangent, atol=1e-6)


def test_segment_ends_on_the_waypoints_and_orientation_is_the_geodesic():
    task = _task(0.3, 0.5, 2.0)
    seg = segments_of(task)[0]
    end = seg.placement(seg.length)
    assert np.allclose(end.homogeneous, task.waypoints[1].placement().homogeneous, atol=1e-12)
    # halfway the rotation is half of the relative rotation's angle, about the same axis
    half = seg.placement(seg.length / 2)
    rel_full = pin.log3(seg.start.rotation.T @ end.rotation)
    rel_half = pin.log3(seg.start.rotation.T @ half.rotation)
    np.testing.assert_allclose(rel_half, rel_full / 2, atol=1e-12)


def _run(progress: PathProgress, state: PathState = PathState(), max_ticks: int = 100000) -> tuple[int, list]:
    """Return the ticks until the first segment ends and the speeds, uncapped."""
    speeds = [state.sdot]
    for k in range(1, max_ticks):
        sdot = progress.next_speed(state)
        state = progress.advance(state, sdot, k * DT)
        speeds.append(state.sdot)
        if state.index >= 1:
            return k, speeds
    raise AssertionError("the segment never ended")


@pytest.mark.parametrize("length, speed, accel", [(0.6, 0.5, 2.0), (0.6, 0.7, 3.0), (0.1, 1.0, 2.0)])
def test_trapezoid_time_and_acceleration_by_hand(length, speed, accel):
    progress = PathProgress(_task(length, speed, accel), DT)
    ticks, speeds = _run(progress)
    if length >= speed**2 / accel:  # trapezoid: L/v + v/a
        expected = length / speed + speed / accel
    else:  # triangle: 2 sqrt(L/a)
        expected = 2.0 * math.sqrt(length / accel)
    assert abs(ticks * DT - expected) <= 3 * DT
    steps = np.diff(speeds[:-1])  # the last step is the stop at the end of the segment, from at most a dt
    assert np.all(np.abs(steps) <= accel * DT * (1 + 1e-9))
    assert max(speeds) <= speed + 1e-12
    assert speeds[-2] <= 2 * accel * DT * (1 + 1e-9)  # it arrives at rest: the last stop from at most 2 a dt


def test_cycles_and_modes_give_the_segment_counts_and_total_length():
    bf = PathProgress(_task(0.3, 0.5, 2.0, cycles=3), DT)
    assert bf.n_segments == 6 and bf.total_length == pytest.approx(1.8)
    three = PathTask(waypoints=(Waypoint((0.5, 0.0, 0.6)), Waypoint((0.5, 0.3, 0.6)), Waypoint((0.5, 0.3, 0.2))),
                     peak_speed_m_s=0.5, accel_limit_m_s2=2.0, cycles=1, mode="loop")
    loop = PathProgress(three, DT)
    assert loop.n_segments == 3 and loop.total_length == pytest.approx(0.3 + 0.4 + 0.5)


def test_a_cap_below_the_speed_is_obeyed_and_counted_when_it_brakes_harder():
    progress = PathProgress(_task(0.6, 0.5, 2.0), DT)
    state = PathState(0, 0.2, 0.5)
    assert progress.next_speed(state, cap=0.3) == pytest.approx(0.3)
    later = progress.advance(state, 0.3, DT)
    assert later.hard_brakes == 1 and later.s == pytest.approx(0.2 + 0.3 * DT)


def test_a_segment_needs_two_positions():
    with pytest.raises(ValueError, match="distinct waypoint positions"):
        Segment.between(pin.SE3.Identity(), pin.SE3.Identity())


def test_unreachable_first_waypoint_names_the_scenario(tmp_path):
    text = """
robot = "lwr4plus"
[task]
kind = "path"
peak_speed_m_s = 0.2
accel_limit_m_s2 = 1.0
[[task.waypoints]]
position_m = [2.5, 0.0, 0.6]
[[task.waypoints]]
position_m = [2.5, 0.3, 0.6]
[human]
motion = "circle"
"""
    path = tmp_path / "far.toml"
    path.write_text(text)
    scenario = get_scenario(path)
    with pytest.raises(ScenarioError, match=r"scenario 'far'.*task.waypoints\[0\].*not reachable"):
        scenario.task_and_start(scenario.load_robot())


def test_the_start_posture_reaches_the_first_waypoint():
    scenario = get_scenario("pick-place")
    robot = scenario.load_robot()
    target, q0 = scenario.task_and_start(robot)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q0)
    assert np.allclose(data.oMf[robot.ee_frame_id].homogeneous, target.homogeneous, atol=1e-9)
    np.testing.assert_allclose(target.translation, scenario.task.waypoints[0].position_m)
