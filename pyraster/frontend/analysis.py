"""Shader analysis (Python ``ast``): what the shaders read, and their source ready to be copied.

Stage: none at draw time; the first step of shader compilation (``compiler.py`` is the glue).
From the user's functions alone, without running or typing them, this finds:

- which attributes and uniforms a shader reads (``attribute_uses``: ``a.NAME``, ``u.NAME``) and
  which varying groups the fragment shader reads (``subscript_uses``: ``v[i]``), so that only those
  are stored and interpolated;
- everything a shader's source needs to be copied into a generated module (``source_for``): its
  def, the plain functions it calls (copied too, compiled with it), the modules, numbers and
  Numba or GLSL functions it uses (as imports and literals). Any other global (an array, an
  object) is refused: compiled shaders freeze globals, so it must be a uniform.

Errors (``ShaderError``) name the user's function and its file and line. Not here: typing
(``shader_types.py``), the kernels (``codegen.py``), the cache (``cache.py``).
"""
from __future__ import annotations

import ast
import dataclasses
import hashlib
import inspect
import sys
import textwrap
import types as pytypes
from typing import Any, NamedTuple, Optional, Union

import numpy as np
from numba.core.dispatcher import Dispatcher

from . import glsl, vectors
from .vectors import ShaderError

__all__ = ["ShaderError", "Source", "Line", "Func", "pyfunc", "where", "function_ast", "params",
           "attribute_uses", "subscript_uses", "source_for", "items_code", "merge", "FS_INPUTS",
           "BARY_INPUTS",
           "VS_INPUTS", "shader_inputs"]

# Built-in inputs, GLSL's names, taken by a shader as extra parameters of these names (after
# (varyings, uniforms) or (attributes, uniforms)), in any order; generated only when taken.
FS_INPUTS = {"gl_FragCoord": "frag_coord", "gl_FrontFacing": "front_facing",
             "gl_PrimitiveID": "primitive_id", "gl_PointCoord": "point_coord", "dv": "derivatives",
             "gl_BaryCoord": "bary", "gl_BaryCoordNoPersp": "bary_noperspective",
             "dBaryCoord": "bary_derivatives", "dBaryCoordNoPersp": "bary_noperspective_derivatives"}
# The barycentric inputs (read the user's triangle through its parent; codegen.fragment_inputs).
BARY_INPUTS = frozenset({"bary", "bary_noperspective", "bary_derivatives", "bary_noperspective_derivatives"})
VS_INPUTS = {"gl_VertexID": "vertex_id", "gl_InstanceID": "instance_id"}


def shader_inputs(fdef: ast.FunctionDef, role: str, where_: str) -> tuple[str, ...]:
    """The built-in inputs a shader takes after its two parameters, in parameter order:
    ("frag_coord", "derivatives", "front_facing", "primitive_id", "point_coord"; "vertex_id",
    "instance_id"). A fragment
    shader's third and fourth parameters under other names keep their old positional meaning
    (gl_FragCoord, then the derivatives)."""
    ps = params(fdef)[2:]
    table = FS_INPUTS if role == "fs" else VS_INPUTS
    if all(p in table for p in ps):
        if len(set(ps)) != len(ps):
            raise ShaderError(f"shader {fdef.name!r} ({where_}) takes a built-in input twice: {ps}")
        return tuple(table[p] for p in ps)
    if role == "fs" and len(ps) <= 2 and not any(p.startswith("gl_") for p in ps):
        return ("frag_coord", "derivatives")[:len(ps)]
    what = "fragment" if role == "fs" else "vertex"
    two = "(varyings, uniforms" if role == "fs" else "(attributes, uniforms"
    raise ShaderError(f"{what} shader {fdef.name!r} ({where_}) must take {two}) and then any of the "
                      f"built-in inputs {sorted(table)} by name; it takes {tuple(params(fdef))}")


class Line(NamedTuple):
    """An import or a constant of the generated module: ``import math as m``, ``K = 0.5``."""
    code: str


class Func(NamedTuple):
    """A copied function: the user's def (line numbers as in ``filename``, where its source
    starts at ``lineno``, decorators included), renamed ``py_name`` (the plain Python copy) and
    compiled as ``name`` (``_pr_vs``, ``_pr_fs``, or the global name a shader calls it by);
    ``what`` says what it is, for the comment above the copy."""
    fdef: ast.FunctionDef
    filename: str
    lineno: int
    py_name: str
    name: str
    what: str  # "vertex shader 'vs'", "function 'helper' (called by the shaders)"


Item = Union[Line, Func]


