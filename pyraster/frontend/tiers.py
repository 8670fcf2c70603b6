"""Tiered compilation: a program's first image from kernels compiled once per pipeline state.

Stage: none at draw time but the call; the mechanism under ``compiler.Variant.raster`` and
``Variant.vertex``. A GPU driver links a pipeline fast first and optimises it in the background
(Vulkan's graphics pipeline libraries); pyraster does the same with two tiers of each of a
program variant's two kernels:

- the **full** tier, ``pyraster_k{key}._pr_raster`` and ``pyraster_v{key}._pr_vertex``: the
  shaders inlined into the kernels. Their compile was most of a shader edit's wait (2-4 s here:
  the fixed-function code around the shader is typed and lowered again for every shader);
- the **quick** tier, ``pyraster_q{key}._pr_raster`` and ``pyraster_q{key}._pr_vertex``: the same
  kernels with the shader call replaced by an indirect call through a ``ShaderPointer`` to
  ``_pr_shade`` or ``_pr_vshade``, small functions of the program's module that build the
  shader's arguments as the full kernels do and call the shader. A quick module's source
  depends on the pipeline state and the layout of the varyings (or attributes), not on the
  shaders, so it is compiled once and loaded from Numba's disk cache after that; an edit
  compiles only the shaders and these two functions.

Both tiers do the same operations on the same values, and nothing is compiled with fastmath (no
contraction, no reassociation), so inlining cannot change a rounding: their images are the same
bytes (``tests/test_tiers.py``). A quick frame costs 1.2x to 5.7x the full one on the bench's
rows (the call keeps a fill loop from being vectorised; ``benchmarks/profile/tier_frames.py``).

The call goes through Numba's own calling convention (``call``), as between two compiled
functions: an exception raised in the shader (a bounds-checked index) propagates as it does
inlined, where a C-ABI function pointer (Numba's first-class functions) would swallow it.
"""
from __future__ import annotations

from typing import Any

from numba import types
from numba.core import cgutils
from numba.core.imputils import fix_returning_optional
from numba.extending import NativeValue, intrinsic, models, register_model, typeof_impl, unbox

__all__ = ["ShaderPointerType", "ShaderPointer", "call", "load_cached"]


class ShaderPointerType(types.Type):
    """The Numba type of a ``ShaderPointer``: the signature of the function it points to (its
    argument types and return type), so that a kernel compiled for one signature takes every
    function of that signature."""

    def __init__(self, sig):
        self.sig = sig
        super().__init__(name=f"ShaderPointer({sig})")

    @property
    def key(self):
        return self.sig.return_type, tuple(self.sig.args)


register_model(ShaderPointerType)(models.OpaqueModel)


class ShaderPointer:
    """The address of a compiled overload of a Numba dispatcher, for ``call``.

    Parameters
    ----------
    dispatcher
        A ``numba.njit`` function, compiled already for ``argtypes``.
    argtypes
        The Numba types of its arguments (the overload's).

    The pointer keeps the dispatcher (and so its machine code) alive.
    """

    def __init__(self, dispatcher, argtypes: tuple):
        cres = dispatcher.overloads[tuple(argtypes)]
        self.dispatcher = dispatcher
        self.address = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
        if not self.address:
            raise RuntimeError(f"pyraster: no machine code for {cres.fndesc.llvm_func_name}")
        self.nbtype = ShaderPointerType(cres.signature)

    def __repr__(self) -> str:
        return f"<ShaderPointer {self.nbtype.sig} at {self.address:#x}>"


@typeof_impl.register(ShaderPointer)
def _typeof_pointer(val, c):
    return val.nbtype


@unbox(ShaderPointerType)
def _unbox_pointer(typ, obj, c):
    addr = c.pyapi.object_getattr_string(obj, "address")
    ptr = c.pyapi.long_as_voidptr(addr)
    c.pyapi.decref(addr)
    return NativeValue(ptr)


@intrinsic
def call(typingctx, pointer, args):
    """``call(pointer, (a, b, ...))``: the function ``pointer`` points to, on those arguments,
    whose types must be its signature's."""
    if not isinstance(pointer, ShaderPointerType) or not isinstance(args, types.BaseTuple):
        return None
    fsig = pointer.sig
    if tuple(args) != tuple(fsig.args):
        return None  # Numba then reports the argument types it was given

    def codegen(context, builder, sig, llargs):
        fnty = context.call_conv.get_function_type(fsig.return_type, fsig.args)
        fn = builder.bitcast(llargs[0], fnty.as_pointer())
        vals = [builder.extract_value(llargs[1], i) for i in range(len(fsig.args))]
        status, res = context.call_conv.call_function(builder, fn, fsig.return_type, fsig.args, vals)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return fix_returning_optional(context, builder, fsig, status, res)

    return fsig.return_type(pointer, args), codegen


def load_cached(dispatcher, argtypes: tuple) -> bool:
    """Whether ``dispatcher`` has machine code for ``argtypes``: compiled in this process, or now
    loaded from Numba's disk cache (``cache=True``); never compiles.

    This is the first half of Numba's ``Dispatcher.compile`` (as of numba 0.59 to 0.68), which
    has no public "load only"; without those internals it answers False (the caller compiles)."""
    from numba.core.compiler_lock import global_compiler_lock

    if tuple(argtypes) in dispatcher.overloads:
        return True
    cache: Any = getattr(dispatcher, "_cache", None)
    if cache is None or not hasattr(cache, "load_overload"):
        return False
    with global_compiler_lock:
        if tuple(argtypes) in dispatcher.overloads:
            return True
        cres = cache.load_overload(tuple(argtypes), dispatcher.targetctx)
        if cres is None:
            return False
        hits = getattr(dispatcher, "_cache_hits", None)
        if hits is not None:  # as Dispatcher.compile counts them (its ``stats``)
            hits[tuple(argtypes)] += 1
        dispatcher.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
        dispatcher.add_overload(cres)
        return True
