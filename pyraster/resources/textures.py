"""Textures: images (1D, 2D, 3D) that shaders sample with ``pyraster.texture`` and friends.

Stage: none (an input to a draw, like any uniform). A ``Texture`` checks and converts its data
once, builds its mipmap chain if asked, and packs everything into one flat float32 array plus a
small table, so that it reaches compiled shaders as a plain tuple (see ``Texture.uniform``). The
sampling itself (filtering, wrapping, level of detail) is in ``pyraster.glsl``: ``texture``,
``texture_lod`` and ``texture_grad``.

Orientation (OpenGL's, and OBJ's): texture coordinates ``(s, t, r)`` are normalized, 0..1 across
the texture; ``s`` runs along the image's columns (left to right), ``t`` along its rows from the
BOTTOM (``t = 0``) to the TOP (``t = 1``), so row 0 of a numpy image -- its top row -- is sampled
near ``t = 1``; ``r`` runs through the slices of a 3D texture, slice 0 at ``r = 0``. Texel ``i``
of an axis of ``n`` texels has its centre at ``(i + 0.5) / n``.

>>> import numpy as np
>>> tex = Texture(np.array([[0, 255]], dtype=np.uint8), filter="nearest")   # 1 row, 2 columns
>>> tex.dims, tex.size, tex.channels
(2, (2, 1), 1)
>>> from pyraster import texture
>>> texture(tex, (0.75, 0.5))            # luminance L is read as (L, L, L, 1), as in OpenGL
vec4(1.0, 1.0, 1.0, 1.0)
"""
from __future__ import annotations

import os
from typing import Any, Optional, Sequence, Union

import numpy as np

from .colorspace import linear_to_srgb, srgb_to_linear
from .images import png_bytes, to_rgba8

__all__ = ["Texture", "TextureSpec", "REPEAT", "CLAMP", "MIRROR", "NEAREST", "LINEAR", "MAX_SIZE"]

# Codes as compiled shaders see them (the uniform tuple).
REPEAT, CLAMP, MIRROR = 0, 1, 2
NEAREST, LINEAR = 0, 1
MAX_SIZE = 1 << 24  # texels along one axis

_WRAPS = {"repeat": REPEAT, "clamp": CLAMP, "clamp_to_edge": CLAMP, "mirror": MIRROR,
          "mirrored_repeat": MIRROR}
_FILTERS = {"nearest": NEAREST, "linear": LINEAR}
_AXES = "str"


class TextureSpec:
    """What compiled code may assume about a texture, fixed when the texture is made: the last
    element of ``Texture.uniform``.

    ``pyraster.glsl`` gives it a Numba type of its own that carries these values, so a shader is
    compiled for them (a kernel variant per combination): its sampler has no branch on the
    filter, the wrap modes or the mip count, and wraps power-of-two axes with a bit mask.

    Parameters
    ----------
    filter : int
        ``NEAREST`` or ``LINEAR``.
    wrap : tuple of int
        ``REPEAT``, ``CLAMP`` or ``MIRROR`` per axis.
    mipmapped : bool
        More than one level.
    pow2 : bool
        Every axis of the base level is a power of two (so every level's is).

    >>> TextureSpec(LINEAR, (REPEAT, CLAMP), False, True)
    TextureSpec(filter=1, wrap=(0, 1), mipmapped=False, pow2=True)
    """

    __slots__ = ("filter", "wrap", "mipmapped", "pow2")

    def __init__(self, filter: int, wrap: tuple[int, ...], mipmapped: bool, pow2: bool) -> None:
        self.filter = int(filter)
        self.wrap = tuple(int(w) for w in wrap)
        self.mipmapped = bool(mipmapped)
        self.pow2 = bool(pow2)

    def key(self) -> tuple:
        """The values as a tuple (what the compiled type is keyed on)."""
        return (self.filter, self.wrap, self.mipmapped, self.pow2)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TextureSpec) and self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())

    def __repr__(self) -> str:
        return (f"TextureSpec(filter={self.filter}, wrap={self.wrap}, mipmapped={self.mipmapped}, "
                f"pow2={self.pow2})")


