"""Shader typing (Numba): the shaders typed on a draw's input types, and what that tells the kernels.

Stage: none at draw time; the second step of shader compilation, after ``analysis.py``. The copied
shaders are executed into the generated module's namespace and compiled by Numba: the vertex
shader on the attribute and uniform types, to learn the structure of its varyings; the fragment
shader on those, to learn its outputs (checked against the formats of the attachments they go
to) and whether it can discard (it returns ``None``). The result is a ``ShaderInfo``, all that
code generation (``codegen.py``) needs of the shaders. Errors are ``ShaderError`` naming the
user's function and line, with Numba's message cut to the lines about the user's code.

The varyings' *structure* (``Struct``): None for a number, else a ``Node``, the list of the
children's structures of a tuple with the class it is built with (a vector class, the named
varyings' class, or None for a plain tuple); the vertex kernel stores its leaves as flat floats
(``stored_varyings``, each with its interpolation qualifier) and the tile kernel rebuilds it from
interpolated floats (``varying_expr``).

Uniforms and attributes reach the shaders as the shading language's types (``vectors.py``):
``as_uniform`` converts a draw's uniforms (numbers, vectors, matrices, dataclass or NamedTuple
structs and lists of them).
"""
from __future__ import annotations

import ast
import collections
import dataclasses
import linecache
import re
from typing import Any, Optional

import numba
from numba import types as nbtypes

from . import glsl, vectors
from .analysis import (
    BARY_INPUTS,
    Func,
    Item,
    Line,
    ShaderError,
    attribute_uses,
    function_ast,
    params,
    pyfunc,
    shader_inputs,
    source_for,
    subscript_uses,
    where,
)
from .vectors import ERROR_MARK, VECTORS, Derivatives, as_shader_value

__all__ = ["ShaderInfo", "Struct", "Node", "type_program", "clean_numba_message", "leaf_paths",
           "varying_expr", "zeros_expr", "build_tuple", "class_name", "as_uniform", "shader_error_text",
           "FS_INPUT_TYPES", "shade_argtypes", "COPY_OPTIONS",
           "attribute_values", "vshade_argtypes"]

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
# Lines of Numba's messages about its own machinery rather than the user's code.
_NOISE = ("During:", "Failed in nopython mode", "There are ", "- Of which", "Overload in function",
          "With argument(s)", "Rejected as the implementation", "raised from", "Overload of function")


def clean_numba_message(msg: str) -> str:
    msg = _ANSI.sub("", msg)
    keep = []
    for line in msg.splitlines():
        s = line.strip()
        if not s or s.startswith(_NOISE):
            continue
        if "site-packages/numba" in s or "numba/core" in s:
            continue
        keep.append(line.rstrip())
    return "\n".join(keep[:30])


class Node(list):
    """A tuple in the varyings' structure: its children's structures, and ``cls``, the class it
    is built with (a vector class or the named varyings' class; None for a plain tuple)."""

    def __init__(self, children, cls=None) -> None:
        super().__init__(children)
        self.cls = cls

    @property
    def names(self) -> Optional[tuple[str, ...]]:
        """The fields of named varyings (``pr.varyings``), else None."""
        return tuple(self.cls._fields) if hasattr(self.cls, "pyraster_qualifiers") else None

    def qualifier(self, g: int) -> str:
        """The interpolation qualifier of group ``g`` (``vectors.QUALIFIERS``)."""
        quals = getattr(self.cls, "pyraster_qualifiers", None)
        return quals[self.cls._fields[g]] if quals else "smooth"


POINT_SIZE = "gl_PointSize"  # the varying that sizes points (GLSL's output of that name)

# A varying structure: None for a scalar, or a Node for a tuple.
Struct = Any


def class_name(cls) -> str:
    """The generated module's name of a varyings structure's class."""
    for n, v in VECTORS.items():
        if cls is v:
            return f"_PrVec{n}"
    return cls.__name__  # the named varyings' class, defined in the module (analysis.py)


