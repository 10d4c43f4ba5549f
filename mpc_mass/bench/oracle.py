"""`mpc-mass bench oracle`: the oracle's search per instant with its NLP compiled to C against the virtual machine."""

from __future__ import annotations

import functools

import numpy as np

from mpc_mass.bench.timing import interleaved_times_us


def bench_oracle(scenario: str = "paper-circle", instants: int = 6, rounds: int = 3) -> dict:
    """Return the wall time (ms) of the oracle's lowest and highest m_u at one instant (`Oracle.minimize` and
    `maximize`, hinted with the scenario's start, as `compare` scores a log) with the compiled NLP and on the CasADi
    virtual machine, side by side: each round times every direction with both, in an order rotated from round to
    round; the times are medians over the rounds, the ratio the median of the rounds' own ratios; `max_m_u_diff_kg`
    is the largest difference of their optima (kg)."""
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.model.oracle import Oracle

    sc = get_scenario(scenario)
    robot = sc.load_robot()
    target, q0 = sc.task_and_start(robot, "scenario")
    angles = np.linspace(0.0, 2.0 * np.pi, instants, endpoint=False)  # the person around the arm, slightly below
    directions = [np.array([np.cos(a), np.sin(a), -0.2]) / np.hypot(1.0, 0.2) for a in angles]
    oracles = {"compiled": Oracle(robot), "virtual_machine": Oracle(robot, compiled=False)}

    found: dict[str, list[float]] = {}  # per oracle, its last call's lowest and highest m_u in every direction, kg

    def search(name: str) -> None:
        oracle = oracles[name]
        found[name] = [r.m_u for u in directions
                       for r in (oracle.minimize(target, u, [q0]), oracle.maximize(target, u, [q0]))]

    # the warm-up call of each builds its NLPs (compiles them on an empty cache) and the manifold's starts
    times = interleaved_times_us({name: (functools.partial(search, name), instants) for name in oracles},
                                 rounds=rounds, rotate=True)
    compiled, vm = times["compiled"] / 1e3, times["virtual_machine"] / 1e3  # ms per instant
    return {"scenario": scenario, "robot": sc.robot, "instants": instants, "rounds": rounds,
            "starts": len(oracles["compiled"].manifold_starts(target)) + 1,
            "compiled_ms_per_instant": round(float(np.median(compiled)), 2),
            "vm_ms_per_instant": round(float(np.median(vm)), 2),
            "vm_over_compiled": round(float(np.median(vm / compiled)), 2),
            "max_m_u_diff_kg": float(np.max(np.abs(np.subtract(found["compiled"], found["virtual_machine"]))))}
