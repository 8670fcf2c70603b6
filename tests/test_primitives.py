"""OpenGL's triangle modes: ``draw(..., primitive="triangle_strip" | "triangle_fan")`` and
primitive restart (``restart_index=``), against GL's rules and llvmpipe."""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import gl_reference
from pyraster.stages.inputs import as_triangles

needs_gl = pytest.mark.skipif(
    not gl_reference.available(),
    reason="llvmpipe reference unavailable: needs moderngl and headless EGL (Mesa llvmpipe)")


@pr.vertex
def clip_vs(a, u):
    """Clip-space positions as given; the colour as the one varying."""
    return (a.position[0], a.position[1], a.position[2], a.position[3]), (a.color,)


@pr.fragment
def color_fs(v, u):
    return v[0]


PROG = pr.Program(clip_vs, color_fs)


def test_strip_triangles_alternate_their_first_two_vertices():
    # GL: triangle k is (k, k+1, k+2) for even k, (k+1, k, k+2) for odd k; last vertex provoking
    got = as_triangles("triangle_strip", None, 6)
    np.testing.assert_array_equal(got, [[0, 1, 2], [2, 1, 3], [2, 3, 4], [4, 3, 5]])
    got = as_triangles("triangle_strip", np.array([7, 3, 5, 1]), 8)
    np.testing.assert_array_equal(got, [[7, 3, 5], [5, 3, 1]])


def test_fan_triangles_share_the_first_vertex():
    got = as_triangles("triangle_fan", np.array([4, 0, 1, 2, 3]), 5)
    np.testing.assert_array_equal(got, [[4, 0, 1], [4, 1, 2], [4, 2, 3]])


def test_primitive_restart_starts_a_new_strip_fan_or_triangle():
    R = 99
    seq = np.array([0, 1, 2, 3, R, 4, 5, 6, R, R, 7, 8])
    np.testing.assert_array_equal(as_triangles("triangle_strip", seq, 9, restart_index=R),
                                  [[0, 1, 2], [2, 1, 3], [4, 5, 6]])
    np.testing.assert_array_equal(as_triangles("triangle_fan", seq, 9, restart_index=R),
                                  [[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    # triangles: an incomplete triangle before a restart is dropped, counting starts again
    np.testing.assert_array_equal(as_triangles("triangles", np.array([0, 1, R, 2, 3, 4, 5]), 6,
                                               restart_index=R), [[2, 3, 4]])
    # the restart value may be a valid vertex index too: then that vertex is never drawn
    np.testing.assert_array_equal(as_triangles("triangle_strip", np.array([0, 1, 2, 4, 1, 2, 3]), 5,
                                               restart_index=4), [[0, 1, 2], [1, 2, 3]])


def test_fewer_than_three_vertices_draw_nothing():
    for primitive in ("triangle_strip", "triangle_fan"):
        for n in (0, 1, 2):
            assert as_triangles(primitive, None, n).shape == (0, 3)
    fb = pr.Framebuffer(8, 8).clear()
    pos = np.array([[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0]])
    stats = pr.draw(fb, PROG, {"position": pos, "color": np.ones((2, 4))}, primitive="triangle_strip")
    assert stats.triangles == 0 and not fb.color.any()


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(primitive="quads"), ValueError, "primitive must be one of"),
    (dict(primitive="polygon"), ValueError, "primitive must be one of"),
    (dict(primitive="triangle_strip", indices=np.zeros((2, 3), int)), ValueError, "flat sequence"),
    (dict(primitive="triangle_strip", indices=np.array([0, 1, 7])), ValueError, r"in \[0, 4\)"),
    (dict(primitive="triangle_strip", indices=np.array([0.0, 1.0, 2.0])), TypeError, "integers"),
    (dict(primitive="triangle_strip", indices=np.array([0, 1, 2]), restart_index=-1), ValueError,
     "restart_index must lie"),
    (dict(primitive="triangle_strip", indices=np.array([0, 1, 2]), restart_index=2**32), ValueError,
     "restart_index must lie"),
    (dict(primitive="triangle_fan", indices=np.array([0, 1, 2]), restart_index=1.5), TypeError,
     "restart_index must be an integer"),
])
def test_bad_primitive_input_is_a_clear_error(kwargs, error, match):
    pos = np.array([[0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], [1.0, 1.0, 0.0, 1.0]])
    fb = pr.Framebuffer(8, 8).clear()
    indices = kwargs.pop("indices", None)
    with pytest.raises(error, match=match):
        pr.draw(fb, PROG, {"position": pos, "color": np.ones((4, 4))}, indices, **kwargs)
    assert not fb.color.any()


