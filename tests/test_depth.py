"""Depth test, depth writes, depth formats, and depth with discarding fragment shaders.

Scenes are axis-aligned rectangles whose edges lie on pixel boundaries and whose depth is
constant, so every expected pixel is exact: a small numpy model of the depth test gives the
expected colour and depth. Every depth_func is its own compiled variant (~2-3 s each), so the
other tests reuse "less" and "always".
"""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr


@pr.vertex
def vs(a, u):
    return (a.position[0], a.position[1], a.position[2], a.position[3]), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


@pr.fragment
def fs_checker(v, u, frag):
    """Discards the pixels with even px + py (frag = pixel centre + 0.5)."""
    if (int(frag[0]) + int(frag[1])) % 2 == 0:
        return None
    return (v[0][0], v[0][1], v[0][2], 1.0)


# float64: these tests pin depth to the bit (the formats' exact round trip, ties, the depth
# functions); the float32 tier's depth is within 2 float32 ulps of it (tests/test_precision.py).
PROG = pr.Program(vs, fs, precision="float64")
CHECKER = pr.Program(vs, fs_checker, precision="float64")
W = H = 8
FUNCS = {"never": np.zeros_like, "less": np.less, "equal": np.equal, "lequal": np.less_equal,
         "greater": np.greater, "notequal": np.not_equal, "gequal": np.greater_equal,
         "always": np.ones_like}


def _cmp(func, z, d):
    f = FUNCS[func]
    if func in ("never", "always"):
        return f(d, dtype=bool)
    return f(z, d)


def _rect(c0, c1, r0, r1, z_ndc, rgb, w=W, h=H):
    """Two triangles covering pixel columns c0..c1 and rows r0..r1 (row 0 at the top)."""
    x0, x1 = 2.0 * c0 / w - 1.0, 2.0 * (c1 + 1) / w - 1.0
    y0, y1 = 1.0 - 2.0 * (r1 + 1) / h, 1.0 - 2.0 * r0 / h
    if np.ndim(z_ndc) == 0:
        z_ndc = [z_ndc] * 4
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    p = np.array([[x, y, z, 1.0] for (x, y), z in zip(corners, z_ndc)])
    pos = p[[0, 1, 2, 0, 2, 3]]
    return pos, np.tile(np.asarray(rgb, float), (6, 1))


def _draw(fb, rect, prog=PROG, **state):
    pos, col = rect
    return pr.draw(fb, prog, {"position": pos, "color": col}, **state)


# Rectangles in draw order: (c0, c1, r0, r1, window z, colour). Window z are exact dyadic values;
# the third equals the clear depth (0.5) and the fourth repeats the first's depth where they overlap.
RECTS = [(0, 5, 0, 5, 0.25, (1.0, 0.0, 0.0)),
         (2, 7, 2, 7, 0.75, (0.0, 1.0, 0.0)),
         (0, 7, 3, 4, 0.5, (0.0, 0.0, 1.0)),
         (4, 7, 0, 7, 0.25, (1.0, 1.0, 1.0))]
CLEAR_DEPTH = 0.5


def _model(func, write=True, clear_depth=CLEAR_DEPTH):
    """Expected rgba8 colour, float32 depth and fragment count after drawing RECTS with ``func``."""
    color = np.zeros((H, W, 4), np.uint8)
    depth = np.full((H, W), np.float32(clear_depth), np.float32)
    frags = 0
    for c0, c1, r0, r1, z, rgb in RECTS:
        inside = np.zeros((H, W), bool)
        inside[r0:r1 + 1, c0:c1 + 1] = True
        ok = inside if func is None else inside & _cmp(func, np.float32(z), depth)
        color[ok] = [round(255 * c) for c in rgb] + [255]
        frags += ok.sum()
        if write and func is not None:
            depth[ok] = np.float32(z)
    return color, depth, frags


def _render(func, write=True, clear_depth=CLEAR_DEPTH, fmt="float32"):
    fb = pr.Framebuffer(W, H, depth=fmt).clear((0, 0, 0, 0), clear_depth)
    frags = 0
    for c0, c1, r0, r1, z, rgb in RECTS:
        rect = _rect(c0, c1, r0, r1, 2.0 * z - 1.0, rgb)
        frags += _draw(fb, rect, depth_func=func, depth_write=write).fragments
    return fb, frags


@pytest.mark.parametrize("func", list(FUNCS))
def test_depth_func(func):
    fb, frags = _render(func)
    color, depth, n = _model(func)
    assert np.array_equal(fb.color, color)
    assert np.array_equal(fb.depth, depth)
    assert frags == n


