"""The float32 precision tier (the default, ``Program(precision="float32")``) against float64,
exact references and llvmpipe.

float64 (``precision="float64"``) keeps every exactness test in the other files, which ask for it.
float32 rounds the triangle's setup once per triangle and row and interpolates in float32, as
GPUs and llvmpipe do; coverage stays exact integer arithmetic, so the pixels drawn are the same.
"""
from __future__ import annotations

import numpy as np
import pytest
from test_rasterization import VARYING, _render_u
from test_shading import GL_H, GL_W, GLSL, LIGHTS, MATERIAL, MODEL, PROJ, VIEW, gl  # noqa: F401

import pyraster as pr
from pyraster import lighting, scene
from pyraster.shaders import phong, unlit


def in_float32(program: pr.Program) -> pr.Program:
    return program.with_precision("float32")


def in_float64(program: pr.Program) -> pr.Program:
    return program.with_precision("float64")


PHONG32 = in_float32(phong.program)
PHONG64 = in_float64(phong.program)
UNLIT64 = in_float64(unlit.program)
SPHERE_V, SPHERE_F = scene.icosphere(3)


def _phong(program, size=256, depth="float32", threads=None):
    import numba

    u = lighting.uniforms(MODEL, VIEW, PROJ, LIGHTS, MATERIAL)
    fb = pr.Framebuffer(size, size, depth=depth).clear((0.0, 0.0, 0.0, 0.0))
    before = numba.get_num_threads()
    try:
        if threads:
            numba.set_num_threads(threads)
        pr.draw(fb, program, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull="back")
    finally:
        numba.set_num_threads(before)
    return fb


def test_precision_is_checked():
    with pytest.raises(ValueError, match="precision must be one of"):
        pr.Program(unlit.vs, unlit.fs, precision="float16")
    assert "precision='float32'" in repr(PHONG32)


def test_float32_draws_the_same_pixels_within_one_step_of_colour_and_two_ulps_of_depth():
    a, b = _phong(PHONG64), _phong(PHONG32)
    np.testing.assert_array_equal(a.color[..., 3] > 0, b.color[..., 3] > 0)  # exact coverage
    covered = a.color[..., 3] > 0
    assert covered.sum() > 20000
    diff = np.abs(a.color.astype(int) - b.color.astype(int)).max(-1)[covered]
    assert diff.max() <= 1 and (diff == 0).mean() >= 0.999, (diff.max(), (diff == 0).mean())
    # float32 depth values of the two tiers, in units in the last place (the same sign: a
    # difference of their bit patterns as integers counts the floats between them)
    ulps = np.abs(a.depth.view(np.int32).astype(np.int64) - b.depth.view(np.int32).astype(np.int64))
    assert ulps[covered].max() <= 2, ulps[covered].max()


def test_float32_unorm_depth_within_one_unit():
    # The float32 tier scales depth to 24 and 16 bits in float32, as llvmpipe: on the sphere,
    # within one unit of the float64 tier's exact product, on the same pixels (its depth there
    # interpolates to the same float32; in general two ulps more: the next test).
    for fmt in ("depth24", "depth16"):
        a, b = _phong(PHONG64, depth=fmt), _phong(PHONG32, depth=fmt)
        covered = a.color[..., 3] > 0
        np.testing.assert_array_equal(covered, b.color[..., 3] > 0)
        units = np.abs(a.depth.astype(np.int64) - b.depth.astype(np.int64))[covered]
        assert units.max() <= 1 and (units == 0).mean() > 0.5, (fmt, units.max(), (units == 0).mean())


@pr.vertex
def _const_vs(a, u):
    return a.position, pr.varyings(c=a.color, s=pr.noperspective(a.color.x))


@pr.fragment
def _const_fs(v, u):
    return pr.vec4(v.c.x, v.c.y, v.s, 1.0)


