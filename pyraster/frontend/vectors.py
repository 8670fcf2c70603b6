"""GLSL's vector and matrix types for shaders: ``vec2 vec3 vec4`` and ``mat2 mat3 mat4``.

Stage: none (the types the shading library and the shaders compute with). Each type is a
``namedtuple`` subclass, so it is a tuple of floats (a matrix: a tuple of row vectors) that the
old tuple helpers and the kernels take as they are, and Numba types it as a named tuple that
keeps its class. On that class this module defines, the same in plain Python and in compiled
code (where every operation is straight-line LLVM: no calls, no allocation):

- constructors as GLSL's: ``vec4(p.xyz, 1.0)`` (concatenation), ``vec3(1.0)`` (broadcast),
  ``vec3(v4)`` (drop the rest), ``mat3(m4)`` (upper-left 3x3), ``mat3(1.0)`` (diagonal),
  ``mat2(row0, row1)``, ``mat2(a, b, c, d)`` (row-major, as numpy);
- ``+ - * /`` component-wise between equal-size vectors (or matrices) and with a scalar on
  either side, unary ``-``, and ``@`` as numpy's ``matmul``: matrix·vector, matrix·matrix,
  vector·matrix and vector·vector (the dot product). ``m[i]`` is row i, as in numpy, not column
  i as in GLSL;
- read-only swizzles of 1 to 4 letters from one of ``xyzw``, ``rgba``, ``stpq``: ``v.zyx``.

A size mismatch or a bad swizzle is a ``ShaderError`` in Python and a typing error marked with
``ERROR_MARK`` in compiled code, which ``shader_types.py`` turns into a ``ShaderError`` naming the
user's file and line.
"""
from __future__ import annotations

import collections
import itertools
import operator
from typing import Optional

from llvmlite import ir
from numba.core import types
from numba.core.errors import TypingError
from numba.core.imputils import impl_ret_borrowed
from numba.core.typing.templates import AbstractTemplate, AttributeTemplate, infer_global, signature
from numba.extending import infer_getattr, lower_builtin, lower_cast, lower_getattr, typeof_impl

__all__ = ["ShaderError", "vec2", "vec3", "vec4", "mat2", "mat3", "mat4", "VECTORS", "MATRICES",
           "ERROR_MARK", "is_vector", "is_matrix", "as_shader_value", "varyings", "flat",
           "noperspective", "smooth", "Derivatives", "varyings_class", "QUALIFIERS"]

ERROR_MARK = "pyraster shader error: "  # marks our typing errors inside Numba's messages
SWIZZLE_SETS = ("xyzw", "rgba", "stpq")


class ShaderError(Exception):
    """A shader that cannot be compiled, or that does not follow the shader contract."""


# ----------------------------------------------------------------------------------------------
# The rules, shared by the Python and the Numba side: what an operation gives, or why it fails

def swizzle_indices(name: str, n: int) -> Optional[tuple[int, ...]]:
    """The component indices of swizzle ``name`` on a vecN; None when ``name`` does not look like
    a swizzle at all (another attribute); raises ShaderError for a mixed or out-of-range one."""
    if not (1 <= len(name) <= 4) or not name.isalpha() or not name.islower():
        return None
    sets = [s for s in SWIZZLE_SETS if name[0] in s]
    if not sets or not all(ch in "xyzwrgbastpq" for ch in name):
        return None
    (letters,) = sets
    if not all(ch in letters for ch in name):
        raise ShaderError(f"swizzle .{name} mixes letter sets; use letters of one of "
                          f"{', '.join(SWIZZLE_SETS)}")
    idx = tuple(letters.index(ch) for ch in name)
    if max(idx) >= n:
        raise ShaderError(f"swizzle .{name} reads component {letters[max(idx)]!r} of a vec{n}, which "
                          f"has only {letters[:n]}")
    return idx


_OPS = {operator.add: "+", operator.sub: "-", operator.mul: "*", operator.truediv: "/",
        operator.matmul: "@"}


def _kind_name(k: tuple) -> str:
    return {"s": "a number", "v": f"vec{k[1]}", "m": f"mat{k[1]}"}[k[0]]


