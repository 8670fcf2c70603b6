"""Lines as OpenGL and llvmpipe draw them: each segment becomes a parallelogram, drawn as two
triangles through the ordinary triangle path.

Stage: primitive expansion, between the vertex stage and assembly. Segments are first clipped in
clip space against the whole view volume, the framebuffer's edges included (as Mesa's draw module
clips lines for llvmpipe; triangles have a guard band), and w > 0, the cut end's varyings
interpolated there, perspective-correct. Then, as llvmpipe's line set-up (``lp_setup_line.c``;
window coordinates have y up as GL's, pixel centres at .5, arithmetic in float32):

- A line of width w is, for an x-major segment (|dx| >= |dy|), the parallelogram between its end
  points shifted up and down by w/2 pixels, w rounded to a whole number of pixels (a y-major one
  likewise sideways); its pixels are those whose centres it covers, with the fill rule of
  triangles on its edges.
- Its ends follow the diamond-exit rule: the pixel where a segment starts is drawn if the segment
  leaves that pixel's diamond (|x - xc| + |y - yc| < 1/2), the pixel where it ends is not drawn if
  the segment ends inside the diamond; the parallelogram's ends are moved along the segment by
  up to half a pixel so that the fill rule draws exactly those pixels. Consecutive segments of a
  strip then share no pixel and leave no gap.
- Varyings (and depth, and 1/w for perspective correction) vary along the major axis only, as
  llvmpipe's "preferred wide-lines formula": constant across the line's width.
- On a multisampled framebuffer a line is the rectangle of its width around the segment
  (llvmpipe's ``rectangular_lines``), its varyings varying along the segment.

Both steps are Numba kernels, a loop over segments, in parts on several threads for large draws
(``parallel.py``); every float32 operation of llvmpipe's set-up is a float32 one here too. Their
output is bit for bit that of the numpy code they replaced, which tests/test_lines_kernels.py
keeps as the reference.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from numba import njit

from . import parallel, scratch
from .assembly import PARALLEL_GRAIN, SUBPIXEL, W_EPSILON

__all__ = ["MAX_LINE_WIDTH", "clip", "quads"]

MAX_LINE_WIDTH = 255.0
# float32 constants: in Numba a Python float literal would turn float32 arithmetic into float64
_HALF = np.float32(0.5)
_ZERO = np.float32(0.0)
_ONE = np.float32(1.0)
_SUB = np.float32(SUBPIXEL)


@njit(cache=True, nogil=True, error_model="numpy")
def _part(n, part, nparts):
    """The contiguous share [lo, hi) of n items that part ``part`` of ``nparts`` handles."""
    return n * part // nparts, n * (part + 1) // nparts


@njit(cache=True, nogil=True, error_model="numpy")
def _finite(a, i):
    """No NaN or inf in row i: v - v is 0 for every finite v and NaN otherwise."""
    t = 0.0
    for c in range(a.shape[1]):
        t += a[i, c] - a[i, c]
    return t == 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def _distance(p, pos, i):
    """Clip plane p's distance of vertex i, inside where >= 0: w +- z, w +- x, w +- y (the
    viewport's edges: lines have no guard band), w - W_EPSILON."""
    w = pos[i, 3]
    if p == 6:
        return w - W_EPSILON
    c = 2 if p < 2 else p // 2 - 1
    return w + pos[i, c] if p % 2 == 0 else w - pos[i, c]


@njit(cache=True, nogil=True, error_model="numpy")
def _max(a, b):
    """numpy's maximum: NaN if either is."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@njit(cache=True, nogil=True, error_model="numpy")
def _min(a, b):
    if a != a or b != b:
        return a + b
    return a if a <= b else b


@njit(cache=True, nogil=True, error_model="numpy")
def _clip_mark(part, nparts, pos, var, pairs, ok, t0s, t1s):
    """Each segment's parameters t0 <= t1 of its part inside the view volume (Liang-Barsky),
    and whether any of it is inside (its ends and varyings finite)."""
    lo, hi = _part(pairs.shape[0], part, nparts)
    for s in range(lo, hi):
        i, j = pairs[s, 0], pairs[s, 1]
        good = _finite(pos, i) and _finite(pos, j) and _finite(var, i) and _finite(var, j)
        t0, t1 = 0.0, 1.0
        for p in range(7):
            d0, d1 = _distance(p, pos, i), _distance(p, pos, j)
            out0, out1 = d0 < 0, d1 < 0
            if out0 and out1:
                good = False
            if out0 or out1:
                t = d0 / (d0 - d1)
                if out0:
                    t0 = _max(t0, t)
                if out1:
                    t1 = _min(t1, t)
        ok[s] = good and t0 <= t1
        t0s[s], t1s[s] = t0, t1


@njit(cache=True, nogil=True, error_model="numpy")
def _clip_write(part, nparts, pos, var, pairs, kept, t0s, t1s, p0, p1, v0, v1):
    """The kept segments' ends moved to t0 and t1 along them, positions and varyings."""
    lo, hi = _part(kept.shape[0], part, nparts)
    for r in range(lo, hi):
        s = kept[r]
        i, j = pairs[s, 0], pairs[s, 1]
        t0, t1 = t0s[s], t1s[s]
        for c in range(4):
            a = pos[i, c]
            d = pos[j, c] - a
            p0[r, c], p1[r, c] = a + t0 * d, a + t1 * d
        for c in range(var.shape[1]):
            a = var[i, c]
            d = var[j, c] - a
            v0[r, c], v1[r, c] = a + t0 * d, a + t1 * d


