"""GLSL-like helpers for shaders: vector arithmetic on tuples.

Stage: none (a library that user shaders call). Vectors are plain tuples of floats (``vec3`` is a
3-tuple), matrices are tuples of rows (``mat4`` is a 4-tuple of 4-tuples; a 4x4 numpy uniform is
handed to shaders in this form). Every helper works both in plain Python (to test a shader by
calling it) and inside Numba-compiled code, where it is specialised on the tuple lengths at
compile time and inlined by LLVM: no arrays, no loops, no allocation per call.

Broadcasting follows GLSL: an operation between a scalar and a vector applies the scalar to every
component; two vectors must have the same length (checked at compile time).

Texture sampling (``texture``, ``texture_lod``, ``texture_grad``: GLSL's ``texture``, ``textureLod``
and ``textureGrad``) reads a ``pyraster.Texture`` uniform; its rules are at the end of this file.

>>> add((1.0, 2.0), 1.0)
(2.0, 3.0)
>>> mul(((2.0, 0.0), (0.0, 3.0)), (1.0, 1.0))
(2.0, 3.0)
>>> normalize((0.0, 0.0, 2.0))
(0.0, 0.0, 1.0)
"""
from __future__ import annotations

import itertools
import math
from typing import Optional

from numba import types
from numba.core.errors import TypingError
from numba.extending import NativeValue, intrinsic, models, overload, register_model, typeof_impl, unbox

from ..resources.textures import TextureSpec
from . import render_sampling as _rs
from .vectors import (
    ERROR_MARK,
    MATRICES,
    VECTORS,
    Derivatives,
    flat,
    is_matrix,
    is_vector,
    mat2,
    mat3,
    mat4,
    nb_kind,
    noperspective,
    smooth,
    varyings,
    vec2,
    vec3,
    vec4,
)

__all__ = [
    "add", "sub", "mul", "div", "neg", "dot", "cross", "length", "distance", "normalize",
    "reflect", "refract", "mix", "clamp", "saturate", "step", "smoothstep", "minimum", "maximum",
    "absolute", "floor", "fract", "power", "sqrt", "vec2", "vec3", "vec4", "mat2", "mat3", "mat4",
    "transpose", "varyings", "flat", "noperspective", "smooth", "Derivatives",
]


# ----------------------------------------------------------------------------------------------
# Python-side helpers (the reference semantics)

def _is_vec(x) -> bool:
    return isinstance(x, tuple)


def _is_mat(x) -> bool:
    return isinstance(x, tuple) and len(x) > 0 and isinstance(x[0], tuple)


def _py_broadcast(f, *args):
    n = None
    for a in args:
        if _is_vec(a):
            if n is not None and len(a) != n:
                raise ValueError(f"vector lengths differ: {n} and {len(a)}")
            n = len(a)
    if n is None:
        return f(*args)
    return _like(tuple(f(*[a[i] if _is_vec(a) else a for a in args]) for i in range(n)), *args)


def _like(result: tuple, *args):
    """``result`` as a vector (or matrix) class when an argument is one: the new types go in and
    come out; plain tuples (the old style) stay tuples."""
    if not any(is_vector(a) or is_matrix(a) for a in args):
        return result
    if result and isinstance(result[0], tuple):
        if len(result) in MATRICES and all(len(r) == len(result) for r in result):
            return MATRICES[len(result)](*result)
        return tuple(_like(r, *args) for r in result)
    return VECTORS[len(result)](*result) if len(result) in VECTORS else result


# ----------------------------------------------------------------------------------------------
# Numba-side code generation. Each overload inspects the argument types and returns a
# straight-line implementation for exactly those lengths, built from a per-component expression.

def _kind(t) -> tuple[str, int]:
    """('s', 0) for a scalar, ('v', n) for an n-vector, ('m', rows) for a matrix (tuple of tuples)."""
    if isinstance(t, (types.Number, types.Boolean)):
        return "s", 0
    if isinstance(t, types.BaseTuple):
        if len(t) > 0 and all(isinstance(e, types.BaseTuple) for e in t):
            return "m", len(t)
        if all(isinstance(e, (types.Number, types.Boolean)) for e in t):
            return "v", len(t)
    raise TypingError(ERROR_MARK + f"expected a number, a vector or a matrix, got {t}")


def _ours(*arg_types) -> bool:
    """Whether an argument is one of the vector or matrix types (then results are too)."""
    return any(nb_kind(t) is not None and nb_kind(t)[0] != "s" for t in arg_types)


def _tuple_src(comps: list[str], ours: bool) -> str:
    """Source building the tuple of ``comps``: a vecN when ``ours`` (and N is 2 to 4)."""
    if ours and len(comps) in VECTORS:
        return f"_V{len(comps)}(" + ", ".join(comps) + ")"
    return "(" + ", ".join(comps) + ("," if len(comps) == 1 else "") + ")"


def _compile(src: str, name: str = "impl"):
    ns = {"math": math, "_smooth": _smooth,  # looked up when an overload is typed
          "_V2": vec2, "_V3": vec3, "_V4": vec4, "_M2": mat2, "_M3": mat3, "_M4": mat4}
    exec(src, ns)  # noqa: S102 - our own generated source
    return ns[name]


def _elementwise_impl(names: tuple[str, ...], expr: str, arg_types) -> object:
    kinds = [_kind(t) for t in arg_types]
    lens = {n for k, n in kinds if k == "v"}
    if any(k == "m" for k, _ in kinds):
        raise TypingError(ERROR_MARK + "this helper works on scalars and vectors, not matrices")
    if len(lens) > 1:
        raise TypingError(ERROR_MARK + f"vector lengths differ: {sorted(lens)}")
    params = ", ".join(names)
    if not lens:
        body = expr.format(**{nm: nm for nm in names})
    else:
        (n,) = lens
        comps = []
        for i in range(n):
            sub = {nm: (f"{nm}[{i}]" if k == "v" else nm) for nm, (k, _) in zip(names, kinds)}
            comps.append(expr.format(**sub))
        body = _tuple_src(comps, _ours(*arg_types))
    return _compile(f"def impl({params}):\n    return {body}\n")


