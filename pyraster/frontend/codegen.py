"""Code generation: a program variant's module, its vertex kernel and its tile kernel.

Stage: none at draw time; the third step of shader compilation, after typing (``shader_types.py``
gives a ``ShaderInfo``). Like llvmpipe's fragment pipeline, the tile kernel is assembled from one
small generator per fixed-function sub-stage, each steered by fields of the variant's state
(``compiler.State``) and returning a ``Code`` piece (``stages/emitter.py``: statements at a
relative indent, with the names they define and read):

==================  ==========================================================================
generator           sub-stage
==================  ==========================================================================
varying_loads       the varyings the fragment shader reads, at the triangle's vertices
screen_weights      screen barycentrics and window depth per pixel, in the draw's precision
weights             interpolation weights: perspective-correct or affine
flat_loads          flat varyings: the provoking vertex's value, of the user's triangle
interpolation       the interpolated varyings (per qualifier) and their tuple ``v``
derivatives         exact screen-space derivatives ``dv`` (fragment shaders taking them)
fragment_inputs     the built-in inputs gl_FrontFacing and gl_PrimitiveID, per triangle
barycentric_inputs  the built-in inputs gl_BaryCoord, gl_BaryCoordNoPersp and their derivatives
coverage            the row's span; per-sample offsets and the coverage mask (MSAA)
depth_test          the depth test at the centre, or per sample (MSAA)
builtin_outputs     triangle ids, draw id, depths, face normal, barycentrics, uv
k_nearest           the K nearest fragments of each pixel
target_bindings     the render target arrays, out of the ``targets`` argument
fragment_shader     the fragment shader call, discard, its outputs unpacked
color_store         the colour attachment's store (blending: ``targets/blend.py``'s ``blend_code``)
target_store        an extra render target's store
output_stores       every output's store, per covered sample that passed under MSAA
==================  ==========================================================================

``tile_slots`` is the glue that calls them and says which placeholder of ``raster.RASTER_TEMPLATE``
each piece fills; ``tile_kernel`` fills the template through ``emitter.fill``, which does all the
indenting and checks that each piece reads only names defined before it. The names the template
and the pieces share are tabled in ``raster.py``'s docstring.

Everything here is plain string work on the variant's facts: no Numba, no user code runs.
"""
from __future__ import annotations

import sys
from typing import NamedTuple, Optional

from ..stages.assembly import SUBPIXEL
from ..stages.emitter import Code, block, check_reads, code, emit, fill
from ..stages.raster import MSAA4_POSITIONS, RASTER_TEMPLATE
from ..targets.blend import (
    UNORM8_FORMATS,
    blend_code,
    pack_rgba8_code,
    srgb_encode_code,
    unorm8_code,
    unorm_code,
)
from ..targets.framebuffer import ATTACHMENT_FORMATS
from ..targets.stencil import op_code as stencil_op_code
from ..targets.stencil import test_code as stencil_test_code
from .analysis import BARY_INPUTS as BARY_FS
from .analysis import Item, items_code
from .shader_types import COPY_OPTIONS, ShaderInfo, build_tuple, varying_expr, zeros_expr

__all__ = ["DEPTH_FUNCS", "DEPTH_UNORM", "depth_encode",
           "BUILTIN_NEEDS", "BUILTINS", "packed_rgba8", "module_source",
           "tile_module_source", "vertex_module_source",
           "vertex_kernel", "tile_kernel", "tile_slots", "varying_loads", "screen_weights", "weights",
           "flat_loads", "fragment_inputs", "barycentric_inputs", "depth_offset", "interpolation",
           "derivatives", "coverage", "depth_test", "stencil_depth_test", "stencil_depth_test_samples",
           "builtin_outputs", "k_nearest",
           "target_bindings", "fragment_shader", "color_store", "target_store", "output_stores",
           "runs_shader", "shading_function", "quick_module_source", "interpolated_types",
           "vertex_shading_function", "quick_vertex_module_source"]

DEPTH_FUNCS = {"never": "False", "less": "{z} < {d}", "equal": "{z} == {d}", "lequal": "{z} <= {d}",
               "greater": "{z} > {d}", "notequal": "{z} != {d}", "gequal": "{z} >= {d}",
               "always": "True"}
# The unorm depth formats' scale and storage bits (float32 depth is stored as it is).
DEPTH_UNORM = {"depth24": ("16777215.0", 32), "depth16": ("65535.0", 16)}


def depth_encode(fmt: str, z: str, precision: str = "float64") -> str:
    """Depth ``z`` (in [0, 1]) as the depth buffer of format ``fmt`` stores it. In the float32
    tier the unorm scale is a float32, as llvmpipe converts depth (a 24-bit value within one unit
    of the float64 tier's exact product), so its span loops stay 8 float32 lanes wide; a float64
    ``z`` (MSAA's per-sample ``zs``) is still scaled exactly, in float64."""
    if fmt == "float32":
        return f"np.float32({z})"
    scale, bits = DEPTH_UNORM[fmt]
    return unorm_code(z, scale, bits, precision)


# Built-in outputs: what each needs per triangle and per pixel (``builtin_outputs``).
BUILTIN_NEEDS = {"triangle_id": {"pid"}, "draw_id": set(), "depth_window": set(), "depth_ndc": set(),
                 "depth_linear": {"ndc", "dlin"}, "normal": {"pid", "normal"},
                 "barycentric": {"pid", "ndc", "bary"}, "uv": {"pid", "ndc", "bary", "uv"},
                 "knn": {"pid", "ndc", "dlin"}}
BUILTINS = tuple(BUILTIN_NEEDS)

# The generated module's globals that kernels read (its header and the shader copies define them).
MODULE_GLOBALS = frozenset({"math", "np", "ROW_BLOCK", "SUBPIXEL", "edge_setup", "edge_walk", "tile_order",
                            "next_tile", "prefetch_triangles", "njit", "_pr_njit", "_PR_COPY", "_pr_vs",
                            "_pr_fs", "_PrAttributes", "_PrUniforms", "_PrFsUniforms", "_PrVec2", "_PrVec3",
                            "_PrVec4", "_PrDerivatives", "_pr_pack_rgba8_float32", "_pr_pack_rgba8_float64"})


def packed_rgba8(color_format: str, color_mask) -> bool:
    """Whether the kernel writes whole RGBA8 pixels through a uint32 view of the colour buffer."""
    return color_format in UNORM8_FORMATS and all(color_mask) and sys.byteorder == "little"


# ----------------------------------------------------------------------------------------------
# The module


# The generated modules' imports and their njit (both headers).
_PRELUDE = '''import numpy as np
from numba import njit as _numba_njit

from pyraster.frontend.vectors import Derivatives as _PrDerivatives
from pyraster.frontend.vectors import vec2 as _PrVec2, vec3 as _PrVec3, vec4 as _PrVec4
from pyraster.stages.raster import (ROW_BLOCK, SUBPIXEL, edge_setup, edge_walk, next_tile, prefetch_triangles,
                                    tile_order)
from pyraster.targets.blend import pack_rgba8_float32 as _pr_pack_rgba8_float32
from pyraster.targets.blend import pack_rgba8_float64 as _pr_pack_rgba8_float64


def _pr_njit(fn=None, **options):
    # GLSL semantics, and 5x faster spans: x / 0 gives inf instead of a checked ZeroDivisionError.
    options.setdefault("error_model", "numpy")
    return _numba_njit(fn, **options) if fn is not None else _numba_njit(**options)


njit = _pr_njit
'''

HEADER = '''"""Generated by pyraster: one compiled program variant. Do not edit; delete to recompile.

vertex shader:   {vs}
fragment shader: {fs}
"""
import math
from collections import namedtuple

''' + _PRELUDE + '''_PR_COPY = {copy!r}  # the shader copies are called only from compiled code: no wrappers

# Filled in by pyraster when it generates this module: the shader dispatchers it already compiled
# while typing them, and the namedtuple classes it typed them with. A process that only loads
# this module from the cache finds it empty and builds its own.
_PR_PRESET = globals().get("_PR_PRESET", {{}})
'''


