"""Blend state: how a fragment's colour is combined with the colour already in the framebuffer.

Stage: output merger, the last per-pixel step (after the depth test). This module holds only the
state, the ``Blend`` dataclass (OpenGL's factor/equation model, as ``glBlendFuncSeparate``,
``glBlendEquationSeparate`` and ``glBlendColor``), its presets and its validation, the code
generator of the blend sub-stage (``blend_code``) and of the RGBA8 conversions every colour store
uses (``unorm8_code``, ``unorm_code``; ``pack_rgba8_*``, their vector form for span loops that stay
scalar), which ``frontend/codegen.py``'s colour store places in the tile kernel of ``raster.py``:
a blend state is part of a compiled variant's key, so each distinct ``Blend`` (its constant colour
included) compiles once.

Arithmetic (as OpenGL for the two colour formats):
- ``rgba8`` (unsigned normalized): the source colour and the constant colour are clamped to
  [0, 1] (NaN gives 0), the destination is read as ``stored / 255``; the equation runs in float64;
  the result is clamped and stored as ``rint(c * 255)``, the same rounding as an unblended write.
- ``rgba32f``: nothing is clamped; the equation runs in float64 and is rounded once to float32.
- ``srgb8`` (an ``rgba8`` framebuffer made with ``srgb=True``, as GL_FRAMEBUFFER_SRGB on an
  GL_SRGB8_ALPHA8 attachment): as rgba8, but the stored colour is decoded to linear before the
  equation and the result (as every unblended write) encoded to sRGB before the rounding; alpha
  is linear throughout (``resources/colorspace.py`` has the curve).

Not here: the depth test (``codegen.depth_test``), the draw order of translucent triangles
(``painter.py``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple, Optional, Union

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ..stages.emitter import Code, code

__all__ = ["Blend", "FACTORS", "EQUATIONS", "PRESETS", "as_blend", "BlendCode", "blend_code",
           "blend_factor", "unorm8_code", "unorm_code", "srgb_encode_code", "srgb_decode_code",
           "UNORM8_FORMATS", "pack_rgba8_float32", "pack_rgba8_float64", "pack_rgba8_code"]

UNORM8_FORMATS = ("rgba8", "srgb8")  # colour formats stored as 8-bit unsigned normalized

# GL's blend factors by their GL names without the GL_ prefix, lower case.
FACTORS = ("zero", "one", "src_color", "one_minus_src_color", "dst_color", "one_minus_dst_color",
           "src_alpha", "one_minus_src_alpha", "dst_alpha", "one_minus_dst_alpha",
           "constant_color", "one_minus_constant_color", "constant_alpha",
           "one_minus_constant_alpha", "src_alpha_saturate")
# GL's blend equations (GL_FUNC_ADD, GL_FUNC_SUBTRACT, GL_FUNC_REVERSE_SUBTRACT, GL_MIN, GL_MAX);
# min and max ignore the factors, as in GL.
EQUATIONS = ("add", "subtract", "reverse_subtract", "min", "max")


@dataclasses.dataclass(frozen=True)
class Blend:
    """OpenGL-style blend state: ``result = equation(src * src_factor, dst * dst_factor)``.

    RGB and alpha have their own factors and equations (``glBlendFuncSeparate``,
    ``glBlendEquationSeparate``). ``src`` is the fragment shader's colour, ``dst`` the colour in
    the framebuffer.

    Parameters
    ----------
    src_rgb, dst_rgb, src_alpha, dst_alpha : str
        Factors, one of ``FACTORS``: "zero", "one", "src_color", "one_minus_src_color",
        "dst_color", "one_minus_dst_color", "src_alpha", "one_minus_src_alpha", "dst_alpha",
        "one_minus_dst_alpha", "constant_color", "one_minus_constant_color", "constant_alpha",
        "one_minus_constant_alpha", "src_alpha_saturate" (``min(src_a, 1 - dst_a)`` for RGB, 1
        for alpha).
    equation_rgb, equation_alpha : str
        One of ``EQUATIONS``: "add" (s*fs + d*fd), "subtract" (s*fs - d*fd), "reverse_subtract"
        (d*fd - s*fs), "min", "max" (of s and d; the factors are ignored).
    color : 4 floats
        The constant colour of the ``constant_*`` factors (``glBlendColor``); clamped to [0, 1]
        for an ``rgba8`` framebuffer.

    Examples
    --------
    Classic transparency, as ``glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA)``:

    >>> Blend("src_alpha", "one_minus_src_alpha", "src_alpha", "one_minus_src_alpha").equation_rgb
    'add'

    The presets by name: ``pr.draw(..., blend="alpha")`` is ``Blend.preset("alpha")``.
    """
    src_rgb: str = "one"
    dst_rgb: str = "zero"
    src_alpha: str = "one"
    dst_alpha: str = "zero"
    equation_rgb: str = "add"
    equation_alpha: str = "add"
    color: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("src_rgb", "dst_rgb", "src_alpha", "dst_alpha"):
            v = getattr(self, name)
            if v not in FACTORS:
                raise ValueError(f"blend factor {name} must be one of {list(FACTORS)}, got {v!r}")
        for name in ("equation_rgb", "equation_alpha"):
            v = getattr(self, name)
            if v not in EQUATIONS:
                raise ValueError(f"blend {name} must be one of {list(EQUATIONS)}, got {v!r}")
        try:
            c = tuple(float(x) for x in self.color)
        except (TypeError, ValueError):
            raise TypeError(f"blend color must be 4 numbers, got {self.color!r}") from None
        if len(c) != 4 or not all(math.isfinite(x) for x in c):
            raise ValueError(f"blend color must be 4 finite numbers, got {self.color!r}")
        object.__setattr__(self, "color", c)  # frozen: normalised once, so equal states hash equal

    @staticmethod
    def preset(name: str) -> "Blend":
        """The named preset (see ``PRESETS``)."""
        if name not in PRESETS:
            raise ValueError(f"blend must be one of {sorted(PRESETS)}, a pyraster.Blend or None, "
                             f"got {name!r}")
        return PRESETS[name]

    def uses_constant(self) -> bool:
        """Whether a factor reads the constant colour."""
        return any("constant" in f for f in (self.src_rgb, self.dst_rgb, self.src_alpha, self.dst_alpha))


PRESETS = {
    # Straight (non-premultiplied) alpha, "over": RGB as glBlendFunc(SRC_ALPHA, ONE_MINUS_SRC_ALPHA);
    # alpha as (ONE, ONE_MINUS_SRC_ALPHA), so the stored alpha is the coverage of the composite
    # (a_s + a_d (1 - a_s)) rather than a_s^2 + ...
    "alpha": Blend("src_alpha", "one_minus_src_alpha", "one", "one_minus_src_alpha"),
    # Colours already multiplied by their alpha: "over" is (ONE, ONE_MINUS_SRC_ALPHA) for all four.
    "premultiplied": Blend("one", "one_minus_src_alpha", "one", "one_minus_src_alpha"),
    "additive": Blend("one", "one", "one", "one"),
    "min": Blend(equation_rgb="min", equation_alpha="min"),
    "max": Blend(equation_rgb="max", equation_alpha="max"),
}


def as_blend(blend: Union[None, str, Blend]) -> Optional[Blend]:
    """Validate ``draw``'s ``blend`` argument: None (no blending), a preset name or a ``Blend``."""
    if blend is None or isinstance(blend, Blend):
        return blend
    if isinstance(blend, str):
        return Blend.preset(blend)
    raise TypeError(f"blend must be None, one of {sorted(PRESETS)} or a pyraster.Blend, "
                    f"got {type(blend).__name__}")