def _elementwise(pyfunc, expr: str):
    """Register a Numba overload for ``pyfunc`` computing ``expr`` per component."""
    import inspect

    names = tuple(inspect.signature(pyfunc).parameters)

    # The typing function must have the same parameters as pyfunc, so it is generated too.
    params = ", ".join(names)
    ns = {"_elementwise_impl": _elementwise_impl, "names": names, "expr": expr}
    exec(f"def _ol({params}):\n    return _elementwise_impl(names, expr, ({params},))\n", ns)  # noqa: S102
    # IR-inline (less to compile) unless the expression branches: Numba's SSA check trips on
    # branches inlined twice into one function.
    overload(pyfunc, inline="never" if " if " in expr else "always")(ns["_ol"])
    return pyfunc


# ----------------------------------------------------------------------------------------------
# Element-wise arithmetic

def add(a, b):
    """``a + b`` per component (scalars broadcast)."""
    return _py_broadcast(lambda x, y: x + y, a, b)


def sub(a, b):
    """``a - b`` per component (scalars broadcast)."""
    return _py_broadcast(lambda x, y: x - y, a, b)


def div(a, b):
    """``a / b`` per component (scalars broadcast)."""
    return _py_broadcast(lambda x, y: x / y, a, b)


def neg(a):
    """``-a`` per component."""
    return _py_broadcast(lambda x: -x, a)


def mix(a, b, t):
    """Linear blend ``a*(1-t) + b*t``, as GLSL's ``mix``."""
    return _py_broadcast(lambda x, y, s: x + (y - x) * s, a, b, t)


def clamp(x, lo, hi):
    """``min(max(x, lo), hi)`` per component, as GLSL's ``clamp``."""
    return _py_broadcast(lambda v, a, b: min(max(v, a), b), x, lo, hi)


def saturate(x):
    """Clamp to [0, 1]."""
    return _py_broadcast(lambda v: min(max(v, 0.0), 1.0), x)


def step(edge, x):
    """0.0 where ``x < edge``, else 1.0, as GLSL's ``step``."""
    return _py_broadcast(lambda e, v: 0.0 if v < e else 1.0, edge, x)


