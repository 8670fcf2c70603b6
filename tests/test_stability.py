"""Stability where methods fail: the failure modes are pinned, and so are their fixes.

- Depth precision: z-fighting between two floors 0.01 apart appears exactly where quantizing the
  exact (float64, ray-cast) depths says, for float32, 24-bit and 16-bit depth, and disappears
  with reversed-Z (``clip_depth="zero_to_one"`` + ``perspective(..., reversed_z=True)``).
- Interpolation: affine texture coordinates drift with the grazing angle, perspective-correct ones
  stay at float32 rounding.
- Geometry (no shading, bounds-checked in CI): triangles crossing the near plane or behind the eye,
  slivers thinner than a pixel, coordinates near the guard band and far beyond it, tiny and huge
  triangles: coverage stays watertight (every pixel inside a closed fan or grid is drawn exactly
  once) and depths stay finite and in [0, 1].
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import WHITE, coverage_counts, coverage_program, draw_coverage, win_to_clip

import pyraster as pr
from pyraster import scene, truth
from pyraster.stages import assembly
from pyraster.study import depth as depth_study
from pyraster.study import interpolation

# ----------------------------------------------------------------------------------------------
# Depth precision

SIZE = 48


@pytest.mark.parametrize("fmt,rev", depth_study.CONFIGS, ids=[f"{f}{'-reversed' if r else ''}"
                                                              for f, r in depth_study.CONFIGS])
@pytest.mark.parametrize("near", [1e-5, 1e-3, 0.1, 1.0])
def test_z_fighting_appears_where_quantizing_the_exact_depths_says(fmt, rev, near):
    row = depth_study.measure(near, 100.0, fmt, rev, SIZE)
    assert row["pixels"] > 0.9 * SIZE * SIZE
    # The depth interpolation rounds in float64 only: the measurement is the theory, pixel for
    # pixel but for ties the last float64 bit decides (none were seen; allow 1%).
    assert abs(row["measured"] - row["exact"]) <= 0.01, row
    # And the resolution argument (random offsets within one depth step) agrees on average.
    assert abs(row["measured"] - row["expected"]) <= 0.1, row


def test_where_each_format_fails():
    """The failure points the theory gives: with floors 0.01 apart at distance 11-24 and far 100,
    z_w = f (d - n) / (d (f - n)) moves by about 7e-5 * n between them, so 16 bits (step 1.5e-5)
    fail below n = 0.2, float32 and 24 bits (step 6e-8 near z_w = 1) below n = 1e-3."""
    frac = {(f, r, n): depth_study.measure(n, 100.0, f, r, SIZE)["measured"]
            for f, r in depth_study.CONFIGS for n in (1e-5, 1e-2, 1.0)}
    for f, r in depth_study.CONFIGS:
        assert frac[(f, r, 1.0)] == 0.0  # a near plane at 1 is safe for everything
    assert frac[("depth16", False, 1e-2)] > 0.9
    assert frac[("float32", False, 1e-2)] == 0.0 and frac[("depth24", False, 1e-2)] == 0.0
    assert frac[("float32", False, 1e-5)] > 0.9 and frac[("depth24", False, 1e-5)] > 0.9
    assert frac[("float32", True, 1e-5)] == 0.0  # reversed-Z: the fix


def test_reversed_z_keeps_float32_precise_as_near_goes_to_zero_and_far_to_infinity():
    for near in (1e-6, 1e-4):
        assert depth_study.measure(near, 1e7, "float32", True, SIZE)["measured"] == 0.0
        assert depth_study.measure(near, 1e7, "float32", False, SIZE)["measured"] > 0.5


def test_reversed_projection_maps_near_to_one_and_far_to_zero():
    n, f = 0.5, 40.0
    m = scene.perspective(60.0, 1.5, n, f, reversed_z=True)
    for d, want in ((n, 1.0), (f, 0.0), (2.0, n * (f - 2.0) / (2.0 * (f - n)))):
        clip = m @ np.array([0.3, -0.2, -d, 1.0])
        assert clip[3] == pytest.approx(d)
        assert clip[2] / clip[3] == pytest.approx(want, abs=1e-15)
        assert truth.window_depth(d, n, f, True) == pytest.approx(want, abs=1e-15)
    g = scene.perspective(60.0, 1.5, n, f)  # OpenGL's: window depth 0 at near, 1 at far
    for d in (n, 2.0, f):
        clip = g @ np.array([0.0, 0.0, -d, 1.0])
        assert 0.5 * clip[2] / clip[3] + 0.5 == pytest.approx(truth.window_depth(d, n, f), abs=1e-15)


# ----------------------------------------------------------------------------------------------
# glClipControl's depth mode, against exact math (moderngl does not expose glClipControl)

W = H = 16


def _quad(z, w=1.0):
    """A full-frame quad at clip depth z (per corner: left, right, right, left) and clip w."""
    xy = np.array([(0, 0), (W, 0), (W, H), (0, H)], dtype=np.float64)
    return win_to_clip(xy, W, H, z=np.asarray(z, dtype=np.float64) / w, w=w), np.array([[0, 1, 2], [0, 2, 3]])


@pytest.mark.parametrize("mode,want", [("negative_one_to_one", 0.5 * 0.3 + 0.5), ("zero_to_one", 0.3)])
def test_window_depth_mapping_of_each_clip_depth_mode(mode, want):
    pos, idx = _quad([0.3 * 2.0] * 4, w=2.0)  # z_ndc = 0.3 at w = 2
    fb = pr.Framebuffer(W, H)
    pr.draw(fb, coverage_program(), {"position": pos}, idx, {"color": WHITE}, depth_func="always",
            clip_depth=mode)
    assert np.all(fb.color[..., 3] == 255)
    assert np.abs(fb.depth.astype(np.float64) - want).max() <= 6e-8  # float32 storage


def test_zero_to_one_clips_at_z_zero_and_opengl_at_minus_w():
    # z_ndc from -0.5 at the left edge to +0.5 at the right: zero-to-one keeps the right half.
    pos, idx = _quad([-0.5, 0.5, 0.5, -0.5])
    for mode, cols in (("negative_one_to_one", range(W)), ("zero_to_one", range(W // 2, W))):
        fb = pr.Framebuffer(W, H)
        stats = pr.draw(fb, coverage_program(), {"position": pos}, idx, {"color": WHITE},
                        depth_func="always", clip_depth=mode)
        covered = fb.color[..., 3] > 0
        expect = np.zeros((H, W), bool)
        expect[:, list(cols)] = True
        assert np.array_equal(covered, expect), mode
        assert stats.clipped == (2 if mode == "zero_to_one" else 0)
        d = fb.depth[covered].astype(np.float64)
        assert d.min() >= 0.0 and d.max() <= 1.0


def _gl_clip_control(renderer, zero_to_one: bool) -> None:
    """glClipControl(GL_LOWER_LEFT, depth mode) on llvmpipe's context: moderngl has no wrapper,
    so the entry point comes from eglGetProcAddress (OpenGL 4.5 / ARB_clip_control)."""
    import ctypes
    import ctypes.util

    egl = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    addr = egl.eglGetProcAddress(b"glClipControl")
    if not addr or "GL_ARB_clip_control" not in renderer.ctx.extensions:
        pytest.skip("this OpenGL has no glClipControl")
    fn = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint)(addr)
    with renderer.ctx:
        fn(0x8CA1, 0x935F if zero_to_one else 0x935E)  # LOWER_LEFT, ZERO_TO_ONE / NEGATIVE_ONE_TO_ONE


@pytest.mark.parametrize("mode", ["negative_one_to_one", "zero_to_one"])
def test_clip_depth_matches_llvmpipe_glclipcontrol(mode):
    """A perspective fan crossing the near plane and the eye's plane, both clip-depth modes:
    coverage and 24-bit depth as Mesa's llvmpipe with glClipControl draws them."""
    from pyraster import gl_reference
    if not gl_reference.available():
        pytest.skip("no llvmpipe (moderngl + EGL) here")
    size = 48
    rev = mode == "zero_to_one"
    proj = scene.perspective(90.0, 1.0, 0.1, 100.0, reversed_z=rev)
    pts, idx = _eye_fan(48, -1.0, 1.0)
    pos = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ proj.T
    pos = pos.astype(np.float32).astype(np.float64)  # the numbers GL gets
    r = gl_reference.get_renderer(size, size)
    _gl_clip_control(r, rev)
    try:
        gl_color, gl_depth = gl_reference.render_clip_space(
            size, size, pos, idx, depth_func="always", clear_depth=0.0 if rev else 1.0,
            read_depth=True)
    finally:
        _gl_clip_control(r, False)  # the cached renderer is shared: leave GL's default
    fb = pr.Framebuffer(size, size, depth="depth24")
    fb.clear(depth=0.0 if rev else 1.0)
    pr.draw(fb, coverage_program(), {"position": pos}, idx, {"color": WHITE},
            depth_func="always", clip_depth=mode)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert ours.sum() > 0.3 * size * size
    assert np.mean(ours == theirs) >= 0.998  # centres within ~1/1000 px of an edge may differ
    both = ours & theirs
    d = np.abs(fb.depth_values()[both] - gl_depth[both].astype(np.float64))
    # within 3 units of 24 bits: both interpolate and scale depth in float32, rounding in their
    # own order (measured 2.2 units; with precision="float64" this test held 2 units)
    assert d.max() <= 3.0 / (2 ** 24 - 1), d.max()