def _module_head(items: list[Item], attr_spec, uniform_names: tuple[str, ...], meta: dict, vs_where: str,
                 fs_where: str, fs_names: Optional[tuple[str, ...]] = None) -> list[str]:
    def klass(name: str, fields: list[str]) -> str:
        return f"{name} = _PR_PRESET.get('{name}') or namedtuple('{name}', {fields!r})"

    return [
        HEADER.format(vs=vs_where, fs=fs_where, copy=COPY_OPTIONS),
        items_code(items, origins=True),
        klass("_PrAttributes", [n for n, _ in attr_spec]),
        klass("_PrUniforms", list(uniform_names)),
        *([klass("_PrFsUniforms", list(fs_names))] if fs_names is not None else []),
        f"_PR_META = {meta!r}",
    ]


def _meta(info: ShaderInfo, tiers: Optional[dict] = None, precision: str = "float64") -> dict:
    extra = dict(tiers or {})
    if extra.get("quick"):
        extra["shade_floats"] = interpolated_types(info, precision)
    return {"nvar": info.nvar, "can_discard": info.can_discard, "fs_outputs": list(info.fs_outs),
            "fs_inputs": list(info.fs_inputs), "vs_inputs": list(info.vs_inputs), **extra,
            "varyings": info.varyings_type, "used_groups": sorted(info.used_groups),
            "needs_parent": info.needs_parent, "point_size_column": info.point_size_column,
            **_flat_meta(info)}


def _flat_meta(info: ShaderInfo) -> dict:
    # the flat columns, for lines: their corners take the provoking vertex's value, not one
    # interpolated along the segment (pipeline._expand_stage); only where there are some
    quals = info.stored_qualifiers()
    flat = {q: [j for j, x in enumerate(quals) if x == q] for q in ("flat_last", "flat_first")}
    return {"flat_columns": flat} if any(flat.values()) else {}


def module_source(info: ShaderInfo, items: list[Item], attr_spec, uniform_names: tuple[str, ...], state,
                  vs_where: str, fs_where: str) -> str:
    """The variant's code in one module, for reading: the header, the shaders' copies (``items``,
    each with a comment naming the user's function, file and line), the input classes,
    ``_PR_META`` (what the draw needs to know) and the two kernels. A draw compiles the same code
    as two modules, ``tile_module_source`` and ``vertex_module_source``."""
    parts = _module_head(items, attr_spec, uniform_names, _meta(info), vs_where, fs_where, info.fs_uniforms)
    parts += [vertex_kernel(attr_spec, info), tile_kernel(info, state)]
    if runs_shader(info, state):
        parts.append(shading_function(info))
    parts.append(vertex_shading_function(attr_spec, info))
    return "\n\n".join(parts) + "\n"


def tile_module_source(info: ShaderInfo, items: list[Item], attr_spec, uniform_names: tuple[str, ...],
                       state, vs_where: str, fs_where: str, tiers: Optional[dict] = None) -> str:
    """The module of the variant's tile kernel: ``module_source`` without the vertex kernel, with
    the quick tier's shading functions; ``tiers`` (the keys of the quick tier's modules, "quick"
    of the tile kernel's, "quick_vertex" of the vertex kernel's) goes in its meta."""
    parts = _module_head(items, attr_spec, uniform_names, _meta(info, tiers, state.precision), vs_where,
                         fs_where, info.fs_uniforms)
    parts.append(tile_kernel(info, state))
    if runs_shader(info, state):
        parts.append(shading_function(info))
    parts.append(vertex_shading_function(attr_spec, info))
    return "\n\n".join(parts) + "\n"


def vertex_module_source(info: ShaderInfo, vs_items: list[Item], attr_spec, uniform_names: tuple[str, ...],
                         vs_where: str) -> str:
    """The module of a vertex kernel (the vertex shader's copies ``vs_items`` and ``_pr_vertex``):
    it depends on the vertex shader, the input types and which varyings are stored, so every
    fragment shader reading the same varyings shares it (``compiler.py`` keys it so)."""
    meta = {"nvar": info.nvar, "varyings": info.varyings_type, "used_groups": sorted(info.used_groups)}
    parts = _module_head(vs_items, attr_spec, uniform_names, meta, vs_where,
                         "(any: this module holds the vertex kernel alone)")
    parts.append(vertex_kernel(attr_spec, info))
    return "\n\n".join(parts) + "\n"


# ----------------------------------------------------------------------------------------------
# The vertex kernel


def _attribute_fields(attr_spec) -> list[str]:
    """Each attribute's value at its row r{k}: (n, 2..4) arrays arrive as vec2..vec4."""
    def field(n: str, w: int, k: int) -> str:
        comps = "".join(f"A_{n}[r{k}, {c}], " for c in range(w))
        return f"A_{n}[r{k}]" if w == 0 else (f"_PrVec{w}({comps[:-2]})" if 2 <= w <= 4 else f"({comps})")
    return [field(n, w, k) for k, (n, w) in enumerate(attr_spec)]


_VS_IDS = {"vertex_id": "j", "instance_id": "inst"}  # gl_VertexID, gl_InstanceID


def _stored_floats(info: ShaderInfo) -> list[str]:
    """The varying floats the vertex kernel stores, as both tiers convert them."""
    return [f"float({path})" for path in info.stored_varyings()]


def _vertex_outputs(info: ShaderInfo) -> list[str]:
    """From the vertex shader's result ``out``: the position p and varyings vv."""
    return ["p = out"] if info.pos_only else ["p = out[0]", "vv = out[1]"]


def vertex_kernel(attr_spec, info: ShaderInfo, quick: bool = False) -> str:
    """``_pr_vertex``: the vertex shader over a share of the vertices; stores the clip position
    and the varying floats the fragment shader reads (``ShaderInfo.stored_varyings``).
    ``quick``: the quick tier's kernel (``quick_vertex_module_source``), which calls the
    program's ``_pr_vshade`` through the pointer ``shader``, its last argument."""
    aparams = "".join(f"A_{n}, " for n, _ in attr_spec)
    fields = _attribute_fields(attr_spec)
    # Instanced draws shade the nv vertices instance after instance (nv = n otherwise), reading
    # attribute k's row j of the vertex or, with divisor divs[k] > 0, the instance's row.
    # gl_VertexID is the vertex's index in the user's arrays, gl_InstanceID the instance's.
    body = ["j = i", "inst = 0", block("if nv != n:", "j = i % nv", "inst = i // nv")]
    body += [f"r{k} = j if divs[{k}] == 0 else inst // divs[{k}]" for k in range(len(attr_spec))]
    nvar = len(info.stored_varyings())
    if quick:
        args = ", ".join(["ut", _tuple(fields)] + [_VS_IDS[x] for x in info.vs_inputs])
        body += [f"out = _pr_call(shader, ({args},))"]
        body += [f"pos_out[i, {c}] = out[0][{c}]" for c in range(4)]
        body += [f"var_out[i, {col}] = out[1][{col}]" for col in range(nvar)]
        head = f"def _pr_vertex(part, nparts, n, nv, divs, {aparams}ut, pos_out, var_out, shader):"
        uniforms = []
    else:
        extra = "".join(f", {_VS_IDS[x]}" for x in info.vs_inputs)
        body += [f"a = _PrAttributes({', '.join(fields)})", f"out = _pr_vs(a, u{extra})"]
        body += _vertex_outputs(info)
        body += [f"pos_out[i, {c}] = float(p[{c}])" for c in range(4)]
        body += [f"var_out[i, {col}] = {x}" for col, x in enumerate(_stored_floats(info))]
        head = f"def _pr_vertex(part, nparts, n, nv, divs, {aparams}ut, pos_out, var_out):"
        uniforms = ["u = _PrUniforms(*ut)"]
    kernel = code("@_pr_njit(cache=True, nogil=True)",
                  block(head, *uniforms, "lo = n * part // nparts", "hi = n * (part + 1) // nparts",
                        block("for i in range(lo, hi):", *body)))
    check_reads(kernel, MODULE_GLOBALS | ({"_pr_call"} if quick else set()), "the vertex kernel")
    return "\n".join(emit(kernel.lines)) + "\n"