def result_kind(op, ka: tuple, kb: tuple) -> tuple:
    """The kind of ``a op b`` from the operands' kinds (("s", 0): a number, ("v", n): vecN,
    ("m", n): matN); raises ShaderError when the operation is not defined."""
    sym = _OPS[op]
    what = f"{_kind_name(ka)} {sym} {_kind_name(kb)}"
    if op is operator.matmul:
        if ka[0] == "s" or kb[0] == "s":
            raise ShaderError(f"{what}: @ multiplies matrices and vectors; scale with *")
        if ka[1] != kb[1]:
            raise ShaderError(f"{what}: the sizes differ ({ka[1]} and {kb[1]})")
        if ka[0] == "v" and kb[0] == "v":
            return ("s", 0)  # numpy: the dot product
        return ("m", ka[1]) if ka[0] == kb[0] == "m" else ("v", ka[1])
    if ka[0] == "s":
        return kb
    if kb[0] == "s":
        return ka
    if ka[0] != kb[0]:
        hint = "; use @ for the matrix product" if op is operator.mul else ""
        raise ShaderError(f"{what} is not defined{hint}")
    if ka[1] != kb[1]:
        raise ShaderError(f"{what}: the sizes differ; convert one with vec{kb[1]}(...) or "
                          f"vec{ka[1]}(...)" if ka[0] == "v" else f"{what}: the sizes differ")
    return ka


def constructor_components(name: str, n: int, kinds: list[tuple]) -> list:
    """For ``vecN(*args)`` with args of ``kinds`` (("s", 0) or ("v", m)): the (argument,
    component or None) pair of each component; raises ShaderError when they do not make N."""
    if len(kinds) == 1 and kinds[0][0] == "s":
        return [(0, None)] * n
    refs = []
    for j, k in enumerate(kinds):
        if k[0] == "m":
            raise ShaderError(f"{name}(...) takes numbers and vectors, not a matrix")
        refs += [(j, None)] if k[0] == "s" else [(j, i) for i in range(k[1])]
    if len(kinds) == 1 and len(refs) > n:
        return refs[:n]  # vec3(v4): GLSL drops the rest
    if len(refs) != n:
        raise ShaderError(f"{name}(...) needs {n} components, got {len(refs)} from "
                          f"{', '.join(_kind_name(k) for k in kinds)}")
    return refs


def matrix_components(name: str, n: int, kinds: list[tuple]) -> list:
    """For ``matN(*args)``: per row, per column, (argument, row or None, column or None) or a
    constant float (identity fill); raises ShaderError otherwise."""
    if len(kinds) == 1 and kinds[0][0] == "s":  # GLSL: the diagonal
        return [[(0, None, None) if i == j else 0.0 for j in range(n)] for i in range(n)]
    if len(kinds) == 1 and kinds[0][0] == "m":  # GLSL: the upper-left block, identity beyond
        m = kinds[0][1]
        return [[(0, i, j) if i < m and j < m else float(i == j) for j in range(n)] for i in range(n)]
    if len(kinds) == n and all(k == ("v", n) for k in kinds):
        return [[(i, None, j) for j in range(n)] for i in range(n)]
    if len(kinds) == n * n and all(k[0] == "s" for k in kinds):
        return [[(i * n + j, None, None) for j in range(n)] for i in range(n)]
    raise ShaderError(f"{name}(...) takes one number (the diagonal), one matrix, {n} vec{n} rows or "
                      f"{n * n} numbers (row by row); got {', '.join(_kind_name(k) for k in kinds)}")


# ----------------------------------------------------------------------------------------------
# The Python classes (the reference semantics; also what a shader called from Python computes)

class _ShaderTypeMeta(type):
    """Metaclass of the vector and matrix classes, so that Numba types the classes themselves
    as their GLSL constructors (``typeof_impl`` below) rather than as namedtuple classes."""


def _py_kind(x) -> tuple:
    if isinstance(x, _Matrix):
        return ("m", len(x))
    if isinstance(x, _Vector):
        return ("v", len(x))
    if isinstance(x, (int, float)) and not isinstance(x, bool) or hasattr(x, "__float__"):
        if isinstance(x, tuple):
            raise ShaderError(f"expected a number or a vector, got the tuple {x!r}")
        return ("s", 0)
    raise ShaderError(f"expected a number, a vector or a matrix, got {type(x).__name__}")


def _py_arg_kind(x) -> tuple:
    """A constructor's argument: plain tuples (the old style) are taken as vectors, or as
    matrices when their elements are tuples."""
    if hasattr(x, "shape") and hasattr(x, "tolist") and len(x.shape) in (1, 2):  # a numpy array
        x = tuple(tuple(r) if isinstance(r, list) else r for r in x.tolist())
    if isinstance(x, tuple) and not isinstance(x, (_Vector, _Matrix)):
        if x and all(isinstance(r, tuple) for r in x):
            return ("m", len(x))
        return ("v", len(x))
    return _py_kind(x)


