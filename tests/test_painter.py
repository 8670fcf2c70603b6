"""Painter's algorithm: plain depth sort, the exact occlusion-graph order, cycles and intersections.

Scenes are tiny, in window coordinates with w = 1 (``win_to_clip``), each triangle one colour.
The z-buffer image (depth test "less") is the reference for opaque scenes; for translucent ones
a per-pixel composite of the sorted fragments in float64, and llvmpipe with the same blend state
on pre-sorted input. Scenes that need splitting are drawn so that the cuts meet the triangles'
edges on the 1/256 px grid: the pieces then cover exactly the pixels of the original triangle
(see painter.py on ties and snapping).
"""
from __future__ import annotations

import numba
import numpy as np
import pytest
from conftest import win_to_clip

import pyraster as pr
from pyraster import gl_reference, scene
from pyraster.painter import CycleError


@pr.vertex
def color_vs(a, u):
    return a.position, (a.color,)  # clip-space position, RGBA colour


@pr.fragment
def color_fs(v, u):
    return v[0]


PROGRAM = pr.Program(color_vs, color_fs)
PALETTE = np.array([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [255, 255, 0, 255],
                    [0, 255, 255, 255], [255, 0, 255, 255]]) / 255.0


def scene_of(polys, depth_fns, size, alpha=1.0):
    """Convex polygons (window x, y) fanned into triangles; depth_fns give each one's window
    depth as a function of (x, y); each polygon gets its own colour. Returns attributes, indices."""
    pts, z, col, idx = [], [], [], []
    for k, (poly, f) in enumerate(zip(polys, depth_fns)):
        base = len(pts)
        for x, y in poly:
            pts.append((x, y))
            z.append(2.0 * f(x, y) - 1.0)
            col.append(np.r_[PALETTE[k % len(PALETTE), :3], alpha])
        idx += [(base, base + j, base + j + 1) for j in range(1, len(poly) - 1)]
    return ({"position": win_to_clip(pts, size, size, z=np.array(z)), "color": np.array(col)},
            np.array(idx))


def render(attrs, idx, size, **kw):
    depth = None if kw.get("depth_func", "less") is None else "float32"
    fb = pr.Framebuffer(size, size, depth=depth).clear((0.0, 0.0, 0.0, 1.0))
    stats = pr.draw(fb, PROGRAM, attrs, idx, **kw)
    return fb.color.copy(), stats


def zbuffer(attrs, idx, size):
    return render(attrs, idx, size, depth_func="less")[0]


def painter(attrs, idx, size, mode, **kw):
    return render(attrs, idx, size, depth_func=kw.pop("depth_func", None), painter=mode, **kw)


# ----------------------------------------------------------------------------------------------
# A scene where sorting by one depth per triangle is wrong and there is no cycle

S1 = 32
TILTED = [(2, 2), (30, 2), (16, 30)]  # window depth 0.9 at the top edge, 0.1 at the bottom vertex
SMALL = [(12, 20), (20, 20), (16, 28)]  # depth 0.4: behind the tilted one wherever they overlap


def _tilted_scene():
    return scene_of([TILTED, SMALL], [lambda x, y: 0.9 - 0.8 * (y - 2) / 28, lambda x, y: 0.4], S1)


def test_sort_is_wrong_exact_is_right():
    attrs, idx = _tilted_scene()
    ref = zbuffer(attrs, idx, S1)
    assert list(ref[24, 16]) == [255, 0, 0, 255]  # the tilted (red) one is in front there
    for key in ("far", "centroid"):
        # far: 0.9 vs 0.4, centroid: 0.63 vs 0.4: both keys draw the small one last, on top.
        img, _ = painter(attrs, idx, S1, "sort", painter_key=key)
        wrong = np.argwhere(np.any(img != ref, axis=2))
        assert len(wrong) > 0 and list(img[24, 16]) == [0, 255, 0, 255], key
        small = render(attrs, idx[1:], S1, depth_func=None)[0][..., 1] > 0
        assert all(small[y, x] for y, x in wrong), "only the small triangle's pixels are wrong"
    img, stats = painter(attrs, idx, S1, "exact")
    assert np.array_equal(img, ref)
    assert stats.cycles == () and stats.splits == 0 and stats.painter_edges == 1


def test_order_function():
    attrs, idx = _tilted_scene()
    o = pr.painter.order(attrs["position"], idx, S1, S1)
    assert list(o.triangles) == [1, 0] and o.edges == 1 and o.cycles == ()
    assert list(pr.painter.order(attrs["position"], idx, S1, S1, mode="sort").triangles) == [0, 1]