def vertex_shading_function(attr_spec, info: ShaderInfo) -> str:
    """``_pr_vshade``, the program's vertex shader as the quick tier's vertex kernel calls it:
    from the uniforms' plain tuple, the attributes' values (as the full kernel builds them) and
    the built-in inputs, the clip position and the stored varying floats, converted as the full
    kernel converts them before storing."""
    ids = [_VS_IDS[x] for x in info.vs_inputs]
    body = ["u = _PrUniforms(*ut)", "a = _PrAttributes(*av)", f"out = _pr_vs({', '.join(['a', 'u'] + ids)})"]
    body += _vertex_outputs(info)
    pos = _tuple([f"float(p[{c}])" for c in range(4)])
    body.append(f"return {pos}, {_tuple(_stored_floats(info))}")
    fn = code("@_pr_njit(nogil=True, **_PR_COPY)",
              block(f"def _pr_vshade({', '.join(['ut', 'av'] + ids)}):", *body))
    check_reads(fn, MODULE_GLOBALS, "the vertex shading function")
    return "\n".join(emit(fn.lines)) + "\n"


def quick_vertex_module_source(attr_spec, info: ShaderInfo) -> str:
    """The quick tier's vertex kernel module: it depends on the attributes' widths, the vertex
    shader's built-in inputs and how many varying floats are stored, not on the shader's code."""
    return QUICK_HEADER + "\n\n" + vertex_kernel(attr_spec, info, quick=True)


# ----------------------------------------------------------------------------------------------
# The tile kernel's sub-stages. Each returns its code unindented; names: raster.py's table.


class Staged(NamedTuple):
    """A sub-stage's code per triangle (``{load}``) and per pixel."""
    triangle: Code
    pixel: Code


def varying_loads(nvar: int, precision: str = "float64") -> Code:
    """Per triangle: stored varying float j at vertex k, as t{j}_{k} (rounded to float32 in the
    float32 precision, with dt{j}_1, dt{j}_2 its differences from vertex 0: ``interpolation``)."""
    load = "np.float32(var[i{k}, {j}])" if precision == "float32" else "var[i{k}, {j}]"
    lines = [f"t{j}_{k} = " + load.format(j=j, k=k) for j in range(nvar) for k in range(3)]
    if precision == "float32":
        lines += [f"dt{j}_{k} = t{j}_{k} - t{j}_0" for j in range(nvar) for k in (1, 2)]
    return code(*lines, title="varyings at the vertices")


class ScreenWeights(NamedTuple):
    triangle: Code  # per triangle: the slopes and vertex values in the draw's precision
    row: Code  # per row
    pixel: Code  # per pixel: l0, l1, l2
    depth: Code  # per pixel: zr, z


def screen_weights(precision: str, offset: bool = False) -> ScreenWeights:
    """The screen barycentrics l0, l1, l2 at the pixel centre, stepped along the row from its
    first pixel in the block of ``raster.ROW_BLOCK`` columns holding the tile (``xa``), and the
    window depth zr interpolated with them, then clamped to [0, 1] as z.

    In float64 (``Program(precision="float64")``) everything is computed from the template's
    float64 values. In float32 (the default, as GPUs and llvmpipe interpolate) the row's
    start, the slopes, the vertex depths and 1/w are rounded to float32 once and the per-pixel
    arithmetic, the weights and the varyings' interpolation are float32; coverage stays exact
    integer arithmetic either way. With ``offset`` the triangle's polygon offset ``po``
    (``depth_offset``) is added before the clamp, as llvmpipe adds it to the depth plane.
    """
    if precision == "float64":
        return ScreenWeights(Code(), Code(), code(*(f"l{k} = l{k}s + fa{k} * o" for k in range(3))),
                             code("zr = l0 * z0 + l1 * z1 + l2 * z2" + (" + po" if offset else ""),
                                  "z = min(max(zr, 0.0), 1.0)"))
    # Depth as its plane, as llvmpipe's: the row's start rounded once from float64, one float32
    # step per pixel (within 2 float32 ulps of the float64 depth; the sum of three rounded
    # barycentric terms is not).
    tri = [f"{n}{k} = np.float32({src}{k})" for n, src in (("sa", "fa"), ("sq", "q")) for k in range(3)]
    tri.append("sdz = np.float32(fa0 * z0 + fa1 * z1 + fa2 * z2)")
    if offset:
        tri.append("spo = np.float32(po)")
    return ScreenWeights(
        code(*tri, title="float32 precision: slopes, 1/w"),
        code(*(f"sl{k} = np.float32(l{k}s)" for k in range(3)),
             "szr = np.float32(l0s * z0 + l1s * z1 + l2s * z2)"),
        # o (unsigned, below ROW_BLOCK) through int32: AVX2 converts int32 lanes to float32
        # in one instruction and has no packed conversion from 64-bit integers (the same value)
        code("so = np.float32(np.int32(o))", *(f"l{k} = sl{k} + sa{k} * so" for k in range(3))),
        code("zr = szr + sdz * so" + (" + spo" if offset else ""),
             "z = min(max(zr, np.float32(0.0)), np.float32(1.0))"))


def depth_offset(fmt) -> Code:
    """Per triangle: glPolygonOffset's ``po = factor * DZ + r * units`` as llvmpipe computes it
    (lp_state_setup.c): DZ = max(|dz/dx|, |dz/dy|) of the window-depth plane (not the gradient's
    length, which GL also allows); r = 2 / (2^bits - 1) for the unorm formats (llvmpipe's) (folded into
    ``offset[1]`` by the draw), and for float32 depth 2^(e - 23) with e the exponent of the
    triangle's largest |z| as a float32 (0 below float32's normal range, as llvmpipe's clamp).
    ``offset`` is the draw's (factor, r * units, units) array."""
    lines = ["pdzx = fa0 * z0 + fa1 * z1 + fa2 * z2", "pdzy = fb0 * z0 + fb1 * z1 + fb2 * z2",
             "po = offset[0] * max(abs(pdzx), abs(pdzy)) + offset[1]"]
    if fmt == "float32":
        lines += ["pmz = float(np.float32(max(abs(z0), max(abs(z1), abs(z2)))))",
                  "pme = math.frexp(pmz)[1]",  # pmz = f 2^pme, 0.5 <= f < 1: exponent pme - 1
                  block("if pme > -103:", "po += offset[2] * math.ldexp(1.0, pme - 24)")]
    return code(*lines, title=f"polygon offset ({fmt} depth)")


def weights(mode: str, precision: str = "float64") -> Code:
    """Per pixel: the weights b0, b1, b2 of the vertices' varyings, perspective-correct (the
    screen barycentrics over w, renormalised; ``mode`` "perspective") or affine (the screen
    barycentrics); ws, the sum of l_k / w_k, is gl_FragCoord.w either way."""
    q, one = ("sq", "np.float32(1.0)") if precision == "float32" else ("q", "1.0")
    lines = [f"w{k} = l{k} * {q}{k}" for k in range(3)] + ["ws = w0 + w1 + w2", f"iw = {one} / ws"]
    if mode == "perspective":
        lines += [f"b{k} = w{k} * iw" for k in range(3)]
    else:
        lines += [f"b{k} = l{k}" for k in range(3)]
    return code(*lines, title=f"weights: {mode}, {precision}")


def flat_loads(info: ShaderInfo) -> Code:
    """Per triangle: each flat varying float j as tf{j}, the value at the provoking vertex of
    the user's triangle (``indices[parent[ti]]``: its last vertex, or its first), so that the
    pieces of a clipped triangle and the vertex order of setup do not change it."""
    quals = info.stored_qualifiers()
    lines = []
    for k, which in ((2, "flat_last"), (0, "flat_first")):
        cols = [j for j, q in enumerate(quals) if q == which]
        if cols:
            lines.append(f"pv{k} = indices[parent[ti], {k}]")
            lines += [f"tf{j} = var[pv{k}, {j}]" for j in cols]
    return code(*lines, title="flat varyings: the provoking vertex")


