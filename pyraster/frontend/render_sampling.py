"""Sampling of render textures (``pyraster.resources.render_textures``): framebuffer attachments
read in place, with comparison (shadow) sampling and a percentage-closer filter.

Stage: none (the shading library; ``glsl.py``'s ``texture``, ``texture_lod`` and ``texture_grad``
hand a render texture's uniform here). The functions below are plain Python that Numba also
compiles: the same code is the Python reference (shaders called from Python) and the compiled
sampler, so the two agree to the bit. The rules are ``Texture``'s (OpenGL 4.6, section 8.14):
texel space u = s * w, nearest floor(u), linear between floor(u - 0.5) and the next with weight
frac(u - 0.5), wrap applied to texel indices; t = 0 is the attachment's last (bottom) row.

Comparison (section 8.23): each texel D read is replaced by 1.0 where ``ref FUNC D`` holds, else
0.0, BEFORE filtering, so "linear" is a 2x2 percentage-closer filter with bilinear weights (as
llvmpipe). For normalized depth formats ``ref`` is clamped to [0, 1] first, as GL does.

Every index is wrapped and then clamped into its array, so no coordinate, level or reference can
read outside the attachment or the mip array; a NaN or infinite coordinate reads as 0.0.
"""
from __future__ import annotations

import math

from numba import njit, types
from numba.core.errors import TypingError
from numba.extending import NativeValue, models, register_model, typeof_impl, unbox

from ..resources.render_textures import RenderTexture, SamplerSpec
from .vectors import ERROR_MARK, vec4

__all__ = ["is_render_uniform", "py_texture", "py_texture_lod", "py_texture_grad", "shadow_pcf",
           "render_sampler", "SamplerSpecType"]

_LIMIT = float(2 ** 40)  # texel-space coordinates are clamped here (as Texture's sampler)
# compiled once per argument types; called from Python too (the reference is this very code)
_jit = njit(inline="never", error_model="numpy", cache=True)


@_jit
def _wrap(i, n, mode):
    if mode == 0:  # repeat: Python's (and Numba's) % is floor-mod, non-negative for n > 0
        i = i % n
    elif mode == 2:  # mirrored repeat
        a = i % (2 * n) - n
        i = (n - 1) - (a if a >= 0 else -(1 + a))
    return min(max(i, 0), n - 1)


@_jit
def _texel_space(x, n):
    if not math.isfinite(x):
        return 0.0
    return min(max(x * n, -_LIMIT), _LIMIT)


@_jit
def _fetch_base(base, i, j, scale):
    """RGBA of texel (column i, row j from the bottom) of the (H, W, C) attachment view."""
    r = base.shape[0] - 1 - j
    c = base.shape[2]
    x = base[r, i, 0] * scale
    y = base[r, i, 1] * scale if c > 1 else 0.0
    z = base[r, i, 2] * scale if c > 2 else 0.0
    w = base[r, i, 3] * scale if c > 3 else 1.0
    return float(x), float(y), float(z), float(w)


@_jit
def _fetch_mip(mips, table, lev, i, j):
    last = mips.shape[0] // 4 - 1
    k = min(max(table[lev, 0] + j * table[lev, 1] + i, 0), last) * 4
    return float(mips[k]), float(mips[k + 1]), float(mips[k + 2]), float(mips[k + 3])


@_jit
def _fetch(base, mips, table, lev, i, j, scale):
    if lev == 0:
        return _fetch_base(base, i, j, scale)
    return _fetch_mip(mips, table, lev, i, j)


@_jit
def _level(base, mips, table, lev, s, t, filt, ws, wt, scale):
    """RGBA of level ``lev`` at normalized (s, t) with the filter and wrap modes."""
    w = max(table[lev, 1], 1)
    h = max(table[lev, 2], 1)
    u = _texel_space(s, w)
    v = _texel_space(t, h)
    if filt == 0:
        return _fetch(base, mips, table, lev, _wrap(int(math.floor(u)), w, ws),
                      _wrap(int(math.floor(v)), h, wt), scale)
    u -= 0.5
    v -= 0.5
    fu = math.floor(u)
    fv = math.floor(v)
    a = u - fu
    b = v - fv
    i0 = _wrap(int(fu), w, ws)
    i1 = _wrap(int(fu) + 1, w, ws)
    j0 = _wrap(int(fv), h, wt)
    j1 = _wrap(int(fv) + 1, h, wt)
    t00 = _fetch(base, mips, table, lev, i0, j0, scale)
    t10 = _fetch(base, mips, table, lev, i1, j0, scale)
    t01 = _fetch(base, mips, table, lev, i0, j1, scale)
    t11 = _fetch(base, mips, table, lev, i1, j1, scale)
    w00 = (1.0 - a) * (1.0 - b)
    w10 = a * (1.0 - b)
    w01 = (1.0 - a) * b
    w11 = a * b
    return (w00 * t00[0] + w10 * t10[0] + w01 * t01[0] + w11 * t11[0],
            w00 * t00[1] + w10 * t10[1] + w01 * t01[1] + w11 * t11[1],
            w00 * t00[2] + w10 * t10[2] + w01 * t01[2] + w11 * t11[2],
            w00 * t00[3] + w10 * t10[3] + w01 * t01[3] + w11 * t11[3])


