"""``draw(..., polygon_offset=, depth_clamp=)``: glPolygonOffset and GL_DEPTH_CLAMP, against
llvmpipe with the same state (issue 16)."""
from __future__ import annotations

import numpy as np
import pytest
from test_primitives import needs_gl

import pyraster as pr
from pyraster import gl_reference
from pyraster.targets.framebuffer import DEPTH_MAX


@pr.vertex
def clip_vs(a, u):
    """Clip-space positions as given; the colour as the one varying."""
    return a.position, pr.varyings(color=a.color)


@pr.fragment
def color_fs(v, u):
    return v.color


PROG = pr.Program(clip_vs, color_fs)
SIZE = 64
STEP = {"depth24": 1.0 / DEPTH_MAX["depth24"], "depth16": 1.0 / DEPTH_MAX["depth16"]}


def _triangles(rng, n=24, extent=0.95, z=0.9):
    """Random triangles inside the viewport (llvmpipe clips those crossing its edges, and with
    float32 depth gives each clipped piece its own r), float32-exact positions."""
    m = 3 * n
    pos = np.hstack([rng.uniform(-extent, extent, (m, 2)), rng.uniform(-z, z, (m, 1)), np.ones((m, 1))])
    colors = rng.uniform(0.2, 1.0, (m, 4))
    colors[:, 3] = 1.0
    return pos.astype(np.float32).astype(np.float64), colors


def _window_depth(fb: pr.Framebuffer) -> np.ndarray:
    return fb.depth.astype(np.float64) / DEPTH_MAX[fb.depth_format]


def _ours(pos, colors, fmt, indices=None, **state):
    fb = pr.Framebuffer(SIZE, SIZE, depth=fmt).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, PROG, {"position": pos, "color": colors}, indices, **state)
    return fb


def _theirs(pos, colors, fmt, indices=None, **state):
    return gl_reference.render_clip_space(SIZE, SIZE, pos.astype(np.float32), indices, colors,
                                          depth_format=fmt, read_depth=True, **state)


@needs_gl
@pytest.mark.parametrize("fmt", ["depth24", "float32", "depth16"])
@pytest.mark.parametrize("offset", [(1.0, 1.0), (0.0, -3.0), (2.5, 0.0), (-1.0, -40.0)])
def test_polygon_offset_moves_depth_as_llvmpipe(fmt, offset):
    """Every fragment's offset (depth with it minus depth without) equals llvmpipe's, per depth
    format: DZ, r and their combination (units alone, factor alone, both, negative)."""
    pos, colors = _triangles(np.random.default_rng(3))
    state = dict(depth_func="always")  # each pixel keeps the last triangle: no test in the way
    base, off = _ours(pos, colors, fmt, **state), _ours(pos, colors, fmt, polygon_offset=offset, **state)
    (_, g0), (c1, g1) = _theirs(pos, colors, fmt, **state), _theirs(pos, colors, fmt, polygon_offset=offset,
                                                                     **state)
    drawn = off.color[..., 3] > 0
    assert (drawn != (c1[..., 3] > 0)).sum() == 0
    ours = (_window_depth(off) - _window_depth(base))[drawn]
    theirs = (g1.astype(np.float64) - g0)[drawn]
    assert np.abs(ours).max() > 0  # the offset moved something
    # Each side rounds to the format's steps (float32: a few ulps of ~1), and llvmpipe computes
    # DZ in float32 from window positions in pixels, which agrees with our float64 DZ to a
    # relative 4e-5 on these triangles (measured): units alone match to the step.
    step = 4 * 2.0 ** -24 if fmt == "float32" else 1.01 * STEP[fmt]
    tol = step + 1e-4 * np.abs(theirs)
    err = np.abs(ours - theirs)
    assert (err <= tol).all(), (err.max(), np.unravel_index(np.argmax(err - tol), err.shape))
    # and the offset depths themselves are llvmpipe's as closely as the plain ones are
    plain_err = np.abs(_window_depth(base) - g0)[drawn]
    assert (np.abs(_window_depth(off) - g1)[drawn] <= plain_err + tol + step).all()