def fragment_inputs(info: ShaderInfo, front_ccw: bool = True) -> Code:
    """Per triangle: gl_PrimitiveID (``pid``, the user's triangle) and gl_FrontFacing (``ff``):
    the sign of the determinant of the user's triangle's clip-space (x, y, w), its orientation
    in GL's y-up window (right also for vertices behind the eye, as homogeneous rasterization's),
    against the draw's front face."""
    need = set(info.fs_inputs)
    lines = []
    if need & {"front_facing", "primitive_id"}:
        lines.append("pid = parent[ti]")
    if "primitive_id" in need:  # counted per instance, as GL's (nprim: primitives per instance)
        # points and lines: the point's or segment's index, the 4th column (pipeline._kernel_indices)
        lines.append("gpid = (indices[pid, 3] if indices.shape[1] > 3 else pid) % nprim")
    if "point_coord" in need:  # gl_PointCoord (s, t) at the vertices: two columns after the varyings
        lines += [f"pc{c}_{k} = var[i{k}, {info.nvar + c}]" for c in range(2) for k in range(3)]
    if "front_facing" in need:
        for k in range(3):
            lines.append(f"jf{k} = indices[pid, {k}]")
            lines += [f"h{c}{k} = pos_clip[jf{k}, {i}]" for c, i in (("x", 0), ("y", 1), ("w", 3))]
        lines.append("fdet = hx0 * (hy1 * hw2 - hw1 * hy2) + hy0 * (hw1 * hx2 - hx1 * hw2)"
                     " + hw0 * (hx1 * hy2 - hy1 * hx2)")
        # points and lines (indices' 4th column) are front faces, whatever their squares' winding
        lines.append(f"ff = (fdet > 0.0) == {bool(front_ccw)} or indices.shape[1] > 3")
    return code(*lines, title="built-in inputs: gl_PrimitiveID, gl_FrontFacing, gl_PointCoord")


def barycentric_inputs(info: ShaderInfo) -> Staged:
    """gl_BaryCoord (``gb``), gl_BaryCoordNoPersp (``gn``) and their exact derivatives per pixel
    (``gbd``, ``gnd``: ``pr.Derivatives``, d/dx along a row, d/dy down the rows, as ``dv``), as
    GL_EXT_fragment_shader_barycentric's, of the user's triangle (so clipping does not change them).

    With the user's clip-space columns h_k = (x_k, y_k, w_k) and the cofactors c_k = h_a x h_b
    ((a, b) the other two vertices, as ``builtin_outputs``), al_k = c_k . (xn, yn, 1) is affine in
    NDC and the perspective-correct barycentrics are al_k / sum(al). Since c_k . h_j = det [h0 h1
    h2] when j == k and 0 otherwise, sum_k w_k c_k = det (0, 0, 1): the screen-linear barycentrics
    al_k w_k / det are affine in the window with constant slopes, so |l_k| / |grad l_k| is the
    exact distance in pixels to the line of edge k (the wireframe set's edge width).
    """
    need = BARY_FS & set(info.fs_inputs)
    if not need:
        return Staged(Code(), Code())
    tri = ["gbt = parent[ti]", "gsx = 2.0 / width", "gsy = 2.0 / height"]
    for k in range(3):
        tri.append(f"gj{k} = indices[gbt, {k}]")
        tri += [f"g{c}{k} = pos_clip[gj{k}, {i}]" for c, i in (("x", 0), ("y", 1), ("w", 3))]
    for k, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
        tri += [f"gkx{k} = gy{a} * gw{b} - gw{a} * gy{b}", f"gky{k} = gw{a} * gx{b} - gx{a} * gw{b}",
                f"gkw{k} = gx{a} * gy{b} - gy{a} * gx{b}"]
    pix = ["gxn = (px + 0.5) * gsx - 1.0", "gyn = 1.0 - fy * gsy"]
    pix += [f"ga{k} = gkx{k} * gxn + gky{k} * gyn + gkw{k}" for k in range(3)]
    if need & {"bary", "bary_derivatives"}:
        tri += ["gsumx = gkx0 + gkx1 + gkx2", "gsumy = gky0 + gky1 + gky2"]
        pix += ["gs = ga0 + ga1 + ga2", "gi = 1.0 / gs if gs != 0.0 else 0.0"]
        pix += [f"gb{k} = ga{k} * gi" for k in range(3)]
        pix.append("gb = _PrVec3(gb0, gb1, gb2)")
        if "bary_derivatives" in need:  # d(al_k / s) = (d al_k - b_k ds) / s, NDC to pixels
            dx = ", ".join(f"(gkx{k} - gb{k} * gsumx) * gi * gsx" for k in range(3))
            dy = ", ".join(f"(gb{k} * gsumy - gky{k}) * gi * gsy" for k in range(3))
            pix.append(f"gbd = _PrDerivatives(_PrVec3({dx}), _PrVec3({dy}))")
    if need & {"bary_noperspective", "bary_noperspective_derivatives"}:
        tri += ["gdet = gx0 * gkx0 + gy0 * gky0 + gw0 * gkw0",
                "gid = 1.0 / gdet if gdet != 0.0 else 0.0"]
        tri += [f"gq{k} = gw{k} * gid" for k in range(3)]
        pix.append("gn = _PrVec3(ga0 * gq0, ga1 * gq1, ga2 * gq2)")
        if "bary_noperspective_derivatives" in need:  # constant per triangle
            dx = ", ".join(f"gkx{k} * gq{k} * gsx" for k in range(3))
            dy = ", ".join(f"-gky{k} * gq{k} * gsy" for k in range(3))
            tri.append(f"gnd = _PrDerivatives(_PrVec3({dx}), _PrVec3({dy}))")
            if need == {"bary_noperspective_derivatives"}:
                pix = []
    return Staged(code(*tri, title="built-in inputs: barycentrics, per triangle"),
                  code(*pix, title="built-in inputs: barycentrics"))


def varyings_tuple(info: ShaderInfo, flat: list[str]) -> str:
    """The varyings' tuple built from flat component names (zeros for unread groups)."""
    if info.pos_only:
        return "()"
    if info.vstruct is None:
        return flat[0] if 0 in info.used_groups else "0.0"
    flat = list(flat)
    parts = [varying_expr(child, flat) if g in info.used_groups else zeros_expr(child)
             for g, child in enumerate(info.vstruct)]
    return build_tuple(info.vstruct, parts)


def _varying_floats(info: ShaderInfo, precision: str) -> list[str]:
    """The interpolated floats f{j} as the fragment shader's ``v`` holds them (both tiers)."""
    wrap = "float(f{j})" if precision == "float32" else "f{j}"
    return [wrap.format(j=j) for j in range(info.nvar)]


def interpolation(info: ShaderInfo, precision: str = "float64", tuple_v: bool = True) -> Code:
    """Per pixel: each stored varying float interpolated, f{j}, and the tuple ``v`` passed to
    the fragment shader (a scalar varying float32 in the float32 precision: Numba's ``float``
    keeps a float32 one, ``interpolated_types``; a vector one is ``pr``'s vector, whose
    components are float64 in compiled code); without ``tuple_v``
    (the quick tier, whose ``_pr_shade`` builds ``v``) the floats alone.

    float32 interpolates from vertex 0 along the differences, t0 + b1 (t1 - t0) + b2 (t2 - t0),
    as a GPU's plane equations do: a value equal at the three vertices is that value at every
    pixel (b0 t + b1 t + b2 t is not, in float32: the weights' sum is 1 only to a few ulps).
    float64 keeps the weighted sum, whose ulps vanish when stored (and whose bytes it keeps)."""
    lines = []
    f32 = precision == "float32"
    for j, q in enumerate(info.stored_qualifiers()):
        w = {"smooth": "b", "noperspective": "l"}.get(q)  # noperspective: the screen barycentrics
        if w is None:
            lines.append(f"f{j} = tf{j}")
        elif f32:
            lines.append(f"f{j} = t{j}_0 + {w}1 * dt{j}_1 + {w}2 * dt{j}_2")
        else:
            lines.append(f"f{j} = {w}0 * t{j}_0 + {w}1 * t{j}_1 + {w}2 * t{j}_2")
    if tuple_v:
        lines.append(f"v = {varyings_tuple(info, _varying_floats(info, precision))}")
    return code(*lines, title="interpolation")


