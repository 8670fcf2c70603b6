"""pyraster.truth against values worked out by hand: ray casts of spheres and rectangles, the
lighting formula, supersampled coverage, error measures and depth quantization; and the
rasterizer converging to the ray-cast sphere as the mesh is refined."""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import lighting, scene, truth
from pyraster.shaders import phong


def test_centre_ray_hits_sphere_at_its_front():
    proj = scene.perspective(60.0, 1.0, 0.1, 100.0)
    hits = truth.cast([truth.Sphere((0.0, 0.0, -5.0), 1.0)], np.eye(4), proj, 3, 3)
    assert hits.shape_id[1, 1, 0] == 0
    assert hits.distance[1, 1, 0] == pytest.approx(4.0, abs=1e-12)
    assert np.allclose(hits.normal[1, 1, 0], (0.0, 0.0, 1.0), atol=1e-12)
    assert hits.shape_id[0, 0, 0] == -1 and np.isinf(hits.distance[0, 0, 0])


def test_rays_pass_through_pixel_centres():
    proj = scene.perspective(50.0, 2.0, 0.5, 50.0)
    W, H = 8, 4
    d = truth.pixel_rays(proj, W, H)[..., 0, :]
    clip = np.concatenate([d * 3.0, np.ones(d.shape[:-1] + (1,))], -1) @ proj.T  # any point on the ray
    x = (clip[..., 0] / clip[..., 3] + 1) * W / 2
    y = (1 - clip[..., 1] / clip[..., 3]) * H / 2
    px, py = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    assert np.allclose(x, px, atol=1e-12) and np.allclose(y, py, atol=1e-12)
    # the same rays for a reversed-Z projection of the same frustum
    drev = truth.pixel_rays(scene.perspective(50.0, 2.0, 0.5, 50.0, reversed_z=True), W, H)[..., 0, :]
    u = d / np.linalg.norm(d, axis=-1, keepdims=True)
    urev = drev / np.linalg.norm(drev, axis=-1, keepdims=True)
    assert np.allclose(u, urev, atol=1e-12)


def test_rectangle_texture_coordinates_and_nearer_shape_wins():
    proj = scene.perspective(90.0, 1.0, 0.1, 10.0)
    back = truth.Rectangle((0.0, 0.0, -2.0), (2.0, 0.0, 0.0), (0.0, 2.0, 0.0), uv_repeat=(2.0, 1.0))
    front = truth.Sphere((0.0, 0.0, -1.5), 0.2)
    hits = truth.cast([back, front], np.eye(4), proj, 16, 16)
    # fovy 90 at distance 2: the frame spans x, y in [-2, 2] = the rectangle; s = (x/2 + 1)/2 * 2
    px = (np.arange(16) + 0.5) / 16
    assert np.allclose(hits.uv[0, :, 0, 0], px * 2.0, atol=1e-12)
    assert np.allclose(hits.uv[:, 0, 0, 1], 1.0 - px, atol=1e-12)  # row 0 on top: t near 1
    assert hits.shape_id[8, 8, 0] == 1 and hits.shape_id[0, 0, 0] == 0
    assert np.all(np.isnan(hits.uv[hits.shape_id == 1]))


def test_shade_is_the_blinn_phong_formula():
    u = lighting.uniforms(np.eye(4), np.eye(4), np.eye(4), [lighting.directional((0.0, 0.0, 1.0))],
                          lighting.Material(color=(0.5, 0.4, 0.2), ka=0.1, kd=0.6, ks=0.3, shininess=8.0))
    p = np.array([[0.0, 0.0, -2.0]])
    n = np.array([[0.0, 0.0, 1.0]])
    # facing the light and the viewer: ka*base + kd*base + ks (n.h = 1)
    want = [[0.5 * 0.7 + 0.3, 0.4 * 0.7 + 0.3, 0.2 * 0.7 + 0.3]]
    assert np.allclose(truth.shade(p, n, (0.5, 0.4, 0.2), u), want)
    n2 = np.array([[np.sin(0.5), 0.0, np.cos(0.5)]])
    h = np.array([0.0, 0.0, 1.0])  # l = v = +z
    want = 0.1 * 0.5 + 0.6 * np.cos(0.5) * 0.5 + 0.3 * (n2[0] @ h) ** 8
    assert truth.shade(p, n2, (0.5, 0.4, 0.2), u)[0, 0] == pytest.approx(want)
    back = np.array([[0.0, 0.0, -1.0]])  # facing away: ambient only, no highlight
    assert np.allclose(truth.shade(p, back, (0.5, 0.4, 0.2), u), [[0.05, 0.04, 0.02]])


