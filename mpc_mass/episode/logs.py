"""Episode logs: one row per control tick, in preallocated arrays; tidy CSV out, written atomically."""

from __future__ import annotations

import csv
import io
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SCALARS = (
    "t", "pos_err_mm", "ori_err_deg", "m_u", "m_u_khatib", "m_u_projected", "m_u_point", "d", "theta_deg",
    "e_toward_human", "e_max", "gen_ms", "qp_ms",
    "m_u_true", "d_true",  # against the true human (m_u: the episode's definition, at the EE, along u_true)
)
# moving tasks (`mpc_mass.safety.layer`): path progress (m, m/s), the cap (m/s), the worst pair's μ (kg), v_rel (m/s),
# E / E_allowed of the worst perceived and true pairs, the closest true pair's distance (m); NaN for hold tasks
PATH_SCALARS = ("path_s", "path_sdot", "path_cap", "mu", "v_rel", "e_ratio", "e_ratio_true", "d_contact")
PATH_POINTS = ("human_velocity", "target_position")
PATH_FLAGS = ("speed_limited",)
VECTORS = ("q", "v", "tau", "tau_requested")  # per DoF: q in rad (one angle per DoF), v rad/s, tau N m
POINTS = ("u", "robot_point", "human_point", "u_true")  # world 3-vectors: unit directions, points in m
STRINGS = ("region", "robot_link", "qp_status", "qp_solver")
FLAGS = ("gen_ran",)


def readable_mode() -> int:
    """Return the mode a normal new file gets here (0o666 less the umask): mkstemp's 0o600 is for secrets."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(path: Path, text: str) -> None:
    """Write `text` to `path` through a temporary file and a rename: never a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
        os.chmod(tmp, readable_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass
class EpisodeLog:
    """Per-tick columns of one episode (SI, angles of q in rad, θ in degrees), plus counters and notes."""

    columns: dict[str, np.ndarray]
    n: int
    generator_failures: int = 0
    wall_time_s: float = 0.0
    qp_backend: str = ""
    counters: dict[str, int] = field(default_factory=dict)  # the generator's named counts at the episode's end
    timing: str = "simulated"  # how compute latency was modelled: "simulated" or "wall-clock" (`SimSettings`)
    latency_s: float = 0.0  # the formulation's declared latency, s
    budget_s: float = float("inf")  # wall time a generator call may take to be real time, s
    notes: list[str] = field(default_factory=list)
    task: dict = field(default_factory=dict)  # a path task's finish time (s, None if unfinished), length (m), …

    @classmethod
    def allocate(cls, n: int, nv: int, moving: bool = False) -> EpisodeLog:
        """Return an empty log for n ticks of a robot with nv DoF (with the moving-task columns if `moving`)."""
        cols: dict[str, np.ndarray] = {k: np.full(n, np.nan) for k in SCALARS}
        cols.update({k: np.full((n, nv), np.nan) for k in VECTORS})
        cols.update({k: np.full((n, 3), np.nan) for k in POINTS})
        cols.update({k: np.empty(n, dtype=object) for k in STRINGS})
        cols.update({k: np.zeros(n, dtype=bool) for k in FLAGS})
        if moving:
            cols.update({k: np.full(n, np.nan) for k in PATH_SCALARS})
            cols.update({k: np.full((n, 3), np.nan) for k in PATH_POINTS})
            cols.update({k: np.zeros(n, dtype=bool) for k in PATH_FLAGS})
        return cls(columns=cols, n=n)

    def record(self, k: int, info: dict | None = None, **values) -> None:
        """Store tick k's values; numeric entries of a generator's `info` become `gen_<key>` columns."""
        cols = self.columns
        for key, value in values.items():
            cols[key][k] = value
        for key, value in (info or {}).items():
            if isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool):
                name = f"gen_{key}"
                if name not in cols:
                    cols[name] = np.full(self.n, np.nan)
                cols[name][k] = value

    def note(self, text: str) -> None:
        """Keep a line of what went wrong (reported in the summary), at most 100 of them."""
        if len(self.notes) < 100:
            self.notes.append(text)

    def truncate(self, n: int) -> None:
        """Keep the first n ticks only (an episode that stopped early)."""
        self.columns = {k: v[:n] for k, v in self.columns.items()}
        self.n = n

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    @property
    def duration_s(self) -> float:
        """Return the simulated time covered (s)."""
        t = self.columns["t"]
        return float(t[-1] - t[0] + (t[1] - t[0] if self.n > 1 else 0.0)) if self.n else 0.0

    def header(self) -> list[str]:
        """Return the CSV column names (vectors flattened as q_0, q_1, …)."""
        names = []
        for key, arr in self.columns.items():
            names += [f"{key}_{i}" for i in range(arr.shape[1])] if arr.ndim == 2 else [key]
        return names

    def to_csv_text(self) -> str:
        """Return the log as CSV text, one row per tick."""
        buf = io.StringIO()
        writer = csv.writer(buf)
        writer.writerow(self.header())
        parts = [arr if arr.ndim == 2 else arr[:, None] for arr in self.columns.values()]
        table = np.concatenate([p.astype(object) for p in parts], axis=1)
        for row in table:
            writer.writerow([f"{x:.10g}" if isinstance(x, float) else x for x in row])
        return buf.getvalue()

    def write_csv(self, path: Path) -> None:
        """Write the log to `path` as CSV, atomically."""
        write_atomic(path, self.to_csv_text())
