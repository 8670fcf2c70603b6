"""Meshes through trimesh: attributes, faces and the material's texture wired without the user's
help, and a trimesh.Trimesh drawn directly. The shared cube's texture has coloured corner cells
(u, v) = (0, 0) red, (1, 0) blue, (0, 1) green, (1, 1) yellow, so a flipped or mirrored mapping
shows (../shared/data/meshes/SOURCES.md)."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import require_shared_mesh

import pyraster as pr
from pyraster import meshes, scene
from pyraster.shaders import textured, unlit


def test_textured_obj_with_mtl_is_upright():
    cube = meshes.load(str(require_shared_mesh("cube_uv.obj")))
    assert set(cube.attributes) == {"position", "normal", "uv"} and cube.texture is not None
    W = 64
    view = scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))  # facing the +z face, y up
    proj = scene.orthographic(-0.5, 0.5, -0.5, 0.5, 0.1, 10.0)  # the +z face fills the frame
    fb = pr.Framebuffer(W, W)
    pr.draw(fb, textured.program, cube.attributes, cube.faces,
            {"mvp": proj @ view, "texture": cube.texture}, cull="back")
    img = fb.color[..., :3].astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    k = 3  # a few pixels in from each corner, inside the corner cell (1/8 of the face)
    bottom_left, bottom_right = img[W - 1 - k, k], img[W - 1 - k, W - 1 - k]
    top_left, top_right = img[k, k], img[k, W - 1 - k]
    assert bottom_left[0] > 150 and bottom_left[1] < 100 and bottom_left[2] < 100, bottom_left  # red
    assert bottom_right[2] > 150 and bottom_right[0] < 100, bottom_right  # blue
    assert top_left[1] > 150 and top_left[0] < 100 and top_left[2] < 100, top_left  # green
    assert top_right[0] > 150 and top_right[1] > 150 and top_right[2] < 100, top_right  # yellow
    assert (r + g + b > 0).all()  # the face covers the frame


def test_ply_without_uv_or_colour():
    bunny = meshes.load(str(require_shared_mesh("bun_zipper_res4.ply")))
    assert set(bunny.attributes) == {"position", "normal"} and bunny.texture is None
    assert bunny.faces.shape == (948, 3)
    n = np.linalg.norm(bunny.attributes["normal"], axis=1)
    # unit normals, except where the file's back-to-back duplicate triangles cancel (SOURCES.md)
    assert (np.abs(n - 1.0) < 1e-6).mean() > 0.98


def test_trimesh_drawn_directly_with_vertex_colours():
    box = trimesh.creation.box()
    box.visual.vertex_colors = np.tile([255, 0, 0, 255], (len(box.vertices), 1))
    view = scene.look_at((2.0, 1.5, 3.0), (0.0, 0.0, 0.0))
    proj = scene.perspective(45.0, 1.0, 0.1, 10.0)
    fb = pr.Framebuffer(32, 32)
    stats = pr.draw(fb, unlit.program, box, uniforms={"mvp": proj @ view}, cull="back")
    assert stats.triangles == 12 and stats.fragments > 100
    drawn = fb.color[..., 3] > 0
    assert (fb.color[drawn][:, 0] == 255).all() and (fb.color[drawn][:, 1:3] == 0).all()


@pytest.mark.parametrize("content, message", [(None, "no such file"), ("not a mesh\n", "no triangles")])
def test_unreadable_files_get_clear_errors(tmp_path, content, message):
    path = tmp_path / "bad.obj"
    if content is not None:
        path.write_text(content)
    with pytest.raises(ValueError, match=message):
        meshes.load(str(path))
