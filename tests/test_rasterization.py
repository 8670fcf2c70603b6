"""Coverage, watertightness and interpolation, checked against exact references and llvmpipe.

- ``reference_coverage`` is a brute-force integer implementation of the documented rules (see
  ``pyraster/stages/raster.py`` and the README): snap to 1/256 px, sample pixel centres, exact edge
  functions, top-left rule in image coordinates. pyraster must match it bit for bit.
- Watertightness: meshes drawn one triangle per draw; every pixel is covered at most once, and
  exactly once inside the mesh.
- llvmpipe (Mesa, through ``pyraster.gl_reference``) is the behaviour pyraster copies; those tests
  skip when moderngl/EGL is missing.
- Perspective-correct interpolation against a ray cast through each pixel centre.

Programs: the shared coverage program from conftest and ``VARYING`` / ``VARYING_AFFINE`` below
(one varying: an RGBA colour), so the file compiles only four variants.
"""
from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from conftest import coverage_counts, coverage_program, draw_coverage, win_to_clip
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pyraster as pr
from pyraster import gl_reference, scene

# ----------------------------------------------------------------------------------------------
# The documented rules, as a brute-force reference.

SUBPIXEL = 256
# The two conventions that differ between rasterizers. pyraster follows llvmpipe (measured, Mesa
# 22.3, see the llvmpipe tests below): ties snap to even (lrint), and the horizontal edges owned are
# GL's top edges in y-up window coordinates, i.e. the interior lies above them in our image. The
# other values are kept so the reference can show that a flipped rule is caught.
SNAP = "even"  # X = rint(x * 256); "half-up" would be floor(x * 256 + 0.5)
HORIZONTAL_EDGE_OWNED = "interior-above"  # or "interior-below" (D3D's top edges, y down)


def snap(v: float) -> int:
    if SNAP == "half-up":
        return int(np.floor(v * SUBPIXEL + 0.5))
    return int(np.rint(v * SUBPIXEL))


def window_xy(verts_clip, W: int, H: int) -> np.ndarray:
    """The documented viewport transform: x_win = (x_ndc + 1) W/2, y_win = (1 - y_ndc) H/2."""
    v = np.asarray(verts_clip, dtype=np.float64)
    x = v[:, 0] / v[:, 3]
    y = v[:, 1] / v[:, 3]
    return np.stack([(x + 1.0) * (0.5 * W), (1.0 - y) * (0.5 * H)], axis=1)


def snapped(verts_clip, W: int, H: int) -> list[tuple[int, int]]:
    return [(snap(x), snap(y)) for x, y in window_xy(verts_clip, W, H)]


def _owns_edge(dx: int, dy: int) -> bool:
    """Whether a centre exactly on edge A->B (of a triangle oriented so E > 0 inside) is covered.

    E = dx*(Py - AY) - dy*(Px - AX): the interior is where E grows. Left edge: interior to the
    right (dE/dPx = -dy > 0). Horizontal edge (dy == 0): interior below in image coordinates when
    dE/dPy = dx > 0, i.e. a "top" edge.
    """
    if dy == 0:
        return dx > 0 if HORIZONTAL_EDGE_OWNED == "interior-below" else dx < 0
    return -dy > 0


def reference_coverage(verts_clip, W: int, H: int) -> np.ndarray:
    """(H, W) bool: pixels whose centre the triangle covers, by the documented rules."""
    P = snapped(verts_clip, W, H)
    (X0, Y0), (X1, Y1), (X2, Y2) = P
    area = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0)
    out = np.zeros((H, W), dtype=bool)
    if area == 0:
        return out
    if area < 0:
        P = [P[0], P[2], P[1]]
    px = np.arange(W, dtype=np.int64)[None, :] * SUBPIXEL + SUBPIXEL // 2
    py = np.arange(H, dtype=np.int64)[:, None] * SUBPIXEL + SUBPIXEL // 2
    out[...] = True
    for i in range(3):
        (AX, AY), (BX, BY) = P[i], P[(i + 1) % 3]
        dx, dy = BX - AX, BY - AY
        E = dx * (py - AY) - dy * (px - AX)
        out &= (E > 0) | ((E == 0) & _owns_edge(dx, dy))
    return out


