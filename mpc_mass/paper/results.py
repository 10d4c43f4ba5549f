"""The paper's numbers: results.md's json values, its markdown tables, the tagged-number check, timeseries.csv.

results.md's tables take their headers, formats and json keys from the column registry (`mpc_mass.episode.columns`).
Numbers quoted in the hand-written `paper/paper.md` are tagged `**2.61 kg**<!--fixed_m_u_max_kg-->`: a bold
number (optionally followed by a unit), then an HTML comment naming its json key. `check_tagged_numbers`
checks each against results.md, rounded to the quoted decimals.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType

import numpy as np

from mpc_mass.episode import columns as registry
from mpc_mass.episode.logs import EpisodeLog
from mpc_mass.episode.metrics import BOUNDS_CSV_COLUMNS, reduction_pct
from mpc_mass.episode.scenarios import get_scenario
from mpc_mass.model.robots import Robot
from mpc_mass.plots.episode import compute_ms_per_tick
from mpc_mass.safety import iso15066

SCENARIO = "paper-circle"
DEFINITION = "khatib"
TIMESERIES_HZ = 50.0
# The seed's Fig. 2 (Joseph, Padois & Morel 2019, section IV): m_u ranges (kg, its eq. 2) and the reduction quoted.
SEED_RANGES_KG = MappingProxyType({"fixed": (2.6, 4.3), "nullspace_gradient": (2.5, 2.8)})
SEED_REDUCTION_PCT = 38.0
SUMMARY_KEYS = MappingProxyType(registry.summary_json_keys())  # summary.csv column → json key suffix (with units)
# A quoted number: `**[≈|~|about ]<sign><digits> <unit>**<!--json_key-->`; the sign may be U+2212 (typeset minus).
_APPROX = r"(?:≈|~|≃|about\s)?"
_NUMBER = r"[-+\u2212]?\d+(?:\.\d+)?"
TAG_PATTERN = re.compile(r"\*\*([^*]*?)\*\*<!--\s*([A-Za-z0-9_]+)\s*-->")  # any bold text followed by a tag
QUOTED_NUMBER_PATTERN = re.compile(rf"^\s*{_APPROX}\s*({_NUMBER})\s*(.*?)\s*$")
BOLD_NUMBER_PATTERN = re.compile(rf"\*\*\s*{_APPROX}\s*{_NUMBER}[^*]*\*\*(?!<!--)")
# the unit a quoted number must carry, by the json key's suffix (longest first); keys with none: a bare number
KEY_UNITS = (("_m_s", ("m/s",)), ("_kg", ("kg",)), ("_pct", ("%",)), ("_mm", ("mm",)), ("_ms", ("ms",)),
             ("_deg", ("°", "deg")), ("_hz", ("Hz",)), ("_J", ("J",)), ("_s", ("s",)), ("_m", ("m",)))
SOURCES_PATTERN = re.compile(r"^Sources: sha256 ([0-9a-f]{64})", re.MULTILINE)
# the modules that only report (their change cannot change a number), as paths below the package (fnmatch patterns):
# left out of the sources digest
REPORTING_PATHS = ("__init__.py", "cli.py", "compare_cli.py", "estimate.py", "bench.py", "bench_cli.py", "tables.py",
                   "paper/*", "plots/*", "episode/columns.py", "sweep/figures.py", "*/commands.py")
JSON_BLOCK_PATTERN = re.compile(r"```json\n(.*?)\n```", re.DOTALL)

# results.md's per-formulation tables: registry column names (json key, header and format from the registry)
SUMMARY_TABLE = (
    "m_u_min", "m_u_max", "m_u_mean", "m_u_reduction_vs_fixed_max_pct", "m_u_reduction_vs_fixed_mean_pct",
    "m_u_reduction_vs_fixed_instant_max_pct", "m_u_reduction_vs_fixed_best_max_pct",
    "m_u_reduction_vs_fixed_best_mean_pct", "m_u_oracle_mean", "oracle_gap_mean_pct", "range_position_mean",
)
QUALITY_TABLE = (
    "pose_error_max_mm", "orientation_error_max_deg", "joint_limit_violations", "joint_limit_excess_max_deg",
    "torque_limit_violations", "energy_violations", "qp_failures", "generator_failures", "oracle_failures",
)
TIMING_TABLE = (
    "generator_time_median_ms", "generator_time_p99_ms", "qp_time_median_ms", "compute_per_tick_ms", "realtime_factor",
)
DEFINITION_TABLE = (
    "khatib_min_kg", "khatib_max_kg", "khatib_mean_kg", "projected_min_kg", "projected_max_kg", "projected_mean_kg",
    "ratio_min", "ratio_max", "ratio_mean", "equal_within_1pct_share_pct",
)


def read_bounds_csv(path: Path) -> dict[str, np.ndarray]:
    """Return the oracle bounds of `oracle/<name>.csv`: t (s), m_u, m_u_oracle, m_u_worst (kg) as arrays."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in BOUNDS_CSV_COLUMNS}



