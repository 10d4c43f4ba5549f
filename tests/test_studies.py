"""Every notebook of studies/ runs top to bottom in a fresh kernel with FAST on, and is stored without outputs.

FAST is off unless `MPC_MASS_FAST=1` (interactive runs are the full study); each notebook ends with a conclusion
computed from its own numbers; 07 shows the viewer in an IFrame.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

pytestmark = pytest.mark.slow  # whole module: its fixtures run episodes or the paper

STUDIES = Path(__file__).resolve().parents[1] / "studies"
NOTEBOOKS = sorted(STUDIES.glob("*.ipynb"))
EXPECTED = ["01_reflected_mass", "02_formulations", "03_iso15066", "04_your_robot", "05_moving_task", "06_sweep",
            "07_viewer"]
CELL_TIMEOUT_S = 300  # one cell; a FAST notebook takes well under two minutes in all


def test_the_studies_are_there():
    assert set(EXPECTED) <= {p.stem for p in NOTEBOOKS}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_is_stored_stripped_with_the_fast_switch_first(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.outputs == [] and c.execution_count is None for c in code), "outputs must be stripped"
    assert "MPC_MASS_FAST" in code[0].source and "FAST =" in code[0].source
    assert "conclusion" in code[-1].source.lower() or "conclusion" in code[-2].source.lower()


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
@pytest.mark.parametrize(("env", "fast"), [(None, False), ("0", False), ("1", True)])
def test_fast_is_on_only_when_the_environment_asks(path, env, fast, monkeypatch):
    """The first cell, run as is: the full study unless MPC_MASS_FAST=1."""
    if env is None:
        monkeypatch.delenv("MPC_MASS_FAST", raising=False)
    else:
        monkeypatch.setenv("MPC_MASS_FAST", env)
    first = next(c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code")
    scope: dict = {}
    exec(first.source, scope)
    assert scope["FAST"] is fast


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
    conclusion = [c for c in code if "conclusion" in c.source.lower()][-1]
    shown = " ".join(o.get("data", {}).get("text/markdown", "") for o in conclusion.outputs)
    assert "**Conclusion" in shown and any(ch.isdigit() for ch in shown), "a conclusion with its numbers is shown"
    if path.stem == "07_viewer":
        html = " ".join(o.get("data", {}).get("text/html", "") for c in code for o in c.outputs)
        assert "<iframe" in html and "127.0.0.1" in html
