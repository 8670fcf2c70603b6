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