def test_bad_clip_depth_is_rejected_before_drawing():
    fb = pr.Framebuffer(W, H)
    pos, idx = _quad([0.0] * 4)
    with pytest.raises(ValueError, match="clip_depth"):
        pr.draw(fb, coverage_program(), {"position": pos}, idx, {"color": WHITE}, clip_depth="0..1")
    assert np.all(fb.color == 0)


# ----------------------------------------------------------------------------------------------
# Interpolation

def test_affine_error_grows_with_angle_perspective_stays_at_rounding():
    prev = -1.0
    for a in (0, 30, 60, 80):
        aff = interpolation.measure(a, "affine", 48)
        per = interpolation.measure(a, "perspective", 48)
        assert per["max_texels"] < 1e-4, per  # float32 storage of uv < 1: 256 * 2^-24 = 1.5e-5
        if a == 0:
            assert aff["max_texels"] < 1e-4  # facing the camera w is constant: affine is exact
        else:
            assert aff["max_texels"] > max(1.0, prev), (a, aff)  # grows with the angle
        prev = aff["max_texels"]
    # Subdividing shrinks the affine error (each triangle spans less depth), but it stays.
    fine = interpolation.measure(60, "affine", 48, cells=8)
    coarse = interpolation.measure(60, "affine", 48, cells=1)
    assert 1e-3 < fine["max_texels"] < coarse["max_texels"] / 10


