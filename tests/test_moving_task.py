"""Closed-loop moving tasks with a point-cloud person: the safety layer is on, speed-limits and counts.

(The closed-loop recomputation of the layer's pairs against coal and Pinocchio is `test_safety_law`.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mpc_mass.episode.metrics import summarize
from mpc_mass.episode.path import PathState
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.episode.simulate import run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.human import HumanBody
from mpc_mass.safety.iso15066 import body_regions

H = 1e-5  # s, central-difference step of the human's end points


def _walking_cloud(scenario, duration_s: float, speed: float, frame_s: float = 0.01):
    """A point cloud of the scenario's own person (`HumanBody.adult` at the scenario's stand-and-reach spot, arms
    down), 5 points on each capsule's surface facing the robot base, walking rigidly toward the base at `speed`
    m/s and arriving at the scenario's spot at the end: (t (T,), frames (T, N, 3))."""
    p = scenario.human.params
    body = HumanBody.adult(height=scenario.human.height_m)
    toward = -np.array([p["x"], p["y"]]) / np.hypot(p["x"], p["y"])  # horizontal unit vector to the base
    yaw = float(np.arctan2(toward[1], toward[0]))
    t = np.arange(0.0, duration_s + 1e-9, frame_s)
    frames = []
    for tk in t:
        xy = np.array([p["x"], p["y"]]) - speed * (duration_s - tk) * toward
        caps = body.in_world((xy[0], xy[1], yaw))
        s = np.linspace(0.0, 1.0, 5)[:, None, None]
        axis = caps.p0[None] + s * (caps.p1 - caps.p0)[None]  # (5, K, 3)
        surface = axis + caps.radius[None, :, None] * np.array([toward[0], toward[1], 0.0])
        frames.append(surface.reshape(-1, 3))
    return t, np.array(frames)


@pytest.mark.slow
def test_a_recorded_point_cloud_is_speed_limited_and_within_its_limits(tmp_path):
    # the scenario's person as a point cloud walking toward the robot base at 0.3 m/s and ending 0.5 m from the
    # scenario's spot, into the arm's reach: every cloud point is a candidate contact of every robot body
    from mpc_mass.episode.simulate import Episode
    from mpc_mass.human import save_recording

    base = get_scenario("pick-place")
    duration = 3.0
    near = dataclasses.replace(base, human=dataclasses.replace(base.human, params={
        **base.human.params, "x": base.human.params["x"] - 0.4, "y": base.human.params["y"] - 0.3}))
    t_frames, frames = _walking_cloud(near, duration, 0.3)
    path = save_recording(tmp_path / "cloud.npz", t_frames, points=list(frames))
    scenario = dataclasses.replace(base, duration_s=duration,
                                   human=dataclasses.replace(base.human, motion="recorded", params={"path": str(path)},
                                                             random={}))
    episode = Episode(scenario, load_formulation("fixed"))
    data = episode.robot.model.createData()
    sensed = episode.sense(0.0, episode.q0, np.zeros(episode.robot.nv), data)
    safe = episode.safe(sensed, PathState())
    assert len(safe.pairs.d) == frames.shape[1] * 8 and set(safe.pairs.region) <= set(body_regions())
    assert safe.rows is not None and math.isfinite(safe.cap)
    log = run_episode(scenario, load_formulation("fixed"))
    row = summarize(log, scenario.load_robot(), formulation="fixed", scenario=scenario.name, definition="khatib",
                    seed=0)
    assert row["speed_limited_fraction"] > 0.0  # the layer is on for a point cloud and binds
    assert row["min_distance_m"] < 0.0  # the cloud walks into the arm: contacts are counted, and whose they are
    assert 0 <= row["contact_violations_person"] <= row["contact_violations"] == int(np.sum(log["contact_violation"]))
