"""The clairvoyant bound against independent references: closed-loop episodes, the oracle, Pinocchio, a second run."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pinocchio as pin
import pyarrow.parquet as pq
import pytest

from mpc_mass.bounds.clairvoyant import ClairvoyantSettings, check_plan, clairvoyant_bound, true_directions
from mpc_mass.bounds.files import add_gaps_to_run, read_result, run_scenario, write_result
from mpc_mass.cli import main
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation, shipped_formulations
from mpc_mass.model.kinematics import frame_pose, pose_error
from mpc_mass.model.oracle import Oracle, scan_self_motion
from mpc_mass.model.reflected_mass import reflected_mass

DURATION_S, KNOT_DT = 1.2, 0.2  # 6 knots: a test-sized problem (the bound is measured at 20 s / 0.1 s)


@pytest.fixture(scope="module")
def episode(paper_circle, lwr4plus):
    """The seed's scenario for 1.2 s, its task pose, and the mean-m_u bound on 0.2 s knots."""
    scenario = paper_circle.with_overrides(duration_s=DURATION_S)
    target, q0 = scenario.task_and_start(lwr4plus)
    bound = clairvoyant_bound(scenario, lwr4plus, ClairvoyantSettings(knot_dt=KNOT_DT))
    return scenario, target, q0, bound


@pytest.fixture(scope="module")
def closed_loop(episode, lwr4plus):
    """The logs of the shipped `fixed` and `nullspace_gradient` formulations on the same episode."""
    scenario = episode[0]
    paths = {p.stem: p for p in shipped_formulations()}
    return {stem: run_episode(scenario, load_formulation(paths[stem]), SimSettings(progress=False), lwr4plus)
            for stem in ("fixed", "nullspace_gradient")}


def _at_knots(log, bound) -> np.ndarray:
    """Return a log's m_u_true at the bound's knots k >= 1 (the nearest tick, kg)."""
    idx = np.clip(np.searchsorted(log["t"], bound.t[1:] - 5e-4), 0, log.n - 1)
    return log["m_u_true"][idx]


@pytest.mark.slow
def test_bound_lies_between_the_oracle_and_the_closed_loop(episode, closed_loop, lwr4plus):
    """mean: instantaneous oracle <= clairvoyant <= fixed and nullspace_gradient, at the same knots."""
    scenario, target, q0, bound = episode
    assert bound.success, bound.status
    for log in closed_loop.values():
        assert bound.mean <= _at_knots(log, bound).mean() + 1e-9
    oracle = Oracle(lwr4plus, n_starts=6, seed=3)
    best = np.array([oracle.minimize(target, u, [q]).m_u
                     for u, q in zip(bound.u[1:], map(lwr4plus.q_from_angles, bound.theta[1:]))])
    assert np.all(np.isfinite(best))
    assert np.all(bound.m_u[1:] >= best - 1e-6)  # every knot's posture is on the manifold: never below its minimum
    assert bound.mean >= best.mean() - 1e-6


@pytest.mark.slow
def test_directions_are_the_closed_loop_true_directions(episode, closed_loop):
    """u_k: the log's u_true of the fixed episode (it holds the pose) at the knot times."""
    bound, log = episode[3], closed_loop["fixed"]
    for k in range(len(bound.t) - 1):
        tick = int(round(bound.t[k] / 1e-3))
        assert np.allclose(bound.u[k], log["u_true"][tick], atol=1e-6)


def test_plan_rechecked_with_pinocchio_at_the_knots(episode, lwr4plus):
    """Pose at every knot, joint and velocity limits, pin.rnea torques within the limits; start at rest at q0.

    The torque limits are also cut to 18 % (gravity at q0 takes 94 % of joint 2's) so that they bind in the
    transient (with the real ones the transient is velocity-limited, which the same checks see)."""
    scenario, target, q0, bound = episode
    weak = dataclasses.replace(lwr4plus, tau_max=0.18 * lwr4plus.tau_max)
    weak_bound = clairvoyant_bound(scenario, weak, ClairvoyantSettings(knot_dt=KNOT_DT))
    for robot, plan in ((lwr4plus, bound), (weak, weak_bound)):
        assert plan.success, plan.status
        model = robot.model
        data = model.createData()
        assert np.allclose(plan.theta[0], robot.angles(q0)) and np.allclose(plan.v[0], 0.0)
        for k in range(1, len(plan.t)):
            dp, dR = pose_error(frame_pose(robot, robot.q_from_angles(plan.theta[k])), target)
            assert dp < 1e-8 and dR < 1e-8
        assert np.all(plan.theta >= robot.q_min - 1e-8) and np.all(plan.theta <= robot.q_max + 1e-8)
        assert np.all(np.abs(plan.v) <= robot.v_max * (1 + 1e-8))
        tau = np.array([pin.rnea(model, data, robot.q_from_angles(plan.theta[k]), plan.v[k], plan.a[k])
                        for k in range(len(plan.t) - 1)])
        assert np.all(np.abs(tau) <= robot.tau_max * (1 + 1e-6))
        # the double integrator joins the knots: θ_{k+1} re-integrated from θ_k, v_k, a_k
        th = plan.theta[:-1] + plan.v[:-1] * KNOT_DT + 0.5 * plan.a * KNOT_DT**2
        assert np.allclose(th, plan.theta[1:], atol=1e-7)
    assert np.max(np.abs(bound.v) / lwr4plus.v_max) > 0.99  # the velocity limit binds in the transient
    assert np.max(np.abs(tau) / weak.tau_max) > 0.99  # and the cut torque limit binds too
    assert weak_bound.mean > bound.mean  # a weaker robot cannot do better
    check = check_plan(bound, lwr4plus, target, step_s=0.05, scenario=scenario)
    assert check.knot_pose_m < 1e-8 and check.knot_velocity_ratio <= 1 + 1e-8
    assert check.fine_pose_m >= check.knot_pose_m  # the finer grid contains the knots
    assert np.isfinite(check.m_u_fine_mean)