@dataclasses.dataclass(frozen=True)
class ShaderInfo:
    """What typing learned about a program's shaders: all that code generation needs of them."""
    pos_only: bool  # the vertex shader returns a position alone, no varyings
    vstruct: Struct  # the varyings' structure (None: one number)
    used_groups: frozenset[int]  # the varying groups the fragment shader reads (stored, interpolated)
    fs_inputs: tuple[str, ...]  # the fragment shader's built-in inputs, in order (analysis.FS_INPUTS)
    fs_outs: tuple  # per fragment shader output: its length, None for a number (-1: neither)
    can_discard: bool  # the fragment shader may return None
    varyings_type: str  # the Numba type the fragment shader's varyings have
    vs_inputs: tuple[str, ...] = ()  # the vertex shader's built-in inputs ("vertex_id")
    # The uniforms the fragment shader is given (``_PrFsUniforms``): those it reads by name, when
    # it reads them only so and not all; None: all of them (``_PrUniforms``).
    fs_uniforms: Optional[tuple[str, ...]] = None
    fs_samples: bool = False  # the fragment shader calls a texture sampler itself (``_samples``)

    def stored_varyings(self) -> list[str]:
        """The expressions, over the vertex shader's varyings ``vv``, of the floats stored per
        vertex (and interpolated), in column order: the leaves of the groups the fragment shader
        reads."""
        if self.pos_only:
            return []
        if self.vstruct is None:
            return ["vv"] if 0 in self.used_groups else []
        return [p for g in sorted(self.used_groups) for p in leaf_paths(self.vstruct[g], f"vv[{g}]")]

    def stored_qualifiers(self) -> list[str]:
        """The interpolation qualifier of each stored float, as ``stored_varyings``."""
        if self.pos_only or self.vstruct is None:
            return ["smooth"] * self.nvar
        return [self.vstruct.qualifier(g) for g in sorted(self.used_groups)
                for _ in leaf_paths(self.vstruct[g], "")]

    @property
    def class_names(self) -> frozenset[str]:
        """The classes the kernels build the varyings with (globals of the module)."""
        out = set()

        def walk(s):
            if isinstance(s, Node):
                if s.cls is not None:
                    out.add(class_name(s.cls))
                for c in s:
                    walk(c)
        if not self.pos_only:
            walk(self.vstruct)
        return frozenset(out)

    @property
    def needs_parent(self) -> bool:
        """Whether the tile kernel reads the user's triangle of each (flat varyings, built-ins)."""
        return (any(q.startswith("flat") for q in self.stored_qualifiers())
                or bool(({"front_facing", "primitive_id"} | BARY_INPUTS) & set(self.fs_inputs)))

    @property
    def nvar(self) -> int:
        """Stored varying floats per vertex."""
        return len(self.stored_varyings())

    @property
    def point_size_column(self) -> Optional[int]:
        """The stored column of the vertex shader's ``gl_PointSize`` varying, if it writes one."""
        names = self.vstruct.names if isinstance(self.vstruct, Node) and not self.pos_only else None
        if not names or POINT_SIZE not in names:
            return None
        g = names.index(POINT_SIZE)
        return sum(len(leaf_paths(self.vstruct[h], "")) for h in sorted(self.used_groups) if h < g)


def _struct_of(t, what: str) -> Struct:
    if isinstance(t, (nbtypes.Number, nbtypes.Boolean)):
        return None
    if isinstance(t, nbtypes.BaseTuple):
        cls = getattr(t, "instance_class", None)
        keep = cls in VECTORS.values() or hasattr(cls, "pyraster_qualifiers")
        return Node([_struct_of(e, what) for e in t], cls if keep else None)
    raise ShaderError(f"{what} must be numbers or (nested) tuples of numbers, got {t}")


def _float_type(s: Struct):
    if s is None:
        return nbtypes.float64
    if s.cls is not None:
        return nbtypes.BaseTuple.from_types([_float_type(c) for c in s], s.cls)
    if len(s) and all(c is None for c in s):
        return nbtypes.UniTuple(nbtypes.float64, len(s))
    return nbtypes.Tuple([_float_type(c) for c in s])


def _is_vec_of(t, n: int) -> bool:
    return (isinstance(t, nbtypes.BaseTuple) and len(t) == n
            and all(isinstance(e, (nbtypes.Number, nbtypes.Boolean)) for e in t))


def leaf_paths(s: Struct, base: str) -> list[str]:
    """Expressions of the leaves of structure ``s`` held in ``base``, in order."""
    if s is None:
        return [base]
    out = []
    for j, c in enumerate(s):
        out += leaf_paths(c, f"{base}[{j}]")
    return out