def derivatives(info: ShaderInfo, mode: str, tuple_dv: bool = True) -> Staged:
    """Exact screen-space derivatives (GLSL's dFdx/dFdy, without 2x2 quads) as ``dv`` (without
    ``tuple_dv``, the quick tier's, the floats dx{j} and dy{j} alone).

    The screen weights l_k are affine in x and y (slopes fa_k, fb_k). Perspective-correct
    f = N / s, with N = sum l_k q_k t_k and s = sum l_k q_k, so df/dx = (dN/dx - f ds/dx) / s;
    the slopes of N and s are constant per triangle. Affine: df/dx is constant per triangle.
    """
    tri, pix = [], []
    quals = info.stored_qualifiers()
    for axis, g in (("x", "fa"), ("y", "fb")):
        tri.append(f"s{axis} = {g}0 * q0 + {g}1 * q1 + {g}2 * q2")
        for j in range(info.nvar):
            if quals[j].startswith("flat"):
                tri.append(f"d{axis}{j} = 0.0")
            elif mode == "perspective" and quals[j] == "smooth":
                tri.append(f"n{axis}{j} = {g}0 * q0 * t{j}_0 + {g}1 * q1 * t{j}_1 + {g}2 * q2 * t{j}_2")
                pix.append(f"d{axis}{j} = (n{axis}{j} - f{j} * s{axis}) * iw")
            else:
                tri.append(f"d{axis}{j} = {g}0 * t{j}_0 + {g}1 * t{j}_1 + {g}2 * t{j}_2")
    if tuple_dv:
        pix.append(f"dv = {_derivatives_tuple(info)}")
    return Staged(code(*tri, title="derivatives: slopes"), code(*pix, title="derivatives"))


def _derivatives_tuple(info: ShaderInfo) -> str:
    dx = varyings_tuple(info, [f"dx{j}" for j in range(info.nvar)])
    dy = varyings_tuple(info, [f"dy{j}" for j in range(info.nvar)])
    return f"_PrDerivatives({dx}, {dy})"


class Coverage(NamedTuple):
    """The coverage sub-stage: per triangle, the row's span, per pixel."""
    triangle: Code
    span: Code
    pixel: Code


def edge_walks(offset: str) -> list[str]:
    """Per triangle: each edge's x bound on the first row and its exact step (``raster.edge_walk``);
    ``offset`` ("" or " + em{e}") widens the edge to its most permissive sample."""
    return [f"wq{e}, wr{e}, wg{e}, wh{e}, wd{e} = edge_walk(a{e}, c{e}{offset.format(e=e)}, d{e})"
            for e in range(3)]


def span_step(offset: str) -> Code:
    """Per row: the covered span [xl, xr] in the tile from the three edge walks (the exact spans
    ``raster.row_span`` solves with divisions), with ``xs`` its first pixel in the triangle's box
    whatever the tile (where its interpolation starts), then each walk stepped to the next row."""
    lines = ["xs = xt", "xr = bx1"]
    for e in range(3):
        lines += [block(f"if a{e} > 0:", f"xs = max(xs, wq{e} + 1)"),
                  block(f"elif a{e} < 0:", f"xr = min(xr, wq{e})"),
                  block(f"elif c{e}{offset.format(e=e)} < 0:", "xr = bx0 - 1")]
    lines.append("xl = max(xs, bx0)")
    for e in range(3):
        lines += [f"wq{e} += wg{e}", f"wr{e} += wh{e}", block(f"if wr{e} >= wd{e}:", f"wr{e} -= wd{e}",
                                                                 f"wq{e} += 1")]
    return code(*lines, title="coverage: the row's span")


def coverage(samples: int) -> Coverage:
    """Which pixels (one sample at the centre) or samples (MSAA 4x) a triangle covers.

    Single-sampled, the row's span is exact and nothing is tested per pixel. Multisampled, the span
    holds every pixel with a covered sample (each edge at its most permissive sample offset: a
    superset of the union) and ``cv`` marks the covered samples exactly, with the integer edge
    functions offset per sample; ``zo{s}`` is the depth offset of each sample from the centre.
    """
    if samples == 1:
        return Coverage(code(*edge_walks(""), title="coverage: edge walks"), span_step(""), Code())
    half = SUBPIXEL // 2
    pos = MSAA4_POSITIONS
    tri = [f"e{e}_{s} = (d{e} * {oy - half} + a{e} * {ox - half}) // SUBPIXEL"
           for s, (ox, oy) in enumerate(pos) for e in range(3)]
    tri += ["dzx = fa0 * z0 + fa1 * z1 + fa2 * z2", "dzy = fb0 * z0 + fb1 * z1 + fb2 * z2"]
    tri += [f"zo{s} = dzx * {(ox - half) / SUBPIXEL!r} + dzy * {(oy - half) / SUBPIXEL!r}"
            for s, (ox, oy) in enumerate(pos)]
    tri += [f"em{e} = max(max(e{e}_0, e{e}_1), max(e{e}_2, e{e}_3))" for e in range(3)]
    tri += edge_walks(" + em{e}")
    span = span_step(" + em{e}")
    pix = [f"E{e} = a{e} * np.int64(px) + c{e}" for e in range(3)]  # px is unsigned: int64 math
    pix.append("cv = (" + "\n      | ".join(
        f"(np.int64((E0 + e0_{s} >= 0) & (E1 + e1_{s} >= 0) & (E2 + e2_{s} >= 0)) << {s})"
        for s in range(samples)) + ")")
    pix.append(block("if cv == 0:", "continue"))
    return Coverage(code(*tri, title=f"coverage: {samples} sample offsets"), span,
                    code(*pix, title="coverage of the samples"))


def depth_test(func, write: bool, fmt, samples: int, precision: str = "float64") -> Code:
    """The depth test ``func`` (a key of DEPTH_FUNCS, None for none) against a depth buffer of
    format ``fmt``: at the centre (a fragment that fails is dropped), or per covered sample
    (MSAA: the mask ``m`` of those that pass; a fragment with none is dropped)."""
    if samples == 1:
        if func is None:
            return Code()
        cond = DEPTH_FUNCS[func].format(z="zb", d="depth[py, px]")
        lines = [f"zb = {depth_encode(fmt, 'z', precision)}", block(f"if not ({cond}):", "continue")]
        if write:
            lines.append("depth[py, px] = zb")
        return code(*lines, title=f"depth test: {func}, {fmt}")
    if func is None:
        return code("m = cv", title="no depth test: every covered sample passes")
    lines = ["m = 0"]  # zr: the unclamped depth at the centre (template)
    for s in range(samples):
        cond = DEPTH_FUNCS[func].format(z="zb", d=f"depth[py, px, {s}]")
        passed = [f"m |= {1 << s}"] + ([f"depth[py, px, {s}] = zb"] if write else [])
        lines.append(block(f"if cv & {1 << s}:", f"zs = min(max(zr + zo{s}, 0.0), 1.0)",
                           f"zb = {depth_encode(fmt, 'zs', precision)}", block(f"if {cond}:", *passed)))
    lines.append(block("if m == 0:", "continue"))
    return code(*lines, title=f"depth test per sample: {func}, {fmt}")


