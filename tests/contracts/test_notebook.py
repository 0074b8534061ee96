"""examples/quickstart.ipynb runs top to bottom in a real kernel, and shows the viewer and the table."""

from __future__ import annotations

import pytest
from problems import ROOT

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")


@pytest.mark.slow
def test_quickstart_notebook_executes(tmp_path):
    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")  # committed without outputs
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}},
                            ).execute()
    html = [o["data"]["text/html"] for c in nb.cells if c.cell_type == "code" for o in c.outputs
            if "text/html" in o.get("data", {})]
    assert sum(h.startswith("<iframe srcdoc=") for h in html) == 2  # the two-link arm and the UR5
    assert sum("<table>" in h and "position [rad]" in h for h in html) == 2
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    distance = float(text.split("largest distance from the requested positions [m]:")[1].split()[0])
    assert distance < 1e-6
