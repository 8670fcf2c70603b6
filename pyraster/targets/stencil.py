"""The stencil test: state per face (``Stencil``) and the code it puts in the tile kernel.

Stage: output merger, between the scissor test and the depth test, as OpenGL orders them: a
fragment whose stencil test fails takes the face's ``sfail`` operation and is dropped; one that
passes takes ``dpfail`` or ``dppass`` after the depth test (``dppass`` when there is no depth
test). The buffer is ``Framebuffer(..., stencil=True)``'s 8-bit ``stencil`` array.

The functions and operations are numbers the draw passes at run time (``Stencil.table``), so
changing them, the reference value or the masks compiles nothing: a variant only knows that
it has a stencil test. ``test_code`` and ``op_code`` write the per-pixel code; the generator
that places it is ``frontend/codegen.py``'s ``stencil_depth_test``.
"""
from __future__ import annotations

import dataclasses
from typing import Optional, Union

import numpy as np

from ..stages.emitter import block

__all__ = ["FUNCS", "OPS", "StencilFace", "Stencil", "as_stencil", "test_code", "op_code"]

# glStencilFunc's functions and glStencilOp's operations, as the kernel's numbers.
FUNCS = {"never": 0, "less": 1, "equal": 2, "lequal": 3, "greater": 4, "notequal": 5, "gequal": 6,
         "always": 7}
OPS = {"keep": 0, "zero": 1, "replace": 2, "incr": 3, "decr": 4, "invert": 5, "incr_wrap": 6,
       "decr_wrap": 7}
BITS = 8
MAX = (1 << BITS) - 1


def _mask(name: str, v) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or not 0 <= v < 2**32:
        raise ValueError(f"stencil {name} must be an int in [0, 2^32), got {v!r}")
    return int(v) & MAX  # GL keeps the low s bits of a mask


@dataclasses.dataclass(frozen=True)
class StencilFace:
    """The stencil state of one face: ``glStencilFuncSeparate`` (func, ref, read_mask),
    ``glStencilOpSeparate`` (sfail, dpfail, dppass) and ``glStencilMaskSeparate``
    (write_mask).

    Parameters
    ----------
    func : {"never", "less", "equal", "lequal", "greater", "notequal", "gequal", "always"}
        Passes when ``(ref & read_mask) FUNC (stored & read_mask)``: "less" passes where the
        reference is less than the stored value, as GL.
    ref : int
        The reference value, clamped to [0, 255] as GL clamps it to the buffer's range; what
        "replace" writes.
    read_mask, write_mask : int
        Bits compared, bits written (the low 8 bits count, as GL's ``0xFF`` or ``~0``).
    sfail, dpfail, dppass : {"keep", "zero", "replace", "incr", "decr", "invert", "incr_wrap", "decr_wrap"}
        What happens to the stored value when the stencil test fails, when it passes and the
        depth test fails, and when both pass: "incr" and "decr" saturate at 255 and 0, the
        "_wrap" ones wrap around, "invert" flips every bit.
    """
    func: str = "always"
    ref: int = 0
    read_mask: int = MAX
    write_mask: int = MAX
    sfail: str = "keep"
    dpfail: str = "keep"
    dppass: str = "keep"

    def __post_init__(self) -> None:
        if self.func not in FUNCS:
            raise ValueError(f"stencil func must be one of {list(FUNCS)}, got {self.func!r}")
        for name in ("sfail", "dpfail", "dppass"):
            op = getattr(self, name)
            if op not in OPS:
                raise ValueError(f"stencil {name} must be one of {list(OPS)}, got {op!r}")
        if isinstance(self.ref, (bool, np.bool_)) or not isinstance(self.ref, (int, np.integer)):
            raise ValueError(f"stencil ref must be an int, got {self.ref!r}")
        _mask("read_mask", self.read_mask)
        _mask("write_mask", self.write_mask)

    def row(self) -> list[int]:
        """The kernel's numbers: func, ref, read mask, write mask, sfail, dpfail, dppass, 0."""
        return [FUNCS[self.func], min(max(int(self.ref), 0), MAX), _mask("read_mask", self.read_mask),
                _mask("write_mask", self.write_mask), OPS[self.sfail], OPS[self.dpfail], OPS[self.dppass], 0]


