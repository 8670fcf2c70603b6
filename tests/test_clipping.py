"""Clipping: near/far planes, geometry behind the eye, the guard band, watertight clipped edges.

Expectations are analytic: each pixel centre is back-projected along its eye ray onto the
triangle's plane (``_expected``), which gives coverage, perspective-correct colour and window
depth without using any pyraster code. Pixels whose centre lies within ``_DELTA`` px of a
triangle edge (where snapping to 1/256 px may legitimately decide) are left out of exact
comparisons, and their number is bounded.

One program (one compiled variant) serves the whole file: world positions times a 4x4 uniform.
"""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import scene


@pr.vertex
def vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


PROG = pr.Program(vs, fs)
W, H = 48, 32
ASPECT = W / H
_DELTA = 0.02  # px


def _draw(fb, positions, colors, proj, indices=None, **state):
    return pr.draw(fb, PROG, {"position": np.asarray(positions, float), "color": np.asarray(colors, float)},
                   indices, {"mvp": proj}, **state)


def _fresh(w=W, h=H):
    return pr.Framebuffer(w, h).clear((0.0, 0.0, 0.0, 0.0), 1.0)


def _rays(w, h, fovy, aspect, dx=0.0, dy=0.0):
    """Eye-space ray directions (z = -1) through pixel centres shifted by (dx, dy) px."""
    f = 1.0 / np.tan(np.radians(fovy) / 2.0)
    py, px = np.mgrid[0:h, 0:w].astype(float)
    xn = 2.0 * (px + 0.5 + dx) / w - 1.0
    yn = 1.0 - 2.0 * (py + 0.5 + dy) / h
    return np.stack([xn * aspect / f, yn / f, -np.ones_like(xn)], -1)


def _hit(tri, rays, near, far):
    """Per ray: inside the triangle and between the clip planes; eye distance d; barycentrics."""
    p0, p1, p2 = (np.asarray(p, float) for p in tri)
    n = np.cross(p1 - p0, p2 - p0)
    denom = rays @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (p0 @ n) / denom  # the ray point t * r has eye distance d = t (r_z = -1)
    q = t[..., None] * rays
    a_tot = n @ n
    b0 = np.cross(p1 - q, p2 - q) @ n / a_tot
    b1 = np.cross(p2 - q, p0 - q) @ n / a_tot
    b2 = 1.0 - b0 - b1
    inside = (t >= near) & (t <= far) & (b0 >= 0) & (b1 >= 0) & (b2 >= 0) & np.isfinite(t)
    return inside, t, np.stack([b0, b1, b2], -1)


def _expected(tris, colors, fovy, near, far, w=W, h=H):
    """Coverage (H, W) bool, robust (H, W) bool, rgb8 (H, W, 3) and window depth of the union."""
    rays = _rays(w, h, fovy, w / h)
    mask = np.zeros((h, w), bool)
    robust = np.ones((h, w), bool)
    rgb = np.zeros((h, w, 3))
    depth = np.ones((h, w))
    for tri, col in zip(tris, colors):
        inside, d, bary = _hit(tri, rays, near, far)
        for dx in (-_DELTA, _DELTA):
            for dy in (-_DELTA, _DELTA):
                robust &= _hit(tri, _rays(w, h, fovy, w / h, dx, dy), near, far)[0] == inside
        c = bary @ np.asarray(col, float)
        rgb[inside] = c[inside]
        zn = (far + near) / (far - near) - 2.0 * far * near / ((far - near) * d)
        depth[inside] = zn[inside] * 0.5 + 0.5
        mask |= inside
    rgb8 = np.rint(np.clip(rgb, 0.0, 1.0) * 255.0)
    return mask, robust, rgb8, depth


def _covered(fb):
    return fb.color[..., 3] != 0


def _world_color(p):
    """A colour linear in world position (so perspective-correct interpolation reproduces it)."""
    p = np.asarray(p, float)
    return np.stack([0.5 + p[:, 0] / 8.0, -p[:, 2] / 4.0, np.full(len(p), 0.25)], 1)


