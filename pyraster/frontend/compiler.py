"""Shader compilation: user functions to specialised, cached kernels.

Stage: none at draw time; this is the "driver" that builds the two stages that call user code.
Everything about specialisation lives here, and nothing else knows how it works:

1. *Analysis* (Python ``ast``): which attributes and uniforms the shaders read, which varyings the
   fragment shader reads (only those are stored and interpolated), which globals they use.
2. *Typing* (Numba): the vertex shader is typed on the attribute and uniform types to learn the
   structure of its varyings; the fragment shader on those, to learn the types of its outputs
   (checked against the formats of the attachments they go to) and whether it can discard (it
   returns ``None``). Errors here name the user's function and line.
3. *Code generation*: a Python module per variant, keyed by a hash of the shaders' source (copied
   with the plain functions and constants they use), the input types and the fixed-function state
   that reaches per-pixel code (which outputs go to which attachments, the sample count), written
   to the cache folder and imported. The tile kernel contains only the outputs a draw writes:
   built-in outputs come from ``_builtin_code``, stores from one function per attachment kind.
   Its kernels use ``cache=True``, so a new process loads the machine code from disk instead of
   compiling (Numba does not cache closures over user functions; a generated module with
   top-level functions is what its cache supports). The shader copies are typed in that
   module's namespace and the kernels call those same dispatchers, so each shader is compiled
   once.

The kernels are plain ``nogil`` functions over a share of the work; ``parallel.py`` runs them.
"""
from __future__ import annotations

import ast
import collections
import dataclasses
import hashlib
import importlib.util
import inspect
import os
import re
import sys
import textwrap
import threading
import types as pytypes
from pathlib import Path
from typing import Any, Optional

import numba
import numpy as np
from numba import types as nbtypes
from numba.core.dispatcher import Dispatcher

from ..stages import assembly, parallel, raster
from ..targets.blend import Blend
from . import glsl

__all__ = ["ShaderError", "Variant", "compile_variant", "cache_dir"]


class ShaderError(Exception):
    """A shader that cannot be compiled, or that does not follow the shader contract."""