def _disc(n: int, radius: float = 0.9, center=(0.03, -0.02)) -> np.ndarray:
    """A fan's vertices: the centre, then n + 1 points round the circle (the last closes it)."""
    t = np.linspace(0.0, 2 * np.pi, n + 1)
    ring = np.stack([center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)], -1)
    xy = np.vstack([center, ring])
    return np.hstack([xy, np.zeros((len(xy), 1)), np.ones((len(xy), 1))])


def test_a_closed_fan_covers_every_pixel_once():
    pos = _disc(37)
    pos[-1] = pos[1]  # the same vertex closes the fan: a watertight seam
    fb = pr.Framebuffer(96, 96, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    ones = np.ones((len(pos), 4))
    stats = pr.draw(fb, PROG, {"position": pos, "color": ones}, primitive="triangle_fan", blend="additive")
    assert stats.triangles == 37
    counts = fb.color[..., 0]
    assert set(np.unique(counts)) == {0.0, 1.0}  # drawn once or not at all: no double pixel, no gap
    inside = np.hypot(*np.meshgrid((np.arange(96) + 0.5) / 48 - 1 - 0.03,
                                   1 - (np.arange(96) + 0.5) / 48 + 0.02)) < 0.85
    assert (counts[inside] == 1.0).all()


def _zigzag(n: int, rng) -> np.ndarray:
    """A strip's vertices zig-zagging left to right, jittered, its first triangle counter-clockwise;
    a stretch in the middle runs backwards, so that some triangles there are turned over."""
    x = np.linspace(-0.95, 0.95, n) + rng.uniform(-0.02, 0.02, n)
    x[n // 2:n // 2 + 4] = x[n // 2:n // 2 + 4][::-1].copy()
    y = np.where(np.arange(n) % 2 == 0, 0.6, -0.6) + rng.uniform(-0.3, 0.3, n)
    pos = np.stack([x, y, np.zeros(n), np.ones(n)], -1)
    return pos.astype(np.float32).astype(np.float64)


@needs_gl
@pytest.mark.parametrize("primitive", ["triangle_strip", "triangle_fan"])
@pytest.mark.parametrize("cull", ["none", "back", "front"])
def test_strips_and_fans_match_llvmpipe(primitive, cull):
    rng = np.random.default_rng(5)
    size = 128
    pos = _zigzag(24, rng) if primitive == "triangle_strip" else _disc(23)
    if primitive == "triangle_fan":
        pos[5:9, :2] *= -0.5  # a few triangles turned over: culled by one mode or the other
    pos = pos.astype(np.float32).astype(np.float64)
    colors = rng.uniform(0.1, 1.0, (len(pos), 4))
    colors[:, 3] = 1.0
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, primitive=primitive, cull=cull,
                    depth_func=None)
    gl_color, _ = gl_reference.render_clip_space(size, size, pos.astype(np.float32), None, colors,
                                                 depth_func=None, cull=cull, primitive=primitive)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert theirs.sum() > 100 and stats.drawn > 0
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.max() <= 1, diff.max()


@needs_gl
def test_primitive_restart_matches_llvmpipe():
    # moderngl draws with primitive restart at the largest index, 0xFFFFFFFF for 4-byte indices
    rng = np.random.default_rng(9)
    size = 96
    pos = _zigzag(30, rng)
    colors = rng.uniform(0.1, 1.0, (30, 4))
    colors[:, 3] = 1.0
    R = 0xFFFFFFFF
    idx = np.array(list(range(9)) + [R] + list(range(11, 20)) + [R, R] + list(range(21, 30)),
                   dtype=np.int64)
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, idx, primitive="triangle_strip",
                    restart_index=R, depth_func=None)
    assert stats.triangles == 7 + 7 + 7
    gl_color, _ = gl_reference.render_clip_space(size, size, pos.astype(np.float32), idx, colors,
                                                 depth_func=None, primitive="triangle_strip")
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert theirs.sum() > 300
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.max() <= 1, diff.max()


