"""The stencil buffer of anti-aliased framebuffers: a value per sample, as GL's (MSAA 4x:
``fb.stencil`` (H, W, 4); supersampled f x: (f H, f W)), each covered sample taking its own
stencil and depth test and operation; never resolved. Against llvmpipe's multisampled
depth-stencil renderbuffer (resolved colour: GL cannot read a multisampled stencil buffer back)
and against the per-sample coverage of the same triangles."""
from __future__ import annotations

import numpy as np
import pytest
from test_primitives import needs_gl
from test_stencil import BUILD, CHECKER, PROG, SIZE, _passes

import pyraster as pr
from pyraster import gl_reference


def _ours(state, passes, samples=4, supersample=1, clear_stencil=5, depth="depth24", prog=PROG, **kw):
    (bp, bc), (tp, tc) = passes
    fb = pr.Framebuffer(SIZE, SIZE, depth=depth, stencil=True, samples=samples, supersample=supersample)
    fb.clear((0, 0, 0, 0), stencil=clear_stencil)
    pr.draw(fb, PROG, {"position": bp, "color": bc}, stencil=BUILD, depth_func="less")
    pr.draw(fb, prog, {"position": tp, "color": tc}, stencil=state, depth_func="less", **kw)
    return fb


def _theirs(state, passes, clear_stencil=5, depth="depth24", fs=gl_reference.PASSTHROUGH_FS, **kw):
    (bp, bc), (tp, tc) = passes
    r = gl_reference.get_renderer(SIZE, SIZE, True, 4, depth, True)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    r.render(prog, {"in_pos": bp.astype(np.float32), "in_color": bc.astype(np.float32)}, None,
             stencil=BUILD, depth_func="less", clear_stencil=clear_stencil)
    color, _ = r.render(r.program(gl_reference.PASSTHROUGH_VS, fs),
                        {"in_pos": tp.astype(np.float32), "in_color": tc.astype(np.float32)}, None,
                        stencil=state, depth_func="less", clear=False, **kw)
    return color


STATES = {
    "equal-replace": pr.Stencil("equal", ref=6, sfail="invert", dpfail="decr", dppass="replace"),
    "lequal-incr": pr.Stencil("lequal", ref=7, read_mask=0b111, sfail="zero", dpfail="incr_wrap",
                              dppass="decr_wrap", write_mask=0b1011_1111),
    "faces": pr.Stencil(front=pr.StencilFace("notequal", ref=1, read_mask=1, dppass="incr", sfail="zero"),
                        back=pr.StencilFace("gequal", ref=6, dppass="decr_wrap", dpfail="replace",
                                            sfail="invert")),
}


@needs_gl
@pytest.mark.parametrize("name", list(STATES))
@pytest.mark.parametrize("depth", ["depth24", "float32"])
def test_msaa_stencil_matches_llvmpipe(name, depth):
    """Two draws (stencil counts built per sample, then the state under test with a depth test
    that some samples fail): the resolved colour shows every sample's outcome."""
    passes = _passes(13)
    fb = _ours(STATES[name], passes, depth=depth)
    theirs = _theirs(STATES[name], passes, depth=depth)
    assert fb.stencil.shape == (SIZE, SIZE, 4)
    cov = (fb.color[..., 3] > 0) == (theirs[..., 3] > 0)
    assert cov.mean() >= 0.999, np.argwhere(~cov)[:6]
    diff = np.abs(fb.color.astype(int) - theirs.astype(int)).max(-1)
    # within 1/255 but where two triangles' depths tie within rounding (as test_stencil's)
    assert np.mean(diff <= 1) >= 0.999, np.argwhere(diff > 1)[:6]
    # the samples of a pixel disagree along edges: the per-sample state is visible
    partial = (fb.stencil != fb.stencil[..., :1]).any(-1)
    assert partial.sum() > 50
    # and the test matters: without it the second draw gives another image
    off = _ours(None, passes, depth=depth)
    assert np.mean(np.abs(off.color.astype(int) - theirs.astype(int)).max(-1) <= 1) < 0.95


# checker_fs's pixels: its gl_FragCoord.y counts rows from the top, GL's from the bottom, which
# over an even number of rows flips the parity
GL_CHECKER_FS = """#version 330
in vec4 v_color; out vec4 f;
void main() {
    if ((int(gl_FragCoord.x) + int(gl_FragCoord.y)) % 2 == 1) discard;
    f = v_color;
}
"""


