"""The command line as scripts use it: the real command in a subprocess (it inherits the test
session's PYRASTER_CACHE_DIR, so it loads the kernels compiled there), and argument handling
through ``main()`` in-process where a process start would add nothing."""
import os
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import require_shared_mesh

from pyraster.tools.cli import EXIT_INPUT, EXIT_OUTPUT, EXIT_USAGE, main


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pyraster", *map(str, args)], capture_output=True,
                          text=True, timeout=300, cwd=cwd)


def test_default_scene(tmp_path):
    out = run("render", "-o", tmp_path / "s.png", "--size", "80x60", "--light", "0,0,1")
    assert out.returncode == 0, out.stderr
    assert "wrote" in out.stdout and "triangles" in out.stdout
    img = iio.imread(tmp_path / "s.png")[..., :3].astype(int)
    assert img.shape == (60, 80, 3)
    # Phong, lit from the camera: the sphere's centre faces the light (a highlight), its rim is dark.
    assert img[30, 40].min() > 200
    assert img[30, 40].sum() > img[30, 15].sum() + 150
    assert (img[0, 0] < 40).all()  # dark background in the corner


def test_shared_mesh(tmp_path):
    mesh = require_shared_mesh("bun_zipper_res4.ply")
    out = run("render", mesh, "-o", tmp_path / "bunny.png", "--size", "96x72")
    assert out.returncode == 0, out.stderr
    assert "948 triangles" in out.stdout
    img = iio.imread(tmp_path / "bunny.png")
    lit = img[..., :3].max(axis=2) > 60
    assert 0.1 < lit.mean() < 0.8  # the bunny fills a good part of the frame, not all of it


def test_turntable_gif(tmp_path):
    # textured: the checkerboard turns with the sphere (identical frames would be merged in a GIF)
    out = run("render", "--turntable", "3", "--shader", "textured", "--camera", "0,20",
              "-o", tmp_path / "spin.gif", "--size", "48x36", "--background", "1,1,1")
    assert out.returncode == 0, out.stderr
    assert "3 frames" in out.stdout and "ms/frame" in out.stdout
    assert "turntable: 3/3 frames" in out.stderr  # the progress bar's last line (no terminal here)
    frames = iio.imread(tmp_path / "spin.gif", index=None)
    assert frames.shape[:3] == (3, 36, 48)
    assert (frames[:, 0, 0, :3] > 240).all()  # white background
    # A third of a turn (8 checker cells around the sphere) moves every check: frames differ.
    assert all(np.abs(frames[i].astype(int) - frames[i + 1].astype(int)).max() > 100 for i in range(2))


def test_wireframe_turntable(tmp_path):
    # the default sphere, head on: edges (dark lines) over the lit surface, wider with --line-width
    def edges(*args):
        out = run("render", "--wireframe", "--turntable", "2", "--camera", "0,0", "--light", "0,0,1",
                  "-o", tmp_path / "w.gif", "--size", "64x48", *args)
        assert out.returncode == 0, out.stderr
        assert "2 frames" in out.stdout
        frames = iio.imread(tmp_path / "w.gif", index=None)[..., :3].astype(int)
        assert frames.shape[1:3] == (48, 64)  # a GIF merges equal frames (a half turn of a sphere)
        disc = frames[:, 14:34, 22:42].sum(axis=3)  # inside the sphere's silhouette
        return np.mean(disc < 150)
    thin, wide = edges(), edges("--line-width", "3")
    assert 0.1 < thin < 0.6 and wide > thin * 1.5


def test_textured_obj_with_its_material(tmp_path):
    mesh = require_shared_mesh("cube_uv.obj")
    out = run("render", mesh, "-o", tmp_path / "cube.png", "--size", "96x96",
              "--camera", "30,30", "--light", "0,0,1")
    assert out.returncode == 0, out.stderr
    img = iio.imread(tmp_path / "cube.png")[..., :3].astype(int)
    face = img[30:70, 30:70].max(axis=2)
    # checker.png's light and dark cells both show: the texture from the MTL file is used
    assert (face > 150).mean() > 0.15 and ((face > 20) & (face < 80)).mean() > 0.15


def test_info_reports_versions_threads_and_cache():
    out = run("info")
    assert out.returncode == 0, out.stderr
    for word in ("pyraster 0.1.0", "numba ", "numpy ", "trimesh ", "threads ", "cache "):
        assert word in out.stdout, word
    assert os.environ["PYRASTER_CACHE_DIR"] in out.stdout


