"""Shader compilation: user functions to specialised, cached kernels. This file is only the glue.

Stage: none at draw time; this is the "driver" that builds the two stages that call user code.
Everything about specialisation lives in ``frontend/``, and nothing else knows how it works. A
draw asks ``compile_variant`` for the variant of its shaders, input types and ``State``; from
memory, from the disk cache, or made now in four steps, one module each:

1. ``analysis.py`` (Python ``ast``): which attributes and uniforms the shaders read, which
   varyings the fragment shader reads (only those are stored and interpolated), and their source
   with everything it uses, ready to be copied (refusing globals that cannot be frozen).
2. ``shader_types.py`` (Numba): the copies typed on the attribute and uniform types, the vertex
   shader to learn the structure of its varyings, the fragment shader to learn its outputs
   (checked against the formats of the attachments they go to) and whether it can discard.
   Errors here name the user's function and line (``ShaderError``).
3. ``codegen.py``: the variant's module source, with the vertex kernel and the tile kernel
   assembled from one generator per fixed-function sub-stage (into ``raster.py``'s template).
4. ``cache.py``: the module written to the cache folder under a key hashing everything it
   depends on, and imported. Its kernels use ``cache=True``, so a new process loads the machine
   code from disk instead of compiling. The shader copies are typed in that module's namespace
   and the kernels call those same dispatchers, so each shader is compiled once.

The kernels are plain ``nogil`` functions over a share of the work; ``parallel.py`` runs them.
The names other modules use are importable from here (``State``, ``Variant``, ``compile_variant``,
``ShaderError``, ``cache_dir``, ``BUILTINS``, ``BUILTIN_NEEDS``, ``DEPTH_FUNCS``, ``packed_color``
and the analysis helpers ``program.py`` uses).
"""
from __future__ import annotations

import collections
import dataclasses
import threading
from pathlib import Path
from typing import Any, Optional

import numba
import numpy as np

from ..stages import assembly, parallel
from ..targets.blend import Blend
from . import cache, codegen, shader_types
from .analysis import ShaderError, attribute_uses, function_ast, merge, params, pyfunc, source_for, where
from .cache import cache_dir
from .codegen import BUILTIN_NEEDS, BUILTINS, DEPTH_FUNCS

__all__ = ["State", "Variant", "compile_variant", "module_source", "packed_color", "ShaderError",
           "cache_dir", "BUILTINS", "BUILTIN_NEEDS", "DEPTH_FUNCS",
           # re-exported from analysis.py, for program.py and the draw
           "pyfunc", "where", "function_ast", "params", "attribute_uses"]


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
    precision: str = "float64"  # of interpolation and depth: "float64" | "float32" (Program's)


def packed_color(st: State) -> bool:
    """Whether the kernel writes whole RGBA8 pixels through a uint32 view of the colour buffer."""
    return codegen.packed_rgba8(st.color_format, st.color_mask)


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


_lock = threading.Lock()
_loaded: dict[str, Variant] = {}


_uniform_classes: dict[tuple[str, ...], type] = {}


def _uniform_class(names: tuple[str, ...]) -> type:
    """One namedtuple class per set of names: a new class per draw would defeat numba.typeof's cache."""
    cls = _uniform_classes.get(names)
    if cls is None:
        cls = _uniform_classes[names] = collections.namedtuple("_PrUniforms", names)
    return cls


# The variant lookup's memo: numba.typeof of the uniforms cost 150-300 us per draw (most of a
# small draw's lookup, docs/performance.md section 3). A uniform's structure below decides its
# Numba type, so (shaders, inputs' structure, state) -> variant skips typeof and the key's hash.
_memo: dict[tuple, Variant] = {}
_INT64 = (-2**63, 2**63)  # numba.typeof(int): int64 inside, uint64 (or an error) outside


class _Unkeyed(Exception):
    """A uniform whose Numba type its structure does not pin down here: no memo for that draw."""