def varying_expr(s: Struct, names: list[str]) -> str:
    """Rebuild the structure from flat interpolated names (consumed in order)."""
    if s is None:
        return names.pop(0)
    return build_tuple(s, [varying_expr(c, names) for c in s])


def zeros_expr(s: Struct) -> str:
    if s is None:
        return "0.0"
    return build_tuple(s, [zeros_expr(c) for c in s])


def build_tuple(s: Node, parts: list[str]) -> str:
    """The expression building tuple node ``s`` from its parts' expressions."""
    if s.cls is not None:
        return f"{class_name(s.cls)}({', '.join(parts)})"
    return "(" + "".join(p + ", " for p in parts) + ")"


# The shader copies are called only from compiled code (the kernels, ``_pr_shade``): Python and
# C wrappers of theirs would be compiled for nothing (a third of a fragment shader's compile here).
# The generated modules' ``_PR_COPY`` is the same (codegen.HEADER).
COPY_OPTIONS = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True}


def _exec_copies(items: list[Item], ns: dict) -> dict:
    """Execute the copied shaders into ``ns`` (the generated module's namespace, so that Numba's
    cache can find their globals again) with their real file names and line numbers, so typing
    errors point at the user's code. Returns the function dispatchers by name."""
    out = {}
    for it in items:
        if isinstance(it, Line):
            exec(it.code, ns)  # noqa: S102 - imports and literals we wrote
        else:
            assert isinstance(it, Func)
            exec(compile(ast.Module(body=[it.fdef], type_ignores=[]), it.filename, "exec"), ns)  # noqa: S102
            ns[it.name] = out[it.name] = numba.njit(ns[it.py_name], error_model="numpy", **COPY_OPTIONS)
    return out


def _type_function(f, disp, argtypes: tuple, stage: str):
    """Compile ``disp`` (the copy of user function ``f``) on ``argtypes``; return its Numba return
    type, or raise ShaderError. The generated kernels then call this same dispatcher, so nothing
    compiles twice."""
    try:
        disp.compile(argtypes)
        sig = [s for s in disp.nopython_signatures if tuple(s.args) == tuple(argtypes)]
        return (sig[0] if sig else disp.nopython_signatures[-1]).return_type
    except numba.core.errors.NumbaError as e:
        pf = pyfunc(f)
        text = shader_error_text(str(e))
        if text is not None:
            raise ShaderError(f"{text} (in the {stage} shader {pf.__qualname__!r})") from None
        raise ShaderError(
            f"{stage} shader {pf.__qualname__!r} ({where(f)}) does not compile:\n"
            f"{clean_numba_message(str(e))}") from None


_AT_LINE = re.compile(r" at (\S+?) \((\d+)\)")


def shader_error_text(msg: str) -> Optional[str]:
    """"file:line: what is wrong", one line, from a Numba error raised by the shading language's
    rules (``vectors.ERROR_MARK``); None for other errors."""
    msg = _ANSI.sub("", msg)
    i = msg.find(ERROR_MARK)
    if i < 0:
        return None
    text = msg[i + len(ERROR_MARK):].splitlines()[0].strip()
    at = _AT_LINE.search(msg, i)
    if not at:
        return text
    src = linecache.getline(at.group(1), int(at.group(2))).strip()
    return f"{at.group(1)}:{at.group(2)}: {text}" + (f" in `{src}`" if src else "")


