"""Replays of logged episodes: in the browser (`mpc-mass view`, viser) and as animations (`mpc-mass animate`).

Modules: `replay` (a compare run folder read back), `geometry` (robot and human meshes), `tracks` (the scene at
display frames), `server` (the viser viewer), `animate` (matplotlib frames to .gif / .mp4), `browser` (a headless
Chromium over the DevTools protocol, for tests and screenshots), `commands` (the two CLI subcommands).

The names below are imported on first use (PEP 562): the command line imports `commands` without the replay's
heavy dependencies.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

__all__ = ["Episode", "Replay", "ReplayError", "load_replay"]

if TYPE_CHECKING:
    from mpc_mass.viewer.replay import Episode, Replay, ReplayError, load_replay


def __getattr__(name: str):
    """Return a public name of `mpc_mass.viewer.replay`, importing it on first use."""
    if name not in __all__:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module("mpc_mass.viewer.replay"), name)
    globals()[name] = value
    return value
