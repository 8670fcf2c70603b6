"""The README's example runs as pasted and draws what it says."""
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_shader_example_runs(tmp_path):
    block = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)[0]
    script = tmp_path / "example.py"
    script.write_text(block)
    out = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert "DrawStats(" in out.stdout
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "stripes.png")
    assert img.shape == (300, 400, 4)
    red = (img[..., 0] > 200) & (img[..., 2] < 100)
    blue = (img[..., 2] > 200) & (img[..., 0] < 100)
    assert red.sum() > 2000 and blue.sum() > 2000  # both stripe colours on the sphere
    assert (img[0, 0] == 255).all()  # white background in the corner


def test_readme_shading_set_example_runs(tmp_path):
    block = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)[1]
    (tmp_path / "example.py").write_text(block)
    out = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "phong.png")
    lit = img[..., 2] > 100
    assert 10000 < lit.sum() < 256 * 256  # a lit blue sphere, not a blank or full frame
    assert img[..., :3].max() > 240  # with its highlight


def test_readme_render_command(tmp_path):
    out = subprocess.run([sys.executable, "-m", "pyraster", "render", "-o", str(tmp_path / "s.png"),
                          "--size", "64x48"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "s.png")
    assert img.shape == (48, 64, 4)
    assert np.ptp(img[..., 0]) > 50  # a lit sphere, not a blank frame
