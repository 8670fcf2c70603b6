"""Textures: construction, mip chains, sampling (nearest, bilinear, trilinear, every wrap mode,
levels of detail) against hand-computed values and the plain-Python reference in ``glsl.py``,
non-finite inputs, textured rendering against an exact reference and against llvmpipe.

Compiled code: three small ``numba.njit`` wrappers (1D, 2D, 3D sampling, ~1-2 s each) and two
programs (a clip-space quad sampling the base level, and ``shaders.textured.program`` with
derivatives), plus ``program_phong`` once.
"""
from __future__ import annotations

import ctypes
import math
from types import SimpleNamespace

import numba
import numpy as np
import pytest
from conftest import require_shared_mesh

import pyraster as pr
from pyraster import lighting, scene
from pyraster.shaders import textured

RNG_SEED = 1234
NAN, INF = math.nan, math.inf


# ----------------------------------------------------------------------------------------------
# Compiled sampling, called with the texture's uniform tuple (what shaders receive).

@numba.njit
def _nb_sample1(tex, s, lod, dx, dy):
    return pr.texture(tex, s), pr.texture_lod(tex, s, lod), pr.texture_grad(tex, (s,), (dx,), (dy,))


@numba.njit
def _nb_sample2(tex, c, lod, dx, dy):
    return pr.texture(tex, c), pr.texture_lod(tex, c, lod), pr.texture_grad(tex, c, dx, dy)


@numba.njit
def _nb_sample3(tex, c, lod, dx, dy):
    return pr.texture(tex, c), pr.texture_lod(tex, c, lod), pr.texture_grad(tex, c, dx, dy)


def _compiled(tex: pr.Texture, coord, lod=0.0, dx=None, dy=None, generic=False):
    """(texture, texture_lod, texture_grad) from compiled code: the sampler specialised for the
    texture's TextureSpec, or with ``generic`` the one that reads filter and wrap at run time
    (one compile per dimension instead of one per spec)."""
    n = tex.dims
    dx = (0.0,) * n if dx is None else dx
    dy = (0.0,) * n if dy is None else dy
    uniform = tex.uniform[:4] + (tex.spec.filter,) if generic else tex.uniform
    if n == 1:
        c = coord[0] if isinstance(coord, tuple) else coord
        return _nb_sample1(uniform, float(c), float(lod), float(dx[0]), float(dy[0]))
    f = _nb_sample2 if n == 2 else _nb_sample3
    return f(uniform, tuple(float(x) for x in coord), float(lod), tuple(float(x) for x in dx),
             tuple(float(x) for x in dy))


def _reference(tex, coord, lod=0.0, dx=None, dy=None):
    n = tex.dims
    dx = (0.0,) * n if dx is None else dx
    dy = (0.0,) * n if dy is None else dy
    return pr.texture(tex, coord), pr.texture_lod(tex, coord, lod), pr.texture_grad(tex, coord, dx, dy)


def _sample(tex, coord):
    """Base-level sample, checked to agree between the Python reference and compiled code."""
    ref = pr.texture(tex, coord)
    got = _compiled(tex, coord)[0]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    return ref


def _lod(tex, coord, lod):
    ref = pr.texture_lod(tex, coord, lod)
    got = _compiled(tex, coord, lod)[1]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    return ref


def _grad(tex, coord, dx, dy):
    ref = pr.texture_grad(tex, coord, dx, dy)
    got = _compiled(tex, coord, 0.0, dx, dy)[2]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    return ref


def _grey(values) -> np.ndarray:
    """A luminance array as float32 (exact in float32: the tests below use small integers)."""
    return np.asarray(values, dtype=np.float32)


# ----------------------------------------------------------------------------------------------
# Nearest and bilinear, by hand

def test_nearest_hand_values():
    img = _grey([[1, 2, 3],    # top row (t near 1)
                 [4, 5, 6]])   # bottom row (t near 0)
    tex = pr.Texture(img, filter="nearest", wrap="clamp")
    assert tex.size == (3, 2) and tex.dims == 2 and tex.channels == 1
    for (s, t), want in [((0.5 / 3, 0.25), 4), ((1.5 / 3, 0.25), 5), ((2.5 / 3, 0.75), 3),
                         ((0.0, 0.0), 4), ((1 / 3, 0.5), 2),  # a texel's left/bottom edge is its own
                         ((0.999, 0.999), 3), ((1.0, 1.0), 3), ((0.2, 0.7), 1)]:
        assert _sample(tex, (s, t)) == (want, want, want, 1.0), (s, t)


