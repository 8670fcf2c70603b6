"""The line set-up's Numba kernels (``pyraster.stages.lines``) against the numpy code they
replaced, kept here as the reference: every output array equal bit for bit, on random and
degenerate segments (zero length, 45 degrees, ends on pixel centres and diamond edges, every
clip plane crossed, w near 0, NaN and inf), all widths and line kinds."""
from __future__ import annotations

import numpy as np
import pytest

from pyraster.stages import lines
from pyraster.stages.assembly import SUBPIXEL, W_EPSILON

_F = np.float32


# ---- the numpy reference: pyraster/stages/lines.py before the kernels (float32 as llvmpipe) ----

def reference_clip(pos: np.ndarray, var: np.ndarray, pairs: np.ndarray, width: int, height: int):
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


def _ref_snap(a: np.ndarray) -> np.ndarray:
    """llvmpipe's subpixel_snap: the float32 a * 256 rounded to the nearest integer, ties to even."""
    return np.rint(a * _F(SUBPIXEL)).astype(np.int64)


def _ref_sign(x: np.ndarray) -> np.ndarray:
    return x >= 0  # llvmpipe's sign(): true for x >= 0


def _ref_frac(x: np.ndarray) -> np.ndarray:
    return x - np.floor(x)


def _ref_ends_x_major(x1d, y1d, x2d, y2d, dx, dy, y1, y2):
    """Whether llvmpipe's diamond-exit test draws the start and the end pixel (x-major)."""
    dydx = dy / dx
    y2d = np.where((y2d == _F(-0.5)) & (dy < 0), _F(0.5), y2d)
    yint = _ref_frac(y1) + x1d * dydx
    start = np.where(np.abs(x1d) + np.abs(y1d) < _F(0.5), True,
                     np.where(_ref_sign(x1d) == _ref_sign(-dx), False,
                              np.where(_ref_sign(-y1d) != _ref_sign(dy), True, (yint < 1) & (yint > 0))))
    yint = _ref_frac(y2) + x2d * dydx
    end = np.where(np.abs(x2d) + np.abs(y2d) < _F(0.5), False,
                   np.where(_ref_sign(x2d) != _ref_sign(-dx), False,
                            np.where(_ref_sign(-y2d) == _ref_sign(dy), True, (yint < 1) & (yint > 0))))
    return start, end


def _ref_ends_y_major(x1d, y1d, x2d, y2d, dx, dy, x1, x2):
    """Whether llvmpipe's diamond-exit test draws the start and the end pixel (y-major)."""
    dxdy = dx / dy
    x2d = np.where((x2d == _F(-0.5)) & (dx < 0), _F(0.5), x2d)
    xint = _ref_frac(x1) + y1d * dxdy
    start = np.where(np.abs(x1d) + np.abs(y1d) < _F(0.5), True,
                     np.where(_ref_sign(-y1d) == _ref_sign(dy), False,
                              np.where(_ref_sign(x1d) != _ref_sign(-dx), True, (xint < 1) & (xint > 0))))
    xint = _ref_frac(x2) + y2d * dxdy
    end = np.where(np.abs(x2d) + np.abs(y2d) < _F(0.5), False,
                   np.where(_ref_sign(-y2d) != _ref_sign(dy), False,
                            np.where(_ref_sign(x2d) == _ref_sign(-dx), True, (xint < 1) & (xint >= 0))))
    return start, end


def _ref_parallelograms(x1, y1, x2, y2, width: float) -> np.ndarray:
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
        ds_x, de_x = _ref_ends_x_major(x1d, y1d, x2d, y2d, dx, dy, y1, y2)
        ds_y, de_y = _ref_ends_y_major(x1d, y1d, x2d, y2d, dx, dy, x1, x2)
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
    X0, X1 = _ref_snap(ax + xo - half_), _ref_snap(bx + xoe - half_)
    Y0, Y1 = _ref_snap(ay + yo - half_), _ref_snap(by + yoe - half_)
    hx, hy = np.where(xmaj, 0, half), np.where(xmaj, half, 0)
    corners = np.stack([np.stack([X0 - hx, Y0 - hy], -1), np.stack([X1 - hx, Y1 - hy], -1),
                        np.stack([X1 + hx, Y1 + hy], -1), np.stack([X0 + hx, Y0 + hy], -1)], 1)
    return corners


