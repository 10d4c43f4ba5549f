"""The QP's backends: one DPP problem; the generated solver agrees with plain cvxpy, is cached, coexists, degrades."""

from __future__ import annotations

import dataclasses
import importlib
import types
import warnings

import numpy as np
import pytest
from control_support import ENERGY, ee_energy_bound, home_pose, nearby_pose, random_state, solve

import mpc_mass.control.codegen as codegen
from mpc_mass.control import QPError, QPSettings, TaskReference, TorqueQP
from mpc_mass.model.compile import cache_dir

pytest_plugins = ("control_support",)  # its fixtures: robot, generated, closed_loop, plain


def documented_cpg_solve(qp: TorqueQP, values: dict) -> tuple[np.ndarray, str]:
    """Return (x, status) by cvxpygen's documented route, `problem.solve(method="CPG")`, on qp's generated module."""
    module = importlib.import_module(f"{qp._backend.folder.name}.cpg_solver")  # imported by the backend already
    qp.qp.problem.register_solve("CPG", module.cpg_solve)
    qp.qp.assign(values)
    qp.qp.problem.solve(method="CPG", **qp._backend.options)
    return qp.qp.x.value, qp.qp.problem.status


def agreeing_ticks(robot, fast_qp: TorqueQP, reference: TorqueQP, rng, atol: float, n: int = 10):
    """Yield (q, v, target, q_des, bound, the reference's result) of n random ticks (the EE energy row on every
    other one) after asserting that `fast_qp` and `reference` both solve them to the same a and τ (atol)."""
    for k in range(n):
        q, v = random_state(robot, rng)
        target = nearby_pose(robot, q, rng)
        q_des = robot.q_from_angles(robot.angles(robot.q_home) + rng.uniform(-0.3, 0.3, robot.nv))
        bound = ee_energy_bound(robot, q, v, rng.normal(size=3), 0.5) if k % 2 else None
        fast = solve(fast_qp, q, v, target, q_des, np.zeros(robot.nv), bound)
        ref = solve(reference, q, v, target, q_des, np.zeros(robot.nv), bound)
        assert fast.status == ref.status == "optimal", (fast.solver_status, ref.solver_status)
        np.testing.assert_allclose(fast.a, ref.a, atol=atol)
        np.testing.assert_allclose(fast.tau, ref.tau, atol=atol)
        yield q, v, target, q_des, bound, ref


def test_problem_is_dpp_and_a_qp(robot):
    for settings in (QPSettings(solver="osqp"), dataclasses.replace(ENERGY, solver="osqp")):
        problem = TorqueQP(robot, settings).qp.problem
        assert problem.is_dpp() and problem.is_qp()


def test_generated_and_plain_solvers_agree(robot, generated, plain):
    """Same a, τ (1e-5) from the generated solver, its documented CPG route and plain cvxpy (Clarabel)."""
    for q, v, target, q_des, bound, ref in agreeing_ticks(robot, generated, plain, np.random.default_rng(4), 1e-5):
        tick = generated.prepare(generated.state(q, v), TaskReference(target, q_des, np.zeros(robot.nv)), bound)
        x, status = documented_cpg_solve(generated, tick.values)
        assert status == "solved"
        np.testing.assert_allclose(x[: robot.nv], ref.a, atol=1e-5)


def test_generated_solver_is_cached(robot, generated):
    assert generated.backend == "cvxpygen-osqp"
    folder = generated._backend.folder
    assert folder.parent == cache_dir() and folder.name.startswith("qp_")
    before = sorted(p.name for p in cache_dir().glob("qp_*"))
    stamp = (folder / "cpg_solver.py").stat().st_mtime_ns
    again = TorqueQP(robot, generated.settings)
    assert again.backend == "cvxpygen-osqp" and again._backend.folder == folder
    # cached: nothing regenerated, no new solver folder
    assert sorted(p.name for p in cache_dir().glob("qp_*")) == before
    assert (folder / "cpg_solver.py").stat().st_mtime_ns == stamp