# ----------------------------------------------------------------------------------------------
# The classic cycle: three sticks, each over the next

S2 = 64
STICK_A = [(4, 16), (60, 16), (60, 24), (4, 24)]  # horizontal, depth falls to the right
STICK_B = [(40, 4), (48, 4), (48, 60), (40, 60)]  # vertical, depth falls downwards
STICK_C = [(12, 4), (60, 52), (52, 60), (4, 12)]  # diagonal, depth rises along it
# Over each pairwise overlap one stick is in front by at least 1/64 everywhere: A over B at
# (44, 20), B over C at (44, 44), C over A at (20, 20). Slopes of 1/256 per px put every cut
# on the 1/256 px grid.
STICK_DEPTHS = [lambda x, y: 0.203125 - (x - 32) / 256, lambda x, y: 0.171875 - (y - 32) / 256,
                lambda x, y: 0.1875 + ((x + y) / 2 - 32) / 256]


def _sticks():
    return scene_of([STICK_A, STICK_B, STICK_C], STICK_DEPTHS, S2)


def test_cycle_sort_wrong_detected_named_split():
    attrs, idx = _sticks()
    ref = zbuffer(attrs, idx, S2)
    red, green, blue = [255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]
    assert [list(ref[20, 44]), list(ref[44, 44]), list(ref[20, 20])] == [red, green, blue]
    img, stats = painter(attrs, idx, S2, "sort")
    wrong = np.any(img != ref, axis=2)
    # No order of the three is right: whichever is drawn last covers one crossing it should not.
    assert wrong.sum() > 0 and stats.cycles == ()
    assert wrong[20, 44] or wrong[44, 44] or wrong[20, 20]

    with pytest.raises(CycleError, match=r"\(0, 1, 2, 3, 4, 5\)") as e:
        painter(attrs, idx, S2, "exact", on_cycle="error")
    assert e.value.cycles == ((0, 1, 2, 3, 4, 5),)  # the two triangles of each stick

    img, stats = painter(attrs, idx, S2, "exact")
    assert stats.cycles == ((0, 1, 2, 3, 4, 5),) and stats.splits > 0
    assert stats.drawn == 6 + stats.splits
    assert np.array_equal(img, ref), np.argwhere(np.any(img != ref, axis=2))


def test_cycle_zbuffer_fallback():
    attrs, idx = _sticks()
    img, stats = painter(attrs, idx, S2, "exact", on_cycle="zbuffer", depth_func="less")
    assert stats.cycles == ((0, 1, 2, 3, 4, 5),) and stats.splits == 0
    assert np.array_equal(img, zbuffer(attrs, idx, S2))


def test_interpenetrating_detected_and_split():
    # A flat square at depth 0.5 and a rectangle whose depth rises with x crossing it at x = 32.
    flat = [(8, 8), (56, 8), (56, 40), (8, 40)]
    ramp = [(16, 24), (48, 24), (48, 56), (16, 56)]
    attrs, idx = scene_of([flat, ramp], [lambda x, y: 0.5, lambda x, y: 0.25 + (x - 16) / 64], S2)
    ref = zbuffer(attrs, idx, S2)
    assert list(ref[30, 20]) == [0, 255, 0, 255] and list(ref[30, 40]) == [255, 0, 0, 255]
    # Each square is two triangles (0, 1 and 2, 3); the line x = 32 where they cross runs
    # through the overlap of triangles 1 and 2 only (0 meets the ramp at x >= 32, 3 at x <= 32).
    with pytest.raises(CycleError) as e:
        painter(attrs, idx, S2, "exact", on_cycle="error")
    assert e.value.cycles == ((1, 2),)
    img, stats = painter(attrs, idx, S2, "exact")
    assert stats.cycles == ((1, 2),) and stats.splits > 0
    assert np.array_equal(img, ref)
    img, _ = painter(attrs, idx, S2, "sort")
    assert not np.array_equal(img, ref)  # one of the two halves of the crossing is wrong


