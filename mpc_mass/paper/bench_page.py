"""The benchmark page, `docs/benchmarks.md`: the tables of a bench result (`markdown_tables`) and what they time,
every figure rendered from one `mpc-mass bench all --json` result (the committed `paper/bench.json`).

`python -m mpc_mass.paper.docs` writes it; tests/test_docs.py checks that the committed page is this function's
output from the committed JSON.
"""

from __future__ import annotations

from pathlib import Path

from mpc_mass.paper.results import markdown_table

# the performance issue's goals that `bench all` does not record itself (its MPC goals are in the JSON's `goals`)
DYNAMICS_GOAL_RATIO = 0.25  # compiled m_u + gradient over Pinocchio's numeric m_u, every 7-DoF robot
# a closed-loop tick over the bare dynamics it needs, per task kind (the performance issue's goals)
TICK_GOAL_RATIOS = {"hold": 15.0, "path": 25.0}


def _fmt(value, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def _pct(value) -> str:
    return "–" if value is None else f"{value:+.2f} %"


def markdown_tables(result: dict) -> str:
    """Return the benchmark tables (Markdown) of a `bench all --json` result (docs/benchmarks.md shows them)."""
    m = result["machine"]
    parts = [f"Measured {m['date_utc']} UTC on {m['cpu']} ({m['cores']} logical cores, load average "
             f"{', '.join(str(x) for x in m['load_average'] or [])} at the start), casadi {m['packages']['casadi']},"
             f" pin {m['packages']['pin']}; `mpc-mass bench all --json --out FILE`, then "
             "`python -m mpc_mass.paper.bench_page FILE`. Ratios are measured side by side in the same run."]
    mpc = result.get("mpc", {})
    if mpc.get("rows"):
        ref = mpc["converged_reference"]
        own = mpc.get("reduced_converged_reference")
        rows = [["solver", "N", "median [ms]", "p99 [ms]", "iterations", "gradient step [ms]", "× gradient step",
                 "m_u mean [kg]", "vs converged IPOPT"] + (["vs its OCP converged"] if own else [])]
        rows += [[r["solver"], str(r["N"]), _fmt(r["solve_median_ms"], ".2f"), _fmt(r["solve_p99_ms"], ".2f"),
                  _fmt(r["iterations_median"], ".0f"), _fmt(r.get("gradient_step_median_ms"), ".3f"),
                  _fmt(r["ratio_to_gradient_step"], ".1f"), _fmt(r["m_u_mean"], ".4f"),
                  _pct(r["m_u_vs_converged_pct"])] + ([_pct(r.get("m_u_vs_own_converged_pct"))] if own else [])
                 for r in mpc["rows"]]
        own_text = (f"; the reduced rows' own OCP converged ({own['solver']}, N = {own['N']}, {own['failures']} failed"
                    f" solves, at most {own['iterations_max']} iterations): m_u mean {own['m_u_mean']:.4f} kg"
                    ) if own else ""
        parts.append(f"**MPC** (`bench mpc`, {mpc['robot']} / {mpc['scenario']}, {mpc['duration_s']:g} s closed loop,"
                     f" replanning at {mpc['rate_hz']:g} Hz; the null-space gradient step timed right before and after"
                     " each row (geometric mean);"
                     f" converged reference {ref['solver']}, N = {ref['N']}: m_u mean {ref['m_u_mean']:.4f} kg"
                     f"{own_text})\n\n"
                     + markdown_table(rows[0], rows[1:]))
    dyn = result.get("dynamics", {})
    if dyn.get("robots"):
        rows = [["robot", "nv", "Pinocchio m_u [µs]", "compiled m_u + gradient [µs]", "SX nodes", "ratio"]]
        rows += [[r["name"], str(r["nv"]), _fmt(r["pinocchio_mu_us"], ".2f"), _fmt(r["compiled_mu_grad_us"], ".3f"),
                  _fmt(r.get("nodes_mu_grad"), "d"), _fmt(r["ratio"], ".3f")] for r in dyn["robots"]]
        parts.append("**Symbolic dynamics** (`bench dynamics`: compiled m_u + gradient over Pinocchio's numeric m_u,"
                     " best of CRBA and ABA)\n\n" + markdown_table(rows[0], rows[1:]))
    sim = result.get("sim", {})
    if sim.get("rows"):
        phases = list(sim["rows"][0]["phase_ms"])
        rows = [["scenario", "task", "pairs", "tick [ms]"] + [f"{p} [ms]" for p in phases]
                + ["bare dynamics [µs]", "floor [µs]", "tick / bare dynamics", "tick / floor",
                   "tick, NumPy pair law [ms]", "NumPy / compiled", "tick, Pinocchio kinematics [ms]",
                   "Pinocchio / compiled"]]
        rows += [[r["scenario"], r["task"], f"{r['robot_bodies']} × {r['human_capsules']}", _fmt(r["tick_ms"], ".3f")]
                 + [_fmt(r["phase_ms"].get(p), ".3f") for p in phases]
                 + [_fmt(1e3 * r["bare_dynamics_ms"], ".1f"), _fmt(1e3 * r["floor_ms"], ".1f"),
                    _fmt(r["tick_over_bare_dynamics"], ".0f"), _fmt(r["tick_over_floor"], ".1f"),
                    _fmt(r.get("tick_ms_numpy_pairs"), ".3f"), _fmt(r.get("numpy_pairs_over_compiled"), ".2f"),
                    _fmt(r.get("tick_ms_pinocchio_kinematics"), ".3f"),
                    _fmt(r.get("pinocchio_kinematics_over_compiled"), ".2f")]
                 for r in sim["rows"]]
        first = sim["rows"][0]
        parts.append(f"**Closed loop** (`bench sim`, `{first['formulation']}` on {first['robot']}, "
                     f"{first['duration_s']:g} s at 1 kHz per scenario and variant{_rounds(first)}; phases: mean wall"
                     " time per tick)\n\n"
                     + markdown_table(rows[0], rows[1:]))
    oracle = result.get("oracle", {})
    if "vm_over_compiled" in oracle:
        rows = [["scenario", "starts", "compiled [ms]", "virtual machine [ms]", "VM / compiled",
                 "largest m_u difference [kg]"]]
        rows.append([oracle["scenario"], str(oracle["starts"]), _fmt(oracle["compiled_ms_per_instant"], ".1f"),
                     _fmt(oracle["vm_ms_per_instant"], ".1f"), _fmt(oracle["vm_over_compiled"], ".2f"),
                     f"{oracle['max_m_u_diff_kg']:.1e}"])
        parts.append(f"**Oracle** (`bench oracle`, one instant's lowest and highest m_u on {oracle['robot']}, "
                     f"{oracle['rounds']} rounds of {oracle['instants']} directions)\n\n"
                     + markdown_table(rows[0], rows[1:]))
    sweep = result.get("sweep", {})
    if sweep.get("runs"):
        rows = [["workers", "cells", "wall [s]", "cells/s", "speed-up"]]
        rows += [[str(r["workers"]), str(r["cells"]), _fmt(r["wall_s"], ".2f"), _fmt(r["cells_per_s"], ".3f"),
                  _fmt(r["speedup"], ".2f")] for r in sweep["runs"]]
        parts.append("**Sweep** (`bench sweep`, LocalCluster workers)\n\n" + markdown_table(rows[0], rows[1:]))
    return "\n\n".join(parts) + "\n"


def _signed(value: float, digits: int) -> str:
    """Return a signed percentage without a negative zero."""
    text = f"{value:+.{digits}f}"
    return text.replace("-", "+") if float(text) == 0 else text


def _met(value: float, goal: float) -> str:
    return "met" if value <= goal else "not met in this run"


def _mpc(mpc: dict, packages: dict) -> str:
    rows = {(r["solver"], r["N"]): r for r in mpc["rows"]}
    goals, own = mpc.get("goals", {}), mpc.get("reduced_converged_reference")
    text = (f"- **MPC** (`mpc-mass bench mpc`): the OCP of `formulations/mpc.toml`, closed loop on `{mpc['scenario']}` "
            f"for {mpc['duration_s']:g} s, replanning at {mpc['rate_hz']:g} Hz with no latency, warm-started as in an "
            "episode. The null-space gradient step is timed in an episode of its own right before and right after "
            "each row, and the row's denominator is the geometric mean of the two (both are in the JSON), so that a "
            "change of the machine's speed during the row shows. `ipopt`: Gauss–Newton Hessian, compiled knots; "
            f"`fatrop`: exact Hessian in the CasADi virtual machine (CasADi {packages.get('casadi', '')}'s fatrop "
            "interface takes neither a custom Hessian nor warm-start options); `sqp_rti`: one `sqpmethod` iteration "
            "per replanning, HPIPM QP, Gauss–Newton Hessian, compiled. `reduced_rti` and `reduced_sqp` are "
            "`mpc_rti_fast.toml` and `mpc_fast.toml`: the null-space-reduced OCP (one self-motion control per "
            "interval), each SQP iteration one compiled linearisation and a dense DAQP QP in one CasADi call through "
            "its evaluation buffer (`mpc_mass.model.buffered`); `reduced_sqp` iterates until the step and the gaps "
            "are below its file's `tol`.")
    rti, conv = goals.get("rti"), goals.get("converged")
    if rti and conv:
        row = rows.get((conv["solver"], 20))
        r, c = rti["ratio_to_gradient_step"], conv["ratio_to_gradient_step"]
        text += (f" In this run the RTI row took {r:.1f} times the gradient step (the performance issue's goal: at "
                 f"most {rti['goal_ratio']:g}; {_met(r, rti['goal_ratio'])}) and the converged row {c:.1f} times "
                 f"(goal: at most {conv['goal_ratio']:g}; {_met(c, conv['goal_ratio'])})")
        if row is not None:
            per = row["solve_median_ms"] / max(row["iterations_median"], 1.0)
            text += (f": {row['iterations_median']:.0f} SQP iterations of about {per:.1f} ms each against a "
                     f"gradient step of {row['gradient_step_median_ms']:.2f} ms")
        text += (". Both ratios move with the machine's state, because the gradient step is mostly Python and slows "
                 "more on a busy machine than the compiled SQP does.")
    if own and rti and conv and rti.get("m_u_vs_own_converged_pct") is not None:
        text += (f" Against the converged optimum of their own OCP ({own['solver']}: {own['failures']} failed "
                 f"solves, at most {own['iterations_max']} iterations) the RTI row's episode mean m_u is "
                 f"{_signed(rti['m_u_vs_own_converged_pct'], 3)} % and the converged row's "
                 f"{_signed(conv['m_u_vs_own_converged_pct'], 3)} %.")
    if rti and rti.get("m_u_vs_converged_pct") is not None:
        side = "lower" if rti["m_u_vs_converged_pct"] < 0 else "not lower"
        text += (" The reduced OCP is not `mpc.toml`'s problem: its plan keeps the pose by construction, has "
                 "piecewise-constant joint velocities and bounds only the gravity torques, and its episode's mean "
                 f"m_u is {side} than converged IPOPT's on the full OCP ({_signed(rti['m_u_vs_converged_pct'], 2)} % "
                 "for the RTI row); its solver is checked against IPOPT on the reduced NLP itself "
                 "(`tests/test_ocp_nullspace.py`).")
    return text


def _dynamics(dyn: dict) -> str:
    seven = [r for r in dyn["robots"] if r["nv"] == 7]
    text = (f"- **Symbolic dynamics** (`mpc-mass bench dynamics`): the compiled m_u and its gradient, batched with "
            f"`Function.map` over {dyn['batch']} configurations, against Pinocchio's numeric m_u from a Python loop "
            "(the better of CRBA + Jacobian + solve and the ABA route), timed round by round in turn; the ratio is "
            "the median of the rounds' own ratios. The Khatib m_u is one articulated-body pass in joint frames "
            "(`SymbolicRobot.inverse_reflected_mass_expr`), compiled with `-O2 -march=native`.")
    if seven:
        worst = max(seven, key=lambda r: r["ratio"])
        text += (f" Worst 7-DoF ratio in this run: {worst['ratio']:.3f} (`{worst['name']}`; the performance issue's "
                 f"goal: at most {DYNAMICS_GOAL_RATIO:g}; {_met(worst['ratio'], DYNAMICS_GOAL_RATIO)}). `xarm7`'s "
                 "URDF writes its quarter turns as rounded decimals, which leaves round-off entries in its joint "
                 "rotations that the articulated-body pass cannot treat as zeros.")
    return text


def _sim(sim: dict) -> str:
    rows = sim["rows"]
    first = rows[0]
    where = ", ".join(f"`{r['scenario']}` (a {r['task']} task)" for r in rows)
    text = (f"- **Closed loop** (`mpc-mass bench sim`): `{first['formulation']}` with the `{first['qp_backend']}` QP "
            f"on {where}, every robot body against "
            "every capsule of the person as candidate contacts (the pairs column); each phase is the mean wall time "
            "per tick of that phase of the loop (`mpc_mass.episode.tick.PHASES`). Timed after the episodes: "
            "the bare dynamics a tick needs (CRBA, frame Jacobian and ABA from Python) and the floor, the fewest "
            "Python calls a tick with Pinocchio's kinematics needs (kinematics, one frame Jacobian per robot body, "
            "CRBA, the nonlinear effects, a Cholesky factor, one DAQP solve, ABA; `mpc_mass.bench.floor_tick_ms`; "
            "kept as it was defined, so that the ratios compare across days). The shipped tick evaluates the "
            "pair law as one compiled call (`mpc_mass.safety.kernel`) and the robot's kinematics and dynamics as one "
            "more (`mpc_mass.model.tick_kinematics`); the same episode is run again with the pair law's NumPy "
            "reference (`SimSettings(pair_law=\"numpy\")`) and with Pinocchio's kinematics "
            "(`SimSettings(kinematics=\"pinocchio\")`), the last four columns. Each round runs the three episodes,"
            " in an order rotated from round to round, then the bare dynamics and the floor; the times are the"
            " medians over the rounds, the ratios the medians of the rounds' own ratios.")
    for r in rows:
        x, goal = r["tick_over_bare_dynamics"], TICK_GOAL_RATIOS[r["task"]]
        text += (f" On `{r['scenario']}` a tick costs {x:.0f} times the bare dynamics (the performance issue's goal "
                 f"for a {r['task']} task: at most {goal:g}; {_met(x, goal)}) and {r['tick_over_floor']:.1f} times "
                 "the floor.")
        if r.get("numpy_pairs_over_compiled") is not None:
            text += f" With the NumPy pair law its tick is {r['numpy_pairs_over_compiled']:.2f} times as long."
        if r.get("pinocchio_kinematics_over_compiled") is not None:
            text += (f" With Pinocchio's kinematics it is {r['pinocchio_kinematics_over_compiled']:.2f} times as"
                     " long.")
    return text


def _rounds(row: dict) -> str:
    """Return ", N rounds" for a closed-loop row timed in rounds (older results: one episode each, "")."""
    return f", {row['rounds']} rounds" if row.get("rounds") else ""


def _oracle(oracle: dict) -> str:
    return ("- **Oracle** (`mpc-mass bench oracle`): what `compare` pays per sampled instant of a log: the oracle's "
            "lowest and highest m_u holding the scenario's pose (`Oracle.minimize`, `maximize`: IPOPT from the hints "
            "and the seeded random starts on the self-motion manifold), with the NLP's functions compiled to C "
            "(`mpc_mass.model.compile.compiled_nlpsol`, the default) and on CasADi's virtual machine "
            "(`Oracle(compiled=False)`), side by side in rounds (order rotated); the last column is the largest "
            "difference of their optima over the directions.")


def _sweep(sweep: dict) -> str:
    workers = " and ".join(str(r["workers"]) for r in sweep["runs"])
    agree = "agree" if sweep.get("same_values") else "do not agree"
    return (f"- **Sweep** (`mpc-mass bench sweep`): `studies/sweeps/{Path(sweep.get('sweep', 'smoke.toml')).name}` on "
            f"Dask LocalClusters of {workers} workers, each started and warmed before timing; the runs' summary "
            f"values {agree}.")


def _counts(counts: dict) -> str:
    """Return the instruction-count section of a `bench counts --json` result: its table and what it counts."""
    rows, m = counts["rows"], counts.get("machine", {})
    lengths = rows[0]["lengths"]
    table = markdown_table(
        ["scenario", "formulation", "tick [instructions]", "bare dynamics [instructions]", "floor [instructions]",
         "tick / bare dynamics", "tick / floor"],
        [[r["scenario"], f"`{r['formulation']}`", f"{r['tick_instructions']:,}", f"{r['bare_dynamics_instructions']:,}",
          f"{r['floor_instructions']:,}", f"{r['tick_over_bare_dynamics']:.1f}", f"{r['tick_over_floor']:.2f}"]
         for r in rows], "llrrrrr")
    text = (f"**Instruction counts** (`mpc-mass bench counts`, {counts['counter']}; counted {m.get('date_utc', '?')} "
            f"UTC, mpc_mass {m.get('packages', {}).get('mpc_mass', '?')}: the committed `paper/bench_counts.json`)\n\n"
            f"{table}\n\n"
            "The same three quantities as the closed-loop table, counted instead of timed "
            "(`mpc_mass.bench.counts`): per tick the difference of two episodes of "
            f"{lengths[0]} and {lengths[1]} ticks over the difference of the lengths, per call and per state the same "
            "for as many bare-dynamics calls and floor states, each piece counted alone in one process under "
            "callgrind. The counts repeat from one process to the next to within 1 % whatever the machine is doing "
            "(`tests/test_bench_counts.py` checks it on a plain loop), "
            "so a change of the code shows in them where the wall-time ratios above drown it. They are not times: "
            "a tick's instructions, mostly the interpreter's and NumPy's dispatch, and the bare dynamics', "
            "Pinocchio's compiled code, do not take the same time each, so these ratios are not the wall-time "
            "ratios above.")
    for r in rows:
        goal = TICK_GOAL_RATIOS[r["task"]]
        text += (f" On `{r['scenario']}` a tick executes {r['tick_over_bare_dynamics']:.0f} times the bare "
                 f"dynamics' instructions (the performance issue's goal, for times: at most {goal:g}; "
                 f"{_met(r['tick_over_bare_dynamics'], goal)}).")
    return text + "\n"


def benchmarks_page(result: dict, counts: dict | None = None) -> str:
    """Return `docs/benchmarks.md` for a `bench all --json` result and, if given, a `bench counts --json` one."""
    m = result["machine"]
    parts = [
        "# Benchmarks\n",
        "Generated by `python -m mpc_mass.paper.docs` from `paper/bench.json` (`mpc_mass.paper.bench_page`); do not "
        "edit. To measure again: `mpc-mass bench all --json --out paper/bench.json`, then the generator.\n",
        f"Python {m.get('python', '?')} on {m.get('platform', '?')}. Timings on a shared machine move from one run to "
        "the next, which is why every figure that matters is a ratio of two things timed side by side in the same "
        "run. Medians unless stated.\n",
        markdown_tables(result),
    ]
    if counts is not None:
        parts.append(_counts(counts))
    parts.append("## What each row times\n")
    if result.get("mpc", {}).get("rows"):
        parts.append(_mpc(result["mpc"], m.get("packages", {})))
    if result.get("dynamics", {}).get("robots"):
        parts.append(_dynamics(result["dynamics"]))
    if result.get("sim", {}).get("rows"):
        parts.append(_sim(result["sim"]))
    if "vm_over_compiled" in result.get("oracle", {}):
        parts.append(_oracle(result["oracle"]))
    if result.get("sweep", {}).get("runs"):
        parts.append(_sweep(result["sweep"]))
    return "\n".join(p if p.endswith("\n") else p + "\n" for p in parts)


if __name__ == "__main__":
    import json
    import sys

    if len(sys.argv) != 2:
        raise SystemExit("usage: python -m mpc_mass.paper.bench_page RESULT.json  (from `mpc-mass bench all --json "
                         "--out FILE`)")
    with open(sys.argv[1]) as fh:
        print(markdown_tables(json.load(fh)), end="")