def test_auto_is_the_dense_backend_and_a_failed_generation_is_an_error(robot, monkeypatch):
    def broken(*args, **kwargs):
        raise ImportError("no cvxpygen here")

    monkeypatch.setattr(codegen, "load_generated", broken)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        qp = TorqueQP(robot, QPSettings(solver="auto"))
        TorqueQP(robot, QPSettings(solver="osqp"))  # an explicit plain solver never warns
    assert qp.backend == "daqp"
    result = solve(qp, robot.q_home, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv))
    assert result.status == "optimal" and result.backend == "daqp"
    with pytest.raises(QPError, match="no cvxpygen here"):
        TorqueQP(robot, QPSettings(solver="cvxpygen"))


def test_two_generated_solvers_coexist_in_one_process(robot, generated):
    """The default problem (no energy rows) and the energy one: two generated modules, both usable."""
    default = TorqueQP(robot, QPSettings(solver="cvxpygen"))
    assert codegen.structure_key(default.qp) != codegen.structure_key(generated.qp)
    for qp in (default, generated):
        result = solve(qp, robot.q_home, np.zeros(robot.nv), home_pose(robot), robot.q_home, np.zeros(robot.nv))
        assert result.status == "optimal" and result.backend == "cvxpygen-osqp"
        np.testing.assert_allclose(result.a, 0.0, atol=1e-4)  # at rest on target: (nearly) hold still


def test_dense_daqp_backend_agrees_with_clarabel_with_energy_and_contact_rows(robot, plain):
    """The condensed QP on a (DAQP) gives Clarabel's a and τ on the full [a; τ] problem (1e-6), with the EE energy
    row on every other tick, and with contact-pair energy rows that bind (checked: their slack is ~0)."""
    dense = TorqueQP(robot, dataclasses.replace(ENERGY, solver="daqp"))
    assert dense.backend == "daqp" and TorqueQP(robot).backend == "daqp"  # "auto" is the dense backend
    rng = np.random.default_rng(11)
    assert len(list(agreeing_ticks(robot, dense, plain, rng, 1e-6))) == 10
    rows = dataclasses.replace(QPSettings(energy_rows=2), solver="daqp"), dataclasses.replace(
        QPSettings(energy_rows=2), solver="clarabel")
    dense, reference = (TorqueQP(robot, s) for s in rows)
    bound_rows = 0
    for _ in range(10):
        q, v = random_state(robot, rng)
        target = nearby_pose(robot, q, rng)
        state = dense.state(q, v)
        G_a = rng.normal(size=(2, robot.nv))
        # an upper bound below the unconstrained optimum's G_a a, so the rows bind
        free = solve(TorqueQP(robot, QPSettings(solver="clarabel")), q, v, target, q, np.zeros(robot.nv))
        rows_bound = types.SimpleNamespace(G_a=G_a, h=G_a @ free.a - 0.5)
        fast = dense.solve(state, TaskReference(target, q, np.zeros(robot.nv)), rows_bound)
        ref = reference.solve(reference.state(q, v), TaskReference(target, q, np.zeros(robot.nv)), rows_bound)
        assert fast.status == ref.status == "optimal", (fast.solver_status, ref.solver_status)
        # Clarabel's interior point ends ~1e-6 relative from a binding face; the active set is exact: as close,
        # and its objective (the one QP's, evaluated by cvxpy) no higher
        np.testing.assert_allclose(fast.a, ref.a, rtol=1e-5, atol=1e-6)
        assert objective(reference, fast) <= objective(reference, ref) * (1 + 1e-9)
        bound_rows += int(np.min(rows_bound.h - G_a @ fast.a) < 1e-3 * (1 + np.max(np.abs(rows_bound.h))))
    assert bound_rows >= 8


def objective(qp: TorqueQP, result) -> float:
    """Return the QP's objective (cvxpy's expression, parameters as last assigned) at the result's [a; τ]."""
    qp.qp.x.value = np.concatenate([result.a, result.tau])
    return float(qp.qp.problem.objective.value)