def stencil_depth_test(func, write: bool, fmt, samples: int = 1, precision: str = "float64") -> Staged:
    """The stencil test, then the depth test ``func`` (None: none), in GL's order: a fragment
    failing the stencil test takes the face's sfail operation and is dropped, one failing the
    depth test takes dpfail and is dropped, one passing both takes dppass (and writes depth).
    Under MSAA each covered sample has its own stencil value and takes its own operation, as
    GL's (``stencil_depth_test_samples``). Per triangle: the numbers of its face (``sface``: 0
    front, 1 back) out of the draw's (2, 8) ``stencil_state`` (``targets.stencil.StencilFace.row``)."""
    tri = ["sfc = sface[ti]", "sfn = stencil_state[sfc, 0]", "sref = stencil_state[sfc, 1]",
           "srm = stencil_state[sfc, 2]", "swm = stencil_state[sfc, 3]",
           *(f"sop{k} = stencil_state[sfc, {4 + k}]" for k in range(3)), "srr = sref & srm"]
    if samples > 1:
        return Staged(code(*tri, title="stencil: the face's state"),
                      stencil_depth_test_samples(func, write, fmt, samples, precision))
    pix = ["sv = np.int64(stencil[py, px])", "svm = sv & srm",
           block(f"if not {stencil_test_code()}:", *stencil_op_code("sop0", "py, px"), "continue")]
    if func is not None:
        cond = DEPTH_FUNCS[func].format(z="zb", d="depth[py, px]")
        pix += [f"zb = {depth_encode(fmt, 'z', precision)}",
                block(f"if not ({cond}):", *stencil_op_code("sop1", "py, px"), "continue")]
    pix += stencil_op_code("sop2", "py, px")
    if func is not None and write:
        pix.append("depth[py, px] = zb")
    return Staged(code(*tri, title="stencil: the face's state"),
                  code(*pix, title=f"stencil test, then depth test: {func}, {fmt}"))


def stencil_depth_test_samples(func, write: bool, fmt, samples: int, precision: str = "float64") -> Code:
    """Per covered sample s (``cv``): the stencil test on ``stencil[py, px, s]``, then the depth
    test at the sample's depth (as ``depth_test``'s), each sample taking sfail, dpfail or dppass
    on its own value; ``m`` marks those passing both (a fragment with none is dropped)."""
    lines = ["m = 0"]
    for s in range(samples):
        idx = f"py, px, {s}"
        passed = [*stencil_op_code("sop2", idx), f"m |= {1 << s}"]
        if func is None:
            after = passed
        else:
            cond = DEPTH_FUNCS[func].format(z="zb", d=f"depth[{idx}]")
            after = [f"zs = min(max(zr + zo{s}, 0.0), 1.0)", f"zb = {depth_encode(fmt, 'zs', precision)}",
                     block(f"if {cond}:", *passed, *([f"depth[{idx}] = zb"] if write else [])),
                     block("else:", *stencil_op_code("sop1", idx))]
        lines.append(block(f"if cv & {1 << s}:", f"sv = np.int64(stencil[{idx}])", "svm = sv & srm",
                           block(f"if not {stencil_test_code()}:", *stencil_op_code("sop0", idx)),
                           block("else:", *after)))
    lines.append(block("if m == 0:", "continue"))
    return code(*lines, title=f"stencil test, then depth test, per sample: {func}, {fmt}")


class Builtins(NamedTuple):
    """The built-in outputs' code per draw (``{prologue}``), per triangle and per pixel, and the
    expressions of each output's components."""
    prologue: Code
    triangle: Code
    pixel: Code
    comps: dict[str, list[str]]


def builtin_outputs(names: set[str]) -> Builtins:
    """Code for the built-in outputs in ``names``; only what they need (BUILTIN_NEEDS) is made.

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
    pro = []
    if "ndc" in need:  # NDC of pixel centres, as the viewport transform inverted
        pro += ["ndc_sx = 2.0 / width", "ndc_sy = 2.0 / height"]
    rows = (0, 1, 2, 3) if "normal" in need else ((2, 3) if "dlin" in need else ())
    for r in rows:
        pro += [f"ip{r}{c} = inv_proj[{r}, {c}]" for c in range(4)]
    comps = {"triangle_id": ["tid"], "draw_id": ["draw_id"], "depth_window": ["z"],
             "depth_ndc": ["z * 2.0 - 1.0"], "depth_linear": ["dlin"], "normal": ["nx", "ny", "nz"],
             "barycentric": ["bc0", "bc1", "bc2"], "uv": ["ou", "ov"]}
    return Builtins(code(*pro, title="built-in outputs: per draw"),
                    code(*_builtin_triangle(need), title="built-in outputs: per triangle"),
                    code(*_builtin_pixel(need), title="built-in outputs"), comps)


def _builtin_triangle(need: set[str]) -> list[str]:
    tri = []
    if "pid" in need:
        tri.append("pid = parent[ti]  # the user's triangle, also for pieces of a clipped one")
        # its id (GL counts each instance's primitives from 0); a point's or segment's: column 3
        tri.append("tid = (indices[pid, 3] if indices.shape[1] > 3 else pid) % nprim")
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
        for k in range(3):
            tri += [f"tu{k} = uvattr[j{k}, 0]", f"tv{k} = uvattr[j{k}, 1]"]
    return tri


def _builtin_pixel(need: set[str]) -> list[str]:
    pix = []
    if "ndc" in need:
        pix += ["xn = (px + 0.5) * ndc_sx - 1.0", "yn = 1.0 - fy * ndc_sy"]
    if "dlin" in need:
        pix += ["zn = z * 2.0 - 1.0",
                "dlin = -(ip20 * xn + ip21 * yn + ip22 * zn + ip23)"
                " / (ip30 * xn + ip31 * yn + ip32 * zn + ip33)"]
    if "bary" in need:
        pix += [f"al{k} = kx{k} * xn + ky{k} * yn + kw{k}" for k in range(3)]
        pix += ["asum = al0 + al1 + al2", "asum = 1.0 / asum if asum != 0.0 else 0.0"]
        pix += [f"bc{k} = al{k} * asum" for k in range(3)]
    if "uv" in need:
        pix += ["ou = bc0 * tu0 + bc1 * tu1 + bc2 * tu2", "ov = bc0 * tv0 + bc1 * tv1 + bc2 * tv2"]
    return pix


def k_nearest() -> Code:
    """The K nearest fragments of the pixel whatever the depth test, nearest first; a fragment
    that ties with a stored one goes after it, so the order is submission order on ties."""
    return code(
        "kd = np.float32(dlin)",
        "kl = knn_depth.shape[2] - 1",
        block("if kd < knn_depth[py, px, kl]:",
              "kj = kl",
              block("while kj > 0 and knn_depth[py, px, kj - 1] > kd:",
                    "knn_depth[py, px, kj] = knn_depth[py, px, kj - 1]",
                    "knn_id[py, px, kj] = knn_id[py, px, kj - 1]",
                    "kj -= 1"),
              "knn_depth[py, px, kj] = kd",
              "knn_id[py, px, kj] = np.int32(tid)"),
        title="K-nearest: the fragment into the pixel's sorted list")


def target_bindings(outputs) -> tuple[Code, dict[str, str]]:
    """Per draw: each extra render target's array out of the ``targets`` tuple (in the order of
    ``State.outputs``; "knn" takes two); returns the code and each output's array name."""
    lines, names = [], {}
    k = 0
    for name, _, _ in outputs:
        if name == "color":
            continue
        if name == "knn":
            lines += [f"knn_id = targets[{k}]", f"knn_depth = targets[{k + 1}]"]
            k += 2
        else:
            names[name] = f"tg{k}"
            lines.append(f"tg{k} = targets[{k}]")
            k += 1
    return code(*lines, title="render targets"), names


def _tuple(items: list[str]) -> str:
    """A tuple expression of ``items`` (a 1-tuple keeps its comma)."""
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def interpolated_types(info: ShaderInfo, precision: str) -> list[str]:
    """The Numba type of each interpolated float f{j} as the fragment shader's ``v`` holds it:
    float32 in the float32 precision (Numba's ``float`` keeps a float32 a float32), except the
    flat ones, loaded as stored (float64); float64 otherwise. Their derivatives are float64."""
    if precision != "float32":
        return ["float64"] * info.nvar
    return ["float64" if q.startswith("flat") else "float32" for q in info.stored_qualifiers()]


def fs_uniforms_name(info: ShaderInfo) -> str:
    """The name the fragment shader's uniforms have where it is called."""
    return "u" if info.fs_uniforms is None else "uf"


def fs_uniforms_binding(info: ShaderInfo) -> Code:
    """``uf``, the fragment shader's uniforms (``ShaderInfo.fs_uniforms``), from ``u``; none
    when it is given them all."""
    if info.fs_uniforms is None:
        return Code()
    return code(f"uf = _PrFsUniforms({', '.join(f'u.{n}' for n in info.fs_uniforms)})",
                title="the uniforms the fragment shader reads")


