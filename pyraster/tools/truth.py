"""Ground truth for scenes of analytic shapes, and the error measures that score renders against it.

Stage: none (a reference beside the pipeline, for studies and tests). Every pixel (or every
sample of an n x n grid in each pixel, for filtering and edges) casts its eye ray against exact
spheres and rectangles in float64, with the camera the rasterizer uses (the same pixel centres,
the same projection), and is shaded with the same Blinn-Phong formula as
``pyraster.shaders.blinn_phong`` -- written again here, in numpy, so a bug in the shaders cannot hide
in the reference. A rasterized image of a tessellated sphere is then scored against the image of
the true sphere: tessellation, interpolation and shading-rate errors all show.

Shapes are given in world coordinates and moved to eye space by ``view`` (a rigid transform, as
``scene.look_at`` makes), so radii and lengths are unchanged:

- ``Sphere(center, radius)``
- ``Rectangle(center, u_axis, v_axis)``: the points ``center + a*u_axis + b*v_axis``, |a|, |b| <= 1,
  with texture coordinates ``(s, t) = ((a + 1)/2, (b + 1)/2) * uv_repeat``; its normal is
  ``u_axis x v_axis`` (the side facing the camera is lit).

Error measures (``errors``): mean and max absolute error per channel, PSNR (peak 1), and the
fraction of wrong pixels (a channel off by more than a threshold); for depth, ``z_fight_fraction``
is the fraction of pixels where the nearer surface lost. ``window_depth`` and ``quantize_depth``
give the exact window depth of an eye distance and its stored value in each depth format, from
which ``predicted_z_fighting`` follows.

>>> import numpy as np
>>> from pyraster import scene, truth
>>> proj = scene.perspective(60.0, 1.0, 0.1, 10.0)
>>> hits = truth.cast([truth.Sphere((0.0, 0.0, -3.0), 1.0)], np.eye(4), proj, 4, 4)
>>> bool(hits.shape_id[1, 1, 0] == 0), round(float(hits.distance[1, 1, 0]), 3)
(True, 2.096)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple, Optional, Sequence, Union

import numpy as np

from pyraster.lighting import BLINN

__all__ = ["Sphere", "Rectangle", "Hits", "pixel_rays", "cast", "occluded", "shade", "render",
           "ErrorStats", "errors", "window_depth", "quantize_depth", "depth_step",
           "predicted_z_fighting", "z_fight_fraction"]


@dataclass(frozen=True)
class Sphere:
    """A sphere in world coordinates; ``color`` overrides the material's base colour."""
    center: tuple
    radius: float
    color: Optional[tuple] = None


@dataclass(frozen=True)
class Rectangle:
    """A parallelogram ``center + a*u_axis + b*v_axis`` (|a|, |b| <= 1) in world coordinates."""
    center: tuple
    u_axis: tuple
    v_axis: tuple
    uv_repeat: tuple = (1.0, 1.0)
    color: Optional[tuple] = None

    def corners(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions (4, 3), uvs (4, 2)) of its corners, counter-clockwise seen from its front."""
        c, u, v = (np.asarray(x, dtype=np.float64) for x in (self.center, self.u_axis, self.v_axis))
        ab = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1)], dtype=np.float64)
        pos = c + ab[:, :1] * u + ab[:, 1:] * v
        uv = (ab + 1.0) / 2.0 * np.asarray(self.uv_repeat, dtype=np.float64)
        return pos, uv


Shape = Union[Sphere, Rectangle]


class Hits(NamedTuple):
    """The nearest hit of each sample's eye ray; arrays are (H, W, S[, c]) with S samples per pixel.

    ``shape_id`` is the index of the shape hit (-1: none); ``distance`` the eye-space depth -z_eye
    of the hit (inf: none); ``position`` and the unit ``normal`` (outward for spheres, along
    u x v for rectangles) in eye coordinates; ``uv`` the rectangle's texture coordinates (NaN elsewhere)."""
    shape_id: np.ndarray
    distance: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    uv: np.ndarray


