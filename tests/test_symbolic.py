"""The symbolic transcription against Pinocchio's numeric algorithms, on every shipped robot and random trees."""

from __future__ import annotations

import zlib

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest
from random_urdf import random_urdf, two_arm_torso_urdf

from mpc_mass import SymbolicRobot, load_robot, registry
from mpc_mass.model.reflected_mass import (
    inverse_apparent_mass,
    reflected_mass,
    reflected_mass_from_inverse,
    reflected_mass_gradient_fd,
    reflected_masses_along,
)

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


def _full_rank_frames(robot, frames, Q) -> list[str]:
    """The frames whose J_v (Pinocchio) has rank 3 at the first configuration: the point can move in 3 directions."""
    model, data = robot.model, robot.model.createData()
    return [
        frame
        for frame in frames
        if np.linalg.matrix_rank(
            pin.computeFrameJacobian(model, data, Q[0], model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)[:3], tol=1e-9
        )
        == 3
    ]


# cases where no body is carried by joints that can move it in three directions (checked in the test)
NO_FULL_RANK_POINT = {"random_tree_b"}


@pytest.mark.parametrize("definition", ["khatib", "projected"])
def test_reflected_mass_matches_pinocchio(case, definition):
    robot, sym, frames, Q, _, _ = case
    rng = np.random.default_rng(7)
    U = rng.normal(size=(len(Q), 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    if definition == "projected":
        # The seed value inverts Λ⁻¹: only defined where the point can move in all three directions
        # (a tip carried by one or two joints cannot); compare on the frames where J_v has rank 3.
        full = _full_rank_frames(robot, frames, Q)
        if robot.name in NO_FULL_RANK_POINT:
            assert not full
            pytest.skip("no body of this tree can move in three directions: the projected value is unbounded")
        assert full, "no frame with a full-rank Λ⁻¹ to compare the projected definition on"
        frames = full
    compared = 0
    for frame in frames:
        (ms,) = _batch(sym.reflected_mass(frame, definition), Q, U)
        expected = np.array([reflected_mass(robot, q, u, frame, definition) for q, u in zip(Q, U)])
        ms = ms.ravel()
        if definition == "projected":
            ok = np.array([np.linalg.cond(inverse_apparent_mass(robot, q, frame)) < 1e6 for q in Q])
            assert ok.sum() >= 0.9 * len(Q), (frame, int(ok.sum()))  # random configurations are rarely singular
            ms, expected = ms[ok], expected[ok]
        np.testing.assert_allclose(ms, expected, rtol=RTOL)
        compared += len(ms)
    assert compared >= 0.9 * len(Q) * len(frames) >= 45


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


def _pinocchio_inverse_mass(robot, q, frame):
    """Λ⁻¹ = J M⁻¹ Jᵀ from Pinocchio's CRBA and frame Jacobian, by numpy (no Cholesky, no clamp)."""
    model, data = robot.model, robot.model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    J = pin.computeFrameJacobian(model, data, q, model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)[:3]
    return J @ np.linalg.solve(M, J.T)


def _unclamped_definitions(robot, q, frame, U):
    """(projected, khatib, Λ⁻¹) with no cap: uᵀ(J M⁻¹ Jᵀ)⁻¹u and 1/(uᵀ J M⁻¹ Jᵀ u)."""
    A = _pinocchio_inverse_mass(robot, q, frame)
    return np.einsum("ki,ij,kj->k", U, np.linalg.inv(A), U), 1 / np.einsum("ki,ij,kj->k", U, A, U), A


def test_projected_at_least_khatib_on_unclamped_values_and_the_clamp_does_not_act(case):
    """Cauchy–Schwarz on the raw values, (uᵀA⁻¹u)(uᵀAu) ≥ 1, and the library's (clamped) values equal the raw ones."""
    robot, sym, frames, Q, _, _ = case
    rng = np.random.default_rng(13)
    U = rng.normal(size=(len(Q), 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    checked = 0
    for frame in _full_rank_frames(robot, frames, Q):
        (sd,) = _batch(sym.reflected_mass(frame, "projected"), Q, U)
        (kh,) = _batch(sym.reflected_mass(frame, "khatib"), Q, U)
        for k, q in enumerate(Q):
            proj, khat, A = _unclamped_definitions(robot, q, frame, U[k : k + 1])
            if np.linalg.cond(A) > 1e6:
                continue
            assert proj[0] * (U[k] @ A @ U[k]) >= 1 - 1e-9  # Cauchy–Schwarz, no clamp involved
            assert proj[0] >= khat[0] * (1 - 1e-9)
            # regular configuration: the clamp does not act, both paths give the raw values
            assert float(sd[k].ravel()[0]) == pytest.approx(proj[0], rel=1e-8)
            assert float(kh[k].ravel()[0]) == pytest.approx(khat[0], rel=1e-9)
            assert reflected_mass_from_inverse(A, U[k], "projected")[0] == pytest.approx(proj[0], rel=1e-8)
            assert reflected_mass_from_inverse(A, U[k], "khatib")[0] == pytest.approx(khat[0], rel=1e-12)
            # the simulator's single-direction pair: the same raw values
            assert reflected_masses_along(A, U[k]) == pytest.approx((khat[0], proj[0]), rel=1e-8)
            checked += 1
    if robot.name in NO_FULL_RANK_POINT:
        assert checked == 0
    else:
        assert checked >= 45


def test_clamp_acts_only_on_a_rank_deficient_inverse_mass():
    """Λ⁻¹ = R diag(a, b, c) Rᵀ by hand: regular → the exact values; c = 0 → the Khatib cap and the projected floor."""
    rng = np.random.default_rng(17)
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    a, b, c = 0.4, 0.15, 0.05  # 1/kg
    regular = R @ np.diag([a, b, c]) @ R.T
    U = rng.normal(size=(20, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    W = U @ R  # u in the eigenbasis
    np.testing.assert_allclose(reflected_mass_from_inverse(regular, U, "khatib"), 1 / (W**2 @ [a, b, c]), rtol=1e-12)
    np.testing.assert_allclose(
        reflected_mass_from_inverse(regular, U, "projected"), W**2 @ [1 / a, 1 / b, 1 / c], rtol=1e-10
    )
    singular = np.diag([a, b, 0.0])  # the point cannot move along z
    z, in_plane = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.8, 0.0])
    assert reflected_mass_from_inverse(singular, z, "khatib")[0] == pytest.approx(1e12, rel=1e-12)
    assert reflected_mass_from_inverse(singular, z, "projected")[0] >= 1e12
    # in the range of a rank-deficient Λ⁻¹ the adjugate quotient is 0/0: the clamp returns the Khatib value
    assert reflected_mass_from_inverse(singular, in_plane, "projected")[0] == pytest.approx(
        1 / (0.36 * a + 0.64 * b), rel=1e-12
    )
    # the simulator's single-direction pair clamps the same way
    assert reflected_masses_along(singular, z)[0] == pytest.approx(1e12, rel=1e-12)
    assert reflected_masses_along(singular, in_plane) == pytest.approx((1 / (0.36 * a + 0.64 * b),) * 2, rel=1e-12)
    for k in range(len(U)):
        expected = (1 / (W[k] ** 2 @ [a, b, c]), W[k] ** 2 @ [1 / a, 1 / b, 1 / c])
        assert reflected_masses_along(regular, U[k]) == pytest.approx(expected, rel=1e-10)


PLANAR_ARM = """<robot name="planar">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.2 0 0"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.15 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="3"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="3"/></joint>
  <link name="tip"/>
  <joint name="tool" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>
"""


def test_symbolic_clamp_acts_on_a_planar_arm(tmp_path):
    """Two z joints: Λ⁻¹ has rank 2 everywhere; along z the Khatib cap, in the plane the projected = the 2-D Khatib."""
    path = tmp_path / "planar.urdf"
    path.write_text(PLANAR_ARM)
    robot = load_robot(str(path), ee_frame="tip")
    sym = SymbolicRobot(robot)
    khatib, projected = sym.reflected_mass("tip", "khatib"), sym.reflected_mass("tip", "projected")
    q = np.array([0.3, 1.1])
    A = _pinocchio_inverse_mass(robot, q, "tip")
    assert np.all(A[2] == 0) and np.linalg.matrix_rank(A) == 2
    u = np.array([0.6, 0.8, 0.0])
    assert float(khatib(q, [0, 0, 1])) == pytest.approx(1e12, rel=1e-12)
    assert float(projected(q, [0, 0, 1])) >= 1e12
    assert float(projected(q, u)) == pytest.approx(1 / (u @ A @ u), rel=1e-9)
    assert float(khatib(q, u)) == pytest.approx(1 / (u @ A @ u), rel=1e-9)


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
    """The articulated-body pass keeps the 7-DoF reflected mass and its gradient under 3000 SX nodes (2457; the
    CRBA + Lᵀ D L route took 5038), and CRBA + Lᵀ D L keep the forward dynamics to a few thousand."""
    sym = SymbolicRobot(load_robot("lwr4plus"))
    assert sym.reflected_mass_gradient().n_nodes() < 3000
    assert sym.aba().n_nodes() < 6000


def test_compiled_function_matches_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("MPC_MASS_CACHE", str(tmp_path))
    robot = load_robot("ur5")
    vm, cc = SymbolicRobot(robot), SymbolicRobot(robot, compiled=True)
    f_vm, f_cc = vm.reflected_mass_gradient(), cc.reflected_mass_gradient()
    assert f_cc.is_a("External") and not f_vm.is_a("External")
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, u = robot.random_q(rng), np.array([1.0, 0.0, 0.0])
        for a, b in zip(f_vm(q, u), f_cc(q, u)):
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-12, atol=1e-12)
    assert len(list(tmp_path.glob("*.so"))) == 1
    SymbolicRobot(robot, compiled=True).reflected_mass_gradient()  # cached: no second library
    assert len(list(tmp_path.glob("*.so"))) == 1


def test_the_cache_key_holds_the_cpu_for_native_code(tmp_path, monkeypatch):
    """A library built with -march=native for one CPU is never loaded on another: the key holds the CPU's flags."""
    from mpc_mass.model import compile as compile_module

    monkeypatch.setenv("MPC_MASS_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    f = ca.Function("cpu_key_probe", [x], [ca.sin(x) * x])
    native = compile_module.NATIVE_CFLAGS
    compile_module.compile_function(f, flags=native)
    monkeypatch.setattr(compile_module, "cpu_description", lambda: "another CPU\nflags : sse2")
    g = compile_module.compile_function(f, flags=native)
    assert len(list(tmp_path.glob("cpu_key_probe_*.so"))) == 2
    assert float(g(0.5)) == pytest.approx(np.sin(0.5) * 0.5, rel=1e-15)
    portable = compile_module.compile_function(f, flags=("-O2", "-fPIC", "-shared"))
    monkeypatch.setattr(compile_module, "cpu_description", lambda: "a third CPU")
    compile_module.compile_function(f, flags=("-O2", "-fPIC", "-shared"))  # portable code: the CPU is not in its key
    assert len(list(tmp_path.glob("cpu_key_probe_*.so"))) == 3
    assert float(portable(0.5)) == pytest.approx(float(g(0.5)), rel=1e-15)


def test_compiled_functions_are_portable_unless_native_is_asked_for(monkeypatch):
    """The default flags name no CPU and forbid fused multiply-adds; MPC_MASS_NATIVE=1 asks for this CPU's code, and
    the flags in use are what a result records."""
    from mpc_mass.episode.provenance import package_versions
    from mpc_mass.model import compile as compile_module

    monkeypatch.delenv("MPC_MASS_NATIVE", raising=False)
    flags = compile_module.compile_flags()
    assert "-ffp-contract=off" in flags and not any(f.startswith("-march") for f in flags)
    assert package_versions()["compile_flags"] == " ".join(flags)
    monkeypatch.setenv("MPC_MASS_NATIVE", "1")
    assert "-march=native" in compile_module.compile_flags()
    assert package_versions()["compile_flags"] == "-O2 -march=native -fPIC -shared"


def test_portable_compiled_gradient_equals_the_virtual_machine_bit_for_bit(tmp_path, monkeypatch):
    """Without contraction and CPU-specific code, the compiled m_u and gradient are the CasADi VM's to the last bit
    on random postures (the same operations in the same order): what makes results the same on every CPU."""
    monkeypatch.setenv("MPC_MASS_CACHE", str(tmp_path))
    monkeypatch.delenv("MPC_MASS_NATIVE", raising=False)
    robot = load_robot("lwr4plus")
    f_vm = SymbolicRobot(robot, compiled=False).reflected_mass_gradient()
    f_cc = SymbolicRobot(robot, compiled=True).reflected_mass_gradient()
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, u = robot.random_q(rng), rng.normal(size=3)
        u /= np.linalg.norm(u)
        for a, b in zip(f_vm(q, u), f_cc(q, u)):
            assert np.array_equal(np.array(a), np.array(b))
