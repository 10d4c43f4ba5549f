"""What the documentation says in words about the committed runs holds in their files: the orderings of the paper
run (`paper/figures/compare/summary.csv`), the moving runs (`paper/figures/moving*/summary.csv`), the latency study
and the pick-place sweep (`paper/results.md`, `paper/sweeps/pick_place/`), the benchmarks (`paper/bench.json`), and
the moving runs came from the current formulation and scenario files. The numbers themselves are checked where the
pages quote them (tests/test_docs.py); no test here reads a page."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.formulations import Formulation, load_formulation
from mpc_mass.paper import docs
from mpc_mass.paper.docs import MOVING_TARGET_PCT
from mpc_mass.paper.moving import OTHER_SCENARIOS
from mpc_mass.paper.results import parse_results_json

ROOT = Path(__file__).resolve().parents[1]
RUNS = {"pick-place": ROOT / "paper" / "figures" / "moving"} | {
    name: ROOT / "paper" / "figures" / f"moving-{name}" for name in OTHER_SCENARIOS}
HOLD_MPCS = ("mpc", "mpc_rti", "mpc_fatrop", "mpc_rti_fast", "mpc_fast")


def _rows(folder: Path) -> list[dict]:
    with open(folder / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def moving_rows(scenario: str) -> list[dict]:
    return _rows(RUNS[scenario])


def paper_rows() -> dict[str, dict]:
    return {r["formulation"]: r for r in _rows(ROOT / "paper" / "figures" / "compare")}


def _f(rows: dict[str, dict], key: str) -> dict[str, float]:
    return {k: float(v[key]) for k, v in rows.items()}


def bench() -> dict:
    return json.loads((ROOT / "paper" / "bench.json").read_text())


# --- the paper run (docs/formulations.md, README) -------------------------------------------------------------------

def test_the_paper_run_is_every_shipped_hold_formulation():
    from mpc_mass.formulations import shipped_formulations

    hold = {f.name for f in map(load_formulation, shipped_formulations()) if f.applies_to("hold")}
    assert set(paper_rows()) == hold


def test_with_rotor_inertia_every_mpc_is_near_the_oracle_and_ipopts_solves_succeed():
    """Every hold MPC is within 2 % of the oracle on average, below the seed's gradient's gap; `mpc` (IPOPT, 50
    iterations, ρ_q at m_u's minima) fails on none of its calls here and is started cold where its shifted plan was
    off (`mpc_cold_starts`: the second solve, before the first plan took effect)."""
    rows = paper_rows()
    gap = _f(rows, "oracle_gap_mean_pct")
    for n in HOLD_MPCS:
        assert gap[n] < 2.0 and gap[n] < gap["nullspace_gradient"], n
    assert float(rows["mpc"]["failed_calls_pct"]) == 0.0 and int(rows["mpc"]["mpc_failures"]) == 0
    assert int(rows["mpc"]["mpc_cold_starts"]) >= 1


def test_the_freshest_plan_has_the_lowest_maximum_of_the_full_mpcs():
    """SQP-RTI (the highest rate and shortest latency of the full-OCP MPCs) has the lowest max m_u of them and the
    seed's gradient a higher one; the normalised gradient has the lowest mean m_u of the run."""
    rows = paper_rows()
    m_max, mean = _f(rows, "m_u_max"), _f(rows, "m_u_mean")
    assert min(("mpc", "mpc_rti", "mpc_fatrop"), key=m_max.get) == "mpc_rti"
    assert m_max["nullspace_gradient"] > m_max["mpc_rti"]
    assert min(mean, key=mean.get) == "nullspace_gradient_motion"
    f = {n: load_formulation(n) for n in ("mpc", "mpc_rti", "mpc_fatrop")}
    assert f["mpc_rti"].rate_hz > max(f["mpc"].rate_hz, f["mpc_fatrop"].rate_hz)
    assert f["mpc_rti"].latency_s < min(f["mpc"].latency_s, f["mpc_fatrop"].latency_s)


def test_no_hold_formulation_passes_a_joint_limit_and_the_rigid_reproduction_brackets_the_seed():
    """The joint range guarded as a joint that can still stop: no hold formulation leaves it; the seed's two
    formulations without rotor inertia (`compare-rigid/`) span the seed's fixed band, far below the rotor-on masses."""
    rows = paper_rows()
    assert all(int(float(r["joint_limit_violations"])) == 0 for r in rows.values())
    rigid = {r["formulation"]: r for r in _rows(ROOT / "paper" / "figures" / "compare-rigid")}
    assert float(rigid["fixed"]["m_u_min"]) < 2.6 and float(rigid["fixed"]["m_u_max"]) > 4.3
    assert float(rows["fixed"]["m_u_min"]) > float(rigid["fixed"]["m_u_max"])


# --- the moving runs (docs/scenarios.md) ----------------------------------------------------------------------------

@pytest.mark.parametrize("scenario", list(RUNS))
def test_the_committed_moving_run_used_the_current_files(scenario):
    rows = moving_rows(scenario)
    assert len(rows) >= 4
    config = json.loads((RUNS[scenario] / "config.json").read_text())
    assert config["scenario"]["name"] == scenario
    shipped = get_scenario(scenario)
    assert config["scenario"]["duration_s"] == shipped.duration_s and config["seed"] == shipped.seed
    for recorded in config["formulations"]:
        formulation = load_formulation(recorded["name"])
        current = json.loads(json.dumps(formulation.as_dict(), default=str))
        # a setting added since at the default that reproduces the earlier episodes (`ID_NEUTRAL_DEFAULT`, the one
        # the sweep ids leave out) does not make the run stale
        _drop_neutral_defaults(formulation.settings, current["settings"])
        _drop_neutral_defaults(formulation.settings, recorded["settings"])
        assert current == recorded, recorded["name"]


def _drop_neutral_defaults(settings, as_dict: dict) -> None:
    """Remove from `as_dict` (JSON of `settings`) the fields marked `ID_NEUTRAL_DEFAULT` that hold their default."""
    import dataclasses

    from mpc_mass.posture import ID_NEUTRAL_DEFAULT

    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        if dataclasses.is_dataclass(value) and isinstance(as_dict.get(f.name), dict):
            _drop_neutral_defaults(value, as_dict[f.name])
        elif f.metadata.get(ID_NEUTRAL_DEFAULT) and value == f.default and f.name in as_dict:
            if json.loads(json.dumps(f.default)) == as_dict[f.name]:
                del as_dict[f.name]


BASELINES = ("fixed", "fixed_best", "iso_constant")
FAST_RECONFIGURING = ("nullspace_gradient_motion", "nullspace_gradient_tuned", "oracle_tracking",
                      "nullspace_gradient_binding")
PFL_ONLY = "pick-place-pfl"  # power and force limiting alone: no stop credit, the limit binds
SIDE_PASS = "side-pass-pfl"  # the same law, a pass in front of the person, the tool's yaw free
SSM_RUNS = [name for name in RUNS if name not in (PFL_ONLY, SIDE_PASS)]


@pytest.mark.parametrize("scenario", SSM_RUNS)
def test_under_the_whole_arm_law_no_baseline_is_slowed_and_no_run_touches_above_the_limit(scenario):
    rows = {r["formulation"]: r for r in moving_rows(scenario)}
    assert set(BASELINES) <= set(rows)
    for name in BASELINES:
        assert float(rows[name]["speed_limited_fraction"]) == 0.0 and int(float(rows[name]["ssm_violations"])) == 0
    assert all(int(float(r["contact_violations"])) == 0 for r in rows.values())


@pytest.mark.parametrize("scenario", SSM_RUNS)
def test_no_minimiser_beats_the_best_constant_posture_and_the_fast_ones_break_the_ssm_law(scenario):
    """Every minimiser's task time is at least `fixed_best`'s; the four that reconfigure fastest are slower and
    close on the person faster than the speed-and-separation law allows on some ticks."""
    rows = {r["formulation"]: r for r in moving_rows(scenario)}
    t = _f(rows, "task_time_s")
    assert min(t[n] for n in t if n not in BASELINES) >= t["fixed_best"] - 1e-9
    for name in FAST_RECONFIGURING:
        assert t[name] > t["fixed_best"] and int(float(rows[name]["ssm_violations"])) > 0, name


def test_under_pfl_alone_the_limit_binds_and_the_bounds_lie_below_every_run():
    """pick-place-pfl (no stop credit): the baselines are cut on more than half the ticks and finish seconds after the
    nominal profile; no run touches the person above its limit; ISO's constant mass, below the arm's real one, runs
    faster and breaks the law it claims when scored with the reflected mass. The whole-arm bound, recomputed here with
    fewer self-motion postures (a slower bound than the committed one), lies below every run that keeps the law:
    `fixed_best`'s branch below `fixed_best`, the per-sample best below every formulation, ISO's below
    `iso_constant`."""
    from mpc_mass.bounds.arm_bound import scenario_arm_bound

    rows = {r["formulation"]: r for r in moving_rows(PFL_ONLY)}
    t = _f(rows, "task_time_s")
    for name in ("fixed", "fixed_best"):
        assert float(rows[name]["speed_limited_fraction"]) > 0.5 and t[name] > 9.0, name
        assert str(rows[name]["task_unfinished"]) == "False"
    assert all(int(float(r["contact_violations"])) == 0 for r in rows.values())
    assert t["iso_constant"] < t["fixed_best"] and int(float(rows["iso_constant"]["ssm_violations"])) > 1000
    bound = scenario_arm_bound(get_scenario(PFL_ONLY), samples=41, postures=5)
    assert bound["fixed_best_s"] <= t["fixed_best"]
    assert bound["iso_constant_s"] <= t["iso_constant"]
    assert all(bound["best_s"] <= t[n] for n in t if n != "iso_constant")
    assert bound["best_s"] > 0.9 * t["fixed_best"]  # and it is close: the face binds, μ stays near m_H


def test_on_the_side_pass_a_constant_posture_buys_most_and_the_bounds_lie_below_every_run():
    """side-pass-pfl (no stop credit, the yaw free): the MPCs and oracle_tracking, which hold the 6-D pose, did not
    run; `fixed_best` (the whole-arm scan's posture) is more than 5 % faster than the start posture held; no run
    touches the person above its limit; the fastest law-keeping minimiser gains under 2 % over `fixed_best`; the
    whole-arm bound, recomputed here with fewer self-motion postures, lies below every run that keeps the law, and
    ISO's below `iso_constant`, which breaks the law when scored with the reflected mass."""
    from mpc_mass.bounds.arm_bound import scenario_arm_bound

    rows = {r["formulation"]: r for r in moving_rows(SIDE_PASS)}
    assert not {"mpc_path", "mpc_progress", "oracle_tracking"} & set(rows) and set(BASELINES) <= set(rows)
    t = _f(rows, "task_time_s")
    assert all(str(r["task_unfinished"]) == "False" for r in rows.values())
    assert all(int(float(r["contact_violations"])) == 0 for r in rows.values())
    assert t["fixed_best"] < 0.95 * t["fixed"]
    keeping = [n for n in t if n not in BASELINES and int(float(rows[n]["ssm_violations"])) == 0]
    assert keeping and min(t[n] for n in keeping) > 0.98 * t["fixed_best"]
    assert int(float(rows["iso_constant"]["ssm_violations"])) > 1000
    bound = scenario_arm_bound(get_scenario(SIDE_PASS), samples=41, postures=5)
    assert bound["fixed_best_s"] <= t["fixed_best"] and bound["iso_constant_s"] <= t["iso_constant"]
    assert all(bound["best_s"] <= t[n] for n in t if n != "iso_constant")
    assert bound["start_s"] > bound["fixed_best_s"] + 0.2  # the start posture is a poor constant one


def test_planned_progress_buys_no_time():
    """`mpc_progress` against `mpc_path` (the same MPC without planned progress) on pick-place: the same task time to
    10 ms and the same mean mass to 0.02 kg."""
    rows = {r["formulation"]: r for r in moving_rows("pick-place")}
    t, m = _f(rows, "task_time_s"), _f(rows, "m_u_mean")
    assert abs(t["mpc_progress"] - t["mpc_path"]) < 0.01 and abs(m["mpc_progress"] - m["mpc_path"]) < 0.02


def test_the_path_mpcs_stop_most_solves_at_their_iteration_cap():
    for scenario in (name for name in RUNS if name != SIDE_PASS):  # the side pass frees the yaw: no MPC runs
        rows = {r["formulation"]: r for r in moving_rows(scenario)}
        path, progress = rows["mpc_path"], rows["mpc_progress"]
        calls = int(float(path["generator_calls"]))
        assert calls == int(float(progress["generator_calls"]))
        for r in (path, progress):
            assert calls / 2 < int(float(r["mpc_iteration_caps"])) < calls


@pytest.mark.slow
def test_the_diagnosis_of_mpc_path_on_the_panda():
    """`fixed`'s branch comes close to a singular posture (the smallest singular value of the end-effector Jacobian,
    by Pinocchio on the logged q, falls below a quarter of its start); with hard velocity and acceleration rows and the
    weights before tuning, mpc_path fails most solves of the first 2.02 s (a 2.02 s episode; every one before the
    rotor inertia), with the soft rows of its file none, and none of the first 2.02 s' plans needs a slack."""
    import dataclasses

    import pinocchio as pin

    from mpc_mass.episode.scenarios import build_robot
    from mpc_mass.episode.simulate import run_episode

    panda = {r["formulation"]: r for r in moving_rows("pick-place-panda")}
    scenario = get_scenario("pick-place-panda")
    short = dataclasses.replace(scenario, duration_s=2.02)
    soft = load_formulation("mpc_path")
    assert soft.settings.solver.soft_kinematics > 0 and int(float(panda["mpc_path"]["mpc_failures"])) == 0

    def variant(**ocp) -> Formulation:
        """mpc_path with hard kinematic rows and these OCP weights."""
        st = soft.settings
        return dataclasses.replace(soft, settings=dataclasses.replace(
            st, solver=dataclasses.replace(st.solver, soft_kinematics=0.0), ocp=dataclasses.replace(st.ocp, **ocp)))

    untuned = variant(w_velocity=0.1, w_acceleration=1e-4)  # the file's weights before its tuning
    for formulation, failing in ((untuned, True), (soft, False)):
        log = run_episode(short, formulation)
        calls = int(np.sum(np.asarray(log.columns["gen_ran"])))
        failures = log.counters["mpc_failures"]
        assert calls == 202 and (failures > calls / 2 if failing else failures == 0)
    ran = np.asarray(log.columns["gen_ran"]).astype(bool)
    for key in ("gen_mpc_velocity_slack", "gen_mpc_acceleration_slack"):
        assert np.max(np.asarray(log.columns[key])[ran]) <= 1e-7
    assert int(float(panda["mpc_path"]["generator_calls"])) == 900
    fixed = run_episode(dataclasses.replace(scenario, duration_s=1.5), load_formulation("fixed"))
    robot = build_robot(scenario.robot, scenario.payload)
    data = robot.model.createData()

    def sigma_min(q: np.ndarray) -> float:
        J = pin.computeFrameJacobian(robot.model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return float(np.linalg.svd(J, compute_uv=False)[-1])

    sig = [sigma_min(qi) for qi in np.asarray(fixed.columns["q"])[::10]]
    assert min(sig) < 0.25 * sig[0]


def test_the_pick_place_sweep_is_shorter_for_everyone_and_below_the_target():
    """Each path formulation of `paper/sweeps/pick_place/` is shorter than `fixed` for all 32 people, and no 95 %
    interval reaches the target share of `fixed`'s mean time."""
    folder = ROOT / "paper" / "sweeps" / "pick_place"
    with open(folder / "stats.csv", newline="") as f:
        stats = {(r["kind"], r["variant"], r["metric"]): r for r in csv.DictReader(f)}
    rows = _rows(folder)
    mean_fixed = float(np.mean([float(r["task_time_s"]) for r in rows if r["variant"] == "fixed"]))
    for v in ("mpc_progress", "mpc_path", "nullspace_gradient_motion"):
        s = stats[("paired_vs_baseline", v, "task_time_s")]
        assert float(s["win_rate"]) == 1.0 and int(s["n"]) == 32
        assert -float(s["ci_low"]) < MOVING_TARGET_PCT / 100 * mean_fixed  # no interval reaches the target


# --- the latency study (docs/safety.md) -----------------------------------------------------------------------------

def test_fixed_is_safe_at_every_latency_and_no_run_stalls():
    """`fixed` touches nobody above the limit and never breaks the speed-and-separation law at any latency, margin
    on or off, and no run stalls: the person stays beyond what the arm needs to stop."""
    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    keys = sorted({m.group(1) for k in values if (m := re.match(r"(latency_.+?_\d+ms)_margin_(on|off)_", k))})
    assert keys
    for key in keys:
        for margin in ("on", "off"):
            assert values[f"{key}_margin_{margin}_contact_violations"] == 0, key
            assert values[f"{key}_margin_{margin}_stalled"] == 0, key
            if key.startswith("latency_fixed_"):
                assert values[f"{key}_margin_{margin}_ssm_violations"] == 0, key


# --- the benchmarks (docs/benchmarks.md) ----------------------------------------------------------------------------

def test_the_sweep_bench_runs_agree_and_xarm7_has_round_off_rotations():
    """The sweep's two runs agree (the committed JSON says so), and xarm7's joint placements carry round-off
    entries (cos 1.5708 ≈ 3.7e-6) that the articulated-body pass cannot treat as zeros (it drops only < 1e-14)."""
    from mpc_mass.model.robots import load_robot

    assert bench()["sweep"]["same_values"] is True
    model = load_robot("xarm7").model
    tiny = [abs(x) for j in range(1, model.njoints) for x in np.ravel(model.jointPlacements[j].rotation)
            if 1e-14 < abs(x) < 1e-3]
    assert tiny and min(tiny) > 1e-6


def test_the_reduced_rows_own_reference_converged_and_they_are_near_it():
    """The reduced rows' quality is against the converged optimum of their own OCP, which converged on every solve
    of the committed run without stopping at its iteration cap (a reference that failed or stopped early would keep
    old or unfinished plans and mean nothing); the RTI row is above it, the converged row (its file's step tolerance)
    within a tenth of the RTI row's gap."""
    from mpc_mass.bench import REDUCED_CONVERGED

    r = bench()
    own = r["mpc"]["reduced_converged_reference"]
    assert own["failures"] == 0 and own["solver"].startswith("reduced_sqp, tol 1e-10")
    assert own["iterations_max"] < REDUCED_CONVERGED["max_iter"]
    goals = r["mpc"]["goals"]
    assert goals["rti"]["m_u_vs_own_converged_pct"] > 0
    assert abs(goals["converged"]["m_u_vs_own_converged_pct"]) < 0.1 * goals["rti"]["m_u_vs_own_converged_pct"]


def test_the_default_compare_table_of_the_committed_run_fits_in_120_columns():
    """The committed default run's rows, printed as `compare` prints them: no line wider than 120 characters, and the
    table holds the default columns' headers (the rest is `--columns all`)."""

    from mpc_mass.compare_cli import ALL_COLUMNS, COMPARE_TABLE, compare_table_text
    from mpc_mass.episode import columns

    rows = docs.read_summary(ROOT / "paper" / "figures" / "compare")
    text = compare_table_text(rows)
    assert max(len(line) for line in text.splitlines()) <= 120
    assert all(columns.get(n).label in text.splitlines()[0] for n in COMPARE_TABLE)
    wide = compare_table_text(rows, ALL_COLUMNS)
    assert max(len(line) for line in wide.splitlines()) > 120  # what the default leaves out