class Stencil:
    """The stencil test of a draw (``draw(..., stencil=pr.Stencil(...))``), for front and back
    faces: the arguments of ``StencilFace`` set both, as ``glStencilFunc``/``glStencilOp``/
    ``glStencilMask``; ``front=`` and ``back=`` (``StencilFace``s) set one face each, as the
    ``...Separate`` calls. Points and lines are front faces, as in GL.

    Examples
    --------
    >>> mark = Stencil("always", ref=1, dppass="replace")    # write 1 where drawn
    >>> inside = Stencil("equal", ref=1)                      # draw only where it is 1
    >>> volume = Stencil(front=StencilFace(dpfail="incr_wrap"), back=StencilFace(dpfail="decr_wrap"))
    >>> inside.front == inside.back, volume.back.dpfail
    (True, 'decr_wrap')
    """

    __slots__ = ("front", "back")

    def __init__(self, func: str = "always", ref: int = 0, read_mask: int = MAX, write_mask: int = MAX,
                 sfail: str = "keep", dpfail: str = "keep", dppass: str = "keep", *,
                 front: Optional[StencilFace] = None, back: Optional[StencilFace] = None) -> None:
        both = StencilFace(func, ref, read_mask, write_mask, sfail, dpfail, dppass)
        for name, face in (("front", front), ("back", back)):
            if face is not None and not isinstance(face, StencilFace):
                raise TypeError(f"Stencil {name}= must be a pyraster.StencilFace, got {type(face).__name__}")
        self.front = both if front is None else front
        self.back = both if back is None else back

    def table(self) -> np.ndarray:
        """(2, 8) int64: the kernel's numbers of the front face (row 0) and the back face."""
        return np.array([self.front.row(), self.back.row()], np.int64)

    def __eq__(self, other) -> bool:
        return isinstance(other, Stencil) and (self.front, self.back) == (other.front, other.back)

    def __hash__(self) -> int:
        return hash((self.front, self.back))

    def __repr__(self) -> str:
        if self.front == self.back:
            return f"Stencil({self.front!r})"
        return f"Stencil(front={self.front!r}, back={self.back!r})"


def as_stencil(value: Union[None, Stencil, StencilFace]) -> Optional[Stencil]:
    """``draw``'s ``stencil=`` argument as a Stencil (a StencilFace alone is both faces)."""
    if value is None or isinstance(value, Stencil):
        return value
    if isinstance(value, StencilFace):
        return Stencil(front=value, back=value)
    raise TypeError(f"stencil must be a pyraster.Stencil or StencilFace, got {type(value).__name__}")


# ----------------------------------------------------------------------------------------------
# Kernel code. Names (tile kernel, per triangle): sfn, srr, srm, swm, sref, sop0..2 (the face's
# func, masked reference, read and write masks, reference, operations); per pixel: sv, svm (the
# stored value, masked), sn (the new value), and ``stencil`` the buffer.


def test_code() -> str:
    """The stencil comparison as one boolean expression of the per-pixel names."""
    cmp = {1: "srr < svm", 2: "srr == svm", 3: "srr <= svm", 4: "srr > svm", 5: "srr != svm",
           6: "srr >= svm"}
    return "(sfn == 7 or " + " or ".join(f"(sfn == {k} and {c})" for k, c in cmp.items()) + ")"


def op_code(op: str, idx: str) -> list:
    """The statements applying operation variable ``op`` (one of sop0..2) to the stored value at
    ``stencil[idx]``, through the write mask; nothing is written for "keep"."""
    new = {1: "0", 2: "sref", 3: f"min(sv + 1, {MAX})", 4: "max(sv - 1, 0)", 5: f"sv ^ {MAX}",
           6: f"(sv + 1) & {MAX}", 7: f"(sv - 1) & {MAX}"}
    chain = [block(f"{'if' if k == 1 else 'elif'} {op} == {k}:", f"sn = {v}") for k, v in new.items()]
    return [block(f"if {op} != 0:", "sn = sv", *chain,
                  f"stencil[{idx}] = np.uint8((sv & (swm ^ {MAX})) | (sn & swm))")]
