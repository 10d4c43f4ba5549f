"""The walk bound's table on docs/scenarios.md: the committed `mpc-mass walk-bound --json` records under
`paper/walk_bound/` (`mpc_mass.bounds.walk_bound`), one row per record."""

from __future__ import annotations

import json
from pathlib import Path

RECORDS = "paper/walk_bound"  # below the repository root


def walk_bound_table(root: Path) -> str:
    """Return the Markdown table of the walk-bound records below `root` (rows by robot, then rotor switch)."""
    rows = [json.loads(p.read_text(encoding="utf-8")) for p in sorted((Path(root) / RECORDS).glob("*.json"))]
    rows.sort(key=lambda r: (r["robot"], not r["rotor_inertia"]))
    lines = ["| robot | rotor inertia | start posture [m/s] | best constant [m/s] | posture path [m/s] | free [m/s] "
             "| path vs best constant [%] | closest regions (share of samples) |",
             "| :--- | :--- | ---: | ---: | ---: | ---: | ---: | :--- |"]
    for r in rows:
        regions = ", ".join(f"{name} {100 * share:.0f} %" for name, share in sorted(r["regions"].items(),
                                                                                  key=lambda kv: -kv[1]))
        lines.append(f"| `{r['robot']}` | {'on' if r['rotor_inertia'] else 'off'} | {r['start_mean_m_s']:.3f} "
                     f"| {r['constant_mean_m_s']:.3f} | {r['tracking_mean_m_s']:.3f} | {r['free_mean_m_s']:.3f} "
                     f"| {r['tracking_vs_constant_pct']:.1f} | {regions} |")
    return "\n".join(lines)
