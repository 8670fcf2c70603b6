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
4. ``cache.py``: two modules written to the cache folder, each under a key hashing everything
   it depends on, checked and imported: the tile kernel's (``pyraster_k{key}``: all of the
   above), and the vertex kernel's (``pyraster_v{vkey}``: the vertex shader, the input types and
   which varyings the fragment shader reads, ``variant_keys``), so that a fragment shader edit
   reuses the compiled vertex kernel. Their kernels use ``cache=True``, so a new process loads
   the machine code from disk instead of compiling. The shader copies are typed in the tile
   module's namespace and its kernel calls those same dispatchers; the vertex module types its
   own copy of the vertex shader (its classes must be its own for Numba's cache to load it in a
   process that never made the other module), so a vertex shader edit types it twice.

The kernels are plain ``nogil`` functions over a share of the work; ``parallel.py`` runs them.
The names other modules use are importable from here (``State``, ``Variant``, ``compile_variant``,
``ShaderError``, ``cache_dir``, ``BUILTINS``, ``BUILTIN_NEEDS``, ``DEPTH_FUNCS``, ``packed_color``
and the analysis helpers ``program.py`` uses).
"""
from __future__ import annotations

import collections
import dataclasses
import threading
import warnings
from pathlib import Path
from typing import Any, Optional

import numba

from ..stages import assembly, parallel
from ..targets.blend import Blend
from . import cache, codegen, shader_types
from .analysis import (
    ShaderError,
    attribute_uses,
    function_ast,
    merge,
    params,
    pyfunc,
    source_for,
    subscript_uses,
    where,
)
from .cache import cache_dir
from .codegen import BUILTIN_NEEDS, BUILTINS, DEPTH_FUNCS

__all__ = ["State", "Variant", "compile_variant", "variant_keys", "module_source", "packed_color",
           "ShaderError", "cache_dir", "BUILTINS", "BUILTIN_NEEDS", "DEPTH_FUNCS",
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
    """A compiled program variant: the generated modules' kernels and what drives them."""
    module: Any  # the tile kernel's module (and the uniforms' class)
    vertex_module: Any  # the vertex kernel's, shared by the fragment shaders reading the same varyings
    key: str
    path: Path  # the generated module, for the curious
    uniform_names: tuple[str, ...]
    nvar: int  # stored varying floats per vertex
    can_discard: bool
    compiled_now: bool

    def vertex(self, n: int, *args) -> None:
        """Run the vertex stage on ``n`` vertices; ``args`` end with (uniforms, pos_out, var_out)."""
        *attrs, u, pos_out, var_out = args
        # The vertex module has a uniforms class of its own (its cached kernel is typed on it).
        u = self.vertex_module._PrUniforms(*u)
        parallel.run(self.vertex_module._pr_vertex, n, *attrs, u, pos_out, var_out, items=n,
                     grain=assembly.PARALLEL_GRAIN)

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


def compile_variant(vs, fs, attr_spec: tuple[tuple[str, int], ...], uniform_values: dict,
                    state: State) -> Variant:
    """The compiled variant for these shaders, inputs and state: from memory, disk, or compiled now.

    ``attr_spec`` lists (name, width) of the attributes the vertex shader reads; ``uniform_values``
    holds the converted uniforms (the ones the shaders read).
    """
    uniform_names = tuple(sorted(uniform_values))
    utype = numba.typeof(_uniform_class(uniform_names)(**uniform_values))
    key, vkey = variant_keys(vs, fs, attr_spec, uniform_names, str(utype), state)
    with _lock:
        if key in _loaded:
            return dataclasses.replace(_loaded[key], compiled_now=False)
        var = _build(vs, fs, attr_spec, uniform_values, state, key, vkey)
        _loaded[key] = var
        return var


def variant_keys(vs, fs, attr_spec, uniform_names: tuple[str, ...], utype: str,
                 state: State) -> tuple[str, str]:
    """(the key of the variant's tile-kernel module, the key of its vertex-kernel module).

    The vertex kernel depends on the vertex shader, the input types and which varyings it stores:
    of the fragment shader, only the groups ``v[i]`` it reads (``subscript_uses``, from its syntax,
    before anything is typed). A fragment shader edit that reads the same varyings therefore finds
    the vertex kernel compiled already.
    """
    fs_outputs = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))  # declared by @fragment
    vs_text = source_for(vs, "vs").text
    key = cache.variant_key([vs_text, source_for(fs, "fs").text, repr(attr_spec), repr(uniform_names),
                             utype, repr(state), repr(fs_outputs)])
    fparams = params(function_ast(fs))
    reads = subscript_uses(function_ast(fs), fparams[0]) if fparams else None
    vkey = cache.variant_key(["vertex kernel", vs_text, repr(attr_spec), repr(uniform_names), utype,
                              repr(None if reads is None else sorted(reads))])
    return key, vkey