# ----------------------------------------------------------------------------------------------
# A floor passing under the eye, from behind it to distance 4: rows are known exactly.

FLOOR_H = 0.25  # floor at y = -0.25; fovy 90 => f = 1, so a floor point at distance d is at y_ndc = -0.25 / d
FLOOR = np.array([[-1000.0, -FLOOR_H, 5.0], [1000.0, -FLOOR_H, 5.0],
                  [1000.0, -FLOOR_H, -4.0], [-1000.0, -FLOOR_H, -4.0]])  # z = +5 is behind the eye
FLOOR_IDX = np.array([[0, 1, 2], [0, 2, 3]])


@pytest.mark.parametrize("near, far, rows", [
    # y_win = (1 - y_ndc) * 16: the far edge (d = 4) is at y_win = 17; near 0.5 cuts at y_win = 24,
    # far 2 cuts at y_win = 18. Pixel edges, so no centre is ambiguous.
    (0.01, 100.0, range(17, 32)),
    (0.5, 100.0, range(17, 24)),
    (0.01, 2.0, range(18, 32)),
    (0.5, 2.0, range(18, 24)),
])
def test_floor_crossing_near_plane_covers_exactly_the_rows_below_the_horizon(near, far, rows):
    proj = scene.perspective(90.0, ASPECT, near, far)
    fb = _fresh()
    stats = _draw(fb, FLOOR, _world_color(FLOOR), proj, FLOOR_IDX)
    want = np.zeros((H, W), bool)
    want[list(rows), :] = True
    got = _covered(fb)
    assert np.array_equal(got, want), f"rows drawn: {sorted(set(np.nonzero(got)[0]))}"
    assert stats.clipped == 2 and stats.outside == 0 and stats.nonfinite == 0
    assert stats.fragments == want.sum()

    tris = [FLOOR[i] for i in FLOOR_IDX]
    mask, robust, rgb8, depth = _expected(tris, [_world_color(t) for t in tris], 90.0, near, far)
    assert robust.all() and np.array_equal(mask, want)
    err = np.abs(fb.color[..., :3].astype(int) - rgb8)[want]
    assert err.max() <= 2, f"colour off by up to {err.max()} LSB"
    assert np.abs(fb.depth_values() - depth)[want].max() < 2e-6
    assert np.all(fb.depth[~want] == 1.0) and np.all(fb.color[~want] == 0)


def test_geometry_entirely_behind_the_eye_draws_nothing():
    proj = scene.perspective(60.0, ASPECT, 0.1, 100.0)
    # Mirror images of on-screen triangles: a naive divide by w < 0 would put them on screen.
    tris = np.array([[[-1.0, -1.0, 2.0], [1.0, -1.0, 2.0], [0.0, 1.0, 2.0]],
                     [[-5.0, -5.0, 3.0], [5.0, -5.0, 3.0], [0.0, 5.0, 0.05]],  # all behind near (0.1)
                     [[-1.0, 1.0, 0.01], [1.0, 1.0, 0.01], [0.0, -1.0, 0.01]]]).reshape(-1, 3)
    fb = _fresh()
    stats = _draw(fb, tris, np.ones((9, 3)), proj)
    assert stats.triangles == 3 and stats.drawn == 0 and stats.fragments == 0
    assert stats.outside + stats.clipped == 3 and stats.nonfinite == 0
    assert not _covered(fb).any() and np.all(fb.depth == 1.0)


def test_geometry_between_eye_and_near_plane_draws_nothing():
    proj = scene.perspective(60.0, ASPECT, 1.0, 100.0)
    # in front of the eye, before the near plane
    tri = np.array([[-0.2, -0.2, -0.5], [0.2, -0.2, -0.5], [0.0, 0.2, -0.5]])
    fb = _fresh()
    stats = _draw(fb, tri, np.ones((3, 3)), proj)
    assert stats.fragments == 0 and stats.drawn == 0 and stats.outside + stats.clipped == 1
    assert not _covered(fb).any()


