"""Blending in the output merger: GL's factor/equation model, per draw, with and without depth.

Tiny framebuffers with expected values written out from the formulas first; then Mesa llvmpipe
with the same blend state on the same draws (within 1/255). All draws use the shared coverage
program (clip-space positions, one uniform colour), so each blend state compiles one variant.
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import coverage_program, win_to_clip

import pyraster as pr
from pyraster import gl_reference

N = 8
QUAD = win_to_clip([(0, 0), (N, 0), (N, N), (0, N)], N, N)  # covers every pixel once
QUAD_IDX = np.array([[0, 1, 2], [0, 2, 3]])
DST = (0.2, 0.4, 0.6, 0.5)
SRC = (0.9, 0.3, 0.1, 0.25)


def unorm(c):
    """What an rgba8 framebuffer stores for c (clamped, rint(c * 255))."""
    return np.rint(np.clip(np.asarray(c, np.float64), 0.0, 1.0) * 255.0).astype(np.uint8)


def blended(blend, fmt="rgba8", src=SRC, dst=DST, depth=None, **kw):
    fb = pr.Framebuffer(N, N, color=fmt, depth=depth).clear(dst)
    pr.draw(fb, coverage_program(), {"position": QUAD}, QUAD_IDX, {"color": src},
            depth_func=None, blend=blend, **kw)
    return fb


# The presets, from their GL definitions; d is the destination as stored (rgba8: k/255).
def _expect(name, s, d):
    s = np.asarray(s, np.float64)
    d = np.asarray(d, np.float64)
    sa = s[3]
    if name == "alpha":
        return np.r_[s[:3] * sa + d[:3] * (1 - sa), sa + d[3] * (1 - sa)]
    if name == "premultiplied":
        return s + d * (1 - sa)
    if name == "additive":
        return s + d
    if name == "min":
        return np.minimum(s, d)
    return np.maximum(s, d)


@pytest.mark.parametrize("name", ["alpha", "premultiplied", "additive", "min", "max"])
def test_presets_rgba8_exact(name):
    fb = blended(name)
    d = unorm(DST) / 255.0
    want = unorm(_expect(name, SRC, d))
    assert np.array_equal(fb.color, np.broadcast_to(want, (N, N, 4))), (name, fb.color[0, 0], want)


def test_presets_written_out():
    # One preset with its numbers on paper: dst stored as (51, 102, 153, 128); src alpha 0.25.
    # r = 0.9 * 0.25 + 51/255 * 0.75 = 0.375 -> 95.6 -> 96; a = 0.25 + 128/255 * 0.75 -> 159.75 -> 160
    assert list(blended("alpha").color[3, 5]) == [96, 96, 121, 160]
    # additive saturates: 0.9 + 0.2 -> 1 -> 255
    assert list(blended("additive").color[0, 0]) == [255, 178, 178, 192]


def test_source_clamped_for_rgba8_not_for_rgba32f():
    # GL clamps the source colour for unsigned normalized buffers before blending.
    src = (2.0, -1.0, 0.5, 1.0)
    fb8 = blended("premultiplied", src=src)
    assert list(fb8.color[0, 0]) == [255, 0, 128, 255]  # (1, 0, .5, 1) + d * 0
    fbf = blended("premultiplied", fmt="rgba32f", src=src)
    assert np.array_equal(fbf.color[0, 0], np.float32([2.0, -1.0, 0.5, 1.0]))


def test_rgba32f_premultiplied_float():
    fb = blended("premultiplied", fmt="rgba32f")
    want = np.float32(_expect("premultiplied", SRC, np.float32(DST).astype(np.float64)))
    assert np.array_equal(fb.color, np.broadcast_to(want, (N, N, 4)))


def test_custom_equations_and_constant():
    # RGB: dst * constant - src * one_minus_dst_color (reverse subtract); alpha: src_alpha_saturate
    # factor is 1 for alpha, so alpha = src_a * 1 - dst_a * constant_alpha.
    b = pr.Blend(src_rgb="one_minus_dst_color", dst_rgb="constant_color", src_alpha="src_alpha_saturate",
                 dst_alpha="constant_alpha", equation_rgb="reverse_subtract", equation_alpha="subtract",
                 color=(0.5, 0.25, 1.0, 0.5))
    fb = blended(b, fmt="rgba32f")
    s = np.asarray(SRC, np.float64)
    d = np.float32(DST).astype(np.float64)
    k = np.asarray(b.color)
    want = np.r_[d[:3] * k[:3] - s[:3] * (1 - d[:3]), s[3] * 1.0 - d[3] * k[3]]
    assert np.array_equal(fb.color[2, 2], np.float32(want))
    assert np.array_equal(fb.color, np.broadcast_to(fb.color[2, 2], (N, N, 4)))


def test_blend_with_color_mask():
    # The unpacked store: masked channels keep the destination, the others blend.
    fb = blended("additive", color_mask=(True, False, True, False))
    d = unorm(DST)
    want = unorm(np.asarray(SRC) + d / 255.0)
    assert list(fb.color[1, 1]) == [want[0], d[1], want[2], d[3]]


def test_blend_with_depth_test_and_masked_writes():
    # A far opaque quad writes depth; a near translucent one blends over it without writing
    # depth; a third quad behind the far one is rejected by the depth test, blending or not.
    fb = pr.Framebuffer(N, N).clear((0.0, 0.0, 0.0, 1.0))
    prog = coverage_program()
    far = win_to_clip([(0, 0), (N, 0), (N, N), (0, N)], N, N, z=0.5)
    near = win_to_clip([(0, 0), (N // 2, 0), (N // 2, N), (0, N)], N, N, z=-0.5)  # left half
    mid = win_to_clip([(0, 0), (N, 0), (N, N), (0, N)], N, N, z=0.8)  # behind far: rejected
    pr.draw(fb, prog, {"position": far}, QUAD_IDX, {"color": (0.0, 0.0, 1.0, 1.0)})
    pr.draw(fb, prog, {"position": near}, QUAD_IDX, {"color": (1.0, 0.0, 0.0, 0.5)},
            depth_write=False, blend="alpha")
    assert list(fb.color[0, 0]) == [128, 0, 128, 255]  # half red over blue
    assert list(fb.color[0, N - 1]) == [0, 0, 255, 255]
    assert np.all(fb.depth == np.float32(0.75))  # z_ndc 0.5 -> window 0.75; the near quad wrote nothing
    pr.draw(fb, prog, {"position": mid}, QUAD_IDX, {"color": (0.0, 1.0, 0.0, 1.0)}, blend="alpha")
    assert list(fb.color[0, 0]) == [128, 0, 128, 255]  # depth test still rejects blended draws


@pytest.mark.parametrize("bad, err", [("over", ValueError), (3, TypeError)])
def test_bad_blend_argument(bad, err):
    fb = pr.Framebuffer(N, N, depth=None).clear(DST)
    before = fb.color.copy()
    with pytest.raises(err, match="blend"):
        pr.draw(fb, coverage_program(), {"position": QUAD}, QUAD_IDX, {"color": SRC},
                depth_func=None, blend=bad)
    assert np.array_equal(fb.color, before)


def test_bad_blend_state():
    with pytest.raises(ValueError, match="src_rgb"):
        pr.Blend(src_rgb="source_alpha")
    with pytest.raises(ValueError, match="equation_alpha"):
        pr.Blend(equation_alpha="multiply")
    with pytest.raises(ValueError, match="color"):
        pr.Blend(color=(0.0, 0.0, float("nan"), 1.0))
    with pytest.raises(TypeError, match="color"):
        pr.Blend(color=None)
    assert pr.Blend(color=[1, 0, 0, 1]).color == (1.0, 0.0, 0.0, 1.0)  # normalised: hashable key


# ----------------------------------------------------------------------------------------------
# llvmpipe: the same draws with the same blend state

def _random_triangles(rng, n, size):
    # Vertices on a 1/4 px grid, w = 1: float32 holds them exactly, so llvmpipe's coverage is
    # the same as ours pixel for pixel and only the blend arithmetic is compared.
    pts = np.rint(rng.uniform(-0.2 * size, 1.2 * size, (3 * n, 2)) * 4.0) / 4.0
    return win_to_clip(pts, size, size, z=np.rint(rng.uniform(-0.9, 0.9, 3 * n) * 64.0) / 64.0)


@pytest.mark.skipif(not gl_reference.available(), reason="llvmpipe (moderngl + EGL) not available")
@pytest.mark.parametrize("name", ["alpha", "premultiplied", "additive", "min", "max"])
def test_presets_match_llvmpipe(name):
    size = 32
    rng = np.random.default_rng(4)
    tris = _random_triangles(rng, 12, size)
    colors = rng.uniform(0.0, 1.0, (12, 4))
    fb = pr.Framebuffer(size, size, depth=None).clear(DST)
    r = gl_reference.get_renderer(size, size)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    gl_img = None
    worst = 0
    for i in range(12):  # one draw per triangle: each its own colour, blended over the last
        pos = tris[3 * i:3 * i + 3]
        if gl_img is not None:
            fb.color[...] = gl_img  # each blend is compared on its own: both start from GL's pixels
        pr.draw(fb, coverage_program(), {"position": pos}, None, {"color": tuple(colors[i])},
                depth_func=None, blend=name)
        gl_img, _ = r.render(prog, {"in_pos": pos.astype(np.float32),
                                    "in_color": np.repeat(colors[i:i + 1], 3, 0).astype(np.float32)},
                             None, depth_func=None, blend=pr.Blend.preset(name), clear=i == 0,
                             clear_color=DST)
        worst = max(worst, int(np.abs(fb.color.astype(int) - gl_img.astype(int)).max()))
    equal = np.mean(fb.color == gl_img)
    print(f"{name}: max |pyraster - llvmpipe| per blend = {worst}/255; last layer {equal:.2%} equal")
    assert worst <= 1



@pytest.mark.parametrize("mask", [(True, True, True, True), (True, True, True, False)],
                         ids=["packed", "per-channel"])
@pytest.mark.parametrize("color, want", [
    ((np.nan, -0.0, np.inf, 2.0), (0, 0, 255, 255)),  # NaN stores 0, as llvmpipe's clamp
    ((-np.inf, 0.5, 0.3, -1.0), (0, 128, 76, 0)),  # 127.5 and 76.5: ties to even
    ((1.5 / 255, 2.5 / 255, 0.9999, 1e300), (2, 2, 255, 255)),
])
def test_rgba8_store_clamps_and_rounds_every_value(mask, color, want):
    # The store's clamp and conversion are written for the vectoriser (min/max, through int32):
    # these are the values the plain selects and the float -> uint conversion gave.
    fb = pr.Framebuffer(N, N).clear(DST)
    pr.draw(fb, coverage_program(), {"position": QUAD}, QUAD_IDX, {"color": color},
            depth_func=None, color_mask=mask)
    want = np.where(mask, want, unorm(DST))
    assert np.array_equal(fb.color, np.broadcast_to(want.astype(np.uint8), (N, N, 4))), fb.color[0, 0]


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_vector_pack_is_the_scalar_rgba8_store(precision):
    """``blend.pack_rgba8_float32/64`` (the colour store of span loops that stay scalar) gives the
    same uint32 as the scalar lines of every other rgba8 store, for NaN, infinities, -0.0, values
    outside [0, 1], the rounding ties of each code and their neighbours, ints and random values."""
    from types import SimpleNamespace

    from numba import njit

    from pyraster.frontend import codegen
    from pyraster.stages.emitter import emit
    from pyraster.targets import blend

    def kernel(scalar_loop: bool):
        state = SimpleNamespace(color_format="rgba8", color_mask=(True,) * 4, precision=precision, blend=None)
        store = codegen.color_store([f"x[i, {c}]" for c in range(4)], state, "i", scalar_loop)
        body = [f"        {line}" for line in emit(store.values.lines + store.writes.lines)]
        ns = {"np": np, "_pr_pack_rgba8_float32": blend.pack_rgba8_float32,
              "_pr_pack_rgba8_float64": blend.pack_rgba8_float64}
        exec("def run(x, color):\n    for i in range(x.shape[0]):\n" + "\n".join(body) + "\n", ns)
        return njit(error_model="numpy")(ns["run"]), body

    ties = (np.arange(256) + 0.5) / 255.0
    near = np.concatenate([np.nextafter(ties, 2.0), np.nextafter(ties, -1.0),
                           np.nextafter(ties.astype(np.float32), np.float32(2)).astype(np.float64),
                           np.nextafter(ties.astype(np.float32), np.float32(-1)).astype(np.float64)])
    special = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 1.0, -1.0, 1.5, 255.0, 1e300, -1e-300, 5e-324,
                        np.nextafter(1.0, 2.0), np.nextafter(0.0, -1.0)])
    values = np.concatenate([special, ties, near, np.arange(256) / 255.0,
                             np.random.default_rng(9).uniform(-0.2, 1.2, 4000)])
    x = np.stack([np.roll(values, k) for k in range(4)], axis=1)
    out = []
    for scalar_loop in (False, True):
        run, body = kernel(scalar_loop)
        assert ("_pr_pack_rgba8_" in "".join(body)) is scalar_loop
        color = np.zeros(len(x), np.uint32)
        run(x, color)
        out.append(color)
    assert np.array_equal(out[0], out[1])
    assert (out[0] & 0xFF).min() == 0 and (out[0] & 0xFF).max() == 255