@dataclasses.dataclass
class Source:
    """A shader's source, copied with everything it uses, ready to enter the generated module.

    ``items`` are the module's lines for the imports and constants it uses, and the functions (the
    shader itself and the plain functions it calls, which are compiled with it), each after what
    it uses. ``bound`` maps each global name to what it means, to catch clashes.
    """
    items: list[Item]
    bound: dict[str, str]
    text: str  # what identifies it in the cache key


def pyfunc(f):
    return f.py_func if isinstance(f, Dispatcher) else f


def where(f) -> str:
    f = pyfunc(f)
    code = getattr(f, "__code__", None)
    if code is None:
        return "?"
    return f"{code.co_filename}:{code.co_firstlineno}"


def function_ast(f) -> ast.FunctionDef:
    """The def of ``f``, with line numbers as in its file (so errors can point there)."""
    f = pyfunc(f)
    if getattr(f, "__name__", "") == "<lambda>":
        raise ShaderError(f"{where(f)}: a shader must be a def function, not a lambda (its source "
                          "is copied into the compiled kernel); write def vs(a, u): ...")
    try:
        src = textwrap.dedent(inspect.getsource(f))
    except (OSError, TypeError) as e:
        raise ShaderError(f"cannot read the source of {f.__qualname__!r} ({where(f)}): {e}. "
                          "Shaders must be defined in a file or a notebook cell.") from None
    try:
        tree = ast.parse(src)
    except SyntaxError as e:
        raise ShaderError(f"{where(f)}: cannot parse the source of {f.__qualname__!r} on its own "
                          f"({e.msg}); define the shader with def at the start of a line") from None
    ast.increment_lineno(tree, f.__code__.co_firstlineno - 1)
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            return node
    raise ShaderError(f"{f.__qualname__!r} ({where(f)}) is not a def function; lambdas are not supported")


def _importable(f) -> Optional[str]:
    """'module:qualname' when ``f`` can be imported by name from a real file, else None."""
    f0 = f
    pf = pyfunc(f)
    mod = getattr(pf, "__module__", None)
    if not mod or mod == "__main__" or "<" in pf.__qualname__:
        return None
    m = sys.modules.get(mod)
    if m is None or not getattr(m, "__file__", None) or getattr(m, pf.__name__, None) is not f0:
        return None
    return f"{mod}:{pf.__name__}"


def _parents(fdef: ast.FunctionDef) -> dict[int, ast.AST]:
    parents: dict[int, ast.AST] = {}
    for node in ast.walk(fdef):
        for ch in ast.iter_child_nodes(node):
            parents[id(ch)] = node
    return parents


def attribute_uses(fdef: ast.FunctionDef, param: str) -> tuple[set[str], bool]:
    """Names read as ``param.NAME``, and whether ``param`` is also used in another way."""
    names: set[str] = set()
    other = False
    parents = _parents(fdef)
    for node in ast.walk(fdef):
        if isinstance(node, ast.Name) and node.id == param:
            p = parents.get(id(node))
            if isinstance(p, ast.Attribute) and p.value is node:
                names.add(p.attr)
            else:
                other = True
    return names, other


def subscript_uses(fdef: ast.FunctionDef, param: str) -> Optional[set[int]]:
    """Constant indices ``param[i]`` read; None when ``param`` is used whole."""
    used: set[int] = set()
    parents = _parents(fdef)
    for node in ast.walk(fdef):
        if isinstance(node, ast.Name) and node.id == param:
            p = parents.get(id(node))
            if (isinstance(p, ast.Subscript) and p.value is node and isinstance(p.slice, ast.Constant)
                    and isinstance(p.slice.value, int) and not isinstance(p.slice.value, bool)):
                used.add(p.slice.value)
            else:
                return None
    return used


def params(fdef: ast.FunctionDef) -> list[str]:
    a = fdef.args
    if a.vararg or a.kwarg or a.kwonlyargs or a.posonlyargs:
        raise ShaderError(f"shader {fdef.name!r} must take plain positional parameters")
    return [x.arg for x in a.args]


def _code_names(code) -> set[str]:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, pytypes.CodeType):
            names |= _code_names(c)
    return names


_LITERALS = (bool, int, float, complex)


def _literal(v) -> Optional[str]:
    if isinstance(v, _LITERALS) or isinstance(v, np.number):
        return repr(v.item() if isinstance(v, np.number) else v)
    if isinstance(v, tuple) and all(_literal(x) is not None for x in v):
        return "(" + "".join(_literal(x) + ", " for x in v) + ")"
    return None