@_jit
def _sample(base, mips, table, s, t, lam, filt, ws, wt, scale):
    """GL's level selection (as ``Texture``'s sampler): lambda <= 0 or NaN the base level;
    nearest-mipmap-nearest or linear-mipmap-linear above, clamped to the last level."""
    q = table.shape[0] - 1
    if not lam > 0.0 or q == 0:
        return _level(base, mips, table, 0, s, t, filt, ws, wt, scale)
    if filt == 0:
        d = q if lam > q + 0.5 else (0 if lam <= 0.5 else int(math.ceil(lam + 0.5)) - 1)
        return _level(base, mips, table, min(max(d, 0), q), s, t, filt, ws, wt, scale)
    if lam >= q:
        return _level(base, mips, table, q, s, t, filt, ws, wt, scale)
    fl = math.floor(lam)
    d = min(max(int(fl), 0), q - 1)
    f = lam - fl
    x = _level(base, mips, table, d, s, t, filt, ws, wt, scale)
    y = _level(base, mips, table, d + 1, s, t, filt, ws, wt, scale)
    return (x[0] + (y[0] - x[0]) * f, x[1] + (y[1] - x[1]) * f, x[2] + (y[2] - x[2]) * f,
            x[3] + (y[3] - x[3]) * f)


@_jit
def _lambda(w, h, dsx, dtx, dsy, dty):
    """log2 of max(|d/dx * size|, |d/dy * size|), as Texture's ``texture_grad``; NaN gives 0."""
    rx2 = (dsx * w) * (dsx * w) + (dtx * h) * (dtx * h)
    ry2 = (dsy * w) * (dsy * w) + (dty * h) * (dty * h)
    if rx2 != rx2 or ry2 != ry2:
        return 0.0
    rho2 = max(rx2, ry2)
    if rho2 > 0.0:
        return 0.5 * math.log2(rho2) if math.isfinite(rho2) else math.inf
    return -math.inf


@_jit
def _passes(ref, d, func):
    if func == 1:
        ok = ref < d
    elif func == 2:
        ok = ref <= d
    elif func == 3:
        ok = ref == d
    elif func == 4:
        ok = ref >= d
    elif func == 5:
        ok = ref > d
    elif func == 6:
        ok = ref != d
    else:
        ok = func == 7
    return 1.0 if ok else 0.0


@_jit
def _compare(base, s, t, ref, filt, ws, wt, func, scale, clamp_ref):
    """Comparison sampling of the base level: the texels compared with ``ref``, then filtered."""
    if clamp_ref:
        ref = min(max(ref, 0.0), 1.0)
    w = base.shape[1]
    h = base.shape[0]
    u = _texel_space(s, w)
    v = _texel_space(t, h)
    if filt == 0:
        d = _fetch_base(base, _wrap(int(math.floor(u)), w, ws), _wrap(int(math.floor(v)), h, wt), scale)
        return _passes(ref, d[0], func)
    u -= 0.5
    v -= 0.5
    fu = math.floor(u)
    fv = math.floor(v)
    a = u - fu
    b = v - fv
    i0 = _wrap(int(fu), w, ws)
    i1 = _wrap(int(fu) + 1, w, ws)
    j0 = _wrap(int(fv), h, wt)
    j1 = _wrap(int(fv) + 1, h, wt)
    c00 = _passes(ref, _fetch_base(base, i0, j0, scale)[0], func)
    c10 = _passes(ref, _fetch_base(base, i1, j0, scale)[0], func)
    c01 = _passes(ref, _fetch_base(base, i0, j1, scale)[0], func)
    c11 = _passes(ref, _fetch_base(base, i1, j1, scale)[0], func)
    r = (1.0 - a) * (1.0 - b) * c00 + a * (1.0 - b) * c10 + (1.0 - a) * b * c01 + a * b * c11
    return min(max(r, 0.0), 1.0)  # the weights' sum may round past 1 by an ulp