DEFINITION_SENTENCE = (
    "The seed's eq. (2), uᵀ(J M⁻¹ Jᵀ)⁻¹u, is never below Khatib's 1/(uᵀ J M⁻¹ Jᵀ u) "
    "(Cauchy–Schwarz: (uᵀu)² ≤ (uᵀΛu)(uᵀΛ⁻¹u) with Λ = (J M⁻¹ Jᵀ)⁻¹) and equals it only when u is an eigenvector "
    "of J M⁻¹ Jᵀ: the seed's value is the mass of a motion constrained along u, Khatib's the mass a point impact "
    "along u feels while the end-effector is free to move sideways."
)



def speed_tables(rows: Sequence[Mapping]) -> dict[str, dict[str, dict[str, float]]]:
    """Return `[stat][formulation][region]` → ISO/TS 15066 max relative speed (m/s, transient) at the max / mean m_u."""
    return {stat: {r["formulation"]: {region: float(iso15066.max_relative_speed(region, float(r[f"m_u_{stat}"])))
                                      for region in iso15066.body_regions()} for r in rows}
            for stat in ("max", "mean")}


def definition_stats(log: EpisodeLog) -> dict[str, float]:
    """Return min / max / mean of both definitions (kg) along a log, their ratio projected/Khatib, % of ticks equal.

    Equal: within 1 %.
    """
    kh, sd = log["m_u_khatib"], log["m_u_projected"]
    ratio = sd / kh
    out = {}
    for name, x in (("khatib", kh), ("projected", sd)):
        out.update({f"{name}_min_kg": float(x.min()), f"{name}_max_kg": float(x.max()),
                    f"{name}_mean_kg": float(x.mean())})
    out.update({"ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()), "ratio_mean": float(ratio.mean()),
                "equal_within_1pct_share_pct": float(100.0 * np.mean(ratio < 1.01))})
    return out


def instant_reduction_max_pct(base: EpisodeLog, log: EpisodeLog) -> float:
    """Return max over common ticks of 100·(m_u_base − m_u)/m_u_base (%): the largest reduction at one instant."""
    n = min(base.n, log.n)
    return float(np.max(reduction_pct(base["m_u"][:n], log["m_u"][:n])))


def joint_limit_excess_deg(log: EpisodeLog, robot: Robot) -> float:
    """Return the largest excursion of any joint beyond [q_min, q_max] over a log (deg; 0 when within)."""
    q = log["q"]
    excess = np.maximum(q - robot.q_max, 0.0) + np.maximum(robot.q_min - q, 0.0)
    return float(np.degrees(np.max(np.where(np.isfinite(excess), excess, 0.0))))


