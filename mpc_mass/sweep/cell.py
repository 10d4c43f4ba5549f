"""One sweep cell as a pure task: run its episode, summarise it, write its files; return its summary row."""

from __future__ import annotations

import functools
import json
from pathlib import Path

from mpc_mass.sweep.spec import Cell
from mpc_mass.sweep.storage import write_cell


@functools.lru_cache(maxsize=8)
def _robot(name: str, payload, base_position_m: tuple[float, float, float], rotor_inertia: bool | None = None):
    """Return the robot `name` with a scenario's payload (or None) on its base position (world, m) and its rotor
    switch, built once per process (a Robot is read-only during an episode)."""
    from mpc_mass.episode.scenarios import build_robot

    return build_robot(name, payload, base_position_m, rotor_inertia)


def run_cell(cell: Cell, out: str) -> dict:
    """Run `cell`'s episode, write `cells/<id>.parquet` and `cells/<id>.json` under `out`; return its summary row.

    With `cell.randomise`, the human's `[human.random]` parameters are drawn from the seed
    (`mpc_mass.episode.randomise`) and reported as columns `human_<key>`. Deterministic: the row depends only on the
    cell (simulated latency), not on the process or what ran before, apart from the wall-clock columns
    (`storage.WALL_CLOCK_COLUMNS`).
    """
    from mpc_mass.episode.metrics import summarize
    from mpc_mass.episode.randomise import randomised
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import SimSettings, run_episode

    scenario = get_scenario(cell.scenario).with_overrides(duration_s=cell.duration_s, seed=cell.seed,
                                                          robot=cell.robot)
    drawn = {}
    if cell.randomise:
        scenario, drawn = randomised(scenario)
    robot = _robot(scenario.robot, scenario.payload, tuple(scenario.base_position_m), scenario.rotor_inertia)
    log = run_episode(scenario, cell.formulation, SimSettings(definition=cell.definition, progress=False), robot)
    summary = summarize(log, robot, formulation=cell.formulation.name, scenario=scenario.name,
                        definition=cell.definition, seed=scenario.seed)
    row = {"cell_id": cell.id, "variant": cell.variant,
           "overrides": json.dumps(dict(cell.overrides), sort_keys=True),
           **summary, **{f"human_{k}": v for k, v in drawn.items()},
           "generator_notes": len(log.notes), "wall_time_s": log.wall_time_s}
    record = {"id": cell.id, "cell": cell.describe(), "human_params": scenario.human.params, "row": row,
              "notes": list(log.notes)}
    write_cell(Path(out), cell.id, record, log)
    return row
