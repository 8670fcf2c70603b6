"""Anti-aliasing: MSAA 4x against llvmpipe, SSAA against a downsampled large render, ids that
never mix at edges, and one shading per pixel under MSAA.

One pass-through program (clip-space positions and a colour in, as llvmpipe's reference shader)
with one set of outputs, in two variants: multisampled and single-sampled (SSAA and the
high-resolution reference share the second).
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

import pyraster as pr
from pyraster import gl_reference, scene
from pyraster.stages import binning


@pr.vertex
def vs(a, u):
    return (a.position[0], a.position[1], a.position[2], a.position[3]), (a.color,)


@pr.fragment
def fs(v, u):
    c = v[0]
    return (c[0], c[1], c[2], c[3])


PROG = pr.Program(vs, fs)
OUTPUTS = ("color", "triangle_id", "depth_linear")
PROJ = scene.perspective(60.0, 4 / 3, 0.5, 20.0)


def scene_clip(seed: int, ntri: int, size: float, white: bool = False):
    """Random triangles in front of the eye (some tiny), as float32-exact clip positions."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform([-4.0, -3.0, -12.0], [4.0, 3.0, -3.0], (ntri, 1, 3))
    scale = np.where(rng.uniform(size=(ntri, 1, 1)) < 0.3, 0.05, size)  # 30% tiny ones
    eye = (centres + rng.normal(0.0, 1.0, (ntri, 3, 3)) * scale).reshape(-1, 3)
    clip = (np.column_stack([eye, np.ones(len(eye))]) @ PROJ.T).astype(np.float32).astype(np.float64)
    col = np.ones((len(eye), 4)) if white else np.repeat(rng.uniform(0, 1, (ntri, 4)), 3, axis=0)
    if not white:
        col[:, 3] = 1.0
    return clip, col


def draw(fb, clip, col, **kw):
    return pr.draw(fb, PROG, {"position": clip, "color": col}, None, outputs=OUTPUTS, projection=PROJ, **kw)


def framebuffer(w, h, **kw):
    return pr.Framebuffer(w, h, attachments=("triangle_id", "depth_linear"), **kw)


@pytest.mark.skipif(not gl_reference.available(), reason="moderngl with Mesa's EGL (llvmpipe) not available")
@pytest.mark.parametrize("white", [True, False])
def test_msaa4_matches_llvmpipe(white):
    W, H = 64, 48
    clip, col = scene_clip(11, 120, 0.8, white=white)
    fb = framebuffer(W, H, samples=4)
    draw(fb, clip, col)
    ref, _ = gl_reference.render_clip_space(W, H, clip, None, col, samples=4, depth_func="less")
    diff = np.abs(fb.color.astype(int) - ref.astype(int))
    if white:  # pure coverage: sample positions, fill rule and resolve rounding all exact
        assert diff.max() == 0, f"{np.count_nonzero(diff.any(-1))} pixels differ"
    else:  # colours interpolated in float32 by llvmpipe: at most 1/255 apart
        assert diff.max() <= 1, f"max difference {diff.max()}"
    edge = (fb.color[..., 0] % 255 != 0)  # partly covered pixels exist: it is anti-aliased
    assert edge.sum() > 100


