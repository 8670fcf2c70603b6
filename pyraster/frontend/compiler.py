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

Tiers (``tiers.py``): a variant whose full tile kernel is neither compiled nor on disk, of a
pipeline state some other program was drawn with (a shader edit), draws by the quick tier's
tile kernel (one per state and varyings layout, ``pyraster_q{key}``, compiled once per machine)
calling the tile module's ``_pr_shade`` through a pointer; its full kernel is compiled by the
background compiler (``_Background``) and replaces the quick one. ``_interfaces`` in
``shader_types.py`` keeps what typing learned of each vertex shader, so an edit of the
fragment shader types only the fragment shader.

The kernels are plain ``nogil`` functions over a share of the work; ``parallel.py`` runs them.
The names other modules use are importable from here (``State``, ``Variant``, ``compile_variant``,
``ShaderError``, ``cache_dir``, ``BUILTINS``, ``BUILTIN_NEEDS``, ``DEPTH_FUNCS``, ``packed_color``
and the analysis helpers ``program.py`` uses).
"""
from __future__ import annotations

import ast
import atexit
import collections
import contextlib
import dataclasses
import os
import threading
import time
import warnings
from pathlib import Path
from typing import Any, Optional

import numba
import numba.core.errors
import numba.core.event
import numpy as np

from ..resources.render_textures import SamplerSpec
from ..resources.textures import TextureSpec
from ..stages import assembly, parallel, raster
from ..targets.blend import Blend
from . import cache, codegen, shader_types, tiers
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
from .shader_types import as_uniform
from .vectors import as_shader_value

__all__ = ["State", "Variant", "compile_variant", "variant_keys", "forget_variant", "module_source",
           "packed_color", "ShaderError", "as_uniform", "cache_dir", "BUILTINS", "BUILTIN_NEEDS",
           "DEPTH_FUNCS", "TIERED", "wait_compiles",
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
    # glPolygonOffset: the kernel adds factor * DZ + r * units (``codegen.depth_offset``) to each
    # triangle's window depth; the two numbers arrive at draw time, so changing them compiles nothing.
    depth_offset: bool = False
    # An 8-bit stencil test before the depth test (``codegen.stencil_depth_test``); its functions,
    # operations, reference and masks arrive at draw time (``targets.stencil``).
    stencil: bool = False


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
    needs_parent: bool = False  # the tile kernel reads each triangle's user triangle (flat, built-ins)
    point_size_column: Optional[int] = None  # the stored varying column of gl_PointSize, if written
    flat_columns: Optional[dict] = None  # {"flat_last": [columns], "flat_first": [...]}, if any
    # The tiers' state of the tile and the vertex kernel (``_Tier``), shared by the copies of
    # this variant (the lookup memo's).
    raster_tier: Optional[_Tier] = None
    vertex_tier: Optional[_Tier] = None

    def vertex(self, n: int, *args) -> None:
        """Run the vertex stage on ``n`` vertices; ``args`` end with (uniforms, pos_out, var_out)."""
        # ``args`` end with the uniforms as a plain tuple: the vertex kernel makes the vertex
        # module's own ``_PrUniforms`` from it (see ``uniforms``).
        kernel = self.vertex_module._pr_vertex
        # compiled already (or a plain function: no JIT). ``overloads`` is the dispatcher's dict;
        # its ``signatures`` property rebuilds the list and hashes every argument type, 12-24 us
        # a draw for these kernels' tuple types.
        if getattr(kernel, "overloads", True):
            parallel.run(kernel, n, *args, items=n, grain=assembly.PARALLEL_GRAIN)
            return
        quick = self.vertex_tier.quick(kernel, (n,) + args, self._quick_vertex) if self.vertex_tier else None
        if quick is not None:
            qkernel, pointer = quick
            if self.vertex_tier.run(lambda: parallel.run(qkernel, n, *args, pointer, items=n,
                                                         grain=assembly.PARALLEL_GRAIN)):
                return
        with quiet_inlining():  # the first call compiles (or loads) the kernel
            parallel.run(kernel, n, *args, items=n, grain=assembly.PARALLEL_GRAIN)

    def raster(self, *args, tiles: int) -> None:
        """Run the tile kernel; ``tiles`` is the number of tiles with work. Until the full tier's
        kernel is compiled (or loaded), a draw may run the quick tier's (``tiers.py``, ``_Tier``)."""
        kernel = self.module._pr_raster
        if getattr(kernel, "overloads", True):
            parallel.run(kernel, *args, items=tiles)
            return
        quick = self.raster_tier.quick(kernel, args, self._quick_raster) if self.raster_tier else None
        if quick is not None:
            qkernel, pointer = quick
            qargs = args[:_TARGETS] + (args[_TARGETS] + (pointer,),) + args[_TARGETS + 1:]
            if self.raster_tier.run(lambda: parallel.run(qkernel, *qargs, items=tiles)):
                return
        with quiet_inlining():
            parallel.run(kernel, *args, items=tiles)

    def compile_raster(self, *args) -> None:
        """Compile (or load) now the tile kernel that ``raster(*args)`` would run, without running
        it: the tier is decided as ``raster`` decides it, from the arguments' types."""
        kernel = self.module._pr_raster
        if getattr(kernel, "overloads", True):
            return
        tier = self.raster_tier
        if tier is not None and tier.quick(kernel, args, self._quick_raster) is not None:
            return  # the quick tier draws: its kernel is loaded at its first call
        with quiet_inlining():
            kernel.compile((numba.int64, numba.int64) + tuple(numba.typeof(a) for a in args))

    def _quick_raster(self, sig: tuple):
        """The pointer to this program's compiled ``_pr_shade`` for the quick tile kernel;
        ``sig``, the tile kernel's argument types."""
        meta = self.module._PR_META
        if "_pr_shade" not in self.module.__dict__:
            return None
        argtypes = shader_types.shade_argtypes(sig[2 + _UT], meta["shade_floats"], meta["fs_inputs"])
        return _shade_pointer(self.module._pr_shade, argtypes)

    def _quick_vertex(self, sig: tuple):
        """The pointer to this program's compiled ``_pr_vshade`` for the quick vertex kernel;
        ``sig``, the vertex kernel's argument types (..., ut, pos_out, var_out)."""
        meta = self.module._PR_META
        argtypes = shader_types.vshade_argtypes(sig[-3], meta["attr_widths"], len(meta["vs_inputs"]))
        return _shade_pointer(self.module._pr_vshade, argtypes)

    def uniforms(self, values: dict) -> tuple:
        """The uniforms as the kernels take them: a plain tuple in ``uniform_names`` order (the
        values as shaders see them: vectors, matrices), which each kernel makes its
        ``_PrUniforms`` from. Not the namedtuple itself: Numba's dispatcher fingerprints a
        namedtuple by its fields alone, so a second module's class of the same shape (every
        program after the first with these uniform names) missed the fast path and took
        80-260 us per kernel call to resolve in Python."""
        return tuple(as_shader_value(values[k]) for k in self.uniform_names)


