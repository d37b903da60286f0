"""The tutorial notebook (``examples/tutorial.ipynb``) runs from top to bottom: a new agent and
a new coupling declared as PHSystems, proved, exported to C for 1,000 agents on a networkx
graph, simulated and plotted. Its cells assert their own results (PROVED, REFUTED, H never
increasing); here they are executed in a fresh kernel and their outputs checked."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"


def _text(cell) -> str:
    parts = []
    for out in cell.get("outputs", []):
        if out.get("output_type") == "stream":
            parts.append(out["text"])
        elif "data" in out and "text/plain" in out["data"]:
            parts.append(out["data"]["text/plain"])
    return "".join(parts)


def test_tutorial_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat", reason="the test extra installs nbformat")
    nbclient = pytest.importorskip("nbclient", reason="the test extra installs nbclient")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit it without outputs"
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError, with the cell and its traceback, on any error
    code = [c for c in nb.cells if c.cell_type == "code"]
    text = "\n".join(_text(c) for c in code)
    assert "puck: dH/dt <= y^T u -- PROVED" in text
    assert "soft_spring: dH/dt <= y^T u -- PROVED" in text
    assert "Status.REFUTED" in text
    assert "1000 agents, 1935 springs, 7870 states" in text
    assert "proof holds for any graph" in text
    assert "puck_soft_spring.c" in text
    assert "max |z_x - (relative q_x - its initial value)| = " in text
    # the last cell draws the figure: an image output
    assert any("image/png" in out.get("data", {}) for out in code[-1].get("outputs", []))