class _Collector:
    """Gathers the source and globals a copied shader needs, resolving them recursively.

    Modules become imports, numbers and tuples of numbers become literals, the GLSL helpers and
    Numba dispatchers are imported, and plain Python functions the shader calls are copied too
    and compiled with it. Anything else (an array, an object) must be a uniform instead.
    """

    def __init__(self) -> None:
        self.items: list[Item] = []
        self.bound: dict[str, str] = {}  # global name -> what it was bound to (to detect clashes)

    def bind(self, name: str, what: str, line: Optional[str]) -> bool:
        """Record ``name`` as meaning ``what``; False when it already did."""
        if name in self.bound:
            if self.bound[name] != what:
                raise ShaderError(f"the global name {name!r} means different things in the shaders "
                                  f"({self.bound[name]} and {what}); rename one of them")
            return False
        self.bound[name] = what
        if line:
            self.items.append(Line(line))
        return True

    def add_function(self, f, name: str, what: str) -> None:
        pf = pyfunc(f)
        fdef = function_ast(pf)
        fdef.decorator_list = []
        fdef.name = name + "_py"
        env = dict(pf.__globals__)
        if pf.__closure__:
            env.update(zip(pf.__code__.co_freevars, (c.cell_contents for c in pf.__closure__)))
        # Globals are the names the body loads (Name nodes) that the code object does not bind:
        # co_names alone also lists attribute names, so ``u.tex`` must not pull in a global ``tex``.
        loaded = {n.id for n in ast.walk(fdef) if isinstance(n, ast.Name)}
        for g in sorted((_code_names(pf.__code__) | set(pf.__code__.co_freevars)) & loaded):
            if g in env:  # builtins also appear in co_names
                self.add_global(g, env[g], pf)
        ast.fix_missing_locations(_VaryingsRewriter(self, env, pf).visit(fdef))
        code = pf.__code__
        self.items.append(Func(fdef, code.co_filename, code.co_firstlineno, name + "_py", name, what))

    def add_global(self, name: str, v, user) -> None:
        lit = _literal(v)
        if lit is not None:
            self.bind(name, lit, f"{name} = {lit}")
        elif isinstance(v, pytypes.ModuleType):
            self.bind(name, v.__name__, f"import {v.__name__} as {name}")
        elif inspect.isbuiltin(v) and getattr(v, "__module__", None):
            self.bind(name, f"{v.__module__}:{v.__name__}",
                      f"from {v.__module__} import {v.__name__} as {name}")
        elif isinstance(v, Dispatcher) or inspect.isfunction(v):
            pf = pyfunc(v)
            ref = _importable(v)
            # Imported as they are: Numba dispatchers, and the GLSL helpers (Numba overloads).
            # Any other plain function, pyraster's shader libraries included, is copied.
            if ref and (isinstance(v, Dispatcher) or pf.__module__ == glsl.__name__):
                mod, attr = ref.split(":")
                self.bind(name, ref, f"from {mod} import {attr} as {name}")
            elif self.bind(name, f"function {pf.__module__}.{pf.__qualname__}", None):
                self.add_function(v, name, f"function {pf.__qualname__!r} (called by the shaders)")
        else:
            raise ShaderError(
                f"{pyfunc(user).__qualname__!r} ({where(user)}) uses the global {name!r} of type "
                f"{type(v).__name__}; compiled shaders freeze globals, so pass it as a uniform instead")


_QUALIFIER_FUNCS = {"smooth": vectors.smooth, "noperspective": vectors.noperspective,
                    "flat": vectors.flat}


