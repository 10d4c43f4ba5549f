"""Benchmarks printed by `mpc-mass bench …`: medians and ratios measured side by side in one run (wall times; the
instruction counts of `bench counts` are in `mpc_mass.bench.counts`)."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from mpc_mass.bench.timing import interleaved_times_us, median_time_us, per_round_ratios
from mpc_mass.model.point_kinematics import symmetric_from_upper
from mpc_mass.model.robots import Robot, load_robot, registry
from mpc_mass.model.symbolic import SymbolicRobot


def _pinocchio_mu_crba(robot: Robot, Q: np.ndarray, u: np.ndarray) -> Callable[[], None]:
    model, data, fid = robot.model, robot.model.createData(), robot.ee_frame_id

    def run() -> None:
        for q in Q:
            M = pin.crba(model, data, q)
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            M = symmetric_from_upper(M)
            b = J.T @ u
            1.0 / (b @ np.linalg.solve(M, b))
    return run


def _pinocchio_mu_aba(robot: Robot, Q: np.ndarray, u: np.ndarray) -> Callable[[], None]:
    """The ABA trick: M⁻¹ Jᵀu = aba(q, 0, Jᵀu) with gravity off, in O(n)."""
    model = robot.model.copy()
    model.gravity = pin.Motion.Zero()
    data, fid, zero = model.createData(), robot.ee_frame_id, np.zeros(robot.nv)

    def run() -> None:
        for q in Q:
            b = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3].T @ u
            1.0 / (b @ pin.aba(model, data, q, zero, b))
    return run


def bench_dynamics(robot_names: list[str] | None = None, batch: int = 2000, seed: int = 0) -> dict:
    """Return per-robot costs (µs per evaluation) of numeric m_u and of symbolic m_u + gradient."""
    rows = []
    for name in robot_names or sorted(registry()):
        robot = load_robot(name)
        rng = np.random.default_rng(seed)
        Q = np.stack([robot.random_q(rng) for _ in range(batch)])
        u = np.array([0.0, 1.0, 0.0])
        n_py = min(batch, 500)
        U = np.tile(u, (batch, 1)).T
        Qt = Q.T.copy()
        vm_f = SymbolicRobot(robot).reflected_mass_gradient()
        cc_f = SymbolicRobot(robot, compiled=True).reflected_mass_gradient()
        vm_map, cc_map = vm_f.map(batch), cc_f.map(batch)
        t = interleaved_times_us({
            "crba": (_pinocchio_mu_crba(robot, Q[:n_py], u), n_py),
            "aba": (_pinocchio_mu_aba(robot, Q[:n_py], u), n_py),
            "compiled": (lambda: cc_map(Qt, U), batch),  # noqa: B023 - timed within this iteration
        })
        vm = median_time_us(lambda: vm_map(Qt, U), batch, repeats=5)  # noqa: B023
        pin_crba, pin_aba, cc = (float(np.median(t[k])) for k in ("crba", "aba", "compiled"))
        best = "aba" if pin_aba <= pin_crba else "crba"
        rows.append({
            "name": name, "nv": robot.nv,
            "pinocchio_mu_us": round(min(pin_crba, pin_aba), 3),
            "pinocchio_mu_crba_us": round(pin_crba, 3),
            "pinocchio_mu_aba_us": round(pin_aba, 3),
            "compiled_mu_grad_us": round(cc, 3),
            "vm_mu_grad_us": round(vm, 3),
            "nodes_mu_grad": int(vm_f.n_nodes()),
            "compiled": bool(cc_f.is_a("External")),
            # the median over rounds of each round's own ratio (both timed back to back), and the rounds' spread
            **per_round_ratios(t["compiled"], t[best]),
        })
    return {"batch": batch, "robots": rows}


def bare_dynamics_calls(robot, qs: list[np.ndarray]) -> None:
    """Run the dynamics one closed-loop tick needs once per configuration of `qs`: Pinocchio's CRBA, the
    end-effector's frame Jacobian and ABA (each called from Python, at rest with zero torque)."""
    model, data = robot.model, robot.model.createData()
    v, tau, fid = np.zeros(model.nv), np.zeros(model.nv), robot.ee_frame_id
    for q in qs:
        pin.crba(model, data, q)
        pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pin.aba(model, data, q, v, tau)