# ----------------------------------------------------------------------------------------------
# Code generation of the blend sub-stage (names: raster.py's table)


def unorm8_code(value: str, c: int, var: str = "ch", precision: str = "float64") -> list[str]:
    """Channel ``c`` of an RGBA8 value as ``{var}{c}``: clamped to [0, 1] (NaN becomes 0), as
    every rgba8 store (and the blend's source) converts it; in float32 for the float32 tier."""
    v = f"{var}{c}"
    # Numba's max(0.0, NaN) is 0.0, as the select ``v if v > 0.0 else 0.0`` gives, and -0.0 becomes
    # 0.0 either way: the same values, but LLVM emits vmaxpd / vminpd for this form where the
    # selects became compare-and-mask sequences around the packing (fill-8x's tile kernel 1.6x,
    # docs/performance.md section 8).
    if precision == "float32":
        # float64 literals would widen the value again, and with it the span loop's lanes
        return [f"{v} = min(np.float32(1.0), max(np.float32(0.0), np.float32({value})))"]
    return [f"{v} = min(1.0, max(0.0, float({value})))"]


def unorm_code(value: str, scale: str, bits: int, precision: str = "float64") -> str:
    """``rint(value * scale)`` as the unsigned integer of ``bits`` bits a buffer stores, for a
    ``value`` already in [0, 1]: converted through int32, which AVX2 does in one instruction
    (vcvttpd2dq) where a direct float -> uint32 conversion takes six; the same integer, since
    ``scale`` is below 2^31. In ``precision`` "float32" the product is a float32 one, as GPUs
    and llvmpipe convert (the float32 tier's colour and depth: for the 24-bit depth scale within
    one unit of the exact product, which float32 cannot always hold)."""
    if precision == "float32":
        return f"np.uint{bits}(np.int32(np.rint({value} * np.float32({scale}))))"
    return f"np.uint{bits}(np.int32(np.rint({value} * {scale})))"


