"""Sweeps: studies over robots × scenarios × formulations (and override grids) × seeds, run on Dask.

The names below are imported on first use (PEP 562): the command line imports `mpc_mass.sweep.commands` without
the engine's heavy dependencies.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

_PUBLIC = {  # public name -> the module defining it
    "Cell": "mpc_mass.sweep.spec",
    "SweepFileError": "mpc_mass.sweep.spec",
    "SweepResult": "mpc_mass.sweep.run",
    "SweepSpec": "mpc_mass.sweep.spec",
    "WALL_CLOCK_COLUMNS": "mpc_mass.sweep.storage",
    "comparable": "mpc_mass.sweep.storage",
    "load_sweep": "mpc_mass.sweep.spec",
    "run_cell": "mpc_mass.sweep.cell",
    "run_sweep": "mpc_mass.sweep.run",
    "sweep_from_dict": "mpc_mass.sweep.spec",
}
__all__ = ["Cell", "SweepFileError", "SweepResult", "SweepSpec", "WALL_CLOCK_COLUMNS", "comparable", "load_sweep",
           "run_cell", "run_sweep", "sweep_from_dict"]  # = the keys of _PUBLIC (a test checks it)

if TYPE_CHECKING:
    from mpc_mass.sweep.cell import run_cell
    from mpc_mass.sweep.run import SweepResult, run_sweep
    from mpc_mass.sweep.spec import Cell, SweepFileError, SweepSpec, load_sweep, sweep_from_dict
    from mpc_mass.sweep.storage import WALL_CLOCK_COLUMNS, comparable


def __getattr__(name: str):
    """Return a public name, importing its module on first use (PEP 562)."""
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value
