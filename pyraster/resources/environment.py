"""Image-based light: an environment map prefiltered once for glTF's BRDF (the split sum).

An ``Environment`` is the radiance arriving from every direction, given as an equirectangular
(latitude-longitude) image in linear colour: column ``s`` is the longitude, row 0 the zenith
(+y), the middle of the image the direction -z (what a camera at the origin looking down -z
sees). Direction ``d`` (unit, world space) reads the image at::

    s = 0.5 + atan2(d.x, -d.z) / (2 pi)        t = 0.5 + asin(d.y) / pi    (t = 1: the top row)

It is prefiltered once, when built, as real-time renderers do (Karis 2013, "Real Shading in
Unreal Engine 4"; the Khronos glTF sample viewer), into what a shader reads per pixel:

- ``irradiance``: the diffuse part. The image's spherical harmonics up to order 2 (nine
  coefficients per channel, Ramamoorthi and Hanrahan 2001, "An efficient representation for
  irradiance environment maps") give the irradiance ``E(n)`` as a quadratic form: for
  ``m = (n.x, n.y, n.z, 1)``, ``E(n) / pi = m . (M_c m)`` per channel c; the three 4x4 ``M_c``
  are ``irradiance`` (r, g, b). A white furnace (radiance 1 everywhere) gives 1.
- ``specular``: an equirectangular texture whose mip level ``k`` (of ``size`` x ``size / 2``
  texels at level 0, halving per level) holds the radiance convolved with the GGX lobe of
  roughness ``k / ROUGH_LEVELS`` around the reflection direction, with n = v = r (the split
  sum's assumption), weighted by ``n.l``; levels below ``ROUGH_LEVELS`` repeat the roughest.
  Sampled with ``texture_lod(specular, st, roughness * ROUGH_LEVELS)``.
- ``brdf_lut()``: the directional albedo of the specular lobe (GGX, Smith height-correlated,
  Schlick), split as ``E_spec(F0) = F0 A + B``: texel (s, t) = (n.v, roughness) holds (A, B),
  integrated once per process (``BRDF_LUT_SIZE``^2 texels, 1024 samples each).

Every roughness ``r`` uses ``alpha = max(r^2, ALPHA_MIN)``, as ``shaders/pbr.py``'s BRDF.
"""
from __future__ import annotations

import functools
import math
import os
from typing import Any, Optional, Sequence, Union

import numpy as np

from .colorspace import srgb_to_linear
from .textures import Texture

ROUGH_LEVELS = 5  # mip level k is roughness k / ROUGH_LEVELS, for k = 0 .. ROUGH_LEVELS
ALPHA_MIN = 1e-3  # as shaders/pbr.py: the smallest alpha = roughness^2
BRDF_LUT_SIZE = 32
_LUT_SAMPLES = 1024


