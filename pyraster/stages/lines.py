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
"""
from __future__ import annotations

import numpy as np

from .assembly import SUBPIXEL, W_EPSILON

__all__ = ["MAX_LINE_WIDTH", "clip", "quads"]

MAX_LINE_WIDTH = 255.0
_F = np.float32


def clip(pos: np.ndarray, var: np.ndarray, pairs: np.ndarray, width: int, height: int):
    """Clip the segments ``pairs`` ((m, 2) vertex indices) in clip space to -w <= x, y, z <= w
    and w > 0 (Liang-Barsky: each end moved along the segment to the plane it is outside of).

    Returns (p0, p1, v0, v1, kept): the clipped end points (k, 4), their varyings (k, c) and the
    index of each kept segment in ``pairs``. A segment wholly outside one plane, or with a NaN or
    inf in its ends, is dropped.
    """
    gx = gy = 1.0  # as llvmpipe (Mesa's draw module), lines are clipped at the viewport
    p0, p1 = pos[pairs[:, 0]], pos[pairs[:, 1]]
    v0, v1 = var[pairs[:, 0]], var[pairs[:, 1]]
    ok = np.isfinite(p0).all(1) & np.isfinite(p1).all(1) & np.isfinite(v0).all(1) & np.isfinite(v1).all(1)
    t0, t1 = np.zeros(len(pairs)), np.ones(len(pairs))
    with np.errstate(invalid="ignore", divide="ignore"):
        for c, sign, g in ((2, 1, 1.0), (2, -1, 1.0), (0, 1, gx), (0, -1, gx), (1, 1, gy), (1, -1, gy),
                           (None, 0, 0.0)):
            if c is None:  # w > epsilon
                d0, d1 = p0[:, 3] - W_EPSILON, p1[:, 3] - W_EPSILON
            else:  # g w +- coordinate >= 0
                d0, d1 = g * p0[:, 3] + sign * p0[:, c], g * p1[:, 3] + sign * p1[:, c]
            out0, out1 = d0 < 0, d1 < 0
            if not (out0.any() or out1.any()):
                continue  # the common case: no segment crosses this plane
            ok &= ~(out0 & out1)
            t = d0 / (d0 - d1)
            t0 = np.where(out0, np.maximum(t0, t), t0)
            t1 = np.where(out1, np.minimum(t1, t), t1)
    ok &= t0 <= t1
    kept = np.flatnonzero(ok)
    t0, t1 = t0[kept, None], t1[kept, None]
    p0, p1, v0, v1 = p0[kept], p1[kept], v0[kept], v1[kept]
    return (p0 + t0 * (p1 - p0), p0 + t1 * (p1 - p0), v0 + t0 * (v1 - v0), v0 + t1 * (v1 - v0), kept)


def _snap(a: np.ndarray) -> np.ndarray:
    """llvmpipe's subpixel_snap: the float32 a * 256 rounded to the nearest integer, ties to even."""
    return np.rint(a * _F(SUBPIXEL)).astype(np.int64)


def _sign(x: np.ndarray) -> np.ndarray:
    return x >= 0  # llvmpipe's sign(): true for x >= 0


def _frac(x: np.ndarray) -> np.ndarray:
    return x - np.floor(x)


def _ends_x_major(x1d, y1d, x2d, y2d, dx, dy, y1, y2):
    """Whether llvmpipe's diamond-exit test draws the start and the end pixel (x-major)."""
    dydx = dy / dx
    y2d = np.where((y2d == _F(-0.5)) & (dy < 0), _F(0.5), y2d)
    yint = _frac(y1) + x1d * dydx
    start = np.where(np.abs(x1d) + np.abs(y1d) < _F(0.5), True,
                     np.where(_sign(x1d) == _sign(-dx), False,
                              np.where(_sign(-y1d) != _sign(dy), True, (yint < 1) & (yint > 0))))
    yint = _frac(y2) + x2d * dydx
    end = np.where(np.abs(x2d) + np.abs(y2d) < _F(0.5), False,
                   np.where(_sign(x2d) != _sign(-dx), False,
                            np.where(_sign(-y2d) == _sign(dy), True, (yint < 1) & (yint > 0))))
    return start, end