def explain_pixel(verts_clip, W: int, H: int, px: int, py: int) -> str:
    """Why a pixel is a borderline case for this triangle: the edge it lies on, or how far it is."""
    P = snapped(verts_clip, W, H)
    (X0, Y0), (X1, Y1), (X2, Y2) = P
    area = (X1 - X0) * (Y2 - Y0) - (X2 - X0) * (Y1 - Y0)
    if area == 0:
        return "degenerate after snapping"
    if area < 0:
        P = [P[0], P[2], P[1]]
    cx, cy = px * SUBPIXEL + SUBPIXEL // 2, py * SUBPIXEL + SUBPIXEL // 2
    ties = any((abs(v * SUBPIXEL) % 1.0) == 0.5 for v in window_xy(verts_clip, W, H).ravel())
    best = None
    on = []
    for i in range(3):
        (AX, AY), (BX, BY) = P[i], P[(i + 1) % 3]
        dx, dy = BX - AX, BY - AY
        E = dx * (cy - AY) - dy * (cx - AX)
        if E == 0:
            on.append(("horizontal edge, interior " + ("below" if dx > 0 else "above")) if dy == 0 else
                      ("left edge (interior right)" if dy < 0 else "right edge (interior left)"))
        dist = E / np.hypot(dx, dy)  # in 1/256 px
        if best is None or abs(dist) < abs(best):
            best = dist
    tie = " [vertex at a 1/512 snapping tie]" if ties else ""
    if on:
        return ("on " + " and ".join(sorted(on)) + (" (a vertex)" if len(on) > 1 else "")) + tie
    return f"not on an edge: {best:+.2f}/256 px from the nearest" + tie


# ----------------------------------------------------------------------------------------------
# Programs (module level: compiled once, cached on disk).

@pr.vertex
def varying_vs(a, u):
    return a.position, (a.color,)


@pr.fragment
def varying_fs(v, u):
    return v[0]


VARYING = pr.Program(varying_vs, varying_fs)  # perspective-correct
VARYING_AFFINE = pr.Program(varying_vs, varying_fs, interpolation="affine")

needs_gl = pytest.mark.skipif(
    not gl_reference.available(),
    reason="llvmpipe reference unavailable: needs moderngl and headless EGL (Mesa llvmpipe)")


# ----------------------------------------------------------------------------------------------
# 1. Coverage == reference, exactly

W32 = 32
_half = st.integers(-16, 80).map(lambda k: k / 2)  # pixel corners and centres, [-8, 40] px
_sub = st.integers(-8 * SUBPIXEL, 40 * SUBPIXEL).map(lambda k: k / SUBPIXEL)  # on the snap grid
_tie = st.integers(-8 * 2 * SUBPIXEL, 40 * 2 * SUBPIXEL).map(lambda k: k / (2 * SUBPIXEL))  # snap ties
_any = st.floats(-8.0, 40.0, allow_nan=False, allow_infinity=False)
_coord = st.one_of(_half, _sub, _tie, _any)


@st.composite
def triangles(draw):
    p = [[draw(_coord), draw(_coord)] for _ in range(3)]
    shape = draw(st.sampled_from(["free", "free", "horizontal", "vertical", "right"]))
    if shape in ("horizontal", "right"):
        p[1][1] = p[0][1]  # an edge with dy == 0
    if shape in ("vertical", "right"):
        p[2][0] = p[0][0]  # an edge with dx == 0
    return np.array(p)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tri=triangles())
def test_coverage_matches_reference(tri):
    pos = win_to_clip(tri, W32, W32)
    got = draw_coverage(W32, W32, pos)
    want = reference_coverage(pos, W32, W32)
    if not np.array_equal(got, want):
        diff = np.argwhere(got != want)[:8]
        why = [f"(row {r}, col {c}) pyraster={got[r, c]}: {explain_pixel(pos, W32, W32, c, r)}"
               for r, c in diff]
        pytest.fail(f"{int((got != want).sum())} pixels differ for window triangle {tri.tolist()}:\n"
                    + "\n".join(why))


