"""Arrays as 8-bit images and PNG bytes: what framebuffers, textures and ``notebook.Image``
display and save.

Stage: none (a resource helper). Knows numpy arrays only, so every layer can use it.
"""
from __future__ import annotations

import io
import os
from typing import Any, Optional, Union

import numpy as np

__all__ = ["to_rgba8", "png_bytes", "save_image"]


def to_rgba8(data: Any) -> np.ndarray:
    """An (H, W) or (H, W, 1..4) array as an (H, W, 3 or 4) uint8 image.

    Floats and bools map [0, 1] to black..white (clamped; NaN is black, as a framebuffer stores
    it); uint8 is kept; grey becomes RGB, grey + alpha becomes RGBA.
    """
    a = np.asarray(data)
    if a.dtype.kind == "b":
        a = a.astype(np.float64)
    if a.dtype.kind == "f":
        a = np.rint(np.clip(np.nan_to_num(a, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)
    elif a.dtype != np.uint8:
        raise TypeError(f"image data must be uint8, bool or float in [0, 1], got {a.dtype}")
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4) or 0 in a.shape:
        raise ValueError(f"image data must be (H, W) or (H, W, 1..4), got {a.shape}")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    elif a.shape[2] == 2:  # grey + alpha
        a = np.concatenate([np.repeat(a[..., :1], 3, axis=2), a[..., 1:]], axis=2)
    return a


def png_bytes(rgba8: np.ndarray, compress_level: Optional[int] = None) -> bytes:
    """PNG bytes of an (H, W, 3 or 4) uint8 image (Pillow); ``compress_level`` 0 to 9 is zlib's
    (Pillow's default 6 when None; 1 encoded a rendered 512x512 frame 2.7x faster, 22% larger)."""
    buf = io.BytesIO()
    _save_png(buf, rgba8, compress_level)
    return buf.getvalue()


def save_image(path: Union[str, "os.PathLike[str]"], image: np.ndarray) -> None:
    """Write an (H, W) or (H, W, 3 or 4) uint8 image to ``path``, its format from the extension:
    PNG through Pillow itself, the rest through imageio.

    The same bytes as imageio writes a PNG (it calls the same Pillow encoder), without the
    0.1-0.15 s a new process spends in imageio's plugin search and in Pillow registering every
    format it knows (measured for an 800x600 frame: 0.25 s against 0.12 s, imports included).
    """
    if os.fspath(path).lower().endswith(".png"):
        _save_png(path, image, None)
        return
    import imageio.v3 as iio

    iio.imwrite(path, image)


def _save_png(target, image: np.ndarray, compress_level: Optional[int]) -> None:
    from PIL import Image

    kw = {} if compress_level is None else {"compress_level": int(compress_level)}
    Image.fromarray(np.ascontiguousarray(image)).save(target, format="PNG", **kw)