def paper_values(rows: Sequence[Mapping], logs: Mapping[str, EpisodeLog],
                 bounds: Mapping[str, Mapping[str, np.ndarray]],
                 robot: Robot, *, duration_s: float, seed: int, oracle_every_s: float) -> dict[str, float]:
    """Return the flat dict of every number of results.md (units in the keys), as written in its json block."""
    scenario = get_scenario(SCENARIO)
    human = scenario.human.params
    values: dict[str, float] = {
        "scenario_duration_s": duration_s, "scenario_seed": seed, "oracle_every_s": oracle_every_s,
        "human_circle_radius_m": human["radius"], "human_speed_m_s": human["speed"],
        "human_circle_period_s": 2 * math.pi * human["radius"] / human["speed"],
        "seed_reduction_up_to_pct": SEED_REDUCTION_PCT,
    }
    for name, (lo, hi) in SEED_RANGES_KG.items():
        values[f"seed_{name}_m_u_min_kg"], values[f"seed_{name}_m_u_max_kg"] = lo, hi
    values["seed_reduction_of_max_pct"] = reduction_pct(SEED_RANGES_KG["fixed"][1],
                                                        SEED_RANGES_KG["nullspace_gradient"][1])
    base = logs.get("fixed")
    for r in rows:
        name = r["formulation"]
        for column, suffix in registry.summary_json_keys().items():
            if column in r and r[column] != "":
                values[f"{name}_{suffix}"] = float(r[column])
        values[f"{name}_compute_per_tick_ms"] = compute_ms_per_tick(r)
        values[f"{name}_joint_limit_excess_max_deg"] = joint_limit_excess_deg(logs[name], robot)
        if base is not None:
            values[f"{name}_m_u_reduction_vs_fixed_instant_max_pct"] = instant_reduction_max_pct(base, logs[name])
        for key, x in definition_stats(logs[name]).items():
            values[f"definition_{name}_{key}"] = x
    if "fixed" in bounds:
        b = bounds["fixed"]
        values.update({"oracle_lower_min_kg": float(np.nanmin(b["m_u_oracle"])),
                       "oracle_lower_max_kg": float(np.nanmax(b["m_u_oracle"])),
                       "oracle_worst_min_kg": float(np.nanmin(b["m_u_worst"])),
                       "oracle_worst_max_kg": float(np.nanmax(b["m_u_worst"]))})
    speeds = speed_tables(rows)
    for region in iso15066.body_regions():
        values[f"region_{region}_effective_mass_kg"] = iso15066.body_region(region).effective_mass_kg
        values[f"region_{region}_energy_J"] = iso15066.max_transferred_energy(region)
        for stat in ("max", "mean"):
            for name, v in speeds[stat].items():
                values[f"speed_at_{stat}_{region}_{name}_m_s"] = v[region]
                if "fixed" in speeds[stat]:
                    gain = 100.0 * (v[region] / speeds[stat]["fixed"][region] - 1.0)
                    values[f"speed_gain_at_{stat}_{region}_{name}_pct"] = gain
    return values


def markdown_table(header: Sequence[str], body: Sequence[Sequence[object]], align: str | None = None) -> str:
    """Return a GitHub markdown table; `align` is one letter per column (l, r), default: first left, others right."""
    align = align or "l" + "r" * (len(header) - 1)
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in body]
    return "\n".join(lines)


def _fmt(value: float | None, spec: str) -> str:
    """Return a number formatted by `spec`, '–' when missing or NaN."""
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, spec)


def _per_formulation_table(values: Mapping[str, float], names: Sequence[str], columns: Sequence[str],
                           prefix: str = "") -> str:
    """Return a markdown table, one row per formulation, of json values `{prefix}{name}_{column's json key}`."""
    cols = [registry.get(c) for c in columns]
    body = [[f"`{n}`"] + [_fmt(values.get(f"{prefix}{n}_{c.json_key}"), c.paper_spec) for c in cols] for n in names]
    return markdown_table(["formulation"] + [c.paper_header for c in cols], body)