def _load(data: Any) -> np.ndarray:
    if isinstance(data, (str, os.PathLike)):
        import imageio.v3 as iio

        try:
            return np.asarray(iio.imread(os.fspath(data)))
        except FileNotFoundError:
            raise FileNotFoundError(f"Texture: image file {os.fspath(data)!r} not found") from None
        except Exception as e:  # noqa: BLE001 - imageio raises many kinds
            raise ValueError(f"Texture: cannot read image {os.fspath(data)!r}: {e}") from None
    if isinstance(data, Texture):
        raise TypeError("Texture: data is already a Texture; textures are immutable, reuse it")
    try:
        arr = np.asarray(data)
    except Exception as e:  # noqa: BLE001
        raise TypeError(f"Texture: data cannot be converted to an array: {e}") from None
    return arr


def _normalized(arr: np.ndarray, what: str = "data") -> np.ndarray:
    """float64 values; uint8 / uint16 are unsigned normalized (divided by 255 / 65535)."""
    if arr.dtype == np.uint8:
        return arr.astype(np.float64) / 255.0
    if arr.dtype == np.uint16:
        return arr.astype(np.float64) / 65535.0
    if arr.dtype.kind == "f":
        out = arr.astype(np.float64)
        if not np.isfinite(out).all():
            raise ValueError(f"Texture: {what} contains NaN or infinite values")
        return out
    raise TypeError(f"Texture: {what} must be uint8, uint16 or floating point (float32/float64), got "
                    f"dtype {arr.dtype}; convert integer images with .astype(np.uint8) or to float")


def _rgba(x: np.ndarray) -> np.ndarray:
    """Channels (..., c) expanded to RGBA as OpenGL reads them: L -> (L, L, L, 1),
    LA -> (L, L, L, A), RGB -> (R, G, B, 1)."""
    c = x.shape[-1]
    one = np.ones(x.shape[:-1] + (1,))
    if c == 1:
        return np.concatenate([x, x, x, one], axis=-1)
    if c == 2:
        return np.concatenate([x[..., :1], x[..., :1], x[..., :1], x[..., 1:]], axis=-1)
    if c == 3:
        return np.concatenate([x, one], axis=-1)
    return x.copy()


def _halve(level: np.ndarray) -> np.ndarray:
    """The next mip level of a (d, h, w, 4) array: each axis of n > 1 texels becomes floor(n/2)
    (OpenGL's sizes), each new texel the mean of the 2 (x 2 x 2) texels it covers; an axis of 1
    stays 1 (its pair index is clamped to the edge, so it is not averaged)."""
    out = level
    for axis in range(3):
        n = out.shape[axis]
        if n == 1:
            continue
        m = n // 2
        a = np.take(out, np.arange(0, 2 * m, 2), axis=axis)
        b = np.take(out, np.arange(1, 2 * m, 2), axis=axis)
        out = 0.5 * (a + b)
    return out


def _halve_srgb(level: np.ndarray) -> np.ndarray:
    """The next mip level of an sRGB texture (linear texels, as decoded): averaged in linear, then
    stored as GL_SRGB8_ALPHA8 stores it (colour encoded to 8-bit sRGB, alpha to 8 bits) and
    decoded again, so each level is what an 8-bit sRGB level holds."""
    out = _halve(level)
    out[..., :3] = srgb_to_linear(np.rint(linear_to_srgb(out[..., :3]) * 255.0) / 255.0)
    out[..., 3] = np.rint(np.clip(out[..., 3], 0.0, 1.0) * 255.0) / 255.0
    return out