def bare_dynamics_ms(robot, n: int = 2000, seed: int = 0) -> float:
    """Return the mean wall time (ms) of `bare_dynamics_calls` per configuration, over `n` random configurations."""
    rng = np.random.default_rng(seed)
    qs = [robot.random_q(rng) for _ in range(n)]
    start = time.perf_counter()
    bare_dynamics_calls(robot, qs)
    return (time.perf_counter() - start) / n * 1e3


def random_states(robot, n: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """Return `n` random (q, v) states of `robot` (configuration; joint speeds uniform in ±1 rad/s)."""
    rng = np.random.default_rng(seed)
    return [(robot.random_q(rng), rng.uniform(-1.0, 1.0, robot.model.nv)) for _ in range(n)]


def floor_calls(robot, states: list[tuple[np.ndarray, np.ndarray]], bodies: int) -> None:
    """Run, once per state, the fewest calls from Python a tick with Pinocchio's kinematics needs (the shipped tick
    computes them in one compiled call, `mpc_mass.model.tick_kinematics`): forward kinematics with velocities, frame
    placements, CRBA, the nonlinear effects, the joint Jacobians, one frame Jacobian per candidate robot body
    (`bodies`), a Cholesky factor of M, one DAQP solve of the condensed QP (nv variables, the torque rows) and ABA
    with the manifold integration. A benchmark reference, not a simulator."""
    import daqp

    model, data = robot.model, robot.model.createData()
    frames = [robot.ee_frame_id] * bodies
    a0 = np.zeros(model.nv)
    for q, v in states:
        pin.forwardKinematics(model, data, q, v, a0)
        pin.updateFramePlacements(model, data)
        M = pin.crba(model, data, q)
        h = pin.nonLinearEffects(model, data, q, v)
        pin.computeJointJacobians(model, data, q)
        for f in frames:
            pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)
        np.linalg.cholesky(M)
        H = M.T @ M + np.eye(model.nv)
        a, *_ = daqp.solve(H, -(M.T @ h), M, robot.tau_max - h, -robot.tau_max - h)
        pin.integrate(model, q, (v + 1e-3 * pin.aba(model, data, q, v, M @ np.asarray(a) + h)) * 1e-3)


def floor_tick_ms(robot, bodies: int, n: int = 2000, seed: int = 0) -> float:
    """Return the mean wall time (ms) of `floor_calls` per state, over `n` random states."""
    states = random_states(robot, n, seed)
    start = time.perf_counter()
    floor_calls(robot, states, bodies)
    return (time.perf_counter() - start) / n * 1e3


# the closed loop's benchmark scenarios: a hold task, and a moving task whose safety layer binds (whole-arm pairs)
SIM_SCENARIOS = ("paper-circle", "pick-place")


# the closed loop's variants `bench sim` times side by side: the shipped tick, the pair law's NumPy reference and
# Pinocchio's kinematics instead of the robot's compiled tick (`SimSettings` overrides)
SIM_VARIANTS = {"shipped": {}, "numpy_pairs": {"pair_law": "numpy"},
                "pinocchio_kinematics": {"kinematics": "pinocchio"}}