# ----------------------------------------------------------------------------------------------
# Geometry where methods fail: near plane, behind the eye, slivers, guard band, tiny and huge

G = 32  # framebuffer side for the coverage checks


def _fan(center, radius, count, z=0.0, w=1.0):
    """A closed fan of ``count`` triangles around ``center`` (window px), as clip coordinates."""
    ang = np.linspace(0.0, 2 * np.pi, count + 1)[:-1]
    ring = np.stack([center[0] + radius * np.cos(ang), center[1] + radius * np.sin(ang)], 1)
    pts = np.concatenate([np.asarray(center, dtype=np.float64)[None], ring])
    idx = np.array([[0, 1 + i, 1 + (i + 1) % count] for i in range(count)])
    return win_to_clip(pts, G, G, z=z, w=w), idx


def _inside_disk(center, radius, count):
    """Pixels whose centre lies strictly inside the fan's polygon (by a margin): all drawn."""
    py, px = np.mgrid[0:G, 0:G] + 0.5
    r = np.hypot(px - center[0], py - center[1])
    return r < radius * np.cos(np.pi / count) - 1e-3


def _check_watertight(pos, idx, inside):
    counts = coverage_counts(G, G, pos, idx)
    assert counts.max() <= 1, "a pixel was drawn twice"
    assert np.all(counts[inside] == 1), "a pixel inside was missed"
    return counts


def test_slivers_thinner_than_a_pixel_stay_watertight():
    center = (15.3, 16.7)
    pos, idx = _fan(center, 40.0, 720)  # 720 slivers, each 0.35 px wide at the frame's edge
    counts = _check_watertight(pos, idx, _inside_disk(center, 40.0, 720))
    assert counts.sum() == G * G  # the fan covers the whole frame


def test_tiny_triangles_far_below_a_pixel_stay_watertight():
    # A grid of 64x64 cells over 4x4 pixels: 8192 triangles of 1/32 px^2, none covering a centre
    # alone, together covering each centre exactly once.
    k = 64
    t = np.linspace(8.1, 12.1, k + 1)
    yy, xx = np.meshgrid(t, t, indexing="ij")
    pos = win_to_clip(np.stack([xx.ravel(), yy.ravel()], 1), G, G)
    idx = scene.grid_faces(k, k)
    fb = np.zeros((G, G), int)
    for lo in range(0, len(idx), 1024):  # one draw per chunk: a pixel drawn twice would show
        fb += draw_coverage(G, G, pos, idx[lo:lo + 1024]).astype(int)
    inside = np.zeros((G, G), bool)
    inside[8:12, 8:12] = True  # centres 8.5 .. 11.5 lie inside [8.1, 12.1]
    assert np.array_equal(fb > 0, inside)
    assert fb.max() == 1


@pytest.mark.parametrize("radius", [3e4, 6.5e4, 1e6, 1e9])
def test_huge_triangles_near_and_beyond_the_guard_band_stay_watertight(radius):
    center = (16.25, 15.75)
    pos, idx = _fan(center, radius, 12)
    counts = _check_watertight(pos, idx, np.ones((G, G), bool))
    assert counts.sum() == G * G
    clipped = radius * 1.0 > assembly.GUARD_BAND  # beyond the band, x/y clipping takes over
    fb = pr.Framebuffer(G, G)
    stats = pr.draw(fb, coverage_program(), {"position": pos}, idx, {"color": WHITE}, depth_func="less")
    assert (stats.clipped > 0) == clipped
    assert np.all(np.isfinite(fb.depth)) and fb.depth.min() >= 0.0 and fb.depth.max() <= 1.0


