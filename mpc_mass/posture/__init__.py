"""Posture generators: one module per formulation, each proposing (q_des, v_des) to the shared QP.

A generator module `mpc_mass.posture.<name>` defines

* `Settings`: a frozen dataclass of its parameters (units in the field comments),
  validated in `__post_init__`, filled from the formulation TOML's `[settings]`;
* `make_generator(robot, settings, context) -> PostureGenerator` (`mpc_mass.posture.base`:
  `make_step(observation) -> PostureReference` and `counters()`).

The simulator calls `make_step(observation)` at the generator's own rate and
holds the last reference in between (do-mpc style: the generator and the
simulator meet only there).
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType

from mpc_mass.posture.base import (
    CONTEXT_DEFINITION,
    ID_NEUTRAL_DEFAULT,
    BindingPair,
    Context,
    Observation,
    Plan,
    PostureGenerator,
    PostureReference,
)

NOT_GENERATORS = frozenset({"base"})  # modules of this package that are not formulations


def available() -> tuple[str, ...]:
    """Return the names of the generator modules shipped in `mpc_mass.posture`."""
    return tuple(
        sorted(
            m.name
            for m in pkgutil.iter_modules(__path__)
            if not m.name.startswith("_") and m.name not in NOT_GENERATORS
        )
    )


def generator_module(name: str) -> ModuleType:
    """Return the module of generator `name`; raise listing the available generators."""
    if name not in available():
        raise ValueError(f"unknown posture generator {name!r}; available: {list(available())}")
    return importlib.import_module(f"{__name__}.{name}")


def free_axes_refusal(generator: str, settings: object) -> str | None:
    """Return why generator `generator` with `settings` refuses a task that frees a tool axis (its module's optional
    `free_axes_refusal(settings)`), None when it takes one."""
    refusal = getattr(generator_module(generator), "free_axes_refusal", None)
    return refusal(settings) if refusal is not None else None


__all__ = [
    "BindingPair",
    "CONTEXT_DEFINITION",
    "ID_NEUTRAL_DEFAULT",
    "Context",
    "Observation",
    "Plan",
    "PostureGenerator",
    "PostureReference",
    "available",
    "free_axes_refusal",
    "generator_module",
]
