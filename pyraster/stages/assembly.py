"""Primitive assembly: projection, homogeneous clipping, culling and triangle setup.

Stage: between the vertex shader and binning. Fixed compiled code; calls no user code.

Inputs (from the vertex stage)
    pos_clip : (n, 4) float64   clip-space positions (x, y, z, w)
    var      : (n, k) float64   the varyings the fragment shader reads, flattened
    indices  : (m, 3) int64     triangles, already validated to lie in [0, n)
Outputs (``Triangles``)
    win      : (n', 4) float64  window x, y (pixels, y down, row 0 at the top), window z in [0, 1], 1/w
    fix      : (n', 2) int64    window x, y snapped to 1/256 pixel
    var      : (n', k) float64  varyings; n' >= n, as clipping appends new vertices
    tri      : (T, 3) int32     vertex ids into the above, ordered so the signed area is positive
    tbox     : (T, 4) int32     pixel bounding box x0, y0, x1, y1 (inclusive, inside the framebuffer)
    parent   : (T,) int32       the input triangle each comes from (pieces of a clipped one share it)
    status   : (m,) uint8       what happened to each input triangle (``ST_*``)

Clipping runs only for triangles that cross a plane: near (z >= -w), far (z <= w), w > 0, and four
guard-band planes well outside the framebuffer, so that x/y clipping is almost never needed and
snapped coordinates always fit the rasterizer's exact 64-bit edge functions. A polygon that comes
out of clipping is split into a fan that keeps the first vertex.

Not here: binning (``binning.py``), coverage and interpolation (``raster.py``).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
from numba import njit

from . import parallel, scratch

SUBPIXEL_BITS = 8  # as OpenGL implementations (llvmpipe's FIXED_ORDER); exact edges at 1/256 px
SUBPIXEL = 1 << SUBPIXEL_BITS
GUARD_BAND = 65536.0  # px beyond each framebuffer edge before x/y are clipped: |fixed coord| < 2^25
W_EPSILON = 1e-30  # clip w must exceed this, so the perspective divide is finite

# Bits of a vertex's outcode: the clip plane it lies outside of.
NEAR, FAR, LEFT, RIGHT, BOTTOM, TOP, WPOS = 1, 2, 4, 8, 16, 32, 64
NUM_PLANES = 7
NONFINITE = 128  # not a plane: a NaN or inf in the vertex's position or varyings
MAX_POLY = 3 + NUM_PLANES  # each plane adds at most one vertex to a convex polygon

# Statistics slots filled per triangle by setup.
ST_OK, ST_CULLED, ST_DEGENERATE, ST_NONFINITE, ST_OUTSIDE, ST_CLIPPED = 0, 1, 2, 3, 4, 5

CULL_NONE, CULL_BACK, CULL_FRONT = 0, 1, 2
CENTRE_RANGE = (SUBPIXEL // 2, SUBPIXEL // 2)  # single-sampled: the pixel centre, in 1/256 px
PARALLEL_GRAIN = 8192  # vertices or triangles below which a second thread costs more than it saves
# Bytes of set-up arrays below which assembly runs as one call on one part (its three kernels
# and their glue cost a small draw 0.06-0.15 ms more): arrays of this size come from the C
# library's heap without fresh pages (docs/performance.md, section 13).
ONE_CALL_BYTES = 1 << 20
BLOCK = 4096  # input triangles per block of setup's sums: parts take whole blocks, in order


@njit(cache=True, nogil=True, error_model="numpy")
def _plane_distance(p, x, y, z, w, gx, gy):
    """Signed distance (scaled) of a clip-space point to plane p; inside where >= 0."""
    if p == 0:
        return z + w
    if p == 1:
        return w - z
    if p == 2:
        return x + gx * w
    if p == 3:
        return gx * w - x
    if p == 4:
        return y + gy * w
    if p == 5:
        return gy * w - y
    return w - W_EPSILON


@njit(cache=True, nogil=True, error_model="numpy")
def _outcode(x, y, z, w, gx, gy):
    """Bit p set when the point is outside plane p (straight-line: this runs for every vertex)."""
    c = 0
    if not z + w >= 0.0:  # written as "not >=" so that NaN counts as outside
        c |= NEAR
    if not w - z >= 0.0:
        c |= FAR
    if not x + gx * w >= 0.0:
        c |= LEFT
    if not gx * w - x >= 0.0:
        c |= RIGHT
    if not y + gy * w >= 0.0:
        c |= BOTTOM
    if not gy * w - y >= 0.0:
        c |= TOP
    if not w - W_EPSILON >= 0.0:
        c |= WPOS
    return c


@njit(cache=True, nogil=True, error_model="numpy")
def _project(x, y, z, w, width, height):
    """Clip coordinates to window x, y (y down), z in [0, 1] and 1/w; glDepthRange(0, 1)."""
    iw = 1.0 / w
    xw = (x * iw + 1.0) * (0.5 * width)
    yw = (1.0 - y * iw) * (0.5 * height)
    zw = min(max(z * iw * 0.5 + 0.5, 0.0), 1.0)  # clipping leaves only rounding outside [0, 1]
    return xw, yw, zw, iw


@njit(cache=True, nogil=True, error_model="numpy")
def _snap(v):
    """Nearest 1/256 pixel, ties to even (as llvmpipe's rint)."""
    return np.int64(np.rint(v * SUBPIXEL))


@njit(cache=True, nogil=True, error_model="numpy")
def _part(n, part, nparts):
    """The contiguous share [lo, hi) of n items that part ``part`` of ``nparts`` handles."""
    return n * part // nparts, n * (part + 1) // nparts


@njit(cache=True, nogil=True, error_model="numpy")
def _nonfinite(pos_clip, var, i):
    """NaN or inf anywhere in vertex i: v - v is 0 for every finite v and NaN otherwise."""
    t = 0.0
    for c in range(4):
        t += pos_clip[i, c] - pos_clip[i, c]
    for c in range(var.shape[1]):
        t += var[i, c] - var[i, c]
    return t != 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def project_vertices(part, nparts, pos_clip, var, width, height, gx, gy, win, fix, code):
    """Window coordinates, snapped coordinates and outcodes for every vertex."""
    lo, hi = _part(pos_clip.shape[0], part, nparts)
    for i in range(lo, hi):
        x, y, z, w = pos_clip[i, 0], pos_clip[i, 1], pos_clip[i, 2], pos_clip[i, 3]
        c = _outcode(x, y, z, w, gx, gy)
        if _nonfinite(pos_clip, var, i):
            c = NONFINITE
        code[i] = c
        if c == 0:
            xw, yw, zw, iw = _project(x, y, z, w, width, height)
            win[i, 0] = xw
            win[i, 1] = yw
            win[i, 2] = zw
            win[i, 3] = iw
            fix[i, 0] = _snap(xw)
            fix[i, 1] = _snap(yw)
        else:  # never read: a triangle using this vertex is clipped or rejected
            win[i, 0] = 0.0
            win[i, 1] = 0.0
            win[i, 2] = 0.0
            win[i, 3] = 0.0
            fix[i, 0] = 0
            fix[i, 1] = 0


@njit(cache=True, nogil=True, error_model="numpy")
def _area2(X0, Y0, X1, Y1, X2, Y2):
    """Twice the signed area in snapped window units (y down): > 0 means clockwise on screen."""
    return (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0)


@njit(cache=True, nogil=True, error_model="numpy")
def _keep(area2, cull, front_ccw):
    """Culling by the sign of the area. Counter-clockwise in GL's y-up window is area2 < 0 here."""
    if area2 == 0:
        return False
    front = (area2 < 0) == front_ccw
    if cull == CULL_BACK:
        return front
    if cull == CULL_FRONT:
        return not front
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def pixel_box(X0, Y0, X1, Y1, X2, Y2, width, height, slo, shi):
    """Pixels with a sample point that can lie inside: x0, y0, x1, y1, clipped to the frame.

    Sample points lie at px + [slo, shi] / 256 on each axis: the centre (128, 128) without
    multisampling, [32, 224] for the 4x pattern (``SAMPLE_RANGE``).
    """
    xmin = min(X0, min(X1, X2))
    xmax = max(X0, max(X1, X2))
    ymin = min(Y0, min(Y1, Y2))
    ymax = max(Y0, max(Y1, Y2))
    bx0 = max(-((shi - xmin) // SUBPIXEL), 0)  # ceil((xmin - shi) / SUBPIXEL)
    by0 = max(-((shi - ymin) // SUBPIXEL), 0)
    bx1 = min((xmax - slo) // SUBPIXEL, width - 1)
    by1 = min((ymax - slo) // SUBPIXEL, height - 1)
    return bx0, by0, bx1, by1


@njit(cache=True, nogil=True, error_model="numpy")
def _clip_polygon(pos_clip, var, i0, i1, i2, gx, gy, mask):
    """Sutherland-Hodgman against the planes in ``mask``; rows are x, y, z, w, varyings...

    Each new vertex is interpolated from the inside endpoint towards the outside one, so two
    triangles sharing an edge get bit-identical intersection points (watertight after clipping).
    """
    k = var.shape[1]
    nc = 4 + k
    poly = np.empty((MAX_POLY, nc))
    tmp = np.empty((MAX_POLY, nc))
    ids = (i0, i1, i2)
    for j in range(3):
        for c in range(4):
            poly[j, c] = pos_clip[ids[j], c]
        for c in range(k):
            poly[j, 4 + c] = var[ids[j], c]
    n = 3
    for p in range(NUM_PLANES):
        if not (mask >> p) & 1 or n == 0:
            continue
        m = 0
        for j in range(n):
            jn = j + 1 if j + 1 < n else 0
            da = _plane_distance(p, poly[j, 0], poly[j, 1], poly[j, 2], poly[j, 3], gx, gy)
            db = _plane_distance(p, poly[jn, 0], poly[jn, 1], poly[jn, 2], poly[jn, 3], gx, gy)
            ina = da >= 0.0
            inb = db >= 0.0
            if ina:
                for c in range(nc):
                    tmp[m, c] = poly[j, c]
                m += 1
            if ina != inb:
                if ina:
                    t = da / (da - db)
                    for c in range(nc):
                        tmp[m, c] = poly[j, c] + t * (poly[jn, c] - poly[j, c])
                else:
                    t = db / (db - da)
                    for c in range(nc):
                        tmp[m, c] = poly[jn, c] + t * (poly[j, c] - poly[jn, c])
                m += 1
        poly, tmp = tmp, poly
        n = m
    return poly, n


@njit(cache=True, nogil=True, error_model="numpy")
def _classify(fix, i0, i1, i2, cull, front_ccw, width, height, slo, shi):
    """Status of an unclipped triangle: ST_OK, ST_CULLED, ST_DEGENERATE or ST_OUTSIDE."""
    X0, Y0 = fix[i0, 0], fix[i0, 1]
    X1, Y1 = fix[i1, 0], fix[i1, 1]
    X2, Y2 = fix[i2, 0], fix[i2, 1]
    a = _area2(X0, Y0, X1, Y1, X2, Y2)
    if a == 0:
        return ST_DEGENERATE
    if not _keep(a, cull, front_ccw):
        return ST_CULLED
    bx0, by0, bx1, by1 = pixel_box(X0, Y0, X1, Y1, X2, Y2, width, height, slo, shi)
    if bx0 > bx1 or by0 > by1:
        return ST_OUTSIDE
    return ST_OK


@njit(cache=True, nogil=True, error_model="numpy")
def _clipped_fan(pos_clip, var, i0, i1, i2, gx, gy, mask, cull, front_ccw, width, height, slo, shi,
                 out_win, out_fix, out_var, out_tri, out_box, vbase, tbase, write):
    """Clip one triangle and emit its surviving fan triangles; returns (new vertices, triangles).

    With ``write`` False nothing is stored (the counting pass); the same arithmetic runs in both
    passes so the counts agree exactly.
    """
    poly, n = _clip_polygon(pos_clip, var, i0, i1, i2, gx, gy, mask)
    if n < 3:
        return 0, 0
    k = var.shape[1]
    P = np.empty((n, 4), np.float64)
    F = np.empty((n, 2), np.int64)
    for j in range(n):
        xw, yw, zw, iw = _project(poly[j, 0], poly[j, 1], poly[j, 2], poly[j, 3], width, height)
        P[j, 0] = xw
        P[j, 1] = yw
        P[j, 2] = zw
        P[j, 3] = iw
        F[j, 0] = _snap(xw)
        F[j, 1] = _snap(yw)
    nt = 0
    for j in range(1, n - 1):
        a = _area2(F[0, 0], F[0, 1], F[j, 0], F[j, 1], F[j + 1, 0], F[j + 1, 1])
        if not _keep(a, cull, front_ccw):
            continue
        bx0, by0, bx1, by1 = pixel_box(F[0, 0], F[0, 1], F[j, 0], F[j, 1], F[j + 1, 0], F[j + 1, 1],
                                        width, height, slo, shi)
        if bx0 > bx1 or by0 > by1:
            continue
        if write:
            t = tbase + nt
            if a > 0:
                out_tri[t, 0], out_tri[t, 1], out_tri[t, 2] = vbase, vbase + j, vbase + j + 1
            else:
                out_tri[t, 0], out_tri[t, 1], out_tri[t, 2] = vbase, vbase + j + 1, vbase + j
            out_box[t, 0], out_box[t, 1], out_box[t, 2], out_box[t, 3] = bx0, by0, bx1, by1
        nt += 1
    if nt > 0 and write:
        for j in range(n):
            for c in range(4):
                out_win[vbase + j, c] = P[j, c]
            out_fix[vbase + j, 0] = F[j, 0]
            out_fix[vbase + j, 1] = F[j, 1]
            for c in range(k):
                out_var[vbase + j, c] = poly[j, 4 + c]
    return (n if nt > 0 else 0), nt


@njit(cache=True, nogil=True, error_model="numpy")
def _blocks(m, part, nparts):
    """The contiguous range of BLOCKs of m triangles that part ``part`` of ``nparts`` handles."""
    return _part((m + BLOCK - 1) // BLOCK, part, nparts)


@njit(cache=True, nogil=True, error_model="numpy")
def setup_count(part, nparts, pos_clip, var, code, fix, indices, gx, gy, cull, front_ccw, width, height,
                slo, shi, ntri, nvert, status, blk):
    """Pass 1: for each input triangle, how many triangles and new vertices it will produce, and
    per BLOCK of input triangles their sums and the count of each status (``blk``, (nblocks,
    2 + 8)): the prefix sums over blocks are then a few dozen numbers, not one per triangle."""
    dummy_f = np.empty((0, 4))
    dummy_i = np.empty((0, 2), np.int64)
    dummy_v = np.empty((0, var.shape[1]))
    dummy_t = np.empty((0, 3), np.int32)
    dummy_b = np.empty((0, 4), np.int32)
    # Not the constants 0, 0, False: Numba compiles a callee per literal argument, and
    # _clipped_fan (2 s on a cold cache) would be compiled twice, here and for setup_write.
    zero = np.int64(0)
    no = bool(zero)
    m = indices.shape[0]
    b0, b1 = _blocks(m, part, nparts)
    for b in range(b0, b1):
        for j in range(blk.shape[1]):
            blk[b, j] = 0
        for t in range(b * BLOCK, min(b * BLOCK + BLOCK, m)):
            i0, i1, i2 = indices[t, 0], indices[t, 1], indices[t, 2]
            nt = 0
            nv = 0
            c0, c1, c2 = code[i0], code[i1], code[i2]
            if (c0 | c1 | c2) & NONFINITE:
                s = ST_NONFINITE
            elif c0 & c1 & c2:
                s = ST_OUTSIDE
            elif (c0 | c1 | c2) == 0:
                s = _classify(fix, i0, i1, i2, cull, front_ccw, width, height, slo, shi)
                nt = 1 if s == ST_OK else 0
            else:
                nv, nt = _clipped_fan(pos_clip, var, i0, i1, i2, gx, gy, c0 | c1 | c2, cull, front_ccw,
                                      width, height, slo, shi, dummy_f, dummy_i, dummy_v, dummy_t,
                                      dummy_b, zero, zero, no)
                s = ST_CLIPPED
            status[t] = s
            ntri[t] = nt
            nvert[t] = nv
            blk[b, 0] += nt
            blk[b, 1] += nv
            blk[b, 2 + s] += 1


@njit(cache=True, nogil=True, error_model="numpy")
def setup_write(part, nparts, pos_clip, var, code, fix, indices, gx, gy, cull, front_ccw, width, height,
                slo, shi, ntri, nvert, blk_off, nbase, win_all, fix_all, var_all, tri, tbox, parent):
    """Pass 2: write triangle records (and clipped vertices after the first ``nbase``); each
    block starts at its offsets ``blk_off[b]`` (triangles, new vertices). ``parent`` (T,) or (0,):
    the input triangle of each record, when asked for."""
    m = indices.shape[0]
    b0, b1 = _blocks(m, part, nparts)
    with_parent = parent.shape[0] > 0
    yes = not bool(np.int64(0))  # not the literal True (setup_count's note)
    for b in range(b0, b1):
        o = blk_off[b, 0]
        vo = blk_off[b, 1]
        for t in range(b * BLOCK, min(b * BLOCK + BLOCK, m)):
            nt = ntri[t]
            if nt == 0:
                continue
            i0, i1, i2 = indices[t, 0], indices[t, 1], indices[t, 2]
            if nvert[t] == 0:
                X0, Y0 = fix[i0, 0], fix[i0, 1]
                X1, Y1 = fix[i1, 0], fix[i1, 1]
                X2, Y2 = fix[i2, 0], fix[i2, 1]
                if _area2(X0, Y0, X1, Y1, X2, Y2) > 0:
                    tri[o, 0], tri[o, 1], tri[o, 2] = i0, i1, i2
                else:
                    tri[o, 0], tri[o, 1], tri[o, 2] = i0, i2, i1
                bx0, by0, bx1, by1 = pixel_box(X0, Y0, X1, Y1, X2, Y2, width, height, slo, shi)
                tbox[o, 0], tbox[o, 1], tbox[o, 2], tbox[o, 3] = bx0, by0, bx1, by1
            else:
                c = code[i0] | code[i1] | code[i2]
                _clipped_fan(pos_clip, var, i0, i1, i2, gx, gy, c, cull, front_ccw, width, height, slo,
                             shi, win_all, fix_all, var_all, tri, tbox, nbase + vo, o, yes)
            if with_parent:
                for j in range(nt):
                    parent[o + j] = t
            o += nt
            vo += nvert[t]


@njit(cache=True, nogil=True, error_model="numpy")
def _assemble_one_part(pos_clip, var, indices, width, height, gx, gy, cull, front_ccw, slo, shi, parents):
    """All of ``assemble`` in one call, for draws that run on one part anyway: the same kernels,
    without three launches and the numpy glue between them (most of a small draw's assembly)."""
    n = pos_clip.shape[0]
    m = indices.shape[0]
    win = np.empty((n, 4))
    fix = np.empty((n, 2), np.int64)
    code = np.empty(n, np.uint8)
    # part 0 of 1 as int64 variables, not literals: the callees are then the very compilations
    # the multi-part path (parallel.run) uses, not a second specialisation each
    zero = np.int64(0)
    one = zero + 1
    project_vertices(zero, one, pos_clip, var, width, height, gx, gy, win, fix, code)
    ntri = np.empty(m, np.uint8)
    nvert = np.empty(m, np.uint8)
    status = np.empty(m, np.uint8)
    blk = np.empty(((m + BLOCK - 1) // BLOCK, 10), np.int64)
    setup_count(zero, one, pos_clip, var, code, fix, indices, gx, gy, cull, front_ccw, width, height, slo,
                shi, ntri, nvert, status, blk)
    blk_off = np.empty((blk.shape[0], 2), np.int64)
    T = 0
    extra = 0
    for b in range(blk.shape[0]):
        blk_off[b, 0] = T
        blk_off[b, 1] = extra
        T += blk[b, 0]
        extra += blk[b, 1]
    win_all = np.empty((n + extra, 4))
    fix_all = np.empty((n + extra, 2), np.int64)
    var_all = np.empty((n + extra, var.shape[1]))
    # element loops, not ``win_all[:n] = win``: Numba's array-to-slice assignment compiles a
    # shape-mismatch error message (string formatting, ~2 s per array kind on a cold cache)
    for i in range(n):
        for c in range(4):
            win_all[i, c] = win[i, c]
        fix_all[i, 0] = fix[i, 0]
        fix_all[i, 1] = fix[i, 1]
        for c in range(var.shape[1]):
            var_all[i, c] = var[i, c]
    tri = np.empty((T, 3), np.int32)
    tbox = np.empty((T, 4), np.int32)
    parent = np.empty(T if parents else 0, np.int32)
    setup_write(zero, one, pos_clip, var, code, fix, indices, gx, gy, cull, front_ccw, width, height,
                slo, shi, ntri, nvert, blk_off, n, win_all, fix_all, var_all, tri, tbox, parent)
    counts = np.zeros(8, np.int64)
    for b in range(blk.shape[0]):
        for j in range(8):
            counts[j] += blk[b, 2 + j]
    return win_all, fix_all, var_all, tri, tbox, parent, status, counts


class Triangles(NamedTuple):
    """Set-up triangles, as assembly hands them to the painter, binning and the tile kernel
    (shapes and spaces in the module docstring)."""
    win: np.ndarray  # (n', 4) float64: window x, y in px (y down), window z, 1/w
    fix: np.ndarray  # (n', 2) int64: window x, y snapped to 1/256 px
    var: np.ndarray  # (n', k) float64: the varyings the fragment shader reads
    tri: np.ndarray  # (T, 3) int32: vertex ids, positive signed area
    tbox: np.ndarray  # (T, 4) int32: inclusive pixel box x0, y0, x1, y1
    parent: np.ndarray  # (T,) int32: the user's triangle (a row of indices) of each; (0,) unless asked
    status: np.ndarray  # (m,) uint8: ST_* of each input triangle
    status_counts: np.ndarray  # (8,) int64: how many input triangles have each ST_* status


def no_triangles(k: int) -> Triangles:
    """Triangles with no rows, of the types ``assemble`` returns for ``k`` varyings: for
    compiling what reads them before any exist (``pipeline``'s cold start)."""
    return Triangles(np.empty((0, 4)), np.empty((0, 2), np.int64), np.empty((0, k)),
                     np.empty((0, 3), np.int32), np.empty((0, 4), np.int32), np.empty(0, np.int32),
                     np.empty(0, np.uint8), np.zeros(8, np.int64))


def guard_band_factors(width: int, height: int) -> tuple[float, float]:
    """NDC extent of the guard band per axis: |x_ndc| <= gx keeps x within GUARD_BAND px of the frame."""
    return 1.0 + 2.0 * GUARD_BAND / width, 1.0 + 2.0 * GUARD_BAND / height


def _extended(alloc: Callable[..., np.ndarray], name: str, a: np.ndarray, extra: int) -> np.ndarray:
    """``a`` with ``extra`` uninitialised rows after its own, from ``alloc``."""
    out = alloc(name, (a.shape[0] + extra,) + a.shape[1:], a.dtype)
    out[:a.shape[0]] = a
    return out


def assemble(pos_clip: np.ndarray, var: np.ndarray, indices: np.ndarray, width: int, height: int,
             cull: int, front_ccw: bool, sample_range: tuple[int, int] = CENTRE_RANGE,
             parents: bool = False, alloc: Callable[..., np.ndarray] = scratch.fresh) -> Triangles:
    """Run projection, clipping, culling and setup.

    Parameters
    ----------
    pos_clip : (n, 4) float64
    var : (n, k) float64
    indices : (m, 3) int64, in [0, n)
    width, height : int
        The (supersampled) framebuffer size in pixels.
    cull : CULL_NONE, CULL_BACK or CULL_FRONT
    front_ccw : bool
        Whether counter-clockwise triangles (in GL's y-up window coordinates) are front faces.
    sample_range : (lo, hi)
        The sample points' offsets within a pixel in 1/256 px (``CENTRE_RANGE``, or
        ``raster.MSAA4_RANGE``), for the pixel boxes.
    parents : bool
        Whether to fill ``Triangles.parent`` (else it is empty): only triangle ids and the
        painter read it, and on an 80k-triangle mesh it costs 10% of the frame.
    alloc : callable
        ``alloc(name, shape, dtype)`` gives the large arrays (``scratch.Scratch.empty`` in a
        draw: the result is then valid until the next draw on this thread); ``np.empty`` by
        default.

    Returns
    -------
    Triangles
    """
    slo, shi = sample_range
    n = pos_clip.shape[0]
    gx, gy = guard_band_factors(width, height)
    m = indices.shape[0]
    # One call for a small draw; a large one takes its arrays from ``alloc`` (the draw's scratch)
    # even on one thread: _assemble_one_part allocates its own, which for tens of MiB were fresh
    # pages every frame (instancing's assembly: 58 ms on 1 thread against 19 from scratch).
    nbytes = n * (48 + 8 * var.shape[1]) + m * 28  # win, fix, var; tri, tbox
    if nbytes < ONE_CALL_BYTES and parallel.parts(max(n, m), PARALLEL_GRAIN) == 1:
        return Triangles(*_assemble_one_part(pos_clip, var, indices, width, height, gx, gy, cull,
                                             front_ccw, slo, shi, parents))
    win = alloc("assembly.win", (n, 4), np.float64)
    fix = alloc("assembly.fix", (n, 2), np.int64)
    code = alloc("assembly.code", n, np.uint8)
    parallel.run(project_vertices, pos_clip, var, width, height, gx, gy, win, fix, code,
                 items=n, grain=PARALLEL_GRAIN)
    m = indices.shape[0]
    ntri = alloc("assembly.ntri", m, np.uint8)  # at most MAX_POLY - 2 triangles and MAX_POLY vertices each
    nvert = alloc("assembly.nvert", m, np.uint8)
    status = alloc("assembly.status", m, np.uint8)
    blk = np.empty(((m + BLOCK - 1) // BLOCK, 10), np.int64)
    parallel.run(setup_count, pos_clip, var, code, fix, indices, gx, gy, cull, front_ccw, width, height,
                 slo, shi, ntri, nvert, status, blk, items=m, grain=PARALLEL_GRAIN)
    sums = blk[:, :2]
    blk_off = np.cumsum(sums, axis=0) - sums  # each block's first triangle and new vertex
    T, extra = (int(x) for x in sums.sum(axis=0))
    if extra:  # room for the clipped polygons' new vertices, in scratch too (np.concatenate's fresh
        # pages cost the lines row 11 ms a frame for its 39 MB)
        win = _extended(alloc, "assembly.win_all", win, extra)
        fix = _extended(alloc, "assembly.fix_all", fix, extra)
        var = _extended(alloc, "assembly.var_all", var, extra)
    tri = alloc("assembly.tri", (T, 3), np.int32)
    tbox = alloc("assembly.tbox", (T, 4), np.int32)
    parent = alloc("assembly.parent", T if parents else 0, np.int32)
    if T:
        parallel.run(setup_write, pos_clip, var, code, fix, indices, gx, gy, cull, front_ccw, width,
                     height, slo, shi, ntri, nvert, blk_off, n, win, fix, var, tri, tbox, parent, items=m,
                     grain=PARALLEL_GRAIN)
    return Triangles(win, fix, var, tri, tbox, parent, status, blk[:, 2:].sum(axis=0))