# ----------------------------------------------------------------------------------------------
# Points


def _point_centres(rng, n: int, size: int) -> np.ndarray:
    """Clip-space points at pixel centres, pixel corners, halfway and random 1/256 positions, a
    few with their centres just outside the framebuffer (clipped) and near its edges."""
    kinds = rng.integers(0, 4, n)
    px = rng.integers(-2, size + 2, (n, 2)).astype(np.float64)
    frac = np.select([kinds[:, None] == 0, kinds[:, None] == 1, kinds[:, None] == 2],
                     [np.full((n, 2), 0.5), np.zeros((n, 2)), np.full((n, 2), 0.25)],
                     rng.integers(0, 256, (n, 2)) / 256.0)
    win = px + frac
    ndc = np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1)
    z = rng.uniform(-0.9, 0.9, n)
    pos = np.hstack([ndc, z[:, None], np.ones((n, 1))])
    return pos.astype(np.float32).astype(np.float64)


@needs_gl
@pytest.mark.parametrize("point_size", [1.0, 4.0, 7.0, 2.5])
def test_points_match_llvmpipe(point_size):
    rng = np.random.default_rng(int(point_size * 10))
    size, n = 64, 120
    pos = _point_centres(rng, n, size)
    colors = rng.uniform(0.1, 1.0, (n, 4))
    colors[:, 3] = 1.0
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, primitive="points",
                    point_size=point_size, depth_func="less")
    gl_color, gl_depth = gl_reference.render_clip_space(
        size, size, pos.astype(np.float32), None, colors, depth_func="less", primitive="points",
        point_size=point_size, read_depth=True)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert theirs.sum() > n // 2 and stats.clipped > 0
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.max() <= 1, diff.max()
    # the whole square has its centre's depth (llvmpipe: float32, 24-bit buffer)
    assert np.abs(fb.depth[ours] - gl_depth[ours]).max() < 1e-6


def test_a_point_is_its_vertex_over_a_square_and_its_id_is_its_index():
    size = 32
    fb = pr.Framebuffer(size, size, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    # centres (10.5, 10.5) and (20.0, 20.0) in window pixels, plus one outside (clipped)
    win = np.array([[10.5, 10.5], [20.0, 20.0], [-5.0, 3.0]])
    ndc = np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1)
    pos = np.hstack([ndc, np.zeros((3, 1)), np.ones((3, 1))])
    colors = np.array([[0.25, 0.5, 0.75, 1.0], [1.0, 0.0, 0.5, 1.0], [1.0, 1.0, 1.0, 1.0]])
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, np.array([2, 0, 1]),
                    primitive="points", point_size=3.0, depth_func=None)
    assert (stats.triangles, stats.clipped) == (3, 1)
    drawn = fb.color[..., 3] > 0
    # size 3 at 10.5: pixel centres 9.5, 10.5, 11.5 both ways. At 20.0 the square's edges pass
    # through pixel centres: the fill rule of triangles keeps its left edge (column 18) and, in
    # the numpy image, its lower edge (row 21), as llvmpipe does.
    assert drawn.sum() == 18
    c32 = colors.astype(np.float32)
    np.testing.assert_array_equal(fb.color[9:12, 9:12], np.broadcast_to(c32[0], (3, 3, 4)))
    np.testing.assert_array_equal(fb.color[19:22, 18:21], np.broadcast_to(c32[1], (3, 3, 4)))


