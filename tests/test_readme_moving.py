"""The README's moving-task tables are the committed runs' (`paper/figures/moving*/summary.csv`), row by row, each in
its own scenario's paragraph, and those runs came from the current formulation and scenario files."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.formulations import Formulation, load_formulation
from mpc_mass.paper.moving import OTHER_SCENARIOS

ROOT = Path(__file__).resolve().parents[1]
RUNS = {"pick-place": ROOT / "paper" / "figures" / "moving"} | {
    name: ROOT / "paper" / "figures" / f"moving-{name}" for name in OTHER_SCENARIOS}


def moving_rows(scenario: str) -> list[dict]:
    with open(RUNS[scenario] / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def readme_line(row: dict, fixed: dict) -> str:
    """Return the README table line of one summary row (the formats of the table's header)."""
    t, t_fixed = float(row["task_time_s"]), float(fixed["task_time_s"])
    faster = "—" if row is fixed else f"{100 * (1 - t / t_fixed):.1f} %"
    return (f"| `{row['formulation']}` | {t:.2f} | {faster} | {float(row['speed_limited_fraction']):.3f} |"
            f" {int(float(row['energy_violations_true']))} | {float(row['energy_margin_min']):.3f} |"
            f" {float(row['path_error_max_mm']):.2f} | {float(row['m_u_mean']):.2f} |")


def readme_paragraph(scenario: str) -> str:
    """Return the README's text from "Measured on `<scenario>`" to the next "Measured on" or section."""
    readme = (ROOT / "README.md").read_text()
    start = readme.index(f"Measured on `{scenario}`")
    ends = [i for i in (readme.find("Measured on `", start + 1), readme.find("\n## ", start)) if i > 0]
    return readme[start:min(ends)]


@pytest.mark.parametrize("scenario", list(RUNS))
def test_readme_moving_table_is_the_committed_run(scenario):
    rows = moving_rows(scenario)
    fixed = next(r for r in rows if r["formulation"] == "fixed")
    text = readme_paragraph(scenario)
    assert len(rows) >= 4
    for row in rows:
        assert readme_line(row, fixed) in text, readme_line(row, fixed)


@pytest.mark.parametrize("scenario", list(RUNS))
def test_the_committed_moving_run_used_the_current_files(scenario):
    config = json.loads((RUNS[scenario] / "config.json").read_text())
    assert config["scenario"]["name"] == scenario
    shipped = get_scenario(scenario)
    assert config["scenario"]["duration_s"] == shipped.duration_s and config["seed"] == shipped.seed
    for recorded in config["formulations"]:
        current = load_formulation(recorded["name"]).as_dict()
        assert json.loads(json.dumps(current, default=str)) == recorded, recorded["name"]


def test_readme_quotes_the_task_time_bound_of_results_md():
    from mpc_mass.paper.results import parse_results_json

    values = parse_results_json((ROOT / "paper" / "results.md").read_text(encoding="utf-8"))
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert (f"takes {values['moving_bound_fixed_task_time_s']:.2f} s at the postures IK reaches from the start "
            f"posture and {values['moving_bound_lowest_task_time_s']:.2f} s at the lowest-mass posture") in readme
    assert f"buys at most {values['moving_bound_gain_pct']:.1f} % here" in readme
    assert (f"gives {values['moving_bound_v0p7_a6_gain_pct']:.1f} % at 0.7 m/s and 6 m/s², and "
            f"{values['moving_bound_v1p5_a10_gain_pct']:.1f} % at the issue's 1.5 m/s with 10 m/s²") in readme


def test_readme_prose_on_the_other_scenarios_quotes_their_runs():
    """What the README says about `pick-place-panda` and `pick-place-walk` is what their committed summaries hold."""
    panda = {r["formulation"]: r for r in moving_rows("pick-place-panda")}
    walk = {r["formulation"]: r for r in moving_rows("pick-place-walk")}
    text = " ".join(readme_paragraph("pick-place-panda").split())
    f = {k: float(v["task_time_s"]) for k, v in panda.items()}
    best = min((k for k in f if k != "fixed"), key=f.get)
    assert best == "nullspace_gradient_motion" and f"The best gain is {100 * (1 - f[best] / f['fixed']):.1f} %" in text
    assert f"passes one on {int(float(panda[best]['joint_limit_violations']))} ticks" in text
    cut = 100 * (1 - float(panda["nullspace_gradient"]["m_u_mean"]) / float(panda["fixed"]["m_u_mean"]))
    assert f"lowers the mean mass by {cut:.0f} % and the task time by " \
           f"{100 * (1 - f['nullspace_gradient'] / f['fixed']):.1f} %" in text
    assert "`oracle_tracking` is slower than `fixed`" in text and f["oracle_tracking"] > f["fixed"]
    text = " ".join(readme_paragraph("pick-place-walk").split())
    viol = [int(float(r["energy_violations_true"])) for r in walk.values()]
    qp = [int(float(r["qp_failures"])) for r in walk.values()]
    assert f"on {min(viol)} to {max(viol)} ticks whatever the arm does" in text and min(viol) > 0
    assert f"fails on {min(qp)} to {max(qp)} ticks per run" in text
    assert all(r["task_unfinished"] == "True" for r in walk.values()) and "no formulation finishes" in text


def test_readme_prose_on_pick_place_quotes_its_run():
    """The pick-place paragraph's best gains, joint-limit counts and mpc_path's path error are the committed
    summaries'."""
    rows = {r["formulation"]: r for r in moving_rows("pick-place")}
    t = {k: float(v["task_time_s"]) for k, v in rows.items()}
    gain = {k: 100 * (1 - t[k] / t["fixed"]) for k in t}
    best = min((k for k in t if k != "fixed"), key=t.get)
    text = " ".join(readme_paragraph("pick-place").split())
    assert best == "mpc_progress" and gain[best] < 5.0
    assert (f"(best: `mpc_progress`, {gain[best]:.1f} %, with the smallest path error, "
            f"{float(rows[best]['path_error_max_mm']):.2f} mm; `mpc_path` {gain['mpc_path']:.1f} %; "
            f"`nullspace_gradient_motion` {gain['nullspace_gradient_motion']:.1f} %)") in text
    m = {k: float(v["m_u_mean"]) for k, v in rows.items()}
    assert (f"(√({m['fixed']:.2f} / {m[best]:.2f}) − 1 = {100 * (np.sqrt(m['fixed'] / m[best]) - 1):.0f} % for the "
            f"mean masses above)") in text
    assert float(rows[best]["path_error_max_mm"]) == min(float(r["path_error_max_mm"]) for r in rows.values())
    for name in ("nullspace_gradient_tuned", "oracle_tracking"):
        assert f"joint limit on {int(float(rows[name]['joint_limit_violations']))} ticks" in text


def test_readme_planned_progress_buys_no_time():
    """What the README says `mpc_progress` buys over `mpc_path` (the same MPC without planned progress) on pick-place
    and on the Panda is what the committed summaries hold."""
    text = " ".join(readme_paragraph("pick-place").split())
    rows = {r["formulation"]: r for r in moving_rows("pick-place")}
    t = {k: float(v["task_time_s"]) for k, v in rows.items()}
    m = {k: float(v["m_u_mean"]) for k, v in rows.items()}
    assert abs(t["mpc_progress"] - t["mpc_path"]) < 0.01 and f"{m['mpc_progress']:.2f}" == f"{m['mpc_path']:.2f}"
    assert (f"`mpc_progress` finishes in {t['mpc_progress']:.3f} s against `mpc_path`'s {t['mpc_path']:.3f} s, at "
            f"the same mean mass ({m['mpc_path']:.2f} kg)") in text
    panda = {r["formulation"]: float(r["task_time_s"]) for r in moving_rows("pick-place-panda")}
    assert f"{panda['mpc_progress']:.2f}" == f"{panda['mpc_path']:.2f}"
    assert f"on `pick-place-panda` in the same {panda['mpc_path']:.2f} s" in text


def test_readme_diagnosis_of_mpc_path_on_the_panda():
    """The Panda paragraph's diagnosis: `fixed`'s branch comes close to a singular posture (smallest singular value of
    the 6×7 end-effector Jacobian, by Pinocchio on the logged q); with hard velocity and acceleration rows and the
    weights before tuning, mpc_path fails every solve of the first 2.02 s (a 2.02 s episode), with the tuned weights
    and hard rows some of the whole episode's, with the soft rows of its file none, and none of the first 2.02 s'
    plans needs a slack."""
    import dataclasses

    import pinocchio as pin

    from mpc_mass.episode.scenarios import build_robot
    from mpc_mass.episode.simulate import run_episode

    text = " ".join(readme_paragraph("pick-place-panda").split())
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
        assert calls == 202 and log.counters["mpc_failures"] == (calls if failing else 0)
    ran = np.asarray(log.columns["gen_ran"]).astype(bool)
    for key in ("gen_mpc_velocity_slack", "gen_mpc_acceleration_slack"):
        assert np.max(np.asarray(log.columns[key])[ran]) <= 1e-7
    assert ("With hard velocity and acceleration rows and the weights it had before its tuning (w_velocity 0.1, "
            "w_acceleration 1e-4) its dense SQP failed every solve of the first 2.02 s there (202 of 900") in text
    assert int(float(panda["mpc_path"]["generator_calls"])) == 900
    tuned_hard = run_episode(scenario, variant()).counters["mpc_failures"]
    assert 0 < tuned_hard < 900
    assert f"with the tuned weights and hard rows {tuned_hard} of the 900 solves fail" in text
    t = {k: float(v["task_time_s"]) for k, v in panda.items()}
    path_error = {k: float(v["path_error_max_mm"]) for k, v in panda.items()}
    assert min(path_error, key=path_error.get) == "mpc_path"
    assert (f"`mpc_path` gains {100 * (1 - t['mpc_path'] / t['fixed']):.1f} % and keeps the path best "
            f"({path_error['mpc_path']:.2f} mm)") in text
    assert f"`fixed` loses the path by up to {float(panda['fixed']['path_error_max_mm']):.1f} mm" in text
    fixed = run_episode(dataclasses.replace(scenario, duration_s=1.5), load_formulation("fixed"))
    robot = build_robot(scenario.robot, scenario.payload)
    data = robot.model.createData()

    def sigma_min(q: np.ndarray) -> float:
        J = pin.computeFrameJacobian(robot.model, data, q, robot.ee_frame_id, pin.LOCAL_WORLD_ALIGNED)
        return float(np.linalg.svd(J, compute_uv=False)[-1])

    q = np.asarray(fixed.columns["q"])
    sig = [sigma_min(qi) for qi in q[::10]]
    t_low = float(np.asarray(fixed.columns["t"])[::10][int(np.argmin(sig))])
    assert (f"falls from {sig[0]:.2f} at the start to {min(sig):.2f} at {t_low:.2f} s") in text


def test_readme_quotes_the_pick_place_sweep():
    """The README's pick-place sweep sentence is the committed `paper/sweeps/pick_place/` (stats.csv, and the shares
    of `fixed`'s mean time recomputed from summary.csv); no interval reaches 5 %."""
    folder = ROOT / "paper" / "sweeps" / "pick_place"
    with open(folder / "stats.csv", newline="") as f:
        stats = {(r["kind"], r["variant"], r["metric"]): r for r in csv.DictReader(f)}
    with open(folder / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    mean = {v: float(np.mean([float(r["task_time_s"]) for r in rows if r["variant"] == v]))
            for v in ("fixed", "mpc_path", "mpc_progress")}
    text = " ".join(readme_paragraph("pick-place").split())
    assert f"(mean {mean['fixed']:.3f} s)" in text
    shares = []
    for v in ("mpc_progress", "mpc_path", "nullspace_gradient_motion"):
        s = stats[("paired_vs_baseline", v, "task_time_s")]
        d, low, high = (float(s[k]) for k in ("mean", "ci_low", "ci_high"))
        assert f"{d:.3f} s".replace("-", "−") in text and f"[{low:.3f}, {high:.3f}]".replace("-", "−") in text, v
        assert float(s["win_rate"]) == 1.0 and int(s["n"]) == 32
        assert -low < 0.05 * mean["fixed"]  # no interval reaches 5 %
        shares.append(f"{-100 * d / mean['fixed']:.1f} %")
    assert f"each shorter for all 32 people: {shares[0]}, {shares[1]} and {shares[2]} of `fixed`'s mean time" in text
    assert f"Planning the progress is worth {1e3 * (mean['mpc_path'] - mean['mpc_progress']):.1f} ms" in text


def test_readme_quotes_the_path_mpcs_solves_stopped_at_the_iteration_cap():
    """The README's count of the path MPCs' solves that stopped at their iteration cap is the committed run's
    `mpc_iteration_caps` (out of `generator_calls`)."""
    rows = {r["formulation"]: r for r in moving_rows("pick-place")}
    text = " ".join((ROOT / "README.md").read_text().split())
    path, progress = rows["mpc_path"], rows["mpc_progress"]
    calls = int(float(path["generator_calls"]))
    assert calls == int(float(progress["generator_calls"]))
    assert (f"of their {calls} solves on `pick-place`, {int(float(path['mpc_iteration_caps']))} of `mpc_path`'s and "
            f"{int(float(progress['mpc_iteration_caps']))} of `mpc_progress`'s stopped at the cap") in text
