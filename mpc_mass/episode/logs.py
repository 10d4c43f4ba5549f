"""Episode logs: one row per control tick, in preallocated arrays; Parquet (lossless, the default) or tidy CSV
out, written atomically, and read back (`read_log`)."""

from __future__ import annotations

import csv
import io
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# a tick whose QP was solved with the least-slack pair's row alone (the rows together were infeasible): its
# `qp_solver` ends with this
ONE_ROW_SUFFIX = "+one_row"
SCALARS = (
    "t", "pos_err_mm", "ori_err_deg", "m_u", "m_u_khatib", "m_u_projected", "m_u_point", "d", "theta_deg",
    "e_toward_human", "e_max", "gen_ms", "qp_ms",
    "m_u_true", "d_true",  # against the true human (m_u: the episode's definition, at the EE, along u_true)
)
# moving tasks: path progress (m, m/s), the cap (m/s); NaN / False for hold tasks' ticks
PATH_SCALARS = ("path_s", "path_sdot", "path_cap")
PATH_POINTS = ("target_position",)
PATH_FLAGS = ("speed_limited",)
# every task, the safety layer's contact pairs (`mpc_mass.safety.layer`): two pair families, `binding_*` (the
# perceived pair with the least slack v_allowed − v_robot) and `closest_*` (the true pair with the smallest distance)
PAIR_FAMILIES = ("binding", "closest")
PAIR_SCALARS = ("d", "m_R", "mu", "v_rel", "v_robot", "v_allowed", "E", "E_max")  # m, kg, kg, m/s ×3, J, J
PAIR_POINTS = ("robot_point", "u")
PAIR_STRINGS = ("link", "region", "contact")  # contact: "clamping" or "free"
# the largest v_robot / v_allowed over the perceived and the true pairs, the closest true distance (m), and per
# tick: a true pair in contact above E_max (and whether the robot's own share was within its limit), a true pair
# closing faster than allowed
SAFETY_SCALARS = ("speed_ratio", "speed_ratio_true", "d_contact") + tuple(
    f"{f}_{k}" for f in PAIR_FAMILIES for k in PAIR_SCALARS)
SAFETY_POINTS = tuple(f"{f}_{k}" for f in PAIR_FAMILIES for k in PAIR_POINTS)
SAFETY_STRINGS = tuple(f"{f}_{k}" for f in PAIR_FAMILIES for k in PAIR_STRINGS)
SAFETY_FLAGS = ("contact_violation", "contact_violation_person", "ssm_violation")
VECTORS = ("q", "v", "tau", "tau_requested")  # per DoF: q in rad (one angle per DoF), v rad/s, tau N m
POINTS = ("u", "robot_point", "human_point", "u_true") + SAFETY_POINTS  # world 3-vectors: directions, points in m
STRINGS = ("region", "robot_link", "qp_status", "qp_solver") + SAFETY_STRINGS
FLAGS = ("gen_ran",) + SAFETY_FLAGS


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
    phase_wall_s: dict[str, float] = field(default_factory=dict)  # per tick phase (`episode.tick.PHASES`), s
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
        cols: dict[str, np.ndarray] = {k: np.full(n, np.nan) for k in SCALARS + SAFETY_SCALARS}
        cols.update({k: np.full((n, nv), np.nan) for k in VECTORS})
        cols.update({k: np.full((n, 3), np.nan) for k in POINTS})
        cols.update({k: np.empty(n, dtype=object) for k in STRINGS})
        cols.update({k: np.full(n, "", dtype=object) for k in SAFETY_STRINGS})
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
        """Write the log to `path` as CSV (10 significant digits), atomically."""
        write_atomic(path, self.to_csv_text())

    def to_arrow(self, strings: bool = True):
        """Return the per-tick columns as a pyarrow Table (vectors as `q_0`, `q_1`, …; float64, lossless); without
        the text columns when `strings` is false."""
        import pyarrow as pa

        arrays, names = [], []
        for key, arr in self.columns.items():
            if arr.dtype.kind not in "fiub":
                if strings:
                    arrays.append(pa.array([None if x is None else str(x) for x in arr], type=pa.string()))
                    names.append(key)
                continue
            if arr.ndim == 2:
                for i in range(arr.shape[1]):
                    arrays.append(pa.array(np.ascontiguousarray(arr[:, i])))
                    names.append(f"{key}_{i}")
            else:
                arrays.append(pa.array(arr))
                names.append(key)
        return pa.Table.from_arrays(arrays, names=names)

    def write(self, path: Path) -> None:
        """Write the log to `path` by its suffix: `.parquet` (`write_parquet_atomic`) or `.csv`."""
        path = Path(path)
        if path.suffix not in LOG_SUFFIXES:
            raise ValueError(f"{path}: a log file ends in one of {list(LOG_SUFFIXES)}")
        if path.suffix == ".csv":
            self.write_csv(path)
        else:
            write_parquet_atomic(path, self.to_arrow())