def test_point_ids_are_the_points_indices():
    size = 32
    fb = pr.Framebuffer(size, size, attachments=["triangle_id"]).clear()
    win = np.array([[-5.0, 3.0], [10.5, 10.5], [20.0, 20.0]])  # the first is clipped
    ndc = np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1)
    pos = np.hstack([ndc, np.zeros((3, 1)), np.ones((3, 1))])
    pr.draw(fb, PROG, {"position": pos, "color": np.ones((3, 4))}, primitive="points", point_size=3.0,
            depth_func=None, outputs=("color", "triangle_id"))
    ids = fb.target("triangle_id")
    assert set(np.unique(ids[fb.color[..., 3] > 0])) == {1, 2}
    assert ids[10, 10] == 1 and ids[20, 19] == 2


@pytest.mark.parametrize("point_size, error", [(0.0, ValueError), (-1.0, ValueError),
                                               (float("nan"), ValueError), (float("inf"), ValueError),
                                               ("3", TypeError), (True, TypeError)])
def test_bad_point_size_is_a_clear_error(point_size, error):
    fb = pr.Framebuffer(8, 8).clear()
    pos = np.array([[0.0, 0.0, 0.0, 1.0]])
    with pytest.raises(error, match="point_size"):
        pr.draw(fb, PROG, {"position": pos, "color": np.ones((1, 4))}, primitive="points",
                point_size=point_size)


def test_points_reject_what_only_triangles_have():
    fb = pr.Framebuffer(8, 8, attachments=["barycentric"]).clear()
    pos = np.array([[0.0, 0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="defined for triangles"):
        pr.draw(fb, PROG, {"position": pos, "color": np.ones((1, 4))}, primitive="points",
                outputs=("color", "barycentric"))
    with pytest.raises(ValueError, match="painter"):
        pr.draw(fb, PROG, {"position": pos, "color": np.ones((1, 4))}, primitive="points",
                painter="sort", depth_func=None)


# ----------------------------------------------------------------------------------------------
# Lines


def _segments_clip(win: np.ndarray, size: int, z=None, w=None) -> np.ndarray:
    """Clip-space positions of window-space end points ((2k, 2) pixels, y down), float32-exact."""
    ndc = np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1)
    z = np.zeros(len(win)) if z is None else z
    w = np.ones(len(win)) if w is None else w
    pos = np.hstack([ndc * w[:, None], (z * w)[:, None], w[:, None]])
    return pos.astype(np.float32).astype(np.float64)


def _against_llvmpipe(pos, width, primitive="lines", depth_func=None, size=64, indices=None):
    colors = np.random.default_rng(len(pos)).uniform(0.1, 1.0, (len(pos), 4))
    colors[:, 3] = 1.0
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, indices, primitive=primitive,
                    line_width=width, depth_func=depth_func)
    gl_color, gl_depth = gl_reference.render_clip_space(
        size, size, pos.astype(np.float32), indices, colors, depth_func=depth_func, primitive=primitive,
        line_width=width, read_depth=True)
    return fb, stats, gl_color, gl_depth