def _py_comps(x, k: tuple, n: int) -> list:
    return [x] * n if k[0] == "s" else list(x)


class _Vector:
    """Operators and swizzles of the vector classes (mixed in before the namedtuple base)."""
    __slots__ = ()

    def __getattr__(self, name: str):
        idx = swizzle_indices(name, len(self))
        if idx is None:
            raise AttributeError(f"vec{len(self)} has no attribute {name!r}")
        if len(idx) == 1:
            return self[idx[0]]
        return VECTORS[len(idx)](*(self[i] for i in idx))

    def __setattr__(self, name, value):
        raise AttributeError("vectors are read-only (as values in Python); build a new one instead")

    def __repr__(self) -> str:
        return f"vec{len(self)}({', '.join(repr(float(x)) for x in self)})"

    def __neg__(self):
        return type(self)(*(-x for x in self))

    def __pos__(self):
        return self


class _Matrix:
    """Operators of the matrix classes: rows are vectors, ``m[i]`` is row i (numpy's order)."""
    __slots__ = ()

    def __repr__(self) -> str:
        return f"mat{len(self)}({', '.join(repr(tuple(float(x) for x in r)) for r in self)})"

    def __neg__(self):
        return type(self)(*(-r for r in self))

    def __pos__(self):
        return self


def _py_binop(op, a, b):
    ka, kb = _py_kind(a), _py_kind(b)
    kr = result_kind(op, ka, kb)
    if op is operator.matmul:
        if ka[0] == "v" and kb[0] == "v":
            return _py_dot(a, b)
        if ka[0] == "m" and kb[0] == "v":
            return VECTORS[ka[1]](*(_py_dot(r, b) for r in a))
        cols = list(zip(*b))
        if ka[0] == "v":  # row vector times matrix
            return VECTORS[ka[1]](*(_py_dot(a, c) for c in cols))
        return MATRICES[ka[1]](*(VECTORS[ka[1]](*(_py_dot(r, c) for c in cols)) for r in a))
    if kr[0] == "m":
        n = kr[1]
        ra = [a] * n if ka[0] == "s" else list(a)
        rb = [b] * n if kb[0] == "s" else list(b)
        return MATRICES[n](*(_py_binop(op, x, y) for x, y in zip(ra, rb)))
    n = kr[1]
    return VECTORS[n](*(op(float(x), float(y)) for x, y in zip(_py_comps(a, ka, n), _py_comps(b, kb, n))))


def _py_dot(a, b) -> float:
    s = float(a[0]) * float(b[0])
    for x, y in zip(a[1:], b[1:]):
        s = s + float(x) * float(y)
    return s


def _add_py_operators(cls) -> None:
    for op, name in ((operator.add, "add"), (operator.sub, "sub"), (operator.mul, "mul"),
                     (operator.truediv, "truediv"), (operator.matmul, "matmul")):
        setattr(cls, f"__{name}__", lambda a, b, op=op: _py_binop(op, a, b))
        setattr(cls, f"__r{name}__", lambda a, b, op=op: _py_binop(op, b, a))


def _make_vector(n: int) -> type:
    base = collections.namedtuple(f"vec{n}", list("xyzw"[:n]))

    def __new__(cls, *args):
        kinds = [_py_arg_kind(a) for a in args]
        refs = constructor_components(f"vec{n}", n, kinds)
        return tuple.__new__(cls, [float(args[j] if i is None else args[j][i]) for j, i in refs])

    cls = _ShaderTypeMeta(f"vec{n}", (_Vector, base), {
        "__slots__": (), "__new__": __new__, "__module__": __name__, "__qualname__": f"vec{n}",
        "__doc__": (f"GLSL's ``vec{n}``: {n} floats ({', '.join('xyzw'[:n])}). ``vec{n}(...)`` takes "
                    f"numbers and vectors whose components add up to {n}, one number (repeated) or "
                    "one longer vector (truncated).")})
    _add_py_operators(cls)
    return cls