def _build(vs, fs, attr_spec, uniform_values: dict, state: State, key: str, vkey: str) -> Variant:
    """Load (or generate, write and load) the two modules of a variant not in memory yet."""
    mod, path = cache.open_module(key)
    src = cache.read_module(path, key)
    generated = None
    if src is None or not _run(mod, {}, src, path):
        generated = _generate(vs, fs, attr_spec, uniform_values, state, mod, path, key)
        _run(mod, generated[1], generated[0], None)
    vmod, vnew = _vertex_module(vs, fs, attr_spec, uniform_values, state, vkey,
                                generated[2] if generated else None)
    meta = mod._PR_META
    if vmod._PR_META["nvar"] != meta["nvar"]:  # both follow from the keys: a bug if they differ
        raise RuntimeError(f"pyraster: the vertex kernel {vmod.__name__} stores {vmod._PR_META['nvar']} "
                           f"varying floats, the tile kernel {mod.__name__} reads {meta['nvar']}")
    return Variant(mod, vmod, key, path, tuple(sorted(uniform_values)), meta["nvar"], meta["can_discard"],
                   generated is not None or vnew)


def _run(mod, preset: dict, src: str, path: Optional[Path]) -> bool:
    """Execute a module; a cached one (``path``) that fails is removed with a warning (False)."""
    try:
        cache.run_module(mod, preset, src)
        return True
    except Exception as e:
        if path is None:
            cache.forget_module(mod)
            raise
        warnings.warn(f"pyraster: the cached module {path} failed to run ({type(e).__name__}: {e}); "
                      "compiling it again", cache.CacheWarning, stacklevel=5)
        path.unlink(missing_ok=True)
        keep = {k: mod.__dict__[k] for k in ("__name__", "__spec__", "__loader__", "__file__")}
        mod.__dict__.clear()  # what ran of it goes: the module is made again in this object
        mod.__dict__.update(keep)
        return False


_vertex_modules: dict[str, Any] = {}


def _vertex_module(vs, fs, attr_spec, uniform_values: dict, state: State, vkey: str,
                   info: Optional[shader_types.ShaderInfo]) -> tuple[Any, bool]:
    """The vertex kernel's module of ``vkey`` (shared by fragment shaders reading the same
    varyings) and whether it was generated now. ``info``: the shaders' typing, when the tile
    kernel's module was just generated (else they are typed again, in a namespace of their own,
    only if the vertex module is not on disk)."""
    vmod = _vertex_modules.get(vkey)
    if vmod is not None:
        return vmod, False
    vmod, vpath = cache.open_module(vkey, prefix="pyraster_v")
    src = cache.read_module(vpath, vkey)
    # No preset: the vertex shader's copy is typed in this module's own namespace, so that its
    # classes belong to it (its cached kernel is shared by variants of other modules).
    new = src is None or not _run(vmod, {}, src, vpath)
    if new:
        if info is None:
            info, _ = _type(vs, fs, attr_spec, uniform_values, state, "pyraster_module_source", {})
        src = codegen.vertex_module_source(info, source_for(vs, "vs").items, attr_spec,
                                           tuple(sorted(uniform_values)), where(vs))
        cache.write_module(vpath, src, vkey)
        _run(vmod, {}, src, None)
    _vertex_modules[vkey] = vmod
    return vmod, new


def module_source(vs, fs, attr_spec: tuple[tuple[str, int], ...], uniform_values: dict,
                  state: State) -> str:
    """The code ``compile_variant`` generates for these inputs, made anew, in one module (a draw
    compiles it as two: the tile kernel's and the vertex kernel's): the shaders are typed (in a
    namespace of their own), nothing is written, no kernel is compiled. For reading the
    generated code, and for tests/test_codegen.py."""
    info, _ = _type(vs, fs, attr_spec, uniform_values, state, "pyraster_module_source", {})
    items = merge(source_for(vs, "vs"), source_for(fs, "fs"))
    return codegen.module_source(info, items, attr_spec, tuple(sorted(uniform_values)), state, where(vs),
                                 where(fs))


def _generate(vs, fs, attr_spec, uniform_values, state: State, mod, path: Path,
              key: str) -> tuple[str, dict, shader_types.ShaderInfo]:
    """Type the shaders in the namespace of ``mod`` and write its (tile kernel's) module to
    ``path``; returns (source, preset, ShaderInfo). Undoes ``open_module`` if that fails."""
    try:
        info, preset = _type(vs, fs, attr_spec, uniform_values, state, mod.__name__, mod.__dict__)
        items = merge(source_for(vs, "vs"), source_for(fs, "fs"))
        src = codegen.tile_module_source(info, items, attr_spec, tuple(sorted(uniform_values)), state,
                                         where(vs), where(fs))
    except BaseException:
        cache.forget_module(mod)
        raise
    cache.write_module(path, src, key)
    return src, preset, info


def _type(vs, fs, attr_spec, uniform_values, state: State, modname: str, ns: dict):
    """Type both shaders in ``ns`` (module ``modname``'s namespace): (ShaderInfo, preset)."""
    items = merge(source_for(vs, "vs"), source_for(fs, "fs"))
    return shader_types.type_program(vs, fs, items, attr_spec, uniform_values, state.outputs, modname, ns)
