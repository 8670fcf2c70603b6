"""Rasterization, interpolation, fragment stage and output merger, per screen tile.

Stage: after binning. This file holds the fixed helpers (edge functions, row spans) and the
template of the tile kernel; ``frontend/codegen.py`` fills the template with the program's fragment shader,
its varyings and the depth/colour state, and compiles it. Tiles run in parallel (each thread of
``parallel.py`` takes every n-th tile); within a tile, triangles run in submission order, so output
bytes do not depend on the thread count.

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
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .assembly import SUBPIXEL, SUBPIXEL_BITS

__all__ = ["SUBPIXEL", "SUBPIXEL_BITS", "edge_setup", "row_span", "RASTER_TEMPLATE",
           "MSAA4_POSITIONS", "MSAA4_RANGE"]

# The standard 4x multisample pattern, (0.375, 0.125), (0.875, 0.375), (0.125, 0.625),
# (0.625, 0.875) as llvmpipe has it, with y measured up from the pixel's bottom edge (GL window
# coordinates): measured, llvmpipe's 4x coverage equals ours exactly with y up and differs with y
# down (tests/test_antialiasing.py). Here in 1/256 px from the pixel's top-left corner, y down as
# our rows; all on the 1/256 grid, so per-sample coverage uses the exact integer edge functions.
MSAA4_POSITIONS = ((96, 224), (224, 160), (32, 96), (160, 32))
MSAA4_RANGE = (32, 224)  # the extreme offsets on either axis, for pixel boxes (assembly.assemble)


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
def row_span(lo, hi, a0, c0, a1, c1, a2, c2):
    """The covered pixels [xl, xr] of one row inside [lo, hi]; empty when xl > xr."""
    lo, hi = _edge_range(a0, c0, lo, hi)
    lo, hi = _edge_range(a1, c1, lo, hi)
    lo, hi = _edge_range(a2, c2, lo, hi)
    return lo, hi


# The tile kernel. Placeholders are filled by frontend/codegen.py (tile_kernel):
#   {load}     per-triangle loads of the varyings the fragment shader reads
#   {weights}  interpolation weights b0, b1, b2 (perspective-correct or affine)
#   {interp}   the interpolated varyings and the tuple ``v`` passed to the fragment shader
#   {prologue} per-draw bindings (the extra render targets, out of the ``targets`` tuple)
#   {span}     the row's covered pixels [xl, xr]: at centres, or the union over the samples (MSAA)
#   {coverage} per-pixel sample coverage mask ``cv`` (MSAA only)
#   {early}    depth test before shading (when the fragment shader cannot discard)
#   {shade}    the fragment shader call, discard, late depth test and the output writes
# The arguments after ``frags`` feed the built-in outputs (``codegen.builtin_code``); a draw that
# requests none passes empty arrays, which the generated code never reads.
RASTER_TEMPLATE = '''
@njit(cache=True, nogil=True, error_model="numpy")
def _pr_raster(part, nparts, tile, ntx, nty, width, height, bin_start, bin_items, tri, tbox, fix, win,
               var, u, color, depth, frags, targets, parent, pos_clip, indices, inv_proj, uvattr,
               draw_id):
{prologue}
    for t in range(part, ntx * nty, nparts):  # interleaved tiles: neighbours go to different threads
        ty = t // ntx
        tx = t - ty * ntx
        tx0 = tx * tile
        ty0 = ty * tile
        tx1 = min(tx0 + tile, width) - 1
        ty1 = min(ty0 + tile, height) - 1
        nfrag = 0
        for k in range(bin_start[t], bin_start[t + 1]):
            ti = bin_items[k]
            bx0 = max(tbox[ti, 0], tx0)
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
                    fx = xl + 0.5
                    l0s = ((xf2 - xf1) * (fy - yf1) - (yf2 - yf1) * (fx - xf1)) * ia
                    l1s = ((xf0 - xf2) * (fy - yf2) - (yf0 - yf2) * (fx - xf2)) * ia
                    l2s = ((xf1 - xf0) * (fy - yf0) - (yf1 - yf0) * (fx - xf0)) * ia
                    for px in range(xl, xr + 1):
                        o = px - xl
                        l0 = l0s + fa0 * o
                        l1 = l1s + fa1 * o
                        l2 = l2s + fa2 * o
{coverage}
                        zr = l0 * z0 + l1 * z1 + l2 * z2
                        z = min(max(zr, 0.0), 1.0)
{early}
{weights}
{interp}
{shade}
                        nfrag += 1
                c0 += d0
                c1 += d1
                c2 += d2
        frags[t] = nfrag
'''
