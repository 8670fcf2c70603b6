"""Every notebook in notebooks/ runs, top to bottom, in a real Jupyter kernel (nbclient and
ipykernel, from the test extra), so none of them rots. Each runs in a fresh kernel in a scratch
folder; the kernel inherits PYRASTER_CACHE_DIR, so it loads the kernels the tests compiled."""
import os
import time
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT = 300  # seconds; a cold cell compiles one or two programs
# Ours are expected to show pictures; other notebooks (a study with charts) only have to run.
DISPLAY_IMAGES = {"first_image.ipynb", "tour.ipynb"}


def _execute(path: Path, cwd: Path):
    nbformat = pytest.importorskip("nbformat", reason="pip install -e '.[test]' (nbclient, ipykernel)")
    nbclient = pytest.importorskip("nbclient", reason="pip install -e '.[test]' (nbclient, ipykernel)")
    pytest.importorskip("ipykernel", reason="pip install -e '.[test]' (nbclient, ipykernel)")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                                     resources={"metadata": {"path": str(cwd)}})
    try:
        client.execute(env=dict(os.environ))
    except nbclient.exceptions.CellExecutionError as e:
        # nbclient's message has the cell's source and the traceback: the one screen to read
        pytest.fail(f"{path.name}: a cell failed\n{e}", pytrace=False)
    return nb


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    t0 = time.perf_counter()
    nb = _execute(path, tmp_path)
    print(f"{path.name}: {time.perf_counter() - t0:.1f} s")
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    if path.name in DISPLAY_IMAGES:
        pngs = [o for o in outputs if "image/png" in o.get("data", {})]
        assert len(pngs) >= 2, "the notebook should display its images inline"


def test_there_are_notebooks():
    assert {p.name for p in NOTEBOOKS} >= DISPLAY_IMAGES