def _grid(n=6, tilt=0.35):
    """A tilted n x n quad grid in clip space (perspective: w varies), its triangles and its
    unique edges."""
    s = np.linspace(-0.8, 0.8, n + 1)
    x, y = np.meshgrid(s, s)
    z = tilt * y + 0.1 * x
    w = 1.0 + 0.3 * y
    pos = np.stack([x.ravel() * w.ravel(), y.ravel() * w.ravel(), z.ravel() * w.ravel(), w.ravel()], 1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tris = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    edges = np.concatenate([np.stack([a, b], 1), np.stack([a, d], 1), np.stack([a, c], 1),
                            np.stack([idx[-1, :-1], idx[-1, 1:]], 1),
                            np.stack([idx[:-1, -1], idx[1:, -1]], 1)])
    return pos.astype(np.float32).astype(np.float64), tris, edges


@pytest.mark.parametrize("fmt", ["depth24", "float32", "depth16"])
def test_lines_over_a_surface_z_fight_without_offset_and_not_with_it(fmt):
    """The classic wireframe-over-fill: the fill drawn first, then its own edges as lines with
    depth "less". Without an offset, line fragments tie or lose against the surface they lie on
    (z-fighting); with polygon_offset=(1, 1) on the fill every line pixel inside it shows."""
    pos, tris, edges = _grid()
    n = pos.shape[0]
    grey = np.tile([0.3, 0.3, 0.3, 1.0], (n, 1))
    white = np.ones((n, 4))
    shown = {}
    for offset in (None, (1.0, 1.0)):
        fb = pr.Framebuffer(SIZE, SIZE, depth=fmt).clear((0.0, 0.0, 0.0, 0.0))
        pr.draw(fb, PROG, {"position": pos, "color": grey}, tris, polygon_offset=offset)
        pr.draw(fb, PROG, {"position": pos, "color": white}, edges, primitive="lines")
        alone = pr.Framebuffer(SIZE, SIZE, depth=fmt).clear((0.0, 0.0, 0.0, 0.0))
        pr.draw(alone, PROG, {"position": pos, "color": white}, edges, primitive="lines")
        line = alone.color[..., 0] == 255
        shown[offset] = (fb.color[..., 0] == 255)[line].mean()
    assert shown[None] < 0.9  # z-fighting: a good part of the wireframe is lost
    assert shown[(1.0, 1.0)] == 1.0


@needs_gl
@pytest.mark.parametrize("fmt", ["depth24", "float32", "depth16"])
def test_wireframe_over_offset_fill_matches_llvmpipe(fmt):
    pos, tris, edges = _grid()
    n = pos.shape[0]
    grey = np.tile([0.3, 0.3, 0.3, 1.0], (n, 1))
    white = np.ones((n, 4))
    fb = pr.Framebuffer(SIZE, SIZE, depth=fmt).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, PROG, {"position": pos, "color": grey}, tris, polygon_offset=(1.0, 1.0))
    pr.draw(fb, PROG, {"position": pos, "color": white}, edges, primitive="lines")
    r = gl_reference.get_renderer(SIZE, SIZE, True, 0, fmt)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    p32 = pos.astype(np.float32)
    r.render(prog, {"in_pos": p32, "in_color": grey.astype(np.float32)}, tris, polygon_offset=(1.0, 1.0))
    gl_color, _ = r.render(prog, {"in_pos": p32, "in_color": white.astype(np.float32)}, edges.ravel(),
                           clear=False, primitive="lines")
    same = (fb.color[..., 0] == 255) == (gl_color[..., 0] == 255)  # the wireframe's pixels
    assert same.mean() >= 0.999, np.argwhere(~same)[:8]
    assert (fb.color[..., 3] == gl_color[..., 3]).all()
    assert np.abs(fb.color.astype(int) - gl_color.astype(int)).max() <= 1