def _ends_y_major(x1d, y1d, x2d, y2d, dx, dy, x1, x2):
    """Whether llvmpipe's diamond-exit test draws the start and the end pixel (y-major)."""
    dxdy = dx / dy
    x2d = np.where((x2d == _F(-0.5)) & (dx < 0), _F(0.5), x2d)
    xint = _frac(x1) + y1d * dxdy
    start = np.where(np.abs(x1d) + np.abs(y1d) < _F(0.5), True,
                     np.where(_sign(-y1d) == _sign(dy), False,
                              np.where(_sign(x1d) != _sign(-dx), True, (xint < 1) & (xint > 0))))
    xint = _frac(x2) + y2d * dxdy
    end = np.where(np.abs(x2d) + np.abs(y2d) < _F(0.5), False,
                   np.where(_sign(-y2d) != _sign(dy), False,
                            np.where(_sign(x2d) == _sign(-dx), True, (xint < 1) & (xint >= 0))))
    return start, end


def _parallelograms(x1, y1, x2, y2, width: float) -> np.ndarray:
    """(k, 4, 2) corners in llvmpipe's fixed point (1/256 px, y up, pixel centres at integers) of
    the float32 window-space segments (x1, y1) -> (x2, y2), by its non-rectangular line set-up."""
    dx, dy = x1 - x2, y1 - y2
    x1d, y1d = x1 - np.floor(x1) - _F(0.5), y1 - np.floor(y1) - _F(0.5)
    x2d, y2d = x2 - np.floor(x2) - _F(0.5), y2 - np.floor(y2) - _F(0.5)
    half = int(np.rint(width)) * SUBPIXEL // 2
    xmaj = np.abs(dx) >= np.abs(dy)
    zero = np.zeros_like(x1)
    xo, yo, xoe, yoe = zero.copy(), zero.copy(), zero.copy(), zero.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        ds_x, de_x = _ends_x_major(x1d, y1d, x2d, y2d, dx, dy, y1, y2)
        ds_y, de_y = _ends_y_major(x1d, y1d, x2d, y2d, dx, dy, x1, x2)
        dydx, dxdy = dy / dx, dx / dy
    # x-major: v1 is the left end after the swap; move the ends by up to half a pixel along x
    sw = xmaj & (dx < 0)
    m = sw & ((x1d <= 0) != ds_x)
    xoe[m] = -x1d[m] - _F(0.5)
    yoe[m] = xoe[m] * dydx[m]
    m = sw & ((x2d > 0) != de_x)
    xo[m] = -x2d[m] - _F(0.5)
    yo[m] = xo[m] * dydx[m]
    ns = xmaj & ~(dx < 0)
    m = ns & ((x1d > 0) != ds_x)
    xo[m] = -x1d[m] + _F(0.5)
    yo[m] = xo[m] * dydx[m]
    m = ns & ((x2d <= 0) != de_x)
    xoe[m] = -x2d[m] + _F(0.5)
    yoe[m] = xoe[m] * dydx[m]
    # y-major. Whether the fill rule would draw the end pixels anyway: found against llvmpipe
    # (Mesa 22.3) on exact ties, as its comment warns that these float tests do not mirror its
    # plane equations exactly.
    sw = ~xmaj & (dy > 0)
    m = sw & ((y1d >= 0) != ds_y)
    yoe[m] = -y1d[m] + _F(0.5)
    xoe[m] = yoe[m] * dxdy[m]
    m = sw & ((y2d <= 0) != de_y)
    yo[m] = -y2d[m] + _F(0.5)
    xo[m] = yo[m] * dxdy[m]
    ns = ~xmaj & ~(dy > 0)
    m = ns & ((y1d < 0) != ds_y)
    yo[m] = -y1d[m] - _F(0.5)
    xo[m] = yo[m] * dxdy[m]
    m = ns & ((y2d > 0) != de_y)
    yoe[m] = -y2d[m] - _F(0.5)
    xoe[m] = yoe[m] * dxdy[m]
    swap = np.where(xmaj, dx < 0, dy > 0)
    ax, ay = np.where(swap, x2, x1), np.where(swap, y2, y1)  # v1 after the swap
    bx, by = np.where(swap, x1, x2), np.where(swap, y1, y2)
    half_ = _F(0.5)
    X0, X1 = _snap(ax + xo - half_), _snap(bx + xoe - half_)
    Y0, Y1 = _snap(ay + yo - half_), _snap(by + yoe - half_)
    hx, hy = np.where(xmaj, 0, half), np.where(xmaj, half, 0)
    corners = np.stack([np.stack([X0 - hx, Y0 - hy], -1), np.stack([X1 - hx, Y1 - hy], -1),
                        np.stack([X1 + hx, Y1 + hy], -1), np.stack([X0 + hx, Y0 + hy], -1)], 1)
    return corners