def bench_sim(duration_s: float = 5.0, formulation: str = "fixed", scenarios: tuple[str, ...] = SIM_SCENARIOS,
              rounds: int = 3) -> dict:
    """Return per scenario the real-time factor of the shipped episode (simulated s per wall s), its per-tick costs
    (ms: the mean of each phase of the tick, `mpc_mass.episode.tick.PHASES`; the QP's median), the tick over the bare
    dynamics (`bare_dynamics_ms`) and over the floor of Python calls (`floor_tick_ms`), and the same episode's tick
    with the pair law's NumPy reference (`SimSettings.pair_law`) and with Pinocchio's kinematics
    (`SimSettings.kinematics`) over the shipped one.

    Side by side: each of `rounds` rounds runs the three variants (`SIM_VARIANTS`, in an order rotated from round to
    round) and then the bare dynamics and the floor; every time is the median over the rounds and every ratio the
    median of the rounds' own ratios, so that a change of the machine's speed between two episodes shows less."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import load_formulation

    chosen = load_formulation(formulation)  # a shipped name (`fixed`) or a formulation file
    names = list(SIM_VARIANTS)
    rows = []
    for name in scenarios:
        sc = get_scenario(name).with_overrides(duration_s=duration_s)
        robot = sc.load_robot()
        pairs = pair_count(sc, robot)
        ticks: dict[str, list[float]] = {k: [] for k in names}
        logs, bare, floor = [], [], []
        for r in range(rounds):
            for key in names[r % len(names):] + names[:r % len(names)]:
                log = run_episode(sc, chosen, SimSettings(progress=False, **SIM_VARIANTS[key]), robot)
                ticks[key].append(log.wall_time_s / log.n * 1e3)
                if key == "shipped":
                    logs.append(log)
            bare.append(bare_dynamics_ms(robot))
            floor.append(floor_tick_ms(robot, pairs[0]))
        shipped = np.array(ticks["shipped"])
        log = logs[int(np.argsort(shipped)[len(shipped) // 2])]  # the median round's episode: its phases

        def median_ratio(numerator, denominator) -> float:
            return round(float(np.median(np.asarray(numerator) / np.asarray(denominator))), 2)

        tick_ms = float(np.median(shipped))
        phases = {k: round(v / log.n * 1e3, 4) for k, v in log.phase_wall_s.items()}
        rows.append({
            "scenario": name, "task": sc.task.kind, "formulation": chosen.name, "robot": sc.robot,
            "duration_s": duration_s, "rounds": rounds, "robot_bodies": pairs[0], "human_capsules": pairs[1],
            "realtime_factor": round(log.duration_s / log.wall_time_s, 3), "tick_ms": round(tick_ms, 4),
            "phase_ms": phases, "qp_median_ms": round(float(np.median(log["qp_ms"])), 4),
            "qp_backend": log.qp_backend, "bare_dynamics_ms": round(float(np.median(bare)), 5),
            "floor_ms": round(float(np.median(floor)), 5),
            "tick_over_bare_dynamics": median_ratio(shipped, bare), "tick_over_floor": median_ratio(shipped, floor),
            "pair_law": "compiled", "tick_ms_numpy_pairs": round(float(np.median(ticks["numpy_pairs"])), 4),
            "numpy_pairs_over_compiled": median_ratio(ticks["numpy_pairs"], shipped),
            "kinematics": "compiled",
            "tick_ms_pinocchio_kinematics": round(float(np.median(ticks["pinocchio_kinematics"])), 4),
            "pinocchio_kinematics_over_compiled": median_ratio(ticks["pinocchio_kinematics"], shipped),
        })
    return {"rows": rows}


def pair_count(scenario, robot) -> tuple[int, int]:
    """Return (robot bodies, human capsules) of a scenario's candidate contacts: the tool and the link capsules, the
    person's capsules."""
    from mpc_mass.human import HumanBody
    from mpc_mass.model.link_capsules import LinkCapsules

    return 1 + len(LinkCapsules(robot).segments), len(HumanBody.adult(height=scenario.human.height_m).capsules)


MPC_CONFIGS = {  # name → solver settings overrides ([settings.solver]) of formulations/mpc.toml
    "ipopt": {"solver": "ipopt", "hessian": "gauss-newton", "compiled": True, "max_iter": 50},
    "fatrop": {"solver": "fatrop", "hessian": "exact", "compiled": False, "max_iter": 50},
    "sqp_rti": {"solver": "sqp_rti", "hessian": "gauss-newton", "compiled": True, "max_iter": 1},
}
REDUCED_CONFIGS = {  # name → the shipped formulation of the null-space-reduced MPC it runs
    "reduced_rti": "mpc_rti_fast",
    "reduced_sqp": "mpc_fast",
}
RTI, CONVERGED = "reduced_rti", "reduced_sqp"  # the rows the goals are stated on (N = 20)
# the reduced rows' own converged reference: the reduced SQP run to a tight step on the same reduced OCP (whose
# fixed point is IPOPT's optimum of the same NLP: tests/test_ocp_nullspace.py); with rotor inertia it took up to 130
# iterations on 2026-12-24 (a cap of 100 stopped 95 of its 100 solves early)
REDUCED_CONVERGED = {"max_iter": 400, "tol": 1e-10}