@needs_gl
@pytest.mark.parametrize("width", [1.0, 2.0, 3.0])
@pytest.mark.parametrize("primitive", ["lines", "line_strip", "line_loop"])
def test_random_lines_match_llvmpipe(primitive, width):
    # end points on a 1/16 grid plus 0, 1/2 or 1/256, some outside the framebuffer (clipped)
    rng = np.random.default_rng(int(width) * 7 + len(primitive))
    size, n = 64, 120
    win = np.round(rng.uniform(-4, size + 4, (n, 2)) * 16) / 16 + rng.choice([0, 0.5, 1 / 256], (n, 2))
    fb, stats, gl_color, _ = _against_llvmpipe(_segments_clip(win, size), width, primitive)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert theirs.sum() > 1000 and stats.drawn > 0
    # Segments leaving the framebuffer are cut at its edge, in float64 here and in float32 by
    # llvmpipe; a cut end lands within ~1e-6 px of the other's, which can move the diamond
    # rule's decision for the last pixel on the border. Nowhere else may a pixel differ.
    differ = np.argwhere(ours != theirs)
    on_border = (differ == 0) | (differ == size - 1)
    assert on_border.any(axis=1).all() and len(differ) <= 1e-3 * theirs.sum(), differ[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours & theirs]
    assert np.mean(diff <= 1) >= 0.999, diff.max()


@needs_gl
@pytest.mark.parametrize("width", [1.0, 3.0])
@pytest.mark.parametrize("start", [0.5, 0.0, 0.25])
def test_lines_in_every_octant_and_along_the_axes_match_llvmpipe(start, width):
    # 16 directions from a pixel centre, corner or quarter; lengths on a 1/4 grid
    size = 64
    a = 2 * np.pi * np.arange(16) / 16
    ends = np.round(np.stack([np.cos(a), np.sin(a)], -1) * 20 * 4) / 4
    for e in ends:  # one draw per line: each is compared on its own
        win = np.array([[32 + start, 32 + start], [32 + start + e[0], 32 + start + e[1]]])
        fb, _, gl_color, _ = _against_llvmpipe(_segments_clip(win, size), width)
        ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
        assert theirs.sum() >= 10 * width
        assert (ours != theirs).sum() == 0, (e, np.argwhere(ours != theirs)[:8])