@_jit
def _pcf(base, s, t, ref, radius, filt, ws, wt, func, scale, clamp_ref):
    """Mean of (2 radius + 1)^2 comparison lookups one texel apart, centred on (s, t)."""
    r = min(max(int(radius), 0), 16)
    ds = 1.0 / base.shape[1]
    dt = 1.0 / base.shape[0]
    acc = 0.0
    for y in range(-r, r + 1):
        for x in range(-r, r + 1):
            acc += _compare(base, s + x * ds, t + y * dt, ref, filt, ws, wt, func, scale, clamp_ref)
    return acc / ((2 * r + 1) * (2 * r + 1))


# ---------------------------------------------------------------------------------------------
# Python side (shaders called from Python): the same functions, run by the interpreter.

def is_render_uniform(tex) -> bool:
    """Whether ``tex`` is a RenderTexture or its uniform tuple."""
    t = getattr(tex, "uniform", tex)
    return isinstance(t, tuple) and len(t) == 5 and isinstance(t[4], SamplerSpec)


def _parts(tex):
    t = tex.uniform if isinstance(tex, RenderTexture) else tex
    return t[0], t[1], t[2], t[4]


def _coords(coord, n: int, what: str) -> tuple:
    c = tuple(coord) if hasattr(coord, "__len__") else (coord,)
    if len(c) != n:
        raise ValueError(f"{what}: this render texture needs {n} coordinates, got {len(c)}")
    return tuple(float(x) for x in c)


def py_texture(tex, coord):
    """``pr.texture`` on a render texture: RGBA (vec4) of the base level, or for a comparison
    texture the comparison result (a float in [0, 1]) of ``coord = (s, t, ref)``."""
    base, mips, table, sp = _parts(tex)
    if sp.compare >= 0:
        s, t, ref = _coords(coord, 3, "texture on a shadow sampler (s, t, ref)")
        return _compare(base, s, t, ref, sp.filter, sp.wrap[0], sp.wrap[1], sp.compare, sp.scale,
                        sp.clamp_ref)
    s, t = _coords(coord, 2, "texture")
    return vec4(*_level(base, mips, table, 0, s, t, sp.filter, sp.wrap[0], sp.wrap[1], sp.scale))


def py_texture_lod(tex, coord, lod):
    """``pr.texture_lod`` on a render texture (with ``mipmap=True`` and generated mipmaps)."""
    base, mips, table, sp = _parts(tex)
    _no_compare(sp, "texture_lod")
    s, t = _coords(coord, 2, "texture_lod")
    lam = float(lod)
    return vec4(*_sample(base, mips, table, s, t, 0.0 if lam != lam else lam, sp.filter, sp.wrap[0],
                         sp.wrap[1], sp.scale))


def py_texture_grad(tex, coord, d_dx, d_dy):
    """``pr.texture_grad`` on a render texture: the level of detail from the derivatives."""
    base, mips, table, sp = _parts(tex)
    _no_compare(sp, "texture_grad")
    s, t = _coords(coord, 2, "texture_grad")
    dx, dy = _coords(d_dx, 2, "texture_grad"), _coords(d_dy, 2, "texture_grad")
    lam = _lambda(table[0, 1], table[0, 2], dx[0], dx[1], dy[0], dy[1])
    return vec4(*_sample(base, mips, table, s, t, lam, sp.filter, sp.wrap[0], sp.wrap[1], sp.scale))


def _no_compare(sp, what: str) -> None:
    if sp.compare >= 0:
        raise TypeError(f"{what}: a comparison (shadow) render texture is sampled with "
                        "pr.texture(tex, vec3(s, t, ref)) or pr.shadow_pcf")


def shadow_pcf(tex, coord, radius):
    """Percentage-closer filtering of a shadow sampler: the mean of (2 radius + 1)^2 comparison
    lookups ``texture(tex, (s + i / w, t + j / h, ref))`` for i, j in -radius..radius (each itself
    2x2-filtered with "linear"), a soft shadow edge about 2 radius + 1 texels wide. ``coord`` is
    (s, t, ref); ``radius`` an int, at most 16. Usable in shaders and from Python."""
    base, _, _, sp = _parts(tex)
    if sp.compare < 0:
        raise TypeError("shadow_pcf needs a comparison render texture (Framebuffer.texture(..., compare=))")
    s, t, ref = _coords(coord, 3, "shadow_pcf (s, t, ref)")
    return _pcf(base, s, t, ref, int(radius), sp.filter, sp.wrap[0], sp.wrap[1], sp.compare, sp.scale,
                sp.clamp_ref)