def _letters(fb):
    names = {(255, 0, 0, 255): "R", (0, 255, 0, 255): "G", (0, 0, 255, 255): "B",
             (255, 255, 255, 255): "X", (0, 0, 0, 0): "."}
    return ["".join(names[tuple(int(c) for c in fb.color[y, x])] for x in range(W)) for y in range(H)]


def test_depth_less_and_greater_written_out():
    # less, clear 0.5: rect 1 (0.25) passes; rect 2 (0.75) and rect 3 (0.5) fail everywhere; rect 4
    # (0.25) fails on rect 1's 0.25 and passes on the cleared 0.5.
    fb, frags = _render("less")
    assert _letters(fb) == ["RRRRRRXX"] * 6 + ["....XXXX"] * 2
    assert frags == 36 + 0 + 0 + 20
    # greater: rect 1 fails; rect 2 passes (0.75 > 0.5); rect 3 fails on 0.5 and 0.75; rect 4 fails.
    fb, frags = _render("greater")
    assert _letters(fb) == ["........"] * 2 + ["..GGGGGG"] * 6
    assert frags == 36
    assert np.all(fb.depth[2:, 2:] == np.float32(0.75)) and np.all(fb.depth[:2] == np.float32(0.5))


def test_depth_write_false_keeps_the_depth_buffer():
    fb, _ = _render("less", write=False)
    color, depth, _ = _model("less", write=False)
    assert np.array_equal(fb.color, color) and np.array_equal(fb.depth, depth)
    assert np.all(fb.depth == np.float32(CLEAR_DEPTH))
    # Only rect 2 (0.75) and rect 3 (0.5, not less than 0.5) fail, so the last draw wins elsewhere.
    assert np.array_equal(fb.color[0, :, 0], [255] * 8) and np.array_equal(fb.color[7, 4:], [[255] * 4] * 4)


def test_depth_func_none_disables_test_and_writes():
    fb, frags = _render(None)
    color, depth, _ = _model(None)
    assert np.array_equal(fb.color, color)
    assert np.all(fb.depth == np.float32(CLEAR_DEPTH))  # depth is not written without a test
    assert frags == sum((c1 - c0 + 1) * (r1 - r0 + 1) for c0, c1, r0, r1, _, _ in RECTS)
    # And the framebuffer may have no depth attachment at all.
    fb2 = pr.Framebuffer(W, H, depth=None)
    for c0, c1, r0, r1, z, rgb in RECTS:
        _draw(fb2, _rect(c0, c1, r0, r1, 2.0 * z - 1.0, rgb), depth_func=None)
    assert np.array_equal(fb2.color, color) and fb2.depth is None


@pytest.mark.parametrize("clear_depth", [0.0, 0.3, 1.0])
def test_clear_depth_value(clear_depth):
    fb = pr.Framebuffer(W, H).clear((0, 0, 0, 0), clear_depth)
    assert np.all(fb.depth == np.float32(clear_depth))
    fb, _ = _render("less", clear_depth=clear_depth)
    color, depth, _ = _model("less", clear_depth=clear_depth)
    assert np.array_equal(fb.color, color) and np.array_equal(fb.depth, depth)


# ----------------------------------------------------------------------------------------------
# Formats

ZS = np.array([0.0, 1e-9, 1.0 / 3.0, 0.1, 0.2, 0.5, 0.5 + 2.0 ** -20, 0.7, 0.8, 0.9, 0.99,
               0.999, 0.9999, 1.0 - 2.0 ** -25, 0.123456789, 1.0])


def _stored(fmt, zw):
    if fmt == "float32":
        return np.float32(zw)
    bits = 24 if fmt == "depth24" else 16
    return np.rint(zw * (2.0 ** bits - 1.0))


