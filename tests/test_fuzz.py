"""Fuzzed scenes: no crash, exact statistics, coverage against brute-force references, finite
output, watertight closed meshes.

Scenes mix ordinary, degenerate, sliver, huge (up to 1e12 in clip space: the documented limit),
behind-the-eye and non-finite triangles, in framebuffers from 1x1 to 257x257 (odd sizes, partial
tiles). Three references:

- ``classify``: each input triangle's ``DrawStats`` category from the documented rules (outcodes
  against near/far/w > 0 and the guard band, snapping, signed area, pixel box), so every counter
  of a draw is checked exactly, not only their sum.
- ``tests/test_rasterization.reference_coverage`` (exact integer rules) for triangles that need no
  clipping: pyraster's coverage must equal it bit for bit.
- ``geometric_coverage``: the exact triangle (clipped in float64 against the near and far planes,
  projected, no snapping), for every triangle, clipped or not: pixels farther than a margin from
  its outline must agree (the margin covers snapping, 1/256 px, and float64 rounding at huge
  coordinates).

Closed meshes (jittered icospheres seen from outside, some zoomed so the guard band clips them)
are watertight when, at every pixel, front faces and back faces cover it equally often: the
projection of a closed surface has degree 0, and the top-left rule samples every pixel at the
same infinitesimally moved point of every triangle. Checked per pixel with per-triangle masks on
small meshes, and on larger ones with two draws (the unions of front and back faces are equal and
their fragment counts too). A convex mesh is also covered exactly once inside its outline.

Hypothesis runs derandomized (the same examples every run) with a bounded example count.
Compiled variants: the shared coverage program (no depth), and ``VARYING`` from
test_rasterization in rgba8 (no depth; "less", both compiled there too) and rgba32f ("lequal"
without depth writes). The varyings test also redraws each scene on one thread: same bytes.
"""
from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest
from conftest import coverage_program, draw_coverage
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_rasterization import VARYING, _point_in_polygon, reference_coverage

import pyraster as pr
from pyraster import scene
from pyraster.stages import assembly

FUZZ = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SIZES = [1, 2, 3, 5, 8, 17, 31, 64, 100, 129, 257]  # 1x1, odd, one tile, tile boundaries
CULLS = [("none", "ccw"), ("back", "ccw"), ("front", "ccw"), ("back", "cw")]
WHITE = (1.0, 1.0, 1.0, 1.0)

ST_NAMES = {assembly.ST_OK: "ok", assembly.ST_CULLED: "culled", assembly.ST_DEGENERATE: "degenerate",
            assembly.ST_NONFINITE: "nonfinite", assembly.ST_OUTSIDE: "outside",
            assembly.ST_CLIPPED: "clipped"}


# ----------------------------------------------------------------------------------------------
# References

def _window(p, W, H):
    """Clip (n, 4) to window x, y (y down) the way the documented viewport transform is written."""
    iw = 1.0 / p[:, 3]
    return (p[:, 0] * iw + 1.0) * (0.5 * W), (1.0 - p[:, 1] * iw) * (0.5 * H)


