"""The stencil buffer and test: ``Framebuffer(..., stencil=True)`` and ``draw(..., stencil=
pr.Stencil(...))``, against llvmpipe with the same GL state, per function, per operation and per
face (issue 16)."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numba
import numpy as np
import pytest
from test_primitives import needs_gl

import pyraster as pr
from pyraster import gl_reference
from pyraster.targets.stencil import FUNCS, OPS


@pr.vertex
def clip_vs(a, u):
    """Clip-space positions as given; the colour as the one varying."""
    return a.position, pr.varyings(color=a.color)


@pr.fragment
def color_fs(v, u):
    return v.color


@pr.fragment
def checker_fs(v, u, gl_FragCoord):
    """Discards the pixels with even px + py."""
    if (int(gl_FragCoord.x) + int(gl_FragCoord.y)) % 2 == 0:
        return None
    return v.color


PROG = pr.Program(clip_vs, color_fs)
CHECKER = pr.Program(clip_vs, checker_fs)
SIZE = 48


def _triangles(rng, n, both_windings=True):
    m = 3 * n
    pos = np.hstack([rng.uniform(-1.1, 1.1, (m, 2)), rng.uniform(-0.9, 0.9, (m, 1)), np.ones((m, 1))])
    if not both_windings:  # every triangle counter-clockwise on screen
        p = pos.reshape(n, 3, 4)
        e1, e2 = p[:, 1, :2] - p[:, 0, :2], p[:, 2, :2] - p[:, 0, :2]
        cw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
        p[cw] = p[cw][:, ::-1]
        pos = p.reshape(m, 4)
    colors = rng.uniform(0.2, 1.0, (m, 4))
    colors[:, 3] = 1.0
    return pos.astype(np.float32).astype(np.float64), colors


def _passes(seed=7):
    """Three draws: stencil counts built by incr_wrap over overlapping triangles, then the state
    under test over another set with a depth test that some fragments fail."""
    rng = np.random.default_rng(seed)
    build = _triangles(rng, 24)
    test = _triangles(rng, 16)
    return build, test


BUILD = pr.Stencil("always", dppass="incr_wrap", dpfail="incr_wrap")


def _ours(state, passes, fs_prog=PROG, clear_stencil=5, **kw):
    (bp, bc), (tp, tc) = passes
    fb = pr.Framebuffer(SIZE, SIZE, depth="depth24", stencil=True).clear((0, 0, 0, 0), stencil=clear_stencil)
    pr.draw(fb, PROG, {"position": bp, "color": bc}, stencil=BUILD, depth_func="less")
    pr.draw(fb, fs_prog, {"position": tp, "color": tc}, stencil=state, depth_func="less", **kw)
    return fb


def _theirs(state, passes, clear_stencil=5, **kw):
    (bp, bc), (tp, tc) = passes
    r = gl_reference.get_renderer(SIZE, SIZE, True, 0, "depth24", True)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    r.render(prog, {"in_pos": bp.astype(np.float32), "in_color": bc.astype(np.float32)}, None,
             stencil=BUILD, depth_func="less", clear_stencil=clear_stencil)
    color, _ = r.render(prog, {"in_pos": tp.astype(np.float32), "in_color": tc.astype(np.float32)}, None,
                        stencil=state, depth_func="less", clear=False, **kw)
    return color, r.read_stencil()


def _agree(fb, theirs):
    color, stencil = theirs
    same = fb.stencil == stencil
    assert same.mean() >= 0.999, (np.argwhere(~same)[:6], fb.stencil[~same][:6], stencil[~same][:6])
    cov = (fb.color[..., 3] > 0) == (color[..., 3] > 0)
    assert cov.mean() >= 0.999
    # colour within 1/255 but where two triangles' depths tie within rounding (the depth test
    # then picks either, on either side)
    close = np.abs(fb.color.astype(int) - color.astype(int)).max(-1) <= 1
    assert close.mean() >= 0.999, np.argwhere(~close)[:6]


@needs_gl
@pytest.mark.parametrize("func", list(FUNCS))
def test_each_function_matches_llvmpipe(func):
    """Each comparison, with a read mask and a reference that split the stored values, and
    distinct operations on the three outcomes so each shows in the buffer."""
    state = pr.Stencil(func, ref=2, read_mask=0b11, sfail="invert", dpfail="decr", dppass="replace")
    passes = _passes()
    fb = _ours(state, passes)
    _agree(fb, _theirs(state, passes))
    assert len(np.unique(fb.stencil)) >= 3


@needs_gl
@pytest.mark.parametrize("op", list(OPS))
@pytest.mark.parametrize("where", ["sfail", "dpfail", "dppass"])
def test_each_operation_matches_llvmpipe(op, where):
    """Each operation on each outcome, through a write mask that keeps some bits: counts near 0
    and 255 (clear values) reach the saturating and wrapping ends."""
    kw = {"sfail": "keep", "dpfail": "keep", "dppass": "keep", where: op}
    state = pr.Stencil("lequal", ref=3, read_mask=0xFF, write_mask=0b1011_1111, **kw)
    passes = _passes(11)
    for clear in (0, 254):
        fb = _ours(state, passes, clear_stencil=clear)
        _agree(fb, _theirs(state, passes, clear_stencil=clear))


@needs_gl
@pytest.mark.parametrize("front_face", ["ccw", "cw"])
def test_front_and_back_faces_have_their_own_state(front_face):
    """glStencil*Separate: front faces increment and pass only where the count is even, back
    faces decrement and replace with their own reference."""
    front = pr.StencilFace("notequal", ref=1, read_mask=1, dppass="incr", sfail="zero", write_mask=0x7F)
    back = pr.StencilFace("gequal", ref=6, dppass="decr_wrap", dpfail="replace", sfail="invert")
    state = pr.Stencil(front=front, back=back)
    passes = _passes(3)
    fb = _ours(state, passes, front_face=front_face)
    _agree(fb, _theirs(state, passes, front_face=front_face))
    # and the faces differ: the same state on both faces gives another buffer
    one = _ours(pr.Stencil(front=front, back=front), passes, front_face=front_face)
    assert (one.stencil != fb.stencil).any()


@needs_gl
def test_culling_and_stencil_for_shadow_volume_style_counting():
    """Front faces incr_wrap, back faces decr_wrap on depth fail (z-fail counting), with the
    colour masked: as llvmpipe."""
    state = pr.Stencil(front=pr.StencilFace(dpfail="incr_wrap"), back=pr.StencilFace(dpfail="decr_wrap"))
    passes = _passes(5)
    fb = _ours(state, passes, color_mask=(False,) * 4, depth_write=False)
    color, stencil = _theirs(state, passes, depth_write=False)
    np.testing.assert_array_equal(fb.stencil, stencil)


def test_the_stencil_test_comes_after_scissor_and_before_depth():
    """A fragment outside the scissor box touches nothing; one that fails the stencil test takes
    sfail and never reaches the depth test (its depth is not written); one that fails depth
    takes dpfail although the shader cannot discard (the early depth test still updates)."""
    quad = np.array([[-1, -1, 0.0, 1], [1, -1, 0.0, 1], [1, 1, 0.0, 1], [-1, 1, 0.0, 1.0]])
    idx = np.array([[0, 1, 2], [0, 2, 3]])
    white = np.ones((4, 4))
    fb = pr.Framebuffer(8, 8, stencil=True).clear(depth=0.75, stencil=1)
    fb.stencil[:, :4] = 0  # left half fails "equal 1"
    fb.depth[:4, :] = 0.25  # top half fails the depth test
    pr.draw(fb, PROG, {"position": quad, "color": white}, idx, scissor=(0, 0, 8, 6),
            stencil=pr.Stencil("equal", ref=1, sfail="incr", dpfail="decr", dppass="invert"))
    s = fb.stencil
    assert (s[6:] == np.where(np.arange(8) < 4, 0, 1)).all()  # outside the scissor: untouched
    assert (s[:6, :4] == 1).all()  # stencil failed: incr from 0
    assert (s[:4, 4:] == 0).all()  # depth failed: decr from 1
    assert (s[4:6, 4:] == 254).all()  # both passed: invert 1
    assert (fb.depth[4:6, :4] == 0.75).all()  # no depth write where the stencil failed
    assert (fb.depth[4:6, 4:] == 0.5).all()
    assert (fb.color[4:6, 4:, 3] == 255).all() and not fb.color[:4, :, 3].any()


def test_discarded_fragments_leave_the_stencil_alone():
    quad = np.array([[-1, -1, 0.0, 1], [1, -1, 0.0, 1], [1, 1, 0.0, 1], [-1, 1, 0.0, 1.0]])
    idx = np.array([[0, 1, 2], [0, 2, 3]])
    fb = pr.Framebuffer(8, 8, stencil=True).clear(stencil=10)
    pr.draw(fb, CHECKER, {"position": quad, "color": np.ones((4, 4))}, idx,
            stencil=pr.Stencil("always", dppass="incr"))
    py, px = np.mgrid[0:8, 0:8]
    np.testing.assert_array_equal(fb.stencil, np.where((px + py) % 2 == 0, 10, 11))


def test_points_and_lines_are_front_faces():
    pos = np.array([[-0.5, 0.0, 0.0, 1.0], [0.5, 0.3, 0.0, 1.0]])
    state = pr.Stencil(front=pr.StencilFace(dppass="replace", ref=9), back=pr.StencilFace(dppass="zero"))
    for primitive in ("points", "lines"):
        fb = pr.Framebuffer(16, 16, stencil=True).clear(stencil=3)
        pr.draw(fb, PROG, {"position": pos, "color": np.ones((2, 4))}, primitive=primitive,
                point_size=3.0, stencil=state)
        assert set(np.unique(fb.stencil)) == {3, 9}


def _example(name: str):
    """A script of examples/, imported from its file (examples/ is not a package)."""
    path = Path(__file__).resolve().parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"pyraster_example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_outline_of_a_selected_mesh():
    """The outline example: mark the mesh, draw it scaled up where it is not marked."""
    fb, mask = _example("stencil_outline").render(96)
    ring = (fb.color[..., 0] > 200) & (fb.color[..., 1] > 100) & (fb.color[..., 2] < 80)
    assert ring.sum() > 100
    assert not (ring & mask).any()  # the outline is outside the mesh...
    grown = mask.copy()
    for _ in range(6):  # ...and hugs it: within a few pixels of its silhouette
        grown[1:] |= grown[:-1]
        grown[:-1] |= grown[1:]
        grown[:, 1:] |= grown[:, :-1]
        grown[:, :-1] |= grown[:, 1:]
    assert (ring <= grown).all()


def test_mirror_masked_by_the_stencil():
    fb, mirror = _example("stencil_mirror").render(96)
    c = fb.color.astype(int)
    reflected = c[..., 2] > c[..., 0] + 40  # the reflection is tinted blue
    assert reflected[mirror].any()
    assert not reflected[~mirror].any()  # nothing of the reflection outside the mirror


def test_stencil_bytes_do_not_depend_on_threads_or_tiles(monkeypatch):
    from pyraster.stages import binning
    bin_triangles = binning.bin_triangles

    passes = _passes(21)
    state = pr.Stencil("less", ref=2, sfail="incr_wrap", dpfail="invert", dppass="decr")
    before = numba.get_num_threads()
    results = []
    try:
        for threads in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            for tile in (8, 16, 64):
                numba.set_num_threads(threads)
                monkeypatch.setattr(binning, "bin_triangles",
                                    lambda tb, w, h, t=tile, **kw: bin_triangles(tb, w, h, t, **kw))
                fb = _ours(state, passes)
                results.append((fb.stencil.tobytes(), fb.color.tobytes(), fb.depth.tobytes()))
    finally:
        numba.set_num_threads(before)
    assert all(r == results[0] for r in results)


@pytest.mark.parametrize("make, error, match", [
    (lambda: pr.Stencil("bigger"), ValueError, "stencil func must be one of"),
    (lambda: pr.Stencil(dppass="incr_saturate"), ValueError, "stencil dppass must be one of"),
    (lambda: pr.Stencil(ref=1.5), ValueError, "stencil ref must be an int"),
    (lambda: pr.Stencil(write_mask=-1), ValueError, "write_mask must be an int"),
    (lambda: pr.Stencil(front="equal"), TypeError, "StencilFace"),
    (lambda: pr.Framebuffer(8, 8, stencil=True).clear(stencil=256), ValueError, "clear stencil"),
])
def test_bad_stencil_state_is_a_clear_error(make, error, match):
    with pytest.raises(error, match=match):
        make()


def test_a_stencil_draw_needs_a_stencil_buffer():
    pos, colors = _triangles(np.random.default_rng(0), 2)
    fb = pr.Framebuffer(8, 8).clear()
    with pytest.raises(ValueError, match="stencil=True"):
        pr.draw(fb, PROG, {"position": pos, "color": colors}, stencil=pr.Stencil())
    with pytest.raises(TypeError, match="stencil must be"):
        pr.draw(pr.Framebuffer(8, 8, stencil=True), PROG, {"position": pos, "color": colors}, stencil="on")
    assert not fb.color.any()


def test_state_changes_compile_nothing():
    pos, colors = _triangles(np.random.default_rng(0), 4)
    fb = pr.Framebuffer(8, 8, stencil=True)
    pr.draw(fb, PROG, {"position": pos, "color": colors}, stencil=pr.Stencil("equal", ref=1))
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors},
                    stencil=pr.Stencil(front=pr.StencilFace("less", 7, dppass="invert")))
    assert not stats.compiled