@pytest.mark.parametrize("fmt", ["depth24", "float32"])
def test_coplanar_triangles_z_fight_without_offset_and_not_with_it(fmt):
    """A decal: a smaller quad in the plane of a larger one (perspective, float32 vertices, so
    each is off the plane by rounding) drawn after it with depth "less" wins only a scatter of
    its pixels; pulled forward by polygon_offset=(0, -2) it wins every one."""
    P = np.array([[-0.9, -0.9, -0.3, 1.0], [0.9, -0.9, 0.5, 1.0], [0.9, 0.9, 0.1, 1.0],
                  [-0.9, 0.9, -0.7, 1.0]]) * np.array([1.0, 1.3, 0.7, 1.6])[:, None]
    P[3] = P[0] + P[2] - P[1]  # planar in clip space, so planar on screen

    def at(s, t):
        return P[0] + s * (P[1] - P[0]) + t * (P[3] - P[0])
    decal = np.array([at(0.13, 0.17), at(0.91, 0.07), at(0.83, 0.88), at(0.11, 0.93)])
    big, decal = (p.astype(np.float32).astype(np.float64) for p in (P, decal))
    idx = np.array([[0, 1, 2], [0, 2, 3]])
    red, blue = np.tile([1.0, 0, 0, 1], (4, 1)), np.tile([0, 0, 1.0, 1], (4, 1))
    mask = _ours(decal, blue, fmt, idx).color[..., 3] > 0
    won = {}
    for offset in (None, (0.0, -2.0)):
        fb = _ours(big, red, fmt, idx)
        pr.draw(fb, PROG, {"position": decal, "color": blue}, idx, polygon_offset=offset)
        won[offset] = (fb.color[..., 2] == 255)[mask].mean()
    assert 0.0 < won[None] < 0.5
    assert won[(0.0, -2.0)] == 1.0


def test_points_and_lines_are_not_offset():
    """GL offsets polygons only: a line or point draws the same depth with or without it."""
    pos, _, edges = _grid()
    white = np.ones((pos.shape[0], 4))
    for primitive, idx in (("lines", edges), ("points", None)):
        a, b = (_ours(pos, white, "float32", idx, primitive=primitive, polygon_offset=o)
                for o in (None, (4.0, 100.0)))
        np.testing.assert_array_equal(a.depth, b.depth)


def test_the_offset_values_do_not_compile_a_variant():
    pos, colors = _triangles(np.random.default_rng(0), 4)
    fb = pr.Framebuffer(8, 8)
    pr.draw(fb, PROG, {"position": pos, "color": colors}, polygon_offset=(1.0, 2.0))
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, polygon_offset=(-3.0, 7.5))
    assert not stats.compiled


@pytest.mark.parametrize("value, error, match", [
    ((1.0,), TypeError, "two numbers"), ((1.0, "a"), TypeError, "two numbers"),
    (3.0, TypeError, r"\(factor, units\)"), ((np.nan, 1.0), ValueError, "finite"),
    ((True, 1.0), TypeError, "two numbers")])
def test_bad_polygon_offsets_are_clear_errors(value, error, match):
    pos, colors = _triangles(np.random.default_rng(0), 2)
    fb = pr.Framebuffer(8, 8).clear()
    with pytest.raises(error, match=match):
        pr.draw(fb, PROG, {"position": pos, "color": colors}, polygon_offset=value)
    assert not fb.color.any()


# ----------------------------------------------------------------------------------------------
# Depth clamp


def _crossing(rng, n=16):
    """Perspective triangles (w in [0.5, 2]) whose z runs from well before the near plane to well
    past the far one: clipped away in part without depth clamping."""
    m = 3 * n
    w = rng.uniform(0.5, 2.0, (m, 1))
    xy = rng.uniform(-0.9, 0.9, (m, 2)) * w
    z = rng.uniform(-2.5, 2.5, (m, 1)) * w
    colors = rng.uniform(0.2, 1.0, (m, 4))
    colors[:, 3] = 1.0
    return np.hstack([xy, z, w]).astype(np.float32).astype(np.float64), colors