def clip(pos: np.ndarray, var: np.ndarray, pairs: np.ndarray, width: int, height: int,
         alloc: Callable[..., np.ndarray] = scratch.fresh):
    """Clip the segments ``pairs`` ((m, 2) vertex indices) in clip space to -w <= x, y, z <= w
    and w > 0 (Liang-Barsky: each end moved along the segment to the plane it is outside of).
    As llvmpipe (Mesa's draw module), lines are clipped at the viewport, not a guard band.

    Returns (p0, p1, v0, v1, kept): the clipped end points (k, 4), their varyings (k, c) and the
    index of each kept segment in ``pairs``. A segment wholly outside one plane, or with a NaN or
    inf in its ends, is dropped. ``pos`` and ``var`` are float64 (the vertex stage's).
    ``alloc(name, shape, dtype)`` gives the large arrays (``assembly.assemble``'s ``alloc``).
    """
    pos = np.ascontiguousarray(pos, np.float64)
    var = np.ascontiguousarray(var, np.float64)
    pairs = np.ascontiguousarray(pairs, np.int64)
    m = pairs.shape[0]
    ok = alloc("lines.ok", m, np.bool_)
    t0s, t1s = alloc("lines.t0", m, np.float64), alloc("lines.t1", m, np.float64)
    parallel.run(_clip_mark, pos, var, pairs, ok, t0s, t1s, items=m, grain=PARALLEL_GRAIN)
    kept = np.flatnonzero(ok)
    k = kept.shape[0]
    p0, p1 = alloc("lines.p0", (k, 4), np.float64), alloc("lines.p1", (k, 4), np.float64)
    v0 = alloc("lines.v0", (k, var.shape[1]), np.float64)
    v1 = alloc("lines.v1", (k, var.shape[1]), np.float64)
    parallel.run(_clip_write, pos, var, pairs, kept, t0s, t1s, p0, p1, v0, v1, items=k, grain=PARALLEL_GRAIN)
    return p0, p1, v0, v1, kept


@njit(cache=True, nogil=True, error_model="numpy")
def _snap(a):
    """llvmpipe's subpixel_snap: the float32 a * 256 rounded to the nearest integer, ties to even."""
    return np.int64(np.rint(a * _SUB))


@njit(cache=True, nogil=True, error_model="numpy")
def _frac(x):
    return x - np.floor(x)


@njit(cache=True, nogil=True, error_model="numpy")
def _ends_x_major(x1d, y1d, x2d, y2d, dx, dy, y1, y2, dydx):
    """Whether llvmpipe's diamond-exit test draws the start and the end pixel (x-major).
    ``a >= 0`` is llvmpipe's sign(a)."""
    if y2d == -_HALF and dy < 0:
        y2d = _HALF
    if abs(x1d) + abs(y1d) < _HALF:
        start = True
    elif (x1d >= 0) == (-dx >= 0):
        start = False
    elif (-y1d >= 0) != (dy >= 0):
        start = True
    else:
        yint = _frac(y1) + x1d * dydx
        start = yint < _ONE and yint > _ZERO
    if abs(x2d) + abs(y2d) < _HALF:
        end = False
    elif (x2d >= 0) != (-dx >= 0):
        end = False
    elif (-y2d >= 0) == (dy >= 0):
        end = True
    else:
        yint = _frac(y2) + x2d * dydx
        end = yint < _ONE and yint > _ZERO
    return start, end


@njit(cache=True, nogil=True, error_model="numpy")
def _ends_y_major(x1d, y1d, x2d, y2d, dx, dy, x1, x2, dxdy):
    """Whether llvmpipe's diamond-exit test draws the start and the end pixel (y-major)."""
    if x2d == -_HALF and dx < 0:
        x2d = _HALF
    if abs(x1d) + abs(y1d) < _HALF:
        start = True
    elif (-y1d >= 0) == (dy >= 0):
        start = False
    elif (x1d >= 0) != (-dx >= 0):
        start = True
    else:
        xint = _frac(x1) + y1d * dxdy
        start = xint < _ONE and xint > _ZERO
    if abs(x2d) + abs(y2d) < _HALF:
        end = False
    elif (-y2d >= 0) != (dy >= 0):
        end = False
    elif (x2d >= 0) == (-dx >= 0):
        end = True
    else:
        xint = _frac(x2) + y2d * dxdy
        end = xint < _ONE and xint >= _ZERO
    return start, end