def test_bilinear_hand_values():
    img = _grey([[10, 20, 40],
                 [0, 30, 50]])
    tex = pr.Texture(img, filter="linear", wrap="clamp")

    def at(s, t):
        return _sample(tex, (s, t))[0]

    assert at(0.5 / 3, 0.25) == 0.0  # texel centres give the texel
    assert at(2.5 / 3, 0.75) == 40.0
    assert at(1 / 3, 0.25) == pytest.approx(15.0, abs=1e-12)  # halfway between 0 and 30
    assert at(1 / 3, 0.5) == pytest.approx((0 + 30 + 10 + 20) / 4, abs=1e-12)  # 4 texels, 1/4 each
    # a = 0.25 along s (u - 0.5 = 0.25), b = 0.5 along t (v - 0.5 = 0.5): rows 0..30 and 10..20
    assert at(0.75 / 3, 0.5) == pytest.approx(0.5 * (0.75 * 0 + 0.25 * 30) + 0.5 * (0.75 * 10 + 0.25 * 20),
                                              abs=1e-12)
    assert at(0.0, 0.0) == 0.0 and at(1.0, 1.0) == 40.0  # clamped at the corners
    rep = pr.Texture(img, filter="linear", wrap="repeat")
    # s = 0 lies halfway between the last and the first column; t = 0.25 is the bottom row's centre
    assert _sample(rep, (0.0, 0.25))[0] == pytest.approx(25.0, abs=1e-12)


def test_wrap_modes_hand_values():
    line = _grey([0, 1, 2, 3])
    # (s, repeat, clamp, mirror) for nearest: u = 4 s, i = floor(u), wrapped as in GL's table 8.20
    cases = [(0.1, 0, 0, 0), (0.9, 3, 3, 3), (-0.1, 3, 0, 0), (1.1, 0, 3, 3), (-0.3, 2, 0, 1),
             (1.3, 1, 3, 2), (2.6, 2, 3, 2), (2.1, 0, 3, 0), (-1.1, 3, 0, 3), (-7.9, 0, 0, 0),
             (5.05, 0, 3, 3)]
    for mode, col in (("repeat", 1), ("clamp", 2), ("mirror", 3)):
        tex = pr.Texture(line, filter="nearest", wrap=mode)
        assert tex.dims == 1 and tex.wrap == (mode,)
        for case in cases:
            assert _sample(tex, case[0])[0] == case[col], (mode, case)
    # linear: s = 0 sits between texel -1 and texel 0; s = 1 between texel 3 and texel 4
    for mode, at0, at1 in (("repeat", 1.5, 1.5), ("clamp", 0.0, 3.0), ("mirror", 0.0, 3.0)):
        tex = pr.Texture(line, filter="linear", wrap=mode)
        assert _sample(tex, 0.0)[0] == at0 and _sample(tex, 1.0)[0] == at1, mode
        assert _sample(tex, 0.25)[0] == pytest.approx(0.5, abs=1e-12), mode
    tex = pr.Texture(_grey([0, 1, 2, 3]), filter="linear", wrap="repeat")
    assert _sample(tex, -0.125)[0] == pytest.approx(3.0, abs=1e-12)  # the centre of texel -1 == 3
    # per axis: clamp along s, mirror along t
    img = _grey([[1, 2], [3, 4]])  # bottom row 3 4
    tex = pr.Texture(img, filter="nearest", wrap=("clamp", "mirror"))
    assert tex.wrap == ("clamp", "mirror")
    assert _sample(tex, (-5.0, 0.25))[0] == 3 and _sample(tex, (7.0, 0.25))[0] == 4
    assert _sample(tex, (0.25, -0.25))[0] == 3  # mirrored back onto the bottom row
    assert _sample(tex, (0.25, 1.25))[0] == 1 and _sample(tex, (0.25, 1.75))[0] == 3


def test_3d_texture_slices():
    d, h, w = 3, 2, 5
    vol = np.zeros((d, h, w, 2), dtype=np.float32)
    for k in range(d):
        vol[k, :, :, 0] = 10 * k + np.arange(w)[None, :]  # slice k, column i: 10 k + i
        vol[k, 0, :, 0] += 100  # row 0 (top of each slice) + 100
        vol[k, :, :, 1] = 0.5
    tex = pr.Texture(vol, filter="nearest")
    assert tex.dims == 3 and tex.size == (5, 2, 3) and tex.channels == 2
    for k in range(d):
        r = (k + 0.5) / d
        for i in range(w):
            assert _sample(tex, ((i + 0.5) / w, 0.25, r)) == (10 * k + i,) * 3 + (0.5,)
            assert _sample(tex, ((i + 0.5) / w, 0.75, r))[0] == 100 + 10 * k + i
    lin = pr.Texture(vol, filter="linear", wrap="clamp")
    # halfway between slices 0 and 1 (r = 1/3), at a texel centre in s and t: 5 = (0 + 10) / 2
    assert _sample(lin, (0.1, 0.25, 1 / 3))[0] == pytest.approx(5.0, abs=1e-12)
    # a quarter of the way from slice 1 to slice 2, halfway between columns 2 and 3 in s
    got = _sample(lin, (3 / w, 0.25, 1.75 / 3))[0]
    assert got == pytest.approx(0.75 * 12.5 + 0.25 * 22.5, abs=1e-12)
    lum = pr.Texture(vol[..., 0], dims=3, filter="nearest")  # (d, h, w) luminance needs dims=3
    assert lum.dims == 3 and lum.channels == 1
    assert _sample(lum, (0.1, 0.25, 0.9))[0] == 20.0


