"""pyraster.view and pyraster.notebook: trimesh scenes drawn as a whole (node transforms, the
scene's camera, per-geometry textures, per-face and per-vertex colours), the Renderer's argument
checks, show(), the orbit view's re-rendering (without a browser) and inline images."""
import sys

import numpy as np
import pytest
import trimesh

import pyraster as pr
from pyraster import lighting, notebook, view

FRONT = [lighting.directional((0.0, 0.0, 1.0))]  # a head light: faces towards the camera lit fully
RED, GREEN, BLUE = [220, 40, 40, 255], [40, 200, 60, 255], [40, 60, 220, 255]
HEAD_ON = view.Camera(azimuth=0.0, elevation=0.0)  # looking down -z


def _box(color, at):
    b = trimesh.creation.box((1.0, 1.0, 1.0))
    b.visual.face_colors = np.tile(color, (len(b.faces), 1))
    return b, trimesh.transformations.translation_matrix(at)


def _two_boxes():
    sc = trimesh.Scene()
    for color, at in ((RED, (-2.0, 0.0, 0.0)), (GREEN, (2.0, 0.0, 0.0))):
        mesh, transform = _box(color, at)
        sc.add_geometry(mesh, transform=transform)
    return sc


def _dominant(px):
    """'r', 'g', 'b' or '-' (background / grey) for an RGB pixel."""
    px = np.asarray(px[:3], int)
    if px.max() < 60 or px.max() - px.min() < 60:
        return "-"
    return "rgb"[int(np.argmax(px))]


def test_scene_node_transforms():
    fb = view.Renderer(_two_boxes(), "phong", lights=FRONT).render(HEAD_ON, (96, 48))
    img = fb.image()
    row = [_dominant(img[24, x]) for x in range(96)]
    # red box on the left, gap (background) in the middle, green box on the right
    assert row[30] == "r" and row[48] == "-" and row[66] == "g", "".join(row)


def test_scene_camera_is_used_on_request():
    sc = _two_boxes()
    sc.camera.fov = (40.0, 40.0)
    sc.camera_transform = trimesh.transformations.translation_matrix((2.0, 0.0, 6.0))  # above the green box
    r = view.Renderer(sc, "phong", lights=FRONT)
    img = r.render(view.SceneCamera(), (64, 64)).image()
    assert _dominant(img[32, 32]) == "g"
    assert [_dominant(img[32, x]) for x in (2, 32, 61)].count("r") == 0  # red box out of view
    # by default the whole scene is framed, as viewers do: both boxes, the gap between them
    img = r.render(None, (64, 64)).image()
    row = {_dominant(img[32, x]) for x in range(64)}
    assert {"r", "g"} <= row
    with pytest.raises(ValueError, match="no camera named 'nope'"):
        r.render(view.SceneCamera("nope"), (8, 8))


def test_per_face_colours():
    b = trimesh.creation.box((1.0, 1.0, 1.0))
    colors = np.tile(BLUE, (len(b.faces), 1))
    colors[b.face_normals[:, 2] > 0.9] = RED  # the two triangles facing +z, towards the camera
    b.visual.face_colors = colors
    img = view.Renderer(b, "phong", lights=FRONT).render(HEAD_ON, (48, 48)).image()
    assert _dominant(img[24, 24]) == "r"
    # an angled view sees the blue sides too: face colours stay per face, not blended per vertex
    camera = view.Camera(azimuth=40.0, elevation=30.0)
    img = view.Renderer(b, "phong", lights=FRONT).render(camera, (48, 48)).image()
    seen = {_dominant(p) for p in img.reshape(-1, 4)}
    assert {"r", "b"} <= seen


def test_per_vertex_colours():
    ball = trimesh.creation.icosphere(2)
    ball.visual.vertex_colors = np.where(ball.vertices[:, :1] < 0, RED, GREEN).astype(np.uint8)
    img = view.Renderer(ball, "phong", lights=FRONT).render(HEAD_ON, (64, 64)).image()
    assert _dominant(img[32, 16]) == "r" and _dominant(img[32, 48]) == "g"


