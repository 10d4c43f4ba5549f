"""The path-clairvoyant part of `paper/results.md`: the committed `mpc-mass path-clairvoyant --json` records under
`paper/path_clairvoyant/`, each with its plans replayed in the closed loop.

`mpc-mass paper --path-clairvoyant [FILE ...]` copies the records given into `paper/path_clairvoyant/` (as
`<scenario>_<samples>.json`), then for every record there runs three episodes of its scenario (seed and duration
as the scenario file gives them): `fixed_best`, and `plan_replay` on the record's branch and free plans
(`mpc_mass.posture.plan_replay`: the plan's angles at the path's arclength, the loop's own speed and safety
layer), and rewrites the part. Values, per record, prefix `path_clairvoyant_<scenario>_<samples>_`:
`branch_s`, `free_s` (the NLP's task times), `gain_pct` (100 (1 − free / branch)), `{branch,free}_pair_ratio` and
`{branch,free}_pair_ratio_mid` (the worst pair's closing over its limit at the samples and halfway between them,
re-checked with the NumPy law; above 1 the plan breaks the law there),
`fixed_best_s`, `replay_{branch,free}_s` (the loop's task times), `replay_free_gain_pct` (100 (1 − replay_free /
fixed_best)), `replay_free_{ssm,contact}_violations` (ticks) and `replay_free_joint_speed_limit_pct`; a plan
whose re-check breaks the path, the pair law at the samples or their timing (`usable`) is not replayed, and its
replay values are absent.
"""

from __future__ import annotations

import json
from pathlib import Path

from mpc_mass.episode.logs import write_atomic
from mpc_mass.paper import parts
from mpc_mass.paper.parts import with_part

NAME, PREFIXES = "path-clairvoyant", ("path_clairvoyant_",)


def records_dir(results_md: Path) -> Path:
    """Return the folder of the committed records: `path_clairvoyant/` beside results.md."""
    return Path(results_md).parent / "path_clairvoyant"


def import_record(src: str | Path, root: Path) -> Path:
    """Copy a `mpc-mass path-clairvoyant --json` record into `root` as `<scenario>_<samples>.json`; return it."""
    return parts.import_record(src, root, "path-clairvoyant",
                               (("free", "theta"), ("branch", "theta"), ("arclength_m",)))


RUNS = ("fixed_best", "replay_branch", "replay_free")  # the closed-loop episodes of one record
# a plan is replayed only if its re-check holds the path (m), the pair law at the samples and the sample timing (m)
USABLE_POSE_ERROR_M, USABLE_PAIR_RATIO, USABLE_TIMING_M = 1e-3, 1.001, -1e-6


def usable(check: dict) -> bool:
    """Return whether a plan's re-check (`path_plan_check.PlanCheck` as recorded) holds the path, the pair law at the
    samples and the samples' timing: a plan that does not (an NLP stopped far from feasible) is not replayed."""
    return (check["pose_error_m"] <= USABLE_POSE_ERROR_M and check["pair_ratio"] <= USABLE_PAIR_RATIO
            and check["timing_m"] >= USABLE_TIMING_M)


def replay_values(record_path: Path, only: tuple[str, ...] = RUNS) -> dict[str, float]:
    """Return the record's values (module doc), the closed-loop episodes `only` (of `RUNS`) run now."""
    from mpc_mass.episode.metrics import summarize
    from mpc_mass.episode.scenarios import get_scenario
    from mpc_mass.episode.simulate import run_episode
    from mpc_mass.formulations import Formulation, load_formulation
    from mpc_mass.posture.plan_replay import Settings

    record = json.loads(Path(record_path).read_text(encoding="utf-8"))
    scenario = get_scenario(record["scenario"])
    robot = scenario.load_robot()
    values = {"branch_s": record["branch"]["task_time_s"], "free_s": record["free"]["task_time_s"],
              "gain_pct": 100.0 * (1.0 - record["free"]["task_time_s"] / record["branch"]["task_time_s"]),
              **{f"{plan}_pair_ratio{where}": record[plan]["check"][f"pair_ratio{where}"]
                 for plan in ("branch", "free") for where in ("", "_mid")}}
    runs = {"fixed_best": load_formulation("fixed_best")}
    for plan in ("branch", "free"):
        runs[f"replay_{plan}"] = Formulation(
            name=f"plan_replay_{plan}", description="a path clairvoyant plan's postures replayed",
            generator="plan_replay", settings=Settings(plan_file=str(record_path), plan=plan), rate_hz=1000.0,
            qp_overrides={}, source=str(record_path), latency_s=0.0, tasks=("path",), start="fixed_best")
    values["free_pose_error_m"] = record["free"]["check"]["pose_error_m"]
    for key in only:
        if key.startswith("replay_") and not usable(record[key.removeprefix("replay_")]["check"]):
            continue
        log = run_episode(scenario, runs[key], robot=robot)
        row = summarize(log, robot, formulation=runs[key].name, scenario=scenario.name, definition="khatib",
                        seed=scenario.seed)
        values[f"{key}_s"] = float(row["task_time_s"])
        if key == "replay_free":
            values["replay_free_ssm_violations"] = float(row["ssm_violations"])
            values["replay_free_contact_violations"] = float(row["contact_violations"])
            values["replay_free_joint_speed_limit_pct"] = 100.0 * float(row["joint_speed_limit_fraction"])
    if {"fixed_best_s", "replay_free_s"} <= set(values):
        values["replay_free_gain_pct"] = 100.0 * (1.0 - values["replay_free_s"] / values["fixed_best_s"])
    return values