def _pack_rgba8(fty):
    """The intrinsic ``pack(c0, c1, c2, c3)``: the four channels clamped, scaled and rounded as
    ``unorm8_code`` and ``unorm_code`` write them in precision ``fty``, packed into one uint32
    (little-endian: R in the low byte), in one vector of four lanes. Each lane is the scalar
    code's operations in its order (the conversion to ``fty``; Numba's ``max(0, x)`` and
    ``min(1, x)``, the selects ``x > 0 ? x : 0`` and ``x < 1 ? x : 1``, so NaN and -0.0 give 0;
    the product by 255; ``rint``; the conversion through int32), so the bytes are the same. The
    point is the instruction count: LLVM's SLP vectoriser leaves the scalar form's 20 conversions,
    clamps and products and its shifts unpacked, which a span loop that stays scalar pays per pixel
    (docs/performance.md, section 13). A loop LLVM would vectorise across pixels must not use it:
    the loop vectoriser refuses vector-typed instructions."""
    def generic(typingctx, c0, c1, c2, c3):
        sig_args = (c0, c1, c2, c3)
        if not all(isinstance(a, (types.Float, types.Integer, types.Boolean)) for a in sig_args):
            return None

        def codegen(context, builder, sig, args):
            from llvmlite import ir

            fl = context.get_value_type(fty)
            vt = ir.VectorType(fl, 4)
            i32 = ir.IntType(32)
            if fty == types.float32 and all(a == types.float64 for a in sig.args):
                # float64 channels (vec4's) narrowed as one vector: LLVM folds the four extracts
                # of the shader's vec4 and their inserts away, and the lanes narrow as the scalars do
                wide = ir.Constant(ir.VectorType(ir.DoubleType(), 4), None)
                for c in range(4):
                    wide = builder.insert_element(wide, args[c], ir.Constant(i32, c))
                vec = builder.fptrunc(wide, vt)
            else:
                vec = ir.Constant(vt, None)
                for c in range(4):
                    x = context.cast(builder, args[c], sig.args[c], fty)
                    vec = builder.insert_element(vec, x, ir.Constant(i32, c))
            zero, one = ir.Constant(vt, [0.0] * 4), ir.Constant(vt, [1.0] * 4)
            t = builder.select(builder.fcmp_ordered(">", vec, zero), vec, zero)
            t = builder.select(builder.fcmp_ordered("<", t, one), t, one)
            t = builder.fmul(t, ir.Constant(vt, [255.0] * 4))
            rint = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vt, [vt]),
                                                  f"llvm.rint.v4f{fty.bitwidth}")  # np.rint's
            t = builder.call(rint, [t])
            q = builder.trunc(builder.fptosi(t, ir.VectorType(i32, 4)), ir.VectorType(ir.IntType(8), 4))
            return builder.bitcast(q, i32)

        return types.uint32(*sig_args), codegen

    generic.__name__ = f"pack_rgba8_{fty}"
    return intrinsic(generic)


pack_rgba8_float32 = _pack_rgba8(types.float32)
pack_rgba8_float64 = _pack_rgba8(types.float64)


def pack_rgba8_code(comps: list[str], precision: str = "float64") -> str:
    """The expression of the four channels' RGBA8 pixel (``unorm8_code`` and ``unorm_code``, packed
    R first) through the vector intrinsic ``pack_rgba8_float32/64``: the same uint32."""
    return f"_pr_pack_rgba8_{precision}({', '.join(comps)})"