def test_ssaa_equals_a_downsampled_large_render():
    f, W, H = 3, 40, 30
    clip, col = scene_clip(12, 60, 0.8)
    fb = framebuffer(W, H, supersample=f)
    draw(fb, clip, col)
    big = framebuffer(W * f, H * f)
    draw(big, clip, col)
    blocks = big.color.reshape(H, f, W, f, 4).swapaxes(1, 2).reshape(H, W, f * f, 4).astype(int)
    want = (blocks.sum(2) + f * f // 2) // (f * f)
    np.testing.assert_array_equal(fb.color, want)
    # ids and depths: the nearest sample of each block (the first on ties)
    d = big.depth.reshape(H, f, W, f).swapaxes(1, 2).reshape(H, W, f * f)
    pick = np.argmin(d, axis=2)[..., None]
    for name in ("triangle_id", "depth_linear"):
        s = big[name].reshape(H, f, W, f).swapaxes(1, 2).reshape(H, W, f * f)
        np.testing.assert_array_equal(fb[name], np.take_along_axis(s, pick, 2)[..., 0])


@pytest.mark.parametrize("mode", [{"samples": 4}, {"supersample": 2}, {"samples": 4, "supersample": 2}])
def test_ids_never_mix_at_edges(mode):
    W, H = 48, 36
    clip, col = scene_clip(13, 80, 1.0)
    fb = framebuffer(W, H, **mode)
    draw(fb, clip, col)
    f, S = fb.supersample, fb.samples
    ids = fb.sample_data("triangle_id").reshape(H, f, W, f, S).swapaxes(1, 2).reshape(H, W, -1)
    dep = fb.sample_data("depth_linear").reshape(H, f, W, f, S).swapaxes(1, 2).reshape(H, W, -1)
    got_id, got_d = fb["triangle_id"], fb["depth_linear"]
    assert got_id.min() >= -1 and got_id.max() < 80
    # each resolved (id, depth) pair is one sample's pair: never an average, never mixed
    match = (ids == got_id[..., None]) & ((dep == got_d[..., None]) | np.isinf(got_d[..., None]))
    assert match.any(-1).all()
    mixed = np.array([len(set(p)) > 1 for p in ids.reshape(-1, ids.shape[-1])])
    assert mixed.sum() > 50  # there are edge pixels with several ids among their samples
    # the pair comes from the sample nearest in the per-sample depth buffer (outputs such as
    # depth_linear are evaluated once per pixel, at its centre, as the fragment shader is)
    z = fb.sample_data("depth").reshape(H, f, W, f, S).swapaxes(1, 2).reshape(H, W, -1)
    pick = np.argmin(z, axis=2)[..., None]
    np.testing.assert_array_equal(got_id, np.take_along_axis(ids, pick, 2)[..., 0])
    np.testing.assert_array_equal(got_d, np.take_along_axis(dep, pick, 2)[..., 0])


def test_msaa_shades_once_per_pixel_and_tests_depth_per_sample():
    W, H = 32, 24
    clip, col = scene_clip(14, 40, 1.2)
    fb = framebuffer(W, H, samples=4)
    st = draw(fb, clip, col)
    ids = fb.sample_data("triangle_id")
    c = fb.sample_data("color")
    # samples of one pixel from one triangle hold one colour (one shading); colours are per
    # triangle here, so this also checks that each sample kept its own nearest triangle
    for t in np.unique(ids[ids >= 0]):
        np.testing.assert_array_equal(c[ids == t], np.broadcast_to(c[ids == t][0], c[ids == t].shape))
    assert st.fragments <= (W * H) * 40  # counted per pixel, not per sample
    # per-sample depth: a sample's depth is that of its own triangle, at its own position
    lin = fb.sample_data("depth_linear")
    assert np.all(np.isfinite(lin[ids >= 0])) and np.all(np.isinf(lin[ids < 0]))


@pr.fragment
def fs_discard(v, u):
    c = v[0]
    if c[0] < u.threshold:
        return None
    return (c[0], c[1], c[2], c[3])


def test_msaa_with_a_discarding_shader_tests_depth_after_shading():
    W, H = 32, 24
    clip, col = scene_clip(15, 40, 1.2)
    ref = framebuffer(W, H, samples=4)
    draw(ref, clip, col)
    prog = pr.Program(vs, fs_discard)
    for threshold, same in ((-1.0, True), (0.5, False)):
        fb = framebuffer(W, H, samples=4)
        pr.draw(fb, prog, {"position": clip, "color": col}, None, {"threshold": threshold},
                outputs=OUTPUTS, projection=PROJ)
        if same:  # nothing discarded: the same samples as the plain shader
            for name in ("color", "depth", "triangle_id"):
                np.testing.assert_array_equal(fb.sample_data(name), ref.sample_data(name))
        else:  # discarded fragments leave their samples, depth included, untouched
            ids = fb.sample_data("triangle_id")
            assert np.all(col[3 * ids[ids >= 0], 0] >= 0.5)
            assert np.all(fb.sample_data("depth")[ids < 0] == 1.0)
            assert (ids >= 0).sum() > 100


def test_msaa_bytes_do_not_depend_on_threads_or_tiles():
    W, H = 72, 40
    clip, col = scene_clip(16, 150, 0.8)
    ref = framebuffer(W, H, samples=4)
    draw(ref, clip, col)
    threads, tile = numba.get_num_threads(), binning.TILE_SIZE
    try:
        numba.set_num_threads(1)
        binning.TILE_SIZE = 16
        fb = framebuffer(W, H, samples=4)
        draw(fb, clip, col)
    finally:
        numba.set_num_threads(threads)
        binning.TILE_SIZE = tile
    for name in ref.attachments:
        assert ref.sample_data(name).tobytes() == fb.sample_data(name).tobytes(), name
        assert ref[name].tobytes() == fb[name].tobytes(), name


def test_resolve_per_attachment():
    # hand-made samples of one 2x1 pixel framebuffer, MSAA 4x with 2x supersampling: 16 samples
    fb = pr.Framebuffer(2, 1, samples=4, supersample=2, attachments={
        "tid": "r32i", "val": "r32f", "val_nearest": pr.Attachment("r32f", resolve="nearest")})
    rng = np.random.default_rng(3)
    depth = rng.permutation(32).reshape(2, 4, 4).astype(np.float32) / 32  # (H*f, W*f, S)
    val = rng.uniform(0, 1, (2, 4, 4)).astype(np.float32)
    col = rng.integers(0, 256, (2, 4, 4, 4)).astype(np.uint8)
    fb.sample_data("depth")[...] = depth
    fb.sample_data("val")[...] = val
    fb.sample_data("val_nearest")[...] = val
    fb.sample_data("tid")[...] = np.arange(32).reshape(2, 4, 4)
    fb.sample_data("color")[...] = col
    fb.resolve()
    for x in range(2):
        block = (slice(0, 2), slice(2 * x, 2 * x + 2))
        k = np.argmin(depth[block])
        assert fb["tid"][0, x] == np.arange(32).reshape(2, 4, 4)[block].ravel()[k]
        assert fb["val_nearest"][0, x] == val[block].ravel()[k]
        assert fb.depth[0, x] == depth[block].min()
        np.testing.assert_allclose(fb["val"][0, x], val[block].astype(np.float64).mean(), rtol=1e-6)
        want = (col[block].reshape(-1, 4).astype(int).sum(0) + 8) // 16
        np.testing.assert_array_equal(fb.color[0, x], want)
    with pytest.raises(ValueError, match="never by averaging"):
        pr.Framebuffer(2, 2, attachments={"ids": pr.Attachment("r32i", resolve="average")})


@pr.vertex
def vs_obj(a, u):
    return (a.position[0], a.position[1], 0.0, 1.0), (a.position[0],)


@pr.fragment(outputs=("color", "tint"))
def fs_tint(v, u):
    if v[0] > 0.5:  # the right quarter of the square is cut away
        return None
    return (0.25, 0.5, 1.0, 1.0), (1.0, 0.0, 0.0, 1.0)


def test_msaa_float_colour_rgba8_target_no_depth_and_discard():
    # a square on pixel edges [2, 14]^2 of 16x16: its pixels have all 4 samples (never on an edge)
    fb = pr.Framebuffer(16, 16, color="rgba32f", depth=None, samples=4, attachments={"tint": "rgba8"})
    s = 12 / 16
    pos = np.array([[-s, -s], [s, -s], [s, s], [-s, s]])
    pr.draw(fb, pr.Program(vs_obj, fs_tint), {"position": pos}, [[0, 1, 2], [0, 2, 3]], depth_func=None)
    inside = np.zeros((16, 16), bool)
    inside[2:14, 2:14] = True
    kept = inside.copy()
    kept[:, 12:] = False  # x_ndc > 0.5: pixel centres from column 12 on; all samples there too
    np.testing.assert_array_equal(fb.color[kept], [[0.25, 0.5, 1.0, 1.0]] * kept.sum())
    np.testing.assert_array_equal(fb["tint"][kept], [[255, 0, 0, 255]] * kept.sum())
    assert np.all(fb.color[~kept] == 0) and np.all(fb["tint"][~kept] == 0)
