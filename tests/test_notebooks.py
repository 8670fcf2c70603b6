"""Every notebook in notebooks/ runs, top to bottom, in a real Jupyter kernel (nbclient and
ipykernel, from the test extra), so none of them rots. Each runs in a fresh kernel in a scratch
folder; the kernel inherits PYRASTER_CACHE_DIR, so it loads the kernels the tests compiled.
The notebooks are committed with their outputs; ``python -m pyraster.gallery --notebooks``
writes them again (``pyraster.gallery.execute_notebook`` runs them, there and here)."""
import json
import time
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
# Ours are expected to show pictures; other notebooks (a study with charts) only have to run.
DISPLAY_IMAGES = {"first_image.ipynb", "tour.ipynb", "multipass.ipynb"}


def _pngs(cells) -> int:
    return sum("image/png" in o.get("data", {}) for c in cells if c["cell_type"] == "code"
               for o in c.get("outputs", []))


def _execute(path: Path, cwd: Path):
    reason = "pip install -e '.[test]' (nbclient, ipykernel)"
    pytest.importorskip("nbformat", reason=reason)
    nbclient = pytest.importorskip("nbclient", reason=reason)
    pytest.importorskip("ipykernel", reason=reason)
    from pyraster import gallery

    try:
        return gallery.execute_notebook(path, cwd)
    except nbclient.exceptions.CellExecutionError as e:
        # nbclient's message has the cell's source and the traceback: the one screen to read
        pytest.fail(f"{path.name}: a cell failed\n{e}", pytrace=False)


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


@pytest.mark.parametrize("name", sorted(DISPLAY_IMAGES))
def test_notebook_is_committed_with_its_images(name):
    cells = json.loads((NOTEBOOKS[0].parent / name).read_text())["cells"]
    assert _pngs(cells) >= 2, (f"{name} has no images: write its outputs with "
                               "python -m pyraster.gallery --notebooks")


def test_there_are_notebooks():
    assert {p.name for p in NOTEBOOKS} >= DISPLAY_IMAGES
