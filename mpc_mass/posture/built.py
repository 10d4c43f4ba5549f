"""Objects a generator builds once and could share across episodes: OCP transcriptions and their solvers, kept per
process by a key of everything they are built from, so that the episodes and sweep cells of one robot and one
formulation in a worker build them once (an MPC's transcription takes 0.5-0.9 s, its episode a few seconds).

Only stateless objects belong here: an OCP and its `nlpsol` or dense SQP step, whose calls take their warm start
as arguments; a generator's own state (its plan, multipliers, counters) stays on the generator. The cached object
is used by one episode at a time (a worker process runs one task at a time).
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from mpc_mass.model.robots import Robot

T = TypeVar("T")
MAX_BUILT = 8  # transcriptions kept per process (the most recently used)
_BUILT: OrderedDict[str, object] = OrderedDict()


def built_once(kind: str, robot: Robot, parts: tuple, build: Callable[[], T]) -> T:
    """Return `build()` for (`kind`, `robot`, `parts`), built on first use in this process and reused after.

    The key is the robot's `fingerprint` and the repr of every part (frozen settings dataclasses; arrays by their
    bytes), so an object built for other settings, another posture or another robot is never returned.
    """
    key = hashlib.sha256(repr((kind, robot.fingerprint, tuple(
        p.tobytes() if isinstance(p, np.ndarray) else repr(p) for p in parts))).encode()).hexdigest()
    if key in _BUILT:
        _BUILT.move_to_end(key)
        return _BUILT[key]  # type: ignore[return-value]
    value = build()
    _BUILT[key] = value
    while len(_BUILT) > MAX_BUILT:
        _BUILT.popitem(last=False)
    return value


def clear_built() -> None:
    """Forget every built object of this process (the tests' fresh builds)."""
    _BUILT.clear()
