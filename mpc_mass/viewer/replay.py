"""A compare run folder read back for replay: config.json, logs/<formulation>.parquet (or .csv), oracle/*.csv.

Everything here is what the episode logged, plus two quantities derived from it (the logs do not store them):
the robot point's speed along u, |u·J_v v| = sqrt(2 E / m_point) from the logged energy E toward the human,
and the allowed speed along u, sqrt(2 E_max / m_point), the bound the QP's energy limit enforces.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mpc_mass.episode.logs import EpisodeLog, log_path, read_log
from mpc_mass.episode.scenarios import Baselines, HoldTask, HumanSpec, PathTask, Scenario, Waypoint
from mpc_mass.model.robots import Payload, Robot
from mpc_mass.safety.layer import SafetySettings


def _has_log(run_dir: Path, name: str) -> bool:
    """Return whether the run folder holds a log of formulation `name`."""
    try:
        log_path(run_dir / "logs", name)
    except FileNotFoundError:
        return False
    return True


class ReplayError(ValueError):
    """A run folder that cannot be replayed (missing file, unknown formulation)."""


def scenario_from_dict(d: dict, where: str = "config.json") -> Scenario:
    """Return the `Scenario` recorded in a run's config.json (`dataclasses.asdict` of it)."""
    try:
        task = d.get("task") or {}
        if task.get("kind", "hold") == "path":
            waypoints = tuple(Waypoint(tuple(w["position_m"]), tuple(w.get("rpy_deg", (0, 0, 0))))
                              for w in task["waypoints"])
            task_obj: HoldTask | PathTask = PathTask(waypoints, task["peak_speed_m_s"], task["accel_limit_m_s2"],
                                                     task.get("cycles", 1), task.get("mode", "back_and_forth"))
        else:
            q_deg = task.get("q_deg")
            task_obj = HoldTask(None if q_deg is None else tuple(q_deg))
        payload = d.get("payload")
        payload_obj = None if payload is None else Payload(
            payload["mass_kg"], tuple(payload["com_m"]), tuple(tuple(r) for r in payload["inertia_kg_m2"]))
        start = d.get("start_q_deg")
        return Scenario(
            name=d["name"], robot=d["robot"], duration_s=float(d["duration_s"]), seed=int(d["seed"]),
            human=HumanSpec(**d["human"]), task=task_obj, start_q_deg=None if start is None else tuple(start),
            perception=d.get("perception", "ee"), description=d.get("description", ""), payload=payload_obj,
            source=d.get("source", ""), base_position_m=tuple(d.get("base_position_m", (0.0, 0.0, 0.0))),
            **({"safety": SafetySettings(**d["safety"])} if d.get("safety") is not None else {}),
            **({"baselines": Baselines(**{k: (None if v is None else tuple(v)) for k, v in d["baselines"].items()})}
               if d.get("baselines") is not None else {}),
        )
    except (KeyError, TypeError) as exc:
        raise ReplayError(f"{where}: key 'scenario' does not describe a scenario ({exc!r})") from exc


@dataclass(frozen=True)
class Oracle:
    """Oracle samples of one formulation's episode: t (s), m_u_oracle (kg), q_oracle (K, nv) angles (rad)."""

    t: np.ndarray
    m_u_oracle: np.ndarray
    q_angles: np.ndarray


@dataclass(frozen=True, eq=False)
class Episode:
    """One formulation's logged episode, with its derived speeds (m/s) and its oracle samples (or None)."""

    name: str
    log: EpisodeLog
    speed_along_u: np.ndarray
    allowed_speed: np.ndarray
    oracle: Oracle | None

    @property
    def t(self) -> np.ndarray:
        return self.log["t"]


