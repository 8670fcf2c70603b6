"""Environment maps (``pyraster.environment``): the equirectangular mapping, the irradiance from
spherical harmonics against a brute-force cosine integral, the GGX prefiltering against Monte
Carlo importance sampling (an independent method), and the checks on bad input. No compiled
code: the shading through them is tested in tests/test_pbr.py."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pyraster import environment
from pyraster.environment import Environment


def _smooth_sky(w=128, h=64):
    """A smooth, asymmetric radiance: brighter towards +x and the zenith, tinted by z."""
    d = environment.directions(w, h)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack([1.0 + 0.6 * x + 0.3 * y * y, 0.8 + 0.5 * y, 0.6 + 0.4 * z * x + 0.2 * z], axis=-1)


def test_mapping_and_solid_angles():
    d = environment.directions(8, 4)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    assert d[0, :, 1].min() > 0.9 * d[0, :, 1].max() > 0  # row 0: near the zenith
    mid = environment.directions(2, 1)[0]  # s = 0.25 and 0.75 on the equator: -x and +x
    assert np.allclose(mid, [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-12)
    assert math.isclose(environment.solid_angles(64, 32).sum(), 4 * math.pi, rel_tol=1e-12)
    img = np.random.default_rng(0).random((4, 8, 3))
    assert np.allclose(environment.lookup(img, d), img)  # texel centres read their texel


def test_irradiance_equals_the_cosine_integral():
    sky = _smooth_sky()
    env = Environment(sky)
    w, h = 256, 128  # brute force on a finer grid of the same function
    d = environment.directions(w, h).reshape(-1, 3)
    omega = environment.solid_angles(w, h).reshape(-1)
    radiance = _smooth_sky(w, h).reshape(-1, 3)
    rng = np.random.default_rng(1)
    normals = rng.normal(size=(20, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    cos = np.clip(normals @ d.T, 0.0, None) * omega
    want = (cos @ radiance) / np.pi
    got = env.irradiance_at(normals)
    # order-2 harmonics hold 99%+ of a cosine lobe's energy; this sky is nearly that smooth
    assert np.max(np.abs(got - want) / want) < 0.02
    white = Environment.uniform((1.0, 1.0, 1.0))
    assert np.allclose(white.irradiance_at(normals), 1.0, atol=3e-4)


def _importance_sampled(sky, r, rough, samples=20000, seed=2):
    """Karis's estimator: h from the GGX distribution about r, l = reflect(-r, h), the mean of
    L(l) n.l over the samples with n.l > 0 divided by that of n.l."""
    rng = np.random.default_rng(seed)
    a = max(rough * rough, environment.ALPHA_MIN)
    u1, u2 = rng.random(samples), rng.random(samples)
    cos_h = np.sqrt((1 - u1) / (1 + (a * a - 1) * u1))
    sin_h = np.sqrt(1 - cos_h ** 2)
    t = np.cross(r, [0.0, 1.0, 0.0] if abs(r[1]) < 0.9 else [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    b = np.cross(r, t)
    hv = (sin_h * np.cos(2 * np.pi * u2))[:, None] * t + (sin_h * np.sin(2 * np.pi * u2))[:, None] * b \
        + cos_h[:, None] * r
    l = 2 * (hv @ r)[:, None] * hv - r
    ndl = l @ r
    keep = ndl > 0
    values = environment.lookup(sky, l[keep])
    return (values * ndl[keep, None]).sum(0) / ndl[keep].sum()


@pytest.mark.parametrize("level", [1, 3, 5])
def test_prefiltered_levels_equal_importance_sampling(level):
    sky = _smooth_sky()
    env = Environment(sky)
    tex = env.specular.level(level)[..., :3].astype(np.float64)
    rough = level / environment.ROUGH_LEVELS
    h, w = tex.shape[:2]
    centres = environment.directions(w, h)
    rng = np.random.default_rng(3)
    for _ in range(6):  # texel centres: the prefiltering itself, not the map's resolution
        i, j = rng.integers(h), rng.integers(w)
        want = _importance_sampled(sky, centres[i, j], rough)
        assert np.max(np.abs(tex[i, j] - want) / want) < 0.02, (level, i, j, tex[i, j], want)


def test_level_zero_is_the_image_and_constants_stay_constant():
    sky = _smooth_sky()
    env = Environment(sky, intensity=2.0)
    assert np.allclose(env.specular.level(0)[..., :3], sky, atol=1e-6)
    r = np.array([[0.0, 0.0, -1.0]])
    assert np.allclose(env.radiance(r), 2.0 * environment.lookup(sky, r), rtol=1e-6)
    grey = Environment.uniform((0.5, 0.25, 1.0))
    for k in range(len(grey.specular.levels)):
        assert np.allclose(grey.specular.level(k)[..., :3], (0.5, 0.25, 1.0), atol=1e-6)


def test_brdf_lut_is_an_albedo():
    ab = environment._lut_texels()
    assert ab.shape == (environment.BRDF_LUT_SIZE, environment.BRDF_LUT_SIZE, 2)
    assert (ab >= 0).all() and (ab.sum(-1) <= 1.0 + 1e-12).all()
    assert ab[0, -1].sum() > 0.999  # a smooth white metal seen head-on reflects all of it
    assert (np.diff(ab[:, -1].sum(-1)) <= 1e-9).all()  # rougher loses more (single scattering)
    tex = environment.brdf_lut()
    assert tex.size == (environment.BRDF_LUT_SIZE,) * 2 and tex.wrap == ("clamp", "clamp")
    assert environment.brdf_lut() is tex  # built once


def test_uint8_images_are_srgb_and_the_studio_is_deterministic():
    img = np.full((8, 16, 3), 188, np.uint8)  # sRGB 188 is linear 0.5
    env = Environment(img, size=16)
    assert np.allclose(env.specular.level(0)[..., :3], 0.5029, atol=1e-3)
    a = Environment.studio(size=32)
    assert Environment.studio(size=32) is a  # prefiltered once
    b = Environment._make_studio(1.0, 32)  # made again: the same texels
    assert np.array_equal(a.specular.data, b.specular.data)
    assert a.radiance(np.array([[0.0, 1.0, 0.0]]))[0, 1] > a.radiance(np.array([[0.0, -1.0, 0.0]]))[0, 1]


@pytest.mark.parametrize("bad, match", [
    (np.ones((4, 8)), "must be"), (np.ones((4, 8, 2)), "must be"), (-np.ones((4, 8, 3)), "non-negative"),
    (np.full((4, 8, 3), np.nan), "finite"),
    (np.array([["a"] * 3] * 8, dtype=object).reshape(1, 8, 3), "numeric"),
])
def test_bad_images(bad, match):
    with pytest.raises((ValueError, TypeError), match=match):
        Environment(bad)


def test_bad_arguments(tmp_path):
    sky = np.ones((4, 8, 3))
    for size in (6, 7, 1024, 4, True, 64.0):
        with pytest.raises(ValueError, match="size"):
            Environment(sky, size=size)
    for intensity in (-1.0, math.inf, "1", True):
        with pytest.raises(ValueError, match="intensity"):
            Environment(sky, intensity=intensity)
    with pytest.raises(FileNotFoundError, match="not found"):
        Environment(tmp_path / "missing.png")
    with pytest.raises(ValueError, match="color"):
        Environment.uniform((1.0, 1.0))
