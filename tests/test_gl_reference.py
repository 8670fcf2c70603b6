"""Tests of the llvmpipe reference harness itself (``pyraster.gl_reference``).

Skipped when moderngl or a headless EGL context is missing.  Small framebuffers, one cached
renderer: a few hundred milliseconds in all.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("moderngl", reason="moderngl is optional (pip install moderngl)")

from pyraster import gl_reference  # noqa: E402

if not gl_reference.available():
    pytest.skip("no headless EGL context (Mesa llvmpipe) could be created", allow_module_level=True)

W = H = 16
QUAD = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [1, 1, 0, 1], [-1, 1, 0, 1]], np.float32)
QUAD_IDX = np.array([[0, 1, 2], [0, 2, 3]])


def test_fullscreen_quad_gives_its_colour_everywhere():
    rgba = np.array([0.5, 0.25, 1.0, 1.0], np.float32)
    color, depth = gl_reference.render_clip_space(
        W, H, QUAD, QUAD_IDX, np.tile(rgba, (4, 1)), clear_color=(0.0, 1.0, 0.0, 0.0))
    assert color.shape == (H, W, 4) and color.dtype == np.uint8
    assert depth is None
    assert (color == [128, 64, 255, 255]).all()


def test_nothing_drawn_gives_the_clear_colour():
    tri_outside = np.array([[2, 2, 0, 1], [3, 2, 0, 1], [2, 3, 0, 1]], np.float32)
    color, _ = gl_reference.render_clip_space(W, H, tri_outside, None, clear_color=(0.0, 1.0, 0.0, 1.0))
    assert (color == [0, 255, 0, 255]).all()


def test_orientation_top_left_quadrant_is_top_left_of_image():
    # x < 0, y > 0 in NDC: the top-left quarter of the picture, rows 0..7 and columns 0..7.
    pos = np.array([[-1, 1, 0, 1], [0, 1, 0, 1], [-1, 0, 0, 1]], np.float32)
    color, _ = gl_reference.render_clip_space(W, H, pos, None)
    cov = color[..., 3] > 0
    rows, cols = np.nonzero(cov)
    assert cov.any() and rows.max() < H // 2 and cols.max() < W // 2
    assert cov[0, 0] and not cov[H - 1, 0] and not cov[0, W - 1]


def test_depth_readback_of_z0_plane_is_one_half():
    color, depth = gl_reference.render_clip_space(W, H, QUAD, QUAD_IDX, read_depth=True)
    assert depth.shape == (H, W) and depth.dtype == np.float32
    # D24 buffer: 0.5 is stored as round(0.5 * (2**24 - 1)) = 2**23, read back as 2**23 / (2**24 - 1).
    np.testing.assert_allclose(depth, 0.5, atol=1.0 / (2**24 - 1))
    assert (color[..., 3] == 255).all()


def test_depth_test_and_prepared_geometry_are_reused():
    r = gl_reference.get_renderer(W, H)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    assert r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS) is prog
    near = QUAD.copy()
    near[:, 2] = -0.5  # z_win 0.25
    far_left = np.array([[-1, -1, 0.5, 1], [0, -1, 0.5, 1], [0, 1, 0.5, 1], [-1, 1, 0.5, 1]], np.float32)
    white = np.ones((4, 4), np.float32)
    red = np.tile(np.array([1, 0, 0, 1], np.float32), (4, 1))
    h_near = r.prepare(prog, {"in_pos": near, "in_color": white}, QUAD_IDX)
    h_far = r.prepare(prog, {"in_pos": far_left, "in_color": red}, QUAD_IDX)
    try:
        for _ in range(2):  # the same handles draw again
            r.draw(h_near)
            color, depth = r.draw(h_far, clear=False, read_depth=True)
            assert (color == 255).all()  # the far red quad lost the depth test everywhere
            np.testing.assert_allclose(depth, 0.25, atol=1.0 / (2**24 - 1))
        color, _ = r.draw(h_far, depth_func=None)
        assert (color[:, : W // 2] == [255, 0, 0, 255]).all() and (color[:, W // 2:] == 0).all()
    finally:
        h_near.release()
        h_far.release()


def test_cull_back_uses_gl_winding():
    # Counter-clockwise in NDC (y up) = counter-clockwise as seen in the returned image: front.
    ccw = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [-1, 1, 0, 1]], np.float32)
    drawn, _ = gl_reference.render_clip_space(W, H, ccw, None, cull="back")
    culled, _ = gl_reference.render_clip_space(W, H, ccw[::-1].copy(), None, cull="back")
    assert drawn[..., 3].any() and not culled[..., 3].any()


def test_render_with_uniforms_draws():
    """Uniforms given to render() reach the program (they once went to no current context)."""
    r = gl_reference.GLRenderer(16, 16)
    try:
        prog = r.program(
            "#version 330\nin vec3 in_position; uniform mat4 mvp;\n"
            "void main() { gl_Position = mvp * vec4(in_position, 1.0); }\n",
            "#version 330\nout vec4 f; void main() { f = vec4(1.0); }\n")
        v = np.array([[-1, -1, 0], [3, -1, 0], [-1, 3, 0]], np.float32)
        color, _ = r.render(prog, {"in_position": v}, None, {"mvp": np.eye(4)})
        assert (color[..., 0] == 255).all()
        color, _ = r.render(prog, {"in_position": v}, None, {"mvp": np.zeros((4, 4))})
        assert (color[..., 0] == 0).all()
    finally:
        r.release()