def as_uniform(name: str, value: Any, leaf) -> Any:
    """A uniform as shaders see it: ``leaf(name, value)`` (the stages' conversion of numbers and
    arrays) for plain values, then vectors and matrices (``vectors.as_shader_value``); a
    dataclass or NamedTuple instance becomes a struct (a named tuple of its converted fields,
    ``u.material.kd``), a list of equal-typed instances an array of structs (``u.lights[i]``)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = [f.name for f in dataclasses.fields(value)]
        return _struct(name, type(value), fields, [getattr(value, f) for f in fields], leaf)
    if isinstance(value, tuple) and hasattr(value, "_fields") and not isinstance(
            value, (vectors.vec2, vectors.vec3, vectors.vec4, vectors.mat2, vectors.mat3, vectors.mat4)):
        return _struct(name, type(value), list(value._fields), list(value), leaf)
    if isinstance(value, (list, tuple)) and not hasattr(value, "_fields") and value and all(
            (dataclasses.is_dataclass(x) and not isinstance(x, type)) or hasattr(x, "_fields")
            for x in value):
        items = tuple(as_uniform(f"{name}[{i}]", x, leaf) for i, x in enumerate(value))
        if len({_layout(x) for x in items}) != 1:
            raise TypeError(f"uniform {name!r}: an array of structs needs instances of one type with "
                            f"fields of the same types; got {sorted({type(x).__name__ for x in value})}")
        return items
    return as_shader_value(leaf(name, value))


def _layout(x):
    """What decides a converted uniform's Numba type, cheaply (numba.typeof costs ~10 us per
    node, on every draw): classes, nesting and the Python types of the leaves."""
    if isinstance(x, tuple):
        return (type(x),) + tuple(_layout(e) for e in x)
    return x.dtype.str + str(x.ndim) if hasattr(x, "dtype") else type(x)


_struct_classes: dict[tuple, type] = {}
_STRUCT_PREFIX = "_PrStruct_"


def _struct_class(key: tuple[str, str, str, tuple[str, ...]]) -> type:
    """The namedtuple class of a struct uniform type, ``key`` = (its class's module, qualname,
    name, fields): one per key in a process (numba.typeof caches on it), named so that pickle
    finds it by reference in any process (module ``__getattr__`` below).

    The kernels' signatures hold these classes (Numba's ``NamedTuple`` types compare by class),
    and Numba's cache index pickles the signatures. A class pickle cannot find by name is
    pickled by value and unpickled as a new class, unequal to this process's: every cached
    kernel that takes a struct uniform (the default scene's ``lighting``) missed, was compiled
    again on every run and appended one more entry to its index."""
    nt = _struct_classes.get(key)
    if nt is None:
        mod, qual, name, fields = key
        nt = collections.namedtuple(name, fields, module=__name__)
        nt.__qualname__ = _STRUCT_PREFIX + "\0".join([mod, qual, name, *fields]).encode().hex()
        _struct_classes[key] = nt
    return nt


def __getattr__(attr: str):
    """``_PrStruct_<hex>``: the struct class that name encodes (made now if this process has not
    met its struct yet), as unpickling a cached kernel's signature asks for it."""
    if attr.startswith(_STRUCT_PREFIX):
        try:
            mod, qual, name, *fields = bytes.fromhex(attr[len(_STRUCT_PREFIX):]).decode().split("\0")
        except ValueError:
            raise AttributeError(attr) from None
        return _struct_class((mod, qual, name, tuple(fields)))
    raise AttributeError(f"module {__name__!r} has no attribute {attr!r}")


def _struct(name: str, cls: type, fields: list[str], values: list, leaf):
    bad = [f for f in fields if f.startswith("_")]
    if bad:
        raise TypeError(f"uniform {name!r}: struct fields must not start with '_': {bad}")
    nt = _struct_class((cls.__module__, cls.__qualname__, cls.__name__, tuple(fields)))
    return nt(*(as_uniform(f"{name}.{f}", v, leaf) for f, v in zip(fields, values)))


def _check_shape(fs, fdef, fret, base, names) -> tuple[list, list]:
    """(the type of each fragment shader output, its length: None for a number, -1 for
    neither a number nor a tuple of numbers); raises ShaderError naming the shader otherwise."""
    shader = f"fragment shader {fdef.name!r} ({where(fs)})"
    if len(names) == 1:
        elems = [base]
    elif isinstance(base, nbtypes.BaseTuple) and len(base) == len(names):
        elems = list(base)
    else:
        raise ShaderError(f"{shader} declares the outputs {names}, so it must return a tuple of "
                          f"{len(names)} values (or None to discard); it returns {fret}")
    outs = []
    for t in elems:
        if isinstance(t, (nbtypes.Number, nbtypes.Boolean)):
            outs.append(None)
        elif isinstance(t, nbtypes.BaseTuple) and all(isinstance(e, (nbtypes.Number, nbtypes.Boolean))
                                                      for e in t):
            outs.append(len(t))
        else:
            outs.append(-1)  # refused below if written
    if len(names) == 1 and outs[0] is None and isinstance(fret, nbtypes.Optional):
        # Numba can take an optional result apart only by unpacking a tuple
        raise ShaderError(f"{shader} can discard, so it must return its one number as a 1-tuple, "
                          f"(value,), or None; it returns {fret}")
    return elems, outs


def check_outputs(fs, fdef, fret, base, outputs) -> list:
    """Per fragment shader output, its length (None for a scalar), checked against the formats
    of the attachments it is written to (``outputs``, as ``State.outputs``); raises ShaderError
    naming the shader otherwise."""
    from ..targets.framebuffer import ATTACHMENT_FORMATS

    names = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))
    shader = f"fragment shader {fdef.name!r} ({where(fs)})"
    elems, outs = _check_shape(fs, fdef, fret, base, names)
    for name, slot, fmt in outputs:
        if slot < 0:
            continue
        t, n = elems[slot], outs[slot]
        what = f"{shader}: output {names[slot]!r}"
        if name == "color" or fmt == "rgba8":
            if n not in (3, 4) and len(names) == 1:
                raise ShaderError(f"{shader} must return an RGBA (or RGB) tuple of numbers, or None to "
                                  f"discard; it returns {fret}")
            if n not in (3, 4):
                raise ShaderError(f"{what} goes to a colour attachment ({fmt}) and must be an RGBA or "
                                  f"RGB tuple of numbers; it is {t}")
            continue
        ch = ATTACHMENT_FORMATS[fmt][1]
        if n not in ((None, 1) if ch == 1 else (ch,)):
            raise ShaderError(f"{what} goes to a {fmt} attachment and must be "
                              + ("a number" if ch == 1 else f"a tuple of {ch} numbers") + f"; it is {t}")
        if fmt == "r32i":
            leaves = [t] if n is None else list(t)
            if not all(isinstance(e, nbtypes.Integer) for e in leaves):
                raise ShaderError(f"{what} goes to an r32i attachment and must be an integer (ids are "
                                  f"never converted from floats); it is {t}")
    return outs