@dataclass(frozen=True, eq=False)
class Replay:
    """A compare run read back: its folder, config, scenario, robot (as the episode had it) and episodes."""

    run_dir: Path
    config: dict
    scenario: Scenario
    robot: Robot
    episodes: tuple[Episode, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.episodes)

    @property
    def duration_s(self) -> float:
        """Return the longest logged time (s)."""
        return max(float(e.t[-1]) for e in self.episodes)

    def index_at(self, episode: Episode, t: float) -> int:
        """Return the last log row at or before time t (s)."""
        return int(np.clip(np.searchsorted(episode.t, t + 1e-9, side="right") - 1, 0, episode.log.n - 1))


def derived_speeds(log: EpisodeLog) -> tuple[np.ndarray, np.ndarray]:
    """Return (|u·v_point|, allowed speed along u) in m/s from the logged E, E_max and m_point (kg)."""
    m = np.where(log["m_u_point"] > 0, log["m_u_point"], np.nan)
    return np.sqrt(2.0 * np.maximum(log["e_toward_human"], 0.0) / m), np.sqrt(2.0 * log["e_max"] / m)


def _read_oracle(path: Path) -> Oracle | None:
    if not path.is_file():
        return None
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return None
    q_cols = sorted((k for k in rows[0] if k.startswith("q_oracle_")), key=lambda k: int(k.rsplit("_", 1)[1]))
    return Oracle(np.array([float(r["t"]) for r in rows]), np.array([float(r["m_u_oracle"]) for r in rows]),
                  np.array([[float(r[k]) for k in q_cols] for r in rows]))


def logged_formulations(run_dir: str | Path) -> list[str]:
    """Return the formulations of a run folder that have an episode log, in the run's order (its config.json)."""
    run_dir = Path(run_dir)
    config_path = run_dir / "config.json"
    if not config_path.is_file():
        raise ReplayError(f"{run_dir}: not a compare run folder (no config.json)")
    config = json.loads(config_path.read_text())
    return [f["name"] for f in config.get("formulations", []) if _has_log(run_dir, f["name"])]


def select_formulations(run_dir: str | Path, named: list[str] | tuple[str, ...] | None,
                        limit: int) -> tuple[list[str], list[str]]:
    """Return (shown, left out): the `named` formulations, or else the first `limit` logged ones in the run's order
    and the logged ones left out."""
    if named:
        return list(named), []
    available = logged_formulations(run_dir)
    return available[:limit], available[limit:]


def load_replay(run_dir: str | Path, formulations: list[str] | tuple[str, ...] | None = None) -> Replay:
    """Return the run folder `run_dir` (of `mpc-mass compare`) read back, for the given formulations (all: None)."""
    run_dir = Path(run_dir)
    config_path = run_dir / "config.json"
    if not config_path.is_file():
        raise ReplayError(f"{run_dir}: not a compare run folder (no config.json)")
    config = json.loads(config_path.read_text())
    if "scenario" not in config:
        raise ReplayError(f"{config_path}: missing key 'scenario'")
    scenario = scenario_from_dict(config["scenario"], str(config_path))
    available = logged_formulations(run_dir)
    chosen = list(formulations) if formulations else available
    unknown = [n for n in chosen if n not in available]
    if unknown:
        raise ReplayError(f"{run_dir}: no logged formulation {', '.join(unknown)}; valid: {', '.join(available)}")
    if not chosen:
        raise ReplayError(f"{run_dir}: no episode logs in {run_dir / 'logs'}")
    episodes = []
    for name in chosen:
        try:
            log = read_log(log_path(run_dir / "logs", name))
        except ValueError as exc:
            raise ReplayError(str(exc)) from exc
        speed, allowed = derived_speeds(log)
        episodes.append(Episode(name, log, speed, allowed, _read_oracle(run_dir / "oracle" / f"{name}.csv")))
    robot = scenario.load_robot()  # the scenario's robot with its payload, as the episode had it
    if config.get("robot") not in (None, robot.name):
        robot = scenario.with_overrides(robot=config["robot"]).load_robot()
    return Replay(run_dir, config, scenario, robot, tuple(episodes))


__all__ = ["Episode", "Oracle", "Replay", "ReplayError", "derived_speeds", "load_replay", "logged_formulations",
           "scenario_from_dict", "select_formulations"]