def srgb_encode_code(v: str) -> list[str]:
    """Linear ``v`` (already in [0, 1]) to its sRGB encoding, in place (the curve of
    ``resources/colorspace.linear_to_srgb``)."""
    return [f"{v} = 12.92 * {v} if {v} < 0.0031308 else 1.055 * {v} ** (1.0 / 2.4) - 0.055"]


def srgb_decode_code(v: str) -> list[str]:
    """sRGB-encoded ``v`` in [0, 1] to linear, in place (``colorspace.srgb_to_linear``)."""
    return [f"{v} = {v} / 12.92 if {v} <= 0.04045 else (({v} + 0.055) / 1.055) ** 2.4"]


def blend_factor(f: str, c: int) -> str:
    """GL's blend factor ``f`` for channel ``c`` (0-2: RGB, 3: alpha), over the names that
    ``blend_code`` defines: bs0..bs3 (source), bd0..bd3 (destination), bk0..bk3 (constant)."""
    if f == "src_alpha_saturate":
        return "min(bs3, 1.0 - bd3)" if c < 3 else "1.0"
    one_minus = f.startswith("one_minus_")
    base = f[len("one_minus_"):] if one_minus else f
    names = {"zero": "0.0", "one": "1.0", "src_color": f"bs{c}", "dst_color": f"bd{c}",
             "constant_color": f"bk{c}", "src_alpha": "bs3", "dst_alpha": "bd3",
             "constant_alpha": "bk3"}
    return f"(1.0 - {names[base]})" if one_minus else names[base]


class BlendCode(NamedTuple):
    """The blend sub-stage: ``source`` runs once per pixel (the fragment's colour and the
    constant), ``blend`` per covered sample under MSAA (it reads the stored pixel); ``result``
    names the blended channels, which the colour store then writes as an unblended colour."""
    source: Code
    blend: Code
    result: list[str]


def blend_code(b: Blend, comps: list[str], idx: str, color_format: str, packed: bool) -> BlendCode:
    """Blending of the fragment's colour ``comps`` with the stored pixel ``color[idx]`` (the rules
    at the top of this file), for a colour attachment of ``color_format``; ``packed``: the
    kernel sees an RGBA8 buffer as one uint32 per pixel."""
    rgba8 = color_format in UNORM8_FORMATS
    values = []
    for c in range(4):
        if rgba8:  # unsigned normalized: source (NaN too) and constant clamped to [0, 1], as GL
            values += unorm8_code(comps[c], c, "bs")
            k = min(max(b.color[c], 0.0), 1.0)
        else:
            values.append(f"bs{c} = float({comps[c]})")
            k = b.color[c]
        values.append(f"bk{c} = {k!r}")
    if packed:
        writes = [f"bdw = color[{idx}]"]
        writes += [f"bd{c} = float((bdw >> np.uint32({8 * c})) & np.uint32(255)) / 255.0" for c in range(4)]
    elif rgba8:
        writes = [f"bd{c} = float(color[{idx}, {c}]) / 255.0" for c in range(4)]
    else:
        writes = [f"bd{c} = float(color[{idx}, {c}])" for c in range(4)]
    if color_format == "srgb8":  # blending is done in linear (alpha is linear already)
        writes += [x for c in range(3) for x in srgb_decode_code(f"bd{c}")]
    for c in range(4):
        src_f, dst_f, eq = ((b.src_rgb, b.dst_rgb, b.equation_rgb) if c < 3
                            else (b.src_alpha, b.dst_alpha, b.equation_alpha))
        sv = f"bs{c} * {blend_factor(src_f, c)}"
        dv = f"bd{c} * {blend_factor(dst_f, c)}"
        expr = {"add": f"{sv} + {dv}", "subtract": f"{sv} - {dv}", "reverse_subtract": f"{dv} - {sv}",
                "min": f"min(bs{c}, bd{c})", "max": f"max(bs{c}, bd{c})"}[eq]
        writes.append(f"bl{c} = {expr}")
    return BlendCode(code(*values, title="blend: source and constant colour"),
                     code(*writes, title="blend: with the stored colour"), [f"bl{c}" for c in range(4)])