def cache_dir() -> Path:
    """Folder of generated kernel modules: ``$PYRASTER_CACHE_DIR``, else ``~/.cache/pyraster``."""
    env = os.environ.get("PYRASTER_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "pyraster"


# The modules whose code or constants end up inside generated kernels.
_KERNEL_SOURCES = ("frontend/compiler.py", "stages/raster.py", "frontend/glsl.py", "stages/assembly.py",
                   "stages/parallel.py")


def _package_fingerprint() -> str:
    """Hash of the sources generated kernels depend on: a generated module is stale once any changes."""
    h = hashlib.sha256()
    root = Path(__file__).parents[1]
    for p in (root / name for name in _KERNEL_SOURCES):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    h.update(numba.__version__.encode())
    h.update(np.__version__.encode())
    return h.hexdigest()[:16]


_FINGERPRINT = _package_fingerprint()

# ----------------------------------------------------------------------------------------------
# 1. Analysis


@dataclasses.dataclass
class _Source:
    """A shader's source, copied with everything it uses, ready to enter the generated module.

    ``items`` are ("line", code) for imports and constants, or ("func", def_ast, filename, lineno,
    py_name, name) for a function (the shader itself and the plain functions it calls, which are
    compiled with it). ``bound`` maps each global name to what it means, to catch clashes.
    """
    items: list
    bound: dict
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


def attribute_uses(fdef: ast.FunctionDef, param: str) -> tuple[set[str], bool]:
    """Names read as ``param.NAME``, and whether ``param`` is also used in another way."""
    names: set[str] = set()
    other = False
    parents: dict[int, ast.AST] = {}
    for node in ast.walk(fdef):
        for ch in ast.iter_child_nodes(node):
            parents[id(ch)] = node
    for node in ast.walk(fdef):
        if isinstance(node, ast.Name) and node.id == param:
            p = parents.get(id(node))
            if isinstance(p, ast.Attribute) and p.value is node:
                names.add(p.attr)
            else:
                other = True
    return names, other


def _subscript_uses(fdef: ast.FunctionDef, param: str) -> Optional[set[int]]:
    """Constant indices ``param[i]`` read; None when ``param`` is used whole."""
    used: set[int] = set()
    parents: dict[int, ast.AST] = {}
    for node in ast.walk(fdef):
        for ch in ast.iter_child_nodes(node):
            parents[id(ch)] = node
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
        self.items: list = []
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
            self.items.append(("line", line))
        return True

    def add_function(self, f, name: str) -> None:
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
        self.items.append(("func", fdef, pf.__code__.co_filename, name + "_py", name))

    def add_global(self, name: str, v, user) -> None:
        lit = _literal(v)
        if lit is not None:
            self.bind(name, lit, f"{name} = {lit}")
        elif isinstance(v, pytypes.ModuleType):
            self.bind(name, v.__name__, f"import {v.__name__} as {name}")
        elif inspect.isbuiltin(v) and getattr(v, "__module__", None):
            self.bind(name, f"{v.__module__}:{v.__name__}", f"from {v.__module__} import {v.__name__} as {name}")
        elif isinstance(v, Dispatcher) or inspect.isfunction(v):
            pf = pyfunc(v)
            ref = _importable(v)
            # Imported as they are: Numba dispatchers, and the GLSL helpers (Numba overloads).
            # Any other plain function, pyraster's shader libraries included, is copied.
            if ref and (isinstance(v, Dispatcher) or pf.__module__ == glsl.__name__):
                mod, attr = ref.split(":")
                self.bind(name, ref, f"from {mod} import {attr} as {name}")
            elif self.bind(name, f"function {pf.__module__}.{pf.__qualname__}", None):
                self.add_function(v, name)
        else:
            raise ShaderError(
                f"{pyfunc(user).__qualname__!r} ({where(user)}) uses the global {name!r} of type "
                f"{type(v).__name__}; compiled shaders freeze globals, so pass it as a uniform instead")


_sources: dict[tuple[Any, str], _Source] = {}


def _source_for(f, role: str) -> _Source:
    """How ``f`` enters the generated module; memoised, as a function object's source is fixed."""
    got = _sources.get((f, role))
    if got is None:
        col = _Collector()
        col.add_function(f, f"_pr_{role}")
        got = _sources[(f, role)] = _Source(col.items, col.bound, _items_code(col.items))
    return got


def _items_code(items) -> str:
    out = []
    for it in items:
        if it[0] == "line":
            out.append(it[1])
        else:
            _, fdef, _, py_name, name = it
            out.append(ast.unparse(fdef))
            out.append(f"{name} = _PR_PRESET.get({name!r}) or _pr_njit({py_name})")
    return "\n".join(out)


def _merge(a: _Source, b: _Source) -> list:
    """The items of both shaders for one module, refusing a name that means two things."""
    for name, what in b.bound.items():
        if name in a.bound and a.bound[name] != what:
            raise ShaderError(f"the global name {name!r} means different things in the two shaders "
                              f"({a.bound[name]} and {what}); rename one of them")
    return a.items + [it for it in b.items
                      if not (it[0] == "line" and it in a.items) and not (it[0] == "func" and it[4] in a.bound)]


def _phase1_namespace(items, ns: dict) -> dict:
    """Execute the copied shaders into ``ns`` (the generated module's namespace, so that Numba's
    cache can find their globals again) with their real file names and line numbers, so typing
    errors point at the user's code. Returns the function dispatchers by name."""
    out = {}
    for it in items:
        if it[0] == "line":
            exec(it[1], ns)  # noqa: S102 - imports and literals we wrote
        else:
            _, fdef, filename, py_name, name = it
            exec(compile(ast.Module(body=[fdef], type_ignores=[]), filename, "exec"), ns)  # noqa: S102
            ns[name] = out[name] = numba.njit(ns[py_name], error_model="numpy")
    return out


# ----------------------------------------------------------------------------------------------
# 2. Typing

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
# Lines of Numba's messages about its own machinery rather than the user's code.
_NOISE = ("During:", "Failed in nopython mode", "There are ", "- Of which", "Overload in function",
          "With argument(s)", "Rejected as the implementation", "raised from", "Overload of function")


def _clean_numba_message(msg: str) -> str:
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
        raise ShaderError(
            f"{stage} shader {pf.__qualname__!r} ({where(f)}) does not compile:\n"
            f"{_clean_numba_message(str(e))}") from None


# A varying structure: None for a scalar, or a list of children for a tuple.
Struct = Any


def _struct_of(t, what: str) -> Struct:
    if isinstance(t, (nbtypes.Number, nbtypes.Boolean)):
        return None
    if isinstance(t, nbtypes.BaseTuple):
        return [_struct_of(e, what) for e in t]
    raise ShaderError(f"{what} must be numbers or (nested) tuples of numbers, got {t}")


def _float_type(s: Struct):
    if s is None:
        return nbtypes.float64
    if len(s) and all(c is None for c in s):
        return nbtypes.UniTuple(nbtypes.float64, len(s))
    return nbtypes.Tuple([_float_type(c) for c in s])


def _is_vec_of(t, n: int) -> bool:
    return (isinstance(t, nbtypes.BaseTuple) and len(t) == n
            and all(isinstance(e, (nbtypes.Number, nbtypes.Boolean)) for e in t))


# ----------------------------------------------------------------------------------------------
# 3. Code generation


@dataclasses.dataclass(frozen=True)
class State:
    """Fixed-function state that reaches per-pixel code (part of the variant key)."""
    depth_func: Optional[str]  # None: no depth test
    depth_write: bool
    depth_format: Optional[str]
    color_format: str
    color_mask: tuple[bool, bool, bool, bool]
    interpolation: str  # "perspective" | "affine"
    blend: Optional[Blend] = None  # None: the fragment's colour replaces the stored one
    # What is written where: (attachment name, fragment shader output slot or -1 for a built-in,
    # the attachment's format), in the order of the kernel's ``targets`` (after "color").
    outputs: tuple[tuple[str, int, str], ...] = (("color", 0, "rgba8"),)
    samples: int = 1  # MSAA samples per pixel: 1, or 4 (raster.MSAA4_POSITIONS)


DEPTH_FUNCS = {"never": "False", "less": "{z} < {d}", "equal": "{z} == {d}", "lequal": "{z} <= {d}",
               "greater": "{z} > {d}", "notequal": "{z} != {d}", "gequal": "{z} >= {d}",
               "always": "True"}
_DEPTH_ENCODE = {"float32": "np.float32({z})",
                 "depth24": "np.uint32(np.rint({z} * 16777215.0))",
                 "depth16": "np.uint16(np.rint({z} * 65535.0))"}


@dataclasses.dataclass
class Variant:
    """A compiled program variant: the generated module's kernels and what drives them."""
    module: Any
    key: str
    path: Path  # the generated module, for the curious
    uniform_names: tuple[str, ...]
    nvar: int  # stored varying floats per vertex
    can_discard: bool
    compiled_now: bool

    def vertex(self, n: int, *args) -> None:
        """Run the vertex stage on ``n`` vertices."""
        parallel.run(self.module._pr_vertex, n, *args, items=n, grain=assembly.PARALLEL_GRAIN)

    def raster(self, *args, tiles: int) -> None:
        """Run the tile kernel; ``tiles`` is the number of tiles with work."""
        parallel.run(self.module._pr_raster, *args, items=tiles)

    def uniforms(self, values: dict):
        return self.module._PrUniforms(**{k: values[k] for k in self.uniform_names})


def _indent(code: str, n: int) -> str:
    return textwrap.indent(code, " " * n)


def _vertex_code(attrs, pos_only: bool, vstruct: Struct, used_groups: set[int]) -> tuple[str, int]:
    aparams = ", ".join(f"A_{n}" for n, _ in attrs)
    fields = []
    for n, w in attrs:
        if w == 0:
            fields.append(f"A_{n}[i]")
        else:
            fields.append("(" + "".join(f"A_{n}[i, {c}], " for c in range(w)) + ")")
    lines = [f"a = _PrAttributes({', '.join(fields)})", "out = _pr_vs(a, u)"]
    if pos_only:
        lines.append("p = out")
    else:
        lines += ["p = out[0]", "vv = out[1]"]
    lines += [f"pos_out[i, {c}] = float(p[{c}])" for c in range(4)]
    col = 0
    if vstruct is not None and not pos_only:
        for g in sorted(used_groups):
            for path in _leaf_paths(vstruct[g], f"vv[{g}]"):
                lines.append(f"var_out[i, {col}] = float({path})")
                col += 1
    elif vstruct is None and not pos_only and 0 in used_groups:
        lines.append("var_out[i, 0] = float(vv)")
        col = 1
    body = _indent("\n".join(lines), 8)
    return (f"@_pr_njit(cache=True, nogil=True)\n"
            f"def _pr_vertex(part, nparts, n, {aparams + ', ' if aparams else ''}u, pos_out, var_out):\n"
            f"    lo = n * part // nparts\n"
            f"    hi = n * (part + 1) // nparts\n"
            f"    for i in range(lo, hi):\n{body}\n"), col


def _leaf_paths(s: Struct, base: str) -> list[str]:
    if s is None:
        return [base]
    out = []
    for j, c in enumerate(s):
        out += _leaf_paths(c, f"{base}[{j}]")
    return out


def _varying_expr(s: Struct, names: list[str]) -> str:
    """Rebuild the structure from flat interpolated names (consumed in order)."""
    if s is None:
        return names.pop(0)
    return "(" + "".join(_varying_expr(c, names) + ", " for c in s) + ")"


def _zeros_expr(s: Struct) -> str:
    if s is None:
        return "0.0"
    return "(" + "".join(_zeros_expr(c) + ", " for c in s) + ")"


def packed_color(st: State) -> bool:
    """Whether the kernel writes whole RGBA8 pixels through a uint32 view of the colour buffer."""
    return st.color_format == "rgba8" and all(st.color_mask) and sys.byteorder == "little"


def _unorm8_code(value: str, c: int, var: str = "ch") -> list[str]:
    """Channel ``c`` of an RGBA8 store as ``{var}{c}``: clamped to [0, 1] (NaN becomes 0)."""
    v = f"{var}{c}"
    return [f"{v} = float({value})",
            f"{v} = {v} if {v} > 0.0 else 0.0",  # NaN becomes 0
            f"{v} = {v} if {v} < 1.0 else 1.0"]


def _blend_factor(f: str, c: int) -> str:
    """GL's blend factor ``f`` for channel ``c`` (0-2: RGB, 3: alpha), over the names that
    ``_blend_code`` defines: bs0..bs3 (source), bd0..bd3 (destination), bk0..bk3 (constant)."""
    if f == "src_alpha_saturate":
        return "min(bs3, 1.0 - bd3)" if c < 3 else "1.0"
    one_minus = f.startswith("one_minus_")
    base = f[len("one_minus_"):] if one_minus else f
    names = {"zero": "0.0", "one": "1.0", "src_color": f"bs{c}", "dst_color": f"bd{c}",
             "constant_color": f"bk{c}", "src_alpha": "bs3", "dst_alpha": "bd3",
             "constant_alpha": "bk3"}
    return f"(1.0 - {names[base]})" if one_minus else names[base]


def _blend_code(st: State, comps: list[str], idx: str) -> tuple[list[str], list[str], list[str]]:
    """Blending of the fragment's colour ``comps`` with the stored pixel ``color[idx]`` (``blend.py``
    gives the rules): (lines for the source and constant, once per pixel; lines reading the stored
    value and blending, per covered sample under MSAA; names of the blended channels, which the
    colour store then writes as an unblended colour: clamped and rounded for rgba8)."""
    b = st.blend
    rgba8 = st.color_format == "rgba8"
    values = []
    for c in range(4):
        if rgba8:  # unsigned normalized: source (NaN too) and constant clamped to [0, 1], as GL
            values += _unorm8_code(comps[c], c, "bs")
            k = min(max(b.color[c], 0.0), 1.0)
        else:
            values.append(f"bs{c} = float({comps[c]})")
            k = b.color[c]
        values.append(f"bk{c} = {k!r}")
    if packed_color(st):
        writes = [f"bdw = color[{idx}]"]
        writes += [f"bd{c} = float((bdw >> np.uint32({8 * c})) & np.uint32(255)) / 255.0" for c in range(4)]
    elif rgba8:
        writes = [f"bd{c} = float(color[{idx}, {c}]) / 255.0" for c in range(4)]
    else:
        writes = [f"bd{c} = float(color[{idx}, {c}])" for c in range(4)]
    for c in range(4):
        src_f, dst_f, eq = ((b.src_rgb, b.dst_rgb, b.equation_rgb) if c < 3
                            else (b.src_alpha, b.dst_alpha, b.equation_alpha))
        sv = f"bs{c} * {_blend_factor(src_f, c)}"
        dv = f"bd{c} * {_blend_factor(dst_f, c)}"
        expr = {"add": f"{sv} + {dv}", "subtract": f"{sv} - {dv}", "reverse_subtract": f"{dv} - {sv}",
                "min": f"min(bs{c}, bd{c})", "max": f"max(bs{c}, bd{c})"}[eq]
        writes.append(f"bl{c} = {expr}")
    return values, writes, [f"bl{c}" for c in range(4)]


def _color_store_code(comps: list[str], st: State, idx: str) -> tuple[list[str], list[str]]:
    """Store RGBA ``comps`` into the colour attachment at ``color[idx]``: (lines computing the
    values, once per pixel; lines writing them, run per covered sample under MSAA). Unindented.
    Code reading the destination (blending) belongs to the second list."""
    values, writes = [], []
    conv = values  # where the stored channels are computed: per pixel, or per sample when blended
    if st.blend is not None:
        values, writes, comps = _blend_code(st, comps, idx)
        conv = writes
    if packed_color(st):
        # One 32-bit store per pixel into the uint32 view of the RGBA8 buffer (little-endian: R first).
        for c in range(4):
            conv += _unorm8_code(comps[c], c)
        packed = " | ".join(f"(np.uint32(np.rint(ch{c} * 255.0)) << np.uint32({8 * c}))" for c in range(4))
        conv.append(f"pk = {packed}")
        return values, writes + [f"color[{idx}] = pk"]
    for c in range(4):
        if not st.color_mask[c]:
            continue
        if st.color_format == "rgba8":
            conv += _unorm8_code(comps[c], c)
            writes.append(f"color[{idx}, {c}] = np.uint8(np.rint(ch{c} * 255.0))")
        else:
            writes.append(f"color[{idx}, {c}] = np.float32({comps[c]})")
    return values, writes


def _target_store_code(tg: str, fmt: str, comps: list[str], idx: str) -> tuple[list[str], list[str]]:
    """Store ``comps`` into the extra render target ``tg`` of format ``fmt`` at ``tg[idx]``:
    (value lines, write lines), as ``_color_store_code``. Targets are never blended."""
    from ..targets.framebuffer import ATTACHMENT_FORMATS

    ch = ATTACHMENT_FORMATS[fmt][1]
    if fmt == "rgba8":
        values, writes = [], []
        for c in range(4):
            values += _unorm8_code(comps[c], c, f"{tg}c")
            writes.append(f"{tg}[{idx}, {c}] = np.uint8(np.rint({tg}c{c} * 255.0))")
        return values, writes
    if fmt == "r32i":
        return [], [f"{tg}[{idx}] = np.int32({comps[0]})"]
    if ch == 1:
        return [], [f"{tg}[{idx}] = np.float32({comps[0]})"]
    return [], [f"{tg}[{idx}, {c}] = np.float32({comps[c]})" for c in range(ch)]


# Built-in outputs: what each needs per triangle and per pixel (``_builtin_code``).
BUILTIN_NEEDS = {"triangle_id": {"pid"}, "draw_id": set(), "depth_window": set(), "depth_ndc": set(),
          "depth_linear": {"ndc", "dlin"}, "normal": {"pid", "normal"}, "barycentric": {"pid", "ndc", "bary"},
          "uv": {"pid", "ndc", "bary", "uv"}, "knn": {"pid", "ndc", "dlin"}}
BUILTINS = tuple(BUILTIN_NEEDS)


def _builtin_code(names: set[str]) -> tuple[list[str], list[str], list[str], dict[str, list[str]]]:
    """Code for the built-in outputs in ``names``: (per-draw prologue, per-triangle setup,
    per-pixel values, components of each output). Only what the requested outputs need is made.

    Conventions (documented in ``pipeline.draw``): ids are the user's input triangle index
    (``parent``, from assembly); depth_linear is -z_eye of the surface point, from the inverse of
    the draw's projection applied to the pixel's NDC position (x, y at the pixel centre, z as
    interpolated), exact for perspective, orthographic and off-axis projections alike;
    barycentrics are perspective-correct and belong to the input triangle, so clipping does not
    change them: with its clip-space columns h_k = (x_k, y_k, w_k), a point of NDC (xn, yn) has
    barycentrics proportional to (h_1 x h_2, h_2 x h_0, h_0 x h_1) . (xn, yn, 1) (Olano & Greer's
    2D homogeneous rasterization), needing no per-vertex data beyond the clip positions.
    """
    need = set()
    for n in names:
        need |= BUILTIN_NEEDS[n]
    pro, tri, pix = [], [], []
    if "ndc" in need:  # NDC of pixel centres, as the viewport transform inverted
        pro += ["ndc_sx = 2.0 / width", "ndc_sy = 2.0 / height"]
    rows = (0, 1, 2, 3) if "normal" in need else ((2, 3) if "dlin" in need else ())
    for r in rows:
        pro += [f"ip{r}{c} = inv_proj[{r}, {c}]" for c in range(4)]
    if "pid" in need:
        tri.append("pid = parent[ti]  # the user's triangle, also for pieces of a clipped one")
        if need & {"normal", "bary", "uv"}:
            tri += [f"j{k} = indices[pid, {k}]" for k in range(3)]
    if "normal" in need:
        # eye-space positions of the input triangle's vertices: inverse projection of clip space
        for k in range(3):
            tri += [f"hc{k}_{c} = pos_clip[j{k}, {c}]" for c in range(4)]
            for r in range(4):
                tri.append(f"he{k}_{r} = " + " + ".join(f"ip{r}{c} * hc{k}_{c}" for c in range(4)))
            tri += [f"ex{k} = he{k}_0 / he{k}_3", f"ey{k} = he{k}_1 / he{k}_3", f"ez{k} = he{k}_2 / he{k}_3"]
        tri += ["nx = (ey1 - ey0) * (ez2 - ez0) - (ez1 - ez0) * (ey2 - ey0)",  # (e1 - e0) x (e2 - e0)
                "ny = (ez1 - ez0) * (ex2 - ex0) - (ex1 - ex0) * (ez2 - ez0)",
                "nz = (ex1 - ex0) * (ey2 - ey0) - (ey1 - ey0) * (ex2 - ex0)",
                "nl = math.sqrt(nx * nx + ny * ny + nz * nz)",
                "nl = 1.0 / nl if nl > 0.0 else 0.0",
                "nx *= nl", "ny *= nl", "nz *= nl"]
    if "bary" in need:
        for k in range(3):
            tri += [f"hx{k} = pos_clip[j{k}, 0]", f"hy{k} = pos_clip[j{k}, 1]", f"hw{k} = pos_clip[j{k}, 3]"]
        for k, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
            tri += [f"kx{k} = hy{a} * hw{b} - hw{a} * hy{b}", f"ky{k} = hw{a} * hx{b} - hx{a} * hw{b}",
                    f"kw{k} = hx{a} * hy{b} - hy{a} * hx{b}"]
    if "uv" in need:
        tri += [f"tu{k} = uvattr[j{k}, 0]\ntv{k} = uvattr[j{k}, 1]" for k in range(3)]
    if "ndc" in need:
        pix += ["xn = (px + 0.5) * ndc_sx - 1.0", "yn = 1.0 - fy * ndc_sy"]
    if "dlin" in need:
        pix += ["zn = z * 2.0 - 1.0",
                "dlin = -(ip20 * xn + ip21 * yn + ip22 * zn + ip23) / (ip30 * xn + ip31 * yn + ip32 * zn + ip33)"]
    if "bary" in need:
        pix += [f"al{k} = kx{k} * xn + ky{k} * yn + kw{k}" for k in range(3)]
        pix += ["asum = al0 + al1 + al2", "asum = 1.0 / asum if asum != 0.0 else 0.0"]
        pix += [f"bc{k} = al{k} * asum" for k in range(3)]
    if "uv" in need:
        pix += ["ou = bc0 * tu0 + bc1 * tu1 + bc2 * tu2", "ov = bc0 * tv0 + bc1 * tv1 + bc2 * tv2"]
    comps = {"triangle_id": ["pid"], "draw_id": ["draw_id"], "depth_window": ["z"],
             "depth_ndc": ["z * 2.0 - 1.0"], "depth_linear": ["dlin"], "normal": ["nx", "ny", "nz"],
             "barycentric": ["bc0", "bc1", "bc2"], "uv": ["ou", "ov"]}
    return pro, tri, pix, comps


def _lines(code: list[str], n: int) -> str:
    return _indent("\n".join(code), n) if code else ""


def _raster_code(vstruct: Struct, pos_only: bool, used_groups: set[int], nvar: int, fs_arity: int,
                 fs_outs: list, can_discard: bool, st: State) -> str:
    """The tile kernel's source for this program and state.

    ``fs_outs`` has, per fragment shader output, its length (None for a scalar); ``st.outputs``
    says which outputs (of the shader, or built-in) go to which attachment.
    """
    I24 = " " * 24
    S = st.samples
    load = "\n".join(f"            t{j}_0 = var[i0, {j}]\n            t{j}_1 = var[i1, {j}]\n"
                     f"            t{j}_2 = var[i2, {j}]" for j in range(nvar)) or "            pass"
    weights = (
        f"{I24}w0 = l0 * q0\n{I24}w1 = l1 * q1\n{I24}w2 = l2 * q2\n{I24}ws = w0 + w1 + w2\n"
        f"{I24}iw = 1.0 / ws\n")
    if st.interpolation == "perspective":
        weights += f"{I24}b0 = w0 * iw\n{I24}b1 = w1 * iw\n{I24}b2 = w2 * iw"
    else:
        weights += f"{I24}b0 = l0\n{I24}b1 = l1\n{I24}b2 = l2"
    interp = [f"{I24}f{j} = b0 * t{j}_0 + b1 * t{j}_1 + b2 * t{j}_2" for j in range(nvar)]

    def structured(flat: list[str]) -> str:
        """The varyings' tuple built from flat component names (zeros for unread groups)."""
        if pos_only:
            return "()"
        if vstruct is None:
            return flat[0] if 0 in used_groups else "0.0"
        parts = [_varying_expr(child, flat) if g in used_groups else _zeros_expr(child)
                 for g, child in enumerate(vstruct)]
        return "(" + "".join(p + ", " for p in parts) + ")"

    interp.append(f"{I24}v = {structured([f'f{j}' for j in range(nvar)])}")
    if fs_arity == 4:
        # Exact screen-space derivatives (GLSL's dFdx/dFdy, without 2x2 quads). The screen weights
        # l_k are affine in x and y (slopes fa_k, fb_k). Perspective-correct f = N / s, with
        # N = sum l_k q_k t_k and s = sum l_k q_k, so df/dx = (dN/dx - f ds/dx) / s; the slopes of
        # N and s are constant per triangle.
        for axis, g in (("x", "fa"), ("y", "fb")):
            load += f"\n            s{axis} = {g}0 * q0 + {g}1 * q1 + {g}2 * q2"
            for j in range(nvar):
                if st.interpolation == "perspective":
                    load += (f"\n            n{axis}{j} = {g}0 * q0 * t{j}_0 + {g}1 * q1 * t{j}_1"
                             f" + {g}2 * q2 * t{j}_2")
                    interp.append(f"{I24}d{axis}{j} = (n{axis}{j} - f{j} * s{axis}) * iw")
                else:
                    load += f"\n            d{axis}{j} = {g}0 * t{j}_0 + {g}1 * t{j}_1 + {g}2 * t{j}_2"
        dx = structured([f"dx{j}" for j in range(nvar)])
        dy = structured([f"dy{j}" for j in range(nvar)])
        interp.append(f"{I24}dv = ({dx}, {dy})")

    # Which outputs go where. The fragment shader runs only when one of its outputs is written or
    # when it can discard (which decides coverage): a draw of built-ins alone costs no shading.
    builtin_names = {name for name, slot, _ in st.outputs if slot < 0}
    run_shader = can_discard or any(slot >= 0 for _, slot, _ in st.outputs)
    pro, tri_setup, pix, bcomps = _builtin_code(builtin_names)
    extra = [name for name, _, _ in st.outputs if name != "color"]
    tg_index = {}  # output name -> its target's variable
    k = 0
    for name in extra:
        if name == "knn":
            pro += [f"knn_id = targets[{k}]", f"knn_depth = targets[{k + 1}]"]
            k += 2
        else:
            tg_index[name] = f"tg{k}"
            pro.append(f"tg{k} = targets[{k}]")
            k += 1
    knn = []
    if "knn" in builtin_names:
        # The K nearest fragments of the pixel whatever the depth test, nearest first; a fragment
        # that ties with a stored one goes after it, so the order is submission order on ties.
        knn = ["kd = np.float32(dlin)",
               "kl = knn_depth.shape[2] - 1",
               "if kd < knn_depth[py, px, kl]:",
               "    kj = kl",
               "    while kj > 0 and knn_depth[py, px, kj - 1] > kd:",
               "        knn_depth[py, px, kj] = knn_depth[py, px, kj - 1]",
               "        knn_id[py, px, kj] = knn_id[py, px, kj - 1]",
               "        kj -= 1",
               "    knn_depth[py, px, kj] = kd",
               "    knn_id[py, px, kj] = np.int32(pid)"]

    # Depth test: at the centre, or per sample (MSAA: coverage ``cv`` and depth per sample, the
    # mask ``m`` of samples that pass).
    depth_code: list[str] = []
    span = "                xl, xr = row_span(bx0, bx1, a0, c0, a1, c1, a2, c2)"
    coverage = ""
    if S == 1:
        if st.depth_func is not None:
            cond = DEPTH_FUNCS[st.depth_func].format(z="zb", d="depth[py, px]")
            enc = _DEPTH_ENCODE[st.depth_format].format(z="z")
            depth_code = [f"zb = {enc}", f"if not ({cond}):", "    continue"]
            if st.depth_write:
                depth_code.append("depth[py, px] = zb")
    else:
        half = raster.SUBPIXEL // 2
        pos = raster.MSAA4_POSITIONS
        for s, (ox, oy) in enumerate(pos):
            for e in range(3):
                load += f"\n            e{e}_{s} = (d{e} * {oy - half} + a{e} * {ox - half}) // SUBPIXEL"
        load += ("\n            dzx = fa0 * z0 + fa1 * z1 + fa2 * z2"
                 "\n            dzy = fb0 * z0 + fb1 * z1 + fb2 * z2")
        for s, (ox, oy) in enumerate(pos):
            load += f"\n            zo{s} = dzx * {(ox - half) / raster.SUBPIXEL!r} + dzy * {(oy - half) / raster.SUBPIXEL!r}"
        # One span per row that holds every pixel with a covered sample: each edge taken at its
        # most permissive sample offset (a superset of the union; ``cv`` below is exact).
        for e in range(3):
            load += f"\n            em{e} = max(max(e{e}_0, e{e}_1), max(e{e}_2, e{e}_3))"
        span = "                xl, xr = row_span(bx0, bx1, a0, c0 + em0, a1, c1 + em1, a2, c2 + em2)"
        cov = [f"E{e} = a{e} * px + c{e}" for e in range(3)]
        cov.append("cv = (" + "\n      | ".join(
            f"(np.int64((E0 + e0_{s} >= 0) & (E1 + e1_{s} >= 0) & (E2 + e2_{s} >= 0)) << {s})"
            for s in range(S)) + ")")
        cov += ["if cv == 0:", "    continue"]
        coverage = _lines(cov, 24)
        if st.depth_func is not None:
            depth_code = ["m = 0"]  # zr: the unclamped depth at the centre (template)
            enc = _DEPTH_ENCODE[st.depth_format].format(z="zs")
            for s in range(S):
                cond = DEPTH_FUNCS[st.depth_func].format(z="zb", d=f"depth[py, px, {s}]")
                depth_code += [f"if cv & {1 << s}:", f"    zs = min(max(zr + zo{s}, 0.0), 1.0)",
                               f"    zb = {enc}", f"    if {cond}:", f"        m |= {1 << s}"]
                if st.depth_write:
                    depth_code.append(f"        depth[py, px, {s}] = zb")
            depth_code += ["if m == 0:", "    continue"]
        else:
            depth_code = ["m = cv"]

    early: list[str] = []
    shade: list[str] = []
    # Built-in values are computed where the first consumer needs them: before the depth test for
    # the K-nearest list (it sees every fragment), else only for fragments that pass.
    if knn and not can_discard:
        early += pix + knn
        pix = []
    if not can_discard:
        early += depth_code
    if run_shader:
        args = "v, u" + (", (px + 0.5, fy, z, ws)" if fs_arity >= 3 else "") + (", dv" if fs_arity == 4 else "")
        shade.append(f"res = _pr_fs({args})")
        if can_discard:
            shade += ["if res is None:", "    continue"]
        # Unpacking (not indexing) is what Numba can lower once an optional result is known not None.
        def unpack(src: str, slot: int) -> None:
            n = fs_outs[slot]
            names = [f"o{slot}_{c}" for c in range(1 if n is None else n)]
            shade.append(f"{', '.join(names)}{',' if n == 1 else ''} = {src}")
        if len(fs_outs) == 1:
            unpack("res", 0)
        else:
            shade.append(", ".join(f"r{j}" for j in range(len(fs_outs))) + " = res")
            for j in range(len(fs_outs)):
                if any(slot == j for _, slot, _ in st.outputs):
                    unpack(f"r{j}", j)
    else:
        interp = [f"{I24}pass"]
    if can_discard:
        if knn:
            shade += pix + knn
            pix = []
        shade += depth_code
    shade += pix
    values: list[str] = []
    writes: list[str] = []
    idx = "py, px" if S == 1 else "py, px, s"
    for name, slot, fmt in st.outputs:
        if name == "knn":
            continue
        if slot >= 0:
            n = fs_outs[slot]
            comps = [f"o{slot}_{c}" for c in range(1 if n is None else n)]
            if len(comps) == 3 and (name == "color" or fmt == "rgba8"):
                comps.append("1.0")
        else:
            comps = bcomps[name]
        if name == "color":
            v, w = _color_store_code(comps, st, idx)
        else:
            v, w = _target_store_code(tg_index[name], fmt, comps, idx)
        values += v
        writes += w
    if S > 1 and writes:
        # The values once per pixel (one shading), then the writes per covered sample that passed.
        writes = [f"for s in range({S}):", "    if (m >> s) & 1:"] + ["        " + x for x in writes]
    shade += values + writes
    load += "".join("\n            " + x.replace("\n", "\n            ") for x in tri_setup)
    return raster.RASTER_TEMPLATE.format(
        prologue=_lines(pro, 4) or "    pass", load=load, weights=weights, interp="\n".join(interp),
        span=span, coverage=coverage or f"{I24}pass", early=_lines(early, 24) or f"{I24}pass",
        shade=_lines(shade, 24) or f"{I24}pass")


_HEADER = '''"""Generated by pyraster: one compiled program variant. Do not edit; delete to recompile.

vertex shader:   {vs}
fragment shader: {fs}
"""
import math
from collections import namedtuple

import numpy as np
from numba import njit as _numba_njit

from pyraster.stages.raster import SUBPIXEL, edge_setup, row_span


def _pr_njit(fn=None, **options):
    # GLSL semantics, and 5x faster spans: x / 0 gives inf instead of a checked ZeroDivisionError.
    options.setdefault("error_model", "numpy")
    return _numba_njit(fn, **options) if fn is not None else _numba_njit(**options)


njit = _pr_njit

# Filled in by pyraster when it generates this module: the shader dispatchers it already compiled
# while typing them, and the namedtuple classes it typed them with. A process that only loads
# this module from the cache finds it empty and builds its own.
_PR_PRESET = globals().get("_PR_PRESET", {{}})
'''


_lock = threading.Lock()
_loaded: dict[str, Variant] = {}


_uniform_classes: dict[tuple[str, ...], type] = {}


def _uniform_class(names: tuple[str, ...]) -> type:
    """One namedtuple class per set of names: a new class per draw would defeat numba.typeof's cache."""
    cls = _uniform_classes.get(names)
    if cls is None:
        cls = _uniform_classes[names] = collections.namedtuple("_PrUniforms", names)
    return cls


def compile_variant(vs, fs, attr_spec: tuple[tuple[str, int], ...], uniform_values: dict,
                    state: State) -> Variant:
    """The compiled variant for these shaders, inputs and state: from memory, disk, or compiled now.

    ``attr_spec`` lists (name, width) of the attributes the vertex shader reads; ``uniform_values``
    holds the converted uniforms (the ones the shaders read).
    """
    uniform_names = tuple(sorted(uniform_values))
    utype = numba.typeof(_uniform_class(uniform_names)(**uniform_values))
    vsrc = _source_for(vs, "vs")
    fsrc = _source_for(fs, "fs")
    fs_outputs = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))  # declared by @fragment
    key_text = "\n".join([_FINGERPRINT, vsrc.text, fsrc.text, repr(attr_spec), repr(uniform_names),
                          str(utype), repr(state), repr(fs_outputs)])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:20]
    with _lock:
        if key in _loaded:
            return dataclasses.replace(_loaded[key], compiled_now=False)
        modname = f"pyraster_k{key}"
        folder = cache_dir()
        path = folder / f"{modname}.py"
        compiled_now = False
        preset: dict = {}
        spec = importlib.util.spec_from_file_location(modname, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[modname] = mod  # Numba's cache finds the module's globals and types by name
        if not path.exists():
            try:
                src, preset = _generate(vs, fs, vsrc, fsrc, attr_spec, uniform_values, state, modname,
                                        mod.__dict__)
            except BaseException:
                del sys.modules[modname]
                raise
            folder.mkdir(parents=True, exist_ok=True)
            # a name of its own: processes of two machines sharing the folder may have one pid
            tmp = path.with_name(f"{path.name}.{os.getpid()}-{os.urandom(4).hex()}.tmp")
            tmp.write_text(src)
            os.replace(tmp, path)  # atomic: concurrent processes never import a half-written file
            compiled_now = True
        mod._PR_PRESET = preset
        spec.loader.exec_module(mod)
        meta = mod._PR_META
        var = Variant(mod, key, path, uniform_names, meta["nvar"], meta["can_discard"], compiled_now)
        _loaded[key] = var
        return var


def _check_outputs(fs, fdef, fret, base, state: State) -> list:
    """Per fragment shader output, its length (None for a scalar), checked against the formats
    of the attachments it is written to; raises ShaderError naming the shader otherwise."""
    from ..targets.framebuffer import ATTACHMENT_FORMATS

    names = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))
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
        elif isinstance(t, nbtypes.BaseTuple) and all(isinstance(e, (nbtypes.Number, nbtypes.Boolean)) for e in t):
            outs.append(len(t))
        else:
            outs.append(-1)  # refused below if written
    if len(names) == 1 and outs[0] is None and isinstance(fret, nbtypes.Optional):
        # Numba can take an optional result apart only by unpacking a tuple
        raise ShaderError(f"{shader} can discard, so it must return its one number as a 1-tuple, "
                          f"(value,), or None; it returns {fret}")
    for name, slot, fmt in state.outputs:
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