def _make_matrix(n: int) -> type:
    base = collections.namedtuple(f"mat{n}", [f"row{i}" for i in range(n)])

    def __new__(cls, *args):
        kinds = [_py_arg_kind(a) for a in args]
        plan = matrix_components(f"mat{n}", n, kinds)

        def get(p):
            if isinstance(p, float):
                return p
            j, r, c = p
            x = args[j]
            x = x if r is None else x[r]
            return float(x if c is None else x[c])
        return tuple.__new__(cls, [VECTORS[n](*(get(p) for p in row)) for row in plan])

    cls = _ShaderTypeMeta(f"mat{n}", (_Matrix, base), {
        "__slots__": (), "__new__": __new__, "__module__": __name__, "__qualname__": f"mat{n}",
        "__doc__": (f"GLSL's ``mat{n}``, as {n} vec{n} rows (``m[i]`` is row i, as numpy). "
                    f"``mat{n}(...)`` takes one number (the diagonal), one matrix (its upper-left "
                    f"block, identity beyond), {n} rows or {n * n} numbers row by row.")})
    _add_py_operators(cls)
    return cls


vec2, vec3, vec4 = (_make_vector(n) for n in (2, 3, 4))
mat2, mat3, mat4 = (_make_matrix(n) for n in (2, 3, 4))
VECTORS = {2: vec2, 3: vec3, 4: vec4}
MATRICES = {2: mat2, 3: mat3, 4: mat4}
_VEC_CLASSES = {c: n for n, c in VECTORS.items()}
_MAT_CLASSES = {c: n for n, c in MATRICES.items()}


def is_vector(x) -> bool:
    return isinstance(x, _Vector)


def is_matrix(x) -> bool:
    return isinstance(x, _Matrix)


def as_shader_value(v):
    """A uniform as shaders see it: a tuple of 2 to 4 numbers becomes a vector, a square tuple of
    2 to 4 rows a matrix, other tuples keep their shape with their rows as vectors."""
    if isinstance(v, (_Vector, _Matrix)) or not isinstance(v, tuple) or not v:
        return v
    # tuple.__new__ directly: the components are floats already (``inputs.as_uniform``), and
    # this runs on every draw for every uniform
    if all(isinstance(x, float) for x in v):
        return tuple.__new__(VECTORS[len(v)], v) if len(v) in VECTORS else v
    if all(isinstance(x, tuple) and x and all(isinstance(c, float) for c in x) for x in v):
        rows = tuple(as_shader_value(r) for r in v)
        if len(v) in MATRICES and all(len(r) == len(v) for r in v):
            return tuple.__new__(MATRICES[len(v)], rows)
        return rows
    return v


# ----------------------------------------------------------------------------------------------
# Named varyings and their interpolation qualifiers

# How a varying is interpolated, as GLSL's qualifiers: perspective-correct (``smooth``, the
# default), linearly in screen space (``noperspective``), or constant over the triangle at its
# provoking vertex (``flat``: the last vertex, as OpenGL's default, or the first).
QUALIFIERS = ("smooth", "noperspective", "flat_last", "flat_first")
_varyings_classes: dict[tuple, type] = {}


def varyings(**values):
    """The vertex shader's named outputs, GLSL's ``out`` variables: ``return pos_clip,
    pr.varyings(n_eye=n, uv=a.uv)``; the fragment shader reads ``v.n_eye``, ``v.uv``.

    Each value is a number or a vector; wrap one in ``flat(...)`` or ``noperspective(...)`` to
    change how it is interpolated (the default is perspective-correct, GLSL's ``smooth``). Only
    the varyings the fragment shader reads are stored and interpolated. Called from Python (to
    debug a shader) this returns a named tuple with those fields.
    """
    fields = tuple(values)
    cls = _varyings_classes.get(fields)
    if cls is None:
        bad = [f for f in fields if f.startswith("_")]
        if bad:
            raise ShaderError(f"varying names must not start with '_': {bad}")
        cls = _varyings_classes[fields] = collections.namedtuple("varyings", fields)
    return cls(**values)


def smooth(x):
    """GLSL's ``smooth`` (the default): perspective-correct interpolation. Only inside
    ``varyings(...)``; in Python it returns ``x``."""
    return x


def noperspective(x):
    """GLSL's ``noperspective``: interpolated linearly in screen space. Only inside
    ``varyings(...)``; in Python it returns ``x``."""
    return x