@njit(cache=True, nogil=True, error_model="numpy")
def _parallelogram(x1, y1, x2, y2, half):
    """The 4 corners (X0, Y0, ..., X3, Y3) in llvmpipe's fixed point (1/256 px, y up, pixel centres
    at integers) of the float32 window-space segment (x1, y1) -> (x2, y2), by its non-rectangular
    line set-up; ``half``: half the line's whole-pixel width, in 1/256 px."""
    dx, dy = x1 - x2, y1 - y2
    x1d, y1d = x1 - np.floor(x1) - _HALF, y1 - np.floor(y1) - _HALF
    x2d, y2d = x2 - np.floor(x2) - _HALF, y2 - np.floor(y2) - _HALF
    xmaj = abs(dx) >= abs(dy)
    xo, yo, xoe, yoe = _ZERO, _ZERO, _ZERO, _ZERO
    if xmaj:  # v1 is the left end after the swap; move the ends by up to half a pixel along x
        dydx = dy / dx
        ds, de = _ends_x_major(x1d, y1d, x2d, y2d, dx, dy, y1, y2, dydx)
        if dx < 0:
            if (x1d <= 0) != ds:
                xoe = -x1d - _HALF
                yoe = xoe * dydx
            if (x2d > 0) != de:
                xo = -x2d - _HALF
                yo = xo * dydx
        else:
            if (x1d > 0) != ds:
                xo = -x1d + _HALF
                yo = xo * dydx
            if (x2d <= 0) != de:
                xoe = -x2d + _HALF
                yoe = xoe * dydx
        swap = dx < 0
    else:  # y-major. Whether the fill rule would draw the end pixels anyway: found against
        # llvmpipe (Mesa 22.3) on exact ties, as its comment warns that these float tests do not
        # mirror its plane equations exactly.
        dxdy = dx / dy
        ds, de = _ends_y_major(x1d, y1d, x2d, y2d, dx, dy, x1, x2, dxdy)
        if dy > 0:
            if (y1d >= 0) != ds:
                yoe = -y1d + _HALF
                xoe = yoe * dxdy
            if (y2d <= 0) != de:
                yo = -y2d + _HALF
                xo = yo * dxdy
        else:
            if (y1d < 0) != ds:
                yo = -y1d - _HALF
                xo = yo * dxdy
            if (y2d > 0) != de:
                yoe = -y2d - _HALF
                xoe = yoe * dxdy
        swap = dy > 0
    ax, ay, bx, by = (x2, y2, x1, y1) if swap else (x1, y1, x2, y2)  # v1, v2 after the swap
    X0, X1 = _snap(ax + xo - _HALF), _snap(bx + xoe - _HALF)
    Y0, Y1 = _snap(ay + yo - _HALF), _snap(by + yoe - _HALF)
    hx, hy = (0, half) if xmaj else (half, 0)
    return X0 - hx, Y0 - hy, X1 - hx, Y1 - hy, X1 + hx, Y1 + hy, X0 + hx, Y0 + hy


@njit(cache=True, nogil=True, error_model="numpy")
def _rectangle(x1, y1, x2, y2, width):
    """The 4 corners (llvmpipe's fixed point) of llvmpipe's rectangular line (multisampling);
    ``width`` float32."""
    dx, dy = x1 - x2, y1 - y2
    scale = (width * _HALF) / np.sqrt(dx * dx + dy * dy)
    tx, ty = _snap(-dy * scale), _snap(dx * scale)
    X1, Y1, X2, Y2 = _snap(x1 - _HALF), _snap(y1 - _HALF), _snap(x2 - _HALF), _snap(y2 - _HALF)
    return X1 - tx, Y1 - ty, X2 - tx, Y2 - ty, X2 + tx, Y2 + ty, X1 + tx, Y1 + ty


@njit(cache=True, nogil=True, error_model="numpy")
def _window(p, s, W, H):
    """Segment end s's window x, y (float64, y up, as llvmpipe's set-up sees a GL framebuffer) and 1/w."""
    q = 1.0 / p[s, 3]
    return (p[s, 0] * q + 1.0) * (0.5 * W), (p[s, 1] * q + 1.0) * (0.5 * H), q


@njit(cache=True, nogil=True, error_model="numpy")
def _quads_mark(part, nparts, p0, p1, W, H, drawn):
    """Whether each segment has a non-zero length in float32 window coordinates (llvmpipe's test)."""
    lo, hi = _part(p0.shape[0], part, nparts)
    for s in range(lo, hi):
        wx0, wy0, _ = _window(p0, s, W, H)
        wx1, wy1, _ = _window(p1, s, W, H)
        dx = np.float32(wx0) - np.float32(wx1)
        dy = np.float32(wy0) - np.float32(wy1)
        drawn[s] = dx * dx + dy * dy != 0


