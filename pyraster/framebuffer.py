"""Framebuffer: the colour and depth attachments a draw writes into.

Stage: output storage (the output merger writes here; see ``raster.py``). Images are stored with
row 0 at the top, as numpy and image files expect:

- ``color`` : (H, W, 4) uint8 (``"rgba8"``, the default) or float32 (``"rgba32f"``)
- ``depth`` : (H, W) float32 (``"float32"``, the default), uint32 holding 24-bit unsigned normalized
  values (``"depth24"``), uint16 (``"depth16"``), or absent (``None``).

This module does no rendering; it owns allocation, clearing, format conversion and display.
"""
from __future__ import annotations

import io
from typing import Optional, Sequence

import numpy as np

MAX_SIZE = 32768  # per side; keeps window coordinates well inside the guard band's exact range

COLOR_FORMATS = {"rgba8": np.uint8, "rgba32f": np.float32}
DEPTH_FORMATS = {"float32": np.float32, "depth24": np.uint32, "depth16": np.uint16}
DEPTH_MAX = {"float32": 1.0, "depth24": float((1 << 24) - 1), "depth16": float((1 << 16) - 1)}


def _check_size(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(v).__name__}")
    v = int(v)
    if not 1 <= v <= MAX_SIZE:
        raise ValueError(f"{name} must be between 1 and {MAX_SIZE}, got {v}")
    return v


class Framebuffer:
    """Colour and depth attachments of one size.

    Parameters
    ----------
    width, height : int
        Size in pixels, 1 to 32768 each.
    color : {"rgba8", "rgba32f"}
        Colour format: unsigned normalized 8-bit (clamped to [0, 1], ``rint(c * 255)``; NaN gives 0)
        or float32.
    depth : {"float32", "depth24", "depth16"} or None
        Depth format; None for no depth attachment (draws must then disable the depth test).

    Examples
    --------
    >>> fb = Framebuffer(4, 2)
    >>> fb.color.shape, fb.depth.dtype
    ((2, 4, 4), dtype('float32'))
    """

    def __init__(self, width: int, height: int, color: str = "rgba8",
                 depth: Optional[str] = "float32") -> None:
        self.width = _check_size("width", width)
        self.height = _check_size("height", height)
        if color not in COLOR_FORMATS:
            raise ValueError(f"color format must be one of {sorted(COLOR_FORMATS)}, got {color!r}")
        if depth is not None and depth not in DEPTH_FORMATS:
            raise ValueError(f"depth format must be one of {sorted(DEPTH_FORMATS)} or None, got {depth!r}")
        self.color_format = color
        self.depth_format = depth
        self.color = np.zeros((self.height, self.width, 4), COLOR_FORMATS[color])
        self.depth = None if depth is None else np.empty((self.height, self.width), DEPTH_FORMATS[depth])
        self.clear()

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width), as numpy."""
        return self.height, self.width

    def clear(self, color: Sequence[float] = (0.0, 0.0, 0.0, 0.0), depth: float = 1.0) -> "Framebuffer":
        """Fill colour with ``color`` (RGBA in [0, 1]) and depth with ``depth`` (in [0, 1])."""
        c = np.asarray(color, dtype=np.float64)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise ValueError(f"clear color must be 4 finite numbers, got {color!r}")
        if self.depth is not None:
            d = float(depth)
            if not 0.0 <= d <= 1.0:
                raise ValueError(f"clear depth must be in [0, 1], got {depth!r}")
        if self.color_format == "rgba8":
            px = np.rint(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)
            # fill() on a one-word-per-pixel view is ~20x faster than broadcasting 4 bytes
            self.color.view(np.uint32).fill(px.view(np.uint32)[0])
        else:
            self.color[...] = c.astype(np.float32)
        if self.depth is not None:
            self.depth.fill(self.encode_depth(d))
        return self

    def encode_depth(self, z):
        """Window depth in [0, 1] to this framebuffer's stored depth value (nearest, ties to even)."""
        m = DEPTH_MAX[self.depth_format]
        if self.depth_format == "float32":
            return np.float32(z)
        return np.rint(np.clip(z, 0.0, 1.0) * m).astype(self.depth.dtype)

    def depth_values(self) -> np.ndarray:
        """Depth as float64 window depth in [0, 1], whatever the stored format: (H, W)."""
        if self.depth is None:
            raise ValueError("this framebuffer has no depth attachment")
        return self.depth.astype(np.float64) / DEPTH_MAX[self.depth_format]

    def image(self) -> np.ndarray:
        """Colour as (H, W, 4) uint8, converting a float framebuffer by clamping and rounding."""
        if self.color_format == "rgba8":
            return self.color
        c = np.nan_to_num(self.color.astype(np.float64), nan=0.0)
        return np.rint(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)

    def save(self, path: str) -> None:
        """Write the colour attachment to an image file (PNG recommended), via imageio."""
        import imageio.v3 as iio

        iio.imwrite(path, self.image())

    def _repr_png_(self) -> bytes:
        import imageio.v3 as iio

        buf = io.BytesIO()
        iio.imwrite(buf, self.image(), extension=".png")
        return buf.getvalue()

    def __repr__(self) -> str:
        return (f"Framebuffer({self.width}x{self.height}, color={self.color_format!r}, "
                f"depth={self.depth_format!r})")