_VEC3 = vectors.nb_vector_type(3)
_VEC3_DERIVATIVES = nbtypes.BaseTuple.from_types([_VEC3, _VEC3], Derivatives)
# The Numba types of the fragment shader's built-in inputs (analysis.FS_INPUTS) as the tile kernel
# passes them; "derivatives" (shaped like the varyings) is type_program's.
FS_INPUT_TYPES = {"frag_coord": vectors.nb_vector_type(4), "front_facing": nbtypes.boolean,
                  "primitive_id": nbtypes.int64, "point_coord": vectors.nb_vector_type(2),
                  "bary": _VEC3, "bary_noperspective": _VEC3, "bary_derivatives": _VEC3_DERIVATIVES,
                  "bary_noperspective_derivatives": _VEC3_DERIVATIVES}


def shade_argtypes(ut_type, floats: list[str], fs_inputs) -> tuple:
    """The argument types of a program's ``_pr_shade`` (``codegen.shading_function``) as the
    quick tier's kernel passes them: the uniforms' plain tuple, the interpolated floats (of the
    types ``floats`` names, ``codegen.interpolated_types``; float64 derivatives in the place of
    ``dv``), and the other built-in inputs."""
    out = [ut_type, nbtypes.Tuple([getattr(nbtypes, t) for t in floats])]
    for x in fs_inputs:
        if x == "derivatives":
            out += [nbtypes.Tuple([nbtypes.float64] * len(floats))] * 2
        else:
            out.append(FS_INPUT_TYPES[x])
    return tuple(out)


def attribute_values(widths) -> tuple:
    """Placeholder values of attributes of these widths, as the vertex kernel builds them
    (0: a number, 2..4: a vector, else a tuple): their Numba type is the kernel's."""
    return tuple(0.0 if w == 0 else (VECTORS[w](*(0.0,) * w) if w in VECTORS else (0.0,) * w) for w in widths)


def vshade_argtypes(ut_type, widths, n_inputs: int) -> tuple:
    """The argument types of a program's ``_pr_vshade`` (``codegen.vertex_shading_function``) as
    the quick vertex kernel passes them: the uniforms' plain tuple, the attributes' values (of
    ``widths``, ``attribute_values``) and ``n_inputs`` built-in inputs (int64)."""
    return (ut_type, numba.typeof(attribute_values(widths))) + (nbtypes.int64,) * n_inputs