def test_supersampled_coverage_of_an_edge():
    # A rectangle whose left edge passes through the middle of the pixel column 4 (of 8).
    proj = scene.perspective(90.0, 1.0, 0.1, 10.0)
    x_edge = (4.5 / 8 * 2 - 1) * 1.0  # at distance 1 the frame spans [-1, 1]
    rect = truth.Rectangle(((x_edge + 3.0) / 2, 0.0, -1.0), ((3.0 - x_edge) / 2, 0.0, 0.0), (0.0, 3.0, 0.0))
    img = truth.render([rect], np.eye(4), proj, 8, 8, samples=4, surface=lambda h: np.ones(h.position.shape))
    assert np.allclose(img[:, :4, 3], 0.0) and np.allclose(img[:, 5:, 3], 1.0)
    assert np.allclose(img[:, 4, 3], 0.5)  # 2 of 4 sample columns
    assert np.allclose(img[:, 4, 0], 0.5)


def test_error_measures():
    ref = np.zeros((4, 4, 3))
    img = ref.copy()
    img[:2, :, 0] = 0.1  # half the pixels off by 0.1 in red
    e = truth.errors(img, ref)
    assert np.allclose(e.mean_abs, [0.05, 0.0, 0.0]) and np.allclose(e.max_abs, [0.1, 0.0, 0.0])
    assert e.psnr == pytest.approx(10 * np.log10(1.0 / (0.01 * 0.5 / 3)))
    assert e.wrong == 0.5 and e.pixels == 16
    assert truth.errors(ref, ref).psnr == float("inf")
    m = np.zeros((4, 4), bool)
    m[2:] = True
    assert truth.errors(img, ref, m).max == 0.0
    u8 = (img * 255).round().astype(np.uint8)
    assert truth.errors(u8, ref).max == pytest.approx(26 / 255)


@pytest.mark.parametrize("fmt", ["float32", "depth24", "depth16"])
def test_depth_quantization_is_the_framebuffers(fmt):
    z = np.linspace(0.0, 1.0, 1001) ** 3
    fb = pr.Framebuffer(1, 1, depth=fmt)
    assert np.array_equal(truth.quantize_depth(z, fmt), np.asarray(fb.encode_depth(z)).astype(np.float64))
    step = truth.depth_step(np.array([0.75]), fmt)[0]
    assert step == {"float32": 2.0 ** -24, "depth24": 1 / (2 ** 24 - 1), "depth16": 1 / 65535}[fmt]


def test_predicted_z_fighting_counts_ties():
    zn = np.array([0.5, 0.5, 0.25])
    zf = zn + np.array([0.0, 1e-3, 1e-9])
    exact, expected = truth.predicted_z_fighting(zn, zf, "depth16")
    assert exact == pytest.approx(2 / 3)  # the equal pair and the 1e-9 pair tie; 1e-3 is 65 steps
    assert 0.6 < expected <= 2 / 3
    assert truth.z_fight_fraction(np.array([1, 0, 1, -1]), np.array([1, 1, 1, -1])) == pytest.approx(1 / 3)


def test_phong_render_converges_to_the_ray_cast_sphere():
    """The tessellated sphere's error against the true one shrinks about 4x per subdivision
    (the chord error of a mesh halves its edge: 1/4 the distance to the sphere)."""
    W = 96
    view = scene.look_at((0.0, 0.4, 3.4), (0.0, 0.0, 0.0))
    proj = scene.perspective(40.0, 1.0, 1.0, 6.0)
    u = lighting.uniforms(np.eye(4), view, proj, [lighting.directional((0.3, 0.5, 1.0))],
                          lighting.Material(color=(0.7, 0.5, 0.3), shininess=30.0))
    ref = truth.render([truth.Sphere((0.0, 0.0, 0.0), 1.0)], view, proj, W, W, u)
    errs = []
    for k in (2, 3, 4, 5):
        v, f = scene.icosphere(k)
        fb = pr.Framebuffer(W, W, color="rgba32f")
        pr.draw(fb, phong.program, {"position": v, "normal": v}, f, u, cull="back")
        img = fb.color.astype(np.float64)
        errs.append(truth.errors(img[..., :3] * (img[..., 3:] > 0), ref[..., :3]).mean)
    assert all(b < a / 2.5 for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-4