def bench_mpc(horizons: tuple[int, ...] = (10, 20, 40), duration_s: float = 1.0, fatrop_duration_s: float = 0.5,
              rate_hz: float = 100.0, solvers: tuple[str, ...] | None = None) -> dict:
    """Return per solver and horizon the MPC solve time per step (ms: median, p99), iterations and evaluation share.

    Each configuration runs closed loop on lwr4plus / paper-circle with mpc.toml's OCP (the reduced rows: their
    formulation's), replanning at `rate_hz` (latency 0: every solver plans the same episode), warm-started as in
    the episode. The converged reference is IPOPT run to 1e-9 at N = 20 on the full OCP (the same optimum as the
    exact Hessian: see tests/test_ocp.py); `m_u_vs_converged_pct` compares episode means. The reduced rows solve
    another OCP; `m_u_vs_own_converged_pct` compares each row with the converged optimum of its own OCP (the full
    rows: the same IPOPT reference; the reduced rows: the reduced SQP run to a step of 1e-10, `REDUCED_CONVERGED`).
    `goals` holds the issue's figures at N = 20: the RTI and converged rows' median solve time over the median
    null-space gradient step (timed in its own episode right before and right after each row: their geometric
    mean), and their m_u means against both references.
    """
    import dataclasses

    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode
    from mpc_mass.formulations import formulations_dir, load_formulation

    base = load_formulation(formulations_dir() / "mpc.toml")
    grad = load_formulation(formulations_dir() / "nullspace_gradient.toml")
    scenario = get_scenario("paper-circle")
    sim = SimSettings(progress=False)
    names = tuple(solvers) if solvers else (*MPC_CONFIGS, *REDUCED_CONFIGS)
    unknown = sorted(set(names) - set(MPC_CONFIGS) - set(REDUCED_CONFIGS))
    if unknown:
        raise ValueError(f"unknown MPC solvers {unknown}; choose among {[*MPC_CONFIGS, *REDUCED_CONFIGS]}")

    def episode(name: str, horizon: int, duration: float, solver_overrides: dict | None = None):
        f = load_formulation(formulations_dir() / f"{REDUCED_CONFIGS[name]}.toml") if name in REDUCED_CONFIGS else base
        s = f.settings
        solver = dataclasses.replace(s.solver, **(solver_overrides or MPC_CONFIGS.get(name, {})))
        settings = dataclasses.replace(s, ocp=dataclasses.replace(s.ocp, horizon=horizon), solver=solver)
        formulation = dataclasses.replace(f, rate_hz=rate_hz, latency_s=0.0, settings=settings)
        return run_episode(scenario.with_overrides(duration_s=duration), formulation, sim)

    converged = {"solver": "ipopt", "hessian": "gauss-newton", "compiled": True, "max_iter": 300, "tol": 1e-9}
    ref = episode("ipopt", 20, duration_s, converged)
    ref_mean = float(np.mean(ref["m_u"]))
    reduced_ref_mean, reduced_ref_stats = None, {}
    if any(name in REDUCED_CONFIGS for name in names):
        reduced_ref = episode(CONVERGED, 20, duration_s, REDUCED_CONVERGED)
        reduced_ref_mean = float(np.mean(reduced_ref["m_u"]))
        ran = reduced_ref["gen_ran"]
        reduced_ref_stats = {"failures": int(np.nanmax(reduced_ref["gen_mpc_failures"])),
                             "iterations_max": int(np.max(reduced_ref["gen_mpc_iterations"][ran]))}
    def gradient_step_ms() -> float:
        g_log = run_episode(scenario.with_overrides(duration_s=duration_s), grad, sim)
        return float(np.median(g_log["gen_ms"][g_log["gen_ran"]]))

    grad_all = []
    rows = []
    after = gradient_step_ms()
    for name in names:
        for horizon in horizons:
            # the gradient step is timed in its own episode right before and right after each row (the geometric
            # mean of the two is the row's denominator), so that a change of the machine's speed during the run
            # (2x within a minute, seen here) hits the row and its denominator alike
            before = after
            log = episode(name, horizon, fatrop_duration_s if name == "fatrop" else duration_s)
            after = gradient_step_ms()
            grad_ms = math.sqrt(before * after)
            grad_all.append(grad_ms)
            ran = log["gen_ran"]
            solve = log["gen_mpc_solve_ms"][ran]
            evals = log["gen_mpc_eval_ms"][ran] if "gen_mpc_eval_ms" in log.columns else None
            m_mean = float(np.mean(log["m_u"]))
            complete = log.duration_s >= duration_s - 1e-9
            own = reduced_ref_mean if name in REDUCED_CONFIGS else ref_mean  # the converged optimum of its own OCP
            rows.append({
                "solver": name, "N": horizon, "solves": int(ran.sum()),
                "solve_median_ms": round(float(np.median(solve)), 3),
                "solve_p99_ms": round(float(np.percentile(solve, 99)), 3),
                "iterations_median": float(np.median(log["gen_mpc_iterations"][ran])),
                "eval_share": (round(float(np.sum(evals) / np.sum(solve)), 3) if evals is not None
                               and np.sum(solve) > 0 else None),
                "failures": int(np.nanmax(log["gen_mpc_failures"])), "m_u_mean": round(m_mean, 4),
                "m_u_vs_converged_pct": round(100 * (m_mean - ref_mean) / ref_mean, 3) if complete else None,
                "m_u_vs_own_converged_pct": (round(100 * (m_mean - own) / own, 3) if complete and own is not None
                                             else None),
                "gradient_step_median_ms": round(grad_ms, 4),
                "gradient_step_before_after_ms": [round(before, 4), round(after, 4)],
                "ratio_to_gradient_step": round(float(np.median(solve)) / grad_ms, 2),
            })
    goals = {}
    for key, name, limit in (("rti", RTI, 3.0), ("converged", CONVERGED, 25.0)):  # the performance issue's goals
        row = next((r for r in rows if r["solver"] == name and r["N"] == 20), None)
        if row is not None:
            goals[key] = {"solver": name, "ratio_to_gradient_step": row["ratio_to_gradient_step"], "goal_ratio": limit,
                          "m_u_vs_converged_pct": row["m_u_vs_converged_pct"],
                          "m_u_vs_own_converged_pct": row["m_u_vs_own_converged_pct"], "goal_pct": 1.0}
    return {"robot": "lwr4plus", "scenario": "paper-circle", "duration_s": duration_s,
            "gradient_step_median_ms": round(float(np.median(grad_all)), 4) if grad_all else None, "rate_hz": rate_hz,
            "converged_reference": {"solver": "ipopt, tol 1e-9", "N": 20, "m_u_mean": round(ref_mean, 4)},
            "reduced_converged_reference": None if reduced_ref_mean is None else {
                "solver": f"{CONVERGED}, tol {REDUCED_CONVERGED['tol']:g}", "N": 20,
                "m_u_mean": round(reduced_ref_mean, 4), **reduced_ref_stats},
            "goals": goals, "rows": rows}


