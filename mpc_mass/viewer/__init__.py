"""Replays of logged episodes: in the browser (`mpc-mass view`, viser) and as animations (`mpc-mass animate`).

Modules: `replay` (a compare run folder read back), `geometry` (robot and human meshes), `tracks` (the scene at
display frames), `server` (the viser viewer), `animate` (matplotlib frames to .gif / .mp4), `browser` (a headless
Chromium over the DevTools protocol, for tests and screenshots), `commands` (the two CLI subcommands).
"""

from mpc_mass.viewer.replay import Episode, Replay, ReplayError, load_replay

__all__ = ["Episode", "Replay", "ReplayError", "load_replay"]