def test_channel_expansion_and_dtypes():
    px = np.array([51, 102, 153, 204], dtype=np.uint8)  # 0.2, 0.4, 0.6, 0.8
    f = px.astype(np.float64) / 255.0
    cases = [(px[:1], (f[0], f[0], f[0], 1.0)), (px[:2], (f[0], f[0], f[0], f[1])),
             (px[:3], (f[0], f[1], f[2], 1.0)), (px, tuple(f))]
    for texel, want in cases:
        for data in (np.tile(texel, (3, 2, 1)), np.tile(texel, (3, 2, 1)).astype(np.float32) / 255.0):
            tex = pr.Texture(data, filter="linear")
            np.testing.assert_allclose(_sample(tex, (0.3, 0.6)), want, rtol=0, atol=1e-7)
    one = pr.Texture(np.full((1, 1), 7, dtype=np.uint16))  # 16-bit images: value / 65535
    assert _sample(one, (0.5, 0.5))[0] == pytest.approx(np.float32(7 / 65535), abs=0)
    line = pr.Texture(np.array([[0.0, 1.0], [1.0, 0.5]], dtype=np.float32), dims=1)  # (w, c) = LA
    assert line.dims == 1 and line.channels == 2
    assert _sample(line, 0.75) == (1.0, 1.0, 1.0, 0.5)
    grid = pr.Texture(np.array([[0.0, 1.0], [1.0, 0.5]], dtype=np.float32))  # (h, w): 2D luminance
    assert grid.dims == 2 and grid.channels == 1


# The specs whose specialised sampler the random test compiles besides the generic one: each
# filter, wrap mode and dimension at least once (a spec is a compile of ~20 s; all 18 took
# minutes of CI). The power-of-two test adds the masked repeat of both filters.
SPECIALISED = {(1, "linear", "mirror"), (2, "nearest", "clamp"), (3, "linear", "repeat")}
RANDOM_SHAPES = {1: (13, 3), 2: (7, 11, 4), 3: (3, 5, 6, 2)}


@pytest.mark.parametrize("dims", sorted(RANDOM_SHAPES))  # one generic compile each, in parallel
def test_compiled_matches_reference_on_random_inputs(dims):
    """Non-power-of-two sizes, every filter and wrap, coordinates far outside [0, 1], levels of
    detail and derivatives: compiled code equals the Python reference (the generic sampler for
    every combination, the specialised one for those in SPECIALISED)."""
    rng = np.random.default_rng(RNG_SEED + dims)
    shape = RANDOM_SHAPES[dims]
    data = rng.random(shape).astype(np.float32)
    for filt in ("nearest", "linear"):
        for wrap in ("repeat", "clamp", "mirror"):
            tex = pr.Texture(data, filter=filt, wrap=wrap, mipmap=True, dims=dims)
            specialised = (dims, filt, wrap) in SPECIALISED
            for _ in range(60):
                c = tuple(rng.uniform(-3.0, 3.0, dims))
                lod = float(rng.uniform(-1.0, 5.0))
                dx = tuple(rng.uniform(-1, 1, dims) * 10 ** rng.uniform(-3, 0.5))
                dy = tuple(rng.uniform(-1, 1, dims) * 10 ** rng.uniform(-3, 0.5))
                got = _compiled(tex, c, lod, dx, dy, generic=True)
                if specialised:
                    assert _compiled(tex, c, lod, dx, dy) == got
                ref = _reference(tex, c, lod, dx, dy)
                np.testing.assert_allclose(np.array(got), np.array(ref), rtol=0, atol=1e-12)
                lo, hi = data.min(), data.max()
                assert lo - 1e-6 <= min(ref[0][:3]) and max(ref[0][:3]) <= hi + 1e-6
            for generic in [True] + ([False] if specialised else []):
                _check_nonfinite_and_huge(tex, data, generic)


def test_specialised_sampler_equals_generic_and_reference_on_power_of_two_sizes():
    """Texture.uniform ends in a TextureSpec, so the sampler is compiled for the texture's filter,
    wrap modes and mip count, and wraps power-of-two repeat axes with a bit mask; a tuple with the
    plain filter code gets the generic sampler. Both equal the reference, and each other to the
    bit, also for coordinates far outside [0, 1] and negative ones (the mask's two's complement),
    and non-finite and huge ones."""
    rng = np.random.default_rng(RNG_SEED)
    data = rng.random((8, 16, 4)).astype(np.float32)
    for filt, wrap in (("linear", ("repeat", "clamp")), ("nearest", ("repeat", "repeat"))):
        tex = pr.Texture(data, filter=filt, wrap=wrap, mipmap=True)
        assert tex.spec.pow2 and tex.spec.mipmapped and "pow2=True" in str(numba.typeof(tex.uniform))
        generic = tex.uniform[:4] + (tex.spec.filter,)
        for _ in range(60):
            c = tuple(rng.uniform(-40.0, 40.0, 2))
            lod = float(rng.uniform(-1.0, 6.0))
            dx = tuple(rng.uniform(-1, 1, 2) * 10 ** rng.uniform(-3, 0.5))
            dy = tuple(rng.uniform(-1, 1, 2) * 10 ** rng.uniform(-3, 0.5))
            got = _compiled(tex, c, lod, dx, dy)
            assert got == _nb_sample2(generic, c, lod, dx, dy)
            np.testing.assert_allclose(np.array(got), np.array(_reference(tex, c, lod, dx, dy)), rtol=0,
                                       atol=1e-12)
        _check_nonfinite_and_huge(tex, data, generic=False)  # the mask on huge and negative inputs