def flat(x, provoking: str = "last"):
    """GLSL's ``flat``: not interpolated; every fragment of a triangle gets the value of its
    provoking vertex, the last one (OpenGL's default) or, with ``provoking="first"``, the first
    (``glProvokingVertex(GL_FIRST_VERTEX_CONVENTION)``), also for the pieces of a clipped
    triangle. Only inside ``varyings(...)``; in Python it returns ``x``."""
    if provoking not in ("last", "first"):
        raise ShaderError(f"flat(..., provoking=) must be 'last' or 'first', got {provoking!r}")
    return x


def varyings_class(fields: tuple, qualifiers: tuple, name: str, module: str) -> type:
    """The class a compiled vertex shader builds its ``varyings(...)`` with (``analysis.py``
    rewrites the call), in the generated module ``module``; it carries the qualifiers."""
    cls = collections.namedtuple(name, fields, module=module)
    cls.pyraster_qualifiers = dict(zip(fields, qualifiers))
    return cls


Derivatives = collections.namedtuple("Derivatives", ["dx", "dy"])
Derivatives.__doc__ = ("A fragment shader's ``dv``: ``dv.dx`` and ``dv.dy`` are shaped like its "
                       "varyings (``dv.dx.uv``): their rates of change per pixel, GLSL's dFdx/dFdy.")


# ----------------------------------------------------------------------------------------------
# Numba typing

def nb_vector_type(n: int, dtype=types.float64):
    return types.NamedUniTuple(dtype, n, VECTORS[n])


def nb_matrix_type(n: int):
    return types.NamedUniTuple(nb_vector_type(n), n, MATRICES[n])


def nb_kind(t) -> Optional[tuple]:
    """("v", n) / ("m", n) for our types, ("s", 0) for a number, None for anything else."""
    if isinstance(t, types.NamedUniTuple):
        if t.instance_class in _VEC_CLASSES:
            return ("v", _VEC_CLASSES[t.instance_class])
        if t.instance_class in _MAT_CLASSES:
            return ("m", _MAT_CLASSES[t.instance_class])
        return None
    if isinstance(t, (types.Number, types.Boolean)):
        return ("s", 0)
    return None


def _nb_type_of_kind(k: tuple):
    return types.float64 if k[0] == "s" else (nb_vector_type(k[1]) if k[0] == "v" else nb_matrix_type(k[1]))


def typing_error(e: ShaderError) -> TypingError:
    return TypingError(ERROR_MARK + str(e))


class _BinopTemplate(AbstractTemplate):
    op = None

    def generic(self, args, kws):
        if kws or len(args) != 2:
            return None
        ka, kb = nb_kind(args[0]), nb_kind(args[1])
        ours = [k for k in (ka, kb) if k is not None and k[0] != "s"]
        if not ours:
            return None
        if ka is None or kb is None:
            other = args[1] if ka is not None else args[0]
            raise typing_error(ShaderError(
                f"{_kind_name(ours[0])} {_OPS[self.op]} {other}: convert the other operand with "
                f"vec{ours[0][1]}(...) (a plain tuple is not a vector)"))
        try:
            kr = result_kind(self.op, ka, kb)
        except ShaderError as e:
            raise typing_error(e) from None
        return signature(_nb_type_of_kind(kr), *args)


class _NegTemplate(AbstractTemplate):
    def generic(self, args, kws):
        if len(args) == 1 and not kws and nb_kind(args[0]) is not None and nb_kind(args[0])[0] != "s":
            return signature(args[0], *args)
        return None


def _register_typing() -> None:
    for op in _OPS:
        infer_global(op)(type(f"_Vec{op.__name__}", (_BinopTemplate,), {"key": op, "op": op}))
    infer_global(operator.neg)(type("_VecNeg", (_NegTemplate,), {"key": operator.neg}))
    infer_global(operator.pos)(type("_VecPos", (_NegTemplate,), {"key": operator.pos}))


@infer_getattr
class _SwizzleTemplate(AttributeTemplate):
    key = types.NamedUniTuple

    def generic_resolve(self, typ, attr):
        k = nb_kind(typ)
        if k is None or k[0] != "v" or attr in typ.fields:
            return None
        try:
            idx = swizzle_indices(attr, k[1])
        except ShaderError as e:
            raise typing_error(e) from None
        if idx is None:
            return None
        return typ.dtype if len(idx) == 1 else nb_vector_type(len(idx), typ.dtype)