def fragment_shader(info: ShaderInfo, outputs, precision: str = "float64", quick: bool = False) -> Code:
    """The fragment shader's call (with gl_FragCoord and the derivatives if it takes them), the
    discard, and the outputs that are written unpacked into o{n}_{c}.

    ``quick``: the quick tier's call (``tiers.py``) through the pointer ``shader`` to the
    program's ``_pr_shade`` (``shading_function``), which takes the uniforms' plain tuple ``ut``,
    the interpolated floats and (for ``dv``) their derivatives as float64 tuples, and the other
    inputs as they are, and returns the shader's result."""
    frag = ("_PrVec4(px + 0.5, fy, z, ws)" if precision == "float64"
            else "_PrVec4(px + 0.5, fy, float(z), float(ws))")
    inputs = {"frag_coord": frag, "derivatives": "dv", "front_facing": "ff", "primitive_id": "gpid",
              "point_coord": "_PrVec2(pcs, pct)",
              "bary": "gb", "bary_noperspective": "gn", "bary_derivatives": "gbd",
              "bary_noperspective_derivatives": "gnd"}
    lines = []
    if "point_coord" in info.fs_inputs:  # affine in the window, as the point's square is
        lines += [f"pc{n} = l0 * pc{c}_0 + l1 * pc{c}_1 + l2 * pc{c}_2" for c, n in enumerate("st")]
    if quick:  # the floats as the full tier's ``v`` and ``dv`` hold them (``interpolated_types``)
        floats = [_tuple(_varying_floats(info, precision))]
        if "derivatives" in info.fs_inputs:
            inputs["derivatives"] = ", ".join(_tuple([f"d{a}{j}" for j in range(info.nvar)]) for a in "xy")
        args = ", ".join(["ut"] + floats + [inputs[x] for x in info.fs_inputs])
        lines.append(f"res = _pr_call(shader, ({args},))")
    else:
        args = "v, " + fs_uniforms_name(info) + "".join(", " + inputs[x] for x in info.fs_inputs)
        lines.append(f"res = _pr_fs({args})")
    if info.can_discard:
        lines.append(block("if res is None:", "continue"))

    # Unpacking (not indexing) is what Numba can lower once an optional result is known not None.
    def unpack(src: str, slot: int) -> None:
        n = info.fs_outs[slot]
        names = [f"o{slot}_{c}" for c in range(1 if n is None else n)]
        lines.append(f"{', '.join(names)}{',' if n == 1 else ''} = {src}")

    if len(info.fs_outs) == 1:
        unpack("res", 0)
    else:
        lines.append(", ".join(f"r{j}" for j in range(len(info.fs_outs))) + " = res")
        for j in range(len(info.fs_outs)):
            if any(slot == j for _, slot, _ in outputs):
                unpack(f"r{j}", j)
    return code(*lines, title="fragment shader")


class Store(NamedTuple):
    """An output's store: ``values`` once per pixel, ``writes`` per covered sample under MSAA
    (code reading the destination, as blending, belongs there)."""
    values: Code
    writes: Code


def color_store(comps: list[str], state, idx: str, scalar_loop: bool = False) -> Store:
    """Store RGBA ``comps`` into the colour attachment at ``color[idx]``, blended when
    ``state.blend`` is set: clamped and rounded for rgba8 (one uint32 per pixel when
    ``packed_rgba8``), rounded once to float32 for rgba32f, encoded to sRGB first for srgb8 (RGB,
    not alpha); only the channels of the colour mask. ``scalar_loop``: the span loop is known to
    stay scalar (``vector_pack``), so an rgba8 pixel is packed with one vector of its channels."""
    packed = packed_rgba8(state.color_format, state.color_mask)
    prec = state.precision

    def unorm8(c):
        lines = unorm8_code(comps[c], c, precision=prec)
        return lines + srgb_encode_code(f"ch{c}") if state.color_format == "srgb8" and c < 3 else lines

    blend = None
    if state.blend is not None:
        blend = blend_code(state.blend, comps, idx, state.color_format, packed)
        comps = blend.result
    pieces = []  # per store: (lines converting the value, lines writing it)
    if packed and scalar_loop and state.color_format == "rgba8":
        # The same uint32 as the lines below, in a quarter of the instructions
        pieces.append(([f"pk = {pack_rgba8_code(comps, prec)}"], [f"color[{idx}] = pk"]))
    elif packed:
        # One 32-bit store per pixel into the uint32 view of the RGBA8 buffer (little-endian: R first).
        conv = [x for c in range(4) for x in unorm8(c)]
        packed_px = " | ".join(f"({unorm_code(f'ch{c}', '255.0', 32, prec)} << np.uint32({8 * c}))"
                               for c in range(4))
        pieces.append((conv + [f"pk = {packed_px}"], [f"color[{idx}] = pk"]))
    else:
        for c in (c for c in range(4) if state.color_mask[c]):
            if state.color_format in UNORM8_FORMATS:
                pieces.append((unorm8(c),
                               [f"color[{idx}, {c}] = {unorm_code(f'ch{c}', '255.0', 8, prec)}"]))
            else:
                pieces.append(([], [f"color[{idx}, {c}] = np.float32({comps[c]})"]))
    title = f"colour ({state.color_format})"
    if blend is not None:  # the blended value depends on the stored one: all of it per sample
        return Store(blend.source,
                     blend.blend + code(*[x for conv, w in pieces for x in conv + w], title=title))
    return Store(code(*[x for conv, _ in pieces for x in conv], title=title),
                 code(*[x for _, w in pieces for x in w], title=f"{title}: store"))


def target_store(name: str, tg: str, fmt: str, comps: list[str], idx: str,
                 precision: str = "float64") -> Store:
    """Store ``comps`` into the extra render target of output ``name``, array ``tg`` of format
    ``fmt``, at ``tg[idx]`` (rgba8 converted in the draw's ``precision``, as the colour).
    Targets are never blended."""
    ch = ATTACHMENT_FORMATS[fmt][1]
    title = f"output {name!r} ({fmt})"
    if fmt == "rgba8":
        values = [x for c in range(4) for x in unorm8_code(comps[c], c, f"{tg}c", precision)]
        writes = [f"{tg}[{idx}, {c}] = {unorm_code(f'{tg}c{c}', '255.0', 8, precision)}" for c in range(4)]
        return Store(code(*values, title=title), code(*writes, title=f"{title}: store"))
    if fmt == "r32i":
        writes = [f"{tg}[{idx}] = np.int32({comps[0]})"]
    elif ch == 1:
        writes = [f"{tg}[{idx}] = np.float32({comps[0]})"]
    else:
        writes = [f"{tg}[{idx}, {c}] = np.float32({comps[c]})" for c in range(ch)]
    return Store(Code(), code(*writes, title=title))


def vector_pack(info: ShaderInfo, quick: bool) -> bool:
    """Whether the span loop is known to stay scalar, so that its colour is packed as a vector
    (``color_store``): the quick tier calls the shader through a pointer, and a fragment shader
    that samples a texture reads texels at computed indices (LLVM's loop vectoriser cannot bound
    them, docs/performance.md section 9) with vector instructions of its own. Elsewhere the loop
    may vectorise across pixels, which a vector inside the loop would stop (fill-8x's kernel: 4x
    slower, section 13)."""
    return quick or info.fs_samples


