"""The notebooks run: their code cells, in order, as one script in a fresh process (no Jupyter
needed; a cell's last expression is displayed by Jupyter, here it is only evaluated)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nb = json.loads(path.read_text())
    code = "\n\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    script = tmp_path / (path.stem + ".py")
    script.write_text(code + "\n\nassert fb._repr_png_().startswith(b'\\x89PNG')\n")
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr


def test_there_are_notebooks():
    assert NOTEBOOKS
