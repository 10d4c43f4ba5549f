"""The timing of `mpc-mass bench`: medians of wall times, calls interleaved round by round, per-round ratios."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_time_us(fn: Callable[[], object], per_call: int = 1, repeats: int = 15) -> float:
    """Return the median over `repeats` of the wall time of `fn()` divided by `per_call` (µs)."""
    fn()  # warm-up
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) / per_call)
    return float(np.median(samples) * 1e6)


def interleaved_times_us(fns: dict[str, tuple[Callable[[], object], int]], rounds: int = 15, rotate: bool = False
                         ) -> dict[str, np.ndarray]:
    """Return per-round wall times (µs per evaluation) of each `name: (fn, evaluations per call)`, the calls
    interleaved round by round so that a change of the machine's speed during the run hits every one alike
    (`rotate`: each round starts one name later, so that none is always timed first)."""
    for fn, _ in fns.values():
        fn()  # warm-up
    out: dict[str, list[float]] = {name: [] for name in fns}
    names = list(fns)
    for r in range(rounds):
        for name in (names[r % len(names):] + names[:r % len(names)]) if rotate else names:
            fn, per_call = fns[name]
            t0 = time.perf_counter()
            fn()
            out[name].append((time.perf_counter() - t0) / per_call * 1e6)
    return {name: np.array(t) for name, t in out.items()}


def per_round_ratios(numerator: np.ndarray, denominator: np.ndarray) -> dict[str, float]:
    """Return the median, min and max over rounds of each round's own ratio numerator/denominator (rounded to 1e-4)."""
    r = np.asarray(numerator, dtype=float) / np.asarray(denominator, dtype=float)
    return {"ratio": round(float(np.median(r)), 4), "ratio_min": round(float(np.min(r)), 4),
            "ratio_max": round(float(np.max(r)), 4)}