# ---------------------------------------------------------------------------------------------
# Numba side: a type for SamplerSpec holding its values, and the overloads' implementations.

class SamplerSpecType(types.Type):
    """Numba's type of a ``SamplerSpec``: the values are in the type (and its name, so the uniforms'
    type string, part of the variant key, tells them apart); no run-time data."""

    def __init__(self, key: tuple) -> None:
        self.spec = key
        super().__init__(name=f"SamplerSpec{key!r}")


@typeof_impl.register(SamplerSpec)
def _typeof_spec(val, c):
    return SamplerSpecType(val.key())


register_model(SamplerSpecType)(models.OpaqueModel)


@unbox(SamplerSpecType)
def _unbox_spec(typ, obj, c):
    return NativeValue(c.context.get_constant_null(typ))


def _is_render_type(tex) -> bool:
    return (isinstance(tex, types.BaseTuple) and len(tex) == 5 and isinstance(tex[4], SamplerSpecType))


def render_sampler(kind: str, tex, coord_len: int):
    """The implementation for ``texture``/``texture_lod``/``texture_grad`` (``kind``) on a render
    texture's uniform type, or None when ``tex`` is not one (``glsl.py`` then types it as a
    Texture)."""
    if not _is_render_type(tex):
        return None
    filt, wrap, _, cmp, scale, clamp_ref = tex[4].spec
    ws, wt = wrap
    if kind == "texture" and cmp >= 0:
        if coord_len != 3:
            raise TypingError(ERROR_MARK + f"texture: a shadow sampler needs vec3(s, t, ref), got "
                              f"{coord_len} coordinate(s)")

        def impl(tex, coord):
            return _compare(tex[0], float(coord[0]), float(coord[1]), float(coord[2]), filt, ws, wt,
                               cmp, scale, clamp_ref)
        return impl
    if cmp >= 0:
        raise TypingError(ERROR_MARK + f"{kind}: a shadow sampler is read with texture(tex, vec3(s, t, ref)) "
                          "or shadow_pcf")
    if coord_len != 2:
        raise TypingError(ERROR_MARK + f"{kind}: a render texture needs vec2 coordinates, got {coord_len}")
    if kind == "texture":
        def impl(tex, coord):
            r = _level(tex[0], tex[1], tex[2], 0, float(coord[0]), float(coord[1]), filt, ws, wt, scale)
            return vec4(r[0], r[1], r[2], r[3])
    elif kind == "texture_lod":
        def impl(tex, coord, lod):
            lam = float(lod)
            r = _sample(tex[0], tex[1], tex[2], float(coord[0]), float(coord[1]),
                        0.0 if lam != lam else lam, filt, ws, wt, scale)
            return vec4(r[0], r[1], r[2], r[3])
    else:
        def impl(tex, coord, d_dx, d_dy):
            lam = _lambda(tex[2][0, 1], tex[2][0, 2], float(d_dx[0]), float(d_dx[1]), float(d_dy[0]),
                             float(d_dy[1]))
            r = _sample(tex[0], tex[1], tex[2], float(coord[0]), float(coord[1]), lam, filt, ws, wt, scale)
            return vec4(r[0], r[1], r[2], r[3])
    return impl


def pcf_sampler(tex, coord_len: int):
    """The implementation of ``shadow_pcf`` on a shadow sampler's uniform type."""
    if not _is_render_type(tex) or tex[4].spec[3] < 0:
        raise TypingError(ERROR_MARK + f"shadow_pcf: the first argument must be a comparison render "
                          f"texture (Framebuffer.texture(..., compare=)), got {tex}")
    if coord_len != 3:
        raise TypingError(ERROR_MARK + f"shadow_pcf: needs vec3(s, t, ref), got {coord_len} coordinate(s)")
    filt, wrap, _, cmp, scale, clamp_ref = tex[4].spec
    ws, wt = wrap

    def impl(tex, coord, radius):
        return _pcf(tex[0], float(coord[0]), float(coord[1]), float(coord[2]), radius, filt, ws, wt,
                       cmp, scale, clamp_ref)
    return impl