# Hand-made borderline cases: edges through pixel centres in every direction.
_S = [(2.5, 2.5), (5.5, 2.5), (5.5, 5.5), (2.5, 5.5)]  # a square with corners on pixel centres
EDGE_CASES = {
    "square-upper-right": [_S[0], _S[1], _S[2]],
    "square-lower-left": [_S[0], _S[2], _S[3]],
    "square-upper-left": [_S[0], _S[1], _S[3]],
    "square-lower-right": [_S[1], _S[2], _S[3]],
    "right-tri-corners": [(1.0, 1.0), (7.0, 1.0), (1.0, 7.0)],  # on pixel corners: no ties
    "thin-sliver": [(0.5, 0.5), (7.5, 1.5), (7.5, 1.50390625)],
    "vertex-on-centre-apex-down": [(1.5, 1.5), (6.5, 1.5), (4.0, 6.5)],
    "vertex-on-centre-apex-up": [(4.0, 0.5), (6.5, 6.5), (1.5, 6.5)],
    "steep-left": [(3.5, 0.5), (4.5, 7.5), (7.5, 7.5)],
    "diagonal-1-2": [(0.5, 0.5), (4.5, 2.5), (0.5, 6.5)],
    # x * 256 and y * 256 exactly halfway between subpixels: which way the snap rounds decides
    "snap-tie-left-edge": [(2.5 + 1 / 512, 1.0), (7.0, 1.0), (2.5 + 1 / 512, 7.0)],
    "snap-tie-top-edge": [(1.0, 3.5 + 1 / 512), (7.0, 3.5 + 1 / 512), (1.0, 7.0)],
    "snap-tie-bottom-edge": [(1.0, 1.0), (7.0, 4.5 - 1 / 512), (1.0, 4.5 - 1 / 512)],
}


@pytest.mark.parametrize("name", sorted(EDGE_CASES))
def test_edge_cases_match_reference(name):
    pos = win_to_clip(EDGE_CASES[name], 8, 8)
    np.testing.assert_array_equal(draw_coverage(8, 8, pos), reference_coverage(pos, 8, 8))


@settings(max_examples=300, deadline=None)
@given(st.integers(-2**25, 2**25), st.integers(-2**25, 2**25), st.integers(-2**25, 2**25),
       st.integers(-2**25, 2**25), st.integers(-40, 40), st.integers(-300, 300))
def test_edge_walk_steps_the_exact_row_spans(AX, AY, BX, BY, py0, lo):
    """The tile kernel's incremental spans (``raster.edge_walk`` stepped per row, as
    ``codegen.span_step`` does) give, row after row, the bounds ``row_span`` solves exactly, for
    edges across the whole guard band, horizontal and vertical ones included."""
    from pyraster.stages.raster import edge_setup, edge_walk, row_span

    for ax, ay, bx, by in ((AX, AY, BX, BY), (AX, AY, BX, AY), (AX, AY, AX, BY), (AX, AY, AX + 1, AY + 3)):
        if (ax, ay) == (bx, by):
            continue
        a, d, c = edge_setup(ax, ay, bx, by, py0)
        q, r, g, h, den = edge_walk(a, c, d)
        hi = lo + 500
        for _ in range(40):
            want = row_span(lo, hi, a, c, 0, 0, 0, 0)  # the other two edges admit every pixel
            xl, xr = lo, hi
            if a > 0:
                xl = max(xl, q + 1)
            elif a < 0:
                xr = min(xr, q)
            elif c < 0:
                xr = lo - 1
            assert (xl <= xr) == (want[0] <= want[1])
            if xl <= xr:
                assert (xl, xr) == want
            q, r = q + g, r + h
            if r >= den:
                q, r = q + 1, r - den
            c += d


def test_winding_and_culling():
    pos = win_to_clip(EDGE_CASES["square-upper-right"], 8, 8)
    want = reference_coverage(pos, 8, 8)
    np.testing.assert_array_equal(draw_coverage(8, 8, pos), want)
    np.testing.assert_array_equal(draw_coverage(8, 8, pos[[0, 2, 1]]), want)
    # right, then down, on screen: clockwise as seen, so a back face for glFrontFace(GL_CCW)
    assert not draw_coverage(8, 8, pos, cull="back").any()
    np.testing.assert_array_equal(draw_coverage(8, 8, pos, cull="front"), want)
    np.testing.assert_array_equal(draw_coverage(8, 8, pos, cull="back", front_face="cw"), want)
    assert not draw_coverage(8, 8, pos[[0, 2, 1]], cull="front").any()


# ----------------------------------------------------------------------------------------------
# 2. Watertightness

def _fan(centre, ring):
    pts = np.vstack([centre, ring])
    n = len(ring)
    tris = np.array([(0, 1 + i, 1 + (i + 1) % n) for i in range(n)])
    return pts, tris