def test_per_geometry_textures():
    from PIL import Image as PILImage

    sc = trimesh.Scene()
    for color, x in ((RED, -0.6), (BLUE, 0.6)):
        quad = trimesh.Trimesh([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]],
                               [[0, 1, 2], [0, 2, 3]], process=False)
        texels = np.tile(np.array(color, np.uint8), (8, 8, 1))
        texels[::2, ::2, :3] //= 2  # not one colour: a real texture, not trimesh's stand-in
        quad.visual = trimesh.visual.TextureVisuals(uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
                                                    image=PILImage.fromarray(texels))
        sc.add_geometry(quad, transform=trimesh.transformations.translation_matrix((x, 0.0, 0.0)))
    r = view.Renderer(sc, "phong", lights=FRONT)
    assert all(p.mesh.texture is not None for p in r.parts)
    img = r.render(HEAD_ON, (96, 48)).image()
    row = "".join(_dominant(img[24, x]) for x in range(96))
    assert row[30] == "r" and row[66] == "b", row


def test_scene_file_from_the_command_line(tmp_path):
    import imageio.v3 as iio

    from pyraster.tools.cli import main

    _two_boxes().export(tmp_path / "boxes.glb")
    assert main(["render", "-q", str(tmp_path / "boxes.glb"), "--camera", "0,0", "--light", "0,0,1",
                 "--size", "96x48", "-o", str(tmp_path / "boxes.png")]) == 0
    img = iio.imread(tmp_path / "boxes.png")
    assert _dominant(img[24, 30]) == "r" and _dominant(img[24, 48]) == "-" and _dominant(img[24, 66]) == "g"