def _plain_kind(t) -> Optional[tuple]:
    """A constructor argument's kind: our types', or a plain tuple of numbers taken as a vector
    and a plain tuple of such tuples as a matrix (the old style)."""
    k = nb_kind(t)
    if k is not None or not isinstance(t, types.BaseTuple) or len(t) == 0:
        return k
    if all(nb_kind(e) == ("s", 0) for e in t):
        return ("v", len(t))
    if all(_plain_kind(e) is not None and _plain_kind(e)[0] == "v" for e in t):
        return ("m", len(t))
    return None


class _CtorTemplate(AbstractTemplate):
    n = 0
    matrix = False

    def generic(self, args, kws):
        if kws:
            raise typing_error(ShaderError(f"{self.key.__name__}(...) takes no keyword arguments"))
        if len(args) == 1 and isinstance(args[0], types.StarArgTuple):
            args = tuple(args[0])
        kinds = []
        for a in args:
            k = _plain_kind(a)
            if k is None:
                raise typing_error(ShaderError(f"{self.key.__name__}(...) takes numbers and vectors, "
                                               f"got {a}"))
            kinds.append(k)
        try:
            if self.matrix:
                matrix_components(self.key.__name__, self.n, kinds)
            else:
                constructor_components(self.key.__name__, self.n, kinds)
        except ShaderError as e:
            raise typing_error(e) from None
        ret = nb_matrix_type(self.n) if self.matrix else nb_vector_type(self.n)
        return signature(ret, *args)


_CTOR_TYPES = {}
for _n in (2, 3, 4):
    for _cls, _m in ((VECTORS[_n], False), (MATRICES[_n], True)):
        _tmpl = type(f"_Ctor_{_cls.__name__}", (_CtorTemplate,), {"key": _cls, "n": _n, "matrix": _m})
        _CTOR_TYPES[_cls] = types.Function(_tmpl)


@typeof_impl.register(_ShaderTypeMeta)
def _typeof_class(val, c):
    return _CTOR_TYPES[val]


# ----------------------------------------------------------------------------------------------
# Numba lowering: straight-line LLVM on the components

def _elements(context, builder, t, v, n: int) -> list:
    """The float64 components of ``v`` (type ``t``): a number repeated ``n`` times, a vector's."""
    if nb_kind(t)[0] == "s":
        return [context.cast(builder, v, t, types.float64)] * n
    return [context.cast(builder, builder.extract_value(v, i), t.dtype, types.float64) for i in range(n)]


def _rows(context, builder, t, v, n: int) -> list:
    """Per row, the value and the type of a matrix's rows (a number's repeated)."""
    if nb_kind(t)[0] == "s":
        return [(v, t)] * n
    return [(builder.extract_value(v, i), t.dtype) for i in range(n)]


_FOPS = {operator.add: "fadd", operator.sub: "fsub", operator.mul: "fmul", operator.truediv: "fdiv"}


def _dot(builder, xs: list, ys: list):
    s = builder.fmul(xs[0], ys[0])
    for x, y in zip(xs[1:], ys[1:]):
        s = builder.fadd(s, builder.fmul(x, y))  # left to right, as the tuple helpers sum
    return s


def _lower_componentwise(context, builder, op, ta, a, tb, b, tr):
    kr = nb_kind(tr)
    if kr[0] == "m":
        ra, rb = _rows(context, builder, ta, a, kr[1]), _rows(context, builder, tb, b, kr[1])
        rows = [_lower_componentwise(context, builder, op, x[1], x[0], y[1], y[0], tr.dtype)
                for x, y in zip(ra, rb)]
        return context.make_tuple(builder, tr, rows)
    n = kr[1]
    f = getattr(builder, _FOPS[op])
    xs, ys = _elements(context, builder, ta, a, n), _elements(context, builder, tb, b, n)
    return context.make_tuple(builder, tr, [f(x, y) for x, y in zip(xs, ys)])


def _lower_matmul(context, builder, ta, a, tb, b, tr):
    ka, kb = nb_kind(ta), nb_kind(tb)
    n = ka[1]
    if ka[0] == "m":
        arows = [_elements(context, builder, ta.dtype, builder.extract_value(a, i), n) for i in range(n)]
    if kb[0] == "m":
        brows = [_elements(context, builder, tb.dtype, builder.extract_value(b, i), n) for i in range(n)]
        bcols = [[brows[k][j] for k in range(n)] for j in range(n)]
    if ka[0] == "v" and kb[0] == "v":
        return _dot(builder, _elements(context, builder, ta, a, n), _elements(context, builder, tb, b, n))
    if ka[0] == "m" and kb[0] == "v":
        bv = _elements(context, builder, tb, b, n)
        return context.make_tuple(builder, tr, [_dot(builder, r, bv) for r in arows])
    if ka[0] == "v":
        av = _elements(context, builder, ta, a, n)
        return context.make_tuple(builder, tr, [_dot(builder, av, c) for c in bcols])
    rows = [context.make_tuple(builder, tr.dtype, [_dot(builder, r, c) for c in bcols]) for r in arows]
    return context.make_tuple(builder, tr, rows)