class _VaryingsRewriter(ast.NodeTransformer):
    """``varyings(n_eye=..., uv=flat(...))`` in a copied shader becomes a call of a named-tuple
    class of the generated module (``vectors.varyings_class``), which records each field's
    interpolation qualifier; Numba takes no ``**kwargs``, and the qualifiers are static."""

    def __init__(self, col: _Collector, env: dict, user) -> None:
        self.col, self.env, self.user = col, env, user

    def _resolve(self, node):
        if isinstance(node, ast.Name):
            return self.env.get(node.id)
        if isinstance(node, ast.Attribute):
            base = self._resolve(node.value)
            if isinstance(base, pytypes.ModuleType):
                return getattr(base, node.attr, None)
        return None

    def _where(self, node) -> str:
        return f"{self.user.__code__.co_filename}:{node.lineno}"

    def _qualifier(self, node) -> tuple[str, ast.AST]:
        if not isinstance(node, ast.Call):
            return "smooth", node
        f = self._resolve(node.func)
        name = next((k for k, v in _QUALIFIER_FUNCS.items() if v is f), None)
        if name is None:
            return "smooth", node
        args = list(node.args)
        provoking = "last"
        for kw in node.keywords:
            if kw.arg != "provoking":
                raise ShaderError(f"{self._where(node)}: {name}(...) takes no keyword {kw.arg!r}")
            args.append(kw.value)
        if name == "flat" and len(args) == 2:
            if not (isinstance(args[1], ast.Constant) and args[1].value in ("last", "first")):
                raise ShaderError(f"{self._where(node)}: flat(x, provoking=...) must be the literal "
                                  "'last' or 'first'")
            provoking = args.pop().value
        if len(args) != 1:
            raise ShaderError(f"{self._where(node)}: {name}(...) takes one value")
        return (f"flat_{provoking}" if name == "flat" else name), args[0]

    def visit_Call(self, node):
        f = self._resolve(node.func)
        if any(f is q for q in _QUALIFIER_FUNCS.values()):
            raise ShaderError(f"{self._where(node)}: interpolation qualifiers such as "
                              f"{ast.unparse(node.func)}(...) go inside varyings(name=...)")
        if f is not vectors.varyings:
            return self.generic_visit(node)
        if node.args or any(kw.arg is None for kw in node.keywords) or not node.keywords:
            raise ShaderError(f"{self._where(node)}: varyings(...) takes named values only, "
                              "as varyings(n_eye=n, uv=a.uv)")
        fields, quals, values = [], [], []
        for kw in node.keywords:
            if kw.arg.startswith("_"):
                raise ShaderError(f"{self._where(node)}: varying names must not start with '_': "
                                  f"{kw.arg!r}")
            q, value = self._qualifier(kw.value)
            fields.append(kw.arg)
            quals.append(q)
            values.append(self.visit(value))
        key = repr((tuple(fields), tuple(quals)))
        cls = "_PrVaryings_" + hashlib.sha1(key.encode()).hexdigest()[:10]
        self.col.bind("_pr_varyings_class", "pyraster.frontend.vectors:varyings_class",
                      "from pyraster.frontend.vectors import varyings_class as _pr_varyings_class")
        # The class typed while compiling is reused when the module runs (``_PR_PRESET``), so
        # the kernels build the very class the shaders were compiled for.
        self.col.bind(cls, key, f"{cls} = globals().get('_PR_PRESET', {{}}).get({cls!r}) or "
                                f"_pr_varyings_class({tuple(fields)!r}, {tuple(quals)!r}, {cls!r}, __name__)")
        return ast.copy_location(ast.Call(func=ast.Name(cls, ast.Load()), args=values, keywords=[]), node)


_sources: dict[tuple[Any, str], Source] = {}
_ROLES = {"vs": "vertex shader", "fs": "fragment shader"}


def source_for(f, role: str) -> Source:
    """How ``f`` (``role`` "vs" or "fs") enters the generated module, as ``_pr_{role}``; memoised,
    as a function object's source is fixed."""
    got = _sources.get((f, role))
    if got is None:
        col = _Collector()
        col.add_function(f, f"_pr_{role}", f"{_ROLES[role]} {pyfunc(f).__qualname__!r}")
        got = _sources[(f, role)] = Source(col.items, col.bound, items_code(col.items))
    return got


def items_code(items: list[Item], origins: bool = False) -> str:
    """The module source of ``items``: each function as its plain copy and its compiled name
    (the dispatcher typed while compiling, when there is one). ``origins``: a comment above each
    copy names the user's function and its file and line (left out of the cache key, so that
    moving a shader within its file does not recompile it)."""
    out = []
    for it in items:
        if isinstance(it, Line):
            out.append(it.code)
            continue
        if origins:
            out.append(f"# {it.what}, copied from {it.filename}:{it.lineno}")
        out.append(ast.unparse(it.fdef))
        out.append(f"{it.name} = _PR_PRESET.get({it.name!r}) or _pr_njit({it.py_name}, **_PR_COPY)")
    return "\n".join(out)


def merge(a: Source, b: Source) -> list[Item]:
    """The items of both shaders for one module, refusing a name that means two things."""
    for name, what in b.bound.items():
        if name in a.bound and a.bound[name] != what:
            raise ShaderError(f"the global name {name!r} means different things in the two shaders "
                              f"({a.bound[name]} and {what}); rename one of them")
    return a.items + [it for it in b.items
                      if not (isinstance(it, Line) and it in a.items)
                      and not (isinstance(it, Func) and it.name in a.bound)]
