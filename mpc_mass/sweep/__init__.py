"""Sweeps: studies over robots × scenarios × formulations (and override grids) × seeds, run on Dask."""

from mpc_mass.sweep.cell import run_cell
from mpc_mass.sweep.run import SweepResult, run_sweep
from mpc_mass.sweep.spec import Cell, SweepFileError, SweepSpec, load_sweep, sweep_from_dict
from mpc_mass.sweep.storage import WALL_CLOCK_COLUMNS, comparable

__all__ = ["Cell", "SweepFileError", "SweepResult", "SweepSpec", "WALL_CLOCK_COLUMNS", "comparable", "load_sweep",
           "run_cell", "run_sweep", "sweep_from_dict"]
