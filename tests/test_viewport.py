"""``draw(..., viewport=, scissor=)``: glViewport and glScissor, against llvmpipe and against
separate renders (issue 16)."""
from __future__ import annotations

import numpy as np
import pytest
from test_primitives import PROG, needs_gl

import pyraster as pr
from pyraster import gl_reference, scene
from pyraster.shaders import depth as depth_set


def _scene(rng, n=60):
    xy = rng.uniform(-1.3, 1.3, (n, 2))
    pos = np.hstack([xy, rng.uniform(-0.9, 0.9, (n, 1)), np.ones((n, 1))])
    colors = rng.uniform(0.1, 1.0, (n, 4))
    colors[:, 3] = 1.0
    return pos.astype(np.float32).astype(np.float64), colors


@needs_gl
@pytest.mark.parametrize("primitive, kw", [("triangles", {}), ("points", {"point_size": 7.0}),
                                           ("lines", {"line_width": 3.0})])
@pytest.mark.parametrize("viewport, scissor", [((8, 4, 40, 32), None), ((-10, 20, 50, 60), None),
                                               ((8, 4, 40, 32), (5, 10, 30, 20)), (None, (5, 10, 30, 20)),
                                               (None, (60, 60, 30, 30)), (None, (5, 10, 0, 20))])
def test_viewport_and_scissor_match_llvmpipe(primitive, kw, viewport, scissor):
    size = 64
    pos, colors = _scene(np.random.default_rng(2))
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, PROG, {"position": pos, "color": colors}, primitive=primitive, depth_func="less",
            viewport=viewport, scissor=scissor, **kw)
    gl_color, _ = gl_reference.render_clip_space(size, size, pos.astype(np.float32), None, colors,
                                                 depth_func="less", primitive=primitive,
                                                 viewport=viewport, scissor=scissor, **kw)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.size == 0 or diff.max() <= 1
    if scissor is not None:  # nothing outside the scissor rectangle
        x, y, w, h = scissor
        inside = np.zeros_like(ours)
        inside[max(y, 0):y + h, max(x, 0):x + w] = True
        assert not ours[~inside].any()
    if viewport is not None and primitive == "triangles":
        x, y, w, h = viewport
        inside = np.zeros_like(ours)
        inside[max(y, 0):y + h, max(x, 0):x + w] = True
        assert not ours[~inside].any() and ours.any()


def test_a_grid_of_views_equals_the_views_drawn_alone():
    """Four cameras into the quarters of one framebuffer, colour and linear depth: the same
    bytes as each view drawn into a framebuffer of its own (the window coordinates are the same
    up to the viewport's whole-pixel offset)."""
    v, f = scene.icosphere(3)
    proj = scene.perspective(40.0, 1.0, 0.5, 10.0)
    views = [scene.look_at((3 * np.cos(a), 1.0, 3 * np.sin(a)), (0, 0, 0)) for a in (0.3, 1.9, 3.5, 5.1)]
    grid = pr.Framebuffer(96, 96, attachments=["depth_linear"]).clear((0.0, 0.0, 0.0, 0.0))
    for k, view in enumerate(views):
        u = depth_set.uniforms(np.eye(4), view, proj)
        pr.draw(grid, depth_set.program, {"position": v}, f, u, cull="back", projection=proj,
                outputs=("color", "depth_linear"), viewport=((k % 2) * 48, (k // 2) * 48, 48, 48))
        alone = pr.Framebuffer(48, 48, attachments=["depth_linear"]).clear((0.0, 0.0, 0.0, 0.0))
        pr.draw(alone, depth_set.program, {"position": v}, f, u, cull="back", projection=proj,
                outputs=("color", "depth_linear"))
        rows, cols = slice((k // 2) * 48, (k // 2) * 48 + 48), slice((k % 2) * 48, (k % 2) * 48 + 48)
        np.testing.assert_array_equal(grid.color[rows, cols], alone.color)
        np.testing.assert_array_equal(grid.depth[rows, cols], alone.depth)
        np.testing.assert_allclose(grid.target("depth_linear")[rows, cols], alone.target("depth_linear"),
                                   rtol=1e-6)
        assert alone.color[..., 3].any()


def test_a_supersampled_viewport_is_in_final_pixels():
    v, f = scene.icosphere(2)
    proj = scene.perspective(40.0, 1.0, 0.5, 10.0)
    u = depth_set.uniforms(np.eye(4), scene.look_at((0, 0, 3), (0, 0, 0)), proj)
    fb = pr.Framebuffer(32, 32, supersample=2).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, depth_set.program, {"position": v}, f, u, viewport=(16, 0, 16, 16))
    drawn = fb.color[..., 3] > 0  # the resolved image
    assert drawn[:16, 16:].any() and not drawn[16:, :].any() and not drawn[:, :16].any()


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(viewport=(0, 0, 0, 8)), ValueError, "viewport width and height must be positive"),
    (dict(viewport=(0, 0, 8)), TypeError, "four ints"),
    (dict(viewport=(0.0, 0, 8, 8)), TypeError, "four ints"),
    (dict(viewport=5), TypeError, r"\(x, y, width, height\)"),
    (dict(scissor=(0, 0, -1, 8)), ValueError, "scissor width and height must be >= 0"),
    (dict(scissor=(0, 0, True, 8)), TypeError, "four ints"),
])
def test_bad_rectangles_are_clear_errors(kwargs, error, match):
    pos, colors = _scene(np.random.default_rng(0), 3)
    fb = pr.Framebuffer(8, 8).clear()
    with pytest.raises(error, match=match):
        pr.draw(fb, PROG, {"position": pos, "color": colors}, **kwargs)
    assert not fb.color.any()