def _vertex_interface(vs, vdisp, atype, utype, vs_inputs) -> tuple[bool, Struct]:
    """(whether the vertex shader returns a position alone, its varyings' structure)."""
    vret = _type_function(vs, vdisp, (atype, utype) + (nbtypes.int64,) * len(vs_inputs), "vertex")
    if _is_vec_of(vret, 4):
        return True, []
    if isinstance(vret, nbtypes.BaseTuple) and len(vret) == 2 and _is_vec_of(vret[0], 4):
        return False, _struct_of(vret[1], "varyings")
    raise ShaderError(f"vertex shader {pyfunc(vs).__qualname__!r} ({where(vs)}) must return a "
                      f"clip-space position (x, y, z, w), or (position, varyings); it returns {vret}")


# The vertex shaders typed in this process: (pos_only, varyings' structure) by (the vertex
# shader's copied source, the input types). A fragment shader edit then types only the fragment
# shader: typing (and compiling) the vertex shader's copy again took 0.4-0.5 s of each edit here.
_interfaces: dict[tuple, tuple[bool, Struct]] = {}


def _own_classes(s: Struct, ns: dict) -> Struct:
    """``s`` with its named varyings' classes replaced by those of the module ``ns`` (the same
    names: ``analysis.py`` names each by its fields and qualifiers), whose kernel builds them."""
    if not isinstance(s, Node):
        return s
    cls = s.cls
    if cls is not None and hasattr(cls, "pyraster_qualifiers"):
        cls = ns[cls.__name__]
    return Node([_own_classes(c, ns) for c in s], cls)


def type_program(vs, fs, items: list[Item], attr_spec, uniform_values: dict, outputs, modname: str,
                 ns: dict) -> tuple[ShaderInfo, dict]:
    """Type both shaders (their copies ``items`` executed into ``ns``, the namespace of module
    ``modname``) on the attributes ``attr_spec`` ((name, width) pairs) and the uniforms; returns
    the ShaderInfo and the objects the module should reuse (its ``_PR_PRESET``: the dispatchers
    and the namedtuple classes typed here)."""
    # The classes belong to the generated module (Numba's cache pickles them by module and name).
    AT = collections.namedtuple("_PrAttributes", [n for n, _ in attr_spec], module=modname)
    UT = collections.namedtuple("_PrUniforms", sorted(uniform_values), module=modname)
    atype = numba.typeof(AT(*attribute_values([w for _, w in attr_spec])))
    utype = numba.typeof(UT(**{k: as_shader_value(v) for k, v in uniform_values.items()}))
    disps = _exec_copies(items, ns)
    vs_inputs = shader_inputs(function_ast(vs), "vs", where(vs))
    vkey = (source_for(vs, "vs").text, tuple(attr_spec), tuple(sorted(uniform_values)), str(utype), vs_inputs)
    known = _interfaces.get(vkey)
    if known is None:
        known = _interfaces[vkey] = _vertex_interface(vs, disps["_pr_vs"], atype, utype, vs_inputs)
    pos_only, vstruct = known[0], _own_classes(known[1], ns)
    fdef = function_ast(fs)
    fparams = params(fdef)
    fs_inputs = shader_inputs(fdef, "fs", where(fs))
    used_groups = set() if pos_only else _used_groups(fs, fdef, fparams[0], vstruct)
    used_groups |= _point_size_group(vs, vstruct) if not pos_only else set()
    if "derivatives" in fs_inputs and not pos_only:  # the varyings read through dv.dx / dv.dy
        used_groups |= _derivative_groups(fdef, fparams[2 + fs_inputs.index("derivatives")], vstruct)
    vstruct_t = _float_type(vstruct) if not pos_only else nbtypes.Tuple([])
    # (d/dx, d/dy) of the varyings:
    dv_t = nbtypes.BaseTuple.from_types([vstruct_t, vstruct_t], Derivatives)
    # The fragment shader gets only the uniforms it reads: when it is not inlined, a call passes
    # every field of its uniforms (a matrix is 16 floats, an array 7 or more words) at every pixel.
    fs_unames = _fragment_uniforms(fdef, fparams[1], tuple(sorted(uniform_values)))
    extra, fs_utype = {}, utype
    if fs_unames is not None:
        FU = collections.namedtuple("_PrFsUniforms", fs_unames, module=modname)
        fs_utype = numba.typeof(FU(**{k: as_shader_value(uniform_values[k]) for k in fs_unames}))
        extra["_PrFsUniforms"] = FU
    ftypes = [vstruct_t, fs_utype] + [dv_t if x == "derivatives" else FS_INPUT_TYPES[x] for x in fs_inputs]
    fret = _type_function(fs, disps["_pr_fs"], tuple(ftypes), "fragment")
    can_discard = isinstance(fret, nbtypes.Optional)
    base = fret.type if can_discard else fret
    fs_outs = check_outputs(fs, fdef, fret, base, outputs)
    info = ShaderInfo(pos_only, vstruct, frozenset(used_groups), fs_inputs, tuple(fs_outs),
                      can_discard, str(vstruct_t), vs_inputs, fs_unames,
                      _samples(disps["_pr_fs"], tuple(ftypes)))
    classes = {k: v for k, v in ns.items() if k.startswith("_PrVaryings_")}
    return info, dict(disps, _PrAttributes=AT, _PrUniforms=UT, **extra, **classes)