# ----------------------------------------------------------------------------------------------
# Mipmaps

def _box_halve(level: np.ndarray) -> np.ndarray:
    """Reference: one GL mip step of a (d, h, w, c) array with rows bottom-up, texel by texel."""
    d, h, w = level.shape[:3]
    nd, nh, nw = max(1, d // 2), max(1, h // 2), max(1, w // 2)
    out = np.zeros((nd, nh, nw, level.shape[3]))
    for k in range(nd):
        for j in range(nh):
            for i in range(nw):
                ks = {min(2 * k, d - 1), min(2 * k + 1, d - 1)}
                js = {min(2 * j, h - 1), min(2 * j + 1, h - 1)}
                is_ = {min(2 * i, w - 1), min(2 * i + 1, w - 1)}
                out[k, j, i] = np.mean([level[a, b, c] for a in ks for b in js for c in is_], axis=0)
    return out


def test_mip_chain_sizes_and_contents():
    rng = np.random.default_rng(RNG_SEED)
    assert pr.Texture(np.zeros((5, 7)), mipmap=True).levels == [(7, 5), (3, 2), (1, 1)]
    assert pr.Texture(np.zeros((1, 6)), mipmap=True).levels == [(6, 1), (3, 1), (1, 1)]
    assert pr.Texture(np.zeros(9), mipmap=True).levels == [(9,), (4,), (2,), (1,)]
    assert pr.Texture(np.zeros((3, 4, 5, 1)), mipmap=True).levels == [(5, 4, 3), (2, 2, 1), (1, 1, 1)]
    assert pr.Texture(np.zeros((5, 7)), mipmap=False).levels == [(7, 5)]
    for shape, dims in (((5, 7, 3), 2), ((1, 6, 4), 2), ((9,), 1), ((3, 4, 5, 2), 3), ((7, 3), 2)):
        data = rng.random(shape)
        tex = pr.Texture(data, mipmap=True, dims=dims)
        rgba = np.asarray(tex.level(0), dtype=np.float64)
        # canonical (d, h, w, 4), rows bottom-up, as GL stores an image whose first row is t = 0
        cur = {1: lambda x: x[None, None], 2: lambda x: x[None, ::-1], 3: lambda x: x[:, ::-1]}[dims](rgba)
        for k in range(1, len(tex.levels)):
            cur = _box_halve(cur)
            got = tex.level(k)
            got = {1: lambda x: x[None, None], 2: lambda x: x[None, ::-1], 3: lambda x: x[:, ::-1]}[dims](got)
            np.testing.assert_allclose(got, cur, rtol=0, atol=1e-6)
    # by hand: 3 x 1 -> 1 x 1 averages texels 0 and 1 only (floor halving drops the last one)
    assert pr.Texture(_grey([2, 4, 100]), mipmap=True).level(1)[0, 0] == 3.0
    # an odd height drops the TOP row of the image (rows pair up from t = 0, the bottom)
    tex = pr.Texture(_grey([[100, 100], [2, 2], [4, 4]]), mipmap=True)
    assert tex.levels == [(2, 3), (1, 1)] and tex.level(1)[0, 0, 0] == 3.0


def _level_coloured(size=(16, 8), filt="linear"):
    """A 2D texture whose mip level k is the uniform colour LEVEL_COLORS[k]."""
    w, h = size
    sizes = pr.textures.mip_sizes((w, h))
    levels = [np.broadcast_to(np.float32(LEVEL_COLORS[k]), (s[1], s[0], 4)) for k, s in enumerate(sizes)]
    return pr.Texture.from_levels(levels, filter=filt)


LEVEL_COLORS = [(1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0), (1.0, 1.0, 0.0, 1.0),
                (0.0, 1.0, 1.0, 1.0), (1.0, 0.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0), (0.5, 0.5, 0.5, 1.0)]


def test_mip_level_selection():
    tex = _level_coloured((16, 8))  # levels 16x8, 8x4, 4x2, 2x1, 1x1
    assert len(tex.levels) == 5
    c = (0.3, 0.7)
    for k in range(5):
        assert _lod(tex, c, float(k)) == LEVEL_COLORS[k]
    mixed = _lod(tex, c, 1.5)  # trilinear: 50/50 between levels 1 and 2
    np.testing.assert_allclose(mixed, (0.0, 0.5, 0.5, 1.0), atol=1e-12)
    np.testing.assert_allclose(_lod(tex, c, 2.25), (0.25, 0.25, 0.75, 1.0), atol=1e-12)  # 3/4 blue
    assert _lod(tex, c, -2.0) == LEVEL_COLORS[0] and _lod(tex, c, 99.0) == LEVEL_COLORS[4]
    assert _lod(tex, c, INF) == LEVEL_COLORS[4] and _lod(tex, c, -INF) == LEVEL_COLORS[0]
    assert _lod(tex, c, NAN) == LEVEL_COLORS[0]
    # texture_grad: rho = max length of (d coord * size); lambda = log2(rho)
    for k in range(5):
        assert _grad(tex, c, (2.0 ** k / 16, 0.0), (0.0, 0.0)) == LEVEL_COLORS[k]
        assert _grad(tex, c, (0.0, 0.0), (0.0, 2.0 ** k / 8)) == LEVEL_COLORS[k]  # t scales by h
    # rho = sqrt(2) * 2 -> lambda 1.5; the larger of the two derivative vectors counts
    np.testing.assert_allclose(_grad(tex, c, (2 / 16, 2 / 8), (0.01, 0.0)), (0.0, 0.5, 0.5, 1.0), atol=1e-12)
    assert _grad(tex, c, (0.0, 0.0), (0.0, 0.0)) == LEVEL_COLORS[0]  # lambda = -inf: base level
    assert _grad(tex, c, (NAN, 0.0), (0.0, 0.0)) == LEVEL_COLORS[0]
    assert _grad(tex, c, (INF, 0.0), (0.0, 0.0)) == LEVEL_COLORS[4]
    assert _grad(tex, c, (1e300, 0.0), (0.0, 0.0)) == LEVEL_COLORS[4]
    # NEAREST_MIPMAP_NEAREST: level ceil(lambda + 1/2) - 1, level 0 up to lambda = 1/2
    near = _level_coloured((16, 8), "nearest")
    for lod, k in ((0.5, 0), (0.51, 1), (1.4, 1), (1.5, 1), (1.6, 2), (3.9, 4), (50.0, 4)):
        assert _lod(near, c, lod) == LEVEL_COLORS[k], lod
    # without mipmaps: always the base level
    flat = pr.Texture(np.ones((8, 16, 3), dtype=np.float32) * 0.25, mipmap=False)
    assert _grad(flat, c, (1.0, 1.0), (1.0, 1.0)) == (0.25, 0.25, 0.25, 1.0)
    assert _lod(flat, c, 3.0) == (0.25, 0.25, 0.25, 1.0)


# ----------------------------------------------------------------------------------------------
# Non-finite and huge inputs: defined results, no out-of-bounds reads

def _check_nonfinite_and_huge(tex: pr.Texture, data: np.ndarray, generic: bool) -> None:
    """NaN and infinite coordinates, levels of detail and derivatives, and huge coordinates:
    compiled code equals the reference, a non-finite coordinate reads as 0, results stay finite
    and within the texels' range. Called by the random-input and power-of-two tests on their
    textures, so that it reuses their compiled samplers instead of compiling its own."""
    dims = tex.dims
    at0 = _reference(tex, (0.0,) * dims)
    for bad in (NAN, INF, -INF):
        c = (bad,) + (0.0,) * (dims - 1)
        got = _compiled(tex, c, bad, (bad,) * dims, (bad,) * dims, generic=generic)
        ref = _reference(tex, c, bad, (bad,) * dims, (bad,) * dims)
        np.testing.assert_allclose(np.array(got), np.array(ref), rtol=0, atol=1e-12)
        assert got[0] == at0[0]  # a non-finite coordinate reads as 0
    for huge in (1e300, -1e300, 1e17, -3.5e12, 2.0 ** 62):
        c = (huge,) * dims
        got = _compiled(tex, c, 1.0, (huge,) * dims, (0.0,) * dims, generic=generic)
        ref = _reference(tex, c, 1.0, (huge,) * dims, (0.0,) * dims)
        np.testing.assert_allclose(np.array(got), np.array(ref), rtol=0, atol=1e-12)
        assert np.isfinite(np.array(got)).all()
        assert (np.array(got)[:, :3] >= data.min() - 1e-6).all()
        assert (np.array(got)[:, :3] <= data.max() + 1e-6).all()


def test_inconsistent_uniform_tuple_reads_in_bounds():
    """Compiled sampling clamps the final texel index into the texel array, so even a hand-made
    tuple whose level table lies (sizes and offsets beyond the data) reads only real texels."""
    tex = pr.Texture(_grey([[1, 2], [3, 4]]), filter="linear", mipmap=True)
    data, _, size, wrap, filt = tex.uniform
    for table in ([[0, 1000, 1000, 1], [999, 7, 9, 1]], [[-50, 3, 3, 1], [10 ** 12, 1, 1, 1]]):
        bad = (data, np.array(table, dtype=np.int64), size, wrap, filt)
        for c in ((0.3, 0.9), (5.5, -2.0), (NAN, 0.5)):
            for lod in (0.0, 0.5, 1.0, 7.0):
                got = _nb_sample2(bad, c, lod, (0.0, 0.0), (0.0, 0.0))
                for rgba in got:
                    assert 1.0 - 1e-12 <= rgba[0] <= 4.0 + 1e-12 and rgba[3] == pytest.approx(1.0)


def test_bad_input():
    good = np.zeros((2, 2, 3), dtype=np.uint8)
    cases = [
        (lambda: pr.Texture(np.zeros((0, 4))), ValueError, "empty"),
        (lambda: pr.Texture(np.zeros((4, 0, 3))), ValueError, "empty"),
        (lambda: pr.Texture(np.zeros((2, 2, 5))), ValueError, "channels"),
        (lambda: pr.Texture(np.zeros((2, 2, 2, 2, 2))), ValueError, "axes"),
        (lambda: pr.Texture(np.zeros((2, 2), dtype=np.int64)), TypeError, "dtype"),
        (lambda: pr.Texture(np.zeros((2, 2), dtype=bool)), TypeError, "dtype"),
        (lambda: pr.Texture(np.array([[0.0, np.nan]])), ValueError, "NaN"),
        (lambda: pr.Texture(np.array([[0.0, np.inf]])), ValueError, "NaN or infinite"),
        (lambda: pr.Texture([["a", "b"]]), TypeError, "numeric"),
        (lambda: pr.Texture(good, filter="cubic"), ValueError, "filter"),
        (lambda: pr.Texture(good, wrap="border"), ValueError, "wrap"),
        (lambda: pr.Texture(good, wrap=("repeat",)), ValueError, "one mode per axis"),
        (lambda: pr.Texture(good, wrap=("repeat", "nope")), ValueError, "wrap"),
        (lambda: pr.Texture(good, mipmap="yes"), TypeError, "mipmap"),
        (lambda: pr.Texture(good, dims=4), ValueError, "dims"),
        (lambda: pr.Texture(np.zeros((2, 2)), dims=3), ValueError, "3D texture"),
        (lambda: pr.Texture("/nonexistent/texture.png"), FileNotFoundError, "not found"),
        (lambda: pr.Texture.from_levels([np.zeros((4, 4)), np.zeros((3, 2))]), ValueError, "levels"),
        (lambda: pr.Texture.from_levels([np.zeros((4, 4)), np.zeros((2, 2)), np.zeros((1, 1, 3))]),
         ValueError, "channel"),
        (lambda: pr.texture(pr.Texture(good), (0.5,)), ValueError, "2 coordinate"),
        (lambda: pr.texture(good, (0.5, 0.5)), TypeError, "Texture"),
    ]
    for fn, exc, words in cases:
        with pytest.raises(exc, match=words):
            fn()


# ----------------------------------------------------------------------------------------------
# Rendering: a quad sampling the base level (against llvmpipe), shaders.textured (exact reference)

@pr.vertex
def quad_vs(a, u):
    return a.position, (a.uv,)  # clip-space positions, as given


@pr.fragment
def quad_fs(v, u):
    return pr.texture(u.tex, v[0])


QUAD_PROGRAM = pr.Program(quad_vs, quad_fs)
QUAD_INDICES = np.array([[0, 1, 2], [0, 2, 3]])

GL_VS = """#version 330
in vec4 in_pos;
in vec2 in_uv;
out vec2 v_uv;
void main() { gl_Position = in_pos; v_uv = in_uv; }
"""
GL_FS = """#version 330
uniform sampler2D u_tex;
in vec2 v_uv;
out vec4 f_color;
void main() { f_color = texture(u_tex, v_uv); }
"""
_GL_TEXTURE_2D, _GL_WRAP = 0x0DE1, {"s": 0x2802, "t": 0x2803}
_GL_MODES = {"repeat": 0x2901, "clamp": 0x812F, "mirror": 0x8370}


def _perspective_quad():
    """A quad leaning back (w from 1 at the bottom to 3 at the top), uv well outside [0, 1]."""
    xy = np.array([[-0.9, -0.95], [0.95, -0.9], [0.8, 0.9], [-0.85, 0.95]])
    w = np.array([1.0, 1.3, 3.0, 2.6])
    pos = np.column_stack([xy[:, 0] * w, xy[:, 1] * w, np.zeros(4), w])
    uvs = np.array([[-0.7, -0.4], [1.9, -0.45], [2.05, 1.6], [-0.6, 1.55]])
    return pos, uvs


def _gl_set_wrap(wrap) -> None:
    """Wrap modes on the texture bound to unit 0 (moderngl has no mirrored repeat): the GL entry
    point through GLVND's dispatch library, while the moderngl context is current."""
    gl = ctypes.CDLL("libOpenGL.so.0")
    gl.glTexParameteri.argtypes = [ctypes.c_uint, ctypes.c_uint, ctypes.c_int]
    for axis, mode in zip("st", wrap):
        gl.glTexParameteri(_GL_TEXTURE_2D, _GL_WRAP[axis], _GL_MODES[mode])
    value = ctypes.c_int()
    gl.glGetTexParameteriv(_GL_TEXTURE_2D, _GL_WRAP["t"], ctypes.byref(value))
    assert value.value == _GL_MODES[wrap[1]]


@pytest.fixture(scope="module")
def gl():
    from pyraster import gl_reference
    if not gl_reference.available():
        pytest.skip("llvmpipe (moderngl + EGL) not available")
    return gl_reference.GLRenderer(96, 80, depth=False)


@pytest.mark.parametrize("filt,wrap", [("nearest", ("repeat", "mirror")), ("linear", ("mirror", "clamp")),
                                       ("linear", ("repeat", "repeat")), ("nearest", ("clamp", "clamp"))])
def test_textured_quad_matches_llvmpipe(gl, filt, wrap):
    import moderngl

    rng = np.random.default_rng(RNG_SEED)
    img = rng.integers(0, 256, (7, 13, 3), dtype=np.uint8)  # non-power-of-two, RGB
    pos, uvs = _perspective_quad()
    fb = pr.Framebuffer(gl.width, gl.height, depth=None).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, QUAD_PROGRAM, {"position": pos, "uv": uvs}, QUAD_INDICES,
            {"tex": pr.Texture(img, filter=filt, wrap=wrap)}, depth_func=None)
    with gl.ctx:  # the texture bound to unit 0 stays bound for render()
        gtex = gl.ctx.texture((13, 7), 3, np.ascontiguousarray(img[::-1]).tobytes(), alignment=1)
        mode = moderngl.NEAREST if filt == "nearest" else moderngl.LINEAR
        gtex.filter = (mode, mode)
        gtex.use(0)
        try:
            _gl_set_wrap(wrap)
        except (OSError, AttributeError) as e:
            gtex.release()
            pytest.skip(f"cannot set GL wrap modes through libOpenGL: {e}")
    try:
        prog = gl.program(GL_VS, GL_FS)
        ref, _ = gl.render(prog, {"in_pos": pos.astype(np.float32), "in_uv": uvs.astype(np.float32)},
                           QUAD_INDICES, {"u_tex": 0}, depth_func=None)
    finally:
        with gl.ctx:
            gtex.release()
    covered = (fb.color[..., 3] > 0) | (ref[..., 3] > 0)
    assert covered.sum() > 0.6 * covered.size
    diff = np.abs(fb.color.astype(int) - ref.astype(int)).max(axis=-1)[covered]
    ok = (diff <= 2).mean()
    assert ok >= 0.99, f"{filt} {wrap}: {ok:.4%} of pixels within 2/255, max diff {diff.max()}"


