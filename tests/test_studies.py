"""Every notebook of studies/ runs top to bottom in a fresh kernel with FAST on, and is stored without outputs."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

STUDIES = Path(__file__).resolve().parents[1] / "studies"
NOTEBOOKS = sorted(STUDIES.glob("*.ipynb"))
EXPECTED = ["01_reflected_mass", "02_formulations", "03_iso15066", "04_your_robot", "06_sweep"]
CELL_TIMEOUT_S = 300  # one cell; a FAST notebook takes well under two minutes in all


def test_the_four_studies_are_there():
    assert [p.stem for p in NOTEBOOKS] == EXPECTED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_stored_stripped_with_the_fast_switch_first(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.outputs == [] and c.execution_count is None for c in code), "outputs must be stripped"
    assert "MPC_MASS_FAST" in code[0].source and "FAST =" in code[0].source


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_top_to_bottom_fast(path, tmp_path, monkeypatch):
    monkeypatch.setenv("MPC_MASS_FAST", "1")
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the notebooks' scratch folders (tempfile) land here
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                            resources={"metadata": {"path": str(STUDIES)}})
    client.execute()  # raises CellExecutionError, naming the cell, on any error
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in code)
    assert not [o for c in code for o in c.outputs if o.output_type == "error"]
    images = sum("image/png" in o.get("data", {}) for c in code for o in c.outputs)
    assert images >= 2, "plots are shown inline"
