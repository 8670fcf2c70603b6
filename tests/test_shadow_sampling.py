"""Depth textures with comparison sampling (GLSL's sampler2DShadow) and the percentage-closer
filter ``pr.shadow_pcf``: against a numpy reference of GL's rules (compare each texel with the
reference, then filter) for every compare function, filter and depth format, and a full-screen
pass against llvmpipe running the equivalent GLSL.

Compiled kernels: one full-screen program (comparison + PCF lookups).
"""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr

RNG = np.random.default_rng(1717)
OPS = {"never": lambda r, d: np.zeros_like(d), "less": np.less, "lequal": np.less_equal, "equal": np.equal,
       "gequal": np.greater_equal, "greater": np.greater, "notequal": np.not_equal,
       "always": lambda r, d: np.ones_like(d)}
DMAX = {"float32": 1.0, "depth24": float((1 << 24) - 1), "depth16": 65535.0}


def np_compare(depth, dmax, s, t, ref, filt, func, clamp):
    """GL's comparison lookup of a depth image (row 0 on top) at (s, t) with clamp-to-edge."""
    d = depth[::-1].astype(np.float64) / dmax
    h, w = d.shape
    ref = np.clip(ref, 0.0, 1.0) if clamp else ref
    op = OPS[func]
    if filt == "nearest":
        i = np.clip(np.floor(s * w).astype(int), 0, w - 1)
        j = np.clip(np.floor(t * h).astype(int), 0, h - 1)
        return op(ref, d[j, i]).astype(float)
    u, v = s * w - 0.5, t * h - 0.5
    fu, fv = np.floor(u), np.floor(v)
    a, b = u - fu, v - fv
    i0, j0 = np.clip(fu.astype(int), 0, w - 1), np.clip(fv.astype(int), 0, h - 1)
    i1, j1 = np.clip(fu.astype(int) + 1, 0, w - 1), np.clip(fv.astype(int) + 1, 0, h - 1)
    c = [op(ref, d[j, i]).astype(float) for j, i in ((j0, i0), (j0, i1), (j1, i0), (j1, i1))]
    return np.clip((1 - a) * (1 - b) * c[0] + a * (1 - b) * c[1] + (1 - a) * b * c[2] + a * b * c[3], 0, 1)


def _depth_fb(fmt, w=11, h=7):
    fb = pr.Framebuffer(w, h, depth=fmt)
    fb.depth[...] = fb.encode_depth(RNG.random((h, w)))
    return fb


@pytest.mark.parametrize("fmt", ["float32", "depth24", "depth16"])
def test_comparison_matches_numpy(fmt):
    fb = _depth_fb(fmt)
    s = RNG.uniform(-0.2, 1.2, 400)
    t = RNG.uniform(-0.2, 1.2, 400)
    ref = RNG.uniform(-0.1, 1.1, 400)
    ref[:40] = fb.depth_values()[::-1].ravel()[:40]  # exact ties: "equal", "lequal" pass there
    for filt in ("nearest", "linear"):
        for func in OPS:
            rt = fb.texture("depth", filter=filt, compare=func)
            got = np.array([pr.texture(rt, pr.vec3(a, b, r)) for a, b, r in zip(s, t, ref)])
            want = np_compare(fb.depth, DMAX[fmt], s, t, ref, filt, func, clamp=fmt != "float32")
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=f"{fmt} {filt} {func}")
            assert got.min() >= 0.0 and got.max() <= 1.0


def test_linear_is_compare_then_filter():
    """A step edge of depth: 'linear' gives the fraction of the 2x2 texels that pass, weighted
    bilinearly (hardware PCF), not the comparison of the interpolated depth."""
    fb = pr.Framebuffer(2, 1, depth="float32")
    fb.depth[0] = (0.2, 0.8)
    rt = fb.texture("depth", filter="linear", compare="lequal")
    # midway between the two texel centres, ref 0.5: one passes (0.8), one fails (0.2) -> 0.5;
    # comparing the filtered depth (0.5) would give 1.0
    assert pr.texture(rt, pr.vec3(0.5, 0.5, 0.5)) == 0.5
    assert pr.texture(rt, pr.vec3(0.625, 0.5, 0.5)) == 0.75


def test_pcf_matches_numpy():
    fb = _depth_fb("float32", 16, 12)
    rt = fb.texture("depth", filter="linear", compare="less")
    s, t, ref = RNG.random(100), RNG.random(100), RNG.random(100)
    for radius in (0, 1, 2):
        got = np.array([pr.shadow_pcf(rt, (a, b, r), radius) for a, b, r in zip(s, t, ref)])
        want = np.zeros(100)
        for y in range(-radius, radius + 1):
            for x in range(-radius, radius + 1):
                want += np_compare(fb.depth, 1.0, s + x / 16, t + y / 12, ref, "linear", "less", False)
        np.testing.assert_allclose(got, want / (2 * radius + 1) ** 2, rtol=0, atol=1e-12)