@njit(cache=True, nogil=True, error_model="numpy")
def _quads_write(part, nparts, p0, p1, v0, v1, drawn, width, half, W, H, rectangular, perspective,
                 pos, var, tris):
    """The drawn segments' 4 corners each (clip space, varyings) and their 2 triangles."""
    lo, hi = _part(drawn.shape[0], part, nparts)
    nv = v0.shape[1]
    for r in range(lo, hi):
        s = drawn[r]
        ax, ay, q0 = _window(p0, s, W, H)
        bx, by, q1 = _window(p1, s, W, H)
        x1, y1, x2, y2 = np.float32(ax), np.float32(ay), np.float32(bx), np.float32(by)
        if rectangular:
            corners = _rectangle(x1, y1, x2, y2, width)
        else:
            corners = _parallelogram(x1, y1, x2, y2, half)
        xmaj = abs(bx - ax) >= abs(by - ay)
        z0, z1 = p0[s, 2] * q0, p1[s, 2] * q1
        for k in range(4):
            # back to pixel centres at .5, in pixels: x, and y both ways
            cx = (corners[2 * k] + SUBPIXEL // 2) / SUBPIXEL
            gy = (corners[2 * k + 1] + SUBPIXEL // 2) / SUBPIXEL  # y up
            cy = H - gy  # the image's y, down
            # where the corner lies along the segment: along its major axis, or along the segment
            if rectangular:
                ux, uy = bx - ax, by - ay
                t = ((cx - ax) * ux + (gy - ay) * uy) / (ux * ux + uy * uy)
            elif xmaj:
                t = (cx - ax) / (bx - ax)
            else:
                t = (gy - ay) / (by - ay)
            z = z0 + t * (z1 - z0)  # NDC depth, linear in screen space
            o = 4 * r + k
            if perspective:
                q = _max(q0 + t * (q1 - q0), 1e-300)  # 1/w, linear in screen space
                for c in range(nv):
                    a = v0[s, c] * q0
                    var[o, c] = (a + t * (v1[s, c] * q1 - a)) / q
                w = 1.0 / q
            else:
                for c in range(nv):
                    var[o, c] = v0[s, c] + t * (v1[s, c] - v0[s, c])
                w = 1.0
            pos[o, 0] = (cx / (0.5 * W) - 1.0) * w
            pos[o, 1] = (1.0 - cy / (0.5 * H)) * w
            pos[o, 2] = z * w
            pos[o, 3] = w
        b = 4 * r
        tris[2 * r, 0], tris[2 * r, 1], tris[2 * r, 2] = b, b + 1, b + 2
        tris[2 * r + 1, 0], tris[2 * r + 1, 1], tris[2 * r + 1, 2] = b, b + 2, b + 3


def quads(p0, p1, v0, v1, width: float, fb_width: int, fb_height: int, rectangular: bool,
          perspective: bool, alloc: Callable[..., np.ndarray] = scratch.fresh
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The clipped segments (``clip``'s end points and varyings, float64) as two triangles each;
    ``alloc`` as ``clip``'s.

    Returns (positions (4k, 4), varyings (4k, c), triangles (2k, 3), segments drawn (k,): indices
    into the clipped segments; zero-length segments draw nothing, as llvmpipe's).
    """
    p0, p1 = np.ascontiguousarray(p0, np.float64), np.ascontiguousarray(p1, np.float64)
    v0, v1 = np.ascontiguousarray(v0, np.float64), np.ascontiguousarray(v1, np.float64)
    W, H = int(fb_width), int(fb_height)
    n = p0.shape[0]
    flag = alloc("lines.flag", n, np.bool_)
    parallel.run(_quads_mark, p0, p1, W, H, flag, items=n, grain=PARALLEL_GRAIN)
    drawn = np.flatnonzero(flag)
    k = drawn.shape[0]
    # as the numpy set-up did: only the kind of line drawn reads the width, each its own way
    half = 0 if rectangular else int(np.rint(width)) * SUBPIXEL // 2
    width32 = np.float32(width) if rectangular else np.float32(0.0)
    pos = alloc("lines.pos", (4 * k, 4), np.float64)
    var = alloc("lines.var", (4 * k, v0.shape[1]), np.float64)
    tris = alloc("lines.tris", (2 * k, 3), np.int64)
    parallel.run(_quads_write, p0, p1, v0, v1, drawn, width32, half, W, H, bool(rectangular),
                 bool(perspective), pos, var, tris, items=k, grain=PARALLEL_GRAIN)
    return pos, var, tris, drawn