def output_stores(info: ShaderInfo, state, builtin_comps: dict[str, list[str]],
                  targets: dict[str, str], quick: bool = False) -> Code:
    """Every output's store, in the order of ``state.outputs``: the values once per pixel (one
    shading), then, under MSAA, the writes per covered sample that passed (``m``)."""
    idx = "py, px" if state.samples == 1 else "py, px, s"
    values, writes = Code(), Code()
    for name, slot, fmt in state.outputs:
        if name == "knn":
            continue
        if slot >= 0:
            n = info.fs_outs[slot]
            comps = [f"o{slot}_{c}" for c in range(1 if n is None else n)]
            if len(comps) == 3 and (name == "color" or fmt == "rgba8"):
                comps.append("1.0")
        else:
            comps = builtin_comps[name]
        if name == "color":
            store = color_store(comps, state, idx, vector_pack(info, quick))
        else:
            store = target_store(name, targets[name], fmt, comps, idx, state.precision)
        values += store.values
        writes += store.writes
    if state.samples > 1 and writes:
        writes = code(block(f"for s in range({state.samples}):", block("if (m >> s) & 1:", *writes.lines)),
                      title="stores, per covered sample that passed")
    return values + writes


# ----------------------------------------------------------------------------------------------
# The glue: which sub-stage fills which placeholder of the template, in which order


def runs_shader(info: ShaderInfo, state) -> bool:
    """Whether the tile kernel calls the fragment shader: when one of its outputs is written or
    when it can discard (which decides coverage); a draw of built-ins alone costs no shading."""
    return info.can_discard or any(slot >= 0 for _, slot, _ in state.outputs)


def tile_slots(info: ShaderInfo, state, quick: bool = False) -> dict[str, Code]:
    """The code of each placeholder of ``raster.RASTER_TEMPLATE`` for this program and state;
    ``quick``: the quick tier's (``tiers.py``), which calls the shader through the pointer
    ``shader``, the last element of ``targets``."""
    builtin_names = {name for name, slot, _ in state.outputs if slot < 0}
    run_shader = runs_shader(info, state)
    builtins = builtin_outputs(builtin_names)
    bindings, targets = target_bindings(state.outputs)
    cov = coverage(state.samples)
    deriv = (derivatives(info, state.interpolation, not quick) if "derivatives" in info.fs_inputs
             else Staged(Code(), Code()))
    depth = depth_test(state.depth_func, state.depth_write, state.depth_format, state.samples,
                       state.precision)
    stencil_load = Code()
    if state.stencil:
        stencil_load, depth = stencil_depth_test(state.depth_func, state.depth_write, state.depth_format,
                                                 state.samples, state.precision)
    shader = fragment_shader(info, state.outputs, state.precision, quick) if run_shader else Code()
    screen = screen_weights(state.precision, state.depth_offset)
    # Fixed-function numbers that change per draw, not per variant, come after the render targets
    # in ``targets`` (so that changing them compiles nothing).
    nextra = sum(2 if name == "knn" else 1 for name, _, _ in state.outputs if name != "color")
    extra_bindings, extra_load = Code(), Code()
    if state.depth_offset:
        extra_bindings += code(f"offset = targets[{nextra}]", title="polygon offset")
        extra_load += depth_offset(state.depth_format or "depth24")
        nextra += 1
    if state.stencil:
        extra_bindings += code(f"stencil = targets[{nextra}]", f"stencil_state = targets[{nextra + 1}]",
                               f"sface = targets[{nextra + 2}]", title="stencil")
        extra_load += stencil_load
        nextra += 3
    if quick and run_shader:
        extra_bindings += code(f"shader = targets[{nextra}]", title="the quick tier's shading function")
    elif run_shader:
        extra_bindings += fs_uniforms_binding(info)
    bary = barycentric_inputs(info)
    stores = output_stores(info, state, builtins.comps, targets, quick)
    # Built-in values are computed where the first consumer needs them: before the depth test for
    # the K-nearest list (it sees every fragment), else only for fragments that pass.
    if "knn" in builtin_names:
        before_test, after_test = builtins.pixel + k_nearest(), Code()
    else:
        before_test, after_test = Code(), builtins.pixel
    if info.can_discard:  # the depth test waits for the shader's verdict
        early = Code()
        shade = shader + before_test + depth + after_test + stores
    else:
        early = before_test + depth
        shade = shader + after_test + stores
    return {
        "prologue": builtins.prologue + bindings + extra_bindings,
        "load": (extra_load + screen.triangle + varying_loads(info.nvar, state.precision) + flat_loads(info)
                 + deriv.triangle + cov.triangle + builtins.triangle
                 + fragment_inputs(info, state.front_ccw is not False) + bary.triangle),
        "span": cov.span,
        "row": screen.row,
        "barycentrics": screen.pixel,
        "coverage": cov.pixel,
        "window_depth": screen.depth,
        "early": early,
        "weights": weights(state.interpolation, state.precision),
        "interp": (interpolation(info, state.precision, not quick) + deriv.pixel + bary.pixel
                   if run_shader else Code()),
        "shade": shade,
    }


def tile_kernel(info: ShaderInfo, state, quick: bool = False) -> str:
    """``_pr_raster``, the tile kernel's source for this program and state (``compiler.State``).

    ``info.fs_outs`` has, per fragment shader output, its length (None for a scalar);
    ``state.outputs`` says which outputs (of the shader, or built-in) go to which attachment.
    ``quick``: the quick tier's kernel (``quick_module_source``).
    """
    known = MODULE_GLOBALS | {"_pr_call"} if quick else MODULE_GLOBALS | info.class_names
    return fill(RASTER_TEMPLATE, tile_slots(info, state, quick), known)


# ----------------------------------------------------------------------------------------------
# The quick tier (``tiers.py``): the shading function, and the tile kernel calling it


def shading_function(info: ShaderInfo) -> str:
    """``_pr_shade``, the program's fragment shader as the quick tier's kernel calls it: from
    the uniforms' plain tuple, the interpolated varying floats (and their derivatives, for
    ``dv``) and the built-in inputs, it builds the uniforms, ``v`` and ``dv`` exactly as the full
    tier's kernel does and returns the shader's result. Compiled per program, not cached
    (``compiler.py`` compiles it when the quick tier draws)."""
    names = {"frag_coord": "fc", "derivatives": "dxl, dyl", "front_facing": "ff", "primitive_id": "gpid",
             "point_coord": "pc", "bary": "gb", "bary_noperspective": "gn", "bary_derivatives": "gbd",
             "bary_noperspective_derivatives": "gnd"}
    body = ["u = _PrUniforms(*ut)", *fs_uniforms_binding(info).lines]

    def unpack(prefix: str, src: str) -> None:
        if info.nvar:
            names = ", ".join(f"{prefix}{j}" for j in range(info.nvar))
            body.append(names + (", = " if info.nvar == 1 else " = ") + src)
    unpack("f", "fl")
    body.append(f"v = {varyings_tuple(info, [f'f{j}' for j in range(info.nvar)])}")
    args = ["v", fs_uniforms_name(info)]
    for x in info.fs_inputs:
        if x == "derivatives":
            unpack("dx", "dxl")
            unpack("dy", "dyl")
            body.append(f"dv = {_derivatives_tuple(info)}")
            args.append("dv")
        else:
            args.append(names[x])
    body.append(f"return _pr_fs({', '.join(args)})")
    params = ", ".join(["ut", "fl"] + [names[x] for x in info.fs_inputs])
    fn = code("@_pr_njit(nogil=True, **_PR_COPY)", block(f"def _pr_shade({params}):", *body))
    check_reads(fn, MODULE_GLOBALS | info.class_names, "the shading function")
    return "\n".join(emit(fn.lines)) + "\n"


QUICK_HEADER = '''"""Generated by pyraster: a kernel of the quick tier (pyraster/frontend/tiers.py),
shared by every shader of one pipeline state and layout. Do not edit; delete to recompile.
"""
import math

''' + _PRELUDE + '''from pyraster.frontend.tiers import call as _pr_call


@njit(nogil=True)
def _PrUniforms(*ut):
    # the uniforms stay the plain tuple here: the program's _pr_shade makes its struct of them
    return ut
'''


def quick_module_source(info: ShaderInfo, state) -> str:
    """The quick tier's module: its header and the tile kernel that calls the shading function
    through a pointer. It depends on the state and on what the template's pieces read of
    ``info`` (the varyings' count and qualifiers, the built-in inputs, the outputs' shapes, the
    discard), not on the shader's code, so programs alike in those share it (``compiler.py``
    keys it by its text)."""
    return QUICK_HEADER + "\n\n" + tile_kernel(info, state, quick=True)