LOG_FORMATS = ("parquet", "csv")
LOG_SUFFIXES = tuple(f".{f}" for f in LOG_FORMATS)


def write_parquet_atomic(path: Path, table) -> None:
    """Write a pyarrow Table to `path` (zstd) through a temporary file and a rename."""
    import pyarrow.parquet as pq

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.chmod(tmp, readable_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def log_path(folder: Path, name: str) -> Path:
    """Return the log file of formulation `name` in a run's `logs/` folder (`.parquet`, else `.csv`;
    FileNotFoundError naming both when there is neither)."""
    for suffix in LOG_SUFFIXES:
        path = Path(folder) / f"{name}{suffix}"
        if path.is_file():
            return path
    raise FileNotFoundError(f"{folder}: no log of {name!r} ({' or '.join(name + s for s in LOG_SUFFIXES)})")


def _grouped(header: list[str], column) -> dict[str, np.ndarray]:
    """Return the log's columns from flat named ones (`column(name, kind)` gives one as an array of that kind)."""
    widths = {k: 3 for k in (*POINTS, *PATH_POINTS)} | dict.fromkeys(VECTORS, -1)
    out: dict[str, np.ndarray] = {}
    for name in header:
        key, _, index = name.rpartition("_")
        if key in widths and index.isdigit():
            if key not in out:
                parts = [h for h in header if h.rpartition("_")[0] == key and h.rpartition("_")[2].isdigit()]
                out[key] = np.column_stack([column(h, "f") for h in parts])
        elif name in STRINGS:
            out[name] = column(name, "O")
        elif name in (*FLAGS, *PATH_FLAGS):
            out[name] = column(name, "b")
        else:
            out[name] = column(name, "f")
    return out


def read_log(path: Path) -> EpisodeLog:
    """Return the `EpisodeLog` a `.parquet` or `.csv` log file holds (ValueError for an empty or foreign one)."""
    path = Path(path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        header, n = table.column_names, table.num_rows

        def column(name: str, kind: str) -> np.ndarray:
            values = table.column(name).to_numpy(zero_copy_only=False)
            if kind == "O":
                return np.array(list(values), dtype=object)
            return values.astype(bool if kind == "b" else float)
    elif path.suffix == ".csv":
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None) or []
            rows = list(reader)
        n = len(rows)
        table = dict(zip(header, zip(*rows))) if rows else {}

        def column(name: str, kind: str) -> np.ndarray:
            raw = table[name]
            if kind == "O":
                return np.array(raw, dtype=object)
            if kind == "b":
                return np.array([x == "True" for x in raw])
            return np.array([float(x) if x != "" else np.nan for x in raw])
    else:
        raise ValueError(f"{path}: a log file ends in one of {list(LOG_SUFFIXES)}")
    if not n or "t" not in header or "q_0" not in header:
        raise ValueError(f"{path}: an episode log needs ticks and the columns t and q_0, q_1, …; got {header[:6]} …")
    return EpisodeLog(columns=_grouped(header, column), n=n)
