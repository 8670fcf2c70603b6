"""Rasterization, interpolation, fragment stage and output merger, per screen tile.

Stage: after binning. This file holds the fixed helpers (edge functions, row spans), the template
of the tile kernel and the table of the names its code shares; ``frontend/codegen.py`` generates
the pieces that fill the template (one generator per fixed-function sub-stage: weights,
interpolation, derivatives, coverage, depth test, built-in outputs, stores; blending in
``targets/blend.py``) and ``stages/emitter.py`` places them. Tiles run in parallel (each thread of
``parallel.py`` claims the next tile from a shared queue, heaviest first by binning's work
estimate, ``tile_order`` and ``next_tile``); within a tile, triangles run in submission order, so
output bytes do not depend on the thread count or on which thread drew which tile.

Rules (as OpenGL implementations, llvmpipe among them):
- vertices are snapped to 1/256 pixel (``SUBPIXEL_BITS``) and edge functions are exact int64;
- a pixel is sampled at its centre (px + 0.5, py + 0.5);
- a centre exactly on an edge belongs to the triangle only if the edge is a left edge or a top edge
  in OpenGL's y-up window coordinates (top-left rule; in our image, row 0 on top, a horizontal edge
  with the triangle above it), so a pixel on a shared edge is drawn exactly once;
- within each tile row, the covered span is solved from the three edge functions (no per-pixel
  inside test);
- multisampling (4x, ``MSAA4_POSITIONS``): coverage and depth per sample with the same exact
  edge functions and fill rule, the fragment shader once per pixel at its centre, its outputs
  stored in the covered samples that pass (the resolve is ``framebuffer.py``'s);
- coverage uses the snapped vertices; interpolation uses the unsnapped window positions (as
  llvmpipe's plane equations do): depth is affine in screen space (window z interpolated with
  screen barycentrics), varyings perspective-correct (weights l_i / w_i, renormalised) unless the
  program asks for "affine".

Inputs (from ``assembly.py`` and ``binning.py``): tri (T, 3), tbox (T, 4), fix (n, 2), win (n, 4),
var (n, k), bin_start, bin_items; for built-in outputs, parent (T,), the clip positions and
indices of the input triangles. Outputs: the framebuffer's colour (H, W, 4), depth (H, W) and
extra render targets (with a sample axis after W when multisampled), and per-tile fragment
counts. Not here: clipping, culling, binning, the anti-aliasing resolve.

Names of the tile kernel
------------------------
The template and the generated pieces talk through these local names (besides the kernel's
arguments). ``{k}`` is a vertex (0-2, edge ``{e}`` is opposite vertex ``e``), ``{j}`` a stored
varying float, ``{s}`` a sample, ``{c}`` a channel, ``{n}`` a render target. "defined by" is the
template or the generator in ``frontend/codegen.py`` (``blend_code``: ``targets/blend.py``).
Window space has y down, row 0 on top; 1/256 px is ``SUBPIXEL``; tests/test_emitter.py checks
that every name a kernel assigns is in this table.

==========================  ============================================================  ===============
name                        meaning (space, units)                                        defined by
==========================  ============================================================  ===============
u                           the uniforms, a ``_PrUniforms`` made from the tuple ``ut``     template
uf                          the uniforms the fragment shader reads, a ``_PrFsUniforms``   fs_uniforms_binding
order                       the tiles with work, heaviest first (``tile_order``)          template
t, tx, ty                   tile index, its column and row                                template
tx0, ty0, tx1, ty1          the tile's first and last pixel (window px)                   template
nfrag                       fragments written in the tile                                 template
nrow                        fragments written in the row (int32: 8 float32 lanes)         template
k, ti                       bin entry; its triangle, a row of ``tri``                     template
kn                          the tile's last bin entry (``prefetch_triangles`` looks ahead) template
xt                          the triangle's first pixel column, its box's (window px)      template
bx0, by0, bx1, by1          the triangle's pixel box within the tile (window px)          template
i{k}                        the triangle's vertices (rows of fix, win, var)               template
X{k}, Y{k}                  snapped vertex position (window, 1/256 px)                    template
a{e}, d{e}, c{e}            edge function's step per column, per row; value (1/256^2 px)  template
xf{k}, yf{k}                unsnapped vertex position (window px)                         template
af, ia                      twice the signed area (window px^2); its inverse              template
fa{k}, fb{k}                d l_k / dx, d l_k / dy (per px)                               template
z{k}, q{k}                  vertex depth (window, [0, 1]); 1 / w_clip                     template
py, px                      pixel row and column (window px; px unsigned)                 template
xl, xr                      the row's covered pixels in the tile (window px)              coverage
xs                          the row's first covered pixel, whatever the tile (window px)  coverage
xa                          where the row's interpolation starts: its first pixel in the  template
                            ROW_BLOCK columns holding the tile
wq{e}, wr{e}, wg{e}, wh{e}  edge e's x bound on this row, remainder; their steps per row     coverage
wd{e}                       edge e's divisor, abs(a{e}) (1/256^2 px per px)               coverage
fy, fx                      centre of row py; of pixel xa (window px)                     template
l0s, l1s, l2s, o            screen barycentrics at (fx, fy); px - xa                      template
sa{k}, sq{k}, sdz           float32 precision: fa{k}, q{k}, d z / dx, in float32          screen_weights
sl{k}, szr, so              float32 precision: l{k}s, the row's first depth; o            screen_weights
l{k}                        screen (affine) barycentrics at the pixel centre              screen_weights
zr, z                       depth at the centre (window); clamped to [0, 1]               screen_weights
t{j}_{k}                    stored varying float j at vertex k                            varying_loads
dt{j}_{k}                   float32 precision: t{j}_{k} - t{j}_0, k = 1, 2                varying_loads
sx, sy                      slopes of s = sum l_k q_k (per px)                            derivatives
nx{j}, ny{j}                slopes of N_j = sum l_k q_k t{j}_k (per px)                   derivatives
dx{j}, dy{j}                d f_j / dx, d f_j / dy (per px)                               derivatives
dv                          (v_dx, v_dy), each shaped like ``v``                          derivatives
e{e}_{s}                    offset of edge e at sample s from the centre (1/256^2 px)     coverage
em{e}                       largest of e{e}_{s} over the samples (1/256^2 px)             coverage
dzx, dzy, zo{s}             depth slopes (per px); depth offset of sample s (window)      coverage
E{e}                        edge function at the pixel centre (1/256^2 px)                coverage
cv                          covered samples: bit s for sample s                           coverage
zb                          depth as the depth buffer stores it (its format)              depth_test
zs                          depth at sample s, clamped to [0, 1] (window)                 depth_test
m                           samples that pass the depth test: bit s                       depth_test
w{k}, ws, iw                l_k q_k; their sum (gl_FragCoord.w); 1 / ws                   weights
b{k}                        interpolation weights: perspective-correct, or l{k} (affine)  weights
f{j}                        interpolated varying float j                                  interpolation
v                           the varyings' tuple passed to the fragment shader             interpolation
res, r{n}, o{n}_{c}         the shader's result; its output n; component c of that        fragment_shader
tg{n}, knn_id, knn_depth    render target arrays, out of ``targets``                      target_bindings
s                           sample of the per-sample stores                               output_stores
ch{c}, pk                   colour channel clamped to [0, 1]; packed RGBA8 pixel          color_store
tg{n}c{c}                   rgba8 target channel clamped to [0, 1]                        target_store
bs{c}, bk{c}, bd{c}, bl{c}  blend source, constant, stored (destination), result          blend_code
bdw                         the stored pixel, packed RGBA8                                blend_code
ndc_sx, ndc_sy              NDC units per pixel                                           builtin_outputs
ip{r}{c}                    inverse projection, row r, column c (clip to eye)             builtin_outputs
pid, j{k}                   the user's triangle (row of ``indices``); its vertices        builtin_outputs
tid                         its id per instance: (pid, or indices[pid, 3]) % nprim        builtin_outputs
gpid                        gl_PrimitiveID: as tid                                        fragment_inputs
pc{c}_{k}                   gl_PointCoord component c (s, t) at vertex k                  fragment_inputs
pcs, pct                    gl_PointCoord at the pixel centre (affine in the window)      fragment_shader
hc{k}_{c}, he{k}_{c}        vertex k: clip position; homogeneous eye position             builtin_outputs
ex{k}, ey{k}, ez{k}         vertex k's eye position                                       builtin_outputs
nx, ny, nz, nl              unit face normal (eye); 1 / its length                        builtin_outputs
hx{k}, hy{k}, hw{k}         vertex k's clip x, y, w                                       builtin_outputs
kx{k}, ky{k}, kw{k}         2D homogeneous barycentric coefficients (clip)                builtin_outputs
tu{k}, tv{k}                uv of vertex k                                                builtin_outputs
xn, yn, zn                  the pixel centre in NDC                                       builtin_outputs
dlin                        linear depth, -z_eye                                          builtin_outputs
al{k}, asum, bc{k}          barycentrics: unnormalised; 1 / their sum; normalised         builtin_outputs
ou, ov                      interpolated uv                                               builtin_outputs
kd, kl, kj                  K-nearest: depth (eye), last slot, insertion slot             k_nearest
offset                      the draw's (factor, r * units, units), glPolygonOffset        tile_slots
pdzx, pdzy, po, spo         depth slopes (per px); the offset po (window); in float32     depth_offset
pmz, pme                    float32 depth: largest vertex |z|; its binary exponent + 1    depth_offset
stencil, stencil_state      the 8-bit stencil buffer; the (2, 8) numbers of each face      tile_slots
sface                       each triangle's face: 0 front, 1 back                         tile_slots
sfc, sfn, sref, srr         the face; its function, reference, reference & read mask      stencil_depth_test
srm, swm, sop{k}            read and write masks; sfail, dpfail, dppass operations        stencil_depth_test
sv, svm, sn                 the stored stencil value; masked; the operation's new value   stencil_depth_test
==========================  ============================================================  ===============
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .assembly import SUBPIXEL, SUBPIXEL_BITS

__all__ = ["SUBPIXEL", "SUBPIXEL_BITS", "edge_setup", "edge_walk", "row_span", "tile_order", "next_tile",
           "tile_queue",
           "RASTER_TEMPLATE", "MSAA4_POSITIONS", "MSAA4_RANGE", "ROW_BLOCK"]

# The standard 4x multisample pattern, (0.375, 0.125), (0.875, 0.375), (0.125, 0.625),
# (0.625, 0.875) as llvmpipe has it, with y measured up from the pixel's bottom edge (GL window
# coordinates): measured, llvmpipe's 4x coverage equals ours exactly with y up and differs with y
# down (tests/test_antialiasing.py). Here in 1/256 px from the pixel's top-left corner, y down as
# our rows; all on the 1/256 grid, so per-sample coverage uses the exact integer edge functions.
MSAA4_POSITIONS = ((96, 224), (224, 160), (32, 96), (160, 32))
MSAA4_RANGE = (32, 224)  # the extreme offsets on either axis, for pixel boxes (assembly.assemble)
# The tile kernel interpolates a row from its first pixel in each block of ROW_BLOCK columns, a
# fixed grid, so that no pixel's value depends on the tile size; a tile must lie in one block (its
# size divides ROW_BLOCK: binning.bin_triangles checks), and the default tile is one block.
ROW_BLOCK = 128  # a power of two: a block's first column is x & -ROW_BLOCK


@njit(cache=True, nogil=True, error_model="numpy")
def _top_left(dx, dy):
    """Whether centres exactly on edge (dx, dy) belong to the triangle: left edges (interior to
    the right) and OpenGL's top edges. GL's window y points up, so its top edge (horizontal,
    interior below in y-up terms) is, in this image with row 0 on top, a horizontal edge with the
    interior above it. Measured on llvmpipe: it owns exactly these."""
    return dy < 0 or (dy == 0 and dx < 0)


@njit(cache=True, nogil=True, error_model="numpy")
def edge_setup(AX, AY, BX, BY, py0):
    """Edge A->B as ``E(px, py) = a*px + b*(py - py0) + c`` at pixel centres, in 1/256^2 px units.

    Returns (a, b, c) with the fill-rule bias already subtracted from ``c`` (0 for a top-left edge,
    1 otherwise), so a centre is covered by this edge iff ``a*px + c_row >= 0``.
    """
    dx = BX - AX
    dy = BY - AY
    half = SUBPIXEL // 2
    bias = 0 if _top_left(dx, dy) else 1
    c = dx * (py0 * SUBPIXEL + half - AY) - dy * (half - AX) - bias
    return -dy * SUBPIXEL, dx * SUBPIXEL, c


@njit(cache=True, nogil=True, error_model="numpy")
def _edge_range(a, c, lo, hi):
    """Narrow [lo, hi] to the px with ``a*px + c >= 0``, exactly.

    The bound comes from a float division (int64 division costs ~10x more, per row and edge) and
    is then corrected with exact integer tests: with |c| < 2^57 and |a| >= 256 the float quotient
    is off by less than one pixel, and clamping to [lo, hi] first keeps the products in range.
    """
    if a > 0:  # px >= -c / a
        e = math.ceil(-c / a)
        e = lo if e < lo else (hi + 1 if e > hi + 1 else np.int64(e))
        if e > lo and a * (e - 1) + c >= 0:
            e -= 1
        elif e <= hi and a * e + c < 0:
            e += 1
        lo = e
    elif a < 0:  # px <= c / -a
        e = math.floor(c / -a)
        e = hi if e > hi else (lo - 1 if e < lo - 1 else np.int64(e))
        if e < hi and a * (e + 1) + c >= 0:
            e += 1
        elif e >= lo and a * e + c < 0:
            e -= 1
        hi = e
    elif c < 0:
        hi = lo - 1
    return lo, hi


@njit(cache=True, nogil=True, error_model="numpy")
def _by_work(work):
    """The tile indices by decreasing ``work``, equal work in tile order: what
    ``np.argsort(-work, kind="mergesort")`` gives, by a bottom-up merge sort of its own, since
    Numba's argsort compiles for ~1.5 s on a cold cache (the tile kernel's first draw waits on it)."""
    n = work.shape[0]
    a = np.arange(n)
    b = np.empty(n, np.int64)
    width = 1
    while width < n:
        for lo in range(0, n, 2 * width):
            mid = min(lo + width, n)
            hi = min(lo + 2 * width, n)
            i, j = lo, mid
            for k in range(lo, hi):
                # the left run's element first unless the right one has strictly more work
                if i < mid and (j >= hi or work[a[i]] >= work[a[j]]):
                    b[k] = a[i]
                    i += 1
                else:
                    b[k] = a[j]
                    j += 1
        a, b = b, a
        width *= 2
    return a


def tile_queue() -> np.ndarray:
    """A launch's tile queue for ``next_tile``: one int64, the next place in the order, at 0."""
    return np.zeros(1, np.int64)


