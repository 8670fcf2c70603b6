"""The command line as a viewer's: anti-aliased by default, --samples/--ssaa, --texture, --save,
and the scene file's cameras (--camera scene[:NAME]). Through ``main()`` in-process (the kernels
are loaded once for the session); ``tests/test_cli.py`` runs the real command."""
from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from pyraster import view
from pyraster.tools.cli import DEFAULT_SAMPLES, EXIT_INPUT, EXIT_USAGE, main

SIZE = "64x48"


def render(tmp_path, name, *args) -> np.ndarray:
    out = tmp_path / name
    assert main(["render", "-o", str(out), "--size", SIZE, "-q", *map(str, args)]) == 0
    return iio.imread(out)


def test_anti_aliased_by_default_and_exact_with_samples_1(tmp_path):
    assert DEFAULT_SAMPLES == 4
    aa = render(tmp_path, "aa.png")
    one = render(tmp_path, "one.png", "--samples", "1")
    # --samples 1 is the single-sample image, pixel for pixel
    want = view.Renderer().render(view.Camera(), (64, 48)).image()
    assert np.array_equal(one, want)
    # MSAA: silhouette pixels are mixed with the background, so more distinct grey levels there
    bg = np.round(np.array(view.BACKGROUND) * 255).astype(int)
    edge = lambda img: ((np.abs(img[..., :3].astype(int) - bg[:3]).max(-1) > 0)  # noqa: E731
                        & (np.abs(img[..., :3].astype(int) - bg[:3]).max(-1) < 60)).sum()
    assert edge(aa) > edge(one) + 10
    ss = render(tmp_path, "ss.png", "--samples", "1", "--ssaa", "2")
    assert edge(ss) > edge(one) + 10 and not np.array_equal(ss, aa)


def test_bad_antialiasing_options_are_usage_errors(tmp_path, capsys):
    for args, message in ((["--samples", "2"], "invalid choice"), (["--ssaa", "0"], "--ssaa must be")):
        with pytest.raises(SystemExit) as e:
            main(["render", "-o", str(tmp_path / "x.png"), *args])
        assert e.value.code == EXIT_USAGE
        assert message in capsys.readouterr().err


def test_save_writes_builtin_outputs_beside_the_image(tmp_path):
    render(tmp_path, "s.png", "--save", "depth_linear,triangle_id,normal")
    depth = np.load(tmp_path / "s.depth_linear.npy")
    ids = np.load(tmp_path / "s.triangle_id.npy")
    normal = np.load(tmp_path / "s.normal.npy")
    assert depth.shape == ids.shape == (48, 64) and normal.shape == (48, 64, 3)
    assert depth.dtype == np.float32 and ids.dtype == np.int32
    hit = ids >= 0
    assert 0.2 < hit.mean() < 0.9
    assert np.isfinite(depth[hit]).all() and np.isinf(depth[~hit]).all()
    assert np.allclose(np.linalg.norm(normal[hit], axis=-1), 1.0, atol=1e-4)
    for name in ("depth_linear", "triangle_id", "normal"):
        assert iio.imread(tmp_path / f"s.{name}.png").shape[:2] == (48, 64)


def test_save_in_a_turntable(tmp_path):
    out = tmp_path / "t.gif"
    assert main(["render", "-o", str(out), "--size", "32x24", "-q", "--turntable", "3",
                 "--save", "triangle_id"]) == 0
    ids = np.load(tmp_path / "t.triangle_id.npy")
    assert ids.shape == (3, 24, 32)
    assert not np.array_equal(ids[0], ids[1])  # the sphere turns under the camera
    assert iio.imread(tmp_path / "t.triangle_id.gif", index=None).shape[:3] == (3, 24, 32)


def test_save_rejects_unknown_outputs(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["render", "-o", str(tmp_path / "x.png"), "--save", "depth"])
    assert e.value.code == EXIT_USAGE
    assert "depth_linear" in capsys.readouterr().err  # the valid names are listed


def test_texture_for_a_mesh_without_material(tmp_path, capsys):
    red = np.zeros((8, 8, 3), np.uint8)
    red[..., 0] = 230
    iio.imwrite(tmp_path / "red.png", red)
    plain = render(tmp_path, "plain.png", "--samples", "1", "--light", "0,0,1")
    tex = render(tmp_path, "tex.png", "--samples", "1", "--light", "0,0,1", "--texture", tmp_path / "red.png")
    c, p = tex[24, 24, :3].astype(int), plain[24, 24, :3].astype(int)  # beside the highlight
    assert c[0] - max(c[1], c[2]) > 100, c  # the built-in sphere has uvs: red now
    assert p[0] - max(p[1], p[2]) < 60, p  # and is its own light orange without the texture
    # a mesh without texture coordinates cannot take one
    stl = tmp_path / "tri.stl"
    stl.write_text("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                   "endloop\nendfacet\nendsolid t\n")
    assert main(["render", str(stl), "-o", str(tmp_path / "x.png"), "--texture", str(tmp_path / "red.png"),
                 "-q"]) == EXIT_INPUT
    assert "texture coordinates" in capsys.readouterr().err
    assert main(["render", "-o", str(tmp_path / "x.png"), "--texture", str(tmp_path / "none.png"),
                 "-q"]) == EXIT_INPUT
    assert "cannot read it as an image" in capsys.readouterr().err


@pytest.fixture
def camera_file(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    from test_gltf import add_cameras, box_file, edit_glb

    path = box_file(tmp_path)
    edit_glb(path, lambda doc: add_cameras(doc, [
        ("far", {"scale": [0.01, 0.01, 0.01]}, {"translation": [0.0, 0.0, 400.0]}),
        ("away", None, {"translation": [0.0, 0.0, 5.0], "rotation": [0.0, 1.0, 0.0, 0.0]})]))
    del trimesh
    return path


def test_camera_scene_and_scene_name(tmp_path, camera_file, capsys):
    framed = render(tmp_path, "framed.png", camera_file, "--samples", "1")
    first = render(tmp_path, "first.png", camera_file, "--samples", "1", "--camera", "scene")
    far = render(tmp_path, "far.png", camera_file, "--samples", "1", "--camera", "scene:far")
    assert np.array_equal(first, far) and not np.array_equal(first, framed)
    assert first[24, 32, 0] > 100  # the scaled-parent camera sees the box
    render(tmp_path, "away.png", camera_file, "--camera", "scene:away")
    assert "warning: the scene camera 'away' sees none of the geometry" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(["render", camera_file, "-o", str(tmp_path / "x.png"), "--camera", "scene:nope"])
    assert e.value.code == EXIT_USAGE
    assert "'far', 'away'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:  # the built-in sphere has no camera of its own
        main(["render", "-o", str(tmp_path / "x.png"), "--camera", "scene"])
    assert e.value.code == EXIT_USAGE
    assert "no camera of its own" in capsys.readouterr().err


def test_turntable_from_a_scene_camera(tmp_path, camera_file):
    out = tmp_path / "spin.gif"
    assert main(["render", camera_file, "-o", str(out), "--size", "32x24", "-q", "--turntable", "2",
                 "--camera", "scene:far", "--save", "triangle_id"]) == 0
    ids = np.load(tmp_path / "spin.triangle_id.npy")
    assert (ids[0] >= 0).mean() > 0.2 and (ids[1] >= 0).mean() > 0.2  # half a turn: seen from behind
    assert not np.array_equal(ids[0], ids[1])
