"""`mpc-mass paper`: the seed's Fig. 2, the comparison figures and `results.md`, regenerated from the toolkit alone.

One `mpc_mass.compare.run_compare` call (into `<out>/compare/`) runs every
formulation of the plan on `lwr4plus` / `paper-circle` with the oracle bounds;
every figure and table is built from its outputs (rows, logs, `oracle/*.csv`):

| file (PNG and PDF, 300 dpi) | what |
|---|---|
| `fig2_seed.*` | the seed's Fig. 2: (a) `fixed`, (b) `nullspace_gradient`; m_u, d, θ against time, its ranges |
| `formulation_<name>.*` | the same panels for every formulation, with the oracle's lower bound and [oracle, worst] |
| `formulations_mass.*` | m_u of every formulation side by side, each with its oracle bounds |
| `tradeoff.*` | mean m_u against compute time per tick (`mpc_mass.plots.episode.plot_tradeoff`) |
| `allowed_speed.*` | ISO/TS 15066 maximum relative speed per body region at each formulation's max and mean m_u |
| `definitions.*` | Khatib and seed definitions of m_u along the `fixed` episode |
| `timeseries.csv` | the plotted time series, decimated to 50 Hz |

and `results.md` (beside the folder when it is called `figures`, i.e.
`paper/figures` → `paper/results.md`, else inside it): the tables behind every
figure and a fenced ```json block, a flat dict of named numbers (units in
the names: `fixed_m_u_max_kg`, `speed_at_max_chest_fixed_m_s`, …).

Numbers quoted in the hand-written `paper/paper.md` are tagged
`**2.61 kg**<!--fixed_m_u_max_kg-->` and checked by `check_tagged_numbers`.

Modules: this one runs the plan (`write_paper`, `draw_paper`); `mpc_mass.paper.figures` draws the figures,
`mpc_mass.paper.results` computes the numbers and writes results.md; the style is `mpc_mass.plots.style`'s and the
tables' columns `mpc_mass.episode.columns`'. The names tests, notebooks and the CLI import from here stay importable.

Plans: the full run uses the scenario's duration (20 s, one circle of the
human) and every formulation of `FULL_FORMULATIONS`; `fast` runs the
`FAST_FORMULATIONS` (no IPOPT or fatrop MPC: each costs 3–7 s of wall time
per simulated second here) for `FAST_DURATION_S` with sparse oracle samples.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from mpc_mass.compare import CompareRequest, run_compare
from mpc_mass.episode.logs import EpisodeLog, write_atomic
from mpc_mass.episode.provenance import package_versions
from mpc_mass.formulations import formulations_dir
from mpc_mass.model.robots import load_robot
from mpc_mass.paper.figures import (
    FIGURE_TITLES,
    plot_allowed_speed,
    plot_definitions,
    plot_episode_panels,
    plot_mass_grid,
    plot_tradeoff_colored,
)
from mpc_mass.paper.parts import carry_parts
from mpc_mass.paper.results import (
    DEFINITION,
    SCENARIO,
    SEED_RANGES_KG,
    paper_values,
    read_bounds_csv,
    results_markdown,
    rigid_values,
    speed_tables,
    timeseries_csv_text,
)
from mpc_mass.paper.sweeps import sweeps_dir, sweeps_part, with_sweeps
from mpc_mass.plots.style import (
    PAPER_RC,
    SINGLE_COLUMN_IN,
    save_figure,
)

FIG2_FORMULATIONS = ("fixed", "nullspace_gradient")
# every shipped formulation of hold tasks, in the comparison's order (the path ones run in `mpc-mass paper --moving`)
FULL_FORMULATIONS = ("fixed", "fixed_best", "nullspace_gradient", "nullspace_gradient_motion", "oracle_tracking", "mpc",
                     "mpc_rti", "mpc_fatrop", "mpc_rti_fast", "mpc_fast", "nullspace_gradient_tuned")
FAST_FORMULATIONS = ("fixed", "nullspace_gradient", "oracle_tracking", "mpc_rti")
FAST_DURATION_S = 1.5
FAST_ORACLE_EVERY_S = 0.75
FULL_ORACLE_EVERY_S = 0.5


@dataclass(frozen=True)
class PaperPlan:
    """What one paper run simulates: formulation names, duration (s, None: the scenario's), oracle spacing (s)."""

    formulations: tuple[str, ...]
    duration_s: float | None
    oracle_every_s: float

    @classmethod
    def of(cls, fast: bool) -> PaperPlan:
        """Return the fast plan (tests) or the full one (the paper)."""
        if fast:
            return cls(FAST_FORMULATIONS, FAST_DURATION_S, FAST_ORACLE_EVERY_S)
        return cls(FULL_FORMULATIONS, None, FULL_ORACLE_EVERY_S)


def default_results_md(out: Path) -> Path:
    """Return where results.md goes: beside `out` when it is called `figures` (paper/figures → paper/), else in it."""
    out = Path(out)
    return out.parent / "results.md" if out.name == "figures" else out / "results.md"



def _save(fig, out: Path, stem: str) -> list[Path]:
    """Save `fig` as out/stem.pdf and out/stem.png (300 dpi, atomic); return both paths."""
    paths = [out / f"{stem}.pdf", out / f"{stem}.png"]
    for path in paths:
        save_figure(fig, path)  # closes the figure; a closed figure still saves
    return paths


def draw_paper(out: Path, rows: Sequence[Mapping], logs: Mapping[str, EpisodeLog],
               bounds: Mapping[str, Mapping[str, np.ndarray]], *, fast: bool, oracle_every_s: float,
               results_md: Path, compare_dir: Path, echo: Callable[[str], None] = print,
               rigid_rows: Sequence[Mapping] = ()) -> dict:
    """Draw every figure into `out`, write timeseries.csv and results.md from one comparison's outputs (and the
    seed's formulations without rotor inertia, `rigid_rows`); return them."""
    names = list(logs)
    figures: list[Path] = []
    with plt.rc_context(PAPER_RC):
        fig2 = {n: FIGURE_TITLES[n] for n in FIG2_FORMULATIONS if n in logs}
        figures += _save(plot_episode_panels(logs, fig2, seed_ranges=SEED_RANGES_KG), out, "fig2_seed")
        for name in names:
            fig = plot_episode_panels(logs, {name: name}, bounds=bounds, width_in=SINGLE_COLUMN_IN)
            figures += _save(fig, out, f"formulation_{name}")
        figures += _save(plot_mass_grid(logs, bounds), out, "formulations_mass")
        figures += _save(plot_tradeoff_colored(rows), out, "tradeoff")
        figures += _save(plot_allowed_speed(speed_tables(rows)), out, "allowed_speed")
        figures += _save(plot_definitions(logs["fixed"]), out, "definitions")
    write_atomic(out / "timeseries.csv", timeseries_csv_text(logs))
    values = paper_values(rows, logs, bounds, load_robot(str(rows[0]["robot"])),
                          duration_s=float(rows[0]["duration_s"]), seed=int(rows[0]["seed"]),
                          oracle_every_s=oracle_every_s)
    config = json.loads((compare_dir / "config.json").read_text(encoding="utf-8"))
    values.update({f"{f['name']}_rate_hz": float(f["rate_hz"]) for f in config["formulations"]})
    values.update(rigid_values(rigid_rows))
    try:
        compare_label = compare_dir.relative_to(results_md.parent).as_posix()
    except ValueError:
        compare_label = compare_dir.as_posix()
    text = results_markdown(values, names, robot=str(rows[0]["robot"]), fast=fast, versions=package_versions(),
                            compare_dir=compare_label)
    if not fast:  # the committed sweeps and the parts with their own commands belong to the full paper
        text = with_sweeps(text, *sweeps_part(sweeps_dir(results_md)))
        if results_md.is_file():
            text = carry_parts(results_md.read_text(encoding="utf-8"), text)
    write_atomic(results_md, text)
    echo(f"wrote {len(figures)} figure files to {out}/ and {results_md}")
    return {"out": out, "results_md": results_md, "figures": figures, "timeseries": out / "timeseries.csv",
            "compare_dir": compare_dir, "values": values, "rows": list(rows)}


RIGID_DIR = "compare-rigid"  # the seed's formulations with `rotor_inertia = False` (config.json, summary.csv)
PAPER_WORKERS = 2  # formulations run in parallel (results do not depend on it; the wall-clock columns do)
# the seed's experiment replayed (`mpc-mass animate`'s scene): fixed beside the seed's gradient
REPLAY_FILE = "seed_replay.gif"
REPLAY_FORMULATIONS = ("fixed", "nullspace_gradient")
REPLAY_FPS = 5.0
REPLAY_SPEED = 2.0


def write_paper(out: Path = Path("paper/figures"), fast: bool = False, results_md: Path | None = None,
                echo: Callable[[str], None] = print, keep_logs: bool = False) -> dict:
    """Run the comparison into `out/compare/`, then every paper figure (PNG + PDF) into `out` and results.md.

    Returns the paths (`out`, `results_md`, `figures`, `timeseries`, `compare_dir`), the json `values` and the
    summary `rows`. `fast`: the test plan (short episodes, no IPOPT / fatrop MPC). `keep_logs`: keep the per-tick
    logs of `out/compare/logs/` (≈15 MB per formulation for 20 s), deleted once the figures are drawn otherwise.
    """
    out = Path(out)
    results_md = Path(results_md) if results_md is not None else default_results_md(out)
    # checked before the episodes run (minutes), not when the files are written at the end
    if out.exists() and not out.is_dir():
        raise ValueError(f"the figures' folder {out} is an existing file")
    if results_md.is_dir():
        raise ValueError(f"results file {results_md} is a folder; give the path of the results.md to write")
    out.mkdir(parents=True, exist_ok=True)  # an unwritable place fails here (OSError), not after the episodes
    plan = PaperPlan.of(fast)
    files = tuple(str(formulations_dir() / f"{name}.toml") for name in plan.formulations)
    compare_dir = out / "compare"
    request = CompareRequest(formulations=files, scenario=SCENARIO, duration_s=plan.duration_s, definition=DEFINITION,
                             out=str(compare_dir), oracle=True, oracle_every_s=plan.oracle_every_s,
                             workers=PAPER_WORKERS)
    rows, logs, _ = run_compare(request, echo=echo)
    bounds = {name: read_bounds_csv(compare_dir / "oracle" / f"{name}.csv") for name in logs}
    rigid_rows: list = []
    if not fast:  # the seed's own numbers come from its lab's model: the reproduction without rotor inertia too
        rigid = dataclasses.replace(
            request, formulations=tuple(str(formulations_dir() / f"{n}.toml") for n in FIG2_FORMULATIONS),
            out=str(out / RIGID_DIR), oracle=False, rotor_inertia=False)
        rigid_rows, _, _ = run_compare(rigid, echo=echo)
        shutil.rmtree(out / RIGID_DIR / "logs", ignore_errors=True)
    echo("drawing the figures")
    result = draw_paper(out, rows, logs, bounds, fast=fast, oracle_every_s=plan.oracle_every_s, results_md=results_md,
                        compare_dir=compare_dir, echo=echo, rigid_rows=rigid_rows)
    result["replay"] = write_seed_replay(compare_dir, out / REPLAY_FILE, echo=echo)
    if not keep_logs:
        shutil.rmtree(compare_dir / "logs", ignore_errors=True)
    return result


def write_seed_replay(compare_dir: Path, path: Path, echo: Callable[[str], None] = print) -> Path:
    """Write the seed experiment's animation (`fixed` beside `nullspace_gradient`, `REPLAY_FPS` frames/s at
    `REPLAY_SPEED` times real time) from the comparison's logs to `path` (.gif); return the path."""
    from mpc_mass.viewer.animate import write_animation
    from mpc_mass.viewer.replay import load_replay

    echo(f"animating {', '.join(REPLAY_FORMULATIONS)} into {path.name}")
    replay = load_replay(compare_dir, REPLAY_FORMULATIONS)
    return write_animation(replay, path, fps=REPLAY_FPS, speed=REPLAY_SPEED)
