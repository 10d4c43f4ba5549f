"""The compiled pair law (`mpc_mass.safety.kernel`) against the NumPy law (`contact_pairs`), which the other safety
tests check against Pinocchio, coal and brute force: every output of every pair to 1e-9, on random states that
reach every branch, and tick by tick on a short episode of every shipped scenario."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from mpc_mass.episode.scenarios import get_scenario, scenario_names
from mpc_mass.episode.simulate import SimSettings, run_episode
from mpc_mass.formulations import load_formulation
from mpc_mass.model.capsules import CapsuleSet
from mpc_mass.model.link_capsules import LinkCapsules
from mpc_mass.model.robots import load_robot
from mpc_mass.safety import kernel
from mpc_mass.safety.contact import Surface
from mpc_mass.safety.iso15066 import body_regions
from mpc_mass.safety.layer import Actuation, PairContext, Pairs, SafetySettings, contact_pairs, robot_bodies

RTOL = 1e-9


def assert_same_pairs(want: Pairs, got: Pairs) -> None:
    """Assert every field of two `Pairs` equal: integers, flags and names exactly, numbers to RTOL (inf alike)."""
    assert want.region == got.region
    for field in dataclasses.fields(Pairs):
        if field.name == "region":
            continue
        if getattr(want, field.name) is None or getattr(got, field.name) is None:  # the retreat without actuation
            assert getattr(want, field.name) is None and getattr(got, field.name) is None, field.name
            continue
        a, b = np.asarray(getattr(want, field.name)), np.asarray(getattr(got, field.name))
        assert a.shape == b.shape, field.name
        if a.dtype.kind in "biu":
            assert np.array_equal(a, b), field.name
            continue
        finite = np.isfinite(a)
        assert np.array_equal(finite, np.isfinite(b)) and np.array_equal(a[~finite], b[~finite]), field.name
        err = np.abs(a[finite] - b[finite]) / np.maximum(1.0, np.abs(a[finite]))
        assert err.size == 0 or err.max() <= RTOL, (field.name, err.max())


SETTINGS = (  # every branch of the law: contact types, ISO's mass, the clamped approach, a_h = inf, no braking
    SafetySettings(),
    SafetySettings(contact="quasi_static", robot_mass="iso_constant", latency_margin=False),
    SafetySettings(contact="transient", clamped_approach="free_contact", human_accel_max_m_s2=math.inf),
    SafetySettings(clamped_approach="free_contact", braking_fraction=0.0, contact_range_m=0.4,
                   tool_contact_area_cm2=1.0, tool_radius_m=0.04),
)


def _random_human(rng: np.random.Generator, regions: tuple[str, ...], n: int = 12) -> tuple[CapsuleSet, np.ndarray]:
    """Return n random capsules around the arm, some just above the bench, and their end-point velocities (m/s)."""
    centre = rng.uniform([-0.7, -0.7, 0.6], [0.7, 0.7, 1.5], (n, 3))
    centre[: n // 3, 2] = rng.uniform(0.76, 0.82, n // 3)  # just above the bench top (z 0.75 m): clamped pushes
    axis = rng.normal(size=(n, 3)) * rng.uniform(0.0, 0.2, (n, 1))
    names = tuple(rng.choice(regions, n))
    back = tuple(rng.choice(regions) if rng.random() < 0.5 else None for _ in range(n))
    caps = CapsuleSet(tuple(range(n)), names, centre - axis, centre + axis, rng.uniform(0.0, 0.1, n), back,
                      forward=np.array([np.cos(a := rng.uniform(0, 2 * np.pi)), np.sin(a), 0.0]))
    return caps, rng.normal(scale=0.6, size=(n, 2, 3))


def test_the_compiled_law_equals_the_numpy_law_on_random_states_through_every_branch():
    robot = load_robot("lwr4plus")
    model, data = robot.model, robot.model.createData()
    geometry = LinkCapsules(robot)
    frames = tuple(model.getFrameId(seg.joint) for seg in geometry.segments)
    bench = Surface("bench", (0.0, 0.0, 0.725), (0.6, 0.6, 0.025))
    rng = np.random.default_rng(11)
    regions = body_regions()
    seen = dict.fromkeys(("clamped", "stop", "no_stop", "back", "immobile", "no_retreat", "no_actuation"), 0)
    laws = [kernel.PairKernel(s) for s in SETTINGS]
    for trial in range(48):
        settings, law = SETTINGS[trial % len(SETTINGS)], laws[trial % len(SETTINGS)]
        q, v = robot.random_q(rng), rng.normal(scale=0.5, size=robot.nv)
        pin.forwardKinematics(model, data, q, v, np.zeros(robot.nv))
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, q)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(model, data, q, v, np.zeros(robot.nv))
        lo, hi = -rng.uniform(1.0, 60.0, robot.nv), rng.uniform(1.0, 60.0, robot.nv)
        if trial % 3 == 1:  # no acceleration box: the retreat's closed form uncut
            lo, hi = np.full(robot.nv, -np.inf), np.full(robot.nv, np.inf)
        if trial % 7 == 3:
            lo[2] = 0.5  # a = 0 infeasible: no retreat claimed
        actuation = None if trial % 9 == 5 else Actuation(M, h, robot.tau_max, lo, hi)
        context = PairContext((bench,), actuation, age_s=rng.choice([0.0, 0.03]), reaction_s=1e-3,
                              uncertainty_m=rng.choice([0.0, 0.02]), iso_mass_kg=9.5)
        bodies = robot_bodies(model, data, v, robot.ee_frame_id, geometry.capsules(data), frames,
                              settings.tool_radius_m)
        human, ends = _random_human(rng, regions)
        chol = np.linalg.cholesky(M)
        want = contact_pairs(bodies, chol, v, human, ends, settings, context)
        assert_same_pairs(want, law(bodies, chol, v, human, ends, context))
        seen["clamped"] += int(want.clamping.sum())
        seen["stop"] += int(np.sum(np.isfinite(want.v_stop) & (want.v_stop > 0)))
        seen["no_stop"] += int(np.sum(want.v_stop == 0))
        seen["back"] += sum(r != human.regions[k] for r, k in zip(want.region, want.capsule))
        seen["immobile"] += int(np.sum(np.isinf(want.v_allowed)))
        seen["no_retreat"] += int(actuation is not None and lo[2] > 0)
        seen["no_actuation"] += int(actuation is None)
    assert min(seen.values()) > 0, seen  # every branch was compared


def test_a_point_cloud_goes_to_the_numpy_law_and_a_bad_law_name_is_refused():
    cloud = dataclasses.replace(CapsuleSet.points(np.zeros((3, 3))), regions=("unknown",) * 3)
    assert not kernel.PairKernel(SafetySettings()).supports(cloud)
    with pytest.raises(ValueError, match="pair_law.*'numpy'"):
        kernel.pair_law(SafetySettings(), "fortran")


@pytest.mark.parametrize("name", scenario_names())
def test_every_shipped_scenario_gives_the_same_pairs_tick_by_tick_and_the_same_episode(name, monkeypatch):
    """Each pair law call of a 0.1 s episode (NumPy law) is recomputed by the kernel; then the episode run with the
    kernel gives the same log."""
    reference = kernel.contact_pairs
    laws: dict[int, kernel.PairKernel] = {}
    calls = []

    def both(bodies, chol_M, v, human, ends, settings, context=PairContext()):
        want = reference(bodies, chol_M, v, human, ends, settings, context)
        law = laws.setdefault(id(settings), kernel.PairKernel(settings))
        assert_same_pairs(want, kernel.PairKernel.__call__(law, bodies, chol_M, v, human, ends, context))
        calls.append(len(want.d))
        return want

    monkeypatch.setattr(kernel, "contact_pairs", both)
    scenario = get_scenario(name).with_overrides(duration_s=0.1)
    fixed = load_formulation("fixed")
    numpy_log = run_episode(scenario, fixed, SimSettings(progress=False, pair_law="numpy"))
    assert len(calls) >= 100 and min(calls) > 0
    monkeypatch.setattr(kernel, "contact_pairs", reference)
    compiled_log = run_episode(scenario, fixed, SimSettings(progress=False))
    path = ("path_s",) if scenario.task.kind == "path" else ()
    for column in ("q", "v", "tau", "m_u", "binding_v_allowed", "binding_m_R", "speed_ratio_true") + path:
        np.testing.assert_allclose(compiled_log[column], numpy_log[column], rtol=RTOL, atol=1e-12, err_msg=column)
