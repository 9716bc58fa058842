"""notebooks/02_meshcat_view.ipynb runs top to bottom in a real kernel (no browser needed)."""

from __future__ import annotations

from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "02_meshcat_view.ipynb"


def test_meshcat_notebook_shows_views_inline_and_exports(tmp_path, monkeypatch):
    """Every cell runs, three inline Meshcat views are displayed and the HTML export is written."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("PIDROBUST_NB_OUT", str(tmp_path))
    monkeypatch.setenv("PIDROBUST_NB_DURATION", "3")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert nb.metadata.kernelspec.name == "python3"
    nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    views = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert len(views) == 3 and all("<iframe srcdoc=" in v and "MeshCat.Viewer" in v for v in views)
    export = tmp_path / "pidrobust_paper_arm.html"
    assert export.is_file() and export.stat().st_size > 100_000