def pixel_rays(projection: np.ndarray, width: int, height: int, samples: int = 1) -> np.ndarray:
    """Eye-space ray directions (not normalized: each is a point of the ray in front of the eye,
    which is at the origin) of a perspective projection through a ``samples`` x ``samples`` grid
    in every pixel: (H, W, samples**2, 3).

    With ``samples=1`` the rays pass through the pixel centres (x + 0.5, y + 0.5), row 0 at the
    top, exactly where the rasterizer samples coverage and interpolates.
    """
    k = int(samples)
    off = (np.arange(k) + 0.5) / k  # stratified sample positions inside a pixel
    sx = (np.arange(width)[:, None] + off[None, :]).ravel()  # (W*k,)
    sy = (np.arange(height)[:, None] + off[None, :]).ravel()
    x_ndc = 2.0 * sx / width - 1.0
    y_ndc = 1.0 - 2.0 * sy / height
    x, y = np.meshgrid(x_ndc, y_ndc)  # (H*k, W*k)
    # z_ndc = 0.5 lies inside the view volume for OpenGL's and for reversed zero-to-one depth.
    ndc = np.stack([x, y, np.full_like(x, 0.5), np.ones_like(x)], -1)
    e = ndc @ np.linalg.inv(np.asarray(projection, dtype=np.float64)).T
    d = e[..., :3] / e[..., 3:]  # in eye coordinates: a point in front of the eye, on the ray
    d = d.reshape(height, k, width, k, 3).transpose(0, 2, 1, 3, 4).reshape(height, width, k * k, 3)
    return d


def _eye(view: np.ndarray, p) -> np.ndarray:
    return view[:3, :3] @ np.asarray(p, dtype=np.float64) + view[:3, 3]


def cast(shapes: Sequence[Shape], view: np.ndarray, projection: np.ndarray, width: int, height: int,
         samples: int = 1, near: Optional[float] = None, far: Optional[float] = None) -> Hits:
    """Nearest hit of every sample ray (see ``pixel_rays``) among ``shapes``, in float64.

    Parameters
    ----------
    shapes : sequence of Sphere or Rectangle, in world coordinates
    view : (4, 4) world -> eye (rigid)
    projection : (4, 4) the rasterizer's projection (only its inverse directions are used)
    width, height : int
    samples : int
        n for an n x n grid of rays per pixel.
    near, far : float, optional
        Hits nearer than ``near`` or farther than ``far`` (eye depth) are clipped away, as the
        rasterizer's near and far planes do.

    Returns
    -------
    Hits
    """
    view = np.asarray(view, dtype=np.float64)
    d = pixel_rays(projection, width, height, samples)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)  # unit: t is the distance along the ray
    shp = d.shape[:-1]
    best = np.full(shp, np.inf)  # distance along the ray
    sid = np.full(shp, -1, dtype=np.int64)
    normal = np.zeros(shp + (3,))
    uv = np.full(shp + (2,), np.nan)
    for i, s in enumerate(shapes):
        with np.errstate(invalid="ignore", divide="ignore"):
            if isinstance(s, Sphere):
                c = _eye(view, s.center)
                b = d @ c  # |t d - c|^2 = r^2 with |d| = 1: t^2 - 2bt + |c|^2 - r^2 = 0
                disc = b * b - (c @ c - float(s.radius) ** 2)
                root = np.sqrt(disc)
                t = b - root  # the nearer root, unless the eye is inside the sphere
                t = np.where(t > 0, t, b + root)
                t = np.where(disc >= 0, t, np.inf)
                n = d * t[..., None] - c
                n = n / float(s.radius)
                st = None
            elif isinstance(s, Rectangle):
                c = _eye(view, s.center)
                u = view[:3, :3] @ np.asarray(s.u_axis, dtype=np.float64)
                v = view[:3, :3] @ np.asarray(s.v_axis, dtype=np.float64)
                nn = np.cross(u, v)
                nn = nn / np.linalg.norm(nn)
                t = (c @ nn) / (d @ nn)  # the plane through c with normal nn
                p = d * t[..., None] - c
                a = (p @ u) / (u @ u)
                bb = (p @ v) / (v @ v)
                inside = (np.abs(a) <= 1.0) & (np.abs(bb) <= 1.0)
                t = np.where(inside, t, np.inf)
                n = np.broadcast_to(nn, shp + (3,))
                rep = np.asarray(s.uv_repeat, dtype=np.float64)
                st = np.stack([(a + 1.0) / 2.0 * rep[0], (bb + 1.0) / 2.0 * rep[1]], -1)
            else:
                raise TypeError(f"shape {i}: expected Sphere or Rectangle, got {type(s).__name__}")
            t = np.where(t > 0, t, np.inf)
            z = -d[..., 2] * t  # eye depth of the hit
            if near is not None:
                t = np.where(z >= near, t, np.inf)
            if far is not None:
                t = np.where(z <= far, t, np.inf)
        better = t < best
        best = np.where(better, t, best)
        sid = np.where(better, i, sid)
        normal = np.where(better[..., None], n, normal)
        if st is not None:
            uv = np.where(better[..., None], st, uv)
        else:
            uv = np.where(better[..., None], np.nan, uv)
    hit = sid >= 0
    pos = d * np.where(hit, best, 0.0)[..., None]
    dist = np.where(hit, -pos[..., 2], np.inf)
    return Hits(sid, dist, pos, normal, uv)