@contextlib.contextmanager
def quiet_inlining():
    """Ignore Numba's ``NumbaIRAssumptionWarning`` "variable '...' is not in scope" while pyraster
    compiles its own kernels, and nothing else.

    Numba's IR inlining (``overload(..., inline="always")``, glsl.py's samplers) renames the
    callee's SSA phi variables (``impl_v185__vphi466_0_2.3``) into the caller without declaring
    them in its scope; the caller's SSA pass then reports each as a pedantic-check warning, a
    dozen for ``shaders/pbr.py``'s five samplers. The variables are assigned before use (the
    check is about the scope's bookkeeping), and the kernels' output is tested pixel by pixel,
    so the warning says nothing to a user; other warnings still show.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"variable '.*' is not in scope",
                                category=numba.core.errors.NumbaIRAssumptionWarning)
        yield


# Tiered compilation (tiers.py). PYRASTER_TIERED=0: every program's first draw compiles its
# full kernel, as before tiers. The full kernel of a program drawn by the quick tier compiles in
# the background once no program has been compiled for BACKGROUND_DELAY seconds.
TIERED = os.environ.get("PYRASTER_TIERED", "1") != "0"
BACKGROUND_DELAY = 2.0

# where the tile kernel's ``targets`` and ``ut`` are in Variant.raster's ``args`` (after part, nparts)
_RASTER_PARAMS = [p.strip() for p in raster.RASTER_TEMPLATE.split("def _pr_raster(", 1)[1].split(")", 1)[0]
                  .split(",")][2:]
_TARGETS = _RASTER_PARAMS.index("targets")
_UT = _RASTER_PARAMS.index("ut")


class _Tier:
    """Which tier one kernel of a variant runs, decided at its first draw: the full kernel when
    it is compiled or on disk; else the quick tier when its quick module was there before this
    variant was made (another program of the same pipeline state and layout was drawn: an
    edit), the full kernel then compiled by the background compiler; else (the first program of
    its kind) the full kernel, compiled now."""

    def __init__(self, quick_key: Optional[str], kind_seen: bool):
        self.lock = threading.Lock()
        self.quick_key = quick_key
        self.kind_seen = kind_seen
        self.decided = False
        self.pointer = None  # (quick kernel, ShaderPointer) once the quick tier is chosen
        self.error: Optional[BaseException] = None  # the background compile's

    def quick(self, kernel, args: tuple, make):
        """(quick kernel, pointer) for this draw, or None: run the full ``kernel``. ``args`` are
        the kernel's after (part, nparts); ``make(sig)`` gives the pointer, from the kernel's
        argument types."""
        with self.lock:
            if not self.decided:
                self.decided = True
                sig = (numba.int64, numba.int64) + tuple(numba.typeof(a) for a in args)
                if TIERED and self.quick_key and self.kind_seen and not tiers.load_cached(kernel, sig):
                    qmod = _quick_module(self.quick_key)
                    qkernel = getattr(qmod, kernel.py_func.__name__, None)
                    pointer = None
                    if qkernel is not None:
                        try:
                            with quiet_inlining():
                                pointer = make(sig)
                        except Exception:  # noqa: BLE001 - a bug of ours: the full tier draws it right
                            pointer = None
                    if pointer is not None:
                        self.pointer = qkernel, pointer
                        _background.submit(kernel, sig, self)
            if self.error is not None:
                self.pointer = None  # the full kernel compiles now, in this thread (and says why)
            return self.pointer

    def run(self, draw) -> bool:
        """Run ``draw`` (the quick kernel's); False, with a warning, when the quick kernel fails
        to compile (a bug of ours: the draw then runs the full kernel, which gives the same
        bytes). Errors of the shader at run time propagate."""
        try:
            with quiet_inlining():  # the quick kernel's first call may compile it
                draw()
            return True
        except numba.core.errors.NumbaError as e:
            with self.lock:
                self.pointer = None
            warnings.warn(f"pyraster: the quick tier's kernel did not compile ({type(e).__name__}: "
                          f"{str(e).splitlines()[0] if str(e) else ''}); drawing with the full kernel",
                          RuntimeWarning, stacklevel=4)
            return False


def _shade_pointer(dispatcher, argtypes: tuple) -> tiers.ShaderPointer:
    dispatcher.compile(argtypes)
    return tiers.ShaderPointer(dispatcher, argtypes)


_quick_modules: dict[str, Any] = {}
_quick_lock = threading.Lock()


def _quick_module(qkey: str):
    """The quick tier's module of ``qkey`` from memory or disk; None if not on disk."""
    with _quick_lock:
        qmod = _quick_modules.get(qkey)
        if qmod is not None:
            return qmod
        qmod, qpath = cache.open_module(qkey, prefix="pyraster_q")
        src = cache.read_module(qpath, qkey)
        if src is None or not _run(qmod, {}, src, qpath):
            cache.forget_module(qmod)
            return None
        _quick_modules[qkey] = qmod
        return qmod


class _Background(numba.core.event.Listener):
    """One daemon thread compiling the full kernels of variants drawn by the quick tier, the
    most recent first, once no other Numba compile has run for ``BACKGROUND_DELAY`` seconds (so
    that a burst of edits is not slowed by compiles of kernels it no longer draws: Numba compiles
    one function at a time, under one lock). It listens to Numba's compile events for that. At
    exit, a compile under way is finished (its machine code goes to Numba's disk cache) and the
    ones not started are dropped: the next process draws those programs by the quick tier again
    and queues them again."""

    def __init__(self):
        self.cond = threading.Condition()
        self.queue: list[tuple] = []
        self.last = time.monotonic()
        self.active = 0  # Numba compiles under way in other threads
        self.thread: Optional[threading.Thread] = None
        self.busy = False
        self.hurry = False  # wait_compiles: compile the queue now
        self.stopping = False

    # numba.core.event.Listener: any compile outside the worker postpones the next one
    def on_start(self, event) -> None:
        if threading.current_thread() is not self.thread:
            with self.cond:
                self.active += 1
                self.last = time.monotonic()

    def on_end(self, event) -> None:
        if threading.current_thread() is not self.thread:
            with self.cond:
                self.active = max(0, self.active - 1)
                self.last = time.monotonic()
                self.cond.notify_all()

    def submit(self, kernel, sig: tuple, tier: _Tier) -> None:
        with self.cond:
            self.queue.append((kernel, sig, tier))
            self.last = time.monotonic()
            if self.thread is None:
                numba.core.event.register("numba:compile", self)
                self.thread = threading.Thread(target=self._work, name="pyraster-compile", daemon=True)
                self.thread.start()
                atexit.register(self._stop)
            self.cond.notify_all()

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Wait until nothing is queued or compiling; False on timeout."""
        end = None if timeout is None else time.monotonic() + timeout
        with self.cond:
            while self.queue or self.busy:
                left = None if end is None else end - time.monotonic()
                if left is not None and left <= 0:
                    return False
                self.cond.wait(0.05 if left is None else min(left, 0.05))
        return True

    def _idle(self) -> float:
        return 0.0 if self.active else time.monotonic() - self.last

    def _work(self) -> None:
        while True:
            with self.cond:
                while not self.stopping and (not self.queue
                                             or (not self.hurry and self._idle() < BACKGROUND_DELAY)):
                    self.cond.wait(None if not self.queue else max(0.01, BACKGROUND_DELAY - self._idle()))
                if self.stopping:
                    return
                kernel, sig, tier = self.queue.pop()
                self.hurry = bool(self.queue) and self.hurry
                self.busy = True
            try:
                with quiet_inlining():
                    kernel.compile(sig)
            except BaseException as e:  # noqa: BLE001 - the draw thread compiles again and raises it
                tier.error = e
            finally:
                with self.cond:
                    self.busy = False
                    self.cond.notify_all()

    def _stop(self) -> None:
        with self.cond:
            self.stopping = True
            self.queue.clear()
            self.cond.notify_all()
            while self.busy:
                self.cond.wait()

    # os.fork: a child must not inherit a compile under way (Numba's compile lock would stay
    # held in it forever) nor a queue no thread of its own works on.
    def _before_fork(self) -> None:
        self.cond.acquire()  # held across the fork: the worker starts nothing meanwhile
        while self.busy:
            self.cond.wait()

    def _after_fork_parent(self) -> None:
        self.cond.release()

    def _after_fork_child(self) -> None:
        self.__init__()


_background = _Background()
if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_background._before_fork, after_in_parent=_background._after_fork_parent,
                        after_in_child=_background._after_fork_child)


def wait_compiles(timeout: Optional[float] = None) -> bool:
    """Compile now the full kernels of the programs drawn by the quick tier, and wait for them.

    A program of a pipeline state drawn before (a shader edit) draws at once by the quick tier;
    its full kernel compiles in the background once nothing else has compiled for two seconds
    (README, "Tiered compilation"). Call this before timing frames, or to have those kernels
    in the disk cache now.

    Parameters
    ----------
    timeout : float, optional
        Seconds to wait at most; None waits until they are compiled.

    Returns
    -------
    bool
        True when nothing is left to compile, False when ``timeout`` passed first.
    """
    with _background.cond:
        _background.hurry = bool(_background.queue)
        _background.cond.notify_all()
    return _background.wait(timeout)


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
        dt = v.dtype.descr if v.dtype.names else v.dtype.str  # a record array: its fields too
        return t, str(dt), v.ndim, fl.c_contiguous, fl.f_contiguous, fl.writeable, fl.aligned
    if isinstance(v, np.generic):
        return t
    if isinstance(v, tuple):  # the class too: a namedtuple types differently from a tuple
        return (t,) + tuple(_structure(x) for x in v)
    if t is TextureSpec or t is SamplerSpec:  # a texture uniform's last element: typed by its key
        return t, v.key()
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
    uniform_values = {k: as_shader_value(v) for k, v in uniform_values.items()}  # vectors, matrices
    fs_outputs = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))  # declared by @fragment
    memo = _memo_key(vs, fs, attr_spec, uniform_names, uniform_values, state, fs_outputs)
    hit = _memo.get(memo) if memo is not None else None
    if hit is not None:
        return hit
    utype = numba.typeof(_uniform_class(uniform_names)(**uniform_values))
    key, vkey = variant_keys(vs, fs, attr_spec, uniform_names, str(utype), state)
    with _lock:
        if key in _loaded:
            return dataclasses.replace(_loaded[key], compiled_now=False)
        with quiet_inlining():  # typing the shaders compiles them too
            var = _build(vs, fs, attr_spec, uniform_values, state, key, vkey)
        _loaded[key] = var
        if memo is not None:
            _memo[memo] = dataclasses.replace(var, compiled_now=False)
        return var


def forget_variant(key: str) -> Optional[Variant]:
    """Drop the variant of ``key`` from memory (and from the lookup memo), so that the next draw
    that needs it loads or compiles it again; returns it (None if it was not loaded)."""
    with _lock:
        var = _loaded.pop(key, None)
        for m in [m for m, v in _memo.items() if v.key == key]:
            del _memo[m]
    return var


def variant_keys(vs, fs, attr_spec, uniform_names: tuple[str, ...], utype: str,
                 state: State) -> tuple[str, str]:
    """(the key of the variant's tile-kernel module, the key of its vertex-kernel module).

    The vertex kernel depends on the vertex shader, the input types and which varyings it stores:
    of the fragment shader, only what its syntax says it reads of them (``varying_reads``, before
    anything is typed). A fragment shader edit that reads the same varyings therefore finds the
    vertex kernel compiled already.
    """
    fs_outputs = getattr(pyfunc(fs), "__pyraster_outputs__", ("color",))  # declared by @fragment
    vs_text = source_for(vs, "vs").text
    key = cache.variant_key([vs_text, source_for(fs, "fs").text, repr(attr_spec), repr(uniform_names),
                             utype, repr(state), repr(fs_outputs)])
    vkey = cache.variant_key(["vertex kernel", vs_text, repr(attr_spec), repr(uniform_names), utype,
                              varying_reads(fs)])
    return key, vkey


def varying_reads(fs) -> str:
    """Everything in the fragment shader's syntax that decides which varyings are stored: the
    varyings parameter's subscripts ``v[i]`` and names ``v.NAME`` (and whether it is used some
    other way), and for each later parameter (the built-ins, the derivatives) its subscripts,
    names and ``dv.dx.NAME`` chains. Two shaders alike in these store the same varyings."""
    fdef = function_ast(fs)
    ps = params(fdef)

    def uses(p: str) -> tuple:
        sub = subscript_uses(fdef, p)
        names, other = attribute_uses(fdef, p)
        return p, None if sub is None else sorted(sub), sorted(names), other

    chains = sorted({(n.value.value.id, n.value.attr, n.attr) for n in ast.walk(fdef)
                     if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Attribute)
                     and isinstance(n.value.value, ast.Name) and n.value.value.id in ps[2:]})
    return repr([uses(ps[0]) if ps else None] + [uses(p) for p in ps[2:]] + [chains])


def _build(vs, fs, attr_spec, uniform_values: dict, state: State, key: str, vkey: str) -> Variant:
    """Load (or generate, write and load) the two modules of a variant not in memory yet."""
    mod, path = cache.open_module(key)
    src = cache.read_module(path, key)
    generated = None
    seen = {"quick": True, "quick_vertex": True}  # loaded from disk: drawn before
    if src is None or not _run(mod, {}, src, path):
        generated = _generate(vs, fs, attr_spec, uniform_values, state, mod, path, key)
        _run(mod, generated[1], generated[0], None)
        seen = generated[3]
    vmod, vnew = _vertex_module(vs, fs, attr_spec, uniform_values, state, vkey,
                                generated[2] if generated else None)
    meta = mod._PR_META
    if vmod._PR_META["nvar"] != meta["nvar"]:  # both follow from the keys: a bug if they differ
        raise RuntimeError(f"pyraster: the vertex kernel {vmod.__name__} stores {vmod._PR_META['nvar']} "
                           f"varying floats, the tile kernel {mod.__name__} reads {meta['nvar']}")
    return Variant(mod, vmod, key, path, tuple(sorted(uniform_values)), meta["nvar"], meta["can_discard"],
                   generated is not None or vnew, meta.get("needs_parent", False),
                   meta.get("point_size_column"), meta.get("flat_columns"),
                   _Tier(meta.get("quick"), seen.get("quick", False)),
                   _Tier(meta.get("quick_vertex"), seen.get("quick_vertex", False)))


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
              key: str) -> tuple[str, dict, shader_types.ShaderInfo, dict]:
    """Type the shaders in the namespace of ``mod`` and write its (tile kernel's) module to
    ``path``, and its quick tier's modules if not there yet; returns (source, preset, ShaderInfo,
    whether each quick module was there, by its meta name). Undoes ``open_module`` if that fails."""
    try:
        info, preset = _type(vs, fs, attr_spec, uniform_values, state, mod.__name__, mod.__dict__)
        items = merge(source_for(vs, "vs"), source_for(fs, "fs"))
        quick = {"quick_vertex": codegen.quick_vertex_module_source(attr_spec, info)}
        if codegen.runs_shader(info, state):
            quick["quick"] = codegen.quick_module_source(info, state)
        keys = {name: cache.variant_key([name, qsrc]) for name, qsrc in quick.items()}
        meta = dict(keys, attr_widths=[w for _, w in attr_spec])
        src = codegen.tile_module_source(info, items, attr_spec, tuple(sorted(uniform_values)), state,
                                         where(vs), where(fs), meta)
    except BaseException:
        cache.forget_module(mod)
        raise
    cache.write_module(path, src, key)
    seen = {}
    for name, qkey in keys.items():
        qpath = cache.cache_dir() / f"pyraster_q{qkey}.py"
        seen[name] = qkey in _quick_modules or qpath.exists()
        if not seen[name]:
            cache.write_module(qpath, quick[name], qkey)
    return src, preset, info, seen


def _type(vs, fs, attr_spec, uniform_values, state: State, modname: str, ns: dict):
    """Type both shaders in ``ns`` (module ``modname``'s namespace): (ShaderInfo, preset)."""
    items = merge(source_for(vs, "vs"), source_for(fs, "fs"))
    return shader_types.type_program(vs, fs, items, attr_spec, uniform_values, state.outputs, modname, ns)