def _register_lowering() -> None:
    def binop(op):
        def impl(context, builder, sig, args):
            (ta, tb), (a, b) = sig.args, args
            if op is operator.matmul:
                return _lower_matmul(context, builder, ta, a, tb, b, sig.return_type)
            return _lower_componentwise(context, builder, op, ta, a, tb, b, sig.return_type)
        return impl

    ours = (types.NamedUniTuple,)
    for op in _OPS:
        for sig in ((types.NamedUniTuple, types.NamedUniTuple), (types.Number, types.NamedUniTuple),
                    (types.NamedUniTuple, types.Number), (types.Boolean, types.NamedUniTuple),
                    (types.NamedUniTuple, types.Boolean)):
            lower_builtin(op, *sig)(binop(op))

    def neg(context, builder, sig, args):
        t, (v,) = sig.args[0], args
        if nb_kind(t)[0] == "m":
            rows = [neg(context, builder, signature(t.dtype, t.dtype), (builder.extract_value(v, i),))
                    for i in range(len(t))]
            return context.make_tuple(builder, t, rows)
        comps = [builder.extract_value(v, i) for i in range(len(t))]
        return context.make_tuple(builder, t, [builder.fneg(x) for x in comps])

    lower_builtin(operator.neg, *ours)(neg)
    lower_builtin(operator.pos, *ours)(lambda context, builder, sig, args: args[0])

    def swizzle(context, builder, typ, value, attr):
        k = nb_kind(typ)
        if k is None or k[0] != "v":  # a user's named tuple with this field name
            return builder.extract_value(value, typ.fields.index(attr))
        idx = swizzle_indices(attr, k[1])
        comps = [builder.extract_value(value, i) for i in idx]
        if len(idx) == 1:
            return comps[0]
        return context.make_tuple(builder, nb_vector_type(len(idx), typ.dtype), comps)

    names = set()
    for letters in SWIZZLE_SETS:
        for m in range(1, 5):
            names.update("".join(p) for p in itertools.product(letters, repeat=m))
    for name in sorted(names - set("xyzw")):
        lower_getattr(types.NamedUniTuple, name)(
            lambda context, builder, typ, value, attr=name: swizzle(context, builder, typ, value, attr))


# A runtime-indexed small homogeneous tuple (an array of struct uniforms read as ``u.lights[i]``, a
# vector's ``v[i]``): Numba lowers ``t[i]`` as a switch whose default block raises IndexError, and
# that branchy read kept the Phong set's per-pixel light loop 5.5% slower on ``lighting.lights[i]``
# than on the numpy arrays of the tuple-style shaders (in-process A/B, one thread). Here the same
# range check raises the same IndexError, and the element is a chain of selects on the index:
# branch-free, which LLVM keeps in registers. Longer tuples keep Numba's switch (a select chain
# is linear in the length).
SELECT_GETITEM_MAX = 8


def _getitem_select(fallback):
    def impl(context, builder, sig, args):
        tupty, ity = sig.args
        tup, idx = args
        if not 0 < tupty.count <= SELECT_GETITEM_MAX:
            return fallback(context, builder, sig, args)
        idx = context.cast(builder, idx, ity, types.intp)
        n = context.get_constant(types.intp, tupty.count)
        if ity.signed:  # negative indices count from the end, as Python's
            neg = builder.icmp_signed("<", idx, context.get_constant(types.intp, 0))
            idx = builder.select(neg, builder.add(idx, n), idx)
        with builder.if_then(builder.icmp_unsigned(">=", idx, n), likely=False):
            context.call_conv.return_user_exc(builder, IndexError, ("tuple index out of range",))
        res = builder.extract_value(tup, tupty.count - 1)
        for i in range(tupty.count - 2, -1, -1):
            hit = builder.icmp_unsigned("==", idx, context.get_constant(types.intp, i))
            res = builder.select(hit, builder.extract_value(tup, i), res)
        return impl_ret_borrowed(context, builder, sig.return_type, res)
    impl.pyraster_select_getitem = True
    return impl