def test_geometry_beyond_far_plane_draws_nothing():
    proj = scene.perspective(60.0, ASPECT, 1.0, 10.0)
    tri = np.array([[-5.0, -5.0, -11.0], [5.0, -5.0, -11.0], [0.0, 5.0, -20.0]])
    fb = _fresh()
    stats = _draw(fb, tri, np.ones((3, 3)), proj)
    assert stats.fragments == 0 and stats.drawn == 0 and stats.outside == 1
    assert not _covered(fb).any()


# Triangles with one or two vertices behind the eye, in general position.
_CASES = {
    "floor, one behind": ([-1.0, -0.5, -3.0], [1.5, -0.5, -3.5], [0.2, -0.5, 2.0]),
    "floor, two behind": ([-1.2, -0.4, -2.5], [1.5, -0.4, 1.0], [-0.3, -0.4, 3.0]),
    "tilted, one behind": ([-2.0, -1.0, -4.0], [2.5, -0.5, -3.0], [0.5, 1.5, 1.5]),
    "tilted, two behind": ([-0.7, 0.8, -3.0], [3.0, -2.0, 2.0], [-2.0, -1.5, 0.5]),
    "ceiling, crosses near and far": ([-3.0, 0.3, 1.0], [2.0, 0.3, 1.0], [0.0, 0.3, -30.0]),
}


@pytest.mark.parametrize("name", list(_CASES))
def test_triangle_partly_behind_the_eye_is_clipped_not_dropped_nor_mirrored(name):
    tri = np.array(_CASES[name])
    near, far, fovy = 0.2, 12.0, 70.0
    proj = scene.perspective(fovy, ASPECT, near, far)
    fb = _fresh()
    stats = _draw(fb, tri, _world_color(tri), proj)
    mask, robust, rgb8, depth = _expected([tri], [_world_color(tri)], fovy, near, far)
    got = _covered(fb)
    assert stats.clipped == 1 and stats.drawn >= 1
    assert mask.sum() > 20, "test geometry should cover a good part of the frame"
    assert (~robust).sum() < 0.1 * W * H
    bad = (got != mask) & robust
    assert not bad.any(), f"{bad.sum()} pixels differ from the analytic coverage, e.g. {np.argwhere(bad)[:5]}"
    both = got & mask & robust
    err = np.abs(fb.color[..., :3].astype(int) - rgb8)[both]
    assert err.max() <= 2, f"colour off by up to {err.max()} LSB"
    # Window z is interpolated across the snapped (1/256 px) vertices; near the near plane it is
    # steep, so allow for the snapping of the clipped vertices.
    assert np.abs(fb.depth_values() - depth)[both].max() < 1e-4
    assert stats.fragments == got.sum()


# ----------------------------------------------------------------------------------------------
# Huge triangles: clip coordinates far beyond the guard band (65536 px) must be clipped, and the
# result must still cover every pixel with the right interpolated colour.

@pytest.mark.parametrize("X", [1e3, 1e6, 1e9, 1e12])
@pytest.mark.parametrize("shape", ["right", "thin"])
def test_huge_triangle_covers_the_frame_with_exact_colours(X, shape):
    w, h = 16, 12
    if shape == "right":
        xy = np.array([[-X, -X], [3.0 * X, -X], [-X, 3.0 * X]])
    else:  # a long sliver whose only on-screen part is near its middle
        xy = np.array([[-X, -1.5], [X, -1.5], [0.0, 2.0 * X]])
    pos = np.column_stack([xy, np.zeros(3)])  # identity mvp: w = 1, z = 0
    col = np.column_stack([0.5 + 0.4 * xy[:, 0], 0.5 + 0.4 * xy[:, 1], np.full(3, 0.75)])
    fb = _fresh(w, h)
    stats = _draw(fb, pos, col, np.eye(4))
    assert stats.fragments == w * h and _covered(fb).all()
    assert stats.clipped == (1 if X * w / 2 > 65536 else 0)
    py, px = np.mgrid[0:h, 0:w]
    xn = (px + 0.5) * 2.0 / w - 1.0
    yn = 1.0 - (py + 0.5) * 2.0 / h
    want = np.rint(np.stack([0.5 + 0.4 * xn, 0.5 + 0.4 * yn, np.full_like(xn, 0.75)], -1) * 255.0)
    err = np.abs(fb.color[..., :3].astype(int) - want)
    assert err.max() <= 1, f"colour off by up to {err.max()} LSB"
    assert np.all(fb.depth == np.float32(0.5))


