"""Shader typing (Numba): the shaders typed on a draw's input types, and what that tells the kernels.

Stage: none at draw time; the second step of shader compilation, after ``analysis.py``. The copied
shaders are executed into the generated module's namespace and compiled by Numba: the vertex
shader on the attribute and uniform types, to learn the structure of its varyings; the fragment
shader on those, to learn its outputs (checked against the formats of the attachments they go
to) and whether it can discard (it returns ``None``). The result is a ``ShaderInfo``, all that
code generation (``codegen.py``) needs of the shaders. Errors are ``ShaderError`` naming the
user's function and line, with Numba's message cut to the lines about the user's code.

The varyings' *structure* (``Struct``): None for a number, else the list of the children's
structures (a tuple); the vertex kernel stores its leaves as flat floats (``stored_varyings``) and
the tile kernel rebuilds it from interpolated floats (``varying_expr``).
"""
from __future__ import annotations

import ast
import collections
import dataclasses
import re
from typing import Any

import numba
from numba import types as nbtypes

from .analysis import Func, Item, Line, ShaderError, function_ast, params, pyfunc, subscript_uses, where

__all__ = ["ShaderInfo", "Struct", "type_program", "clean_numba_message", "leaf_paths",
           "varying_expr", "zeros_expr"]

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


# A varying structure: None for a scalar, or a list of children for a tuple.
Struct = Any


@dataclasses.dataclass(frozen=True)
class ShaderInfo:
    """What typing learned about a program's shaders: all that code generation needs of them."""
    pos_only: bool  # the vertex shader returns a position alone, no varyings
    vstruct: Struct  # the varyings' structure (None: one number)
    used_groups: frozenset[int]  # the varying groups the fragment shader reads (stored, interpolated)
    fs_arity: int  # 2: (v, u); 3: and frag_coord; 4: and derivatives
    fs_outs: tuple  # per fragment shader output: its length, None for a number (-1: neither)
    can_discard: bool  # the fragment shader may return None
    varyings_type: str  # the Numba type the fragment shader's varyings have

    def stored_varyings(self) -> list[str]:
        """The expressions, over the vertex shader's varyings ``vv``, of the floats stored per
        vertex (and interpolated), in column order: the leaves of the groups the fragment shader
        reads."""
        if self.pos_only:
            return []
        if self.vstruct is None:
            return ["vv"] if 0 in self.used_groups else []
        return [p for g in sorted(self.used_groups) for p in leaf_paths(self.vstruct[g], f"vv[{g}]")]

    @property
    def nvar(self) -> int:
        """Stored varying floats per vertex."""
        return len(self.stored_varyings())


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
    return "(" + "".join(varying_expr(c, names) + ", " for c in s) + ")"


def zeros_expr(s: Struct) -> str:
    if s is None:
        return "0.0"
    return "(" + "".join(zeros_expr(c) + ", " for c in s) + ")"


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
            ns[it.name] = out[it.name] = numba.njit(ns[it.py_name], error_model="numpy")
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
        raise ShaderError(
            f"{stage} shader {pf.__qualname__!r} ({where(f)}) does not compile:\n"
            f"{clean_numba_message(str(e))}") from None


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


def _vertex_interface(vs, vdisp, atype, utype) -> tuple[bool, Struct]:
    """(whether the vertex shader returns a position alone, its varyings' structure)."""
    vret = _type_function(vs, vdisp, (atype, utype), "vertex")
    if _is_vec_of(vret, 4):
        return True, []
    if isinstance(vret, nbtypes.BaseTuple) and len(vret) == 2 and _is_vec_of(vret[0], 4):
        return False, _struct_of(vret[1], "varyings")
    raise ShaderError(f"vertex shader {pyfunc(vs).__qualname__!r} ({where(vs)}) must return a "
                      f"clip-space position (x, y, z, w), or (position, varyings); it returns {vret}")


def type_program(vs, fs, items: list[Item], attr_spec, uniform_values: dict, outputs, modname: str,
                 ns: dict) -> tuple[ShaderInfo, dict]:
    """Type both shaders (their copies ``items`` executed into ``ns``, the namespace of module
    ``modname``) on the attributes ``attr_spec`` ((name, width) pairs) and the uniforms; returns
    the ShaderInfo and the objects the module should reuse (its ``_PR_PRESET``: the dispatchers
    and the namedtuple classes typed here)."""
    # The classes belong to the generated module (Numba's cache pickles them by module and name).
    AT = collections.namedtuple("_PrAttributes", [n for n, _ in attr_spec], module=modname)
    UT = collections.namedtuple("_PrUniforms", sorted(uniform_values), module=modname)
    atype = numba.typeof(AT(*[0.0 if w == 0 else (0.0,) * w for _, w in attr_spec]))
    utype = numba.typeof(UT(**uniform_values))
    disps = _exec_copies(items, ns)
    pos_only, vstruct = _vertex_interface(vs, disps["_pr_vs"], atype, utype)
    # Which varyings the fragment shader reads.
    fdef = function_ast(fs)
    fparams = params(fdef)
    if len(fparams) not in (2, 3, 4):
        raise ShaderError(f"fragment shader {fdef.name!r} ({where(fs)}) must take (varyings, uniforms"
                          "[, frag_coord[, derivatives]])")
    ngroups = 1 if vstruct is None else len(vstruct)
    used = subscript_uses(fdef, fparams[0]) if vstruct is not None else None
    used_groups = set(range(ngroups)) if used is None else {g for g in used if 0 <= g < ngroups}
    if pos_only:
        used_groups = set()
    vstruct_t = _float_type(vstruct) if not pos_only else nbtypes.Tuple([])
    ftypes = [vstruct_t, utype] + ([nbtypes.UniTuple(nbtypes.float64, 4)] if len(fparams) >= 3 else [])
    if len(fparams) == 4:
        ftypes.append(nbtypes.UniTuple(vstruct_t, 2))  # (d/dx, d/dy) of the varyings
    fret = _type_function(fs, disps["_pr_fs"], tuple(ftypes), "fragment")
    can_discard = isinstance(fret, nbtypes.Optional)
    base = fret.type if can_discard else fret
    fs_outs = check_outputs(fs, fdef, fret, base, outputs)
    info = ShaderInfo(pos_only, vstruct, frozenset(used_groups), len(fparams), tuple(fs_outs),
                      can_discard, str(vstruct_t))
    return info, dict(disps, _PrAttributes=AT, _PrUniforms=UT)
