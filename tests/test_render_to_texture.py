"""Render to texture: framebuffer attachments sampled by later draws in place (no copy), with
their filters, wrap modes and mipmaps, and the feedback-loop error; ``pr.fullscreen`` covering
every pixel exactly once.

Sampling is checked against an independent numpy implementation of OpenGL's rules (texel centres
at (i + 0.5) / n, bilinear weights, wrap on texel indices, t = 0 at the attachment's last row).
Compiled kernels: two full-screen programs (a sampling copy and a uniform colour).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import pyraster as pr
from pyraster.shaders import unlit

RNG = np.random.default_rng(17)


@pr.fragment
def fs_copy(v, u):
    return pr.texture(u.src, v.uv)


# ----------------------------------------------------------------------------------------------
# numpy reference of GL's 2D sampling of an attachment (H, W[, C]), row 0 on top


def _wrap(i, n, mode):
    if mode == "repeat":
        return np.mod(i, n)
    if mode == "mirror":
        a = np.mod(i, 2 * n) - n
        return (n - 1) - np.where(a >= 0, a, -(1 + a))
    return np.clip(i, 0, n - 1)


def _rgba(arr, scale):
    a = arr if arr.ndim == 3 else arr[..., None]
    out = np.zeros(a.shape[:2] + (4,))
    out[..., 3] = 1.0
    out[..., :a.shape[2]] = a.astype(np.float64) * scale
    return out[::-1]  # rows bottom-up: row j is t = (j + 0.5) / h


def np_sample(arr, scale, s, t, filt, wrap):
    img = _rgba(arr, scale)
    h, w = img.shape[:2]
    u, v = s * w, t * h
    if filt == "nearest":
        return img[_wrap(np.floor(v).astype(int), h, wrap[1]), _wrap(np.floor(u).astype(int), w, wrap[0])]
    u, v = u - 0.5, v - 0.5
    fu, fv = np.floor(u), np.floor(v)
    a, b = (u - fu)[:, None], (v - fv)[:, None]
    i0, j0 = fu.astype(int), fv.astype(int)
    i0, i1 = _wrap(i0, w, wrap[0]), _wrap(i0 + 1, w, wrap[0])
    j0, j1 = _wrap(j0, h, wrap[1]), _wrap(j0 + 1, h, wrap[1])
    return ((1 - a) * (1 - b) * img[j0, i0] + a * (1 - b) * img[j0, i1] + (1 - a) * b * img[j1, i0]
            + a * b * img[j1, i1])


def _fb_with_data():
    fb = pr.Framebuffer(9, 6, depth="depth16", attachments={"albedo": "rgba8", "n": "rg32f", "z": "r32f",
                                                           "id": "r32i"})
    fb.color[...] = RNG.integers(0, 256, fb.color.shape, dtype=np.uint8)
    fb.depth[...] = RNG.integers(0, 65536, fb.depth.shape, dtype=np.uint16)
    fb["albedo"][...] = RNG.integers(0, 256, fb["albedo"].shape, dtype=np.uint8)
    fb["n"][...] = RNG.normal(size=fb["n"].shape).astype(np.float32)
    fb["z"][...] = RNG.random(fb["z"].shape).astype(np.float32)
    fb["id"][...] = RNG.integers(-1, 50, fb["id"].shape, dtype=np.int32)
    return fb


SCALES = {"color": 1 / 255, "albedo": 1 / 255, "depth": 1 / 65535, "n": 1.0, "z": 1.0, "id": 1.0}


def test_attachment_textures_share_memory():
    fb = _fb_with_data()
    for name in SCALES:
        rt = fb.texture(name, filter="nearest")
        assert np.shares_memory(rt.uniform[0], fb[name]), name
        assert rt.array is fb[name]
    aa = pr.Framebuffer(4, 4, samples=4, attachments=("normal",))
    assert np.shares_memory(aa.texture("normal").uniform[0], aa["normal"])  # the resolved image
    d24 = pr.Framebuffer(4, 4, depth="depth24")
    assert np.shares_memory(d24.texture("depth").uniform[0], d24.depth)


@pytest.mark.parametrize("filt,wrap", [("nearest", ("clamp", "clamp")), ("linear", ("clamp", "clamp")),
                                       ("linear", ("repeat", "mirror")), ("nearest", ("mirror", "repeat"))])
def test_sampling_matches_numpy(filt, wrap):
    fb = _fb_with_data()
    s = RNG.uniform(-1.3, 2.2, 300)
    t = RNG.uniform(-1.1, 2.4, 300)
    for name, scale in SCALES.items():
        if name == "id" and filt != "nearest":
            continue
        rt = fb.texture(name, filter=filt, wrap=wrap)
        got = np.array([pr.texture(rt, (a, b)) for a, b in zip(s, t)])
        ref = np_sample(fb[name], scale, s, t, filt, wrap)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12, err_msg=f"{name} {filt} {wrap}")


def test_mipmaps_regenerated_on_request():
    fb = pr.Framebuffer(8, 4, color="rgba32f")
    fb.color[...] = RNG.random(fb.color.shape).astype(np.float32)
    rt = fb.texture("color", filter="linear", mipmap=True)
    assert rt.levels == [(8, 4), (4, 2), (2, 1), (1, 1)]
    img = fb.color.astype(np.float64)
    lvl1 = img.reshape(2, 2, 4, 2, 4).mean(axis=(1, 3))
    # level 1 at its texel centres (nearest in effect: linear at centres reads one texel)
    for j in range(2):
        for i in range(4):
            got = pr.texture_lod(rt, ((i + 0.5) / 4, (j + 0.5) / 2), 1.0)
            np.testing.assert_allclose(got, lvl1[1 - j, i], atol=1e-6)
    top = pr.texture_lod(rt, (0.3, 0.6), 9.0)
    np.testing.assert_allclose(top, img.mean(axis=(0, 1)), atol=1e-6)
    fb.color[...] = 0.25  # drawn again: the base changes at once, the levels when regenerated
    assert pr.texture_lod(rt, (0.5, 0.5), 0.0) == (0.25,) * 4
    assert pr.texture_lod(rt, (0.3, 0.6), 9.0) != (0.25,) * 4
    rt.generate_mipmaps()
    np.testing.assert_allclose(pr.texture_lod(rt, (0.3, 0.6), 9.0), (0.25,) * 4, atol=1e-7)
    # texture_grad picks the level from derivatives: 2 texels per pixel is level 1
    np.testing.assert_allclose(pr.texture_grad(rt, (0.4, 0.3), (2 / 8, 0.0), (0.0, 2 / 4)),
                               pr.texture_lod(rt, (0.4, 0.3), 1.0), atol=1e-12)


def test_next_draw_samples_the_attachment_in_place():
    src = pr.Framebuffer(8, 6)
    src.color[...] = RNG.integers(0, 256, src.color.shape, dtype=np.uint8)
    rt = src.texture("color", filter="linear", wrap=("repeat", "clamp"))
    dst = pr.Framebuffer(13, 7, color="rgba32f", depth=None)
    pr.fullscreen(dst, fs_copy, {"src": rt})
    h, w = dst.shape
    s = (np.arange(w) + 0.5) / w
    t = (h - np.arange(h) - 0.5) / h  # row 0 of the image is the top: t near 1
    ss, tt = np.meshgrid(s, t)
    ref = np_sample(src.color, 1 / 255, ss.ravel(), tt.ravel(), "linear", ("repeat", "clamp"))
    np.testing.assert_allclose(dst.color.reshape(-1, 4), ref, atol=1e-6)
    # the python reference of the same shader agrees
    u = pr.as_uniforms({"src": rt})
    py = np.array([fs_copy(_varyings(a, b), u) for a, b in zip(ss.ravel(), tt.ravel())])
    np.testing.assert_allclose(dst.color.reshape(-1, 4), py, atol=1e-6)
    # a draw into the source changes what the same texture object shows: no copy was made
    pr.fullscreen(src, unlit.fs_uniform_color, {"color": (0.2, 0.4, 0.6, 1.0)})
    pr.fullscreen(dst, fs_copy, {"src": rt})
    want = np.broadcast_to(np.array([51, 102, 153, 255]) / 255, dst.color.shape)
    np.testing.assert_allclose(dst.color, want, atol=1e-6)


def _varyings(s, t):
    """The varyings as the shader sees them at a pixel of the full-screen pass (v.uv)."""
    return SimpleNamespace(uv=pr.vec2(s, t))


def test_feedback_loop_is_an_error():
    fb = pr.Framebuffer(8, 6, attachments={"n": "rg32f"})
    with pytest.raises(ValueError, match="feedback loop"):
        pr.fullscreen(fb, fs_copy, {"src": fb.texture("color")})
    with pytest.raises(ValueError, match="'depth'.*feedback loop"):
        pr.fullscreen(fb, fs_copy, {"src": fb.texture("depth")}, depth_func="less")
    with pytest.raises(ValueError, match="'n'"):
        pr.fullscreen(fb, unlit.fs_uniform_color, {"color": (1, 1, 1, 1), "src": fb.texture("n")},
                      outputs=("color", "n"))


def test_render_texture_bad_input():
    fb = pr.Framebuffer(4, 4, k_nearest=2)
    with pytest.raises(KeyError, match="no attachment 'nope'"):
        fb.texture("nope")
    with pytest.raises(ValueError, match="K values"):
        fb.texture("knn_id")
    with pytest.raises(ValueError, match="filter"):
        fb.texture("color", filter="cubic")
    with pytest.raises(ValueError, match="wrap"):
        fb.texture("color", wrap=("repeat",))
    with pytest.raises(ValueError, match="compare= needs the depth"):
        fb.texture("color", compare="less")
    with pytest.raises(ValueError, match="compare must be one of"):
        fb.texture("depth", compare="<=")
    ids = pr.Framebuffer(4, 4, attachments=("triangle_id",))
    with pytest.raises(ValueError, match="nearest"):
        ids.texture("triangle_id")


def test_fullscreen_covers_every_pixel_once():
    for size, kw in (((37, 23), {}), ((16, 9), {"samples": 4}), ((5, 3), {"supersample": 3})):
        fb = pr.Framebuffer(*size, color="rgba32f", depth=None, **kw).clear((0, 0, 0, 0))
        for _ in range(2):
            st = pr.fullscreen(fb, unlit.fs_uniform_color, {"color": (0.25, 0.25, 0.25, 0.25)},
                               blend="additive")
        assert st.drawn == 1
        if "samples" not in kw:
            assert st.fragments == size[0] * size[1] * (kw.get("supersample", 1) ** 2)
        np.testing.assert_array_equal(fb.color, 0.5)  # each pixel (each sample) twice 0.25
