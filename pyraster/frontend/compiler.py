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

from ..stages import assembly, parallel
from ..targets.blend import Blend
from . import cache, codegen, shader_types
from .analysis import ShaderError, attribute_uses, function_ast, merge, params, pyfunc, source_for, where
from .cache import cache_dir
from .codegen import BUILTIN_NEEDS, BUILTINS, DEPTH_FUNCS
from .shader_types import as_uniform
from .vectors import as_shader_value

__all__ = ["State", "Variant", "compile_variant", "module_source", "packed_color", "ShaderError",
           "as_uniform",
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
    # Whether counter-clockwise triangles face front, for gl_FrontFacing; None when the fragment
    # shader does not read it (so that other programs do not compile per front face).
    front_ccw: Optional[bool] = None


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
    needs_parent: bool = False  # the tile kernel reads each triangle's user triangle (flat, built-ins)

    def vertex(self, n: int, *args) -> None:
        """Run the vertex stage on ``n`` vertices."""
        parallel.run(self.module._pr_vertex, n, *args, items=n, grain=assembly.PARALLEL_GRAIN)

    def raster(self, *args, tiles: int) -> None:
        """Run the tile kernel; ``tiles`` is the number of tiles with work."""
        parallel.run(self.module._pr_raster, *args, items=tiles)

    def uniforms(self, values: dict):
        return self.module._PrUniforms(**{k: as_shader_value(values[k]) for k in self.uniform_names})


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
    uniform_values = {k: as_shader_value(v) for k, v in uniform_values.items()}  # vectors, matrices
    utype = numba.typeof(_uniform_class(uniform_names)(**uniform_values))
    fs_outputs = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))  # declared by @fragment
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
        var = Variant(mod, key, path, uniform_names, meta["nvar"], meta["can_discard"], compiled_now,
                      meta.get("needs_parent", False))
        _loaded[key] = var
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