def bench_sweep(sweep_file: str | None = None, workers: tuple[int, ...] = (1, 2)) -> dict:
    """Return the throughput (cells per wall second) of a sweep on LocalClusters of `workers` processes, side by side.

    `sweep_file`: a sweep file or a shipped sweep name (default `smoke`). Each cluster is started, warmed with one cell
    and only then timed (start-up and first imports excluded); every
    run writes to a fresh temporary folder. `same_values` says whether the runs' summary values (wall-clock columns
    aside) agree.
    """
    import tempfile
    from pathlib import Path

    from distributed import Client, LocalCluster

    from mpc_mass.sweep.run import run_sweep
    from mpc_mass.sweep.spec import load_sweep
    from mpc_mass.sweep.spec import sweep_file as find_sweep
    from mpc_mass.sweep.storage import comparable

    path = find_sweep(sweep_file or "smoke")  # a path or a shipped sweep name
    spec = load_sweep(path)
    rows, runs = {}, []
    for n in workers:
        with (tempfile.TemporaryDirectory() as tmp, LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                                 dashboard_address=None) as cluster,
              Client(cluster)):
            run_sweep(spec, Path(tmp) / "warm", scheduler=cluster.scheduler_address, progress=False)  # warm-up
            t0 = time.perf_counter()
            result = run_sweep(spec, Path(tmp) / "timed", scheduler=cluster.scheduler_address, progress=False)
            wall = time.perf_counter() - t0
        rows[n] = [comparable(r) for r in result.rows]
        runs.append({"workers": n, "cells": len(result.rows), "wall_s": wall, "cells_per_s": len(result.rows) / wall})
    base = runs[0]["cells_per_s"]
    for run in runs:
        run["speedup"] = run["cells_per_s"] / base
    values = list(rows.values())
    return {"sweep": str(path), "runs": runs, "same_values": all(v == values[0] for v in values)}


