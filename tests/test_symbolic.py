"""The symbolic transcription against Pinocchio's numeric algorithms, on every shipped robot and random trees."""

from __future__ import annotations

import zlib

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from random_urdf import random_urdf, two_arm_torso_urdf

from mpc_mass import SymbolicRobot, load_robot, registry
from mpc_mass.reflected_mass import inverse_apparent_mass, reflected_mass, reflected_mass_gradient_fd

N_CONFIGS = 50
RTOL = 1e-9


def _write(tmp_path_factory, name: str, text: str) -> str:
    path = tmp_path_factory.mktemp("urdf") / f"{name}.urdf"
    path.write_text(text)
    return str(path)


ROBOTS = sorted(registry())
RANDOM = {"random_chain": (1, False), "random_tree": (2, True), "random_tree_b": (3, True)}


@pytest.fixture(scope="module", params=ROBOTS + list(RANDOM) + ["two_arm_torso"])
def case(request, tmp_path_factory):
    """(robot, symbolic robot, frames to test, configurations, velocities, accelerations)."""
    name = request.param
    if name in RANDOM:
        seed, branching = RANDOM[name]
        robot = load_robot(_write(tmp_path_factory, name, random_urdf(seed, n_links=8, branching=branching)))
    elif name == "two_arm_torso":
        robot = load_robot(_write(tmp_path_factory, name, two_arm_torso_urdf()), ee_frame="left_hand")
    else:
        robot = load_robot(name)
    model = robot.model
    # every leaf body frame (tree tips) plus the end-effector
    leaves = {
        f.name
        for f in model.frames
        if f.type == pin.FrameType.BODY
        and f.parentJoint > 0
        and all(model.parents[j] != f.parentJoint for j in range(1, model.njoints))
    }
    frames = sorted(leaves | {robot.ee_frame})
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # stable across processes (hash() is salted per process)
    Q = np.stack([robot.random_q(rng) for _ in range(N_CONFIGS)])
    V = rng.normal(size=(N_CONFIGS, robot.nv))
    A = rng.normal(size=(N_CONFIGS, robot.nv))
    return robot, SymbolicRobot(robot), frames, Q, V, A


def _batch(f: ca.Function, *args: np.ndarray) -> list[np.ndarray]:
    """Evaluate f on N stacked inputs (rows) through Function.map; return one (N, rows, cols) array per output."""
    n = args[0].shape[0]
    outs = f.map(n)(*[a.T for a in args])
    outs = outs if isinstance(outs, tuple) else (outs,)
    result = []
    for i, o in enumerate(outs):
        r, c = f.size_out(i)
        result.append(np.array(o).reshape(r, n, c).transpose(1, 0, 2))  # map concatenates horizontally
    return result


def _close(actual: np.ndarray, expected: np.ndarray, rtol: float = RTOL) -> None:
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def test_frame_placement_and_jacobian(case):
    robot, sym, frames, Q, _, _ = case
    model, data = robot.model, robot.model.createData()
    for frame in frames:
        fid = model.getFrameId(frame)
        Rs, ps = _batch(sym.frame_placement(frame), Q)
        (Js,) = _batch(sym.frame_jacobian(frame), Q)
        for k, q in enumerate(Q):
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            _close(Rs[k], data.oMf[fid].rotation)
            _close(ps[k].ravel(), data.oMf[fid].translation)
            _close(Js[k], J)


def test_mass_matrix_and_inverse(case):
    robot, sym, _, Q, _, _ = case
    model, data = robot.model, robot.model.createData()
    (Ms,) = _batch(sym.mass_matrix(), Q)
    (Minvs,) = _batch(sym.mass_matrix_inverse(), Q)
    for k, q in enumerate(Q):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        Minv = pin.computeMinverse(model, data, q)
        Minv = np.triu(Minv) + np.triu(Minv, 1).T
        _close(Ms[k], M)
        _close(Minvs[k], Minv)


def test_rnea_and_aba(case):
    robot, sym, _, Q, V, A = case
    model, data = robot.model, robot.model.createData()
    (taus,) = _batch(sym.rnea(), Q, V, A)
    T = np.stack([pin.rnea(model, data, q, v, a) for q, v, a in zip(Q, V, A)])
    (accs,) = _batch(sym.aba(), Q, V, T)
    for k in range(len(Q)):
        _close(taus[k].ravel(), T[k])
        _close(accs[k].ravel(), pin.aba(model, data, Q[k], V[k], T[k]))