@pytest.mark.slow
def test_static_human_bound_reaches_the_lowest_reachable_posture(static_human_scenario, lwr4plus):
    """Human standing still: after the transient the plan sits at the lowest m_u of the self-motion manifold's
    branch through q0 (a continuation scan); the oracle's global minimum may lie on another branch, never higher."""
    scenario = static_human_scenario.with_overrides(duration_s=2.0)
    target, q0 = scenario.task_and_start(lwr4plus)
    bound = clairvoyant_bound(scenario, lwr4plus, ClairvoyantSettings(knot_dt=0.25))
    assert bound.success, bound.status
    u = true_directions(scenario, target, np.array([0.0]))[0]
    assert np.allclose(bound.u, u)  # one direction throughout
    branch = scan_self_motion(lwr4plus, q0, step=0.01)
    lowest = min(reflected_mass(lwr4plus, q, u) for q in branch)
    assert bound.m_u[-3:] == pytest.approx(np.full(3, lowest), rel=2e-5)
    assert np.all(bound.m_u[-3:] <= lowest + 1e-9)  # the continuous optimum is below every sample of the scan
    assert bound.m_u[1] > lowest * (1 + 1e-3)  # the first knot is still in the transient from q0
    best = Oracle(lwr4plus, n_starts=12, seed=0).minimize(target, u, [q0])
    assert best.success and best.m_u <= lowest + 1e-9


def test_max_objective_against_the_mean_objective(episode, lwr4plus):
    """Each optimum is best in its own objective: max-plan's max <= mean-plan's max, and the reverse for the mean."""
    scenario, _, _, mean_bound = episode
    max_bound = clairvoyant_bound(scenario, lwr4plus, ClairvoyantSettings(knot_dt=KNOT_DT, objective="max"))
    assert max_bound.success, max_bound.status
    assert max_bound.max <= mean_bound.max + 1e-6
    assert max_bound.mean >= mean_bound.mean - 1e-6


@pytest.mark.slow
def test_gap_columns_in_a_compare_run(tmp_path, episode):
    """`mpc-mass clairvoyant RUN_DIR` adds the gap to summary.csv, equal to a hand computation from the log."""
    out = tmp_path / "run"
    fixed = next(p for p in shipped_formulations() if p.stem == "fixed")
    assert main(["compare", "--formulations", str(fixed), "--duration", "0.5", "--no-oracle", "--out", str(out)]) == 0
    assert main(["clairvoyant", str(out), "--knot-dt", "0.125"]) == 0
    with open(out / "summary.csv", newline="") as fh:
        row = next(csv.DictReader(fh))
    bound = read_result(out / "clairvoyant.csv")
    assert len(bound.t) == 5 and bound.success
    table = pq.read_table(out / "logs" / "fixed.parquet", columns=["t", "m_u_true"])  # the log, read here
    t, m = (np.asarray(table.column(c)) for c in ("t", "m_u_true"))
    at = [m[np.argmin(np.abs(t - tk))] for tk in (0.125, 0.25, 0.375)] + [m[-1]]  # the last knot takes the last tick
    expected = 100 * (np.mean(at) - bound.mean) / bound.mean
    assert float(row["gap_to_clairvoyant_pct"]) == pytest.approx(expected, rel=1e-3)
    assert float(row["m_u_clairvoyant_mean"]) == pytest.approx(bound.mean, rel=1e-9)
    # the stored plan reads back as written
    _, _, _, mean_bound = episode
    folder = tmp_path / "again"
    write_result(folder, mean_bound, ClairvoyantSettings(knot_dt=KNOT_DT))
    again = read_result(folder / "clairvoyant.csv")
    assert np.allclose(again.theta, mean_bound.theta, atol=1e-10) and again.mean == mean_bound.mean


def test_bad_input_gets_clear_errors(paper_circle, lwr4plus, tmp_path):
    """Arm perception, a duration that is not whole knots, a folder without a run."""
    with pytest.raises(ValueError, match="perception"):
        clairvoyant_bound(dataclasses.replace(paper_circle, perception="arm", duration_s=1.0), lwr4plus)
    with pytest.raises(ValueError, match="whole number"):
        clairvoyant_bound(paper_circle.with_overrides(duration_s=1.05), lwr4plus, ClairvoyantSettings(knot_dt=0.1))
    with pytest.raises(ValueError, match="knot_dt"):
        ClairvoyantSettings(knot_dt=0.0)
    with pytest.raises(ValueError, match="config.json"):
        run_scenario(tmp_path)
    with pytest.raises(FileNotFoundError):
        add_gaps_to_run(tmp_path)
