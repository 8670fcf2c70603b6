"""Compiling a shader with several inlined samplers (as ``shaders/pbr.py``'s five) prints none of
Numba's "variable '...' is not in scope" NumbaIRAssumptionWarnings (``compiler.quiet_inlining``),
and the filter hides nothing else."""
from __future__ import annotations

import contextlib
import warnings

import numpy as np
import pytest
from numba.core.errors import NumbaIRAssumptionWarning

import pyraster as pr
from pyraster.frontend import compiler


@pr.vertex
def vs(a, u):
    return pr.vec4(a.position, 1.0), pr.varyings(uv=a.uv)


@pr.fragment
def fs_three(v, u, dv):
    c = pr.texture_grad(u.t0, v.uv, dv.dx.uv, dv.dy.uv) * pr.texture_grad(u.t1, v.uv, dv.dx.uv, dv.dy.uv)
    return c * pr.texture_grad(u.t2, v.uv, dv.dx.uv, dv.dy.uv)


@pr.fragment
def fs_three_summed(v, u, dv):
    c = pr.texture_grad(u.t0, v.uv, dv.dx.uv, dv.dy.uv) + pr.texture_grad(u.t1, v.uv, dv.dx.uv, dv.dy.uv)
    return c * 0.5 * pr.texture_grad(u.t2, v.uv, dv.dx.uv, dv.dy.uv)


def scope_warnings(fs) -> int:
    """The number of "not in scope" warnings a fresh compile of ``fs`` shows (the test's cache folder
    is new, so the draw compiles)."""
    tex = pr.Texture(np.ones((4, 4, 4), np.float32), filter="linear", mipmap=True, wrap="repeat")
    pos = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        stats = pr.draw(pr.Framebuffer(8, 8), pr.Program(vs, fs), {"position": pos, "uv": pos[:, :2]},
                        np.array([[0, 1, 2]]), {"t0": tex, "t1": tex, "t2": tex})
    assert stats.compiled
    return sum(isinstance(w.message, NumbaIRAssumptionWarning) and "not in scope" in str(w.message)
               for w in caught)


def test_inlined_samplers_compile_without_scope_warnings(tmp_path, monkeypatch):
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(tmp_path))
    with monkeypatch.context() as m:  # without the filter: does this Numba warn at all?
        m.setattr(compiler, "quiet_inlining", contextlib.nullcontext)
        unfiltered = scope_warnings(fs_three_summed)
    if unfiltered == 0:
        pytest.skip("this Numba does not report the inlined samplers' variables (nothing to hide)")
    assert scope_warnings(fs_three) == 0, f"{unfiltered} without the filter"


def test_the_filter_hides_only_that_warning():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with compiler.quiet_inlining():
            warnings.warn(NumbaIRAssumptionWarning("variable 'v1__vphi' is not in scope."), stacklevel=1)
            warnings.warn(NumbaIRAssumptionWarning("something else"), stacklevel=1)
            warnings.warn("a user warning", stacklevel=1)
        # outside pyraster's compiles, the same warning shows
        warnings.warn(NumbaIRAssumptionWarning("variable 'x' is not in scope."), stacklevel=1)
    assert [str(w.message).splitlines()[0] for w in caught] == ["something else", "a user warning",
                                                 "variable 'x' is not in scope."]
