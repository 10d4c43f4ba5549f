"""The column registry: one `Column` per summary column (and per derived value of the paper's tables).

Every table reads it: `mpc_mass.episode.metrics` (summary.csv's column order), `mpc_mass.compare` (summary.csv,
the columns whose best value is marked), `mpc_mass.compare_cli` (the compare table's headers and formats, the
generator counters' lines) and `mpc_mass.paper.results` (results.md's headers, formats and json keys).

Kinds: `id` (what was run: formulation, robot, seed, …), `measure` (a number of the episode), `counter`
(a posture generator's own count, `EpisodeLog.counters`; a name not registered here is a counter too:
an integer, lower is better) and `paper` (a per-formulation value results.md derives from the logs,
not a summary.csv column).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

Kind = Literal["id", "measure", "counter", "paper"]
UNIT_SUFFIXES = MappingProxyType({"kg": "_kg", "mm": "_mm", "deg": "_deg", "ms": "_ms", "%": "_pct", "s": "_s",
                                  "m": "_m", "m/s": "_m_s"})


@dataclass(frozen=True)
class Column:
    """One column: name, unit, format spec, label (text tables), description, direction, paper header / format.

    `label` and `fmt` are the compare table's (`mpc-mass compare`); `paper_label` and `paper_fmt` those of
    results.md when they differ (the paper quotes fewer decimals and longer headers). A label may leave out
    what the column before it says: the m_u columns read `m_u min [kg]`, `max [kg]`, `mean [kg]`.
    """

    name: str
    unit: str  # "" for a ratio or a name
    fmt: str
    label: str
    description: str
    lower_is_better: bool | None = None  # None: no direction (identifiers)
    mark_best: bool = False  # the compare table marks the row with the best value
    kind: Kind = "measure"
    paper_label: str | None = None
    paper_fmt: str | None = None

    @property
    def paper_header(self) -> str:
        """Return the header of this column in results.md's tables."""
        return self.paper_label if self.paper_label is not None else self.label

    @property
    def paper_spec(self) -> str:
        """Return the format spec of this column in results.md's tables."""
        return self.paper_fmt if self.paper_fmt is not None else self.fmt

    @property
    def json_key(self) -> str:
        """Return the key suffix of this column in results.md's json block: the name, with its unit if not in it."""
        suffix = UNIT_SUFFIXES.get(self.unit, "")
        return self.name if not suffix or self.name.endswith(suffix) else self.name + suffix


def _id(name: str, label: str, description: str, fmt: str = "s", unit: str = "") -> Column:
    return Column(name, unit, fmt, label, description, kind="id")


def _ticks(name: str, label: str, paper_label: str, description: str) -> Column:
    return Column(name, "ticks", "d", label, description, True, paper_label=paper_label, paper_fmt=".0f")


def _counter(name: str, label: str, description: str) -> Column:
    return Column(name, "", "d", label, description, True, kind="counter")