def occluded(shapes: Sequence[Shape], origins: np.ndarray, directions: np.ndarray,
             max_distance=np.inf) -> np.ndarray:
    """Whether each ray ``origins + t * directions`` (world coordinates, (..., 3); directions need
    not be unit) hits any shape for 0 < t < ``max_distance`` (in units of |direction|; scalar or
    (...)): exact shadow rays, e.g. towards a light. A hollow box is 6 Rectangles."""
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    tmax = np.broadcast_to(np.asarray(max_distance, dtype=np.float64), o.shape[:-1])
    hit = np.zeros(o.shape[:-1], bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        for s in shapes:
            if isinstance(s, Sphere):
                oc = o - np.asarray(s.center, dtype=np.float64)
                a = np.einsum("...i,...i", d, d)
                b = np.einsum("...i,...i", oc, d)
                disc = b * b - a * (np.einsum("...i,...i", oc, oc) - float(s.radius) ** 2)
                root = np.sqrt(np.where(disc >= 0, disc, np.nan))
                t0, t1 = (-b - root) / a, (-b + root) / a
                hit |= ((t0 > 0) & (t0 < tmax)) | ((t1 > 0) & (t1 < tmax))
            elif isinstance(s, Rectangle):
                c, u, v = (np.asarray(x, dtype=np.float64) for x in (s.center, s.u_axis, s.v_axis))
                nn = np.cross(u, v)
                t = ((c - o) @ nn) / (d @ nn)
                p = o + d * t[..., None] - c
                inside = (np.abs(p @ u / (u @ u)) <= 1.0) & (np.abs(p @ v / (v @ v)) <= 1.0)
                hit |= inside & (t > 0) & (t < tmax)
            else:
                raise TypeError(f"expected Sphere or Rectangle, got {type(s).__name__}")
    return hit


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def shade(position: np.ndarray, normal: np.ndarray, base, uniforms: dict) -> np.ndarray:
    """The lighting model of ``pyraster.shaders.blinn_phong`` in float64: (..., 3) colours in [0, 1].

    ``position`` and ``normal`` (unit) in eye coordinates, (..., 3); ``base`` broadcasts against
    them; ``uniforms`` as ``pyraster.lighting.uniforms`` returns them (material, lights, flags).
    """
    ka, kd, ks, shininess = uniforms["material"]
    p = np.asarray(position, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):  # p = 0 where no shape was hit
        return _shade(p, np.asarray(normal, dtype=np.float64), base, uniforms, ka, kd, ks, shininess)


def _shade(p, n, base, uniforms, ka, kd, ks, shininess):
    base = np.broadcast_to(np.asarray(base, dtype=np.float64), p.shape)
    v = _unit(-p) if uniforms["local_viewer"] else np.broadcast_to([0.0, 0.0, 1.0], p.shape)
    c = ka * base
    for i in range(int(uniforms["num_lights"])):
        lp = np.asarray(uniforms["light_position"][i], dtype=np.float64)
        lc = np.asarray(uniforms["light_color"][i], dtype=np.float64)
        if lp[3] == 0:
            l = np.broadcast_to(_unit(lp[:3]), p.shape)
        else:
            l = _unit(lp[:3] / lp[3] - p)
        ndl = np.sum(n * l, -1, keepdims=True)
        if uniforms["specular_model"] == BLINN:
            s = np.sum(n * _unit(l + v), -1, keepdims=True)
        else:
            s = np.sum((2 * ndl * n - l) * v, -1, keepdims=True)  # reflect(-l, n) . v
        term = (kd * ndl * base + ks * np.maximum(s, 0.0) ** shininess) * lc
        c = c + np.where(ndl > 0, term, 0.0)  # no light (and no highlight) on the dark side
    return np.clip(c, 0.0, 1.0)


def render(shapes: Sequence[Shape], view: np.ndarray, projection: np.ndarray, width: int, height: int,
           uniforms: Optional[dict] = None, samples: int = 1,
           background: Sequence[float] = (0.0, 0.0, 0.0),
           surface: Optional[Callable[[Hits], np.ndarray]] = None,
           near: Optional[float] = None, far: Optional[float] = None) -> np.ndarray:
    """The true image: (H, W, 4) float64, RGB averaged over the samples of each pixel and alpha
    the fraction of its samples that hit a shape.

    Each hit is lit with ``shade`` (base colour: the shape's ``color`` or the material's
    ``base_color``) when ``uniforms`` is given, or coloured by ``surface(hits) -> (H, W, S, 3)``
    (e.g. a texture pattern); samples that hit nothing get ``background``.
    """
    hits = cast(shapes, view, projection, width, height, samples, near, far)
    hit = hits.shape_id >= 0
    if surface is not None:
        rgb = np.asarray(surface(hits), dtype=np.float64)
    else:
        if uniforms is None:
            raise ValueError("render needs lighting uniforms or a surface function")
        base = np.zeros(hits.position.shape)
        for i, s in enumerate(shapes):
            col = s.color if s.color is not None else uniforms["base_color"]
            base[hits.shape_id == i] = col
        rgb = shade(hits.position, _unit(np.where(hit[..., None], hits.normal, 1.0)), base, uniforms)
    rgb = np.where(hit[..., None], rgb, np.asarray(background, dtype=np.float64))
    out = np.empty((height, width, 4))
    out[..., :3] = rgb.mean(axis=2)
    out[..., 3] = hit.mean(axis=2)
    return out


# ----------------------------------------------------------------------------------------------
# Error measures

class ErrorStats(NamedTuple):
    """Errors of an image against a reference, over the pixels compared.

    ``mean_abs`` and ``max_abs``: (channels,) mean and max |image - reference|; ``psnr``: dB for
    peak 1 over every compared value (inf when equal); ``wrong``: fraction of pixels with a
    channel off by more than the threshold; ``pixels``: how many were compared."""
    mean_abs: np.ndarray
    max_abs: np.ndarray
    psnr: float
    wrong: float
    pixels: int

    @property
    def mean(self) -> float:
        """Mean absolute error over every channel."""
        return float(np.mean(self.mean_abs))

    @property
    def max(self) -> float:
        """Largest absolute error of any channel."""
        return float(np.max(self.max_abs))


WRONG_THRESHOLD = 2.0 / 255.0  # beyond what rounding both images to 8 bits can explain


def errors(image: np.ndarray, reference: np.ndarray, mask: Optional[np.ndarray] = None,
           threshold: float = WRONG_THRESHOLD) -> ErrorStats:
    """Score ``image`` against ``reference`` (both (H, W, c), values in [0, 1]; uint8 is divided
    by 255) over the pixels in ``mask`` (H, W) (default: all)."""
    def f(x) -> np.ndarray:
        x = np.asarray(x)
        return x.astype(np.float64) / 255.0 if x.dtype == np.uint8 else x.astype(np.float64)

    a, b = f(image), f(reference)
    if a.shape != b.shape:
        raise ValueError(f"image {a.shape} and reference {b.shape} differ in shape")
    if mask is not None:
        a, b = a[mask], b[mask]
    else:
        a, b = a.reshape(-1, a.shape[-1]), b.reshape(-1, b.shape[-1])
    if a.shape[0] == 0:
        z = np.zeros(a.shape[-1])
        return ErrorStats(z, z, float("inf"), 0.0, 0)
    e = np.abs(a - b)
    mse = float(np.mean(e * e))
    psnr = float("inf") if mse == 0 else 10.0 * np.log10(1.0 / mse)
    return ErrorStats(e.mean(0), e.max(0), psnr, float(np.mean(e.max(-1) > threshold)), a.shape[0])


# ----------------------------------------------------------------------------------------------
# Depth: exact window depth, its stored values, and z-fighting

def window_depth(distance, near: float, far: float, reversed_z: bool = False) -> np.ndarray:
    """Exact window depth z_w of eye depth ``distance`` for ``scene.perspective(..., near, far,
    reversed_z)``: OpenGL's f (d - n) / (d (f - n)) (with ``clip_depth="negative_one_to_one"``),
    or reversed n (f - d) / (d (f - n)) (with ``"zero_to_one"``)."""
    d = np.asarray(distance, dtype=np.float64)
    n, f = float(near), float(far)
    if reversed_z:
        return n * (f - d) / (d * (f - n))
    return f * (d - n) / (d * (f - n))


_MAX = {"depth24": float((1 << 24) - 1), "depth16": float((1 << 16) - 1)}


def quantize_depth(z_w, depth_format: str) -> np.ndarray:
    """The value a framebuffer stores for window depth ``z_w`` (float64 result): float32
    rounding, or unsigned normalized 24/16 bits, nearest (as ``Framebuffer.encode_depth``)."""
    z = np.asarray(z_w, dtype=np.float64)
    if depth_format == "float32":
        return z.astype(np.float32).astype(np.float64)
    if depth_format in _MAX:
        return np.rint(np.clip(z, 0.0, 1.0) * _MAX[depth_format])
    raise ValueError(f"unknown depth format {depth_format!r}")


def depth_step(z_w, depth_format: str) -> np.ndarray:
    """Spacing of representable depths at ``z_w``: 1/(2^bits - 1) for unorm, ulp for float32."""
    z = np.asarray(z_w, dtype=np.float64)
    if depth_format == "float32":
        z32 = np.abs(z).astype(np.float32)
        return (np.nextafter(z32, np.float32(np.inf)) - z32).astype(np.float64)
    if depth_format in _MAX:
        return np.full(z.shape, 1.0 / _MAX[depth_format])
    raise ValueError(f"unknown depth format {depth_format!r}")


def predicted_z_fighting(z_near, z_far, depth_format: str, reversed_z: bool = False
                         ) -> tuple[float, float]:
    """Theory for two surfaces at window depths ``z_near`` (the nearer) and ``z_far`` per pixel.

    Returns (exact, expected): ``exact`` is the fraction of pixels where the stored values of
    the exact depths do not keep the nearer one strictly in front (so a depth test "less", or
    "greater" for reversed-Z, cannot prefer it when it is drawn second); ``expected`` is the
    resolution argument, mean of max(0, 1 - |dz| / step): the chance that two depths |dz| apart
    share a stored value when they fall at random within the spacing ``step``.
    """
    qn, qf = quantize_depth(z_near, depth_format), quantize_depth(z_far, depth_format)
    lost = qn <= qf if reversed_z else qn >= qf
    step = depth_step(0.5 * (np.asarray(z_near) + np.asarray(z_far)), depth_format)
    dz = np.abs(np.asarray(z_far, dtype=np.float64) - np.asarray(z_near, dtype=np.float64))
    expected = np.clip(1.0 - dz / step, 0.0, 1.0)
    return float(np.mean(lost)), float(np.mean(expected))


def z_fight_fraction(drawn_id: np.ndarray, nearer_id: np.ndarray) -> float:
    """Fraction of the pixels where a surface is nearer (``nearer_id`` >= 0) at which the image
    shows another one (``drawn_id`` != ``nearer_id``)."""
    m = np.asarray(nearer_id) >= 0
    if not m.any():
        return 0.0
    return float(np.mean(np.asarray(drawn_id)[m] != np.asarray(nearer_id)[m]))
