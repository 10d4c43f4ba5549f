"""The whole-arm power-and-force-limiting bound (`mpc_mass.bounds.arm_bound`) against an independent recompute.

On pick-place-pfl cut to a hand-made two-waypoint path (0.15 m toward the person and back): per sample, every robot
body (the tool sphere, every link capsule) against every human capsule at t = 0 by coal, each witness point's
Jacobian and m_R (rotor inertia on) by Pinocchio, the joints following the path at the pseudo-inverse's velocity,
the region's contact speed by hand (the bench by a sampled ray), and ṡ ≤ min v_c / β over the closing pairs. The leg
away from the person closes on no region with the tool, so it must stay uncapped wherever no body closes.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from safety_reference import coal_pairs, contact_speed, point_jacobian, ray_hits_box

from mpc_mass.bounds.arm_bound import ArmContact, arm_bound_legs, arm_bound_times
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.kinematics import solve_ik
from mpc_mass.model.link_capsules import LinkCapsules


@pytest.fixture(scope="module")
def short_pfl(short_leg):
    """pick-place-pfl cut to one 0.15 m leg toward the person (one cycle back and forth)."""
    return short_leg("pick-place-pfl")


def _independent_limits(scenario, q_start, samples: int) -> list[np.ndarray]:
    """Per leg, the ṡ bound per sample (inf: no pair closes), recomputed with coal and Pinocchio."""
    from mpc_mass.human import HumanBody, body_at, make_motion

    robot = scenario.load_robot()
    model, data = robot.model, robot.model.createData()
    geometry = LinkCapsules(robot)
    frames = (robot.ee_frame_id,) + tuple(model.getFrameId(s.joint) for s in geometry.segments)
    caps = body_at(HumanBody.adult(height=scenario.human.height_m),
                   make_motion(scenario.human.motion, **scenario.human.params), 0.0)
    boxes = [(np.subtract(s.center_m, s.half_extents_m), np.add(s.center_m, s.half_extents_m))
             for s in scenario.surfaces]
    radius = scenario.safety.tool_radius_m
    a, b = (np.array(w.position_m) for w in scenario.task.waypoints)
    rot = scenario.task.waypoints[0].placement().rotation
    q, out = np.array(q_start, dtype=float), []
    for p0, p1 in ((a, b), (b, a)):
        tangent = (p1 - p0) / np.linalg.norm(p1 - p0)
        limits = np.full(samples, np.inf)
        for i, f in enumerate(np.linspace(0.0, 1.0, samples)):
            q = solve_ik(robot, pin.SE3(rot, p0 + f * (p1 - p0)), q, tol=1e-10, max_iter=200)
            J = pin.computeFrameJacobian(model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
            qdot = np.linalg.pinv(J) @ np.concatenate([tangent, np.zeros(3)])
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            tool = data.oMf[robot.ee_frame_id].translation[None, :].copy()
            links = geometry.capsules(data)
            robot_caps = CapsuleSet(("tool",) + links.names, ("robot",) * len(frames), np.vstack([tool, links.p0]),
                                    np.vstack([tool, links.p1]), np.concatenate([[radius], links.radius]),
                                    (None,) * len(frames))
            for k, j, _, p_robot, p_human in coal_pairs(robot_caps, caps):
                u = (p_human - p_robot) / np.linalg.norm(p_human - p_robot)
                w = u @ point_jacobian(model, data, frames[k], p_robot)
                beta = float(w @ qdot)
                if beta <= 1e-12 or np.linalg.norm(w) < 1e-9:
                    continue
                m_r = 1.0 / (w @ np.linalg.solve(M, w))
                region = caps.back_regions[j] if caps.back_regions[j] is not None and u @ caps.forward > 0 \
                    else caps.regions[j]
                clamped = any(ray_hits_box(p_human, u, 2.0 * caps.radius[j], lo, hi) for lo, hi in boxes)
                limits[i] = min(limits[i], contact_speed(region, clamped, m_r)[2] / beta)
        out.append(limits)
    return out


def test_the_whole_arm_bound_matches_an_independent_recompute_and_leaves_receding_samples_uncapped(short_pfl):
    _, q0 = short_pfl.task_and_start(short_pfl.load_robot())
    legs = arm_bound_legs(short_pfl, q0, samples=11, postures=None)
    reference = _independent_limits(short_pfl, q0, samples=11)
    for (_, branch, best), ref in zip(legs, reference):
        assert np.array_equal(np.isinf(branch), np.isinf(ref))
        np.testing.assert_allclose(branch[np.isfinite(ref)], ref[np.isfinite(ref)], rtol=1e-4)
        np.testing.assert_array_equal(best, branch)  # postures=None: the per-sample best is the branch
    toward, away = reference
    assert np.all(np.isfinite(toward[1:]))  # not vacuous: toward the person every sample is capped
    # every capped sample is below the nominal speed on the way there (the face binds at about 0.27 m/s)
    assert np.all(toward[1:] < short_pfl.task.peak_speed_m_s)
    assert np.sum(np.isinf(away)) >= 1  # the receding leg is left uncapped where no body closes


def test_the_bound_time_by_hand_and_the_per_sample_best_is_at_least_the_branch(short_pfl):
    """`arm_bound_times` against the trapezoid passes written here; the per-sample best over the self-motion is
    never slower than the branch, sample by sample, and so in time."""
    task = short_pfl.task
    _, q0 = short_pfl.task_and_start(short_pfl.load_robot())
    legs = arm_bound_legs(short_pfl, q0, samples=11, postures=5)
    total = 0.0
    for ds, branch, best in legs:
        assert np.all(best >= branch)
        v = np.minimum(branch, task.peak_speed_m_s)
        v[0] = v[-1] = 0.0
        for i in range(1, len(v)):
            v[i] = min(v[i], math.sqrt(v[i - 1] ** 2 + 2 * task.accel_limit_m_s2 * ds))
        for i in range(len(v) - 2, -1, -1):
            v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * task.accel_limit_m_s2 * ds))
        total += float(np.sum(2.0 * ds / (v[1:] + v[:-1])))
    times = arm_bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)
    assert times["branch_s"] == pytest.approx(total, rel=1e-12)
    assert times["best_s"] <= times["branch_s"]


def test_iso_constant_uses_one_mass_for_every_pair(short_pfl):
    """With ISO's constant model every closing pair's m_R is M/2 + m_L (7.21 kg for the LWR 4+ and 1 kg)."""
    contact = ArmContact.of(short_pfl, robot_mass="iso_constant")
    _, q0 = short_pfl.task_and_start(contact.robot)
    a, b = (np.array(w.position_m) for w in short_pfl.task.waypoints)
    pairs, _ = contact.pairs(q0, np.concatenate([(b - a) / np.linalg.norm(b - a), np.zeros(3)]))
    assert np.allclose(pairs.m_robot, contact.context.iso_mass_kg)
    assert contact.context.iso_mass_kg == pytest.approx(7.21, abs=0.005)


def test_arm_bound_on_a_hold_scenario_names_the_file_and_the_key(capsys):
    from mpc_mass.cli import main

    code = main(["arm-bound", "paper-circle"])
    err = capsys.readouterr().err
    assert code != 0
    assert "paper-circle.toml" in err and "task.kind = 'path'" in err and "'hold'" in err, err


@pytest.mark.slow
def test_pfls_fixed_best_is_also_the_best_scanned_posture_of_the_whole_arm_bound():
    """On pick-place-pfl the stored `fixed_best` posture (the chest scan's answer on pick-place) is also the best of
    the scan's postures under the whole-arm bound, so the baseline is the best constant posture of the law that
    binds (recomputed here from the curve, independently of the scan's `auto` choice)."""
    from mpc_mass.bounds.posture_scan import POSTURES, self_motion, spread

    scenario = get_scenario("pick-place-pfl")
    contact = ArmContact.of(scenario)
    task = scenario.task
    target, q0 = scenario.task_and_start(contact.robot)
    q_best = scenario.task_and_start(contact.robot, start="fixed_best")[1]
    curve, closed = self_motion(contact.robot, target, q0)

    def branch_time(q):
        try:
            legs = arm_bound_legs(scenario, q, samples=41, postures=None, contact=contact)
        except ValueError:
            return math.inf
        return arm_bound_times(legs, task.cycles, task.peak_speed_m_s, task.accel_limit_m_s2)["branch_s"]

    best = branch_time(q_best)
    others = [branch_time(q) for q in list(curve[spread(curve, contact.robot, POSTURES, closed)]) + [q0]]
    assert np.isfinite(best) and best <= min(others) + 1e-9