def _square_ring(c, r, step):
    """Points on the square of half-size r around c, every ``step`` px, in angular order."""
    ks = np.arange(-r, r, step)
    side = [(r, k) for k in ks] + [(-k, r) for k in ks] + [(-r, -k) for k in ks] + [(k, -r) for k in ks]
    return np.array(side, dtype=np.float64) + np.asarray(c)


@pytest.mark.parametrize("centre", [(16.5, 16.5), (16.0, 16.0), (13.37109375, 18.9)],
                         ids=["pixel-centre", "pixel-corner", "generic"])
def test_fan_covers_every_pixel_once(centre):
    # 16 spokes from the centre, through pixel centres (horizontal, vertical, diagonal, 2:1 ...),
    # to a ring well outside the 32x32 frame: the union is the whole frame.
    ring = _square_ring(centre, 20.0, 10.0)
    pts, tris = _fan(centre, ring)
    counts = coverage_counts(32, 32, win_to_clip(pts, 32, 32), tris)
    bad = np.argwhere(counts != 1)
    assert bad.size == 0, f"pixels not covered exactly once (row, col, count): " \
                          f"{[(r, c, int(counts[r, c])) for r, c in bad[:10]]}"


def _point_in_polygon(px, py, poly):
    """Crossing-number test and distance to the boundary, vectorised over pixel centres."""
    inside = np.zeros(px.shape, dtype=bool)
    dist = np.full(px.shape, np.inf)
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        cross = ((y0 > py) != (y1 > py)) & (px < (x1 - x0) * (py - y0) / np.where(y1 == y0, 1, y1 - y0) + x0)
        inside ^= cross
        ex, ey = x1 - x0, y1 - y0
        t = np.clip(((px - x0) * ex + (py - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        dist = np.minimum(dist, np.hypot(px - (x0 + t * ex), py - (y0 + t * ey)))
    return inside, dist


@pytest.mark.parametrize("centre", [(16.5, 16.5), (15.25, 16.0)], ids=["pixel-centre", "off-grid"])
def test_fan_inside_frame_is_watertight(centre):
    # 20-gon of radius 11, vertices rounded to pixel centres/corners: many edges through centres.
    ang = np.linspace(0.0, 2 * np.pi, 20, endpoint=False)
    ring = np.round((np.asarray(centre) + 11.0 * np.stack([np.cos(ang), np.sin(ang)], 1)) * 2) / 2
    pts, tris = _fan(centre, ring)
    counts = coverage_counts(32, 32, win_to_clip(pts, 32, 32), tris)
    assert counts.max() <= 1, f"overlap at {np.argwhere(counts > 1)[:10].tolist()}"
    yy, xx = np.mgrid[0:32, 0:32] + 0.5
    inside, dist = _point_in_polygon(xx, yy, ring)
    sure = dist > 0.01  # vertices move by at most 1/512 px when snapped
    holes = np.argwhere(sure & inside & (counts == 0))
    spill = np.argwhere(sure & ~inside & (counts > 0))
    assert holes.size == 0, f"holes inside the fan at (row, col) {holes[:10].tolist()}"
    assert spill.size == 0, f"coverage outside the fan at (row, col) {spill[:10].tolist()}"


def _grid_mesh(xs, ys):
    nx, ny = len(xs), len(ys)
    pts = np.array([(x, y) for y in ys for x in xs], dtype=np.float64)
    tris = []
    for j in range(ny - 1):
        for i in range(nx - 1):
            a, b, c, d = j * nx + i, j * nx + i + 1, (j + 1) * nx + i + 1, (j + 1) * nx + i
            tris += [(a, b, c), (a, c, d)] if (i + j) % 2 else [(a, b, d), (b, c, d)]
    return pts, np.array(tris), nx, ny


@pytest.mark.parametrize("seed", [0, 1])
def test_jittered_grid_covers_every_pixel_once(seed):
    rng = np.random.default_rng(seed)
    W = 64
    pts, tris, nx, ny = _grid_mesh(np.linspace(-6, 70, 7), np.linspace(-6, 70, 7))
    interior = np.array([0 < i % nx < nx - 1 and 0 < i // nx < ny - 1 for i in range(len(pts))])
    pts[interior] += rng.uniform(-3.0, 3.0, (interior.sum(), 2))
    on_grid = interior & (rng.random(len(pts)) < 0.5)
    pts[on_grid] = np.round(pts[on_grid] * 2) / 2  # pixel centres and corners
    w = rng.uniform(0.5, 2.0, len(pts))  # same vertices, different clip coordinates
    counts = coverage_counts(W, W, win_to_clip(pts, W, W, z=0.0, w=w), tris)
    bad = np.argwhere(counts != 1)
    assert bad.size == 0, f"{len(bad)} pixels not covered exactly once; first (row, col, count): " \
                          f"{[(r, c, int(counts[r, c])) for r, c in bad[:10]]}"


def test_guard_band_clipped_grid_covers_every_pixel_once():
    # Outer vertices at 3e6 px, far beyond the 65536 px guard band: the outer triangles are clipped
    # in x/y; the clipped fans must still tile the frame.
    xs = [-3e6, -5.25, 9.5, 20.0, 3e6]
    ys = [-2.5e6, -1.0, 11.5, 24.125, 4e6]
    pts, tris, _, _ = _grid_mesh(xs, ys)
    pos = win_to_clip(pts, 32, 32)
    fb = pr.Framebuffer(32, 32, depth=None)
    stats = pr.draw(fb, coverage_program(), {"position": pos}, tris, {"color": (1.0,) * 4}, depth_func=None)
    assert stats.clipped > 0
    counts = coverage_counts(32, 32, pos, tris)
    bad = np.argwhere(counts != 1)
    assert bad.size == 0, f"(row, col, count) {[(r, c, int(counts[r, c])) for r, c in bad[:10]]}"


def _ground_camera(W):
    proj = scene.perspective(60.0, 1.0, 0.5, 100.0)
    view = scene.look_at((0.0, 1.0, 0.0), (0.0, 0.0, -3.0))
    return proj @ view


def _ray_ground_hits(mvp, W, H):
    """World point where the ray through each pixel centre meets y = 0, and whether it is ahead."""
    inv = np.linalg.inv(mvp)
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    ndc = np.stack([xx / (W / 2) - 1, 1 - yy / (H / 2)], -1)

    def unproject(z):
        p = np.concatenate([ndc, np.full(ndc.shape[:2] + (1,), z), np.ones(ndc.shape[:2] + (1,))], -1)
        q = p @ inv.T
        return q[..., :3] / q[..., 3:]

    p0, p1 = unproject(-1.0), unproject(1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = p0[..., 1] / (p0[..., 1] - p1[..., 1])
    hit = p0 + t[..., None] * (p1 - p0)
    return hit, (t >= 0) & (t <= 1)


def test_near_plane_clipped_ground_is_watertight():
    # A ground grid around the camera: triangles behind it cross the near plane (and w = 0).
    W = 48
    mvp = _ground_camera(W)
    g = np.linspace(-40.0, 40.0, 7)
    pts2, tris, _, _ = _grid_mesh(g, g)
    world = np.stack([pts2[:, 0], np.zeros(len(pts2)), pts2[:, 1], np.ones(len(pts2))], 1)
    pos = world @ mvp.T
    fb = pr.Framebuffer(W, W, depth=None)
    stats = pr.draw(fb, coverage_program(), {"position": pos}, tris, {"color": (1.0,) * 4}, depth_func=None)
    assert stats.clipped > 0
    counts = coverage_counts(W, W, pos, tris)
    assert counts.max() <= 1, f"overlaps at {np.argwhere(counts > 1)[:10].tolist()}"
    hit, ahead = _ray_ground_hits(mvp, W, W)
    extent = np.maximum(np.abs(hit[..., 0]), np.abs(hit[..., 2]))
    sure_in = ahead & (extent < 39.0)
    sure_out = ~ahead | (extent > 41.0)
    assert sure_in.sum() > W * W // 3
    holes = np.argwhere(sure_in & (counts == 0))
    spill = np.argwhere(sure_out & (counts > 0))
    assert holes.size == 0, f"holes at (row, col) {holes[:10].tolist()}"
    assert spill.size == 0, f"coverage off the ground at (row, col) {spill[:10].tolist()}"


# ----------------------------------------------------------------------------------------------
# 3. Against llvmpipe

def _gl_coverage(W, H, pos):
    color, _ = gl_reference.render_clip_space(W, H, pos.astype(np.float32), None, depth_func=None)
    return color[..., 3] > 0


def _compare_with_gl(cases, W, H):
    """Per-triangle coverage, pyraster vs llvmpipe; a failure message that names the edge kinds."""
    kinds = Counter()
    examples = []
    for tri in cases:
        pos = win_to_clip(tri, W, H)
        assert np.array_equal(pos.astype(np.float32).astype(np.float64), pos)  # both see the same input
        ours, gl = draw_coverage(W, H, pos), _gl_coverage(W, H, pos)
        for r, c in np.argwhere(ours != gl):
            k = f"pyraster={'in' if ours[r, c] else 'out'} llvmpipe={'in' if gl[r, c] else 'out'}: " \
                + explain_pixel(pos, W, H, c, r)
            kinds[k] += 1
            if len(examples) < 5:
                examples.append(f"  window triangle {np.asarray(tri).tolist()} pixel (row {r}, col {c}): {k}")
    if kinds:
        summary = "\n".join(f"  {n:4d} x {k}" for k, n in kinds.most_common())
        pytest.fail(f"coverage differs from llvmpipe on {sum(kinds.values())} pixels of "
                    f"{len(cases)} triangles:\n{summary}\nexamples:\n" + "\n".join(examples))


@needs_gl
def test_edge_cases_match_llvmpipe():
    _compare_with_gl(list(EDGE_CASES.values()), 8, 8)


@needs_gl
def test_fill_rule_matches_llvmpipe():
    # Vertices on pixel centres/corners, inside the frame (llvmpipe clips x/y at the viewport,
    # which moves edges by a subpixel; that is tested with random scenes below).
    rng = np.random.default_rng(7)
    W = 16
    cases = [rng.integers(0, 2 * W + 1, (3, 2)) / 2 for _ in range(150)]
    cases += [np.array([[a, b], [c, b], [d, e]]) / 2 for a, b, c, d, e in rng.integers(0, 2 * W + 1, (50, 5))]
    _compare_with_gl(cases, W, W)


@needs_gl
def test_subpixel_snapping_matches_llvmpipe():
    # Vertices on the 1/512 px grid: half of them are exact ties of the 1/256 px snap. No two
    # vertices share a y, so no horizontal edges (the fill rule is tested above).
    rng = np.random.default_rng(11)
    W = 16
    cases = []
    while len(cases) < 200:
        t = rng.integers(0, 512 * W + 1, (3, 2)) / 512
        if len(set(t[:, 1])) == 3:
            cases.append(t)
    _compare_with_gl(cases, W, W)


def _id_colors(n_tris):
    ids = np.arange(1, n_tris + 1)
    rgba = np.stack([ids % 256, ids // 256, np.zeros(n_tris), np.full(n_tris, 255)], 1) / 255.0
    return np.repeat(rgba, 3, axis=0).astype(np.float32)


def _decode_ids(color):
    return color[..., 0].astype(np.int64) + 256 * color[..., 1].astype(np.int64)


def _random_scene(rng, n_tris, spread=1.1, size=0.35):
    centres = rng.uniform(-spread, spread, (n_tris, 1, 2))
    xy = centres + rng.uniform(-size, size, (n_tris, 3, 2))
    z = rng.uniform(-0.95, 0.95, (n_tris, 3, 1))
    w = rng.uniform(0.5, 2.0, (n_tris, 3, 1))
    pos = np.concatenate([xy * w, z * w, w], axis=2).reshape(-1, 4)
    return pos.astype(np.float32).astype(np.float64)  # float32-representable: identical inputs


@needs_gl
@pytest.mark.parametrize("size", [64, 256])
def test_random_scene_matches_llvmpipe(size):
    rng = np.random.default_rng(size)
    n = 200
    pos = _random_scene(rng, n)
    colors = _id_colors(n)
    fb = pr.Framebuffer(size, size, color="rgba8", depth="float32")
    pr.draw(fb, VARYING, {"position": pos, "color": colors.astype(np.float64)}, depth_func="less")
    gl_color, gl_depth = gl_reference.render_clip_space(
        size, size, pos.astype(np.float32), None, colors, depth_func="less", read_depth=True,
        clear_color=(0.0, 0.0, 0.0, 0.0), clear_depth=1.0)
    ours_id, gl_id = _decode_ids(fb.color), _decode_ids(gl_color)
    ours_cov, gl_cov = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    npix = size * size
    cov_diff = np.argwhere(ours_cov != gl_cov)
    id_diff = np.argwhere(ours_cov & gl_cov & (ours_id != gl_id))
    detail = []
    for r, c in list(cov_diff[:6]) + list(id_diff[:6]):
        tid = max(ours_id[r, c], gl_id[r, c]) - 1
        tri = pos[3 * tid:3 * tid + 3]
        detail.append(f"  (row {r}, col {c}) pyraster id {ours_id[r, c] - 1} llvmpipe id {gl_id[r, c] - 1}: "
                      f"{explain_pixel(tri, size, size, c, r)}")
    msg = (f"{len(cov_diff)} coverage and {len(id_diff)} visibility differences in {npix} pixels:\n"
           + "\n".join(detail))
    assert len(cov_diff) + len(id_diff) <= 1e-4 * npix, msg
    same = ours_cov & gl_cov & (ours_id == gl_id)
    assert same.sum() > npix // 4
    # llvmpipe sets up depth in float32 from the unsnapped window positions: measured against the
    # exact plane through those, its own error reaches ~3.5e-6 (99th percentile ~1e-6).
    err = np.abs(fb.depth.astype(np.float64) - gl_depth.astype(np.float64))[same]
    assert err.max() <= 1e-5 and np.quantile(err, 0.99) <= 2e-6, (
        f"depth differs from llvmpipe by up to {err.max():.3g} (99th percentile "
        f"{np.quantile(err, 0.99):.3g}, mean {err.mean():.3g}) on {same.sum()} pixels")


# ----------------------------------------------------------------------------------------------
# 4. Perspective-correct interpolation

def _grazing_quad(W):
    """A trapezoid on the ground y = 0 whose corners project exactly onto whole pixels (so
    snapping moves nothing), with u = 0 on the near edge and 1 on the far edge."""
    mvp = _ground_camera(W)
    corners_win = np.array([(2.0, 62.0), (62.0, 62.0), (36.0, 17.0), (28.0, 17.0)]) * (W / 64)
    inv = np.linalg.inv(mvp)
    world = []
    for x, y in corners_win:
        ndc = (x / (W / 2) - 1, 1 - y / (W / 2))
        p0 = inv @ np.array([ndc[0], ndc[1], -1.0, 1.0])
        p1 = inv @ np.array([ndc[0], ndc[1], 1.0, 1.0])
        p0, p1 = p0[:3] / p0[3], p1[:3] / p1[3]
        t = p0[1] / (p0[1] - p1[1])
        p = p0 + t * (p1 - p0)
        world.append((p[0], 0.0, p[2], 1.0))
    world = np.array(world)
    z_near, z_far = world[0, 2], world[2, 2]
    u = (world[:, 2] - z_near) / (z_far - z_near)
    pos = world @ mvp.T
    colors = np.stack([u, np.zeros(4), np.zeros(4), np.ones(4)], 1)
    tris = np.array([(0, 1, 2), (0, 2, 3)])
    return mvp, pos, colors, tris, (z_near, z_far)


def _render_u(program, W):
    mvp, pos, colors, tris, (z_near, z_far) = _grazing_quad(W)
    np.testing.assert_allclose(window_xy(pos, W, W)[:, 0] * SUBPIXEL % 1.0, 0.0, atol=1e-6)
    fb = pr.Framebuffer(W, W, color="rgba32f", depth=None)
    fb.clear(color=(-1.0, 0.0, 0.0, 0.0))
    pr.draw(fb, program, {"position": pos, "color": colors}, tris, depth_func=None)
    covered = fb.color[..., 3] > 0
    want_cov = reference_coverage(pos[tris[0]], W, W) | reference_coverage(pos[tris[1]], W, W)
    np.testing.assert_array_equal(covered, want_cov)
    hit, ahead = _ray_ground_hits(mvp, W, W)
    assert ahead[covered].all()
    u_exact = (hit[..., 2] - z_near) / (z_far - z_near)
    return np.abs(fb.color[..., 0].astype(np.float64) - u_exact)[covered], covered


def test_perspective_interpolation_matches_ray_cast():
    err, covered = _render_u(VARYING, 64)
    assert covered.sum() > 800
    assert err.max() < 1e-4, f"max |u - u_ray| = {err.max():.3g}"


def test_affine_interpolation_is_visibly_wrong():
    err, _ = _render_u(VARYING_AFFINE, 64)
    assert err.max() > 0.05, f"affine error only {err.max():.3g}: the quad is not grazing enough"