def _rectangles(x1, y1, x2, y2, width: float) -> np.ndarray:
    """(k, 4, 2) corners (llvmpipe's fixed point) of llvmpipe's rectangular lines (multisampling)."""
    dx, dy = x1 - x2, y1 - y2
    scale = (_F(width) * _F(0.5)) / np.sqrt(dx * dx + dy * dy)
    tx, ty = _snap(-dy * scale), _snap(dx * scale)
    half_ = _F(0.5)
    X1, Y1, X2, Y2 = _snap(x1 - half_), _snap(y1 - half_), _snap(x2 - half_), _snap(y2 - half_)
    return np.stack([np.stack([X1 - tx, Y1 - ty], -1), np.stack([X2 - tx, Y2 - ty], -1),
                     np.stack([X2 + tx, Y2 + ty], -1), np.stack([X1 + tx, Y1 + ty], -1)], 1)


def quads(p0, p1, v0, v1, width: float, fb_width: int, fb_height: int, rectangular: bool,
          perspective: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The clipped segments (``clip``'s end points and varyings) as two triangles each.

    Returns (positions (4k, 4), varyings (4k, c), triangles (2k, 3), segments drawn (k,): indices
    into the clipped segments; zero-length segments draw nothing, as llvmpipe's).
    """
    W, H = fb_width, fb_height
    q0, q1 = 1.0 / p0[:, 3], 1.0 / p1[:, 3]
    # window coordinates with y up (GL's, as llvmpipe's set-up sees a GL framebuffer), in float32
    wx0, wx1 = (p0[:, 0] * q0 + 1.0) * (0.5 * W), (p1[:, 0] * q1 + 1.0) * (0.5 * W)
    wy0, wy1 = (p0[:, 1] * q0 + 1.0) * (0.5 * H), (p1[:, 1] * q1 + 1.0) * (0.5 * H)
    x1, y1, x2, y2 = (a.astype(_F) for a in (wx0, wy0, wx1, wy1))
    drawn = np.flatnonzero((x1 - x2) * (x1 - x2) + (y1 - y2) * (y1 - y2) != 0)
    x1, y1, x2, y2 = x1[drawn], y1[drawn], x2[drawn], y2[drawn]
    corners = (_rectangles if rectangular else _parallelograms)(x1, y1, x2, y2, width)
    # back to pixel centres at .5, in pixels: x, and y both ways
    cx = (corners[..., 0] + SUBPIXEL // 2) / SUBPIXEL
    gy = (corners[..., 1] + SUBPIXEL // 2) / SUBPIXEL  # y up
    cy = H - gy  # the image's y, down
    # where each corner lies along the segment: along its major axis, or along the segment
    ax, ay, bx, by = wx0[drawn, None], wy0[drawn, None], wx1[drawn, None], wy1[drawn, None]
    if rectangular:
        ux, uy = bx - ax, by - ay
        t = ((cx - ax) * ux + (gy - ay) * uy) / (ux * ux + uy * uy)
    else:
        xmaj = np.abs(bx - ax) >= np.abs(by - ay)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(xmaj, (cx - ax) / (bx - ax), (gy - ay) / (by - ay))
    z0 = p0[drawn, 2] * q0[drawn]
    z1 = p1[drawn, 2] * q1[drawn]
    z = z0[:, None] + t * (z1 - z0)[:, None]  # NDC depth, linear in screen space
    a0, a1 = v0[drawn], v1[drawn]
    if perspective:
        qa, qb = q0[drawn, None], q1[drawn, None]
        q = np.maximum(qa + t * (qb - qa), 1e-300)  # 1/w, linear in screen space
        var = ((a0 * qa)[:, None, :] + t[..., None] * ((a1 * qb) - (a0 * qa))[:, None, :]) / q[..., None]
        w = 1.0 / q
    else:
        var = a0[:, None, :] + t[..., None] * (a1 - a0)[:, None, :]
        w = np.ones_like(t)
    pos = np.stack([(cx / (0.5 * W) - 1.0) * w, (1.0 - cy / (0.5 * H)) * w, z * w, w], -1)
    k = len(drawn)
    base = 4 * np.arange(k, dtype=np.int64)[:, None, None]
    tris = (base + np.array([[0, 1, 2], [0, 2, 3]], np.int64)[None]).reshape(-1, 3)
    return pos.reshape(-1, 4), var.reshape(4 * k, a0.shape[1]), np.ascontiguousarray(tris), drawn
