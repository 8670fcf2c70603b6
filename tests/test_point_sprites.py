"""Point sprites: the vertex shader's ``gl_PointSize`` (GL_PROGRAM_POINT_SIZE) and the fragment
shader's ``gl_PointCoord``, against llvmpipe."""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import gl_reference

needs_gl = pytest.mark.skipif(
    not gl_reference.available(),
    reason="llvmpipe reference unavailable: needs moderngl and headless EGL (Mesa llvmpipe)")


@pr.vertex
def sized_vs(a, u):
    return a.position, pr.varyings(color=a.color, gl_PointSize=a.size)


@pr.fragment
def coord_fs(v, u, gl_PointCoord):
    return pr.vec4(gl_PointCoord.x, gl_PointCoord.y, v.color.z, 1.0)


@pr.fragment
def color_fs(v, u):
    return v.color


@pr.fragment
def size_fs(v, u):  # reads gl_PointSize as a varying, as any other
    return pr.vec4(v.gl_PointSize / 8.0, 0.0, 0.0, 1.0)


SPRITES = pr.Program(sized_vs, coord_fs)
SIZED = pr.Program(sized_vs, color_fs)

GL_VS = """#version 330
in vec4 position; in vec4 color; in float size;
out vec4 v_color;
void main() { gl_Position = position; gl_PointSize = size; v_color = color; }
"""
GL_COORD_FS = """#version 330
in vec4 v_color; out vec4 f;
void main() { f = vec4(gl_PointCoord, v_color.z, 1.0); }
"""
GL_COLOR_FS = """#version 330
in vec4 v_color; out vec4 f;
void main() { f = v_color; }
"""