def _speed_table(values: Mapping[str, float], names: Sequence[str], stat: str) -> str:
    """Return the allowed-speed markdown table at the max or mean m_u: regions × formulations (m/s), best gain."""
    minimisers = [n for n in names if n != "fixed"]
    gain_column = ["best gain vs fixed [%]"] if minimisers and "fixed" in names else []
    header = ["body region", "m_H [kg]", "E [J]"] + [f"`{n}`" for n in names] + gain_column
    body = []
    for region in iso15066.body_regions():
        row = [region.replace("_", " "), _fmt(values[f"region_{region}_effective_mass_kg"], ".1f"),
               _fmt(values[f"region_{region}_energy_J"], ".2f")]
        row += [_fmt(values[f"speed_at_{stat}_{region}_{n}_m_s"], ".3f") for n in names]
        if minimisers and "fixed" in names:
            row.append(_fmt(max(values[f"speed_gain_at_{stat}_{region}_{n}_pct"] for n in minimisers), ".1f"))
        body.append(row)
    return markdown_table(header, body)


def rigid_values(rows: Sequence[Mapping]) -> dict[str, float]:
    """Return `rigid_<formulation>_m_u_{min,max,mean}_kg` (kg) of a comparison run without rotor inertia."""
    return {f"rigid_{r['formulation']}_m_u_{stat}_kg": float(r[f"m_u_{stat}"])
            for r in rows for stat in ("min", "max", "mean")}