def _register_tuple_getitem() -> None:
    """Put ``_getitem_select`` in place of Numba's ``getitem_unituple`` (tuples and named tuples,
    signed and unsigned indices): in the registry the CPU target loads, and in its context when
    it is loaded already (Numba offers no way to override a lowering of the same signature)."""
    from numba.core.imputils import builtin_registry
    from numba.core.registry import cpu_target
    from numba.cpython import tupleobj

    base = tupleobj.getitem_unituple
    ours = _getitem_select(base)
    keys = {(t, i) for t in (types.UniTuple, types.NamedUniTuple) for i in (types.intp, types.uintp)}
    fns = builtin_registry.functions
    for k, (impl, func, argtys) in enumerate(fns):
        if func is operator.getitem and impl is base and tuple(argtys) in keys:
            fns[k] = (ours, func, argtys)
    ctx = cpu_target.__dict__.get("_toplevel_target_context")  # only if created: no start-up cost
    if ctx is not None and operator.getitem in ctx._defns:
        sel = ctx._defns[operator.getitem]
        sel.versions[:] = [(a, ours if v is base else v) for a, v in sel.versions]
        sel._cache.clear()


def _register_constructors() -> None:
    def ctor(n: int, matrix: bool):
        def impl(context, builder, sig, args):
            argtys = list(sig.args)
            if len(argtys) == 1 and isinstance(argtys[0], types.StarArgTuple):
                tup = args[0]
                argtys = list(argtys[0])
                args = [builder.extract_value(tup, i) for i in range(len(argtys))]
            kinds = [_plain_kind(t) for t in argtys]

            def comp(j, i):
                t, v = argtys[j], args[j]
                if i is None:
                    return context.cast(builder, v, t, types.float64)
                return context.cast(builder, builder.extract_value(v, i), t[i], types.float64)

            vt = nb_vector_type(n)
            if not matrix:
                refs = constructor_components(f"vec{n}", n, kinds)
                return context.make_tuple(builder, sig.return_type, [comp(j, i) for j, i in refs])
            rows = []
            for row in matrix_components(f"mat{n}", n, kinds):
                vals = []
                for p in row:
                    if isinstance(p, float):
                        vals.append(ir.Constant(ir.DoubleType(), p))
                        continue
                    j, r, c = p
                    if r is None:
                        vals.append(comp(j, c))
                    else:
                        rt = argtys[j][r]
                        rv = builder.extract_value(args[j], r)
                        vals.append(context.cast(builder, builder.extract_value(rv, c), rt[c],
                                                 types.float64))
                rows.append(context.make_tuple(builder, vt, vals))
            return context.make_tuple(builder, sig.return_type, rows)
        return impl

    for n in (2, 3, 4):
        lower_builtin(VECTORS[n], types.VarArg(types.Any))(ctor(n, False))
        lower_builtin(MATRICES[n], types.VarArg(types.Any))(ctor(n, True))


def _unify(self, typingctx, other):
    """A vector and a plain tuple of as many numbers unify as the vector: old-style code that
    assigns ``(0.0, 0.0, 1.0)`` in one branch and a vector in the other keeps compiling. Numba's
    named tuples have no ``unify`` of their own, so other named tuples are unaffected."""
    k = nb_kind(self)
    if (k is not None and k[0] == "v" and isinstance(other, (types.UniTuple, types.Tuple))
            and not isinstance(other, types.BaseNamedTuple) and len(other) == k[1]
            and all(isinstance(e, (types.Number, types.Boolean)) for e in other)):
        return nb_vector_type(k[1])
    if k is not None and k[0] == "v" and nb_kind(other) == k and other != self:
        return nb_vector_type(k[1])  # float32 and float64 components
    return None


def _register_unification() -> None:
    assert "unify" not in types.NamedUniTuple.__dict__
    types.NamedUniTuple.unify = _unify

    def cast(context, builder, fromty, toty, val):
        comps = [context.cast(builder, builder.extract_value(val, i), fromty[i], toty.dtype)
                 for i in range(len(toty))]
        return context.make_tuple(builder, toty, comps)

    for src in (types.UniTuple, types.Tuple, types.NamedUniTuple):
        lower_cast(src, types.NamedUniTuple)(cast)


_register_typing()
_register_lowering()
_register_constructors()
_register_unification()
_register_tuple_getitem()