# ----------------------------------------------------------------------------------------------
# Watertightness after clipping: triangles sharing edges that cross the near plane.

def _fan(seed):
    """A planar fan of triangles around a hub behind the eye, opening forwards: every triangle
    has the hub behind the eye and its two rim vertices in front, so all its edges from the hub
    cross the near plane and are shared with a neighbour."""
    rng = np.random.default_rng(seed)
    k = 7
    ang = np.radians(np.sort(rng.uniform(25.0, 155.0, k + 1)))
    r = rng.uniform(3.0, 8.0, k + 1)
    e1 = np.array([1.0, 0.1, 0.05])
    e1 /= np.linalg.norm(e1)
    e2 = np.array([0.05, 0.15, -1.0])  # forwards and slightly up
    e2 -= (e2 @ e1) * e1
    e2 /= np.linalg.norm(e2)
    hub = np.array([0.1, -0.6, 1.0])
    rim = hub + (r * np.cos(ang))[:, None] * e1 + (r * np.sin(ang))[:, None] * e2
    verts = np.vstack([hub, rim])
    idx = np.array([[0, 1 + i, 2 + i] for i in range(k)])
    return verts, idx


@pytest.mark.parametrize("seed", range(4))
def test_shared_edges_crossing_the_near_plane_are_watertight(seed):
    verts, idx = _fan(seed)
    near, far, fovy = 0.3, 50.0, 80.0
    proj = scene.perspective(fovy, ASPECT, near, far)
    col = np.tile([[1.0, 1.0, 1.0]], (len(verts), 1))
    count = np.zeros((H, W), int)
    clipped = 0
    for tri in idx:
        fb = _fresh()
        s = _draw(fb, verts, col, proj, tri[None])
        clipped += s.clipped
        assert s.fragments == _covered(fb).sum()
        count += _covered(fb)
    assert clipped == len(idx), "every triangle of the fan crosses the near plane"
    assert count.max() <= 1, f"{(count > 1).sum()} pixels drawn twice"
    mask, robust, _, _ = _expected([verts[t] for t in idx], [col[:3]] * len(idx), fovy, near, far)
    # The union is a convex polygon seen from inside its plane's half space: no edge of the fan is
    # a silhouette, so only pixels near the outer rim (or the near-plane cut) may be ambiguous.
    assert mask.sum() > 50
    bad = (count.astype(bool) != mask) & robust
    assert not bad.any(), f"{bad.sum()} pixels differ from the union, e.g. {np.argwhere(bad)[:5]}"
    # All at once gives the same coverage.
    fb = _fresh()
    s = _draw(fb, verts, col, proj, idx, depth_func="less")
    assert np.array_equal(_covered(fb), count.astype(bool)) and s.fragments == count.sum()


@pytest.mark.parametrize("split", [0, 1])
def test_quad_split_along_an_edge_crossing_the_near_plane_is_watertight(split):
    # A slanted quad from behind the eye to the distance; the diagonal crosses the near plane.
    quad = np.array([[-0.9, -0.35, 1.0], [1.3, -0.2, 0.7], [0.8, 0.4, -6.0], [-1.1, 0.1, -5.0]])
    idx = np.array([[0, 1, 2], [0, 2, 3]]) if split == 0 else np.array([[1, 2, 3], [1, 3, 0]])
    near, far, fovy = 0.25, 20.0, 75.0
    proj = scene.perspective(fovy, ASPECT, near, far)
    col = np.ones((4, 3))
    count = np.zeros((H, W), int)
    for tri in idx:
        fb = _fresh()
        _draw(fb, quad, col, proj, tri[None])
        count += _covered(fb)
    assert count.max() <= 1
    mask, robust, _, _ = _expected([quad[t] for t in idx], [col[:3]] * 2, fovy, near, far)
    assert mask.sum() > 50
    assert not ((count.astype(bool) != mask) & robust).any()
