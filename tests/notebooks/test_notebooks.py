"""The notebooks execute top to bottom (nbclient, real kernel)."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

#: notebooks with a dedicated test of their own (more specific assertions) are not run twice
DEDICATED = {"02_meshcat_view.ipynb"}
NOTEBOOKS = sorted(
    p for p in (Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb") if p.name not in DEDICATED
)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    """Every cell runs without error and the plotting cells produce an image."""
    monkeypatch.chdir(tmp_path)
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs), "no figure was displayed"