def _key(record_path: Path) -> str:
    return "path_clairvoyant_" + Path(record_path).stem.replace("-", "_") + "_"


def path_clairvoyant_part(root: Path) -> tuple[str, dict[str, float]]:
    """Return the part's markdown and values from every record in `root` (episodes run now)."""
    rows, values = [], {}
    for path in sorted(Path(root).glob("*.json")):
        v = replay_values(path)
        values.update({_key(path) + k: x for k, x in v.items()})
        status = json.loads(path.read_text(encoding="utf-8"))["free"]["status"]
        replayed = "replay_free_s" in v
        branch_loop = f"{v['replay_branch_s']:.3f}" if "replay_branch_s" in v else "not replayed"
        free_loop = (f"{v['replay_free_s']:.3f} | {v['replay_free_gain_pct']:.2f} | "
                     f"{int(v['replay_free_ssm_violations'])} / {int(v['replay_free_contact_violations'])}"
                     if replayed else "not replayed | – | –")
        rows.append(f"| `{path.stem}` | {v['branch_s']:.3f} | {v['free_s']:.3f} ({status}) | {v['gain_pct']:.2f} | "
                    f"{v['free_pair_ratio']:.2f} / {v['free_pair_ratio_mid']:.2f} | {v['free_pose_error_m']:.2g} | "
                    f"{v['fixed_best_s']:.3f} | {branch_loop} | {free_loop} |")
    if not rows:
        return "", {}
    head = ("## The path clairvoyant NLP and its plans replayed in the loop\n\n"
            "Records in `path_clairvoyant/` (`mpc-mass path-clairvoyant SCENARIO --samples N --json FILE`, then "
            "`mpc-mass paper --path-clairvoyant FILE`); NLP: the grid's task times on `fixed_best`'s branch and "
            "with the posture free, the free plan's worst pair ratio (closing speed over its limit, re-checked with "
            "the NumPy law) at the samples and halfway between them, and its largest distance from the path; a plan "
            f"is replayed only if it holds the path to {USABLE_POSE_ERROR_M * 1e3:g} mm, the pair law at the samples "
            "and their timing; loop: the scenario's seed, `fixed_best` and `plan_replay` of each plan.\n\n"
            "| record (scenario_samples) | NLP branch [s] | NLP free [s] (IPOPT) | NLP gain [%] | "
            "free: pair ratio at samples / halfway | free: off the path [m] | "
            "loop fixed_best [s] | loop replay branch [s] | loop replay free [s] | replay free vs fixed_best [%] | "
            "replay free SSM / contact viol [ticks] |\n| :--- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
            "| ---: | ---: |\n")
    return head + "\n".join(rows) + "\n", values


def write_path_clairvoyant(results_md: Path, imports: tuple[str | Path, ...] = ()) -> dict[str, float]:
    """Import `imports` (records) beside `results_md`, rewrite its path-clairvoyant part; return the part's values."""
    results_md = Path(results_md)
    root = records_dir(results_md)
    for src in imports:
        import_record(src, root)
    part, values = path_clairvoyant_part(root)
    write_atomic(results_md, with_part(results_md.read_text(encoding="utf-8"), NAME, part, values, PREFIXES))
    return values