def _points(rng, n: int, size: int, sizes) -> dict:
    """Points at random 1/256 subpixel positions (some at pixel centres and corners), spread so
    that few overlap, a few centres outside the framebuffer (clipped), each with a size."""
    cells = rng.permutation((size // 8) ** 2)[:n]
    win = np.stack([cells % (size // 8), cells // (size // 8)], -1) * 8.0 + 4.0
    jitter = rng.integers(-128, 128, (n, 2)) / 256.0 * (rng.random((n, 1)) < 0.7)
    win += rng.choice([0.0, 0.5, -0.5], (n, 2)) + jitter
    win[:3] = [[-2.0, 10.0], [size + 1.5, 20.0], [30.25, -1.0]]
    ndc = np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1)
    pos = np.hstack([ndc, rng.uniform(-0.5, 0.5, (n, 1)), np.ones((n, 1))])
    color = rng.uniform(0.1, 1.0, (n, 4))
    color[:, 3] = 1.0
    return {"position": pos.astype(np.float32).astype(np.float64), "color": color,
            "size": np.asarray(rng.choice(sizes, n), np.float64)}


def _llvmpipe(size: int, attrs: dict, fs: str):
    r = gl_reference.get_renderer(size, size)
    prog = r.program(GL_VS, fs)
    color, _ = r.render(prog, attrs, None, primitive="points", depth_func=None, program_point_size=True)
    return color


@needs_gl
@pytest.mark.parametrize("sizes", [(1.0,), (4.0,), (7.0,), (1.0, 4.0, 7.0, 2.5, 5.5)])
def test_point_coord_and_per_vertex_sizes_match_llvmpipe(sizes):
    rng = np.random.default_rng(int(sum(sizes) * 10))
    size, n = 128, 150
    attrs = _points(rng, n, size, sizes)
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, SPRITES, attrs, primitive="points", depth_func=None, point_size=3.0)
    gl_color = _llvmpipe(size, attrs, GL_COORD_FS)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert stats.clipped == 3 and theirs.sum() >= (n - 3) * min(sizes) ** 2 * 0.9
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.max() <= 1, diff.max()
    if max(sizes) >= 4:  # the coordinates span the square: near 0 at one corner, near 1 at the other
        assert fb.color[..., 0][ours].min() < 40 and fb.color[..., 0][ours].max() > 215


@needs_gl
def test_shader_point_size_covers_as_llvmpipe_and_overrides_point_size():
    rng = np.random.default_rng(11)
    size = 96
    attrs = _points(rng, 80, size, (1.0, 2.0, 3.0, 4.5, 6.0, 7.0, 0.25, 300.0))  # clamped: 1 and 255
    attrs["size"][10:] = np.minimum(attrs["size"][10:], 7.0)  # one huge point, at most a few
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, SIZED, attrs, primitive="points", depth_func=None, point_size=11.0)
    gl_color = _llvmpipe(size, attrs, GL_COLOR_FS)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    assert np.abs(fb.color.astype(int) - gl_color.astype(int)).max() <= 1


def test_point_coord_origin_lower_left_flips_t():
    size = 32
    win = np.array([[10.5, 10.5], [20.25, 21.0]])
    pos = np.hstack([np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1),
                     np.zeros((2, 1)), np.ones((2, 1))])
    attrs = {"position": pos, "color": np.ones((2, 4)), "size": np.array([5.0, 6.0])}
    imgs = {}
    for origin in ("upper_left", "lower_left"):
        fb = pr.Framebuffer(size, size, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
        pr.draw(fb, SPRITES, attrs, primitive="points", depth_func=None, point_coord_origin=origin)
        imgs[origin] = fb.color
    up, low = imgs["upper_left"], imgs["lower_left"]
    drawn = up[..., 3] > 0
    np.testing.assert_array_equal(up[..., 0], low[..., 0])
    np.testing.assert_allclose(low[..., 1][drawn], 1.0 - up[..., 1][drawn], atol=1e-6)
    # upper left: t grows downwards, s rightwards; the pixel centres of a size-5 square at 10.5
    # are 1/10 to 9/10 of the way across
    np.testing.assert_allclose(up[8:13, 10, 1], [0.1, 0.3, 0.5, 0.7, 0.9], atol=1e-6)
    np.testing.assert_allclose(up[10, 8:13, 0], [0.1, 0.3, 0.5, 0.7, 0.9], atol=1e-6)


def test_point_size_is_a_varying_the_fragment_shader_may_read_and_nan_drops_the_point():
    size = 32
    pos = np.array([[-0.5, 0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]])
    attrs = {"position": pos, "color": np.ones((3, 4)), "size": np.array([4.0, 2.0, np.nan])}
    fb = pr.Framebuffer(size, size, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, pr.Program(sized_vs, size_fs), attrs, primitive="points", depth_func=None)
    assert stats.clipped == 1 and (fb.color[..., 3] > 0).sum() == 16 + 4
    assert set(np.unique(fb.color[..., 0][fb.color[..., 3] > 0])) == {0.25, 0.5}


def test_point_coord_outside_points_is_zero():
    pos = np.array([[-1.0, -1.0, 0.0, 1.0], [3.0, -1.0, 0.0, 1.0], [-1.0, 3.0, 0.0, 1.0]])
    attrs = {"position": pos, "color": np.full((3, 4), 0.5), "size": np.ones(3)}
    fb = pr.Framebuffer(8, 8, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, SPRITES, attrs, depth_func=None)
    np.testing.assert_array_equal(fb.color[..., :2], 0.0)
    assert (fb.color[..., 2] == 0.5).all()


@pr.vertex
def vector_size_vs(a, u):
    return a.position, pr.varyings(color=a.color, gl_PointSize=pr.vec2(a.size, a.size))


def test_bad_point_sprite_input_is_a_clear_error():
    attrs = {"position": np.array([[0.0, 0.0, 0.0, 1.0]]), "color": np.ones((1, 4)), "size": np.ones(1)}
    fb = pr.Framebuffer(8, 8).clear()
    with pytest.raises(pr.ShaderError, match="gl_PointSize must be a number"):
        pr.draw(fb, pr.Program(vector_size_vs, color_fs), attrs, primitive="points")
    with pytest.raises(ValueError, match="point_coord_origin must be"):
        pr.draw(fb, SPRITES, attrs, primitive="points", point_coord_origin="top")
    assert not fb.color.any()