def _samples(disp, argtypes: tuple) -> bool:
    """Whether the typed fragment shader calls one of the texture samplers in its own body (the
    samplers are inlined there, so their calls are in its type map; a call inside a function of
    the user's is not seen, which only leaves that kernel's colour packed the scalar way)."""
    cres = disp.overloads.get(tuple(argtypes))
    if cres is None or cres.type_annotation is None:
        return False
    samplers = {glsl.texture, glsl.texture_lod, glsl.texture_grad, glsl.shadow_pcf}
    return any(isinstance(t, nbtypes.Function) and getattr(t, "typing_key", None) in samplers
               for t in cres.type_annotation.typemap.values())


def _fragment_uniforms(fdef: ast.FunctionDef, param: str,
                       names: tuple[str, ...]) -> Optional[tuple[str, ...]]:
    """The uniforms the fragment shader reads as ``param.NAME``, sorted; None when it uses
    ``param`` another way (passes it on, unpacks it), reads one that is not given (typing then
    reports it on the whole uniforms, as before), or reads them all."""
    read, whole = attribute_uses(fdef, param)
    if whole or not read <= set(names) or len(read) == len(names):
        return None
    return tuple(sorted(read))


def _derivative_groups(fdef, param: str, vstruct: Struct) -> set[int]:
    """The varying groups whose derivatives the fragment shader reads: ``dv.dx.NAME`` of named
    varyings; all of them when it uses ``dv`` another way (``dv[0][2]``, the older style)."""
    if vstruct is None:
        return {0}
    names = vstruct.names
    everything = set(range(len(vstruct)))
    if names is None:
        return everything
    parents = {id(ch): node for node in ast.walk(fdef) for ch in ast.iter_child_nodes(node)}
    out = set()
    for node in ast.walk(fdef):
        if isinstance(node, ast.Name) and node.id == param:
            p = parents.get(id(node))
            q = parents.get(id(p))
            if not (isinstance(p, ast.Attribute) and p.attr in ("dx", "dy") and isinstance(q, ast.Attribute)
                    and q.attr in names):
                return everything
            out.add(names.index(q.attr))
    return out


def _point_size_group(vs, vstruct: Struct) -> set[int]:
    """The group of the varying ``gl_PointSize`` (GLSL's vertex-shader output of that name), which
    is stored whether or not the fragment shader reads it: the points' stage reads it."""
    names = vstruct.names if isinstance(vstruct, Node) else None
    if not names or POINT_SIZE not in names:
        return set()
    g = names.index(POINT_SIZE)
    if vstruct[g] is not None:
        raise ShaderError(f"vertex shader {function_ast(vs).name!r} ({where(vs)}): {POINT_SIZE} must be "
                          "a number (the point's size in pixels)")
    return {g}


def _used_groups(fs, fdef, param: str, vstruct: Struct) -> set[int]:
    """The varying groups the fragment shader reads: ``v.NAME`` of named varyings, ``v[i]`` of
    a tuple; all of them when it uses ``v`` another way."""
    if vstruct is None:
        return {0}
    names = vstruct.names
    if names is not None:
        read, other = attribute_uses(fdef, param)
        unknown = sorted(read - set(names) - {"_fields", "count", "index"})
        if unknown:
            raise ShaderError(f"fragment shader {fdef.name!r} ({where(fs)}) reads the varying(s) "
                              f"{unknown}, which the vertex shader does not write; it writes {list(names)}")
        if not other:
            return {names.index(n) for n in read if n in names}
    used = subscript_uses(fdef, param)
    n = len(vstruct)
    return set(range(n)) if used is None else {g for g in used if 0 <= g < n}
