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


def _block(lang: str, containing: str) -> str:
    """The one fenced ``lang`` block of the README that contains ``containing``."""
    found = [b for b in re.findall(rf"```{lang}\n(.*?)```", README.read_text(), re.S) if containing in b]
    assert len(found) == 1, f"{len(found)} {lang} blocks contain {containing!r}"
    return found[0]


def _shell(line: str, cwd):
    # As pasted, except that `pyraster` is this Python's module (its console script may not be on
    # PATH when the tests run without the virtual environment activated).
    line = re.sub(r"(^|&& )pyraster ", rf"\1{sys.executable} -m pyraster ", line)
    line = re.sub(r"(^|&& )python ", rf"\1{sys.executable} ", line)
    return subprocess.run(["bash", "-c", line], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_readme_command_line_section_runs(tmp_path):
    import imageio.v3 as iio

    lines = [ln for ln in _block("bash", "pyraster info").splitlines() if ln.strip()]
    for line in lines:
        out = _shell(line, tmp_path)
        assert out.returncode == 0, (line, out.stderr)
    assert iio.imread(tmp_path / "textured.png").shape == (480, 640, 4)
    assert (iio.imread(tmp_path / "flat.png")[0, 0, :3] == 255).all()  # --background 1,1,1
    assert iio.imread(tmp_path / "spin.gif", index=None).shape == (24, 240, 320, 3)
    assert np.load(tmp_path / "ids.triangle_id.npy").shape == (240, 320)
    assert (tmp_path / "ids.depth_linear.png").is_file()


def test_readme_jupyter_example_runs(tmp_path):
    (tmp_path / "example.py").write_text(_block("python", "notebook.orbit"))
    out = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    import imageio.v3 as iio

    assert iio.imread(tmp_path / "torus.png").shape == (240, 320, 4)
    assert iio.imread(tmp_path / "strip.png").shape[:2] == (120, 324)


def test_readme_trimesh_scene_example_runs(tmp_path):
    block = _block("python", "trimesh.Scene()")
    (tmp_path / "example.py").write_text(block)
    out = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert "triangles" in out.stdout
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "scene.png")
    assert img.shape == (300, 400, 4) and np.ptp(img[..., 0]) > 100
    command = re.search(r"the command line: (pyraster render .*)", block).group(1)
    out = _shell(command, tmp_path)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "scene2.png").is_file()


def test_readme_pytest_plugin_example_runs(tmp_path):
    (tmp_path / "test_render.py").write_text(_block("python", "image_regression.check"))
    out = _shell(_block("bash", "--pyraster-regen-goldens").strip(), tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "golden" / "test_phong_sphere.png").is_file()
    assert (tmp_path / "golden" / "sphere_loose.png").is_file()
    assert "pyraster goldens written" in out.stdout  # the first run wrote them...
    assert out.stdout.count("1 passed") == 2  # ...the second compared them, and passed