def classify(pos, tris, W, H, cull, front_face, var=None):
    """Each triangle's DrawStats category (assembly.ST_*), from the documented rules."""
    pos = np.asarray(pos, np.float64)
    x, y, z, w = pos.T
    gx, gy = assembly.guard_band_factors(W, H)
    with np.errstate(all="ignore"):
        out = np.zeros(len(pos), np.int64)
        for bit, inside in ((assembly.NEAR, z + w >= 0), (assembly.FAR, w - z >= 0),
                            (assembly.LEFT, x + gx * w >= 0), (assembly.RIGHT, gx * w - x >= 0),
                            (assembly.BOTTOM, y + gy * w >= 0), (assembly.TOP, gy * w - y >= 0),
                            (assembly.WPOS, w - assembly.W_EPSILON >= 0)):
            out |= np.where(inside, 0, bit)
        bad = ~np.isfinite(pos).all(1)
        if var is not None:
            bad |= ~np.isfinite(var).all(1)
        xw, yw = _window(pos, W, H)
        X = np.where(out == 0, np.rint(xw * 256), 0).astype(np.int64)
        Y = np.where(out == 0, np.rint(yw * 256), 0).astype(np.int64)
    st_ = []
    for i0, i1, i2 in tris:
        c = (out[i0], out[i1], out[i2])
        if bad[i0] or bad[i1] or bad[i2]:
            st_.append(assembly.ST_NONFINITE)
        elif c[0] & c[1] & c[2]:
            st_.append(assembly.ST_OUTSIDE)
        elif c[0] | c[1] | c[2]:
            st_.append(assembly.ST_CLIPPED)
        else:
            xs = [int(X[i]) for i in (i0, i1, i2)]
            ys = [int(Y[i]) for i in (i0, i1, i2)]
            a = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0])
            front = (a < 0) == (front_face == "ccw")  # y down: negative area is CCW in GL's y up
            if a == 0:
                st_.append(assembly.ST_DEGENERATE)
            elif (cull == "back" and not front) or (cull == "front" and front):
                st_.append(assembly.ST_CULLED)
            elif (min(W - 1, (max(xs) - 128) // 256) < max(0, -((128 - min(xs)) // 256))
                  or min(H - 1, (max(ys) - 128) // 256) < max(0, -((128 - min(ys)) // 256))):
                st_.append(assembly.ST_OUTSIDE)  # no pixel centre in the snapped bounding box
            else:
                st_.append(assembly.ST_OK)
    return np.array(st_, np.int64)


def exact_coverage(p3, W, H):
    """reference_coverage of an unclipped triangle, given the same 1/w as pyraster computes."""
    iw = 1.0 / p3[:, 3]
    q = np.stack([p3[:, 0] * iw, p3[:, 1] * iw, np.zeros(3), np.ones(3)], 1)
    return reference_coverage(q, W, H)


def geometric_coverage(p3, W, H):
    """(inside, margin) per pixel for the exact triangle: clipped in float64 to the near and far
    planes and w > 0, projected without snapping. ``margin`` is False where the centre is too
    close to the outline for snapping and rounding to be excluded."""
    poly = [np.asarray(v, np.float64) for v in p3]
    for dist in (lambda v: v[2] + v[3], lambda v: v[3] - v[2], lambda v: v[3] - assembly.W_EPSILON):
        nxt = []
        for j in range(len(poly)):
            a, b = poly[j], poly[(j + 1) % len(poly)]
            da, db = dist(a), dist(b)
            if da >= 0:
                nxt.append(a)
            if (da >= 0) != (db >= 0):
                nxt.append(a + da / (da - db) * (b - a) if da >= 0 else b + db / (db - da) * (a - b))
        poly = nxt
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    if len(poly) < 3:
        return np.zeros((H, W), bool), np.ones((H, W), bool)
    P = np.array(poly)
    with np.errstate(all="ignore"):
        xw, yw = (P[:, 0] / P[:, 3] + 1.0) * (0.5 * W), (1.0 - P[:, 1] / P[:, 3]) * (0.5 * H)
        ring = np.stack([xw, yw], 1)
        if not np.isfinite(ring).all():  # a vertex at w = 0 (z = 0, on both clip planes)
            return np.zeros((H, W), bool), np.zeros((H, W), bool)
        inside, dist = _point_in_polygon(xx, yy, ring)
    # snapping moves an edge by <= sqrt(2)/512 px; float64 rounding grows with the coordinates
    tol = 2.0 ** -8 + 1e-15 * float(np.abs(ring).max()) + 1e-3
    return inside, dist > tol


# ----------------------------------------------------------------------------------------------
# Scenes

def _f(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def triangle(draw, W, H):
    """Three clip-space vertices (3, 4) of one of the kinds the suite is about, and its kind."""
    kind = draw(st.sampled_from(["plain", "plain", "grid", "grid", "grid", "degenerate", "sliver",
                                 "huge", "huge-w", "behind", "nonfinite"]))
    span = max(W, H)
    xy = np.array([[draw(_f(-0.5 * span, 1.5 * span)) for _ in range(2)] for _ in range(3)])
    if kind == "grid":  # pixel centres and corners, 1/512 snapping ties, axis-aligned edges
        d = draw(st.sampled_from([2, 512]))
        xy = np.round(xy * d) / d
        shape = draw(st.sampled_from(["free", "horizontal", "vertical", "right"]))
        if shape in ("horizontal", "right"):
            xy[1, 1] = xy[0, 1]
        if shape in ("vertical", "right"):
            xy[2, 0] = xy[0, 0]
    elif kind == "degenerate":  # repeated, collinear or closer than the snapping step
        t = draw(_f(-2.0, 2.0))
        xy[2] = draw(st.sampled_from([xy[0], xy[0] + t * (xy[1] - xy[0]),
                                      xy[0] + draw(_f(-1e-3, 1e-3))]))
    elif kind == "sliver":  # third vertex within a few subpixels of the opposite edge
        t = draw(_f(0.0, 1.0))
        xy[2] = xy[0] + t * (xy[1] - xy[0]) + draw(_f(-4.0, 4.0)) / 256.0
    w = np.array([draw(_f(0.25, 4.0)) for _ in range(3)])
    z = np.array([draw(_f(-1.0, 1.0)) for _ in range(3)])
    p = np.stack([(xy[:, 0] / (W / 2.0) - 1.0) * w, (1.0 - xy[:, 1] / (H / 2.0)) * w, z * w, w], 1)
    if kind == "huge":  # far beyond the guard band: clipped in x / y
        k = draw(st.integers(0, 2))
        p[k, draw(st.integers(0, 1))] = draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(st.integers(3, 12))
    elif kind == "huge-w":  # on screen, with w up to 1e12
        p *= 10.0 ** draw(st.integers(3, 12))
    elif kind == "behind":  # vertices behind the eye (w <= 0) or beyond near / far
        for k in draw(st.sets(st.integers(0, 2), min_size=1)):
            p[k, 3] = draw(st.sampled_from([-1.0, 0.0, -1e-3, 1e-40, draw(_f(-4.0, 4.0))]))
            p[k, 2] = draw(st.sampled_from([-2.0, 2.0, 0.0])) * abs(p[k, 3]) + draw(_f(-1.0, 1.0))
    elif kind == "nonfinite":
        p[draw(st.integers(0, 2)), draw(st.integers(0, 3))] = draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    return p, kind


@st.composite
def scenes(draw, max_tris=24):
    W, H = draw(st.sampled_from(SIZES)), draw(st.sampled_from(SIZES))
    n = draw(st.integers(4, max_tris))
    tris = [draw(triangle(W, H)) for _ in range(n)]
    pos = np.concatenate([t[0] for t in tris])
    kinds = [t[1] for t in tris]
    tri_idx = np.arange(3 * n).reshape(n, 3)
    if draw(st.booleans()):  # shared vertices: an index buffer that reuses and shuffles them
        tri_idx = np.array(draw(st.permutations(range(3 * n)))).reshape(n, 3)
        kinds = ["mixed"] * n
    return W, H, pos, tri_idx, kinds


def _stats_from(status, stats):
    counts = {name: int((status == k).sum()) for k, name in ST_NAMES.items()}
    got = {name: getattr(stats, name) for name in ("clipped", "culled", "degenerate", "nonfinite", "outside")}
    return counts, got


# ----------------------------------------------------------------------------------------------
# 1. Random scenes: statistics and coverage

@FUZZ
@given(scene=scenes(), state=st.sampled_from(CULLS))
def test_random_scene_stats_and_coverage(scene, state):
    W, H, pos, tris, kinds = scene
    cull, ff = state
    fb = pr.Framebuffer(W, H, depth=None)
    stats = pr.draw(fb, coverage_program(), {"position": pos}, tris, {"color": WHITE},
                    cull=cull, front_face=ff, depth_func=None)
    image = fb.color[..., 3] > 0

    # Statistics: every category exact; unclipped survivors are drawn once each.
    status = classify(pos, tris, W, H, cull, ff)
    want, got = _stats_from(status, stats)
    assert stats.triangles == len(tris)
    assert got == {k: want[k] for k in got}, f"stats {stats} but the rules give {want}"
    assert sum(want.values()) == len(tris)
    clipped = np.flatnonzero(status == assembly.ST_CLIPPED)
    cstats = pr.draw(fb.clear(), coverage_program(), {"position": pos}, tris[clipped], {"color": WHITE},
                     cull=cull, front_face=ff, depth_func=None)
    clip_image = fb.color[..., 3] > 0
    assert stats.drawn == want["ok"] + cstats.drawn
    assert cstats.drawn <= (assembly.MAX_POLY - 2) * len(clipped)

    # Coverage: unclipped triangles exactly as the integer reference; the draw is their union
    # plus what the clipped ones draw; fragments add up (no depth test: every covered pixel).
    expect = clip_image.copy()
    frags = cstats.fragments
    for t in np.flatnonzero(status == assembly.ST_OK):
        ref = exact_coverage(pos[tris[t]], W, H)
        expect |= ref
        frags += int(ref.sum())
    assert np.array_equal(image, expect), f"{int((image != expect).sum())} pixels differ from the reference"
    assert stats.fragments == frags

    # Every finite triangle, clipped or not, against the exact geometry away from its outline.
    for t in np.flatnonzero(status != assembly.ST_NONFINITE):
        p3 = pos[tris[t]]
        inside, sure = geometric_coverage(p3, W, H)
        got_t = draw_coverage(W, H, p3)
        bad = np.argwhere(sure & (got_t != inside))
        assert bad.size == 0, (
            f"triangle {t} ({kinds[t]}, {ST_NAMES[int(status[t])]}) {p3.tolist()}: pixels (row, col) "
            f"{bad[:6].tolist()} differ from the exact triangle")


# ----------------------------------------------------------------------------------------------
# 2. Varyings and depth: finite output, nothing outside coverage, deterministic

# (colour format, depth_func, depth_write): "lequal" without writes passes every fragment (depth <= 1)
VARYING_STATES = [("rgba8", None, True), ("rgba8", "less", True), ("rgba32f", "lequal", False)]


@FUZZ
@given(scene=scenes(max_tris=16), state=st.sampled_from(CULLS), fmt=st.sampled_from(VARYING_STATES),
       data=st.data())
def test_varyings_and_depth_are_finite_and_inside_coverage(scene, state, fmt, data):
    W, H, pos, tris, _ = scene
    cull, ff = state
    color_format, depth_func, depth_write = fmt
    n = len(pos)
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 32 - 1)))
    col = rng.uniform(-1.0, 1.0, (n, 4)) * 10.0 ** rng.integers(0, 7, (n, 1))  # up to 1e6
    col[:, 3] = 1.0  # alpha 1 marks a write (cleared to alpha -1 / 0)
    for i in data.draw(st.sets(st.integers(0, n - 1), max_size=2)):
        col[i, data.draw(st.integers(0, 2))] = data.draw(st.sampled_from([np.nan, np.inf]))

    def render():
        fb = pr.Framebuffer(W, H, color=color_format, depth=None if depth_func is None else "float32")
        fb.clear((0.25, 0.5, 0.75, -1.0 if color_format == "rgba32f" else 0.0), 1.0)
        s = pr.draw(fb, VARYING, {"position": pos, "color": col}, tris, cull=cull, front_face=ff,
                    depth_func=depth_func, depth_write=depth_write)
        return fb, s

    fb, stats = render()
    status = classify(pos, tris, W, H, cull, ff, var=col)
    want, got = _stats_from(status, stats)
    assert got == {k: want[k] for k in got}
    written = fb.color[..., 3] > (0.5 if color_format == "rgba32f" else 0)
    if color_format == "rgba32f":
        assert np.isfinite(fb.color).all(), "non-finite colour from finite inputs"
    if fb.depth is not None:
        assert np.isfinite(fb.depth).all() and (fb.depth >= 0).all() and (fb.depth <= 1).all()
        assert (fb.depth[~written] == 1.0).all(), "depth written where no colour was"
    # Only pixels some finite triangle covers change; with no test or "lequal" (no writes), all do.
    keep = np.flatnonzero(status != assembly.ST_NONFINITE)
    union = np.zeros((H, W), bool)
    frags = 0
    for t in keep:
        m = draw_coverage(W, H, pos[tris[t]], cull=cull, front_face=ff)
        union |= m
        frags += int(m.sum())
    assert not (written & ~union).any(), "pixels written outside every triangle"
    untouched = ~union
    clear = np.array([0.25, 0.5, 0.75, -1.0] if color_format == "rgba32f" else [64, 128, 191, 0])
    assert (fb.color[untouched] == clear.astype(fb.color.dtype)).all()
    if depth_func in (None, "lequal"):
        assert np.array_equal(written, union) and stats.fragments == frags
    else:
        assert stats.fragments <= frags

    # The same bytes again, and on one thread.
    fb2, stats2 = render()
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        fb3, stats3 = render()
    finally:
        numba.set_num_threads(before)
    for other, s in ((fb2, stats2), (fb3, stats3)):
        assert other.color.tobytes() == fb.color.tobytes()
        assert dataclasses.replace(s, compiled=False) == dataclasses.replace(stats, compiled=False)
        assert fb.depth is None or other.depth.tobytes() == fb.depth.tobytes()


# ----------------------------------------------------------------------------------------------
# 3. Closed meshes are watertight

def _rotation(q):
    q = np.asarray(q, np.float64)
    q = q / np.linalg.norm(q)
    a, b, c, d = q
    return np.array([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
                     [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                     [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d]])


@st.composite
def closed_meshes(draw, subdivisions=(1, 2, 3, 4), sizes=SIZES):
    """A (jittered) icosphere entirely in front of the near plane: clip positions, faces, W, H,
    and whether it is convex (no jitter)."""
    W, H = draw(st.sampled_from(sizes)), draw(st.sampled_from(sizes))
    v, f = scene.icosphere(draw(st.sampled_from(subdivisions)))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    jitter = draw(st.sampled_from([0.0, 0.0, 0.05, 0.3]))
    v = v * (1.0 + jitter * rng.uniform(-1.0, 1.0, (len(v), 1)))  # star-shaped, still closed
    q = [draw(_f(-1.0, 1.0)) for _ in range(4)]
    if np.linalg.norm(q) > 1e-3:
        v = v @ _rotation(q).T
    v = v + np.array([draw(_f(-1.0, 1.0)) for _ in range(3)])
    dist = draw(_f(3.5, 30.0))
    direction = np.array([draw(_f(-1.0, 1.0)) for _ in range(3)]) + (0.0, 0.0, 1e-3)
    view = scene.look_at(direction / np.linalg.norm(direction) * dist, (0.0, 0.0, 0.0))
    reach = np.linalg.norm(v, axis=1).max()
    near = draw(_f(0.05, 0.9)) * (dist - reach)
    proj = scene.perspective(draw(_f(10.0, 120.0)), W / H, near, dist + reach + 1.0)
    proj[:2] *= draw(st.sampled_from([1.0, 1.0, 3.0, 1e5]))  # zoomed: the guard band clips it
    pos = np.concatenate([v, np.ones((len(v), 1))], 1) @ (proj @ view).T
    return pos, f, W, H, jitter == 0.0


def _hull(points):
    """Convex hull of 2-D points (Andrew's monotone chain), as a ring of vertices."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _draw_faces(pos, f, W, H, cull):
    fb = pr.Framebuffer(W, H, depth=None)
    s = pr.draw(fb, coverage_program(), {"position": pos}, f, {"color": WHITE}, cull=cull, depth_func=None)
    return fb.color[..., 3] > 0, s


@FUZZ
@given(mesh=closed_meshes())
def test_closed_mesh_front_and_back_faces_cover_the_same_pixels(mesh):
    pos, f, W, H, convex = mesh
    front, sf = _draw_faces(pos, f, W, H, "back")
    back, sb = _draw_faces(pos, f, W, H, "front")
    assert sf.triangles == len(f) and sf.nonfinite == 0
    assert np.array_equal(front, back), f"{int((front != back).sum())} pixels seen from one side only"
    assert sf.fragments == sb.fragments, "front and back faces cover pixels a different number of times"
    if convex:
        # Convex: every pixel at most once (fragments == pixels) and the outline has no holes.
        assert sf.fragments == int(front.sum()), "a pixel drawn twice by front faces of a convex mesh"
        hull = _hull(np.stack(_window(pos, W, H), 1))
        yy, xx = np.mgrid[0:H, 0:W] + 0.5
        if len(hull) >= 3 and np.abs(hull).max() < 1e6:
            inside, dist = _point_in_polygon(xx, yy, hull)
            sure = dist > 0.01
            assert not (sure & inside & ~front).any(), "hole inside a convex mesh"
            assert not (sure & ~inside & front).any(), "coverage outside a convex mesh's outline"


@settings(FUZZ, max_examples=40)
@given(mesh=closed_meshes(subdivisions=(1,), sizes=[1, 3, 8, 17, 31, 64]))
def test_closed_mesh_each_pixel_has_as_many_front_as_back_faces(mesh):
    pos, f, W, H, convex = mesh
    status = classify(pos, f, W, H, "back", "ccw")
    nfront = np.zeros((H, W), np.int64)
    nback = np.zeros((H, W), np.int64)
    for t in range(len(f)):
        m_front = draw_coverage(W, H, pos[f[t]], cull="back")
        m_back = draw_coverage(W, H, pos[f[t]], cull="front")
        assert not (m_front & m_back).any()
        nfront += m_front
        nback += m_back
        if status[t] == assembly.ST_CULLED:
            assert not m_front.any()
    bad = np.argwhere(nfront != nback)
    assert bad.size == 0, f"(row, col, front, back) {[(r, c, nfront[r, c], nback[r, c]) for r, c in bad[:8]]}"
    if convex:
        assert nfront.max(initial=0) <= 1


@FUZZ
@given(W=st.sampled_from(SIZES), H=st.sampled_from(SIZES), k=st.integers(3, 12),
       exp=st.integers(3, 12), data=st.data())
def test_fan_to_huge_ring_covers_every_pixel_once(W, H, k, exp, data):
    # A fan around a point in the frame, out to a ring of radius up to 1e12 clip units (w = 1, or
    # everything scaled by a huge w): each pixel belongs to exactly one triangle.
    c = np.array([data.draw(_f(-1.0, 1.0)), data.draw(_f(-1.0, 1.0))])
    ang = np.sort(np.array([data.draw(_f(0.0, 2 * np.pi)) for _ in range(k)]))
    if np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi])).max() >= np.pi * 0.99:
        ang = np.linspace(0.0, 2 * np.pi, k, endpoint=False) + ang[0]  # keep the centre enclosed
    r = 10.0 ** exp
    ring = c + r * np.stack([np.cos(ang), np.sin(ang)], 1)
    xy = np.vstack([c, ring])
    w = np.full(len(xy), 10.0 ** data.draw(st.integers(0, 12 - exp)))  # |clip coordinates| <= 1e12
    z = np.array([data.draw(_f(-0.99, 0.99)) for _ in range(len(xy))])
    pos = np.stack([xy[:, 0] * w, xy[:, 1] * w, z * w, w], 1)
    tris = np.array([(0, 1 + i, 1 + (i + 1) % k) for i in range(k)])
    counts = np.zeros((H, W), np.int64)
    for t in tris:
        counts += draw_coverage(W, H, pos, t[None, :])
    bad = np.argwhere(counts != 1)
    assert bad.size == 0, f"(row, col, count) {[(r_, c_, counts[r_, c_]) for r_, c_ in bad[:8]]}"


# ----------------------------------------------------------------------------------------------
# 4. Bounds checks are live in the NUMBA_BOUNDSCHECK=1 run of CI

@pytest.mark.skipif(not numba.config.BOUNDSCHECK,
                    reason="runs only with NUMBA_BOUNDSCHECK=1 (CI's second pass)")
def test_out_of_bounds_access_in_compiled_code_raises():
    from pyraster.stages import binning
    tbox = np.array([[0, 0, 300, 0]], np.int32)  # reaches tile 2 of a 1-tile-wide grid
    counts = np.zeros((1, 1), np.int64)  # (chunks, tiles)
    work = np.zeros((1, 1), np.int64)
    with pytest.raises(IndexError):
        binning._count(0, 1, tbox, binning.TILE_SIZE, 1, 1, counts, work)