COLUMNS: tuple[Column, ...] = (  # in summary.csv's order; counters follow, in the order the rows have them
    _id("formulation", "formulation", "the formulation's name (its TOML's `name`)"),
    _id("robot", "robot", "robot name"),
    _id("scenario", "scenario", "scenario name"),
    _id("definition", "definition", "reflected-mass definition: khatib or projected"),
    _id("seed", "seed", "random seed of the episode", "d"),
    _id("duration_s", "duration [s]", "simulated duration", "g", "s"),
    Column("m_u_min", "kg", ".3f", "m_u min [kg]", "lowest reflected mass along u over the episode", True,
           paper_fmt=".2f"),
    Column("m_u_max", "kg", ".3f", "max [kg]", "highest reflected mass along u over the episode", True, True,
           paper_fmt=".2f"),
    Column("m_u_mean", "kg", ".3f", "mean [kg]", "mean reflected mass along u over the ticks", True, True,
           paper_fmt=".2f"),
    Column("m_u_true_max", "kg", ".3f", "true max [kg]", "highest reflected mass along the direction to the true"
           " human (m_u scores the perceived one; equal under perfect perception)", True, paper_fmt=".2f"),
    Column("m_u_true_mean", "kg", ".3f", "true mean [kg]", "mean reflected mass along the direction to the true"
           " human over the ticks", True, paper_fmt=".2f"),
    Column("pose_error_max_mm", "mm", ".3f", "pose err [mm]", "largest end-effector position error", True, True,
           paper_label="pose err max [mm]"),
    Column("orientation_error_max_deg", "deg", ".4f", "orient err [deg]", "largest end-effector orientation error",
           True, paper_label="orient. err max [deg]", paper_fmt=".3f"),
    _ticks("joint_limit_violations", "q lim viol", "q-limit viol. [ticks]", "ticks with a joint outside its limits"),
    Column("joint_speed_limit_fraction", "", ".3f", "at v lim", "share of the ticks with some joint at ≥ 99 % of its"
           " speed limit", True),
    _ticks("torque_limit_violations", "tau lim viol", "τ-limit viol. [ticks]",
           "ticks where the QP asked for more than the torque limit"),
    _ticks("energy_violations", "E viol", "energy viol. [ticks]",
           "ticks where the energy toward the human exceeded its ISO/TS 15066 limit"),
    _ticks("qp_failures", "QP fail", "QP fail [ticks]", "ticks where no QP solver returned optimal"),
    _ticks("qp_rescues", "QP rescues", "QP rescues [ticks]", "ticks solved by a fallback QP solver"),
    _ticks("qp_one_row", "QP 1 row", "QP one row [ticks]", "ticks whose safety rows together were infeasible, "
           "solved with the least-slack pair's row alone"),
    Column("generator_calls", "calls", "d", "gen calls", "posture generator calls", kind="id"),
    Column("failed_calls_pct", "%", ".1f", "failed calls [%]", "generator calls that raised or reported a failed"
           " solve, % of its calls", True, paper_label="failed calls [%]"),
    _id("failed_calls_flag", "flag >5 % fail", "more than 5 % of the generator's calls failed", ""),
    Column("generator_failures", "", "d", "gen fail", "posture generator calls that raised", True,
           paper_label="gen. fail", paper_fmt=".0f"),
    Column("generator_time_median_ms", "ms", ".3f", "gen med [ms]", "median time of a posture generator call",
           True, True, paper_label="generator median [ms]"),
    Column("generator_time_p99_ms", "ms", ".3f", "gen p99 [ms]", "99th percentile of a posture generator call",
           True, paper_label="generator p99 [ms]"),
    Column("latency_s", "s", "g", "latency [s]", "declared compute latency: a reference takes effect this much"
           " simulated time after its observation", kind="id"),
    Column("budget_s", "s", "g", "budget [s]", "wall time a generator call may take: the declared latency, at least"
           " one control tick (wall-clock mode: one generator period)", kind="id"),
    Column("budget_misses", "calls", "d", "budget miss", "generator calls whose wall time exceeded the declared"
           " latency (at least one control period)", True, paper_label="budget misses [calls]", paper_fmt=".0f"),
    _id("realtime_ok", "real time", "at most 1 % of the generator calls missed their budget on this machine", ""),
    Column("qp_time_median_ms", "ms", ".3f", "QP med [ms]", "median time of the torque QP", True,
           paper_label="QP median [ms]"),
    Column("realtime_factor", "", ".2f", "RT factor", "simulated s per wall-clock s of the closed loop", False,
           paper_label="real-time factor"),
    _id("qp_backend", "QP backend", "the torque QP's solver"),
    Column("m_u_oracle_mean", "kg", ".3f", "oracle mean [kg]", "mean of the oracle's lowest m_u over the samples",
           True, paper_fmt=".2f"),
    Column("oracle_gap_mean_pct", "%", ".1f", "gap to oracle [%]", "mean of 100 (m_u - oracle)/oracle over the samples",
           True, True),
    Column("range_position_mean", "", ".2f", "range pos", "mean place of m_u in [oracle, worst]: 0 oracle, 1 worst",
           True, paper_label="range pos [0–1]"),
    Column("oracle_failures", "samples", "d", "oracle fail", "oracle samples where no start converged", True,
           paper_label="oracle fail [samples]", paper_fmt=".0f"),
    Column("m_u_clairvoyant_mean", "kg", ".3f", "clairvoyant mean [kg]", "the clairvoyant bound's mean m_u over its"
           " knots (`mpc-mass clairvoyant RUN_DIR`)", True),
    Column("gap_to_clairvoyant_pct", "%", ".1f", "gap to clairvoyant [%]", "100 (mean m_u_true at the bound's knots -"
           " bound)/bound", True),
    Column("m_u_clairvoyant_max", "kg", ".3f", "clairvoyant max [kg]", "the max-m_u clairvoyant bound over its knots"
           " (`mpc-mass clairvoyant RUN_DIR --objective max`)", True),
    Column("gap_to_clairvoyant_max_pct", "%", ".1f", "max gap to clairvoyant [%]", "100 (max m_u_true at the bound's"
           " knots - bound)/bound", True),
    Column("m_u_reduction_vs_fixed_max_pct", "%", ".1f", "max vs fixed [%]", "reduction of max m_u against fixed",
           False),
    Column("m_u_reduction_vs_fixed_mean_pct", "%", ".1f", "mean vs fixed [%]", "reduction of mean m_u against fixed",
           False),
    Column("m_u_reduction_vs_fixed_best_max_pct", "%", ".1f", "max vs fixed_best [%]",
           "reduction of max m_u against fixed_best (the best constant posture), when it ran", False),
    Column("m_u_reduction_vs_fixed_best_mean_pct", "%", ".1f", "mean vs fixed_best [%]",
           "reduction of mean m_u against fixed_best (the best constant posture), when it ran", False),
    # moving tasks (path scenarios only; absent from a hold task's row)
    Column("task_time_s", "s", ".2f", "task time [s]", "time to finish the scenario's cycles (extrapolated from the"
           " progress when unfinished: see task_unfinished)", True, True),
    _id("task_unfinished", "unfinished", "the cycles were not finished within the duration: task_time_s is"
        " extrapolated (duration × length / covered length)", ""),
    Column("path_speed_mean", "m/s", ".3f", "path speed [m/s]", "mean path speed ṡ until the task ended", False),
    Column("speed_limited_fraction", "", ".3f", "limited", "share of the ticks until the task ended where the"
           " safety layer cut the path speed below what the profile allowed", True),
    Column("binding_clamping_fraction", "", ".3f", "clamp bound", "share of the speed-limited ticks whose binding"
           " pair was a clamping contact (the rest: free)", None),
    Column("binding_links", "links", "d", "bound links", "how many robot bodies (links, tool) were the binding pair"
           " on some speed-limited tick", None, paper_fmt=".0f"),
    Column("path_error_max_mm", "mm", ".2f", "path err [mm]", "largest distance of the end-effector from the path's"
           " target", True),
    # every task: the safety layer's pairs, against the true human (`mpc_mass.safety.layer`)
    Column("min_distance_m", "m", ".3f", "min dist [m]", "smallest surface distance between the robot's candidate"
           " bodies (every link and the tool) and the true human", False),
    Column("contact_violations", "ticks", "d", "contact viol", "ticks with a pair in contact (d <= the contact"
           " tolerance) whose energy exceeds E_max, against the true human", True, paper_label="contact viol. [ticks]",
           paper_fmt=".0f"),
    Column("contact_violations_person", "ticks", "d", "of them person", "of those, ticks where the robot's own"
           " closing speed was within what the limit leaves it beside the person's (the person's doing)", None,
           paper_label="person-driven [ticks]", paper_fmt=".0f"),
    Column("ssm_violations", "ticks", "d", "SSM viol", "ticks where the robot point of some pair closed faster than"
           " that pair's allowed speed (it could not have stopped or touched within E_max), against the true human",
           True, paper_label="SSM viol. [ticks]", paper_fmt=".0f"),
    Column("speed_ratio_max", "", ".3f", "v/v_allowed max", "largest robot closing speed / allowed closing speed over"
           " the ticks and pairs, against the true human", True),
    _counter("mpc_failures", "failed MPC solves", "a failed solve keeps the previous plan"),
    _counter("oracle_search_failures", "failed oracle searches", "no start converged; the previous q_des is kept"),
    Column("m_u_reduction_vs_fixed_instant_max_pct", "%", ".1f", "instant. max vs fixed [%]",
           "largest reduction of m_u against fixed at one tick", False, kind="paper"),
    Column("joint_limit_excess_max_deg", "deg", ".4f", "q beyond limit, max [deg]",
           "largest excursion of a joint beyond its limits", True, kind="paper"),
    Column("compute_per_tick_ms", "ms", ".3f", "per tick [ms]", "generator median + QP median", True, kind="paper"),
    Column("khatib_min_kg", "kg", ".2f", "Khatib min [kg]", "lowest Khatib m_u", kind="paper"),
    Column("khatib_max_kg", "kg", ".2f", "max [kg]", "highest Khatib m_u", kind="paper"),
    Column("khatib_mean_kg", "kg", ".2f", "mean [kg]", "mean Khatib m_u", kind="paper"),
    Column("projected_min_kg", "kg", ".2f", "projected min [kg]", "lowest projected (seed's eq. 2) m_u", kind="paper"),
    Column("projected_max_kg", "kg", ".2f", "max [kg]", "highest projected m_u", kind="paper"),
    Column("projected_mean_kg", "kg", ".2f", "mean [kg]", "mean projected m_u", kind="paper"),
    Column("ratio_min", "", ".3f", "projected/Khatib min", "lowest ratio projected / Khatib m_u", kind="paper"),
    Column("ratio_max", "", ".3f", "max", "highest ratio projected / Khatib m_u", kind="paper"),
    Column("ratio_mean", "", ".3f", "mean", "mean ratio projected / Khatib m_u", kind="paper"),
    Column("equal_within_1pct_share_pct", "%", ".1f", "ticks within 1 % [%]",
           "share of ticks where the two definitions agree within 1 %", kind="paper"),
)