def test_cycle_free_mesh_equals_zbuffer():
    # A torus in perspective, nothing culled: back faces behind front faces, the hole shows both.
    mesh = scene.torus(1.0, 0.4, 24, 12)
    mvp = scene.perspective(40.0, 1.0, 0.5, 10.0) @ scene.look_at((0.3, 2.2, 2.4), (0.0, 0.0, 0.0))
    pos = np.c_[mesh.positions, np.ones(len(mesh.positions))] @ mvp.T
    tri = mesh.faces
    rng = np.random.default_rng(0)
    colors = np.c_[rng.integers(0, 256, (len(tri), 3)) / 255.0, np.ones(len(tri))]
    attrs = {"position": pos[tri.reshape(-1)], "color": np.repeat(colors, 3, axis=0)}  # flat colours
    size = 64
    ref = zbuffer(attrs, None, size)
    img, stats = painter(attrs, None, size, "exact")
    assert stats.cycles == ()
    same = np.all(img == ref, axis=2)
    assert same.all(), f"{(~same).sum()} pixels differ"
    # a whole mesh is not tested pair by pair: only pairs sharing a bin with overlapping boxes
    assert stats.painter_pairs < len(tri) * (len(tri) - 1) // 2 // 4
    sort_img, _ = painter(attrs, None, size, "sort")
    print(f"torus: sort gets {np.mean(np.any(sort_img != ref, axis=2)):.2%} of pixels wrong")


def test_deterministic_whatever_the_thread_count():
    # Big enough for every parallel stage to run in parts (many busy bins, more triangles than
    # the one-thread grain) and with cycles to split: the bench's 10k small triangles.
    from pyraster.bench import small_tris

    size = 1024
    d = small_tris(size, 10_000, seed=2).draws[0]
    pos_clip = np.c_[d.attributes["position"], np.ones(len(d.attributes["position"]))]
    attrs = {"position": pos_clip, "color": np.c_[np.random.default_rng(0).uniform(
        0, 1, (len(pos_clip), 3)), np.ones(len(pos_clip))]}
    before = numba.get_num_threads()
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one thread only: nothing to compare")
    got = []
    try:
        for n in sorted({1, 2, before}):
            numba.set_num_threads(n)
            o = pr.painter.order(pos_clip, d.indices, size, size)
            got.append((tuple(o.triangles), o.cycles, o.splits, painter(attrs, d.indices, size, "exact")[0]))
    finally:
        numba.set_num_threads(before)
    assert got[0][1] and got[0][2] > 0  # cycles were found and split
    assert all(g[:3] == got[0][:3] and np.array_equal(g[3], got[0][3]) for g in got)


def _segment_distance(c, a, b):
    d = b - a
    u = np.clip(np.dot(c - a, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.linalg.norm(a + u * d - c))


def test_random_intersecting_scenes():
    # Twelve large random triangles, random depths and w: many intersections and cycles.
    size, n = 48, 12
    for seed in range(4):
        rng = np.random.default_rng(seed)
        win = rng.uniform(0, size, (3 * n, 2))
        z_ndc = rng.uniform(-0.9, 0.9, 3 * n)
        pos = win_to_clip(win, size, size, z=z_ndc, w=rng.uniform(0.5, 2.0, 3 * n))
        attrs = {"position": pos,
                 "color": np.repeat(np.c_[rng.integers(0, 256, (n, 3)) / 255.0, np.ones(n)], 3, axis=0)}
        ref = zbuffer(attrs, None, size)
        img, stats = painter(attrs, None, size, "exact", on_cycle="zbuffer", depth_func="less")
        assert np.array_equal(img, ref) and stats.cycles
        img, stats = painter(attrs, None, size, "exact")
        assert stats.splits > 0
        # Split pieces have snapped vertices, so a pixel centre that close to an original edge,
        # or to the line where two triangles' depth planes cross (the cut), may change owner.
        planes = [np.linalg.solve(np.c_[win[3 * t:3 * t + 3], np.ones(3)], z_ndc[3 * t:3 * t + 3] / 2 + 0.5)
                  for t in range(n)]
        for y, x in np.argwhere(np.any(img != ref, axis=2)):
            c = np.array([x + 0.5, y + 0.5])
            edge = min(_segment_distance(c, win[3 * t + k], win[3 * t + (k + 1) % 3])
                       for t in range(n) for k in range(3))
            cross = min(abs((planes[i] - planes[j]) @ np.r_[c, 1.0]) / np.hypot(*(planes[i] - planes[j])[:2])
                        for i in range(n) for j in range(i + 1, n))
            assert min(edge, cross) < 1 / 128, (seed, x, y, edge, cross)


def test_opaque_order_independent():
    # The z-buffer and the exact painter give the same image whatever the submission order.
    attrs, idx = _sticks()
    ref = zbuffer(attrs, idx, S2)
    perm = np.random.default_rng(1).permutation(len(idx))
    assert np.array_equal(zbuffer(attrs, idx[perm], S2), ref)
    assert np.array_equal(painter(attrs, idx[perm], S2, "exact")[0], ref)


# ----------------------------------------------------------------------------------------------
# Translucent: painter order + blending

def _translucent_scene(alpha=0.5):
    # Four tilted, overlapping, non-intersecting triangles in depth slabs, submitted near first.
    polys = [[(4, 4), (28, 6), (10, 28)], [(8, 2), (30, 20), (2, 22)], [(14, 4), (30, 30), (4, 18)],
             [(2, 10), (26, 2), (24, 30)]]
    fns = [lambda x, y, k=k: 0.2 + 0.15 * k + 0.1 * (x + y) / 64 for k in range(4)]
    return scene_of(polys, fns, S1, alpha=alpha)


def _fragments(attrs, idx, size):
    """Per triangle: coverage and window depth at every pixel (drawn alone with the z-buffer)."""
    cover, depth = [], []
    for t in idx:
        fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 1.0))
        pr.draw(fb, PROGRAM, attrs, t[None, :])
        cover.append(fb.depth < 1.0)
        depth.append(fb.depth.astype(np.float64))
    return np.array(cover), np.array(depth)