# A plane receding towards the horizon, drawn with shaders.textured (level of detail from the
# derivatives). Reference: the plane's screen -> uv map is a homography H, fitted to the corners'
# unsnapped window positions; uv and its exact derivatives at each pixel centre go to the Python
# texture_grad.

W = H = 96
PLANE_VIEW = scene.look_at((0.0, 1.0, 0.0), (0.0, 0.0, -6.0))
PLANE_PROJ = scene.perspective(60.0, W / H, 0.1, 100.0)
PLANE_POS = np.array([[-2.0, 0.0, -0.8], [2.0, 0.0, -0.8], [2.0, 0.0, -40.0], [-2.0, 0.0, -40.0]])
PLANE_UV = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 20.0], [0.0, 20.0]])


def _homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    rows, rhs = [], []
    for (x, y), (s, t) in zip(src, dst):
        rows.append([x, y, 1, 0, 0, 0, -s * x, -s * y])
        rhs.append(s)
        rows.append([0, 0, 0, x, y, 1, -t * x, -t * y])
        rhs.append(t)
    h = np.linalg.solve(np.array(rows, dtype=np.float64), np.array(rhs, dtype=np.float64))
    return np.append(h, 1.0).reshape(3, 3)


def _plane_reference(tex: pr.Texture, mvp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    clip = np.column_stack([PLANE_POS, np.ones(4)]) @ mvp.T
    ndc = clip[:, :3] / clip[:, 3:]
    win = np.column_stack([(ndc[:, 0] + 1) * W / 2, (1 - ndc[:, 1]) * H / 2])
    hm = _homography(win, PLANE_UV)
    hm *= np.sign(hm[2] @ [win[0, 0], win[0, 1], 1.0])  # the plane's side of the horizon: w > 0
    ref = np.zeros((H, W, 4))
    lam = np.full((H, W), np.nan)
    for py in range(H):
        for px in range(W):
            p = np.array([px + 0.5, py + 0.5, 1.0])
            n = hm @ p
            if n[2] <= 0:
                continue
            uv = n[:2] / n[2]
            d_dx = (hm[:2, 0] * n[2] - n[:2] * hm[2, 0]) / n[2] ** 2
            d_dy = (hm[:2, 1] * n[2] - n[:2] * hm[2, 1]) / n[2] ** 2
            ref[py, px] = pr.texture_grad(tex, tuple(uv), tuple(d_dx), tuple(d_dy))
            lam[py, px] = pr.glsl._py_lambda(tex.size, tuple(d_dx), tuple(d_dy))
    return ref, lam


def test_receding_plane_mip_levels():
    tex = _level_coloured((64, 64))  # 7 levels, one colour each
    mvp = PLANE_PROJ @ PLANE_VIEW
    fb = pr.Framebuffer(W, H, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, textured.program, {"position": PLANE_POS, "uv": PLANE_UV}, QUAD_INDICES,
            {"mvp": mvp, "texture": tex}, depth_func=None)
    ref, lam = _plane_reference(tex, mvp)
    covered = fb.color[..., 3] > 0
    assert covered.sum() > 0.3 * covered.size
    err = np.abs(fb.color[covered].astype(np.float64) - ref[covered]).max(axis=-1)
    assert np.quantile(err, 0.999) < 1e-5 and err.max() < 1e-3, (np.quantile(err, 0.999), err.max())
    # the levels go from 0 near the camera (bottom rows) to the last one near the horizon
    seen = {int(np.floor(x)) for x in lam[covered]}
    assert {0, 1, 2, 3, 4} <= seen, seen
    rows = [np.nanmean(np.where(covered[py], lam[py], np.nan)) for py in range(H) if covered[py].any()]
    assert all(a >= b - 1e-9 for a, b in zip(rows, rows[1:]))  # lambda grows towards the horizon


def test_checker_image_file_one_to_one():
    """An image file on a full-screen quad at one texel per pixel: texel centres land on pixel
    centres, so the bilinear, mipmapped (lambda = 0) result is the image itself, row 0 on top."""
    path = require_shared_mesh("checker.png")
    tex = pr.Texture(path, mipmap=True)
    import imageio.v3 as iio

    img = iio.imread(path)
    h, w = img.shape[:2]
    pos = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    uvs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    fb = pr.Framebuffer(w, h, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, textured.program, {"position": pos, "uv": uvs}, QUAD_INDICES,
            {"mvp": np.eye(4), "texture": tex}, depth_func=None)
    assert tex.size == (w, h) and len(tex.levels) == int(np.log2(max(w, h))) + 1
    np.testing.assert_allclose(fb.color[..., :3], img[..., :3] / 255.0, rtol=0, atol=1e-6)


def test_textured_phong_and_python_call():
    """program_phong with the light along the normal, ka + kd = 1 and no specular gives the
    texture itself; the shaders also run as plain Python with a Texture in the uniforms."""
    rng = np.random.default_rng(RNG_SEED)
    img = rng.random((6, 10, 4)).astype(np.float32)
    tex = pr.Texture(img, filter="nearest", wrap="clamp")
    pos = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    uvs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    normal = np.tile([0.0, 0.0, 1.0], (4, 1))
    view = scene.look_at((0.0, 0.0, 2.0), (0.0, 0.0, 0.0))
    proj = scene.orthographic(-1, 1, -1, 1, 0.1, 10.0)
    mat = lighting.Material(ka=0.25, kd=0.75, ks=0.0, alpha=0.5)
    u = textured.uniforms(np.eye(4), view, proj, tex, [lighting.directional((0.0, 0.0, 1.0))], mat)
    fb = pr.Framebuffer(20, 12, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, textured.program_phong, {"position": pos, "normal": normal, "uv": uvs}, QUAD_INDICES, u)
    want = img.copy()
    want[..., 3] *= 0.5
    np.testing.assert_allclose(fb.color, np.repeat(np.repeat(want, 2, axis=0), 2, axis=1), atol=1e-6)
    # plain Python: the fragment shader on hand-made varyings
    un = SimpleNamespace(texture=tex)
    zero = pr.varyings(uv=pr.vec2(0.0, 0.0))
    assert textured.fs(pr.varyings(uv=pr.vec2(0.05, 0.95)), un, pr.Derivatives(zero, zero)) == tuple(
        float(x) for x in img[0, 0])


@pytest.mark.parametrize("kind", ["gouraud", "flat"])
def test_textured_gouraud_and_flat_equal_their_untextured_sets_for_a_one_colour_texture(kind):
    """Lit per vertex or per triangle, textured per pixel (base * diffuse + specular): with a
    texture of one colour the image equals the plain set's with that base colour."""
    from pyraster import lighting
    from pyraster.shaders import flat, gouraud, textured

    mesh = scene.uv_sphere(24, 12)
    view = scene.look_at((0.0, 0.4, 3.0), (0.0, 0.0, 0.0))
    proj = scene.perspective(45.0, 1.0, 0.1, 10.0)
    lights = [lighting.directional((0.3, 0.6, 1.0)), lighting.point((1.0, 1.0, 1.5), (0.6, 0.5, 0.4))]
    base = (0.7, 0.4, 0.2)
    # dim enough that no lit colour reaches 1: the plain sets clamp per vertex, the textured per pixel
    mat = lighting.Material(color=base, ka=0.1, kd=0.5, ks=0.2, shininess=24.0)
    tex = pr.Texture(np.tile(np.array(base, np.float32), (4, 4, 1)), mipmap=True)
    u_plain = lighting.uniforms(np.eye(4), view, proj, lights, mat)
    u_tex = textured.uniforms(np.eye(4), view, proj, tex, lights, mat)
    fb_a = pr.Framebuffer(48, 48, color="rgba32f")
    fb_b = pr.Framebuffer(48, 48, color="rgba32f")
    if kind == "gouraud":
        pr.draw(fb_a, gouraud.program, {"position": mesh.positions, "normal": mesh.normals}, mesh.faces,
                u_plain, cull="back")
        pr.draw(fb_b, textured.program_gouraud, {"position": mesh.positions, "normal": mesh.normals,
                                                 "uv": mesh.uvs}, mesh.faces, u_tex, cull="back")
    else:
        pr.draw(fb_a, flat.program_faces, flat.attributes(mesh.positions, mesh.faces), None, u_plain,
                cull="back")
        pr.draw(fb_b, textured.program_flat, textured.flat_attributes(mesh.positions, mesh.faces, mesh.uvs),
                None, u_tex, cull="back")
    covered = fb_a.color[..., 3] > 0
    assert covered.sum() > 800 and (covered == (fb_b.color[..., 3] > 0)).all()
    diff = np.abs(fb_a.color[covered] - fb_b.color[covered]).max()
    assert diff < 1e-5, diff