@needs_gl
def test_lines_through_the_near_plane_match_llvmpipe():
    # one segment per 16x16 cell (no overlaps), perspective, depth tested, some crossing near
    rng = np.random.default_rng(11)
    size, cell = 128, 16
    k = (size // cell) ** 2
    corner = np.array([(i % (size // cell), i // (size // cell)) for i in range(k)], float) * cell
    win = np.stack([corner + rng.uniform(3, 13, (k, 2)), corner + rng.uniform(3, 13, (k, 2))], 1)
    win = win.reshape(-1, 2)
    w = rng.uniform(0.5, 3.0, 2 * k)
    z = rng.uniform(-1.6, 0.95, 2 * k)
    fb, stats, gl_color, gl_depth = _against_llvmpipe(_segments_clip(win, size, z, w), 1.0,
                                                      depth_func="less", size=size)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    cut = int(((z[0::2] < -1) != (z[1::2] < -1)).sum())  # segments crossing the near plane
    assert stats.clipped > 0 and cut > 10 and theirs.sum() > 200
    # The cut end is computed in float64 here, in float32 by llvmpipe: the diamond rule may
    # decide its last pixel differently, at most one pixel per cut segment.
    assert (ours != theirs).sum() <= cut, np.argwhere(ours != theirs)[:8]
    both = ours & theirs
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[both]
    assert np.mean(diff <= 1) >= 0.999, diff.max()
    assert np.abs(fb.depth[both] - gl_depth[both]).max() < 1e-5


@pytest.mark.parametrize("joins", ["random", "corners"])
def test_a_strip_has_no_gap_and_no_double_pixel_at_its_joins(joins):
    """The diamond-exit rule's point. Joins exactly at pixel centres are left out: there
    llvmpipe's float tests of the rule (its own FIXME in lp_setup_line.c) can leave a one-pixel
    gap, and this pipeline draws what llvmpipe draws (test_random_lines_match_llvmpipe)."""
    size = 96
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    r = 30 + 10 * np.sin(3 * t)
    win = np.stack([48 + r * np.cos(t), 48 + r * np.sin(t)], -1)
    if joins == "corners":
        win = np.round(win)
    pos = _segments_clip(win, size)
    fb = pr.Framebuffer(size, size, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    stats = pr.draw(fb, PROG, {"position": pos, "color": np.ones((len(pos), 4))}, primitive="line_loop",
                    blend="additive", depth_func=None)
    assert stats.triangles == 40
    counts = fb.color[..., 0]
    assert set(np.unique(counts)) <= {0.0, 1.0}  # no pixel drawn twice
    from scipy import ndimage

    labels, n = ndimage.label(counts > 0, structure=np.ones((3, 3)))
    assert n == 1, n  # one 8-connected loop: no gap


def test_segment_ids_are_the_segments_indices():
    size = 32
    win = np.array([[2.5, 4.5], [29.5, 4.5], [40.0, 40.0], [50.0, 50.0], [2.5, 20.5], [29.5, 20.5]])
    pos = _segments_clip(win, size)
    fb = pr.Framebuffer(size, size, attachments=["triangle_id"]).clear()
    stats = pr.draw(fb, PROG, {"position": pos, "color": np.ones((6, 4))}, primitive="lines",
                    depth_func=None, outputs=("color", "triangle_id"))
    assert (stats.triangles, stats.clipped) == (3, 1)
    ids = fb.target("triangle_id")
    assert (ids[4, 3:29] == 0).all() and (ids[20, 3:29] == 2).all()
    assert set(np.unique(ids)) == {-1, 0, 2}


@pytest.mark.parametrize("line_width, error", [(0.0, ValueError), (-2.0, ValueError),
                                               (float("nan"), ValueError), (float("inf"), ValueError),
                                               ("1", TypeError), (None, TypeError)])
def test_bad_line_width_is_a_clear_error(line_width, error):
    fb = pr.Framebuffer(8, 8).clear()
    pos = np.array([[0.0, 0.0, 0.0, 1.0], [0.5, 0.5, 0.0, 1.0]])
    with pytest.raises(error, match="line_width"):
        pr.draw(fb, PROG, {"position": pos, "color": np.ones((2, 4))}, primitive="lines",
                line_width=line_width)
    assert not fb.color.any()


def test_line_modes_pair_their_vertices_as_gl():
    np.testing.assert_array_equal(as_triangles("lines", None, 5), [[0, 1], [2, 3]])
    np.testing.assert_array_equal(as_triangles("line_strip", None, 4), [[0, 1], [1, 2], [2, 3]])
    np.testing.assert_array_equal(as_triangles("line_loop", None, 4), [[0, 1], [1, 2], [2, 3], [3, 0]])
    R = 9
    seq = np.array([0, 1, 2, R, 3, 4, R, 5])
    np.testing.assert_array_equal(as_triangles("line_loop", seq, 6, restart_index=R),
                                  [[0, 1], [1, 2], [2, 0], [3, 4], [4, 3]])
    np.testing.assert_array_equal(as_triangles("line_strip", seq, 6, restart_index=R),
                                  [[0, 1], [1, 2], [3, 4]])
    for mode in ("lines", "line_strip", "line_loop"):
        assert as_triangles(mode, None, 1).shape == (0, 2)


def test_point_ids_follow_the_index_list_not_the_vertices():
    # triangle_id names the entry of ``indices``: vertex 2 drawn first is point 0
    size = 32
    win = np.array([[10.5, 10.5], [20.0, 20.0], [4.5, 25.5]])
    ndc = np.stack([win[:, 0] / size * 2 - 1, 1 - win[:, 1] / size * 2], -1)
    pos = np.hstack([ndc, np.zeros((3, 1)), np.ones((3, 1))])
    fb = pr.Framebuffer(size, size, attachments=["triangle_id"]).clear()
    pr.draw(fb, PROG, {"position": pos, "color": np.ones((3, 4))}, np.array([2, 0, 1]), primitive="points",
            point_size=3.0, depth_func=None, outputs=("color", "triangle_id"))
    ids = fb.target("triangle_id")
    assert (ids[25, 4], ids[10, 10], ids[20, 19]) == (0, 1, 2)
