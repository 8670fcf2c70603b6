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
import inspect
import sys
import textwrap
import types as pytypes
from typing import Any, NamedTuple, Optional, Union

import numpy as np
from numba.core.dispatcher import Dispatcher

from . import glsl

__all__ = ["ShaderError", "Source", "Line", "Func", "pyfunc", "where", "function_ast", "params",
           "attribute_uses", "subscript_uses", "source_for", "items_code", "merge"]


class ShaderError(Exception):
    """A shader that cannot be compiled, or that does not follow the shader contract."""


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
    try:
        src = textwrap.dedent(inspect.getsource(f))
    except (OSError, TypeError) as e:
        raise ShaderError(f"cannot read the source of {f.__qualname__!r} ({where(f)}): {e}. "
                          "Shaders must be defined in a file or a notebook cell.") from None
    tree = ast.parse(src)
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
        out.append(f"{it.name} = _PR_PRESET.get({it.name!r}) or _pr_njit({it.py_name})")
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