def results_markdown(values: Mapping[str, float], names: Sequence[str], *, robot: str, fast: bool,
                     versions: Mapping[str, str], compare_dir: str) -> str:
    """Return results.md: the set-up, the tables behind every figure, and the json block of `values`."""
    scenario = get_scenario(SCENARIO)
    plan = "fast (test) run: shortened episodes, sparse oracle samples" if fast else "full run"
    v = values
    seed_rows = [
        ["`fixed` m_u min / max [kg]", f"{v['seed_fixed_m_u_min_kg']:.1f} / {v['seed_fixed_m_u_max_kg']:.1f}",
         f"{v['fixed_m_u_min_kg']:.2f} / {v['fixed_m_u_max_kg']:.2f}"],
    ]
    if "nullspace_gradient_m_u_max_kg" in v:
        seed_rows += [
            ["`nullspace_gradient` m_u min / max [kg]",
             f"{v['seed_nullspace_gradient_m_u_min_kg']:.1f} / {v['seed_nullspace_gradient_m_u_max_kg']:.1f}",
             f"{v['nullspace_gradient_m_u_min_kg']:.2f} / {v['nullspace_gradient_m_u_max_kg']:.2f}"],
            ["reduction of the max [%]", f"{v['seed_reduction_of_max_pct']:.1f}",
             f"{v['nullspace_gradient_m_u_reduction_vs_fixed_max_pct']:.1f}"],
            ["largest reduction at one instant [%]", f"up to {v['seed_reduction_up_to_pct']:.0f}",
             f"{v['nullspace_gradient_m_u_reduction_vs_fixed_instant_max_pct']:.1f}"],
        ]
    seed_rows.append(["m_u definition", "eq. (2) (seed)", f"{DEFINITION}"])
    header = ["", "seed (LWR 4+, real)", "this toolkit (lwr4plus, simulated, rotor inertia on)"]
    if "rigid_fixed_m_u_min_kg" in v:  # the same episodes with the rigid links alone (`compare-rigid/`)
        header.append("rotor inertia off")

        def span(name: str) -> str:
            return f"{v[f'rigid_{name}_m_u_min_kg']:.2f} / {v[f'rigid_{name}_m_u_max_kg']:.2f}"

        cells = [span("fixed")]
        if "nullspace_gradient_m_u_max_kg" in v:  # its three rows: the range, the cut of the max, at one instant
            has = "rigid_nullspace_gradient_m_u_max_kg" in v
            cut = reduction_pct(v["rigid_fixed_m_u_max_kg"], v["rigid_nullspace_gradient_m_u_max_kg"]) if has else 0
            cells += [span("nullspace_gradient"), f"{cut:.1f}"] if has else ["", ""]
            cells.append("")
        for row, cell in zip(seed_rows, cells + [""]):
            row.append(cell)
    oracle_line = ""
    if "oracle_lower_min_kg" in v:
        oracle_line = (f"Along the `fixed` run's u, the oracle's lower bound spans {v['oracle_lower_min_kg']:.2f}–"
                       f"{v['oracle_lower_max_kg']:.2f} kg and the worst posture {v['oracle_worst_min_kg']:.2f}–"
                       f"{v['oracle_worst_max_kg']:.2f} kg (the pose's reachable range).\n\n")
    versions_text = ", ".join(f"{k} {val}" for k, val in versions.items())
    parts = [
        "# Results (generated by `mpc-mass paper`; do not edit)\n",
        f"Robot `{robot}`, scenario `{SCENARIO}` ({scenario.description}), {v['scenario_duration_s']:g} s at 1 kHz, "
        f"seed {v['scenario_seed']:g}; human: a capsule body walking a {v['human_circle_radius_m']:g} m circle at "
        f"{v['human_speed_m_s']:.3f} m/s (one turn in {v['human_circle_period_s']:g} s). "
        f"m_u: `{DEFINITION}` definition "
        f"at the end-effector along u (robot → closest human point). Oracle bounds every {v['oracle_every_s']:g} s "
        f"of each formulation's own log. This is a {plan}. "
        f"Raw run: `{compare_dir}/` (summary.csv, config.json, oracle/).\n",
        f"Versions: {versions_text}.\n",
        f"Sources: sha256 {sources_digest()} (the simulation-relevant modules and data files that produced it).\n",
        "## The seed's Fig. 2 against this reproduction (`fig2_seed`)\n",
        markdown_table(header, seed_rows, "l" + "r" * (len(header) - 1)) + "\n",
        "## Reflected mass per formulation (`formulation_<name>`, `formulations_mass`)\n",
        oracle_line + _per_formulation_table(v, names, SUMMARY_TABLE) + "\n",
        "Reductions are against `fixed`: of the max and of the mean over the episode, and the largest at one instant "
        "(same tick, same human position). Gap to oracle: mean over the oracle samples of 100·(m_u − oracle)/oracle; "
        "range pos: 0 = the oracle posture, 1 = the worst posture of the pose.\n",
        "## Task, limits and failures\n",
        _per_formulation_table(v, names, QUALITY_TABLE) + "\n",
        "## Compute time (`tradeoff`)\n",
        _per_formulation_table(v, names, TIMING_TABLE) + "\n",
        "Per tick: generator median (per call, at its own rate) + QP median; real-time factor: simulated s per wall s "
        "of the whole closed loop (perception, QP, logging) on this machine.\n",
        "## Allowed speed per ISO/TS 15066 body region (`allowed_speed`)\n",
        "Maximum relative speed v = F / sqrt(μ K), μ = (1/m_H + 1/m_u)⁻¹, transient contact (2 × the quasi-static "
        "force), at each formulation's **max** m_u over the episode [m/s]:\n",
        _speed_table(v, names, "max") + "\n",
        "and at its **mean** m_u [m/s]:\n",
        _speed_table(v, names, "mean") + "\n",
        "## Two definitions of the reflected mass (`definitions`)\n",
        DEFINITION_SENTENCE + "\n",
        _per_formulation_table(v, names, DEFINITION_TABLE, prefix="definition_") + "\n",
        "## All numbers\n",
        "```json\n" + json.dumps(dict(sorted(values.items())), indent=1) + "\n```\n",
    ]
    return "\n".join(parts)


def parse_results_json(text: str) -> dict[str, float]:
    """Return the flat dict of the ```json block of a results.md text; ValueError if there is none."""
    match = JSON_BLOCK_PATTERN.search(text)
    if not match:
        raise ValueError("no ```json block in the results text")
    return json.loads(match.group(1))


def key_units(key: str) -> tuple[str, ...]:
    """Return the units a number quoted for json `key` may be written in ("" alone: a bare number)."""
    for suffix, units in KEY_UNITS:
        if key.endswith(suffix):
            return units
    return ("",)


def _quoted(content: str) -> tuple[str, str] | None:
    """Return (number as written, ASCII minus; unit) of a bold text, or None if it does not start with a number."""
    match = QUOTED_NUMBER_PATTERN.match(content)
    return (match.group(1).replace("\u2212", "-"), match.group(2)) if match else None


