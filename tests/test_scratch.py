"""Scratch memory reused from draw to draw (pyraster/stages/scratch.py): the same bytes as fresh
arrays whatever draws came before, buffers reused rather than reallocated, no reuse under a
draw that is still running, and release."""
from __future__ import annotations

import contextlib

import numba
import numpy as np
import pytest

import pyraster as pr
from pyraster.stages import assembly, parallel, scratch


@pr.vertex
def vs(a, u):
    return pr.vec4(a.position, 1.0), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


W, H = 256, 192


def _scene(n: int, seed: int):
    """``n`` random triangles with depth, some crossing the near plane (clipping adds vertices)."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-1.0, 1.0, (n, 1, 3))
    pos = (centres + rng.normal(0.0, 0.04, (n, 3, 3))).reshape(-1, 3)
    pos[:, 2] = rng.uniform(-1.2, 1.0, pos.shape[0])
    col = rng.random((pos.shape[0], 3))
    return {"position": pos, "color": col}, np.arange(pos.shape[0]).reshape(-1, 3)


def _image(attrs, idx) -> bytes:
    fb = pr.Framebuffer(W, H)
    fb.clear((0.0, 0.0, 0.0, 1.0), 1.0)
    stats = pr.draw(fb, pr.Program(vs, fs), attrs, idx, depth_func="less", cull="none")
    assert stats.fragments > 0
    return fb.color.tobytes() + fb.depth.tobytes()


@pytest.fixture
def two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two threads: one-part draws set up in one compiled call, without scratch")
    before = numba.get_num_threads()
    numba.set_num_threads(2)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def test_scratch_draws_give_the_bytes_of_fresh_arrays(two_threads, monkeypatch):
    big, small = _scene(20000, 1), _scene(17000, 2)
    for _, idx in (big, small):  # the path with scratch: more than one part
        assert parallel.parts(idx.shape[0], assembly.PARALLEL_GRAIN) == 2
    scratch.release()
    a1 = _image(*big)
    held = scratch._local.scratch._buffers
    tri_buffer = held["assembly.tri"]
    b1 = _image(*small)  # smaller: views into the same buffers, stale contents under them
    a2 = _image(*big)
    assert held["assembly.tri"] is tri_buffer  # reused, not reallocated
    assert {"vertex.pos", "vertex.var", "assembly.win", "assembly.tbox", "binning.items"} <= set(held)

    @contextlib.contextmanager
    def no_scratch():
        yield None

    monkeypatch.setattr(scratch, "draw_scratch", no_scratch)
    assert a1 == a2 == _image(*big)
    assert b1 == _image(*small)


def test_scratch_is_not_reused_under_a_running_draw():
    with scratch.draw_scratch() as outer:
        assert outer is not None and outer.busy
        with scratch.draw_scratch() as inner:
            assert inner is None  # a draw inside a draw gets fresh arrays
        assert scratch.release() == 0  # and release leaves a busy scratch alone
    big = scratch.SMALL // 4
    a = outer.empty("x", (big // 4, 4), np.int32)
    b = outer.empty("x", big // 2, np.float64)
    c = outer.empty("y", (big // 4, 2), np.float64)
    assert a.shape == (big // 4, 4) and a.dtype == np.int32 and a.flags.c_contiguous and a.flags.aligned
    assert a.flags.writeable and b.flags.aligned and b.flags.c_contiguous
    assert np.shares_memory(a, b) and not np.shares_memory(b, c)  # one name, one memory
    small = outer.empty("x", (3, 4), np.int32)  # under SMALL: a fresh array
    assert small.shape == (3, 4) and not np.shares_memory(small, a)
    assert outer.empty("x", (0, 4)).shape == (0, 4)
    assert scratch.release() > 0 and scratch.release() == 0


@pytest.mark.parametrize("ntri", [200, 20000])
def test_one_thread_set_up_is_one_call_only_for_small_draws(ntri):
    """On one thread a draw whose set-up arrays come to ``assembly.ONE_CALL_BYTES`` or more takes
    them from ``alloc`` (the draw's scratch; the one compiled call allocated its own, fresh pages
    every frame); a smaller one is set up in one call. The same triangles either way."""
    rng = np.random.default_rng(ntri)
    n = 3 * ntri
    pos = np.c_[rng.uniform(-1.5, 1.5, (n, 3)), rng.uniform(-0.2, 1.5, n)]  # some behind the eye
    pos[:, 2] *= pos[:, 3]
    var = rng.random((n, 3))
    idx = np.arange(n, dtype=np.int64).reshape(-1, 3)
    asked = []

    def alloc(name, shape, dtype=np.float64):
        asked.append(name)
        return np.empty(shape, dtype)

    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        got = assembly.assemble(pos, var, idx, W, H, assembly.CULL_NONE, True, parents=True, alloc=alloc)
    finally:
        numba.set_num_threads(before)
    nbytes = n * (48 + 8 * var.shape[1]) + ntri * 28
    assert bool(asked) is (nbytes >= assembly.ONE_CALL_BYTES)
    gx, gy = assembly.guard_band_factors(W, H)
    one = assembly._assemble_one_part(pos, var, idx, W, H, gx, gy, assembly.CULL_NONE, True,
                                      *assembly.CENTRE_RANGE, True)
    assert got.tri.shape[0] > ntri // 2 and got.status_counts.sum() == ntri
    assert got.win.shape[0] > n  # clipping added vertices
    for name, a, b in zip(assembly.Triangles._fields, got, one):
        assert np.array_equal(a, b), name