@pytest.mark.parametrize("fmt", ["rgba32f", "rgba8"])
def test_translucent_matches_reference_composite(fmt):
    attrs, idx = _translucent_scene()
    # submitted near to far: blending in submission order is wrong
    cover, depth = _fragments(attrs, idx, S1)
    col = attrs["color"][idx[:, 0]]  # each triangle's colour
    ref = np.zeros((S1, S1, 4))
    ref[..., 3] = 1.0
    q = (lambda c: np.rint(np.clip(c, 0, 1) * 255) / 255) if fmt == "rgba8" else (lambda c: c)
    ref = q(ref)
    for y in range(S1):
        for x in range(S1):
            frags = [t for t in range(len(idx)) if cover[t, y, x]]
            for t in sorted(frags, key=lambda t: -depth[t, y, x]):  # back to front, float64
                a = col[t, 3]
                px = ref[y, x]
                ref[y, x] = q(np.r_[col[t, :3] * a + px[:3] * (1 - a), a + px[3] * (1 - a)])
    fb = pr.Framebuffer(S1, S1, color=fmt, depth=None).clear((0.0, 0.0, 0.0, 1.0))
    stats = pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, blend="alpha", painter="exact")
    assert stats.cycles == () and cover.sum(axis=0).max() >= 3  # layers really overlap
    got = fb.color.astype(np.float64) / (255.0 if fmt == "rgba8" else 1.0)
    if fmt == "rgba8":
        assert np.abs(got - ref).max() <= 1 / 255 + 1e-9
    else:
        assert np.abs(got - ref).max() <= 1e-6
    # Submission order without the painter blends in the wrong order.
    fb.clear((0.0, 0.0, 0.0, 1.0))
    pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, blend="alpha")
    got = fb.color.astype(np.float64) / (255.0 if fmt == "rgba8" else 1.0)
    assert np.abs(got - ref).max() > 0.05


def test_reversed_z_painter_sorts_nearer_as_larger():
    # With depth_func="greater" (reversed-Z) nearer is larger depth: the painter must order by
    # that too, or a translucent draw with the depth test on and no depth writes blends wrongly.
    attrs, idx = _translucent_scene()
    fb = pr.Framebuffer(S1, S1, color="rgba32f").clear((0.0, 0.0, 0.0, 1.0))
    pr.draw(fb, PROGRAM, attrs, idx, depth_write=False, blend="alpha", painter="exact")
    ref = fb.color.copy()
    flipped = dict(attrs, position=attrs["position"] * np.array([1.0, 1.0, -1.0, 1.0]))
    for mode in ("exact", "sort"):
        fb.clear((0.0, 0.0, 0.0, 1.0), depth=0.0)
        pr.draw(fb, PROGRAM, flipped, idx, depth_func="greater", depth_write=False, blend="alpha",
                painter=mode)
        assert np.abs(fb.color - ref).max() <= 1e-6, mode


