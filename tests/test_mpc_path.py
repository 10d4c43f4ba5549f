"""The MPC on a path (`mpc_path.toml`): the target predicted knot by knot (`PathProgress.preview`, against a hand
calculation of the semi-implicit ramp) and the plan's states on it (Pinocchio's forward kinematics)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.path import PathProgress, PathState, segments_of
from mpc_mass.episode.scenarios import PathTask, Waypoint, get_scenario
from mpc_mass.episode.simulate import Episode, SimSettings
from mpc_mass.formulations import formulations_dir, load_formulation


def _task(length: float, cycles: int = 1) -> PathTask:
    return PathTask(waypoints=(Waypoint((0.5, 0.0, 0.6), (180.0, 0.0, 0.0)),
                               Waypoint((0.5, length, 0.6), (180.0, 0.0, 0.0))),
                    peak_speed_m_s=0.5, accel_limit_m_s2=2.0, cycles=cycles, mode="back_and_forth")


def test_preview_from_rest_is_the_semi_implicit_ramp_by_hand():
    """From rest on a 2 m segment, steps of 0.05 s at 2 m/s² up to 0.5 m/s: speeds 0.1 k (k <= 5) then 0.5, so
    s_k = 0.0025 k (k + 1) up to k = 5 (0.075 m), then 0.025 m per step."""
    preview = PathProgress(_task(2.0), 1e-3).preview(PathState(), 0.05, 10)
    assert len(preview) == 11
    by_hand = [0.0025 * k * (k + 1) if k <= 5 else 0.075 + 0.025 * (k - 5) for k in range(11)]
    start = np.array([0.5, 0.0, 0.6])
    for (placement, tangent), s in zip(preview, by_hand):
        np.testing.assert_allclose(placement.translation, start + [0.0, s, 0.0], atol=1e-12)
        np.testing.assert_allclose(tangent[:3], [0.0, 1.0, 0.0], atol=1e-12)


def test_preview_stops_at_the_waypoint_and_comes_back_on_the_reverse_segment():
    """A 0.1 m back-and-forth: the prediction reaches the end at rest, then runs back with the reversed tangent; it
    never leaves the segment, and once every cycle is done it stays at the last placement."""
    task = _task(0.1)
    seg = segments_of(task)[0]
    preview = PathProgress(task, 1e-3).preview(PathState(), 0.05, 40)
    ys = np.array([p.translation[1] for p, _ in preview])
    assert np.all((ys >= -1e-12) & (ys <= 0.1 + 1e-12))
    turn = int(np.argmax(ys))
    assert ys[turn] == pytest.approx(0.1, abs=1e-12)  # the segment's end is reached, not passed
    assert preview[turn + 1][1][1] == pytest.approx(-1.0) and preview[0][1][1] == pytest.approx(1.0)
    assert ys[-1] == pytest.approx(0.0, abs=1e-12) and np.allclose(preview[-1][0].homogeneous,
                                                                    preview[-2][0].homogeneous)
    assert np.allclose(seg.start.translation, preview[-1][0].translation)


@pytest.mark.slow
def test_the_plan_runs_along_the_predicted_target():
    """pick-place, 1 s: every plan's states (knots 1..N) put the end-effector within 4 mm of the target predicted
    for that knot (one Gauss-Newton step per interval toward the next knot's pose, exact to first order; the target
    moves up to 35 mm per interval, and the tuned, light velocity weight lets the self-motion move fast: 3.3 mm
    measured), with no failed solve; the shared QP keeps the path."""
    f = load_formulation(formulations_dir() / "mpc_path.toml")
    assert f.tasks == ("path",) and f.settings.direction == "motion"
    episode = Episode(get_scenario("pick-place").with_overrides(duration_s=1.0), f, SimSettings(progress=False))
    generator, calls = episode.generator, []
    step = generator.make_step
    generator.make_step = lambda obs: calls.append((obs, step(obs))) or calls[-1][1]
    log = episode.run()
    robot = episode.robot
    data = robot.model.createData()
    errors, moved = [], []
    for obs, reference in calls[5:]:
        knots = generator.knot_targets(obs)
        moved.append(np.linalg.norm(knots[-1][0].translation - knots[0][0].translation))
        for k in range(1, len(knots)):
            pin.framesForwardKinematics(robot.model, data, robot.q_from_angles(reference.plan.theta[k]))
            errors.append(np.linalg.norm(data.oMf[robot.ee_frame_id].translation - knots[k][0].translation))
    assert len(calls) == 100 and generator.failures == 0
    assert max(moved) > 0.2  # the horizon's target really moves
    assert max(errors) < 4e-3
    assert np.nanmax(log["pos_err_mm"]) < 2.0


@pytest.mark.slow
def test_solves_stopped_at_the_iteration_cap_are_counted_and_were_unconverged():
    """pick-place, 1 s: the solves that end at max_iter are `mpc_iteration_caps` (the summary's counter), and one of
    them solved again from the same inputs with a 50-times larger cap needs more than max_iter iterations to meet
    tol, i.e. the cap did bind; the capped plan's first half equals that converged one's."""
    import dataclasses

    from mpc_mass.ocp.dense_sqp import DenseSQP

    f = load_formulation(formulations_dir() / "mpc_path.toml")
    episode = Episode(get_scenario("pick-place").with_overrides(duration_s=1.0), f, SimSettings(progress=False))
    generator = episode.generator
    solver, results = generator.solver, []
    solve = solver.solve
    solver.solve = lambda *a: results.append((a, solve(*a))) or results[-1][1]
    log = episode.run()
    capped = [(a, r) for a, r in results if r.success and r.iterations == f.settings.solver.max_iter
              and r.step > f.settings.solver.tol]
    assert log.counters["mpc_iteration_caps"] == len(capped) > 0
    assert np.all(log["gen_mpc_step"][log["gen_ran"]] == [r.step for _, r in results])
    args, r = max(capped, key=lambda c: c[1].step)
    longer = DenseSQP(solver.ocp, dataclasses.replace(solver.settings, max_iter=50 * solver.settings.max_iter),
                      q_start=generator.context.q0).solve(*args)
    assert longer.status == "Solve_Succeeded" and longer.iterations > f.settings.solver.max_iter
    # replanned every 10 ms, the plan is applied over its first knot interval (50 ms): the first half of the capped
    # plan is the converged one (1e-14 rad measured, rotor inertia on); its tail, 0.5-1 s ahead, is not (0.26 rad)
    deviation = np.max(np.abs(longer.theta - r.theta), axis=1)
    assert np.max(deviation[: len(deviation) // 2]) < 1e-6