def machine() -> dict:
    """Return the machine's description: CPU model, logical cores, OS, date (UTC), Python and package versions."""
    import datetime
    import platform
    from importlib import metadata
    from pathlib import Path

    cpu = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        models = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                  if line.startswith("model name")]
        cpu = models[0] if models else cpu
    versions = {}
    for package in ("mpc_mass", "casadi", "pin", "numpy", "scipy", "cvxpy", "dask", "distributed"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version(),
            "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M"),
            "load_average": [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else None,
            "packages": versions}


def ratios(result: dict) -> dict[str, float]:
    """Return every ratio of a `bench_all` result, flat (`<bench>.<row>.<ratio>` → value)."""
    out = {}
    for row in result.get("dynamics", {}).get("robots", []):
        out[f"dynamics.{row['name']}.compiled_mu_grad_over_pinocchio_mu"] = row["ratio"]
    for row in result.get("sim", {}).get("rows", []):
        out[f"sim.{row['scenario']}.tick_over_bare_dynamics"] = row["tick_over_bare_dynamics"]
        out[f"sim.{row['scenario']}.tick_over_floor"] = row["tick_over_floor"]
        for key in ("numpy_pairs_over_compiled", "pinocchio_kinematics_over_compiled"):
            if key in row:
                out[f"sim.{row['scenario']}.{key}"] = row[key]
    for row in result.get("mpc", {}).get("rows", []):
        out[f"mpc.{row['solver']}.N{row['N']}.ratio_to_gradient_step"] = row["ratio_to_gradient_step"]
    if "vm_over_compiled" in result.get("oracle", {}):
        out["oracle.vm_over_compiled"] = result["oracle"]["vm_over_compiled"]
    for run in result.get("sweep", {}).get("runs", []):
        out[f"sweep.workers{run['workers']}.speedup"] = run["speedup"]
    return out


def _bench_oracle() -> dict:
    """Return `mpc_mass.bench.oracle.bench_oracle()` (imported on use)."""
    from mpc_mass.bench.oracle import bench_oracle

    return bench_oracle()


def bench_all(horizons: tuple[int, ...] = (20,), robots: list[str] | None = None, batch: int = 2000,
              sim_duration_s: float = 5.0, mpc_duration_s: float = 1.0, sweep_file: str | None = None) -> dict:
    """Return every benchmark of one run (dynamics, sim, mpc, oracle, sweep), their ratios and the machine's
    description.

    A benchmark that fails or cannot run here (e.g. the sweep without a clone's studies/ folder) is recorded as
    {"error": "<exception type>: message"} instead of stopping the others.
    """
    result: dict = {"machine": machine()}
    runs = {
        "dynamics": lambda: bench_dynamics(robots, batch=batch),
        "sim": lambda: bench_sim(sim_duration_s),
        "mpc": lambda: bench_mpc(horizons, duration_s=mpc_duration_s),
        "oracle": _bench_oracle,
        "sweep": lambda: bench_sweep(sweep_file),
    }
    for name, run in runs.items():
        t0 = time.perf_counter()
        try:
            result[name] = run()
        except Exception as exc:  # noqa: BLE001 - one failing benchmark is recorded, the others still run
            result[name] = {"error": f"{type(exc).__name__}: {exc}"}
        result[name]["bench_wall_s"] = round(time.perf_counter() - t0, 1)
    result["ratios"] = ratios(result)
    return result


def write_json(result: dict, path: str) -> None:
    """Write a benchmark result as JSON to `path` atomically (a temporary file in the same folder, then renamed)."""
    import json
    import tempfile
    from pathlib import Path

    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=target.parent, suffix=".tmp", delete=False) as tmp:
        json.dump(result, tmp, indent=1)
    os.replace(tmp.name, target)