def test_console_script_installed():
    script = Path(sys.executable).parent / "pyraster"
    if not script.exists():
        pytest.skip("no pyraster console script next to this Python (not pip-installed)")
    out = subprocess.run([str(script), "info"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "pyraster" in out.stdout, out.stderr


# ----------------------------------------------------------------------------------------------
# Errors: clear messages on stderr and exit codes scripts can trust (2 usage, 3 mesh, 4 output).

def test_missing_mesh_file(tmp_path):
    out = run("render", tmp_path / "nope.obj", "-o", tmp_path / "x.png")
    assert out.returncode == EXIT_INPUT
    assert "nope.obj: no such file" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "x.png").exists()


@pytest.mark.parametrize("name, content, message", [
    ("mesh.ply", "garbage\n", "cannot read it as a mesh"),
    ("notes.txt", "hello\n", "cannot read it as a mesh"),
    ("empty.obj", "# no faces\nv 0 0 0\n", "no triangles"),
])
def test_unreadable_mesh(tmp_path, capsys, name, content, message):
    (tmp_path / name).write_text(content)
    assert main(["render", str(tmp_path / name), "-o", str(tmp_path / "x.png")]) == EXIT_INPUT
    assert message in capsys.readouterr().err


def test_textured_needs_texture_coordinates(tmp_path, capsys):
    import trimesh

    trimesh.creation.box().export(tmp_path / "box.stl")  # STL: no texture coordinates
    assert main(["render", str(tmp_path / "box.stl"), "--shader", "textured", "-o",
                 str(tmp_path / "x.png")]) == EXIT_INPUT
    assert "needs texture coordinates" in capsys.readouterr().err


@pytest.mark.parametrize("output, message", [
    ("missing/dir/x.png", "does not exist"),
    ("x.xyz", "unsupported image format .xyz"),
])
def test_unwritable_output(tmp_path, capsys, output, message):
    assert main(["render", "-o", str(tmp_path / output)]) == EXIT_OUTPUT
    assert message in capsys.readouterr().err


def test_turntable_needs_an_animation_format(tmp_path, capsys):
    assert main(["render", "--turntable", "3", "-o", str(tmp_path / "x.png")]) == EXIT_OUTPUT
    assert ".gif or .mp4" in capsys.readouterr().err


def test_mp4_without_plugin_says_what_to_install(tmp_path, capsys):
    import importlib.util

    if any(importlib.util.find_spec(m) for m in ("imageio_ffmpeg", "av")):
        pytest.skip("a video plugin is installed")
    assert main(["render", "--turntable", "3", "-o", str(tmp_path / "x.mp4")]) == EXIT_OUTPUT
    assert "imageio-ffmpeg" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--size", "10"], "size must look like 800x600"),
    (["--size", "0x10"], "between 1x1 and 32768x32768"),
    (["--shader", "toon"], "invalid choice: 'toon'"),
    (["--camera", "1,2,3,4"], "2 or 3 comma-separated numbers"),
    (["--camera", "0,95"], "elevation must be in (-90, 90)"),
    (["--camera", "0,10,-1"], "distance must be positive"),
    (["--light", "0,0,0"], "direction must not be zero"),
    (["--light", "1,2"], "3 or 6 comma-separated numbers"),
    (["--turntable", "-2"], "--turntable must be between"),
    (["--fov", "190"], "--fov must be in (0, 180)"),
    (["--background", "red"], "3 or 4 comma-separated numbers"),
    (["--eye", "1,2,3", "--target", "1,2,3"], "--eye and --target must differ"),
    (["--wireframe", "--shader", "flat"], "cannot be combined with --shader flat"),
    (["--wireframe", "--line-width", "nan"], "--line-width must be in (0, 64]"),
])
def test_bad_arguments_are_usage_errors(capsys, args, message):
    with pytest.raises(SystemExit) as e:
        main(["render", *args])
    assert e.value.code == EXIT_USAGE
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--eye", "0,0,0"], "eye and target must differ"),  # the target defaults to the mesh's centre
    (["--eye", "0,2,0", "--target", "0,0,0"], "up must not be parallel"),
])
def test_a_camera_with_no_view_is_a_usage_error(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as e:
        main(["render", *args, "-o", str(tmp_path / "x.png")])
    assert e.value.code == EXIT_USAGE
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_camera_light_and_background_options_change_the_image(tmp_path):
    def render(*args):
        path = tmp_path / "x.png"
        assert main(["render", "-q", "--size", "48x36", "-o", str(path), *args]) == 0
        return iio.imread(path)[..., :3].astype(int)

    base = render()
    assert np.abs(render("--light=-1,0,0.2") - base).max() > 60  # lit from the other side
    assert (render("--background", "0,1,0")[0, 0] == (0, 255, 0)).all()
    near = render("--camera", "20,15,1.6")  # closer than the fitted distance: the sphere fills more
    assert (near.max(axis=2) > 60).mean() > (base.max(axis=2) > 60).mean() * 1.5
    assert np.abs(render("--eye", "0,3,0.1", "--target", "0,0,0") - base).max() > 30