def _structure(v) -> Any:
    """What numba.typeof reads of a converted uniform (``inputs.as_uniform``'s kinds), hashable."""
    t = type(v)
    if t is float or t is bool:
        return t
    if t is int:
        return t, _INT64[0] <= v < _INT64[1]
    if t is np.ndarray:
        fl = v.flags
        return t, v.dtype.str, v.ndim, fl.c_contiguous, fl.f_contiguous, fl.writeable, fl.aligned
    if isinstance(v, np.generic):
        return t
    if isinstance(v, tuple):  # the class too: a namedtuple types differently from a tuple
        return (t,) + tuple(_structure(x) for x in v)
    raise _Unkeyed


def _memo_key(vs, fs, attr_spec, uniform_names, uniform_values, state, fs_outputs) -> Optional[tuple]:
    try:
        return (vs, fs, attr_spec, uniform_names, state, fs_outputs,
                tuple(_structure(uniform_values[k]) for k in uniform_names))
    except (_Unkeyed, TypeError):  # TypeError: something unhashable
        return None


def compile_variant(vs, fs, attr_spec: tuple[tuple[str, int], ...], uniform_values: dict,
                    state: State) -> Variant:
    """The compiled variant for these shaders, inputs and state: from memory, disk, or compiled now.

    ``attr_spec`` lists (name, width) of the attributes the vertex shader reads; ``uniform_values``
    holds the converted uniforms (the ones the shaders read).
    """
    uniform_names = tuple(sorted(uniform_values))
    fs_outputs = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))  # declared by @fragment
    memo = _memo_key(vs, fs, attr_spec, uniform_names, uniform_values, state, fs_outputs)
    hit = _memo.get(memo) if memo is not None else None
    if hit is not None:
        return hit
    utype = numba.typeof(_uniform_class(uniform_names)(**uniform_values))
    key = cache.variant_key([source_for(vs, "vs").text, source_for(fs, "fs").text, repr(attr_spec),
                             repr(uniform_names), str(utype), repr(state), repr(fs_outputs)])
    with _lock:
        if key in _loaded:
            return dataclasses.replace(_loaded[key], compiled_now=False)
        mod, path = cache.open_module(key)
        compiled_now = False
        preset: dict = {}
        if not path.exists():
            try:
                src, preset = _generate(vs, fs, attr_spec, uniform_values, state, mod.__name__,
                                        mod.__dict__)
            except BaseException:
                cache.forget_module(mod)
                raise
            cache.write_module(path, src)
            compiled_now = True
        cache.run_module(mod, preset)
        meta = mod._PR_META
        var = Variant(mod, key, path, uniform_names, meta["nvar"], meta["can_discard"], compiled_now)
        _loaded[key] = var
        if memo is not None:
            _memo[memo] = dataclasses.replace(var, compiled_now=False)
        return var


def module_source(vs, fs, attr_spec: tuple[tuple[str, int], ...], uniform_values: dict,
                  state: State) -> str:
    """The source of the module ``compile_variant`` generates for these inputs, made anew: the
    shaders are typed (in a namespace of their own), nothing is written, no kernel is compiled.
    For reading the generated code, and for tests/test_codegen.py."""
    src, _ = _generate(vs, fs, attr_spec, uniform_values, state, "pyraster_module_source", {})
    return src


def _generate(vs, fs, attr_spec, uniform_values, state: State, modname: str, ns: dict) -> tuple[str, dict]:
    """Type the shaders in ``ns`` (module ``modname``'s namespace) and write the variant's module
    source; returns (source, preset)."""
    items = merge(source_for(vs, "vs"), source_for(fs, "fs"))
    info, preset = shader_types.type_program(vs, fs, items, attr_spec, uniform_values, state.outputs,
                                             modname, ns)
    src = codegen.module_source(info, items, attr_spec, tuple(sorted(uniform_values)), state, where(vs),
                                where(fs))
    return src, preset