def test_shadow_sampler_bad_use():
    fb = _depth_fb("float32")
    with pytest.raises(ValueError, match="3 coordinates"):
        pr.texture(fb.texture("depth", compare="less"), (0.5, 0.5))
    with pytest.raises(TypeError, match="comparison"):
        pr.shadow_pcf(fb.texture("depth"), (0.5, 0.5, 0.5), 1)
    with pytest.raises(TypeError, match="shadow"):
        pr.texture_lod(fb.texture("depth", compare="less"), (0.5, 0.5), 0.0)
    with pytest.raises(ValueError, match="mipmaps"):
        fb.texture("depth", compare="less", mipmap=True)


# ----------------------------------------------------------------------------------------------
# A full-screen pass: pyraster's compiled shader against llvmpipe with the same GLSL

@pr.fragment
def fs_shadow(v, u):
    ref = 0.05 + 0.9 * v.uv.x  # the reference varies across the screen
    c = pr.vec3(v.uv, ref)
    return pr.vec4(pr.texture(u.shadow, c), pr.shadow_pcf(u.shadow, c, 1), 0.0, 1.0)


GL_VS = """
#version 330
in vec2 in_pos;
out vec2 v_uv;
void main() { v_uv = 0.5 * (in_pos + 1.0); gl_Position = vec4(in_pos, 0.0, 1.0); }
"""
GL_FS = """
#version 330
uniform sampler2DShadow u_shadow;
in vec2 v_uv;
out vec4 f_color;
void main() { f_color = vec4(texture(u_shadow, vec3(v_uv, 0.05 + 0.9 * v_uv.x)), 0.0, 0.0, 1.0); }
"""


@pytest.fixture(scope="module")
def gl():
    from pyraster import gl_reference
    if not gl_reference.available():
        pytest.skip("llvmpipe (moderngl + EGL) not available")
    return gl_reference.GLRenderer(96, 80, depth=False)


@pytest.mark.parametrize("filt,func", [("linear", "lequal"), ("nearest", "greater")])
def test_shadow_pass_matches_llvmpipe(gl, filt, func):
    import moderngl

    w, h = 17, 11
    yy, xx = np.mgrid[0:h, 0:w]
    depth = 0.5 + 0.45 * np.sin(xx * 0.9) * np.cos(yy * 0.7)  # smooth-ish, many edges
    fb = pr.Framebuffer(w, h, depth="depth24")  # GL's depth textures (moderngl): 24-bit
    fb.depth[...] = fb.encode_depth(depth)
    out = pr.Framebuffer(gl.width, gl.height, depth=None)
    rt = fb.texture("depth", filter=filt, compare=func)
    pr.fullscreen(out, fs_shadow, {"shadow": rt})
    gl_funcs = {"lequal": "<=", "greater": ">"}
    with gl.ctx:
        data = (fb.depth_values()[::-1]).astype(np.float32)  # GL's row 0 is the bottom
        tex = gl.ctx.depth_texture((w, h), data.tobytes())
        mode = moderngl.NEAREST if filt == "nearest" else moderngl.LINEAR
        tex.filter = (mode, mode)
        tex.repeat_x = tex.repeat_y = False
        tex.compare_func = gl_funcs[func]
        tex.use(0)
    try:
        prog = gl.program(GL_VS, GL_FS)
        tri = np.array([[-1, -1], [3, -1], [-1, 3]], np.float32)
        ref, _ = gl.render(prog, {"in_pos": tri}, np.array([[0, 1, 2]]), {"u_shadow": 0}, depth_func=None)
    finally:
        with gl.ctx:
            tex.release()
    diff = np.abs(out.color[..., 0].astype(int) - ref[..., 0].astype(int))
    ok = (diff <= 2).mean()
    print(f"shadow pass vs llvmpipe, {filt} {func}: {ok:.4%} within 2/255, {(diff == 0).mean():.4%} equal, "
          f"max {diff.max()}")
    assert ok >= 0.99, f"{filt} {func}: {ok:.4%} of pixels within 2/255, max diff {diff.max()}"
    # and the compiled shader equals the Python reference (texture and PCF channels)
    ys, xs = np.mgrid[0:gl.height, 0:gl.width]
    s, t = (xs + 0.5) / gl.width, (gl.height - ys - 0.5) / gl.height
    r = 0.05 + 0.9 * s
    want0 = np_compare(fb.depth, DMAX["depth24"], s, t, r, filt, func, True)
    np.testing.assert_allclose(out.color[..., 0] / 255, want0, atol=0.5 / 255 + 1e-9)
    pcf = np.zeros_like(s)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            pcf += np_compare(fb.depth, DMAX["depth24"], s + dx / w, t + dy / h, r, filt, func, True)
    np.testing.assert_allclose(out.color[..., 1] / 255, pcf / 9, atol=0.5 / 255 + 1e-9)
