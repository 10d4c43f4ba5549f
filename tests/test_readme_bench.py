"""The README's benchmark tables are `python -m mpc_mass.bench paper/bench.json`'s (the committed `bench all` run),
and the figures its prose quotes are that run's."""

from __future__ import annotations

import json
from pathlib import Path

from mpc_mass.bench import markdown_tables

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- bench tables: begin -->", "<!-- bench tables: end -->"


def result() -> dict:
    return json.loads((ROOT / "paper" / "bench.json").read_text())


def readme() -> str:
    return (ROOT / "README.md").read_text(encoding="utf-8")


def test_readme_bench_tables_are_the_committed_run():
    text = readme()
    block = text[text.index(BEGIN) + len(BEGIN):text.index(END)]
    assert block.strip() == markdown_tables(result()).strip()


def test_readme_bench_prose_quotes_the_committed_run():
    r, text = result(), " ".join(readme().split())
    goals = r["mpc"]["goals"]
    assert f"RTI ran at {goals['rti']['ratio_to_gradient_step']:.1f} times the gradient step" in text
    assert f"converged variant at {goals['converged']['ratio_to_gradient_step']:.1f} times" in text
    worst = max(row["ratio"] for row in r["dynamics"]["robots"] if row["nv"] == 7)
    assert f"worst 7-DoF ratio {worst:.3f}" in text
    assert f"the tick costs {r['sim']['tick_over_bare_dynamics']:.0f} times the bare dynamics" in text


def test_readme_bench_claims_on_the_sweep_and_xarm7_hold():
    """The sweep's two runs agree (the committed JSON says so), and xarm7's joint placements carry round-off
    entries (cos 1.5708 ≈ 3.7e-6) that the articulated-body pass cannot treat as zeros (it drops only < 1e-14)."""
    import numpy as np

    from mpc_mass.model.robots import load_robot

    assert result()["sweep"]["same_values"] is True
    model = load_robot("xarm7").model
    tiny = [abs(x) for j in range(1, model.njoints) for x in np.ravel(model.jointPlacements[j].rotation)
            if 1e-14 < abs(x) < 1e-3]
    assert tiny and min(tiny) > 1e-6
    text = " ".join(readme().split())
    assert "whose URDF's rpy of 1.5708 instead of π/2 leave its joint rotations dense" in text


def test_readme_bench_explains_the_converged_ratio_and_the_cpu_with_the_committed_run():
    """The figures the converged-variant and dynamics sentences quote: its iterations, the gradient step, the CPU
    and whether the dynamics goal (0.25) was met in the committed run."""
    r, text = result(), " ".join(readme().split())
    row = next(x for x in r["mpc"]["rows"] if x["solver"] == "reduced_sqp" and x["N"] == 20)
    assert f"{row['iterations_median']:.0f} SQP iterations" in text
    assert f"a gradient step of {row['gradient_step_median_ms']:.2f} ms on this CPU" in text
    worst = max(x["ratio"] for x in r["dynamics"]["robots"] if x["nv"] == 7)
    cpu = r["machine"]["cpu"]
    assert (f"not on this {cpu})" in text) == (worst > 0.25)
    goals = r["mpc"]["goals"]["converged"]
    assert ("not met here" in text) == (goals["ratio_to_gradient_step"] > goals["goal_ratio"])


def test_readme_bench_quotes_the_reduced_rows_against_their_own_converged_ocp():
    """The reduced rows' quality is quoted against the converged optimum of their own OCP, which converged on every
    solve of the committed run (a reference that failed would keep old plans and mean nothing)."""
    r, text = result(), " ".join(readme().split())
    own = r["mpc"]["reduced_converged_reference"]
    assert own["failures"] == 0 and own["solver"].startswith("reduced_sqp, tol 1e-10")
    goals = r["mpc"]["goals"]
    rti, conv = goals["rti"]["m_u_vs_own_converged_pct"], goals["converged"]["m_u_vs_own_converged_pct"]
    assert f"the RTI's episode mean m_u is {rti:.3f} % above" in text and rti > 0
    assert abs(conv) < 0.001 and "the converged variant's equal to within 0.001 %" in text