@needs_gl
@pytest.mark.parametrize("fmt", ["depth24", "float32"])
@pytest.mark.parametrize("clamp", [False, True])
def test_depth_clamp_matches_llvmpipe(fmt, clamp):
    pos, colors = _crossing(np.random.default_rng(5))
    fb = _ours(pos, colors, fmt, depth_func="less", depth_clamp=clamp)
    gl_color, gl_depth = _theirs(pos, colors, fmt, depth_func="less", depth_clamp=clamp)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert (ours != theirs).mean() <= 0.001, np.argwhere(ours != theirs)[:8]
    both = ours & theirs
    assert np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[both].max() <= 1
    err = np.abs(_window_depth(fb) - gl_depth)[both]
    assert err.max() <= 1e-5, err.max()  # llvmpipe evaluates depth planes in float32
    if clamp:  # the near and far planes cut nothing: depth 0 and 1 are reached and kept
        plain = _ours(pos, colors, fmt, depth_func="less")
        assert ours.sum() > (plain.color[..., 3] > 0).sum()
        assert (fb.depth[ours] == 0).any()


def test_depth_clamp_draws_what_the_near_plane_would_cut_at_depth_zero():
    # a quad from z_ndc = -3 (before the near plane) to +0.5, w = 1
    pos = np.array([[-1, -1, -3.0, 1], [1, -1, -3.0, 1], [1, 1, 0.5, 1], [-1, 1, 0.5, 1.0]])
    idx = np.array([[0, 1, 2], [0, 2, 3]])
    white = np.ones((4, 4))
    cut = _ours(pos, white, "float32", idx)
    kept = _ours(pos, white, "float32", idx, depth_clamp=True)
    assert (kept.color[..., 3] > 0).all() and not (cut.color[..., 3] > 0).all()
    y = 1.0 - 2.0 * (np.arange(SIZE) + 0.5) / SIZE  # NDC y of each row's centres, row 0 on top
    expect = np.clip((-3.0 + 3.5 * (y + 1.0) / 2.0) * 0.5 + 0.5, 0.0, 1.0)
    np.testing.assert_allclose(kept.depth, np.repeat(expect[:, None], SIZE, 1), atol=1e-6)
    assert (kept.depth == 0.0).any()
    both = cut.color[..., 3] > 0
    np.testing.assert_allclose(kept.depth[both], cut.depth[both], atol=1e-6)


def test_depth_clamp_is_for_triangles():
    pos, colors = _triangles(np.random.default_rng(0), 2)
    with pytest.raises(ValueError, match="depth_clamp"):
        pr.draw(pr.Framebuffer(8, 8), PROG, {"position": pos, "color": colors}, primitive="lines",
                depth_clamp=True)
    with pytest.raises(TypeError, match="depth_clamp must be a bool"):
        pr.draw(pr.Framebuffer(8, 8), PROG, {"position": pos, "color": colors}, depth_clamp="yes")


def test_polygon_offset_in_float32_precision():
    """Program(precision="float32") adds the same offset, rounded once to float32."""
    prog32 = pr.Program(clip_vs, color_fs, precision="float32")
    prog64 = pr.Program(clip_vs, color_fs, precision="float64")
    pos, colors = _triangles(np.random.default_rng(9), 8)
    for fmt in ("depth24", "float32"):
        got = {}
        for prog in (prog64, prog32):
            fbs = [pr.Framebuffer(SIZE, SIZE, depth=fmt) for _ in range(2)]
            for fb, offset in zip(fbs, (None, (1.5, 4.0))):
                pr.draw(fb, prog, {"position": pos, "color": colors}, depth_func="always",
                        polygon_offset=offset)
            got[prog.precision] = _window_depth(fbs[1]) - _window_depth(fbs[0])
        assert np.abs(got["float64"]).max() > 0
        np.testing.assert_allclose(got["float32"], got["float64"], atol=3 * STEP["depth24"])