@njit(cache=True, nogil=True, error_model="numpy")
def tile_order(work):
    """The tiles with work, heaviest first (ties in tile order): the order ``next_tile`` hands
    them out in. Every part computes the same order."""
    order = _by_work(work)
    n = 0
    while n < order.shape[0] and work[order[n]] > 0:
        n += 1
    return order[:n]


@intrinsic
def _claim(typingctx, queue):
    """Atomically ``queue[0] += 1``, returning the value before (monotonic ordering: the parts
    only need distinct places; the tiles they write are joined by ``parallel.run``)."""
    if not (isinstance(queue, types.Array) and queue.dtype == types.int64 and queue.ndim == 1
            and queue.layout == "C"):
        return None

    def codegen(context, builder, sig, args):
        data = context.make_array(sig.args[0])(context, builder, args[0]).data
        return builder.atomic_rmw("add", data, ir.Constant(ir.IntType(64), 1), "monotonic")

    return types.int64(queue), codegen


@intrinsic
def _prefetch_row(typingctx, arr, i):
    """A hint to the CPU to fetch row ``i`` of ``arr`` (clamped into the array) into its caches:
    ``llvm.prefetch`` (read, high locality), which reads nothing and cannot fault."""
    if not (isinstance(arr, types.Array) and isinstance(i, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        a = context.make_array(sig.args[0])(context, builder, args[0])
        i64 = ir.IntType(64)
        idx = context.cast(builder, args[1], sig.args[1], types.int64)
        last = builder.sub(builder.extract_value(a.shape, 0), ir.Constant(i64, 1))
        idx = builder.select(builder.icmp_signed("<", idx, last), idx, last)
        idx = builder.select(builder.icmp_signed("<", idx, ir.Constant(i64, 0)), ir.Constant(i64, 0), idx)
        offset = builder.mul(idx, builder.extract_value(a.strides, 0))
        byte = ir.IntType(8).as_pointer()
        addr = builder.gep(builder.bitcast(a.data, byte), [offset])
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [byte, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
        builder.call(fn, [addr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.none(arr, i), codegen


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def prefetch_triangles(k, kn, bin_items, tbox, tri, fix, win, var):
    """Ask for the records of the triangles a few entries down the tile's bin list (``k``: this
    entry, ``kn``: the list's last): the box and vertex indices of the one 8 ahead, the vertices of
    the one 4 ahead (its indices fetched 4 entries ago). A bin lists its triangles in submission
    order, so for many small triangles (lines, a random scene) each one's data is a cache miss:
    two loads held 18% of the lines row's tile kernel in ``perf``. llvmpipe's bins carry each
    triangle's set-up inline instead; fetching ahead gets most of that (docs/performance.md,
    section 13)."""
    tp = bin_items[min(k + 8, kn)]
    _prefetch_row(tbox, tp)
    _prefetch_row(tri, tp)
    tq = bin_items[min(k + 4, kn)]
    for j in range(3):
        v = tri[tq, j]
        _prefetch_row(fix, v)
        _prefetch_row(win, v)
        _prefetch_row(var, v)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def next_tile(queue, order):
    """The next tile for this part from the launch's shared ``queue`` (``tile_queue``), -1 when
    none is left: a part that runs slower (a busy core, a tile that costs more than estimated)
    simply takes fewer tiles. ``queue`` must have one element (checked: an empty queue has none)."""
    if queue.shape[0] < 1:
        return -1
    i = _claim(queue)
    return order[i] if 0 <= i < order.shape[0] else -1


@njit(cache=True, nogil=True, error_model="numpy")
def _floor_div(n, d):
    """(floor(n / d), n - d * floor(n / d)) for int64 n and d > 0, exactly: a float estimate (off
    by at most one for |n| < 2^53, which the guard band keeps) corrected with integer tests."""
    q = np.int64(math.floor(n / d))
    r = n - q * d
    while r < 0:
        q -= 1
        r += d
    while r >= d:
        q += 1
        r -= d
    return q, r


@njit(cache=True, nogil=True, error_model="numpy")
def edge_walk(a, c, d):
    """An edge's x bound on the first row and how it moves per row, exactly, for incremental spans.

    ``a``, ``c``, ``d`` as ``edge_setup``'s (``c`` on the first row). A left edge (``a > 0``)
    admits px >= floor((-1 - c) / a) + 1, a right edge (``a < 0``) px <= floor(c / -a); the
    numerator moves by -d or d per row. Returns (q, r, g, h, den): the floor and remainder of
    the numerator over den = |a| on the first row, and of its step per row, so that the next row's
    bound is q + g (+ 1 when r + h reaches den): two adds and a compare per row where ``row_span``
    divides. A horizontal edge (``a == 0``) is tested on ``c`` per row instead: (0, 0, 0, 0, 1).
    """
    if a > 0:
        q, r = _floor_div(-1 - c, a)
        g, h = _floor_div(-d, a)
        return q, r, g, h, a
    if a < 0:
        q, r = _floor_div(c, -a)
        g, h = _floor_div(d, -a)
        return q, r, g, h, -a
    return np.int64(0), np.int64(0), np.int64(0), np.int64(0), np.int64(1)


@njit(cache=True, nogil=True, error_model="numpy")
def row_span(lo, hi, a0, c0, a1, c1, a2, c2):
    """The covered pixels [xl, xr] of one row inside [lo, hi]; empty when xl > xr."""
    lo, hi = _edge_range(a0, c0, lo, hi)
    lo, hi = _edge_range(a1, c1, lo, hi)
    lo, hi = _edge_range(a2, c2, lo, hi)
    return lo, hi


# The tile kernel. Each placeholder, alone on its line, is replaced by generated code at its indent
# (``emitter.fill``; ``codegen.tile_slots`` says which generators fill which):
#   {prologue} per-draw bindings: the extra render targets, built-in outputs' constants
#   {load}     per triangle: the varyings the fragment shader reads, derivative slopes, sample
#              offsets (MSAA), built-in outputs' setup
#   {span}     the row's covered pixels [xl, xr] in the tile, and its first one xs whatever the
#              tile: at centres, or the union over the samples (MSAA)
#   {row}      per row: the row's screen barycentrics in the draw's precision (float32 only)
#   {barycentrics}  per pixel: the screen barycentrics l0, l1, l2
#   {coverage} per-pixel sample coverage mask ``cv`` (MSAA only)
#   {window_depth}  the depth at the pixel centre, zr, and clamped to [0, 1], z
#   {early}    depth test before shading (when the fragment shader cannot discard)
#   {weights}  interpolation weights b0, b1, b2 (perspective-correct or affine)
#   {interp}   the interpolated varyings, the tuple ``v`` passed to the fragment shader, ``dv``
#   {shade}    the fragment shader call, discard, late depth test and the output writes
# The arguments after ``frags`` feed the built-in outputs (``codegen.builtin_outputs``); a draw
# that requests none passes empty arrays, which the generated code never reads. ``nprim`` is the
# number of primitives per instance: gl_PrimitiveID and the triangle ids are ``pid % nprim``
# (for points and lines ``indices`` has a 4th column, the point's or segment's index, read instead).
# ``work`` is binning's estimate per tile; ``queue``, the launch's tile queue (``tile_queue``),
# shared by its parts (so a kernel run again on the same arguments needs a fresh one).
RASTER_TEMPLATE = '''
@njit(cache=True, nogil=True, error_model="numpy")
def _pr_raster(part, nparts, tile, ntx, nty, width, height, bin_start, bin_items, tri, tbox, fix, win,
               var, ut, color, depth, frags, targets, parent, pos_clip, indices, inv_proj, uvattr,
               draw_id, nprim, work, queue):
    u = _PrUniforms(*ut)
    {prologue}
    order = tile_order(work)
    while True:
        t = next_tile(queue, order)  # tiles from the launch's queue, heaviest first
        if t < 0:
            break
        ty = t // ntx
        tx = t - ty * ntx
        tx0 = tx * tile
        ty0 = ty * tile
        tx1 = min(tx0 + tile, width) - 1
        ty1 = min(ty0 + tile, height) - 1
        nfrag = 0
        kn = bin_start[t + 1] - 1
        for k in range(bin_start[t], bin_start[t + 1]):
            prefetch_triangles(k, kn, bin_items, tbox, tri, fix, win, var)
            ti = bin_items[k]
            xt = tbox[ti, 0]
            bx0 = max(xt, tx0)
            by0 = max(tbox[ti, 1], ty0)
            bx1 = min(tbox[ti, 2], tx1)
            by1 = min(tbox[ti, 3], ty1)
            if bx0 > bx1 or by0 > by1:
                continue
            i0 = tri[ti, 0]
            i1 = tri[ti, 1]
            i2 = tri[ti, 2]
            X0 = fix[i0, 0]
            Y0 = fix[i0, 1]
            X1 = fix[i1, 0]
            Y1 = fix[i1, 1]
            X2 = fix[i2, 0]
            Y2 = fix[i2, 1]
            # coverage: exact integer edges on the snapped vertices (edge k is opposite vertex k)
            a0, d0, c0 = edge_setup(X1, Y1, X2, Y2, by0)
            a1, d1, c1 = edge_setup(X2, Y2, X0, Y0, by0)
            a2, d2, c2 = edge_setup(X0, Y0, X1, Y1, by0)
            # interpolation: screen barycentrics l_k of the unsnapped triangle, as llvmpipe's planes
            xf0 = win[i0, 0]
            yf0 = win[i0, 1]
            xf1 = win[i1, 0]
            yf1 = win[i1, 1]
            xf2 = win[i2, 0]
            yf2 = win[i2, 1]
            af = (xf1 - xf0) * (yf2 - yf0) - (xf2 - xf0) * (yf1 - yf0)
            if af == 0.0:  # a sliver that only snapping opened: interpolate on the snapped one
                xf0 = X0 / SUBPIXEL
                yf0 = Y0 / SUBPIXEL
                xf1 = X1 / SUBPIXEL
                yf1 = Y1 / SUBPIXEL
                xf2 = X2 / SUBPIXEL
                yf2 = Y2 / SUBPIXEL
                af = (xf1 - xf0) * (yf2 - yf0) - (xf2 - xf0) * (yf1 - yf0)
            ia = 1.0 / af
            fa0 = (yf1 - yf2) * ia  # d l_k / d x
            fa1 = (yf2 - yf0) * ia
            fa2 = (yf0 - yf1) * ia
            fb0 = (xf2 - xf1) * ia  # d l_k / d y
            fb1 = (xf0 - xf2) * ia
            fb2 = (xf1 - xf0) * ia
            z0 = win[i0, 2]
            z1 = win[i1, 2]
            z2 = win[i2, 2]
            q0 = win[i0, 3]
            q1 = win[i1, 3]
            q2 = win[i2, 3]
            {load}
            for py in range(by0, by1 + 1):
                {span}
                if xl <= xr:
                    fy = py + 0.5
                    # Interpolated from the span's first pixel in its block of ROW_BLOCK columns
                    # (a tile lies in one), not in the tile: no pixel's rounding, float32's above
                    # all, depends on the tile size. At the default tile size, xa == xl.
                    xa = max(xs, xl & -ROW_BLOCK)
                    fx = xa + 0.5
                    l0s = ((xf2 - xf1) * (fy - yf1) - (yf2 - yf1) * (fx - xf1)) * ia
                    l1s = ((xf0 - xf2) * (fy - yf2) - (yf0 - yf2) * (fx - xf2)) * ia
                    l2s = ((xf1 - xf0) * (fy - yf0) - (yf1 - yf0) * (fx - xf0)) * ia
                    {row}
                    # Unsigned: Numba then emits no negative-index wrap-around for the depth and
                    # colour accesses, and LLVM vectorises the span loop (3x on an overdraw fill,
                    # docs/performance.md); the bytes written do not change.
                    # The row's count in int32: a 64-bit counter in the span loop made LLVM
                    # vectorise the float32 tier's loops 4 lanes wide instead of 8 (an i64 vector
                    # takes two AVX2 registers; overdraw-8x's kernel 1.3x, docs/performance.md)
                    nrow = np.int32(0)
                    for px in range(np.uint64(xl), np.uint64(xr + 1)):
                        o = px - np.uint64(xa)
                        {barycentrics}
                        {coverage}
                        {window_depth}
                        {early}
                        {weights}
                        {interp}
                        {shade}
                        nrow = np.int32(nrow + 1)
                    nfrag += nrow
                c0 += d0
                c1 += d1
                c2 += d2
        frags[t] = nfrag
'''