def test_float32_interpolates_a_value_equal_at_the_vertices_to_that_value():
    # as a GPU's plane equations, t0 + b1 (t1 - t0) + b2 (t2 - t0): exact where t0 == t1 == t2 (the
    # weighted sum b0 t + b1 t + b2 t missed by an ulp here and there, whose weights sum to 1 only
    # to a few ulps: flat shading by equal corners and additive strips showed it)
    rng = np.random.default_rng(3)
    n = 40
    xy = rng.uniform(-0.9, 0.9, (n, 1, 2)) + rng.uniform(-0.5, 0.5, (n, 3, 2))
    w = rng.uniform(0.5, 4.0, (n, 3, 1))  # in perspective: the weights are quotients
    pos = np.concatenate([xy * w, rng.uniform(-0.5, 0.5, (n, 3, 1)) * w, w], axis=2).reshape(-1, 4)
    col = np.repeat(rng.uniform(0.0, 1.0, (n, 1, 3)), 3, axis=1).reshape(-1, 3)
    fb = pr.Framebuffer(97, 83, color="rgba32f", depth=None).clear((0.0, 0.0, 0.0, 0.0))
    prog = pr.Program(_const_vs, _const_fs, precision="float32")
    pr.draw(fb, prog, {"position": pos, "color": col}, np.arange(3 * n).reshape(n, 3), depth_func=None)
    got = fb.color[fb.color[..., 3] > 0][:, :3]
    assert got.shape[0] > 3000
    allowed = {tuple(np.float32(c[[0, 1, 0]])) for c in col[::3]}
    assert {tuple(c) for c in got} <= allowed


def test_float32_is_the_same_bytes_whatever_the_thread_count():
    one, two = _phong(PHONG32, threads=1), _phong(PHONG32, threads=2)
    assert np.array_equal(one.color, two.color) and np.array_equal(one.depth, two.depth)


def test_float32_perspective_interpolation_at_a_grazing_angle():
    err64, _ = _render_u(in_float64(VARYING), 64)
    err32, covered = _render_u(in_float32(VARYING), 64)
    assert covered.sum() > 800
    # Measured, u in [0, 1] stored in an rgba32f target: float64 2.3e-8 (the target's own
    # rounding), float32 8.3e-8: within 1e-4 texel of a 1024-texel texture.
    assert err64.max() < 3e-8 and err32.max() * 1024 < 1e-4, (err64.max(), err32.max())


def test_float32_agrees_with_llvmpipe(gl):  # noqa: F811 - the fixture of test_shading
    u = lighting.uniforms(MODEL, VIEW, PROJ, LIGHTS, MATERIAL)
    fb = pr.Framebuffer(GL_W, GL_H).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, PHONG32, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull="back")
    ours = fb.color.astype(np.int32)
    theirs, _ = gl.render(gl.program(*GLSL["phong"]), {"in_position": SPHERE_V, "in_normal": SPHERE_V},
                          SPHERE_F, u, cull="back", depth_func="less")
    theirs = theirs.astype(np.int32)
    np.testing.assert_array_equal(ours[..., 3] > 0, theirs[..., 3] > 0)  # the same pixels
    covered = ours[..., 3] > 0
    diff = np.abs(ours - theirs).max(-1)[covered]
    assert covered.sum() > 20000 and (diff <= 1).mean() >= 0.999, (diff.max(), (diff <= 1).mean())