@pytest.mark.skipif(not gl_reference.available(), reason="llvmpipe (moderngl + EGL) not available")
def test_translucent_matches_llvmpipe_on_presorted_input():
    attrs, idx = _translucent_scene()
    fb = pr.Framebuffer(S1, S1, depth=None).clear((0.0, 0.0, 0.0, 1.0))
    pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, blend="alpha", painter="exact")
    o = pr.painter.order(attrs["position"], idx, S1, S1)
    ordered = idx[o.triangles]  # no clipping or splitting here: one entry per triangle
    gl_img, _ = gl_reference.render_clip_space(S1, S1, attrs["position"], ordered, attrs["color"],
                                               depth_func=None, blend=pr.Blend.preset("alpha"),
                                               clear_color=(0.0, 0.0, 0.0, 1.0))
    diff = np.abs(fb.color.astype(int) - gl_img.astype(int))
    print(f"painter + alpha vs llvmpipe on pre-sorted input: max {diff.max()}/255, "
          f"{np.mean(diff == 0):.2%} of channels equal")
    assert diff.max() <= 1


# ----------------------------------------------------------------------------------------------
# Validation

@pytest.mark.parametrize("kw, match", [({"painter": "bsp"}, "painter"),
                                       ({"painter_key": "near"}, "painter_key"),
                                       ({"on_cycle": "ignore"}, "on_cycle"),
                                       ({"painter": "exact", "on_cycle": "zbuffer"}, "depth_func")])
def test_bad_painter_arguments(kw, match):
    attrs, idx = _tilted_scene()
    fb = pr.Framebuffer(S1, S1, depth=None).clear((0.0, 0.0, 0.0, 1.0))
    before = fb.color.copy()
    with pytest.raises(ValueError, match=match):
        pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, **kw)
    assert np.array_equal(fb.color, before)


def test_cycle_error_leaves_framebuffer_untouched():
    attrs, idx = _sticks()
    fb = pr.Framebuffer(S2, S2, depth=None).clear((0.0, 0.0, 0.0, 1.0))
    before = fb.color.copy()
    with pytest.raises(CycleError):
        pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, painter="exact", on_cycle="error")
    assert np.array_equal(fb.color, before)


def test_readme_painter_example_runs(tmp_path):
    import re
    import subprocess
    import sys
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if 'painter="exact"' in b][0]
    (tmp_path / "example.py").write_text(block)
    out = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("((0, 1),)")  # the intersecting pair, named
    import imageio.v3 as iio

    img = iio.imread(tmp_path / "translucent.png").astype(int)
    # Where they overlap, the nearer one is blended last: blue over red left of x = 0 (the tilted
    # blue one is nearer there), red over blue right of it.
    left, right = img[128, 100], img[128, 156]
    assert left[2] > left[0] and right[0] > right[2], (left, right)


def test_blending_deterministic_whatever_the_thread_count():
    # Blending depends on the order of the fragments at a pixel: tiles keep submission order.
    size, n = 300, 200  # several 128 px tiles
    rng = np.random.default_rng(7)
    pos = win_to_clip(rng.uniform(-20, size + 20, (3 * n, 2)), size, size)
    attrs = {"position": pos, "color": np.repeat(rng.uniform(0, 1, (n, 4)), 3, axis=0)}
    before = numba.get_num_threads()
    images = []
    try:
        for k in sorted({1, before}):
            numba.set_num_threads(k)
            fb = pr.Framebuffer(size, size, depth=None).clear((0.0, 0.0, 0.0, 1.0))
            pr.draw(fb, PROGRAM, attrs, depth_func=None, blend="alpha")
            images.append(fb.color.copy())
    finally:
        numba.set_num_threads(before)
    assert all(np.array_equal(images[0], im) for im in images)


def test_clipped_triangles_are_ordered_and_named_by_user_index():
    # A floor crossing the near plane (clipped into a fan of several triangles) under a small
    # upright triangle; painter order of the clipped pieces, and the user's indices in cycles.
    mvp = scene.perspective(60.0, 1.0, 0.1, 10.0) @ scene.look_at((0.0, 0.5, 0.0), (0.0, 0.0, -2.0))
    world = np.array([[-3.0, 0.0, 1.0], [3.0, 0.0, 1.0], [0.0, 0.0, -8.0],      # floor, behind the eye too
                      [-0.5, -0.2, -2.0], [0.5, -0.2, -2.0], [0.0, 0.6, -2.0]])  # pokes through the floor
    pos = np.c_[world, np.ones(6)] @ mvp.T
    attrs = {"position": pos, "color": np.repeat(PALETTE[:2], 3, axis=0)}
    size = 32
    ref = zbuffer(attrs, None, size)
    img, stats = painter(attrs, None, size, "exact")
    assert stats.clipped == 1 and stats.cycles == ((0, 1),) and stats.splits > 0
    assert (ref[..., 0] > 0).sum() > 100 and (ref[..., 1] > 0).sum() > 20  # both in view
    assert np.array_equal(img, ref)