# ----------------------------------------------------------------------------------------------
# Arguments


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"shader": "toon"}, ValueError, r"shader must be one of \['flat', 'gouraud'"),
    ({"shader": 3}, TypeError, "shader must be a name"),
    ({"cull": "both"}, ValueError, "cull must be"),
    ({"background": (1, 0)}, ValueError, "background must be 4"),
    ({"lights": FRONT * 5}, ValueError, "at most 4 lights"),
    ({"mesh": [1, 2, 3]}, TypeError, "mesh must be None, a file path"),
    ({"mesh": "/nonexistent/file.obj"}, FileNotFoundError, "no such file"),
])
def test_renderer_arguments(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        view.Renderer(**kwargs)


def test_textured_without_uvs_names_the_problem():
    with pytest.raises(ValueError, match="needs texture coordinates"):
        view.Renderer(trimesh.creation.box(), "textured")


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"elevation": 90.0}, ValueError, "elevation"),
    ({"azimuth": "north"}, TypeError, "azimuth must be a finite number"),
    ({"fov": 0.0}, ValueError, "fov"),
    ({"distance": -1.0}, ValueError, "distance"),
    ({"eye": (1.0, 2.0)}, ValueError, "eye must be 3"),
])
def test_camera_arguments(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        view.Camera(**kwargs)


def test_render_arguments():
    r = view.Renderer(shader="normals")
    with pytest.raises(TypeError, match="camera must be"):
        r.render("front")
    with pytest.raises(TypeError, match="size must be"):
        r.render(None, 64)
    with pytest.raises(ValueError, match="width must be between"):
        r.render(None, (0, 10))


def test_fitted_camera_frames_the_mesh():
    r = view.Renderer(shader="normals")  # the unit sphere
    for az, el, size in ((0.0, 0.0, (64, 64)), (120.0, 60.0, (96, 32)), (-45.0, -30.0, (32, 96))):
        fb = pr.Framebuffer(*size, color="rgba32f")  # as test_shading.py draws normals: no new compile
        img = r.render(view.Camera(azimuth=az, elevation=el), framebuffer=fb).image()
        cov = img[..., :3].max(axis=2) > 40
        rows, cols = np.nonzero(cov)
        h, w = size[1], size[0]
        span = max(np.ptp(rows) + 1, 0) / h if w >= h else (np.ptp(cols) + 1) / w
        assert 0.85 < span <= 1.0, (az, el, size, span)  # fills the narrower side, not cut off
        assert not cov[0].any() or not cov[-1].any()


def test_orbited_camera_turns_about_the_vertical():
    c = view.Camera(azimuth=10.0).orbited(90.0)
    assert c.azimuth == 100.0
    e = view.Camera(eye=(0.0, 1.0, 3.0), target=(0.0, 0.0, 0.0)).orbited(90.0)
    assert np.allclose(e.eye, (3.0, 1.0, 0.0))


# ----------------------------------------------------------------------------------------------
# Jupyter


def test_show_reports_compilation(capsys, monkeypatch):
    fb = pr.show(size=(32, 24))
    assert isinstance(fb, pr.Framebuffer) and fb._repr_png_().startswith(b"\x89PNG")
    capsys.readouterr()
    real = view.Renderer.render

    def compiling(self, *a, **k):  # as a first draw of an edited shader would report
        out = real(self, *a, **k)
        self.last_compiled = True
        return out

    monkeypatch.setattr(view.Renderer, "render", compiling)
    pr.show(size=(32, 24))
    assert "compiled a new program variant: this frame took" in capsys.readouterr().out
    pr.show(size=(32, 24), quiet=True)
    assert capsys.readouterr().out == ""


def test_show_with_a_program_of_your_own():
    from pyraster.shaders import phong

    # The lighting uniforms come from the Renderer; base_color is overridden by ours.
    fb = pr.show(None, phong.program, size=(32, 24), quiet=True, uniforms={"base_color": (0.0, 0.0, 1.0)},
                 lights=[lighting.directional((0.0, 0.0, 1.0))])
    r, g, b = fb.image()[12, 16, :3].astype(int)
    assert b > 200 and r == g and b > r + 100, (r, g, b)  # blue, with a white highlight added


def test_orbit_view_rerenders_without_compiling():
    ov = notebook.OrbitView(shader="textured", size=(48, 36))
    first = ov.png
    assert first.startswith(b"\x89PNG") and ov.frames == 1
    ov.set(azimuth=80.0)
    assert ov.png != first and ov.frames == 2 and ov.camera.azimuth == 80.0
    assert not ov.renderer.last_compiled  # the same compiled program, one draw per change
    d1 = ov.camera.distance
    ov.set(zoom=2.0)
    assert ov.camera.distance == pytest.approx(d1 / 2.0)
    assert "azimuth 80" in ov.status() and "zoom 2.00" in ov.status()
    with pytest.raises(ValueError, match="zoom must be"):
        ov.set(zoom=0.0)


def test_orbit_widget_sliders_rerender():
    pytest.importorskip("ipywidgets", reason="the orbit widget needs ipywidgets (pyraster[jupyter])")
    box = notebook.orbit(None, "textured", size=(48, 36))
    image = box.children[0]
    before = image.value
    box.sliders["azimuth"].value = 100.0
    assert image.value != before and box.orbit_view.camera.azimuth == 100.0
    assert "azimuth 100" in box.children[-1].value


def test_orbit_without_ipywidgets_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "ipywidgets", None)  # as if not installed
    with pytest.raises(ImportError, match=r"pip install 'pyraster\[jupyter\]'"):
        notebook.orbit()


def test_images_display_inline():
    assert notebook.Image(np.linspace(0, 1, 12).reshape(3, 4)).pixels[2, 3].tolist() == [255, 255, 255]
    assert notebook.Image(np.zeros((2, 2), bool)).png().startswith(b"\x89PNG")
    assert notebook.Image(np.zeros((2, 2, 2), np.uint8)).pixels.shape == (2, 2, 4)
    tex = pr.Texture(np.ones((4, 4, 3)))
    assert tex._repr_png_().startswith(b"\x89PNG")
    row = notebook.side_by_side(np.zeros((3, 2)), np.ones((3, 5, 4)), gap=1)
    assert row.shape == (3, 8)
    with pytest.raises(TypeError, match="uint8, bool or float"):
        notebook.Image(np.zeros((2, 2), np.int64))
    with pytest.raises(ValueError, match="same height"):
        notebook.side_by_side(np.zeros((3, 2)), np.zeros((4, 2)))