def mip_sizes(size: Sequence[int]) -> list[tuple[int, ...]]:
    """OpenGL's mip chain sizes for a base ``size``: each axis max(1, floor(n / 2)) down to all 1s.

    >>> mip_sizes((5, 3))
    [(5, 3), (2, 1), (1, 1)]
    """
    out = [tuple(int(n) for n in size)]
    while any(n > 1 for n in out[-1]):
        out.append(tuple(max(1, n // 2) for n in out[-1]))
    return out


def _check_srgb(srgb: Any) -> bool:
    if not isinstance(srgb, (bool, np.bool_)):
        raise TypeError(f"Texture: srgb must be True or False, got {srgb!r}")
    return bool(srgb)


def _parse_wrap(wrap: Any, dims: int) -> tuple[int, ...]:
    def one(w) -> int:
        if not isinstance(w, str) or w.lower() not in _WRAPS:
            raise ValueError(f"Texture: wrap must be 'repeat', 'clamp' or 'mirror' (or a tuple of "
                             f"those, one per axis), got {w!r}")
        return _WRAPS[w.lower()]

    if isinstance(wrap, str):
        return (one(wrap),) * dims
    if isinstance(wrap, (tuple, list)):
        if len(wrap) != dims:
            raise ValueError(f"Texture: wrap needs one mode per axis ({dims} for this {dims}D "
                             f"texture, {_AXES[:dims]}), got {len(wrap)}: {wrap!r}")
        return tuple(one(w) for w in wrap)
    raise ValueError(f"Texture: wrap must be a string or a tuple of strings, got {wrap!r}")


def _canonical(data: Any, dims: Optional[int], what: str,
               srgb: bool = False) -> tuple[np.ndarray, int, int]:
    """Checked texels as float64 RGBA (d, h, w, 4) with rows bottom-up; the dims; the channels.
    With ``srgb`` the colour channels are decoded to linear (alpha stays as it is)."""
    arr = _load(data)
    if srgb and arr.dtype != np.uint8:
        raise TypeError(f"Texture: srgb=True textures hold 8-bit sRGB texels (as GL_SRGB8_ALPHA8): "
                        f"{what} must be uint8, got dtype {arr.dtype}")
    if arr.dtype == object or arr.dtype.kind not in "biufc":
        raise TypeError(f"Texture: {what} must be a numeric array or an image path, got "
                        f"{type(data).__name__} with dtype {arr.dtype}")
    if dims is None:
        if arr.ndim not in (1, 2, 3, 4):
            raise ValueError(f"Texture: {what} must have 1 to 4 axes ((w,), (h, w), (h, w, c) or "
                             f"(d, h, w, c)), got shape {arr.shape}")
        dims = {1: 1, 2: 2, 3: 2, 4: 3}[arr.ndim]
    elif isinstance(dims, bool) or dims not in (1, 2, 3):
        raise ValueError(f"Texture: dims must be 1, 2 or 3, got {dims!r}")
    if arr.ndim == dims:
        arr = arr[..., None]  # luminance
    elif arr.ndim != dims + 1:
        shapes = {1: "(w,) or (w, c)", 2: "(h, w) or (h, w, c)", 3: "(d, h, w) or (d, h, w, c)"}
        raise ValueError(f"Texture: a {dims}D texture needs {what} of shape {shapes[dims]}, got "
                         f"{arr.shape}")
    if arr.size == 0 or 0 in arr.shape:
        raise ValueError(f"Texture: {what} must not be empty, got shape {arr.shape}")
    c = arr.shape[-1]
    if not 1 <= c <= 4:
        hint = ""
        if dims == 2 and arr.ndim == 3:
            hint = "; for a 3D luminance texture pass dims=3"
        elif dims == 1 and arr.ndim == 2:
            hint = "; a (h, w) array is a 2D luminance texture unless dims=1 is given"
        raise ValueError(f"Texture: the last axis of {what} holds the channels, 1 (L), 2 (LA), "
                         f"3 (RGB) or 4 (RGBA); got shape {arr.shape} ({c} channels){hint}")
    if max(arr.shape[:-1]) > MAX_SIZE:
        raise ValueError(f"Texture: at most {MAX_SIZE} texels per axis, got {what} of shape {arr.shape}")
    x = _rgba(_normalized(arr, what))
    if srgb:
        x[..., :3] = srgb_to_linear(x[..., :3])
    if dims == 1:
        x = x[None, None]
    elif dims == 2:
        x = x[None, ::-1]
    else:
        x = x[:, ::-1]
    return np.ascontiguousarray(x), dims, int(c)


class Texture:
    """An immutable texture for shaders, sampled with ``pr.texture(u.NAME, coord)``.

    Parameters
    ----------
    data : numpy array or image path
        An image file (read with imageio) or an array of texels, its channel axis last:

        - 1D: ``(w,)`` luminance or ``(w, c)`` -- a 2-axis array is 1D only with ``dims=1``;
        - 2D: ``(h, w)`` luminance or ``(h, w, c)``; a ``(h, w)`` array is a 2D luminance image;
          **row 0 is the top of the image, sampled near t = 1** (texture coordinate t = 0 is the
          bottom row, as in OpenGL and OBJ files), so images can be passed as read;
        - 3D: ``(d, h, w, c)``, or ``(d, h, w)`` luminance with ``dims=3``: d slices, each an
          image as in 2D (row 0 on top), slice 0 at r = 0.

        ``c`` is 1 (L), 2 (LA), 3 (RGB) or 4 (RGBA); sampling always gives RGBA as OpenGL does:
        L -> (L, L, L, 1), LA -> (L, L, L, A), RGB -> (R, G, B, 1). dtype uint8 (or uint16),
        read as value / 255 (or / 65535), or float32 / float64 used as they are (finite values
        only). Any size from 1 texel up to ``MAX_SIZE`` per axis; powers of two are not needed.
    filter : "linear" or "nearest"
        Bilinear (trilinear for 3D) interpolation of the 2^dims nearest texels, or the nearest
        texel. With ``mipmap=True``, "linear" is OpenGL's LINEAR_MIPMAP_LINEAR (trilinear:
        also linear between the two nearest levels) and "nearest" NEAREST_MIPMAP_NEAREST.
    mipmap : bool
        Build the mip chain (OpenGL's sizes: each axis max(1, floor(n/2)) down to 1x1, each
        texel the mean of the 2x2 (x2) texels below it), used by ``texture_lod`` and
        ``texture_grad``.
    wrap : "repeat", "clamp" or "mirror", or one per axis (s, t[, r])
        OpenGL's REPEAT, CLAMP_TO_EDGE and MIRRORED_REPEAT for coordinates outside [0, 1].
    dims : 1, 2 or 3, optional
        The texture's dimension; by default 1 for a 1-axis array, 2 for 2 or 3 axes, 3 for 4.
    srgb : bool
        The texels are sRGB-encoded colours, as OpenGL's ``GL_SRGB8_ALPHA8`` (glTF base-colour
        and emissive images, most photographs and paintings): ``data`` must be uint8, and the
        colour channels are decoded to linear per texel before any filtering (alpha stays
        linear), so shaders sample linear colour. Mip levels are averaged in linear and each is
        stored as 8-bit sRGB, as GL's. The texels are decoded once, here: the sampler is the same
        as for a linear texture (same compiled code, same speed).

    Attributes: ``dims``, ``size`` (w[, h[, d]]), ``channels``, ``filter``, ``wrap``, ``mipmap``,
    ``srgb``,
    ``levels`` (the size of each mip level), ``spec`` (a ``TextureSpec``: what shaders are
    compiled for), ``level(i)`` (a level's RGBA texels as float32,
    oriented as the input), ``uniform`` (what compiled shaders receive). ``Texture.from_levels``
    takes every mip level from the caller instead of computing them.

    Sampling (``pr.texture``, ``pr.texture_lod``, ``pr.texture_grad``) follows OpenGL: texel
    centres at (i + 0.5) / n, linear filtering between the 2^dims nearest centres, and wrap modes
    applied to texel indices. A NaN or infinite coordinate reads as 0; no coordinate, level of
    detail or derivative can make compiled code read outside the texel array.
    """

    def __init__(self, data: Union[np.ndarray, str, os.PathLike], filter: str = "linear",
                 mipmap: bool = False, wrap: Union[str, Sequence[str]] = "repeat",
                 dims: Optional[int] = None, srgb: bool = False) -> None:
        if not isinstance(mipmap, (bool, np.bool_)):
            raise TypeError(f"Texture: mipmap must be True or False, got {mipmap!r}")
        srgb = _check_srgb(srgb)
        x, dims, channels = _canonical(data, dims, "data", srgb)
        chain = [x]
        halve = _halve_srgb if srgb else _halve
        if mipmap:
            while any(n > 1 for n in chain[-1].shape[:3]):
                chain.append(halve(chain[-1]))
        self._build(chain, dims, channels, filter, bool(mipmap), wrap, srgb)

    @classmethod
    def from_levels(cls, levels: Sequence[Any], filter: str = "linear",
                    wrap: Union[str, Sequence[str]] = "repeat",
                    dims: Optional[int] = None, srgb: bool = False) -> "Texture":
        """A mipmapped texture with every level given (as OpenGL's ``glTexImage`` per level), e.g.
        a distinct colour per level to see which level is sampled where. ``levels[0]`` is the
        base, read as ``data`` is; each further level must have the next size of OpenGL's chain
        (each axis max(1, floor(n / 2))) and the same channels, down to 1x1(x1). ``srgb`` as
        for ``Texture``: every level uint8, sRGB-encoded."""
        if isinstance(levels, (str, os.PathLike, np.ndarray)) or not len(levels):
            raise ValueError("Texture.from_levels: levels must be a non-empty sequence of arrays")
        srgb = _check_srgb(srgb)
        x0, dims, channels = _canonical(levels[0], dims, "levels[0]", srgb)
        chain = [x0]
        sizes = mip_sizes(x0.shape[2::-1][:dims])
        if len(levels) != len(sizes):
            raise ValueError(f"Texture.from_levels: a base of size {sizes[0]} has {len(sizes)} "
                             f"levels {sizes}, got {len(levels)}")
        for k in range(1, len(levels)):
            x, _, c = _canonical(levels[k], dims, f"levels[{k}]", srgb)
            got = x.shape[2::-1][:dims]
            if got != sizes[k] or c != channels:
                raise ValueError(f"Texture.from_levels: levels[{k}] must have size {sizes[k]} and "
                                 f"{channels} channel(s), got size {got} and {c}")
            chain.append(x)
        tex = cls.__new__(cls)
        tex._build(chain, dims, channels, filter, True, wrap, srgb)
        return tex

    def _build(self, chain: list, dims: int, channels: int, filter: Any, mipmap: bool,
               wrap: Any, srgb: bool = False) -> None:
        if not isinstance(filter, str) or filter.lower() not in _FILTERS:
            raise ValueError(f"Texture: filter must be 'linear' or 'nearest', got {filter!r}")
        wrap_codes = _parse_wrap(wrap, dims)
        table = np.zeros((len(chain), 4), dtype=np.int64)  # offset in texels, w, h, d
        off = 0
        for k, lev in enumerate(chain):
            d, h, w = lev.shape[:3]
            table[k] = (off, w, h, d)
            off += d * h * w
        flat = np.concatenate([lev.reshape(-1) for lev in chain]).astype(np.float32)
        flat.flags.writeable = False
        table.flags.writeable = False

        self.dims = dims
        self.size = tuple(int(n) for n in table[0, 1:1 + dims])  # (w[, h[, d]])
        self.channels = int(channels)
        self.filter = filter.lower()
        self.mipmap = mipmap
        self.srgb = srgb  # the texels were decoded from sRGB (``data`` holds linear values)
        self.wrap = tuple({REPEAT: "repeat", CLAMP: "clamp", MIRROR: "mirror"}[w] for w in wrap_codes)
        self.levels = [tuple(int(n) for n in row[1:1 + dims]) for row in table]
        self.data = flat
        self.table = table
        pow2 = all(n & (n - 1) == 0 for n in self.size)
        self.spec = TextureSpec(_FILTERS[self.filter], wrap_codes, len(chain) > 1, pow2)
        #: What compiled shaders receive (``inputs.as_uniform``): (texels float32 (n * 4,),
        #: levels int64 (L, 4) = (offset, w, h, d), base size (dims ints), wrap codes (dims ints),
        #: ``TextureSpec``). The length of the size tuple is the dimension, and the spec's values
        #: are part of the compiled type, both known at compile time.
        self.uniform = (flat, table, self.size, wrap_codes, self.spec)

    def level(self, i: int) -> np.ndarray:
        """Mip level ``i`` as RGBA float32, oriented as the input: (w, 4), (h, w, 4) with row 0 on
        top, or (d, h, w, 4); linear values (an sRGB texture's decoded colour)."""
        if not 0 <= i < len(self.levels):
            raise IndexError(f"level {i} out of range: this texture has {len(self.levels)} level(s)")
        off, w, h, d = (int(v) for v in self.table[i])
        x = self.data[4 * off:4 * (off + w * h * d)].reshape(d, h, w, 4)
        if self.dims == 1:
            return x[0, 0].copy()
        if self.dims == 2:
            return x[0, ::-1].copy()
        return x[:, ::-1].copy()

    def _repr_png_(self) -> bytes:
        """Jupyter shows a 2D texture's base level inline."""
        if self.dims != 2:
            return None  # Jupyter then falls back to repr()
        x = self.level(0)
        if self.srgb:  # shown as the image it was made from
            x[..., :3] = linear_to_srgb(x[..., :3])
        return png_bytes(to_rgba8(x))

    def __repr__(self) -> str:
        return (f"Texture({self.dims}D, size={self.size}, channels={self.channels}, "
                f"filter={self.filter!r}, wrap={self.wrap}, levels={len(self.levels)}"
                + (", srgb=True)" if self.srgb else ")"))