@pytest.mark.parametrize("fmt", ["float32", "depth24", "depth16"])
def test_depth_format_round_trip(fmt):
    fb = pr.Framebuffer(W, H, depth=fmt).clear((0, 0, 0, 0), 1.0)
    assert fb.depth.dtype == {"float32": np.float32, "depth24": np.uint32, "depth16": np.uint16}[fmt]
    want = np.empty((H, W))
    for k, z in enumerate(ZS):  # 16 rectangles of 2 x 2 pixels
        zn = 2.0 * z - 1.0
        zw = zn * 0.5 + 0.5  # the window depth of the vertices, as glDepthRange(0, 1)
        c, r = 2 * (k % 4), 2 * (k // 4)
        _draw(fb, _rect(c, c + 1, r, r + 1, zn, (1.0, 1.0, 1.0)), depth_func="always")
        want[r:r + 2, c:c + 2] = _stored(fmt, zw)
    assert np.array_equal(fb.depth.astype(np.float64), want), np.argwhere(fb.depth != want)
    vals = fb.depth_values()
    assert vals.dtype == np.float64 and vals.min() >= 0.0 and vals.max() <= 1.0
    if fmt == "float32":
        assert np.array_equal(vals, want)
    else:
        m = 2.0 ** (24 if fmt == "depth24" else 16) - 1.0
        assert np.allclose(vals, want / m, rtol=0, atol=1e-12)
        assert np.abs(vals - np.repeat(np.repeat(ZS.reshape(4, 4), 2, 0), 2, 1)).max() <= 0.5 / m + 1e-12
        assert fb.depth.max() <= m


@pytest.mark.parametrize("fmt", ["float32", "depth24", "depth16"])
def test_depth_format_sloped_plane_and_clear(fmt):
    # A plane z_win = 0.05 + 0.9 * x / W across the frame, drawn over a cleared value.
    fb = pr.Framebuffer(W, H, depth=fmt).clear((0, 0, 0, 0), 0.3)
    m = 1.0 if fmt == "float32" else 2.0 ** (24 if fmt == "depth24" else 16) - 1.0
    if fmt != "float32":
        assert np.all(fb.depth == np.rint(0.3 * m))
    zl, zr = 0.05, 0.95
    # corners: bottom-left, bottom-right, top-right, top-left
    zn = [2 * zl - 1, 2 * zr - 1, 2 * zr - 1, 2 * zl - 1]
    _draw(fb, _rect(0, W - 1, 0, H - 1, zn, (1.0, 1.0, 1.0)), depth_func="always")
    x = (np.arange(W) + 0.5) / W
    want = np.tile(zl + (zr - zl) * x, (H, 1))
    got = fb.depth_values()
    tol = 1e-7 if fmt == "float32" else 0.5 / m + 1e-9
    assert np.abs(got - want).max() <= tol
    assert got.min() >= 0.0 and got.max() <= 1.0


# ----------------------------------------------------------------------------------------------
# Discard: a fragment shader that may discard must not write depth (or colour) where it does.

def test_discarded_fragments_write_no_depth():
    fb = pr.Framebuffer(W, H).clear((0, 0, 0, 0), 1.0)
    s1 = _draw(fb, _rect(0, W - 1, 0, H - 1, -0.5, (1.0, 0.0, 0.0)), prog=CHECKER, depth_func="less")
    py, px = np.mgrid[0:H, 0:W]
    kept = (px + py) % 2 == 1
    assert s1.fragments == kept.sum()
    assert np.all(fb.depth[kept] == np.float32(0.25)) and np.all(fb.depth[~kept] == 1.0)
    assert np.all(fb.color[kept] == [255, 0, 0, 255]) and np.all(fb.color[~kept] == 0)
    # A farther plane drawn afterwards shows through exactly where the first one discarded.
    s2 = _draw(fb, _rect(0, W - 1, 0, H - 1, 0.0, (0.0, 1.0, 0.0)), depth_func="less")
    assert s2.fragments == (~kept).sum()
    assert np.all(fb.color[~kept] == [0, 255, 0, 255]) and np.all(fb.color[kept] == [255, 0, 0, 255])
    assert np.all(fb.depth[~kept] == np.float32(0.5))


def test_discarding_shader_still_depth_tests():
    fb = pr.Framebuffer(W, H).clear((0, 0, 0, 0), 1.0)
    _draw(fb, _rect(0, 3, 0, H - 1, -0.5, (0.0, 0.0, 1.0)), depth_func="less")  # near plane on the left
    _draw(fb, _rect(0, W - 1, 0, H - 1, 0.0, (1.0, 0.0, 0.0)), prog=CHECKER, depth_func="less")
    py, px = np.mgrid[0:H, 0:W]
    red = ((px + py) % 2 == 1) & (px >= 4)
    blue = px < 4
    assert np.all(fb.color[red] == [255, 0, 0, 255]) and np.all(fb.color[blue] == [0, 0, 255, 255])
    assert np.all(fb.color[~red & ~blue] == 0)
    assert np.all(fb.depth[blue] == np.float32(0.25)) and np.all(fb.depth[red] == np.float32(0.5))
    assert np.all(fb.depth[~red & ~blue] == 1.0)