REGISTRY: Mapping[str, Column] = MappingProxyType({c.name: c for c in COLUMNS})


def get(name: str, registry: Mapping[str, Column] | None = None) -> Column:
    """Return the registered column `name`; an unregistered name is a generator counter (integer, lower is better)."""
    found = (REGISTRY if registry is None else registry).get(name)
    if found is not None:
        return found
    return _counter(name, name.replace("_", " "), "a count the posture generator reported")


def is_counter(name: str) -> bool:
    """Return whether `name` is a generator counter (registered as one, or not registered at all)."""
    return get(name).kind == "counter"


def summary_columns() -> tuple[str, ...]:
    """Return summary.csv's documented columns, in order (identifiers and measures; counters follow per run)."""
    return tuple(c.name for c in REGISTRY.values() if c.kind in ("id", "measure"))


PATH_COLUMNS = ("formulation", "task_time_s", "task_unfinished", "path_speed_mean", "speed_limited_fraction",
                "binding_links", "contact_violations", "ssm_violations", "path_error_max_mm", "min_distance_m",
                "m_u_mean")


def path_columns() -> tuple[str, ...]:
    """Return the columns of the moving-task table (`mpc-mass compare` on a path scenario)."""
    return PATH_COLUMNS


def best_columns() -> tuple[str, ...]:
    """Return the columns whose best value the compare table marks."""
    return tuple(c.name for c in REGISTRY.values() if c.mark_best)


def summary_json_keys() -> dict[str, str]:
    """Return summary.csv measure → its key suffix in results.md's json block (units in the name)."""
    return {c.name: c.json_key for c in REGISTRY.values() if c.kind == "measure"}


def text_view(names: Iterable[str]) -> list[tuple[str, str, str]]:
    """Return (key, label, format spec) per column name, as `mpc_mass.tables.format_table` takes them."""
    return [(c.name, c.label, c.fmt) for c in map(get, names)]


def counter_names(row: Mapping[str, object]) -> list[str]:
    """Return the keys of a summary row that are generator counters, in the row's order."""
    return [k for k in row if is_counter(k)]


def summary_csv_text(rows: list[dict]) -> str:
    """Return the summary rows as CSV (the registry's summary columns first, then the rows' counters, in order)."""
    documented = summary_columns()
    extra = [k for r in rows for k in r if k not in documented]
    columns = list(documented) + list(dict.fromkeys(extra))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()