def sources_digest() -> str:
    """Return the sha256 of the simulation-relevant sources: the library's modules (not the reporting ones), the
    shipped formulations, robots and scenarios, the ISO data; results.md records it, and a test compares it with the
    code's."""
    import fnmatch
    import hashlib

    from mpc_mass.shipped import shipped_dir

    package = Path(__file__).resolve().parents[1]
    files = [p for p in package.rglob("*.py")
             if not any(fnmatch.fnmatch(p.relative_to(package).as_posix(), pattern) for pattern in REPORTING_PATHS)]
    files += list((package / "data").glob("*.toml"))
    files += [p for kind in ("formulations", "robots", "scenarios") for p in shipped_dir(kind).rglob("*") if p.suffix in
              (".toml", ".urdf")]
    digest = hashlib.sha256()
    for path in sorted(files, key=lambda p: p.resolve().as_posix()):
        name = path.resolve().relative_to(package.parent).as_posix() if path.resolve().is_relative_to(
            package.parent) else path.name
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def recorded_sources_digest(results_text: str) -> str | None:
    """Return the sources digest a results.md records, None if it records none."""
    match = SOURCES_PATTERN.search(results_text)
    return match.group(1) if match else None


def tagged_numbers(text: str) -> list[tuple[str, str]]:
    """Return (quoted number as written, json key) for every `**<number> [unit]**<!--key-->` of a markdown text.

    The number's sign is returned as an ASCII minus (a U+2212 minus sign reads the same); an approximation mark
    (≈, ~, about) before it is allowed.
    """
    return [(q[0], m.group(2)) for m in TAG_PATTERN.finditer(text) if (q := _quoted(m.group(1))) is not None]


def check_tagged_numbers(paper_text: str, results_text: str) -> list[str]:
    """Return what is wrong with the paper's quoted numbers: unknown keys, unreadable numbers, wrong units,
    values off once rounded to the quoted digits, untagged bold numbers."""
    values = parse_results_json(results_text)
    problems = []
    for m in TAG_PATTERN.finditer(paper_text):
        content, key = m.group(1), m.group(2)
        quoted = _quoted(content)
        if quoted is None:
            problems.append(f"{m.group(0)!r}: no number to check (write **<number> <unit>**<!--key-->)")
            continue
        number, unit = quoted
        if key not in values:
            problems.append(f"{number}: unknown key {key!r}")
            continue
        units = key_units(key)
        if unit not in units:
            problems.append(f"{content.strip()}<!--{key}-->: unit {unit!r}, the key's value is in "
                            f"{' or '.join(map(repr, units))}")
        decimals = len(number.split(".")[1]) if "." in number else 0
        expected = format(float(values[key]), f".{decimals}f")
        if float(expected) != float(number):
            problems.append(f"{content.strip()}<!--{key}-->: results.md says {values[key]!r}, i.e. {expected}")
    problems += [f"bold number without a tag: {m.group(0)!r}" for m in BOLD_NUMBER_PATTERN.finditer(paper_text)]
    return problems


def timeseries_csv_text(logs: Mapping[str, EpisodeLog], rate_hz: float = TIMESERIES_HZ) -> str:
    """Return t (s) and, per formulation, m_u_khatib, m_u_projected (kg), d (m), theta_deg at `rate_hz` as CSV."""
    first = next(iter(logs.values()))
    dt = float(first["t"][1] - first["t"][0]) if first.n > 1 else 1.0 / rate_hz
    step = max(1, int(round(1.0 / (rate_hz * dt))))
    n = min(log.n for log in logs.values())
    idx = np.arange(0, n, step)
    keys = ("m_u_khatib", "m_u_projected", "d", "theta_deg")
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["t"] + [f"{name}_{k}" for name in logs for k in keys])
    for i in idx:
        writer.writerow([f"{first['t'][i]:.6g}"] + [f"{logs[name][k][i]:.8g}" for name in logs for k in keys])
    return buf.getvalue()

