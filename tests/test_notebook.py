"""notebooks/tour.ipynb runs from top to bottom, so it cannot rot.

The suite runs it with one seed per policy instead of the notebook's three: the cell tagged
``parameters`` is followed by one that overrides it, as papermill does.  Every cell still runs;
only the comparison is smaller.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).parents[1] / "notebooks" / "tour.ipynb"
#: What the suite runs instead of the notebook's parameters.
TEST_PARAMETERS = "SEEDS = 1"


def _with_test_parameters(nb):
    """``nb`` with a cell setting :data:`TEST_PARAMETERS` right after its ``parameters`` cell."""
    cells = nb.cells
    (at,) = [i for i, c in enumerate(cells) if "parameters" in c.metadata.get("tags", [])]
    cells.insert(at + 1, nbformat.v4.new_code_cell(TEST_PARAMETERS))
    return nb


def test_tour_notebook_runs_and_shows_its_results():
    nb = _with_test_parameters(nbformat.read(NOTEBOOK, as_version=4))
    client = NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(
        o.get("text", "") + str(o.get("data", {}).get("text/markdown", "")) for o in outputs
    )
    assert "makespan" in text and "load-balancing" in text
    assert "8 runs on processes, knee:" in text  # the fleet-sizing sweep, read with pandas
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 4  # gantt, zoomed gantt, agv_gantt, layout, comparison


def test_tour_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")