def _eye_fan(count, z_eye_center, tilt):
    """A fan in eye space on a plane through (0, 0, z_eye_center) tilted so that it crosses the
    eye's plane (z_eye = 0): some of it lies behind the eye, some in front of the near plane."""
    ang = np.linspace(0.0, 2 * np.pi, count + 1)[:-1]
    r = 3.0
    ring = np.stack([r * np.cos(ang), r * np.sin(ang), z_eye_center + tilt * r * np.sin(ang)], 1)
    pts = np.concatenate([[[0.0, 0.0, z_eye_center]], ring])
    idx = np.array([[0, 1 + i, 1 + (i + 1) % count] for i in range(count)])
    return pts, idx


@pytest.mark.parametrize("mode", ["negative_one_to_one", "zero_to_one"])
def test_triangles_crossing_the_near_plane_and_behind_the_eye_stay_watertight_and_finite(mode):
    near = 0.1
    proj = scene.perspective(90.0, 1.0, near, 100.0, reversed_z=(mode == "zero_to_one"))
    pts, idx = _eye_fan(48, -1.0, 1.0)  # z_eye from -4 to +2: crosses near, eye and behind
    pos = np.concatenate([pts, np.ones((len(pts), 1))], 1) @ proj.T
    fb = pr.Framebuffer(G, G)
    fb.clear(depth=0.0 if mode == "zero_to_one" else 1.0)
    stats = pr.draw(fb, coverage_program(), {"position": pos}, idx, {"color": WHITE},
                    depth_func="always", clip_depth=mode)
    assert stats.clipped > 0
    covered = fb.color[..., 3] > 0
    assert np.all(np.isfinite(fb.depth)) and fb.depth.min() >= 0.0 and fb.depth.max() <= 1.0
    # Watertight after clipping: no pixel twice, and exactly the pixels the ray cast sees.
    counts = np.zeros((G, G), int)
    for tri in idx:
        f = pr.Framebuffer(G, G, depth=None)
        pr.draw(f, coverage_program(), {"position": pos}, tri[None], {"color": WHITE},
                depth_func=None, clip_depth=mode)
        counts += f.color[..., 3] > 0
    assert counts.max() <= 1
    assert np.array_equal(counts > 0, covered)
    # Compare with exact geometry: pixel centres whose ray meets the fan's plane beyond near.
    n_eye = np.cross(pts[1] - pts[0], pts[13] - pts[0])
    d = truth.pixel_rays(proj, G, G)[..., 0, :]
    t = (pts[0] @ n_eye) / (d @ n_eye)
    hit = d * t[..., None]
    r_in = np.hypot(hit[..., 0], hit[..., 1]) < 3.0 * np.cos(np.pi / 48) - 0.05
    visible = (t > 0) & (-hit[..., 2] >= near * 1.01) & r_in
    assert np.all(covered[visible])


@pytest.mark.parametrize("half,z,tilt", [(1e6, -2.0, 0.0), (50.0, -0.5, 89.0), (3.0, 0.5, 70.0)],
                         ids=["huge", "grazing-through-near", "mostly-behind-the-eye"])
def test_varyings_stay_finite_and_inside_their_vertices_range_after_clipping(half, z, tilt):
    """Perspective-correct varyings divide by an interpolated 1/w: after near-plane clipping and
    on huge or grazing triangles they must still be convex combinations of the vertices' values."""
    a = np.radians(tilt)
    rect = truth.Rectangle((0.0, 0.0, z), (half, 0.0, 0.0), (0.0, half * np.cos(a), -half * np.sin(a)))
    pos, uv, faces = interpolation.grid(rect, 1)
    proj = scene.perspective(60.0, 1.0, 0.1, 1e7)
    fb = pr.Framebuffer(G, G, color="rgba32f")
    stats = pr.draw(fb, interpolation.PERSPECTIVE, {"position": pos, "uv": uv}, faces, {"mvp": proj})
    covered = fb.color[..., 3] > 0
    assert stats.clipped > 0 and covered.any()
    assert np.all(np.isfinite(fb.color))
    st = fb.color[..., :2][covered]
    assert st.min() >= -1e-6 and st.max() <= 1.0 + 1e-6
    # and where the ray cast sees the square, the values are right to float32 rounding
    hits = truth.cast([rect], np.eye(4), proj, G, G, near=0.1)
    both = covered & (hits.shape_id[..., 0] == 0)
    assert np.abs(fb.color[..., :2][both] - hits.uv[..., 0, :][both]).max() < 1e-5