def directions(width: int, height: int, at: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
    """(height, width, 3) unit directions of the texel centres of an equirectangular image (row 0
    the top, the zenith), world space, by the mapping of the module's docstring; ``at`` another
    point of each texel, as fractions of it across and down."""
    s = (np.arange(width) + at[0]) / width
    t = 1.0 - (np.arange(height) + at[1]) / height
    phi = (s - 0.5) * 2.0 * np.pi
    lat = (t - 0.5) * np.pi
    cl = np.cos(lat)[:, None]
    return np.stack([cl * np.sin(phi)[None, :], np.broadcast_to(np.sin(lat)[:, None], (height, width)),
                     -cl * np.cos(phi)[None, :]], axis=-1)


def solid_angles(width: int, height: int) -> np.ndarray:
    """(height, width) solid angle of each texel of an equirectangular image (they sum to 4 pi)."""
    t0 = 1.0 - np.arange(height) / height  # top edge of each row, as t
    t1 = t0 - 1.0 / height
    band = 2.0 * np.pi * (np.sin((t0 - 0.5) * np.pi) - np.sin((t1 - 0.5) * np.pi)) / width
    return np.broadcast_to(band[:, None], (height, width)).copy()


def lookup(image: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Bilinear read of an equirectangular (h, w, c) image (row 0 on top) at unit directions
    ``d`` (..., 3): longitude repeats, latitude clamps at the poles."""
    h, w = image.shape[:2]
    s = 0.5 + np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi)
    t = 0.5 + np.arcsin(np.clip(d[..., 1], -1.0, 1.0)) / np.pi
    x = s * w - 0.5
    y = (1.0 - t) * h - 0.5  # rows from the top
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0i = np.clip(y0.astype(np.int64), 0, h - 1)
    y1i = np.clip(y0.astype(np.int64) + 1, 0, h - 1)
    top = image[y0i, x0] * (1 - fx) + image[y0i, x1] * fx
    bottom = image[y1i, x0] * (1 - fx) + image[y1i, x1] * fx
    return top * (1 - fy) + bottom * fy


def _ggx(n_dot_h: np.ndarray, alpha: float) -> np.ndarray:
    a2 = alpha * alpha
    return a2 / (np.pi * (n_dot_h * n_dot_h * (a2 - 1.0) + 1.0) ** 2)


def _resample(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """``image`` (equirectangular) at ``width`` x ``height``: the mean of n x n bilinear reads
    per texel, n enough to cover the source's texels (so a large panorama is averaged, not
    aliased)."""
    n = max(1, int(math.ceil(image.shape[0] / height)))
    acc = np.zeros((height, width, image.shape[2]))
    for i in range(n):
        for j in range(n):
            acc += lookup(image, directions(width, height, ((j + 0.5) / n, (i + 0.5) / n)))
    return acc / (n * n)


def _box_halve(image: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    if h == 1:
        return 0.5 * (image[:, 0::2] + image[:, 1::2])
    return 0.25 * (image[0::2, 0::2] + image[1::2, 0::2] + image[0::2, 1::2] + image[1::2, 1::2])


def prefilter(image: np.ndarray, roughness: float, width: int, height: int) -> np.ndarray:
    """The radiance of an equirectangular ``image`` convolved with the GGX lobe of ``roughness``
    (n = v = r), weighted by n.l, at the texel centres of a ``width`` x ``height`` image: for
    each output direction r, the sum over source texels l of L(l) D(h) max(r.l, 0) dOmega(l),
    divided by the sum of the weights (h the half vector of r and l, so n.h = sqrt((1 + r.l) / 2))."""
    alpha = max(roughness * roughness, ALPHA_MIN)
    sh, sw = image.shape[:2]
    src = directions(sw, sh).reshape(-1, 3)
    omega = solid_angles(sw, sh).reshape(-1)
    radiance = image.reshape(-1, image.shape[2])
    out_dirs = directions(width, height).reshape(-1, 3)
    out = np.empty((len(out_dirs), image.shape[2]))
    for lo in range(0, len(out_dirs), 512):  # bounded memory: 512 x source texels at a time
        c = out_dirs[lo:lo + 512] @ src.T
        w = np.where(c > 0.0, _ggx(np.sqrt(np.clip((1.0 + c) * 0.5, 0.0, 1.0)), alpha) * c, 0.0) * omega
        total = w.sum(axis=1, keepdims=True)
        out[lo:lo + 512] = (w @ radiance) / np.maximum(total, 1e-300)
    return out.reshape(height, width, image.shape[2])


def irradiance_matrices(image: np.ndarray) -> np.ndarray:
    """(3, 4, 4): per channel the matrix M with E(n) / pi = m . (M m), m = (n, 1), from the
    order-2 spherical harmonics of an equirectangular linear-RGB ``image`` (Ramamoorthi and
    Hanrahan 2001, equation 12)."""
    h, w = image.shape[:2]
    d = directions(w, h)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    basis = np.stack([0.282095 * np.ones_like(x), 0.488603 * y, 0.488603 * z, 0.488603 * x,
                      1.092548 * x * y, 1.092548 * y * z, 0.315392 * (3.0 * z * z - 1.0),
                      1.092548 * x * z, 0.546274 * (x * x - y * y)], axis=-1)
    weighted = basis * solid_angles(w, h)[..., None]
    coeffs = np.einsum("hwk,hwc->kc", weighted, image[..., :3])  # (9, 3): L00, L1-1, L10, L11, ...
    c1, c2, c3, c4, c5 = 0.429043, 0.511664, 0.743125, 0.886227, 0.247708
    out = np.empty((3, 4, 4))
    for ch in range(3):
        L00, L1m1, L10, L11, L2m2, L2m1, L20, L21, L22 = coeffs[:, ch]
        out[ch] = np.array([[c1 * L22, c1 * L2m2, c1 * L21, c2 * L11],
                            [c1 * L2m2, -c1 * L22, c1 * L2m1, c2 * L1m1],
                            [c1 * L21, c1 * L2m1, c3 * L20, c2 * L10],
                            [c2 * L11, c2 * L1m1, c2 * L10, c4 * L00 - c5 * L20]]) / np.pi
    return out


@functools.lru_cache(maxsize=1)
def _lut_texels() -> np.ndarray:
    """(BRDF_LUT_SIZE, BRDF_LUT_SIZE, 2) float64 (A, B), row 0 roughness 0 (bottom of the image)."""
    n = BRDF_LUT_SIZE
    i = np.arange(_LUT_SAMPLES)
    xi1 = (i + 0.5) / _LUT_SAMPLES  # Hammersley: a stratified first coordinate,
    xi2 = np.array([int(f"{k:032b}"[::-1], 2) for k in i]) / 2.0 ** 32  # the radical inverse
    mu = (np.arange(n) + 0.5) / n  # n.v at the texel centres
    out = np.zeros((n, n, 2))
    for row in range(n):
        rough = (row + 0.5) / n
        a = max(rough * rough, ALPHA_MIN)
        a2 = a * a
        cos_h = np.sqrt((1.0 - xi1) / (1.0 + (a2 - 1.0) * xi1))  # GGX importance sampling of h
        sin_h = np.sqrt(np.maximum(1.0 - cos_h * cos_h, 0.0))
        hx, hz = sin_h * np.cos(2 * np.pi * xi2), cos_h
        for col, m in enumerate(mu):
            vx, vz = math.sqrt(1.0 - m * m), m
            v_dot_h = vx * hx + vz * hz
            lz = 2.0 * v_dot_h * hz - vz  # n.l of l = reflect(-v, h)
            ok = (lz > 0.0) & (v_dot_h > 0.0)
            vis = 1.0 / ((lz + np.sqrt(a2 + (1.0 - a2) * lz * lz)) * (m + math.sqrt(a2 + (1.0 - a2) * m * m)))
            # f n.l / pdf, pdf(l) = D (n.h) / (4 v.h): D cancels.
            weight = np.where(ok, vis * lz * 4.0 * v_dot_h / hz, 0.0)
            fc = (1.0 - np.clip(v_dot_h, 0.0, 1.0)) ** 5
            out[row, col, 0] = np.mean(weight * (1.0 - fc))
            out[row, col, 1] = np.mean(weight * fc)
    # A + B is the albedo of a white single-scattering lobe, at most 1; sampling error alone
    # exceeds it (by 2e-4 at roughness 0), which a white furnace would show.
    total = out.sum(axis=-1, keepdims=True)
    return np.where(total > 1.0, out / np.maximum(total, 1e-300), out)


@functools.lru_cache(maxsize=1)
def brdf_lut() -> Texture:
    """The split-sum table (A, B) of the module's docstring as a 2D float texture, bilinear,
    clamped: ``texture_lod(brdf_lut(), (n_dot_v, roughness), 0).rg``. Built once per process."""
    ab = _lut_texels()
    rgb = np.concatenate([ab, np.zeros(ab.shape[:2] + (1,))], axis=-1)
    return Texture(rgb[::-1].astype(np.float32), filter="linear", wrap="clamp")  # row 0 on top


class Environment:
    """Light from every direction, from an equirectangular image, prefiltered for ``shaders/pbr``.

    Parameters
    ----------
    image : array or path
        (H, W, 3 or 4) equirectangular radiance, row 0 the zenith: float values are linear
        (any non-negative range, as an HDR panorama), uint8 ones sRGB-encoded (decoded to linear).
        A path is read with imageio (8-bit images; convert HDR files to a float array first).
    intensity : float
        A scale on the radiance (>= 0).
    size : int
        Width of the prefiltered map's level 0 (a power of two from 8 to 512; height size / 2).
        The default, 128, prefilters in about a second.

    Attributes
    ----------
    specular : pyraster.Texture
        The prefiltered equirectangular map (the module's docstring).
    irradiance : numpy.ndarray
        (3, 4, 4): E(n) / pi per channel as a quadratic form in (n, 1).
    intensity : float
    """

    def __init__(self, image: Union[np.ndarray, str, os.PathLike], intensity: float = 1.0,
                 size: int = 128) -> None:
        if isinstance(image, (str, os.PathLike)):
            import imageio.v3 as iio

            try:
                image = np.asarray(iio.imread(os.fspath(image)))
            except FileNotFoundError:
                raise FileNotFoundError(f"Environment: image file {os.fspath(image)!r} not found") from None
            except Exception as e:  # noqa: BLE001 - imageio raises many kinds
                raise ValueError(f"Environment: cannot read image {os.fspath(image)!r}: {e}") from None
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ValueError(f"Environment: image must be (H, W, 3 or 4), got shape {arr.shape}")
        if arr.dtype.kind not in "biuf":
            raise TypeError(f"Environment: image must be numeric, got dtype {arr.dtype}")
        if arr.dtype == np.uint8:
            rgb = srgb_to_linear(arr[..., :3] / 255.0)
        else:
            rgb = arr[..., :3].astype(np.float64)
            if not np.isfinite(rgb).all() or (rgb < 0).any():
                raise ValueError("Environment: radiance must be finite and non-negative")
        if isinstance(intensity, bool) or not isinstance(intensity, (int, float, np.integer, np.floating)) \
                or not math.isfinite(intensity) or intensity < 0:
            raise ValueError(f"Environment: intensity must be a finite number >= 0, got {intensity!r}")
        if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or size < 8 or size > 512 \
                or size & (size - 1):
            raise ValueError(f"Environment: size must be a power of two from 8 to 512, got {size!r}")
        self.intensity = float(intensity)
        base = _resample(rgb, int(size), int(size) // 2)
        # The harmonics need a finer grid than a small map's to integrate exactly (a constant
        # gives 1 everywhere to 1e-4 at 128 x 64).
        self.irradiance = irradiance_matrices(base if size >= 128 else _resample(rgb, 128, 64))
        # Box-filtered copies by width: each roughness level is convolved from the one of twice
        # its width, but at least 32 wide, so that even the roughest lobe is integrated over
        # enough texels (1% at a 4 x 2 level).
        plain = {int(size): base}
        while min(plain) > 1:
            plain[min(plain) // 2] = _box_halve(plain[min(plain)])
        levels = [base]
        w = int(size)
        k = 0
        while w > 1:
            k += 1
            w //= 2
            h = max(1, w // 2)
            if k <= ROUGH_LEVELS:
                src = plain[min(int(size), max(2 * w, 32))]
                levels.append(prefilter(src, k / ROUGH_LEVELS, w, h))
            else:
                levels.append(_box_halve(levels[-1]))
        self.specular = Texture.from_levels([lev.astype(np.float32) for lev in levels], filter="linear",
                                            wrap=("repeat", "clamp"))

    @classmethod
    def uniform(cls, color: Sequence[float] = (1.0, 1.0, 1.0), intensity: float = 1.0) -> "Environment":
        """The same radiance ``color`` (linear RGB) from every direction: a white furnace, or
        ``(0, 0, 0)`` for no image-based light (what ``shaders/pbr`` uses when given none)."""
        c = np.asarray(color, np.float64).reshape(-1)
        if c.shape != (3,):
            raise ValueError(f"Environment.uniform: color must be 3 numbers, got {color!r}")
        return cls(np.broadcast_to(c, (4, 8, 3)).copy(), intensity, size=8)

    @classmethod
    def studio(cls, intensity: float = 1.0, size: int = 128) -> "Environment":
        """A procedural studio: a soft grey sky brighter towards the zenith, a darker floor, and
        two large soft boxes (key light upper left of the view, fill to the right), so that
        smooth metals have something to reflect. Deterministic; no file needed. Prefiltered once
        per (intensity, size) and process: the same object is returned again, to be read, not
        changed."""
        return _studio(cls, float(intensity), int(size))

    @classmethod
    def _make_studio(cls, intensity: float, size: int) -> "Environment":
        w, h = 256, 128
        d = directions(w, h)
        y = d[..., 1]
        sky = 0.12 + 0.2 * np.clip(y, 0.0, 1.0)
        floor = 0.05 + 0.02 * np.clip(-y, 0.0, 1.0)
        horizon = np.clip(y / 0.08, -1.0, 1.0) * 0.5 + 0.5
        lum = floor + (sky - floor) * horizon
        rgb = np.stack([lum * 0.98, lum, lum * 1.03], axis=-1)

        def soft_box(center, radius, power):
            c = np.asarray(center, np.float64)
            c = c / np.linalg.norm(c)
            cosang = d @ c
            edge = (cosang - math.cos(radius)) / (1.0 - math.cos(radius)) * 4.0
            return power * np.clip(edge, 0.0, 1.0)[..., None]

        rgb = rgb + soft_box((-0.6, 0.6, 0.5), 0.35, 2.5) * np.array([1.0, 0.97, 0.92])
        rgb = rgb + soft_box((0.8, 0.25, 0.3), 0.3, 0.8) * np.array([0.9, 0.95, 1.0])
        return cls(rgb, intensity, size)

    def radiance(self, d: Any) -> np.ndarray:
        """Radiance (linear RGB, times ``intensity``) of the prefiltered map's level 0 at unit
        directions ``d`` (..., 3), bilinear: what a mirror shows."""
        return self.intensity * lookup(self.specular.level(0)[..., :3].astype(np.float64),
                                       np.asarray(d, np.float64))

    def irradiance_at(self, n: Any) -> np.ndarray:
        """E(n) / pi (linear RGB, times ``intensity``) at unit normals ``n`` (..., 3)."""
        n = np.asarray(n, np.float64)
        m = np.concatenate([n, np.ones(n.shape[:-1] + (1,))], axis=-1)
        return self.intensity * np.einsum("...i,cij,...j->...c", m, self.irradiance, m)

    def __repr__(self) -> str:
        return f"Environment(size={self.specular.size}, intensity={self.intensity})"


@functools.lru_cache(maxsize=4)
def _studio(cls: type, intensity: float, size: int) -> Environment:
    return cls._make_studio(intensity, size)


_NONE: Optional[Environment] = None


def none() -> Environment:
    """The environment of no image-based light (black, intensity 0), built once."""
    global _NONE
    if _NONE is None:
        _NONE = Environment.uniform((0.0, 0.0, 0.0), intensity=0.0)
    return _NONE