def _generate(vs, fs, vsrc: _Source, fsrc: _Source, attr_spec, uniform_values, state,
              modname: str, ns: dict) -> tuple[str, dict]:
    """Type the shaders and write the variant's module source; returns (source, preset)."""
    # The classes belong to the generated module (Numba's cache pickles them by module and name).
    AT = collections.namedtuple("_PrAttributes", [n for n, _ in attr_spec], module=modname)
    UT = collections.namedtuple("_PrUniforms", sorted(uniform_values), module=modname)
    uniform_names = UT._fields
    atype = numba.typeof(AT(*[0.0 if w == 0 else (0.0,) * w for _, w in attr_spec]))
    utype = numba.typeof(UT(**uniform_values))
    items = _merge(vsrc, fsrc)
    disps = _phase1_namespace(items, ns)
    vdisp, fdisp = disps["_pr_vs"], disps["_pr_fs"]
    vret = _type_function(vs, vdisp, (atype, utype), "vertex")
    if _is_vec_of(vret, 4):
        pos_only, vstruct = True, []
    elif isinstance(vret, nbtypes.BaseTuple) and len(vret) == 2 and _is_vec_of(vret[0], 4):
        pos_only = False
        vstruct = _struct_of(vret[1], "varyings")
    else:
        raise ShaderError(f"vertex shader {pyfunc(vs).__qualname__!r} ({where(vs)}) must return a "
                          f"clip-space position (x, y, z, w), or (position, varyings); it returns {vret}")
    # Which varyings the fragment shader reads.
    fdef = function_ast(fs)
    fparams = params(fdef)
    if len(fparams) not in (2, 3, 4):
        raise ShaderError(f"fragment shader {fdef.name!r} ({where(fs)}) must take (varyings, uniforms"
                          "[, frag_coord[, derivatives]])")
    ngroups = 1 if vstruct is None else len(vstruct)
    used = _subscript_uses(fdef, fparams[0]) if vstruct is not None else None
    used_groups = set(range(ngroups)) if used is None else {g for g in used if 0 <= g < ngroups}
    if pos_only:
        used_groups = set()
    vstruct_t = _float_type(vstruct) if not pos_only else nbtypes.Tuple([])
    ftypes = [vstruct_t, utype] + ([nbtypes.UniTuple(nbtypes.float64, 4)] if len(fparams) >= 3 else [])
    if len(fparams) == 4:
        ftypes.append(nbtypes.UniTuple(vstruct_t, 2))  # (d/dx, d/dy) of the varyings
    fret = _type_function(fs, fdisp, tuple(ftypes), "fragment")
    can_discard = isinstance(fret, nbtypes.Optional)
    base = fret.type if can_discard else fret
    fs_outs = _check_outputs(fs, fdef, fret, base, state)
    vcode, nvar = _vertex_code(attr_spec, pos_only, vstruct, used_groups)
    rcode = _raster_code(vstruct, pos_only, used_groups, nvar, len(fparams), fs_outs, can_discard,
                         state)
    meta = {"nvar": nvar, "can_discard": can_discard, "fs_outputs": fs_outs, "varyings": str(vstruct_t),
            "used_groups": sorted(used_groups)}
    parts = [
        _HEADER.format(vs=where(vs), fs=where(fs)),
        _items_code(items),
        f"_PrAttributes = _PR_PRESET.get('_PrAttributes') or "
        f"namedtuple('_PrAttributes', {[n for n, _ in attr_spec]!r})",
        f"_PrUniforms = _PR_PRESET.get('_PrUniforms') or namedtuple('_PrUniforms', {list(uniform_names)!r})",
        f"_PR_META = {meta!r}",
        vcode,
        rcode,
    ]
    preset = dict(disps, _PrAttributes=AT, _PrUniforms=UT)
    return "\n\n".join(parts) + "\n", preset