@needs_gl
def test_msaa_stencil_with_discard_matches_llvmpipe():
    """Discarded fragments leave every sample's stencil value alone (the test after the shader);
    the next draw, testing equal, shows the values left."""
    passes = _passes(17)
    state = pr.Stencil("gequal", ref=6, sfail="invert", dpfail="incr", dppass="replace")
    fb = _ours(state, passes, prog=CHECKER)
    r = gl_reference.get_renderer(SIZE, SIZE, True, 4, "depth24", True)
    theirs = _theirs(state, passes, fs=GL_CHECKER_FS)
    # a third pass over the whole square where the stencil is 6 shows the stencil left
    quad = np.array([[-1, -1, -0.99, 1], [3, -1, -0.99, 1], [-1, 3, -0.99, 1.0]])
    white = np.ones((3, 4))
    show = pr.Stencil("equal", ref=6)
    pr.draw(fb, PROG, {"position": quad, "color": white}, stencil=show, depth_func=None)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    theirs, _ = r.render(prog, {"in_pos": quad.astype(np.float32), "in_color": white.astype(np.float32)},
                         None, stencil=show, depth_func=None, clear=False)
    diff = np.abs(fb.color.astype(int) - theirs.astype(int)).max(-1)
    assert np.mean(diff <= 1) >= 0.999, np.argwhere(diff > 1)[:6]
    assert (fb.color[..., 0] == 255).sum() > 100


@pytest.mark.parametrize("samples, supersample", [(4, 1), (1, 2), (4, 2)])
def test_stencil_counts_each_covered_sample(samples, supersample):
    """incr_wrap over overlapping triangles with no depth test: each sample's count is the number
    of triangles covering that sample, which the per-sample colour storage of additive draws
    (each triangle adds 1/64 of alpha) shows independently."""
    rng = np.random.default_rng(5)
    n = 12
    pos = np.hstack([rng.uniform(-1.1, 1.1, (3 * n, 2)), np.zeros((3 * n, 1)), np.ones((3 * n, 1))])
    col = np.tile([0.0, 0.0, 0.0, 1.0 / 64], (3 * n, 1))
    fb = pr.Framebuffer(24, 24, color="rgba32f", depth=None, stencil=True, samples=samples,
                        supersample=supersample).clear((0, 0, 0, 0), stencil=3)
    add = pr.Blend("one", "one", "one", "one")
    pr.draw(fb, PROG, {"position": pos, "color": col}, stencil=pr.Stencil(dppass="incr_wrap"),
            depth_func=None, blend=add)
    per_sample = np.rint(fb.sample_data("color")[..., 3] * 64).astype(int)
    f = supersample
    shape = (24 * f, 24 * f) + ((4,) if samples > 1 else ())
    assert fb.stencil.shape == shape
    np.testing.assert_array_equal(fb.stencil.astype(int), 3 + per_sample.reshape(shape))
    assert len(np.unique(fb.stencil)) >= 4
    fb.clear(stencil=9)
    assert (fb.stencil == 9).all()


def test_msaa_stencil_per_sample_depth_outcomes():
    """A front triangle, then a larger one behind it with dpfail=replace and dppass=incr: each
    sample on the front triangle's edge takes the operation of its own depth test."""
    front = np.array([[-0.7, -0.6, 0.0, 1.0], [0.6, -0.5, 0.0, 1.0], [-0.1, 0.7, 0.0, 1.0]])
    back = np.array([[-1.0, -1.0, 0.5, 1.0], [3.0, -1.0, 0.5, 1.0], [-1.0, 3.0, 0.5, 1.0]])
    white = np.ones((3, 4))
    fb = pr.Framebuffer(32, 32, stencil=True, samples=4).clear(stencil=0)
    pr.draw(fb, PROG, {"position": front, "color": white}, depth_func="less")
    covered = fb.sample_data("depth") < 1.0
    pr.draw(fb, PROG, {"position": back, "color": white}, depth_func="less",
            stencil=pr.Stencil(ref=7, dpfail="replace", dppass="incr"))
    np.testing.assert_array_equal(fb.stencil, np.where(covered, 7, 1))
    assert ((covered != covered[..., :1]).any(-1)).sum() > 10