def _ref_rectangles(x1, y1, x2, y2, width: float) -> np.ndarray:
    """(k, 4, 2) corners (llvmpipe's fixed point) of llvmpipe's rectangular lines (multisampling)."""
    dx, dy = x1 - x2, y1 - y2
    scale = (_F(width) * _F(0.5)) / np.sqrt(dx * dx + dy * dy)
    tx, ty = _ref_snap(-dy * scale), _ref_snap(dx * scale)
    half_ = _F(0.5)
    X1, Y1 = _ref_snap(x1 - half_), _ref_snap(y1 - half_)
    X2, Y2 = _ref_snap(x2 - half_), _ref_snap(y2 - half_)
    return np.stack([np.stack([X1 - tx, Y1 - ty], -1), np.stack([X2 - tx, Y2 - ty], -1),
                     np.stack([X2 + tx, Y2 + ty], -1), np.stack([X1 + tx, Y1 + ty], -1)], 1)


def reference_quads(p0, p1, v0, v1, width: float, fb_width: int, fb_height: int, rectangular: bool,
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
    corners = (_ref_rectangles if rectangular else _ref_parallelograms)(x1, y1, x2, y2, width)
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


# ---- the comparison ----


def _window_exact(rng, n, W, H):
    """Clip-space ends (w a power of two) whose window coordinates are exactly pixel centres, pixel
    edges, diamond corners (x.5 off a centre by 0.5) or a float32 ulp off them, 45-degree steps."""
    base = rng.integers(-2, max(W, H) + 2, (n, 2)).astype(np.float64)
    frac = rng.choice([0.0, 0.5, 0.25, 0.75, 0.5 + 2.0 ** -20, 0.5 - 2.0 ** -20, 1.0 - 2.0 ** -22], (n, 2))
    a = base + frac
    step = rng.integers(-6, 7, (n, 1)).astype(np.float64)
    kind = rng.integers(0, 5, n)
    d = np.where((kind == 0)[:, None], np.hstack([step, step]),  # 45 degrees
                 np.where((kind == 1)[:, None], np.hstack([step, -step]),
                          np.where((kind == 2)[:, None], np.hstack([step, 0 * step]),  # along an axis
                                   np.where((kind == 3)[:, None], np.hstack([0 * step, step]),
                                            rng.integers(-4, 5, (n, 2)) + rng.choice([0.0, 0.5], (n, 2))))))
    b = a + d
    w = rng.choice([1.0, 2.0, 0.5], (n, 1))
    ends = []
    for e in (a, b):
        ndc = np.stack([e[:, 0] / (0.5 * W) - 1.0, e[:, 1] / (0.5 * H) - 1.0, rng.uniform(-1, 1, n)], -1)
        ends.append(np.hstack([ndc * w, w]))
    return np.stack(ends, 1).reshape(-1, 4)


def _random_clip(rng, n):
    """Anywhere in and around the view volume: every plane crossed, w of both signs and near 0."""
    w = rng.choice([1.0, 1e-30, 2e-30, 1e-31, -1.0, 1e-3, 5.0], (n, 1)) * rng.uniform(0.5, 2.0, (n, 1))
    w[rng.random(n) < 0.2] = 1e-30  # exactly the epsilon
    xyz = rng.uniform(-3.0, 3.0, (n, 3)) * np.abs(w)
    xyz[rng.random(n) < 0.1] *= 1e6  # far outside
    return np.hstack([xyz, w])


def _scene(seed, W, H, n=3000, nvar=3):
    rng = np.random.default_rng(seed)
    pos = np.concatenate([_window_exact(rng, n, W, H), _random_clip(rng, 2 * n)])
    var = rng.normal(size=(len(pos), nvar)) * rng.choice([1.0, 1e5], (len(pos), 1))
    bad = rng.choice(len(pos), 40, replace=False)
    pos[bad[:10], rng.integers(0, 4, 10)] = np.nan
    pos[bad[10:20], rng.integers(0, 4, 10)] = np.inf
    pos[bad[20:25], 3] = -np.inf
    var[bad[25:35], rng.integers(0, nvar, 10)] = np.nan
    var[bad[35:], 0] = -np.inf
    m = len(pos) // 2
    pairs = np.stack([2 * np.arange(m), 2 * np.arange(m) + 1], 1)
    mixed = rng.integers(0, len(pos), (m, 2))  # random pairs: long segments, crossing planes
    same = np.repeat(rng.integers(0, len(pos), (200, 1)), 2, axis=1)  # zero length
    pairs = np.concatenate([pairs, mixed, same]).astype(np.int64)
    return pos, var, pairs


def _same(a, b):
    """Equal bit for bit: shape, dtype, values, NaN where NaN, and the sign of every zero."""
    assert a.shape == b.shape and a.dtype == b.dtype, (a.shape, b.shape, a.dtype, b.dtype)
    if a.dtype.kind == "f":
        differ = ~((a == b) | (np.isnan(a) & np.isnan(b)))
        assert not differ.any(), np.argwhere(differ)[:5]
        num = ~np.isnan(a)
        assert np.array_equal(np.signbit(a[num]), np.signbit(b[num]))
    else:
        assert np.array_equal(a, b)


@pytest.mark.parametrize("W, H", [(64, 48), (1024, 1024), (37, 23)])
def test_clip_matches_the_numpy_reference(W, H):
    pos, var, pairs = _scene(W + H, W, H)
    with np.errstate(all="ignore"):
        want = reference_clip(pos, var, pairs, W, H)
    got = lines.clip(pos, var, pairs, W, H)
    assert 0 < len(want[4]) < len(pairs)
    for g, w in zip(got, want):
        _same(g, w)


@pytest.mark.parametrize("W, H", [(64, 48), (1024, 1024), (37, 23)])
@pytest.mark.parametrize("rectangular", [False, True])
@pytest.mark.parametrize("perspective", [True, False])
def test_quads_match_the_numpy_reference(W, H, rectangular, perspective):
    pos, var, pairs = _scene(7 * W + H, W, H)
    with np.errstate(all="ignore"):
        clipped = reference_clip(pos, var, pairs, W, H)[:4]
    # the clipped segments, and the raw ones: w of both signs, NaN and inf reach the set-up too
    raw = (pos[pairs[:, 0]], pos[pairs[:, 1]], var[pairs[:, 0]], var[pairs[:, 1]])
    for p0, p1, v0, v1 in (clipped, raw):
        for width in (1.0, 2.0, 3.0, 4.0, 5.0, 1.5, 2.5, 0.7, 255.0):
            with np.errstate(all="ignore"):
                want = reference_quads(p0, p1, v0, v1, width, W, H, rectangular, perspective)
            got = lines.quads(p0, p1, v0, v1, width, W, H, rectangular, perspective)
            for g, w in zip(got, want):
                _same(g, w)


def test_large_draws_run_in_parts_with_the_same_result(monkeypatch):
    """Above the grain the kernels run in parts (threads): the same arrays as one part."""
    W, H = 256, 128
    pos, var, pairs = _scene(5, W, H, n=12000)
    got = lines.clip(pos, var, pairs, W, H)
    got_q = lines.quads(*got[:4], 1.0, W, H, False, True)
    monkeypatch.setattr(lines.parallel, "num_threads", lambda: 1)
    one = lines.clip(pos, var, pairs, W, H)
    one_q = lines.quads(*one[:4], 1.0, W, H, False, True)
    for g, w in zip(got + got_q, one + one_q):
        _same(g, w)
