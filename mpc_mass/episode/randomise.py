"""Per-seed randomisation of the human: distributions of `[human.params]` keys, drawn from the scenario's seed.

A scenario declares them in `[human.random]`, one key of `[human.params]` per line::

    [human.random]
    radius = { uniform = [1.0, 1.4] }                      # m, uniform on [low, high)
    speed = { normal = [0.38, 0.05], clip = [0.25, 0.5] }  # m/s, Gaussian (mean, std), optionally clipped
    phase0 = { uniform = [0.0, 6.283185307179586] }        # rad
    dwell = { choice = [1.0, 2.0, 3.0] }                   # one of the values, equally likely
    # also { log_uniform = [low, high] } (0 < low < high): log-uniform on [low, high)

Randomisation applies only when asked (`randomised(scenario)`; a sweep with `randomise = true`): a scenario run
as it is keeps its declared `[human.params]`, so the shipped experiments are unchanged. The draws are a pure
function of (seed, key): their stream (`HUMAN_STREAM`) is independent of the sensor's noise and dropout streams,
and adding a key does not change the others' draws.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass

import numpy as np

KINDS = ("uniform", "log_uniform", "normal", "choice")
HUMAN_STREAM = 0x4855  # "HU": the human's own seed-sequence key, not the sensor's (seed, tick) / (seed, w, 0xD809)


class DistributionError(ValueError):
    """A `[human.random]` entry that cannot be used; the message names the file, the key and the valid kinds."""


@dataclass(frozen=True)
class Distribution:
    """One parameter's distribution: `kind` (`KINDS`) with its `args` and an optional `clip`."""

    kind: str
    args: tuple[float, ...]  # uniform, log_uniform: (low, high); normal: (mean, std); choice: the values
    clip: tuple[float, float] | None = None  # normal only: (low, high)

    def draw(self, rng: np.random.Generator) -> float:
        """Return one sample (the parameter's unit)."""
        if self.kind == "uniform":
            return float(rng.uniform(*self.args))
        if self.kind == "log_uniform":
            return float(np.exp(rng.uniform(*np.log(self.args))))
        if self.kind == "normal":
            value = float(rng.normal(*self.args))
            return value if self.clip is None else float(np.clip(value, *self.clip))
        return float(self.args[int(rng.integers(len(self.args)))])

    def support(self) -> tuple[float, float]:
        """Return the (low, high) bounds a sample lies in (normal without clip: (-inf, inf))."""
        if self.kind in ("uniform", "log_uniform"):
            return self.args[0], self.args[1]
        if self.kind == "normal":
            return self.clip if self.clip is not None else (-math.inf, math.inf)
        return min(self.args), max(self.args)


def _numbers(value, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not value or any(isinstance(v, bool) or not isinstance(v, int | float)
                                                       for v in value):
        raise DistributionError(f"{where}: expected a list of numbers, got {value!r}")
    if not all(math.isfinite(v) for v in value):
        raise DistributionError(f"{where}: expected finite numbers, got {value!r}")
    return tuple(float(v) for v in value)


def parse_distribution(table, where: str) -> Distribution:
    """Return the `Distribution` of one `[human.random]` entry; `where` names the file and key in errors."""
    if not isinstance(table, dict):
        raise DistributionError(f"{where}: expected an inline table with one of {list(KINDS)}, e.g."
                                f" {{ uniform = [1.0, 1.4] }}, got {table!r}")
    kinds = [k for k in table if k in KINDS]
    unknown = sorted(set(table) - {*KINDS, "clip"})
    if unknown or len(kinds) != 1:
        raise DistributionError(f"{where}: expected exactly one distribution kind of {list(KINDS)} (and `clip` with"
                                f" normal), got keys {sorted(table)}")
    kind = kinds[0]
    args = _numbers(table[kind], f"{where}.{kind}")
    clip = None
    if "clip" in table:
        if kind != "normal":
            raise DistributionError(f"{where}.clip: only a normal distribution takes clip, not {kind!r}")
        clip = _numbers(table["clip"], f"{where}.clip")
        if len(clip) != 2 or not clip[0] < clip[1]:
            raise DistributionError(f"{where}.clip: expected [low, high] with low < high, got {table['clip']!r}")
    if kind in ("uniform", "log_uniform") and (len(args) != 2 or not args[0] < args[1]):
        raise DistributionError(f"{where}.{kind}: expected [low, high] with low < high, got {table[kind]!r}")
    if kind == "log_uniform" and not args[0] > 0:
        raise DistributionError(f"{where}.log_uniform: expected 0 < low, got {table[kind]!r}")
    if kind == "normal" and (len(args) != 2 or not args[1] > 0):
        raise DistributionError(f"{where}.normal: expected [mean, std] with std > 0, got {table[kind]!r}")
    return Distribution(kind, args, clip)


def parse_random(table, params: dict, where: str) -> dict[str, Distribution]:
    """Return the distributions of a `[human.random]` table; each key must be a key of `[human.params]`."""
    if not isinstance(table, dict):
        raise DistributionError(f"{where}: expected a table ([human.random]), got {table!r}")
    unknown = sorted(set(table) - set(params))
    if unknown:
        raise DistributionError(f"{where}: key(s) {unknown} are not keys of [human.params]; valid keys:"
                                f" {sorted(params)}")
    for key, value in params.items():
        if key in table and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise DistributionError(f"{where}.{key}: only numeric parameters can be randomised, got {value!r}")
    return {key: parse_distribution(value, f"{where}.{key}") for key, value in table.items()}


def check_random(table, motion: str, params: dict, where: str) -> dict[str, Distribution]:
    """Return the parsed `[human.random]` table, checked: each parameter's finite support bounds build the motion."""
    from mpc_mass.human import make_motion

    random = parse_random(table, params, where)
    for key, dist in random.items():
        for bound in dist.support():
            if math.isfinite(bound):
                try:
                    make_motion(motion, **{**params, key: bound})
                except (ValueError, TypeError) as exc:
                    raise DistributionError(f"{where}.{key}: the bound {bound} of its support gives an invalid"
                                            f" {motion!r} motion: {exc}") from None
    return random


def human_rng(seed: int, key: str) -> np.random.Generator:
    """Return the generator of parameter `key` for `seed` (its own stream: not the sensor's, not another key's)."""
    return np.random.default_rng((int(seed), HUMAN_STREAM, zlib.crc32(key.encode())))


def draw_params(random: dict[str, Distribution], seed: int) -> dict[str, float]:
    """Return one draw of every randomised parameter for `seed` (each key from its own stream)."""
    return {key: dist.draw(human_rng(seed, key)) for key, dist in sorted(random.items())}


def randomised(scenario, seed: int | None = None):
    """Return (the scenario with its human's `[human.random]` parameters drawn from `seed`, the drawn values).

    `seed` defaults to the scenario's seed. A scenario without `[human.random]` comes back unchanged with {}.
    """
    human = scenario.human
    if not human.random:
        return scenario, {}
    drawn = draw_params(human.random, scenario.seed if seed is None else seed)
    human = dataclasses.replace(human, params={**human.params, **drawn})
    return dataclasses.replace(scenario, human=human), drawn
