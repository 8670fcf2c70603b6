"""GLSL-like helpers for shaders: vector arithmetic on tuples.

Stage: none (a library that user shaders call). Vectors are plain tuples of floats (``vec3`` is a
3-tuple), matrices are tuples of rows (``mat4`` is a 4-tuple of 4-tuples; a 4x4 numpy uniform is
handed to shaders in this form). Every helper works both in plain Python (to test a shader by
calling it) and inside Numba-compiled code, where it is specialised on the tuple lengths at
compile time and inlined by LLVM: no arrays, no loops, no allocation per call.

Broadcasting follows GLSL: an operation between a scalar and a vector applies the scalar to every
component; two vectors must have the same length (checked at compile time).

>>> add((1.0, 2.0), 1.0)
(2.0, 3.0)
>>> mul(((2.0, 0.0), (0.0, 3.0)), (1.0, 1.0))
(2.0, 3.0)
>>> normalize((0.0, 0.0, 2.0))
(0.0, 0.0, 1.0)
"""
from __future__ import annotations

import math

from numba import types
from numba.core.errors import TypingError
from numba.extending import overload

__all__ = [
    "add", "sub", "mul", "div", "neg", "dot", "cross", "length", "distance", "normalize",
    "reflect", "refract", "mix", "clamp", "saturate", "step", "smoothstep", "minimum", "maximum",
    "absolute", "floor", "fract", "power", "sqrt", "vec2", "vec3", "vec4", "mat3", "transpose",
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
    return tuple(f(*[a[i] if _is_vec(a) else a for a in args]) for i in range(n))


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
    raise TypingError(f"expected a number, a vector tuple or a matrix (tuple of row tuples), got {t}")


def _compile(src: str, name: str = "impl"):
    ns = {"math": math, "_smooth": _smooth}  # looked up when an overload is typed
    exec(src, ns)  # noqa: S102 - our own generated source
    return ns[name]


def _elementwise_impl(names: tuple[str, ...], expr: str, arg_types) -> object:
    kinds = [_kind(t) for t in arg_types]
    lens = {n for k, n in kinds if k == "v"}
    if any(k == "m" for k, _ in kinds):
        raise TypingError("this helper works on scalars and vectors, not matrices")
    if len(lens) > 1:
        raise TypingError(f"vector lengths differ: {sorted(lens)}")
    params = ", ".join(names)
    if not lens:
        body = expr.format(**{nm: nm for nm in names})
    else:
        (n,) = lens
        comps = []
        for i in range(n):
            sub = {nm: (f"{nm}[{i}]" if k == "v" else nm) for nm, (k, _) in zip(names, kinds)}
            comps.append(expr.format(**sub))
        body = "(" + ", ".join(comps) + ("," if n == 1 else "") + ")"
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
            return tuple(tuple(sum(x * y for x, y in zip(row, col)) for col in cols) for row in a)
        if len(a[0]) != len(b):
            raise ValueError(f"matrix with {len(a[0])} columns times a {len(b)}-vector")
        return tuple(sum(x * y for x, y in zip(row, b)) for row in a)
    return _py_broadcast(lambda x, y: x * y, a, b)


@overload(mul, inline="always")
def _ol_mul(a, b):
    ka, na = _kind(a)
    kb, nb = _kind(b)
    if ka == "m":
        cols = {len(r) for r in a}
        if len(cols) != 1:
            raise TypingError("matrix rows have different lengths")
        (nc,) = cols
        if kb == "v":
            if nc != nb:
                raise TypingError(f"matrix with {nc} columns times a {nb}-vector")
            rows = [" + ".join(f"a[{i}][{j}] * b[{j}]" for j in range(nc)) for i in range(na)]
            return _compile("def impl(a, b):\n    return (" + ", ".join(rows) + ",)\n")
        if kb == "m":
            if nc != nb:
                raise TypingError(f"matrix with {nc} columns times a matrix with {nb} rows")
            ncb = len(b[0])
            rows = []
            for i in range(na):
                row = [" + ".join(f"a[{i}][{k}] * b[{k}][{j}]" for k in range(nc)) for j in range(ncb)]
                rows.append("(" + ", ".join(row) + ",)")
            return _compile("def impl(a, b):\n    return (" + ", ".join(rows) + ",)\n")
        raise TypingError("matrix times a scalar is not supported; scale the vector instead")
    if kb == "m":
        raise TypingError("vector times matrix is not supported; use mul(transpose(m), v)")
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
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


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
    return tuple(x * inv for x in a)


def reflect(i, n):
    """Reflection of incident ``i`` about unit normal ``n``: ``i - 2 dot(n, i) n``."""
    d = 2.0 * dot(n, i)
    return tuple(x - d * y for x, y in zip(i, n))


def refract(i, n, eta):
    """Refraction of unit incident ``i`` through unit normal ``n`` with index ratio ``eta``
    (zero vector on total internal reflection), as GLSL's ``refract``."""
    d = dot(n, i)
    k = 1.0 - eta * eta * (1.0 - d * d)
    if k < 0.0:
        return tuple(0.0 * x for x in i)
    s = eta * d + math.sqrt(k)
    return tuple(eta * x - s * y for x, y in zip(i, n))


def _vec_len(t, what: str) -> int:
    k, n = _kind(t)
    if k != "v":
        raise TypingError(f"{what}: expected a vector tuple, got {t}")
    return n


@overload(dot, inline="always")
def _ol_dot(a, b):
    na, nb = _vec_len(a, "dot"), _vec_len(b, "dot")
    if na != nb:
        raise TypingError(f"dot: vector lengths differ: {na} and {nb}")
    return _compile("def impl(a, b):\n    return " + " + ".join(f"a[{i}] * b[{i}]" for i in range(na)) + "\n")


@overload(cross, inline="always")
def _ol_cross(a, b):
    if _vec_len(a, "cross") != 3 or _vec_len(b, "cross") != 3:
        raise TypingError("cross: both arguments must be 3-vectors")
    return _compile("def impl(a, b):\n    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], "
                    "a[0] * b[1] - a[1] * b[0])\n")


@overload(length, inline="always")
def _ol_length(a):
    k, n = _kind(a)
    if k == "s":
        return lambda a: abs(a)
    if k != "v":
        raise TypingError("length: expected a vector")
    return _compile("def impl(a):\n    return math.sqrt(" + " + ".join(f"a[{i}] * a[{i}]" for i in range(n)) + ")\n")


@overload(distance, inline="always")
def _ol_distance(a, b):
    n = _vec_len(a, "distance")
    if _vec_len(b, "distance") != n:
        raise TypingError("distance: vector lengths differ")
    terms = " + ".join(f"(a[{i}] - b[{i}]) * (a[{i}] - b[{i}])" for i in range(n))
    return _compile(f"def impl(a, b):\n    return math.sqrt({terms})\n")


@overload(normalize, inline="never")  # its branch, IR-inlined twice in one function, trips Numba's SSA check
def _ol_normalize(a):
    n = _vec_len(a, "normalize")
    ss = " + ".join(f"a[{i}] * a[{i}]" for i in range(n))
    comps = ", ".join(f"a[{i}] * inv" for i in range(n))
    return _compile(f"def impl(a):\n    s = math.sqrt({ss})\n    inv = 1.0 / s if s > 0.0 else 0.0\n"
                    f"    return ({comps},)\n")


@overload(reflect, inline="always")
def _ol_reflect(i, n):
    k = _vec_len(i, "reflect")
    if _vec_len(n, "reflect") != k:
        raise TypingError("reflect: vector lengths differ")
    d = " + ".join(f"n[{j}] * i[{j}]" for j in range(k))
    comps = ", ".join(f"i[{j}] - d * n[{j}]" for j in range(k))
    return _compile(f"def impl(i, n):\n    d = 2.0 * ({d})\n    return ({comps},)\n")


@overload(refract, inline="never")  # IR inlining of its early return trips a Numba SSA warning
def _ol_refract(i, n, eta):
    k = _vec_len(i, "refract")
    if _vec_len(n, "refract") != k:
        raise TypingError("refract: vector lengths differ")
    d = " + ".join(f"n[{j}] * i[{j}]" for j in range(k))
    zero = ", ".join("0.0" for _ in range(k))
    comps = ", ".join(f"eta * i[{j}] - s * n[{j}]" for j in range(k))
    return _compile(
        f"def impl(i, n, eta):\n    d = {d}\n    kk = 1.0 - eta * eta * (1.0 - d * d)\n"
        f"    if kk < 0.0:\n        return ({zero},)\n    s = eta * d + math.sqrt(kk)\n"
        f"    return ({comps},)\n")


# ----------------------------------------------------------------------------------------------
# Constructors

def _flatten_py(args) -> list:
    out = []
    for a in args:
        out.extend(a if _is_vec(a) else (a,))
    return out


def _make_vec(n: int):
    def vec(*args):
        flat = _flatten_py(args)
        if len(args) == 1 and not _is_vec(args[0]):
            return tuple(float(args[0]) for _ in range(n))
        if len(args) == 1 and len(flat) >= n:
            return tuple(float(x) for x in flat[:n])
        if len(flat) != n:
            raise ValueError(f"vec{n} needs {n} components, got {len(flat)}")
        return tuple(float(x) for x in flat)

    vec.__name__ = vec.__qualname__ = f"vec{n}"
    vec.__doc__ = (f"GLSL's ``vec{n}(...)``: concatenate scalars and vectors into {n} floats; one "
                   f"scalar is repeated, one longer vector is truncated.")

    @overload(vec, inline="never")  # Numba's IR inliner does not take *args
    def _ol(*args):
        if len(args) == 1 and isinstance(args[0], types.StarArgTuple):
            args = tuple(args[0])
        refs = []
        for j, t in enumerate(args):
            k, m = _kind(t)
            if k == "s":
                refs.append(f"args[{j}]")
            elif k == "v":
                refs.extend(f"args[{j}][{i}]" for i in range(m))
            else:
                raise TypingError(f"vec{n}: matrices are not accepted")
        if len(args) == 1 and _kind(args[0])[0] == "s":
            refs = refs * n
        elif len(args) == 1 and len(refs) >= n:
            refs = refs[:n]
        if len(refs) != n:
            raise TypingError(f"vec{n} needs {n} components, got {len(refs)}")
        body = ", ".join(f"float({r})" for r in refs)
        return _compile(f"def impl(*args):\n    return ({body},)\n")

    return vec


vec2 = _make_vec(2)
vec3 = _make_vec(3)
vec4 = _make_vec(4)


def mat3(m):
    """The upper-left 3x3 of a matrix (GLSL's ``mat3(m4)``)."""
    return tuple(tuple(float(x) for x in row[:3]) for row in m[:3])


@overload(mat3, inline="always")
def _ol_mat3(m):
    if _kind(m)[0] != "m":
        raise TypingError("mat3: expected a matrix")
    rows = ", ".join("(" + ", ".join(f"float(m[{i}][{j}])" for j in range(3)) + ")" for i in range(3))
    return _compile(f"def impl(m):\n    return ({rows})\n")


def transpose(m):
    """Matrix transpose."""
    return tuple(zip(*m))


@overload(transpose, inline="always")
def _ol_transpose(m):
    k, r = _kind(m)
    if k != "m":
        raise TypingError("transpose: expected a matrix")
    c = len(m[0])
    rows = ", ".join("(" + ", ".join(f"m[{i}][{j}]" for i in range(r)) + ",)" for j in range(c))
    return _compile(f"def impl(m):\n    return ({rows},)\n")
