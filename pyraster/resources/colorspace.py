"""Colour spaces: the sRGB transfer function, both ways, as OpenGL defines it for sRGB formats.

Stage: none (helpers of ``Texture(..., srgb=True)``, which decodes its texels to linear once, and
of ``Framebuffer(..., srgb=True)``, whose clear colour and resolve encode linear values; the
per-fragment encode and the blend's decode are generated into the tile kernel from the same
formulas, ``frontend/codegen.py``).

The curve is the piecewise one of the sRGB standard, as in the OpenGL 4.6 specification
(section 8.24, "sRGB Texture Color Conversion", and 17.3.7, "sRGB Conversion")::

    linear = s / 12.92                        if s <= 0.04045
             ((s + 0.055) / 1.055) ** 2.4     otherwise
    s      = 12.92 * linear                   if linear < 0.0031308
             1.055 * linear ** (1 / 2.4) - 0.055  otherwise

Only colour channels are converted; alpha is always linear.

>>> round(float(srgb_to_linear(0.5)), 6), round(float(linear_to_srgb(0.2140411)), 6)
(0.214041, 0.5)
>>> int(srgb8(srgb_to_linear(np.arange(256) / 255.0)).tolist() == list(range(256)))
1
"""
from __future__ import annotations

import numpy as np

__all__ = ["srgb_to_linear", "linear_to_srgb", "srgb8", "SRGB_DECODE_LINEAR_MAX",
           "SRGB_ENCODE_LINEAR_MAX"]

SRGB_DECODE_LINEAR_MAX = 0.04045  # encoded values up to this are on the linear segment
SRGB_ENCODE_LINEAR_MAX = 0.0031308  # linear values below this are on the linear segment


def srgb_to_linear(s) -> np.ndarray:
    """sRGB-encoded values in [0, 1] to linear ones (float64; inputs clamped to [0, 1])."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return np.where(s <= SRGB_DECODE_LINEAR_MAX, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c) -> np.ndarray:
    """Linear values to sRGB-encoded ones in [0, 1] (float64; inputs clamped to [0, 1], NaN to 0)."""
    c = np.clip(np.nan_to_num(np.asarray(c, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(c < SRGB_ENCODE_LINEAR_MAX, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def srgb8(c) -> np.ndarray:
    """Linear values to the uint8 an sRGB8 format stores: ``rint(linear_to_srgb(c) * 255)``."""
    return np.rint(linear_to_srgb(c) * 255.0).astype(np.uint8)
