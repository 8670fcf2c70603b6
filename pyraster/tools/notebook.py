"""Jupyter: images that display inline, ``show`` (one line per picture) and an orbit view.

Stage: none (a client of ``pyraster.view``). ``Framebuffer`` displays itself (``_repr_png_``);
``Image`` does the same for numpy arrays (a depth buffer, a diff, several frames side by side)
and textures. ``orbit`` needs ipywidgets (``pip install 'pyraster[jupyter]'``): sliders for
azimuth, elevation and zoom that re-render through one ``view.Renderer``, so dragging them reuses
the compiled program and costs one draw per change. ``OrbitView`` is that logic without widgets.
"""
from __future__ import annotations

import time
from typing import Any, Optional, Sequence

import numpy as np

import pyraster as pr
from pyraster.images import png_bytes, to_rgba8
from pyraster.view import Camera, Renderer, show

__all__ = ["Image", "OrbitView", "orbit", "show", "side_by_side"]


def _to_rgba8(data: Any) -> np.ndarray:
    if isinstance(data, pr.Framebuffer):
        return data.image()
    if isinstance(data, pr.Texture):
        if data.dims != 2:
            raise ValueError(f"only 2D textures display as images, this one is {data.dims}D")
        data = data.level(0)
    return to_rgba8(data)


class Image:
    """An image that displays inline in Jupyter: a numpy array (H, W[, C]) of uint8 or float in
    [0, 1] (a depth buffer from ``fb.depth_values()``, say), a 2D ``Texture`` or a ``Framebuffer``.

    >>> Image(np.zeros((2, 3))).pixels.shape
    (2, 3, 3)
    """

    def __init__(self, data: Any) -> None:
        self.pixels = _to_rgba8(data)

    @property
    def shape(self) -> tuple[int, int]:
        return self.pixels.shape[:2]

    def png(self) -> bytes:
        """PNG bytes of the image."""
        return png_bytes(self.pixels)

    _repr_png_ = png

    def save(self, path: str) -> None:
        """Write the image to a file (PNG recommended)."""
        import imageio.v3 as iio

        iio.imwrite(path, self.pixels)

    def __repr__(self) -> str:
        return f"Image({self.shape[1]}x{self.shape[0]})"


def side_by_side(*images: Any, gap: int = 4) -> Image:
    """Images of the same height in a row, ``gap`` white pixels apart, as one ``Image``."""
    px = [_to_rgba8(i) for i in images]
    if not px:
        raise ValueError("side_by_side needs at least one image")
    if len({p.shape[0] for p in px}) != 1:
        raise ValueError(f"images must have the same height, got {[p.shape[0] for p in px]}")
    ch = max(p.shape[2] for p in px)
    px = [p if p.shape[2] == ch else np.concatenate([p, np.full(p.shape[:2] + (1,), 255, np.uint8)], 2)
          for p in px]
    spacer = np.full((px[0].shape[0], gap, ch), 255, np.uint8)
    row = [px[0]]
    for p in px[1:]:
        row += [spacer, p]
    return Image(np.concatenate(row, axis=1))


class OrbitView:
    """An orbit camera around a ``Renderer``'s scene, re-rendered on every change.

    The widget (``orbit``) only moves sliders and shows ``png``; everything else is here, so it
    is tested without a browser. Parameters as for ``view.Renderer``; ``zoom`` scales the fitted
    distance (2 is twice as close).
    """

    def __init__(self, mesh=None, shader=None, *, size: tuple[int, int] = (480, 360),
                 camera: Optional[Camera] = None, **options) -> None:
        self.renderer = mesh if isinstance(mesh, Renderer) else Renderer(mesh, shader, **options)
        self.size = size
        self.camera = camera or Camera()
        self.zoom = 1.0
        self.frames = 0
        self.png = b""
        self.render()

    def _fitted_distance(self) -> float:
        return self.camera.fit_distance(self.renderer.radius, self.size[0] / self.size[1])

    def set(self, azimuth: Optional[float] = None, elevation: Optional[float] = None,
            zoom: Optional[float] = None) -> bytes:
        """Move the camera and re-render; returns the new frame as PNG bytes."""
        import dataclasses

        if zoom is not None:
            if not (isinstance(zoom, (int, float)) and zoom > 0):
                raise ValueError(f"zoom must be a positive number, got {zoom!r}")
            self.zoom = float(zoom)
        changes = {k: float(v) for k, v in (("azimuth", azimuth), ("elevation", elevation)) if v is not None}
        changes["distance"] = self._fitted_distance() / self.zoom
        self.camera = dataclasses.replace(self.camera, **changes)
        return self.render()

    def render(self) -> bytes:
        t0 = time.perf_counter()
        fb = self.renderer.render(self.camera, self.size)
        self.png = fb._repr_png_()
        self.seconds = time.perf_counter() - t0  # draw and PNG encoding: what a slider step costs
        self.frames += 1
        return self.png

    def status(self) -> str:
        """What the last frame cost: shown under the image."""
        c = self.camera
        note = " (compiled a new program variant)" if self.renderer.last_compiled else ""
        return (f"azimuth {c.azimuth:.0f}, elevation {c.elevation:.0f}, zoom {self.zoom:.2f}: "
                f"{1000 * self.seconds:.0f} ms{note}")

    def _repr_png_(self) -> bytes:
        return self.png


def _ipywidgets():
    try:
        import ipywidgets
    except ImportError:
        raise ImportError("the orbit view needs ipywidgets: pip install 'pyraster[jupyter]' "
                          "(or pip install ipywidgets). pyraster.show(mesh, shader) draws a "
                          "still image without it.") from None
    return ipywidgets


def orbit(mesh=None, shader=None, *, size: tuple[int, int] = (480, 360),
          azimuth_range: Sequence[float] = (-180.0, 180.0), **options):
    """An interactive view in Jupyter: drag the sliders to orbit; each change draws one frame.

    Returns an ``ipywidgets.VBox`` (its ``.orbit_view`` is the ``OrbitView`` behind it). Needs
    ipywidgets; raises ``ImportError`` saying how to install it otherwise.
    """
    w = _ipywidgets()
    ov = OrbitView(mesh, shader, size=size, **options)
    c = ov.camera
    image = w.Image(value=ov.png, format="png", width=size[0], height=size[1])
    az = w.FloatSlider(value=c.azimuth, min=azimuth_range[0], max=azimuth_range[1], step=1.0,
                       description="azimuth", continuous_update=True)
    el = w.FloatSlider(value=c.elevation, min=-89.0, max=89.0, step=1.0, description="elevation",
                       continuous_update=True)
    zoom = w.FloatLogSlider(value=1.0, base=2, min=-2, max=2, step=0.05, description="zoom",
                            continuous_update=True)
    label = w.Label(value=ov.status())

    def update(_change=None) -> None:
        image.value = ov.set(az.value, el.value, zoom.value)
        label.value = ov.status()

    for s in (az, el, zoom):
        s.observe(update, names="value")
    box = w.VBox([image, w.HBox([az, el, zoom]), label])
    box.orbit_view = ov
    box.sliders = {"azimuth": az, "elevation": el, "zoom": zoom}
    return box
