"""Full-screen post-processing passes (``pyraster.shaders.post``) on render textures: tone mapping
a float32 target, a separable Gaussian blur (two passes), Sobel edges of the depth buffer and
SSAO from the built-in depth and normal outputs, each against numpy (or, for SSAO, against the
same shader run in Python, plus what occlusion must look like).

Compiled kernels: one full-screen program per pass (four), and the scene's uniform-colour draw.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

import pyraster as pr
from pyraster import scene
from pyraster.shaders import post, unlit

RNG = np.random.default_rng(4)


def test_tonemap_float_target():
    hdr = pr.Framebuffer(23, 17, color="rgba32f", depth=None)
    hdr.color[...] = (RNG.random(hdr.color.shape) * 8.0).astype(np.float32)  # up to 8x white
    out = pr.Framebuffer(23, 17)
    post.tonemap(hdr, out, exposure=1.5)
    c = hdr.color[..., :3].astype(np.float64) * 1.5
    want = np.rint(np.clip((c / (1 + c)) ** (1 / 2.2), 0, 1) * 255)
    diff = np.abs(out.color[..., :3].astype(int) - want.astype(int))
    assert diff.max() <= 1 and (diff == 0).mean() > 0.999, (diff.max(), (diff == 0).mean())
    assert (out.color[..., 3] == 255).all()


def _clamped_conv(img, w, axis):
    r = (len(w) - 1) // 2
    pad = [(0, 0)] * img.ndim
    pad[axis] = (r, r)
    p = np.pad(img, pad, mode="edge")
    n = img.shape[axis]
    return sum(wi * np.take(p, np.arange(i, i + n), axis=axis) for i, wi in enumerate(w))


def test_separable_gaussian_blur():
    src = pr.Framebuffer(31, 20)
    src.color[...] = RNG.integers(0, 256, src.color.shape, dtype=np.uint8)
    src.color[5:9, 10:20] = 255  # a bright bar
    out = post.gaussian_blur(src, sigma=1.5)
    w = post.gaussian_weights(1.5)
    assert len(w) == 11 and abs(w.sum() - 1) < 1e-12
    img = src.color.astype(np.float64) / 255
    want = _clamped_conv(_clamped_conv(img, w, axis=1), w, axis=0)  # rows are t, columns s
    np.testing.assert_allclose(out.color, want, atol=2e-6)


def _box_scene(w=48, h=36):
    """A cube standing on a floor, drawn with the built-in outputs depth_linear and normal."""
    proj = scene.perspective(50.0, w / h, 0.5, 20.0)
    view = scene.look_at((2.5, 2.5, 4.0), (0.0, 0.3, 0.0))
    fb = pr.Framebuffer(w, h, attachments=("depth_linear", "normal"))
    floor, cube = scene.plane(6.0), scene.cube(1.2)
    for m, model in ((floor, np.eye(4)), (cube, np.array([[1, 0, 0, 0], [0, 1, 0, 0.6], [0, 0, 1, 0],
                                                            [0, 0, 0, 1.0]]))):
        pr.draw(fb, unlit.program_uniform_color, {"position": m.positions}, m.faces,
                {"mvp": proj @ view @ model, "color": (0.8, 0.8, 0.8, 1.0)},
                outputs=("color", "depth_linear", "normal"), projection=proj)
    return fb, proj


def test_sobel_edges_of_the_depth_buffer():
    fb, _ = _box_scene()
    out = post.sobel_depth(fb, scale=10.0)
    d = fb.depth.astype(np.float64)[::-1]  # bottom-up, as t
    p = np.pad(d, 1, mode="edge")
    h, w = d.shape
    gx = np.zeros_like(d)
    gy = np.zeros_like(d)
    for j in range(3):
        for i in range(3):
            tap = p[j:j + h, i:i + w]
            gx += (i - 1) * (2 - abs(j - 1)) * tap
            gy += (j - 1) * (2 - abs(i - 1)) * tap
    want = (np.sqrt(gx * gx + gy * gy) * 10.0)[::-1]
    np.testing.assert_allclose(out.color[..., 0], want, atol=1e-6)
    assert out.color[..., 0].max() > 10 * out.color[..., 0][want < np.quantile(want, 0.5)].max()  # edges


def test_ssao_from_depth_and_normals():
    fb, proj = _box_scene()
    kernel = post.ssao_kernel(12, seed=3)
    out = post.ssao(fb, proj, radius=0.6, bias=0.02, kernel=kernel)
    ao = out.color[..., 0].astype(np.float64)
    # the same shader in Python, on every 5th pixel
    u = pr.as_uniforms({"depth": fb.texture("depth_linear", filter="nearest"),
                        "normal": fb.texture("normal", filter="nearest"), "kernel": kernel,
                        "proj_xy": (float(proj[0, 0]), float(proj[1, 1])), "radius": 0.6, "bias": 0.02})
    h, w = ao.shape
    same = []
    for y in range(0, h, 5):
        for x in range(0, w, 5):
            v = SimpleNamespace(uv=pr.vec2((x + 0.5) / w, (h - y - 0.5) / h))
            same.append(abs(post.fs_ssao(v, u)[0] - ao[y, x]) < 1e-6)
    assert np.mean(same) >= 0.99, np.mean(same)
    # open floor far from the cube is unoccluded; the floor along the cube's base is darker
    bg = ~np.isfinite(fb["depth_linear"])
    assert (ao[bg] == 1.0).all()
    floor = (fb["normal"][..., 1] > 0.5) & ~bg  # eye-space normal pointing up-ish: the floor (and the top)
    assert np.quantile(ao[floor], 0.9) > 0.95
    assert ao[~bg].min() < 0.75
