"""The walk bound's tables on docs/scenarios.md: the committed `mpc-mass walk-bound --json` records under
`paper/walk_bound/` (`mpc_mass.bounds.walk_bound`), one row per record, and the runs they scored."""

from __future__ import annotations

import json
from pathlib import Path

RECORDS = "paper/walk_bound"  # below the repository root


def walk_bound_table(root: Path) -> str:
    """Return the Markdown table of the walk-bound records below `root` (rows by scenario, robot, rotor switch),
    then per record with a scored run (`--run`) that run's table."""
    rows = [json.loads(p.read_text(encoding="utf-8")) for p in sorted((Path(root) / RECORDS).glob("*.json"))]
    rows.sort(key=lambda r: (r["scenario"], r["robot"], not r["rotor_inertia"]))
    lines = ["| scenario | robot | rotor inertia | start posture [m/s] | best constant [m/s] | posture path [m/s] "
             "| free [m/s] | path vs best constant [%] | closest regions (share of samples) |",
             "| :--- | :--- | :--- | ---: | ---: | ---: | ---: | ---: | :--- |"]
    for r in rows:
        regions = ", ".join(f"{name} {100 * share:.0f} %" for name, share in sorted(r["regions"].items(),
                                                                                  key=lambda kv: -kv[1]))
        lines.append(f"| `{r['scenario']}` | `{r['robot']}` | {'on' if r['rotor_inertia'] else 'off'} "
                     f"| {r['start_mean_m_s']:.3f} | {r['constant_mean_m_s']:.3f} | {r['tracking_mean_m_s']:.3f} "
                     f"| {r['free_mean_m_s']:.3f} | {r['tracking_vs_constant_pct']:.1f} | {regions} |")
    for r in rows:
        if "run" not in r:
            continue
        lines += ["", f"`{r['scenario']}` on `{r['robot']}`, its comparison (`mpc-mass compare`, the seed's person, "
                  f"{r['samples'] * r['settings']['step_s']:g} s) scored at each formulation's logged masses: the mean "
                  "allowed speed at the end-effector, its gain over the best constant posture, its share of the "
                  "posture path's room and the lowest allowed speed of the episode (what a constant limit would have "
                  "to keep; `mpc-mass walk-bound --run`):", "",
                  "| formulation | mean allowed speed [m/s] | vs best constant [%] | share of the room [%] "
                  "| lowest allowed speed [m/s] |",
                  "| :--- | ---: | ---: | ---: | ---: |"]
        lines += [f"| `{f['formulation']}` | {f['mean_speed_m_s']:.3f} | {f['vs_constant_pct']:.1f} "
                  f"| {f['share_of_room_pct']:.0f} | {f['lowest_speed_m_s']:.3f} |" for f in r["run"]["formulations"]]
    return "\n".join(lines)