def _smooth(e0, e1, v):
    t = min(max((v - e0) / (e1 - e0), 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


def smoothstep(edge0, edge1, x):
    """Hermite interpolation between 0 and 1 as ``x`` goes from ``edge0`` to ``edge1``."""
    return _py_broadcast(_smooth, edge0, edge1, x)


def minimum(a, b):
    """Component-wise minimum (GLSL ``min``)."""
    return _py_broadcast(min, a, b)


def maximum(a, b):
    """Component-wise maximum (GLSL ``max``)."""
    return _py_broadcast(max, a, b)


def absolute(a):
    """Component-wise absolute value (GLSL ``abs``)."""
    return _py_broadcast(abs, a)


def floor(a):
    """Component-wise floor, as a float."""
    return _py_broadcast(lambda x: float(math.floor(x)), a)


def fract(a):
    """``x - floor(x)`` per component."""
    return _py_broadcast(lambda x: x - math.floor(x), a)


def power(a, b):
    """``a ** b`` per component (GLSL ``pow``)."""
    return _py_broadcast(lambda x, y: x ** y, a, b)


def sqrt(a):
    """Component-wise square root."""
    return _py_broadcast(math.sqrt, a)


_elementwise(add, "({a} + {b})")
_elementwise(sub, "({a} - {b})")
_elementwise(div, "({a} / {b})")
_elementwise(neg, "(-{a})")
_elementwise(mix, "({a} + ({b} - {a}) * {t})")
_elementwise(clamp, "min(max({x}, {lo}), {hi})")
_elementwise(saturate, "min(max({x}, 0.0), 1.0)")
_elementwise(step, "(0.0 if {x} < {edge} else 1.0)")
_elementwise(smoothstep, "_smooth({edge0}, {edge1}, {x})")
_elementwise(minimum, "min({a}, {b})")
_elementwise(maximum, "max({a}, {b})")
_elementwise(absolute, "abs({a})")
_elementwise(floor, "float(math.floor({a}))")
_elementwise(fract, "({a} - math.floor({a}))")
_elementwise(power, "({a} ** {b})")
_elementwise(sqrt, "math.sqrt({a})")


@overload(_smooth)
def _ol_smooth(e0, e1, v):
    def impl(e0, e1, v):
        t = min(max((v - e0) / (e1 - e0), 0.0), 1.0)
        return t * t * (3.0 - 2.0 * t)
    return impl


# ----------------------------------------------------------------------------------------------
# mul: scalar*vector, vector*vector (per component), matrix*vector, matrix*matrix

def mul(a, b):
    """GLSL's ``*``: scale, per-component product, matrix·vector or matrix·matrix.

    A matrix is a tuple of rows, so ``mul(m, v)[i] == dot(m[i], v)``.
    """
    if _is_mat(a):
        if _is_mat(b):
            cols = list(zip(*b))
            return _like(tuple(tuple(sum(x * y for x, y in zip(row, col)) for col in cols) for row in a),
                         a, b)
        if len(a[0]) != len(b):
            raise ValueError(f"matrix with {len(a[0])} columns times a {len(b)}-vector")
        return _like(tuple(sum(x * y for x, y in zip(row, b)) for row in a), a, b)
    return _py_broadcast(lambda x, y: x * y, a, b)


@overload(mul, inline="always")
def _ol_mul(a, b):
    ka, na = _kind(a)
    kb, nb = _kind(b)
    if ka == "m":
        cols = {len(r) for r in a}
        if len(cols) != 1:
            raise TypingError(ERROR_MARK + "matrix rows have different lengths")
        (nc,) = cols
        if kb == "v":
            if nc != nb:
                raise TypingError(ERROR_MARK + f"matrix with {nc} columns times a {nb}-vector")
            rows = [" + ".join(f"a[{i}][{j}] * b[{j}]" for j in range(nc)) for i in range(na)]
            return _compile("def impl(a, b):\n    return " + _tuple_src(rows, _ours(a, b)) + "\n")
        if kb == "m":
            if nc != nb:
                raise TypingError(ERROR_MARK + f"matrix with {nc} columns times a matrix with {nb} rows")
            ncb = len(b[0])
            rows = []
            for i in range(na):
                row = [" + ".join(f"a[{i}][{k}] * b[{k}][{j}]" for k in range(nc)) for j in range(ncb)]
                rows.append(_tuple_src(row, _ours(a, b)))
            body = "(" + ", ".join(rows) + ",)"
            if _ours(a, b) and na == ncb and na in MATRICES:
                body = f"_M{na}(" + ", ".join(rows) + ")"
            return _compile("def impl(a, b):\n    return " + body + "\n")
        raise TypingError(ERROR_MARK + "matrix times a scalar is not supported; scale the vector instead")
    if kb == "m":
        raise TypingError(ERROR_MARK + "vector times matrix is not supported; use mul(transpose(m), v)")
    return _elementwise_impl(("a", "b"), "({a} * {b})", (a, b))


# ----------------------------------------------------------------------------------------------
# Geometry

def dot(a, b):
    """Dot product of two vectors of the same length."""
    if len(a) != len(b):
        raise ValueError(f"vector lengths differ: {len(a)} and {len(b)}")
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    """Cross product of two 3-vectors."""
    return _like((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]), a, b)


def length(a):
    """Euclidean length of a vector (absolute value of a scalar)."""
    return math.sqrt(dot(a, a)) if _is_vec(a) else abs(a)


def distance(a, b):
    """``length(a - b)``."""
    return length(sub(a, b))


def normalize(a):
    """``a / length(a)``; the zero vector stays zero rather than becoming NaN."""
    n = length(a)
    inv = 1.0 / n if n > 0.0 else 0.0
    return _like(tuple(x * inv for x in a), a)


def reflect(i, n):
    """Reflection of incident ``i`` about unit normal ``n``: ``i - 2 dot(n, i) n``."""
    d = 2.0 * dot(n, i)
    return _like(tuple(x - d * y for x, y in zip(i, n)), i, n)


def refract(i, n, eta):
    """Refraction of unit incident ``i`` through unit normal ``n`` with index ratio ``eta``
    (zero vector on total internal reflection), as GLSL's ``refract``."""
    d = dot(n, i)
    k = 1.0 - eta * eta * (1.0 - d * d)
    if k < 0.0:
        return _like(tuple(0.0 * x for x in i), i, n)
    s = eta * d + math.sqrt(k)
    return _like(tuple(eta * x - s * y for x, y in zip(i, n)), i, n)


def _vec_len(t, what: str) -> int:
    k, n = _kind(t)
    if k != "v":
        raise TypingError(ERROR_MARK + f"{what}: expected a vector tuple, got {t}")
    return n


@overload(dot, inline="always")
def _ol_dot(a, b):
    na, nb = _vec_len(a, "dot"), _vec_len(b, "dot")
    if na != nb:
        raise TypingError(ERROR_MARK + f"dot: vector lengths differ: {na} and {nb}")
    return _compile("def impl(a, b):\n    return " + " + ".join(f"a[{i}] * b[{i}]" for i in range(na)) + "\n")


@overload(cross, inline="always")
def _ol_cross(a, b):
    if _vec_len(a, "cross") != 3 or _vec_len(b, "cross") != 3:
        raise TypingError(ERROR_MARK + "cross: both arguments must be 3-vectors")
    comps = ["a[1] * b[2] - a[2] * b[1]", "a[2] * b[0] - a[0] * b[2]", "a[0] * b[1] - a[1] * b[0]"]
    return _compile("def impl(a, b):\n    return " + _tuple_src(comps, _ours(a, b)) + "\n")


@overload(length, inline="always")
def _ol_length(a):
    k, n = _kind(a)
    if k == "s":
        return lambda a: abs(a)
    if k != "v":
        raise TypingError(ERROR_MARK + "length: expected a vector")
    squares = " + ".join(f"a[{i}] * a[{i}]" for i in range(n))
    return _compile(f"def impl(a):\n    return math.sqrt({squares})\n")


@overload(distance, inline="always")
def _ol_distance(a, b):
    n = _vec_len(a, "distance")
    if _vec_len(b, "distance") != n:
        raise TypingError(ERROR_MARK + "distance: vector lengths differ")
    terms = " + ".join(f"(a[{i}] - b[{i}]) * (a[{i}] - b[{i}])" for i in range(n))
    return _compile(f"def impl(a, b):\n    return math.sqrt({terms})\n")


@overload(normalize, inline="never")  # its branch, IR-inlined twice in one function, trips Numba's SSA check
def _ol_normalize(a):
    n = _vec_len(a, "normalize")
    ss = " + ".join(f"a[{i}] * a[{i}]" for i in range(n))
    comps = _tuple_src([f"a[{i}] * inv" for i in range(n)], _ours(a))
    return _compile(f"def impl(a):\n    s = math.sqrt({ss})\n    inv = 1.0 / s if s > 0.0 else 0.0\n"
                    f"    return {comps}\n")


@overload(reflect, inline="always")
def _ol_reflect(i, n):
    k = _vec_len(i, "reflect")
    if _vec_len(n, "reflect") != k:
        raise TypingError(ERROR_MARK + "reflect: vector lengths differ")
    d = " + ".join(f"n[{j}] * i[{j}]" for j in range(k))
    comps = _tuple_src([f"i[{j}] - d * n[{j}]" for j in range(k)], _ours(i, n))
    return _compile(f"def impl(i, n):\n    d = 2.0 * ({d})\n    return {comps}\n")


@overload(refract, inline="never")  # IR inlining of its early return trips a Numba SSA warning
def _ol_refract(i, n, eta):
    k = _vec_len(i, "refract")
    if _vec_len(n, "refract") != k:
        raise TypingError(ERROR_MARK + "refract: vector lengths differ")
    d = " + ".join(f"n[{j}] * i[{j}]" for j in range(k))
    zero = _tuple_src(["0.0"] * k, _ours(i, n))
    comps = _tuple_src([f"eta * i[{j}] - s * n[{j}]" for j in range(k)], _ours(i, n))
    return _compile(
        f"def impl(i, n, eta):\n    d = {d}\n    kk = 1.0 - eta * eta * (1.0 - d * d)\n"
        f"    if kk < 0.0:\n        return {zero}\n    s = eta * d + math.sqrt(kk)\n"
        f"    return {comps}\n")


# ----------------------------------------------------------------------------------------------
# Constructors: the vector and matrix classes themselves (``vectors.py``): ``vec3(...)``, ``mat3(m4)``


def transpose(m):
    """Matrix transpose."""
    return _like(tuple(tuple(r) for r in zip(*m)), m)


@overload(transpose, inline="always")
def _ol_transpose(m):
    k, r = _kind(m)
    if k != "m":
        raise TypingError(ERROR_MARK + "transpose: expected a matrix")
    c = len(m[0])
    rows = [_tuple_src([f"m[{i}][{j}]" for i in range(r)], _ours(m)) for j in range(c)]
    body = f"_M{r}(" + ", ".join(rows) + ")" if _ours(m) and r == c else "(" + ", ".join(rows) + ",)"
    return _compile(f"def impl(m):\n    return {body}\n")


# ----------------------------------------------------------------------------------------------
# Texture sampling (GLSL's texture, textureLod, textureGrad) on a pyraster.Texture uniform.
#
# A Texture reaches compiled code as the tuple ``(texels, levels, size, wrap, spec)`` (see
# ``pyraster.textures``): RGBA float32 texels of every mip level in one flat array, a table of
# (offset, w, h, d) per level, the base size (one int per axis: its length is the dimension),
# the wrap mode per axis and a ``TextureSpec`` (filter, wrap modes, mipmapped, power-of-two
# sizes), whose values are part of its Numba type: the sampler is compiled for them. A hand-made
# tuple with the plain filter code in place of the spec gets the generic sampler, which reads
# filter, wrap and levels at run time (same results). The rules are OpenGL 4.6's (section 8.14):
#
#   u = s * w (texel space; texel i covers [i, i + 1), its centre at i + 0.5)
#   nearest: i = wrap(floor(u));  linear: i0 = wrap(floor(u - 0.5)), i1 = wrap(floor(u - 0.5) + 1),
#            a = frac(u - 0.5), value = (1 - a) T[i0] + a T[i1] on each axis (2, 4 or 8 texels)
#   wrap:    repeat i mod w; clamp min(max(i, 0), w - 1);
#            mirror (w - 1) - m(i mod 2w - w) with m(x) = x if x >= 0 else -(1 + x)
#   level of detail lambda (texture_grad): log2 of the larger of the lengths of d(coord)/dx and
#            d(coord)/dy in base-level texels; lambda <= 0 samples the base level with the
#            texture's filter; above it, "linear" + mipmaps blends levels floor(lambda) and the
#            next by frac(lambda) (LINEAR_MIPMAP_LINEAR), "nearest" + mipmaps takes level
#            ceil(lambda + 1/2) - 1 (NEAREST_MIPMAP_NEAREST); lambda is clamped to the last level.
#
# Defined results where GL leaves them open: a NaN or infinite coordinate reads as 0.0; a finite
# one beyond +-2**40 texels is clamped there; a NaN level of detail is 0 (the base level). Every
# index is clamped into its level and into the texel array after each float -> int conversion,
# so no input reads out of bounds.

_TEX_REPEAT, _TEX_CLAMP, _TEX_MIRROR = 0, 1, 2
_TEX_NEAREST = 0
_TEX_LIMIT = float(2 ** 40)


def _py_tex(tex):
    t = getattr(tex, "uniform", tex)  # a pyraster.Texture, or its uniform tuple
    if not (isinstance(t, tuple) and len(t) == 5):
        raise TypeError(f"expected a pyraster.Texture, got {type(tex).__name__}")
    return t


def _py_filter(t) -> int:
    """The filter code of a uniform tuple: its ``TextureSpec``'s, or a plain int (a hand-made tuple)."""
    return t[4].filter if isinstance(t[4], TextureSpec) else t[4]


def _py_coord(coord, dims: int) -> tuple:
    c = (coord,) if not _is_vec(coord) else tuple(coord)
    if len(c) != dims:
        raise ValueError(f"a {dims}D texture needs {dims} coordinate(s), got {len(c)}")
    return tuple(float(x) for x in c)


def _py_texel_space(s: float, n: int) -> float:
    if not math.isfinite(s):
        return 0.0
    return min(max(s * n, -_TEX_LIMIT), _TEX_LIMIT)


def _py_wrap(i: int, n: int, mode: int) -> int:
    if mode == _TEX_REPEAT:
        i = i % n
    elif mode == _TEX_MIRROR:
        a = i % (2 * n) - n
        i = (n - 1) - (a if a >= 0 else -(1 + a))
    return min(max(i, 0), n - 1)


def _py_level(t, lev: int, c: tuple) -> tuple:
    """RGBA of level ``lev`` at normalized coordinates ``c``, with the texture's filter."""
    data, levels, _, wrap, _ = t
    filt = _py_filter(t)
    off, *dims = (int(x) for x in levels[lev])  # w, h, d
    dims = dims[:len(c)]
    strides = [1, dims[0], dims[0] * (dims[1] if len(dims) > 1 else 1)]

    def fetch(idx):
        j = off + sum(i * s for i, s in zip(idx, strides))
        return tuple(float(data[4 * j + k]) for k in range(4))

    u = [_py_texel_space(s, n) for s, n in zip(c, dims)]
    if filt == _TEX_NEAREST:
        return fetch([_py_wrap(math.floor(x), n, m) for x, n, m in zip(u, dims, wrap)])
    lo = [math.floor(x - 0.5) for x in u]
    frac = [(x - 0.5) - f for x, f in zip(u, lo)]
    out = [0.0, 0.0, 0.0, 0.0]
    for corner in itertools.product((0, 1), repeat=len(c)):
        w = 1.0
        for bit, a in zip(corner, frac):
            w *= a if bit else 1.0 - a
        texel = fetch([_py_wrap(i + bit, n, m) for i, bit, n, m in zip(lo, corner, dims, wrap)])
        out = [o + w * x for o, x in zip(out, texel)]
    return tuple(out)


def _py_sample(t, c: tuple, lam: float) -> tuple:
    q = len(t[1]) - 1
    if not lam > 0.0 or q == 0:  # magnification (or NaN): the base level
        return _py_level(t, 0, c)
    if _py_filter(t) == _TEX_NEAREST:
        d = q if lam > q + 0.5 else (0 if lam <= 0.5 else math.ceil(lam + 0.5) - 1)
        return _py_level(t, d, c)
    if lam >= q:
        return _py_level(t, q, c)
    d = math.floor(lam)
    f = lam - d
    a, b = _py_level(t, d, c), _py_level(t, d + 1, c)
    return tuple(x + (y - x) * f for x, y in zip(a, b))


def _py_lambda(size, d_dx: tuple, d_dy: tuple) -> float:
    """log2 of rho = max(|d_dx * size|, |d_dy * size|), as 0.5 log2(rho^2); NaN gives 0."""
    rx2 = sum((d * n) * (d * n) for d, n in zip(d_dx, size))
    ry2 = sum((d * n) * (d * n) for d, n in zip(d_dy, size))
    if rx2 != rx2 or ry2 != ry2:
        return 0.0
    rho2 = max(rx2, ry2)
    if rho2 > 0.0:
        return 0.5 * math.log2(rho2) if math.isfinite(rho2) else math.inf
    return -math.inf


def texture(tex, coord):
    """RGBA of texture ``tex`` at normalized ``coord`` (s, (s, t) or (s, t, r); 0..1 across the
    texture, t = 0 at the bottom row), base level, with the texture's filter and wrap modes:
    GLSL's ``texture`` without mipmapping (use ``texture_grad`` with derivatives for that).
    On a shadow sampler (``Framebuffer.texture(..., compare=)``), ``coord`` is (s, t, ref) and the
    result the comparison's, a float in [0, 1] (``pyraster.frontend.render_sampling``)."""
    if _rs.is_render_uniform(tex):
        return _rs.py_texture(tex, coord)
    t = _py_tex(tex)
    return vec4(*_py_level(t, 0, _py_coord(coord, len(t[2]))))


def texture_lod(tex, coord, lod):
    """RGBA of ``tex`` at ``coord`` and level of detail ``lod`` (0 = base level; clamped to the
    last level; fractional lods blend two levels with filter "linear"), GLSL's ``textureLod``."""
    if _rs.is_render_uniform(tex):
        return _rs.py_texture_lod(tex, coord, lod)
    t = _py_tex(tex)
    lam = float(lod)
    return vec4(*_py_sample(t, _py_coord(coord, len(t[2])), 0.0 if lam != lam else lam))


def texture_grad(tex, coord, d_dx, d_dy):
    """RGBA of ``tex`` at ``coord``, the level of detail from the screen-space derivatives of the
    coordinates (``d_dx`` = d coord / dx, ``d_dy`` = d coord / dy, e.g. from a fragment shader's
    ``dv`` argument): lambda = log2(max(|d_dx * size|, |d_dy * size|)), GLSL's ``textureGrad``."""
    if _rs.is_render_uniform(tex):
        return _rs.py_texture_grad(tex, coord, d_dx, d_dy)
    t = _py_tex(tex)
    n = len(t[2])
    c = _py_coord(coord, n)
    return vec4(*_py_sample(t, c, _py_lambda(t[2], _py_coord(d_dx, n), _py_coord(d_dy, n))))


__all__ += ["texture", "texture_lod", "texture_grad", "shadow_pcf"]
shadow_pcf = _rs.shadow_pcf


# Numba side: one generated function per overload, dimension and TextureSpec, straight-line
# code IR-inlined into the shader (no calls: LLVM did not inline the out-of-line sampler, and each
# call counted the texel array's references), the same rules as the reference above. The
# specialised sampler (``_spec_sampler_src``) decides filter, wrap and mip count at compile time
# and wraps power-of-two repeat axes with a mask: 65 -> 36 ns per bilinear sample in a plain
# loop, 127 -> 87 for texture_grad (docs/performance.md, section 2).

def _tex_axis_src(fl: str, w: str, mode: str, i: str, k: Optional[str], ind: str) -> str:
    """Lines wrapping texel ``fl`` (an integral float, |fl| <= 2**40 + 1) on an axis of ``w``
    texels into index ``i`` (and ``fl + 1`` into ``k``). The periods use a float remainder
    corrected into range, exact for these magnitudes (an integer division costs ~10x more)."""
    def rem(dst: str, period: str) -> list[str]:
        return [f"{dst} = int({fl} - ({period}) * math.floor({fl} / ({period})))",
                f"if {dst} < 0:", f"    {dst} += int({period})",
                f"if {dst} >= {period}:", f"    {dst} -= int({period})"]

    out = [f"if {mode} == {_TEX_CLAMP}:", f"    {i} = int({fl})"]
    if k:
        out.append(f"    {k} = {i} + 1")
    # Inside the texture every mode is the identity (k = i + 1 wraps to 0 or mirrors to w - 1).
    out += [f"elif {fl} >= 0.0 and {fl} < {w}f:", f"    {i} = int({fl})"]
    if k:
        out += [f"    {k} = {i} + 1", f"    if {k} >= {w}:",
                f"        {k} = 0 if {mode} == {_TEX_REPEAT} else {w} - 1"]
    out.append(f"elif {mode} == {_TEX_REPEAT}:")
    out += ["    " + x for x in rem(i, f"{w}f")]
    if k:
        out += [f"    {k} = {i} + 1", f"    if {k} >= {w}:", f"        {k} = 0"]
    out.append("else:")
    out += ["    " + x for x in rem("_r", f"{w}f + {w}f")]
    out += ["    _x = _r - " + w, "    if _x < 0:", "        _x = -(1 + _x)", f"    {i} = {w} - 1 - _x"]
    if k:
        out += ["    _r += 1", f"    if _r >= 2 * {w}:", "        _r = 0", "    _x = _r - " + w,
                "    if _x < 0:", "        _x = -(1 + _x)", f"    {k} = {w} - 1 - _x"]
    out.append(f"{i} = min(max({i}, 0), {w} - 1)")
    if k:
        out.append(f"{k} = min(max({k}, 0), {w} - 1)")
    return "\n".join(ind + x for x in out)


def _tex_sampler_src(params: str, setup: str, n: int, lam: str) -> str:
    """Source of ``impl(params)``: ``setup`` binds c0..c{n-1} (the coordinates), ``lam`` the level
    of detail expression; returns the RGBA tuple."""
    ax = range(n)
    size = ["_w", "_h", "_d"][:n]
    out = [f"def impl({params}):", setup,
           "    data = tex[0]", "    levels = tex[1]", "    filt = tex[4]",
           "    q = levels.shape[0] - 1", f"    lam = {lam}",
           "    d0 = 0", "    d1 = 0", "    f = 0.0",
           "    if lam > 0.0 and q > 0:",  # lambda <= 0 (or NaN): the base level
           f"        if filt == {_TEX_NEAREST}:",
           "            if lam > q + 0.5:", "                d0 = q",
           "            elif lam > 0.5:", "                d0 = int(math.ceil(lam + 0.5)) - 1",
           "        elif lam >= q:", "            d0 = q",
           "        else:", "            fl = math.floor(lam)", "            d0 = int(fl)",
           "            d1 = d0 + 1", "            f = lam - fl",
           "    last = data.shape[0] // 4 - 1",
           "    r0 = 0.0", "    r1 = 0.0", "    r2 = 0.0", "    r3 = 0.0",
           "    for p in range(2 if f > 0.0 else 1):",
           "        lev = d0 if p == 0 else d1", "        lw = 1.0 - f if p == 0 else f",
           "        lev = min(max(lev, 0), q)", "        off = levels[lev, 0]"]
    for a in ax:
        out += [f"        {size[a]} = max(levels[lev, {a + 1}], 1)", f"        {size[a]}f = float({size[a]})",
                f"        u{a} = c{a} if math.isfinite(c{a}) else 0.0",
                f"        u{a} = min(max(u{a} * {size[a]}, -{_TEX_LIMIT!r}), {_TEX_LIMIT!r})",
                f"        m{a} = tex[3][{a}]"]

    def flat(idx: list[str]) -> str:
        e = idx[-1]
        for a in reversed(range(n - 1)):
            e = f"({e}) * {size[a]} + {idx[a]}"
        return f"off + {e}"

    def accumulate(idx: list[str], weight: str, ind: str) -> list[str]:
        return [f"{ind}_j = min(max({flat(idx)}, 0), last) * 4",
                f"{ind}_g = {weight}",
                f"{ind}r0 += _g * data[_j]", f"{ind}r1 += _g * data[_j + 1]",
                f"{ind}r2 += _g * data[_j + 2]", f"{ind}r3 += _g * data[_j + 3]"]

    ind = " " * 12
    out.append(f"        if filt == {_TEX_NEAREST}:")
    for a in ax:
        out.append(f"{ind}fl{a} = math.floor(u{a})")
        out.append(_tex_axis_src(f"fl{a}", size[a], f"m{a}", f"i{a}", None, ind))
    out += accumulate([f"i{a}" for a in ax], "lw", ind)
    out.append("        else:")
    for a in ax:
        out += [f"{ind}u{a} -= 0.5", f"{ind}fl{a} = math.floor(u{a})", f"{ind}a{a} = u{a} - fl{a}"]
        out.append(_tex_axis_src(f"fl{a}", size[a], f"m{a}", f"i{a}", f"k{a}", ind))
    for corner in range(2 ** n):
        bits = [(corner >> (n - 1 - a)) & 1 for a in ax]  # first axis slowest, as the reference
        idx = [f"k{a}" if b else f"i{a}" for a, b in zip(ax, bits)]
        weight = " * ".join(["lw"] + [f"a{a}" if b else f"(1.0 - a{a})" for a, b in zip(ax, bits)])
        out += accumulate(idx, weight, ind)
    out.append("    return _V4(r0, r1, r2, r3)")  # GLSL's vec4 (vectors.py)
    return "\n".join(out) + "\n"


def _tex_lambda_src(cx: list[str], cy: list[str]) -> str:
    """Setup lines binding ``lam_grad``: 0.5 log2(max(|d_dx * size|^2, |d_dy * size|^2))."""
    rx2 = " + ".join(f"({c} * tex[2][{i}]) * ({c} * tex[2][{i}])" for i, c in enumerate(cx))
    ry2 = " + ".join(f"({c} * tex[2][{i}]) * ({c} * tex[2][{i}])" for i, c in enumerate(cy))
    return (f"    rx2 = float({rx2})\n    ry2 = float({ry2})\n"
            "    if rx2 != rx2 or ry2 != ry2:\n        lam_grad = 0.0\n"
            "    else:\n        rho2 = max(rx2, ry2)\n"
            "        if rho2 > 0.0:\n"
            "            lam_grad = 0.5 * math.log2(rho2) if math.isfinite(rho2) else math.inf\n"
            "        else:\n            lam_grad = -math.inf\n")


def _tex_dims(tex, what: str) -> int:
    ok = (isinstance(tex, types.BaseTuple) and len(tex) == 5 and isinstance(tex[0], types.Array)
          and tex[0].ndim == 1 and tex[0].dtype == types.float32 and isinstance(tex[1], types.Array)
          and tex[1].ndim == 2 and isinstance(tex[2], types.UniTuple) and 1 <= len(tex[2]) <= 3
          and isinstance(tex[3], types.UniTuple) and len(tex[3]) == len(tex[2]))
    if not ok:
        raise TypingError(ERROR_MARK + f"{what}: the first argument must be a pyraster.Texture uniform, "
                          f"got {tex}")
    return len(tex[2])


def _coord_refs(coord, n: int, what: str, name: str) -> list[str]:
    k, m = _kind(coord)
    if k == "s" and n == 1:
        return [name]
    if k != "v" or m != n:
        raise TypingError(ERROR_MARK + f"{what}: a {n}D texture needs {n} coordinate(s) in {name!r}, "
                          f"got {coord}")
    return [f"{name}[{i}]" for i in range(n)]


def _tex_setup(refs: list[str]) -> str:
    return "".join(f"    c{i} = float({r})\n" for i, r in enumerate(refs))


class TextureSpecType(types.Type):
    """Numba's type of a ``TextureSpec``: its values are in the type, so each combination of
    filter, wrap modes, mip count and power-of-two sizes compiles a sampler of its own (and the
    uniforms' type, part of a kernel variant's key, tells them apart). It has no run-time data."""

    def __init__(self, key: tuple) -> None:
        self.spec = key  # (filter, wrap codes, mipmapped, pow2), as TextureSpec.key()
        filt, wrap, mips, pow2 = key
        super().__init__(name=f"TextureSpec(filter={filt}, wrap={wrap}, mipmapped={mips}, pow2={pow2})")


@typeof_impl.register(TextureSpec)
def _typeof_spec(val, c):
    return TextureSpecType(val.key())


register_model(TextureSpecType)(models.OpaqueModel)


@unbox(TextureSpecType)
def _unbox_spec(typ, obj, c):
    return NativeValue(c.context.get_constant_null(typ))


@intrinsic
def _tex_pointer(typingctx, arr):
    """The data pointer of a C-contiguous array: indexing it counts no references (an array
    held across the sampler's branches costs an NRT_incref/decref pair per sample, which Numba's
    pruning does not remove once the sampler is inlined); the sampler clamps every index."""
    if not (isinstance(arr, types.Array) and arr.layout == "C"):
        return None

    def codegen(context, builder, sig, args):
        return context.make_array(sig.args[0])(context, builder, args[0]).data

    return types.CPointer(arr.dtype)(arr), codegen


@intrinsic
def _texel_madd(typingctx, acc, ptr, j, g):
    """``acc + g * texel``: the four float32 channels at ``ptr[j:j + 4]`` widened to float64 and
    accumulated with one vector load, conversion, multiply and add (``g`` None: no multiply).
    Each lane is the scalar ``r_c + g * ptr[j + c]`` (rounded product, then the sum: no fused
    multiply-add), so the result is the same to the bit as four scalar lines, which LLVM's SLP
    vectoriser did not pack (16 vcvtss2sd per bilinear sample in the plane's kernel)."""
    if not (isinstance(acc, types.UniTuple) and acc.count == 4 and acc.dtype == types.float64
            and isinstance(ptr, types.CPointer) and ptr.dtype == types.float32
            and isinstance(j, types.Integer)
            and (isinstance(g, (types.Float, types.NoneType, types.Omitted)) or g is None)):
        return None
    weighted = isinstance(g, types.Float)

    def codegen(context, builder, sig, args):
        from llvmlite import ir

        d4 = ir.VectorType(ir.DoubleType(), 4)
        i32 = ir.IntType(32)
        vec = ir.Constant(d4, None)
        for c in range(4):
            vec = builder.insert_element(vec, builder.extract_value(args[0], c), ir.Constant(i32, c))
        j64 = context.cast(builder, args[2], sig.args[2], types.intp)
        addr = builder.bitcast(builder.gep(args[1], [j64]), ir.VectorType(ir.FloatType(), 4).as_pointer())
        texel = builder.fpext(builder.load(addr, align=4), d4)
        if weighted:
            gv = context.cast(builder, args[3], sig.args[3], types.float64)
            splat = ir.Constant(d4, None)
            for c in range(4):
                splat = builder.insert_element(splat, gv, ir.Constant(i32, c))
            texel = builder.fmul(splat, texel)
        vec = builder.fadd(vec, texel)
        out = context.get_constant_undef(sig.return_type)
        for c in range(4):
            out = builder.insert_value(out, builder.extract_element(vec, ir.Constant(i32, c)), c)
        return out

    return acc(acc, ptr, j, g), codegen


def _spec_compile(src: str):
    ns = {"math": math, "_tex_pointer": _tex_pointer, "_V4": vec4, "_texel_madd": _texel_madd}
    exec(src, ns)  # noqa: S102 - our own generated source
    return ns["impl"]


def _spec_wrap_src(a: int, mode: int, pow2: bool, linear: bool) -> list[str]:
    """Lines wrapping the integer texel ``i{a}`` (and ``k{a} = i{a} + 1`` when ``linear``), |i| <=
    2**40 + 1, into [0, s{a}) for this axis's mode, known at compile time. Every result is in range
    whatever s{a} is (s{a} >= 1), so a level table that lies cannot index outside it."""
    i, k, w = f"i{a}", f"k{a}", f"s{a}"
    if mode == _TEX_CLAMP:  # branchless: min/max
        out = [f"{k} = min(max({i} + 1, 0), {w} - 1)"] if linear else []
        return out + [f"{i} = min(max({i}, 0), {w} - 1)"]
    if mode == _TEX_REPEAT and pow2:  # two's complement: i & (w - 1) == i mod w, negative i too
        out = [f"{k} = ({i} + 1) & ({w} - 1)"] if linear else []
        return out + [f"{i} = {i} & ({w} - 1)"]
    # repeat on other sizes, mirror: the generic lines, their mode tests constant (folded away)
    generic = _tex_axis_src(f"fl{a}", w, str(mode), i, k if linear else None, "")
    return [f"{w}f = float({w})"] + generic.split("\n")


def _spec_level_src(n: int, spec: tuple, lev: str, weight: Optional[str], ind: str) -> list[str]:
    """Lines adding level ``lev``'s filtered texel at c0..c{n-1}, times ``weight`` (None: 1), to
    ``_acc`` = (r0, r1, r2, r3) (float64, the reference's arithmetic in its order)."""
    filt, wrap, mips, pow2 = spec
    out = ["off = 0" if lev == "0" else f"off = _lv[min({lev} * _lw, _ln)]"]
    for a in range(n):
        if lev == "0":
            out.append(f"s{a} = max(_b{a}, 1)")
        elif pow2:
            out.append(f"s{a} = max(_b{a} >> min({lev}, 62), 1)")  # a shift past 63 is undefined
        else:
            out.append(f"s{a} = max(_lv[min({lev} * _lw + {a + 1}, _ln)], 1)")
        out.append(f"u{a} = min(max(x{a} * s{a}, -{_TEX_LIMIT!r}), {_TEX_LIMIT!r})")
        if filt == _TEX_NEAREST:
            out += [f"fl{a} = math.floor(u{a})", f"i{a} = int(fl{a})"]
        else:
            out += [f"u{a} -= 0.5", f"fl{a} = math.floor(u{a})", f"a{a} = u{a} - fl{a}", f"i{a} = int(fl{a})"]
        out += _spec_wrap_src(a, wrap[a], pow2, filt != _TEX_NEAREST)

    def flat(idx: list[str]) -> str:
        e = idx[-1]
        for a in reversed(range(n - 1)):
            e = f"({e}) * s{a} + {idx[a]}"
        return f"off + {e}"

    corners = [[0] * n] if filt == _TEX_NEAREST else [
        [(c >> (n - 1 - a)) & 1 for a in range(n)] for c in range(2 ** n)]  # first axis slowest
    for bits in corners:
        idx = [f"k{a}" if b else f"i{a}" for a, b in enumerate(bits)]
        terms = ([weight] if weight else []) + ([] if filt == _TEX_NEAREST else [
            f"a{a}" if b else f"(1.0 - a{a})" for a, b in enumerate(bits)])
        out += [f"_j = min(max({flat(idx)}, 0), _last) * 4"]
        if terms:  # _acc: (r0, r1, r2, r3), each r_c += _g * texel_c in one vector operation
            out += [f"_g = {' * '.join(terms)}", "_acc = _texel_madd(_acc, _p, _j, _g)"]
        else:
            out += ["_acc = _texel_madd(_acc, _p, _j, None)"]
    return [ind + x for x in out]


def _spec_sampler_src(params: str, setup: str, n: int, spec: tuple, lam: Optional[str]) -> str:
    """Source of ``impl(params)`` for a texture whose ``TextureSpec`` is ``spec``: the rules of the
    generic sampler (``_tex_sampler_src``) with every branch on the filter, the wrap modes and the
    mip count decided here, so results are the same to the bit. ``lam``: the level-of-detail
    expression (None: the base level)."""
    filt, _, mips, _ = spec
    # Everything the sampler reads of the tuple is taken in its first block, and the arrays as
    # pointers (see _tex_pointer): ``tex`` dies there, so its reference count is not held across
    # the branches below. Every index is clamped into its array (levels into the table's rows,
    # table and texel indices into the arrays), whatever a hand-made tuple's table says.
    out = [f"def impl({params}):", "    _p = _tex_pointer(tex[0])", "    _last = tex[0].shape[0] // 4 - 1",
           "    _lv = _tex_pointer(tex[1])", "    _lw = tex[1].shape[1]", "    _ln = tex[1].size - 1",
           "    _q = tex[1].shape[0] - 1"]
    out += [f"    _b{a} = tex[2][{a}]" for a in range(n)]
    out += [setup, "    _acc = (0.0, 0.0, 0.0, 0.0)"]
    out += [f"    x{a} = c{a} if math.isfinite(c{a}) else 0.0" for a in range(n)]
    if not mips or lam is None:
        out += _spec_level_src(n, spec, "0", None, "    ")
    elif filt == _TEX_NEAREST:
        out += [f"    lam = {lam}", "    d0 = 0",
                "    if lam > 0.0 and _q > 0:",  # lambda <= 0 (or NaN): the base level
                "        if lam > _q + 0.5:", "            d0 = _q",
                "        elif lam > 0.5:", "            d0 = int(math.ceil(lam + 0.5)) - 1",
                "    d0 = min(max(d0, 0), _q)"]
        out += _spec_level_src(n, spec, "d0", None, "    ")
    else:
        out += [f"    lam = {lam}", "    d0 = 0", "    d1 = 0", "    f = 0.0",
                "    if lam > 0.0 and _q > 0:",
                "        if lam >= _q:", "            d0 = _q",
                "        else:", "            fl = math.floor(lam)", "            d0 = int(fl)",
                "            d1 = d0 + 1", "            f = lam - fl",
                "    d0 = min(max(d0, 0), _q)", "    d1 = min(max(d1, 0), _q)", "    lw = 1.0 - f"]
        out += _spec_level_src(n, spec, "d0", "lw", "    ")
        out += ["    if f > 0.0:"] + _spec_level_src(n, spec, "d1", "f", "        ")
    out.append("    return _V4(_acc[0], _acc[1], _acc[2], _acc[3])")  # GLSL's vec4, as the generic sampler's
    return "\n".join(out) + "\n"


def _sampler(tex, params: str, setup: str, n: int, lam: Optional[str], grad_setup: str = ""):
    """The overload's implementation: specialised when the tuple carries a ``TextureSpec``, the
    generic sampler (run-time filter, wrap and mip count) for a hand-made tuple with an int."""
    if isinstance(tex[4], TextureSpecType) and tex[0].layout == "C" and tex[1].layout == "C":
        mips = tex[4].spec[2]
        setup = setup + (grad_setup if (mips and lam is not None) else "")
        return _spec_compile(_spec_sampler_src(params, setup, n, tex[4].spec, lam))
    return _compile(_tex_sampler_src(params, setup + grad_setup, n, "0.0" if lam is None else lam))


@overload(texture, inline="always")
def _ol_texture(tex, coord):
    rt = _rs.render_sampler("texture", tex, _kind(coord)[1] if _kind(coord)[0] == "v" else 1)
    if rt is not None:  # a render texture (an attachment sampled in place)
        return rt
    n = _tex_dims(tex, "texture")
    setup = _tex_setup(_coord_refs(coord, n, "texture", "coord"))
    return _sampler(tex, "tex, coord", setup, n, None)


@overload(texture_lod, inline="always")
def _ol_texture_lod(tex, coord, lod):
    rt = _rs.render_sampler("texture_lod", tex, _kind(coord)[1] if _kind(coord)[0] == "v" else 1)
    if rt is not None:
        return rt
    n = _tex_dims(tex, "texture_lod")
    if _kind(lod)[0] != "s":
        raise TypingError(ERROR_MARK + f"texture_lod: lod must be a number, got {lod}")
    setup = _tex_setup(_coord_refs(coord, n, "texture_lod", "coord"))
    return _sampler(tex, "tex, coord, lod", setup, n, "float(lod)")


@overload(texture_grad, inline="always")
def _ol_texture_grad(tex, coord, d_dx, d_dy):
    rt = _rs.render_sampler("texture_grad", tex, _kind(coord)[1] if _kind(coord)[0] == "v" else 1)
    if rt is not None:
        return rt
    n = _tex_dims(tex, "texture_grad")
    setup = _tex_setup(_coord_refs(coord, n, "texture_grad", "coord"))
    grad = _tex_lambda_src(_coord_refs(d_dx, n, "texture_grad", "d_dx"),
                           _coord_refs(d_dy, n, "texture_grad", "d_dy"))
    return _sampler(tex, "tex, coord, d_dx, d_dy", setup, n, "lam_grad", grad)


@overload(shadow_pcf, inline="always")
def _ol_shadow_pcf(tex, coord, radius):
    if _kind(radius)[0] != "s":
        raise TypingError(ERROR_MARK + f"shadow_pcf: radius must be a number, got {radius}")
    return _rs.pcf_sampler(tex, _vec_len(coord, "shadow_pcf") if _kind(coord)[0] == "v" else 1)