def _unlit_layers(program, gl_=None):
    """Overlapping random triangles with per-vertex colours and depths, depth test less (what
    the bench's large-tris row draws), in ``program``'s precision, or by llvmpipe (``gl_``)."""
    from pyraster.tools.bench import UNLIT_FS, UNLIT_VS

    rng = np.random.default_rng(7)
    n = 60
    centre = rng.uniform(-0.8, 0.8, (n, 1, 2))
    xy = centre + rng.uniform(-0.5, 0.5, (n, 3, 2))
    pos = np.concatenate([xy, rng.uniform(-0.9, 0.9, (n, 3, 1))], axis=2).reshape(-1, 3)
    col = rng.uniform(0.0, 1.0, (3 * n, 3))
    tris = np.arange(3 * n).reshape(n, 3)
    if gl_ is not None:
        got, _ = gl_.render(gl_.program(UNLIT_VS, UNLIT_FS), {"in_position": pos, "in_color": col}, tris,
                            {"mvp": np.eye(4)}, depth_func="less")
        return got.astype(np.int32)
    fb = pr.Framebuffer(GL_W, GL_H).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, program, {"position": pos, "color": col}, tris, {"mvp": np.eye(4)})
    return fb.color.astype(np.int32)


def test_float32_colour_conversion_of_an_unlit_shader(gl):  # noqa: F811
    # The float32 tier converts float32 colour to RGBA8 in float32 (8 lanes of the span loop):
    # within one step of float64's conversion and of llvmpipe's, on the same pixels.
    f64, f32 = _unlit_layers(UNLIT64), _unlit_layers(in_float32(unlit.program))
    theirs = _unlit_layers(None, gl)
    covered = f64[..., 3] > 0
    assert covered.sum() > 30000
    for other in (f32, theirs):
        np.testing.assert_array_equal(other[..., 3] > 0, covered)
    d64 = np.abs(f32 - f64).max(-1)[covered]
    dgl = np.abs(f32 - theirs).max(-1)[covered]
    assert d64.max() <= 1 and (d64 == 0).mean() >= 0.999, (d64.max(), (d64 == 0).mean())
    assert dgl.max() <= 1 and (dgl == 0).mean() >= 0.999, (dgl.max(), (dgl == 0).mean())


@pytest.mark.parametrize("state", ["blend", "srgb", "mask", "stencil"])
def test_float32_conversions_under_fixed_function_state(state):
    # The float32 tier's colour conversion in each store path the state selects (blended,
    # sRGB-encoded, per channel under a colour mask, after the stencil test with depth24), against
    # the float64 tier: the same pixels, within one step.
    rng = np.random.default_rng(11)
    n = 40
    xy = rng.uniform(-0.8, 0.8, (n, 1, 2)) + rng.uniform(-0.5, 0.5, (n, 3, 2))
    pos = np.concatenate([xy, rng.uniform(-0.9, 0.9, (n, 3, 1))], axis=2).reshape(-1, 3)
    col = rng.uniform(0.0, 1.0, (3 * n, 3))
    tris = np.arange(3 * n).reshape(n, 3)
    kw = {"blend": {"blend": "alpha"}, "mask": {"color_mask": (True, False, True, True)},
          "stencil": {"stencil": pr.Stencil("always", dppass="incr_wrap")}}.get(state, {})
    out = []
    for program in (UNLIT64, in_float32(unlit.program)):
        fb = pr.Framebuffer(64, 64, depth="depth24", srgb=state == "srgb", stencil=state == "stencil")
        fb.clear((0.1, 0.2, 0.3, 0.5))
        pr.draw(fb, program, {"position": pos, "color": col}, tris, {"mvp": np.eye(4)}, **kw)
        out.append((fb.color.astype(np.int32), fb.depth.astype(np.int64),
                    None if fb.stencil is None else fb.stencil.copy()))
    (c64, d64, s64), (c32, d32, s32) = out
    drawn = d64 < fb.encode_depth(1.0)
    assert drawn.sum() > 1500
    np.testing.assert_array_equal(drawn, d32 < fb.encode_depth(1.0))
    diff = np.abs(c64 - c32).max(-1)
    assert diff.max() <= 1 and (diff == 0).mean() >= 0.99, (state, diff.max(), (diff == 0).mean())
    # depth24: two float32 ulps of interpolation (one unit each at most) and the scale's rounding
    assert np.abs(d64 - d32).max() <= 3, (state, np.abs(d64 - d32).max())
    if s64 is not None:
        np.testing.assert_array_equal(s64, s32)