@pytest.mark.parametrize("definition", ["khatib", "projected"])
def test_reflected_mass_matches_pinocchio(case, definition):
    robot, sym, frames, Q, _, _ = case
    rng = np.random.default_rng(7)
    U = rng.normal(size=(len(Q), 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    for frame in frames:
        (ms,) = _batch(sym.reflected_mass(frame, definition), Q, U)
        expected = np.array([reflected_mass(robot, q, u, frame, definition) for q, u in zip(Q, U)])
        if definition == "projected":
            # The seed value inverts Λ⁻¹: only defined where the point can move in all three directions
            # (a tip carried by one or two joints cannot); compare where Λ⁻¹ is well conditioned.
            ok = np.array([np.linalg.cond(inverse_apparent_mass(robot, q, frame)) < 1e6 for q in Q])
            ms, expected = ms.ravel()[ok], expected[ok]
        np.testing.assert_allclose(ms.ravel(), expected, rtol=RTOL)


@pytest.mark.parametrize("definition", ["khatib", "projected"])
def test_reflected_mass_gradient_matches_finite_differences(case, definition):
    robot, sym, _, Q, _, _ = case
    rng = np.random.default_rng(11)
    U = rng.normal(size=(len(Q), 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    f = sym.reflected_mass_gradient(definition=definition)
    ms, grads = _batch(f, Q, U)
    for k in range(len(Q)):
        fd = reflected_mass_gradient_fd(robot, Q[k], U[k], definition=definition)
        scale = np.linalg.norm(fd)
        assert np.linalg.norm(grads[k].ravel() - fd) <= 1e-6 * max(scale, 1.0), (k, grads[k].ravel(), fd)


def test_seed_definition_never_below_khatib_and_equal_on_eigenvectors(case):
    robot, sym, _, Q, _, _ = case
    rng = np.random.default_rng(3)
    U = rng.normal(size=(len(Q), 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    (kh,) = _batch(sym.reflected_mass(definition="khatib"), Q, U)
    (sd,) = _batch(sym.reflected_mass(definition="projected"), Q, U)
    assert np.all(sd.ravel() >= kh.ravel() * (1 - 1e-12))
    for q in Q[:10]:
        _, vecs = np.linalg.eigh(inverse_apparent_mass(robot, q))
        for e in vecs.T:
            a = float(sym.reflected_mass(definition="khatib")(q, e))
            b = float(sym.reflected_mass(definition="projected")(q, e))
            assert b == pytest.approx(a, rel=1e-8)


def test_reflected_mass_at_attached_point_matches_pinocchio():
    robot = load_robot("lwr4plus")
    sym = SymbolicRobot(robot)
    offset = np.array([0.02, -0.05, 0.12])
    rng = np.random.default_rng(5)
    f = sym.reflected_mass("link_4", offset=offset)
    for _ in range(20):
        q, u = robot.random_q(rng), rng.normal(size=3)
        u /= np.linalg.norm(u)
        assert float(f(q, u)) == pytest.approx(reflected_mass(robot, q, u, "link_4", offset=offset), rel=RTOL)


def test_singular_direction_gives_finite_cap_not_nan():
    """At the stretched LWR (q = 0) the flange cannot move vertically: m_u along z is capped, finite."""
    robot = load_robot("lwr4plus")
    sym = SymbolicRobot(robot)
    q = np.zeros(robot.nq)
    for definition in ("khatib", "projected"):
        m, g = sym.reflected_mass_gradient(definition=definition)(q, [0, 0, 1])
        assert np.isfinite(float(m)) and float(m) >= 1e9
        assert np.all(np.isfinite(np.array(g)))
        assert np.isfinite(reflected_mass(robot, q, [0, 0, 1], definition=definition))


def test_continuous_joint_gradient_is_in_the_tangent_space():
    """For the Jaco's continuous joints, ∇m_u is the derivative with respect to the joint angle θ."""
    robot = load_robot("jaco2")
    sym = SymbolicRobot(robot)
    theta = np.array([4.8, 2.9, 1.0, 4.2, 1.4, 1.3])
    u = np.array([0.6, 0.8, 0.0])
    _, g = sym.reflected_mass_gradient()(robot.q_from_angles(theta), u)
    h = 1e-6
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = h
        fd = (
            reflected_mass(robot, robot.q_from_angles(theta + e), u)
            - reflected_mass(robot, robot.q_from_angles(theta - e), u)
        ) / (2 * h)
        assert float(g[i]) == pytest.approx(fd, rel=1e-6, abs=1e-8)


def test_expressions_stay_small():
    """CRBA + Lᵀ D L keep the 7-DoF reflected mass and its gradient to a few thousand SX nodes."""
    sym = SymbolicRobot(load_robot("lwr4plus"))
    assert sym.reflected_mass_gradient().n_nodes() < 8000
    assert sym.aba().n_nodes() < 6000


def test_compiled_function_matches_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("MPC_MASS_CACHE", str(tmp_path))
    robot = load_robot("ur5")
    vm, cc = SymbolicRobot(robot), SymbolicRobot(robot, compiled=True)
    f_vm, f_cc = vm.reflected_mass_gradient(), cc.reflected_mass_gradient()
    assert f_cc.is_a("external") or not f_vm.is_a("external")
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, u = robot.random_q(rng), np.array([1.0, 0.0, 0.0])
        for a, b in zip(f_vm(q, u), f_cc(q, u)):
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-12, atol=1e-12)
    assert len(list(tmp_path.glob("*.so"))) == 1
    SymbolicRobot(robot, compiled=True).reflected_mass_gradient()  # cached: no second library
    assert len(list(tmp_path.glob("*.so"))) == 1
