"""Render textures: a framebuffer attachment sampled as a texture by a later draw, without a copy.

Stage: none (an input to a draw, like ``Texture``). ``Framebuffer.texture(name, ...)`` makes a
``RenderTexture`` whose base level IS the attachment's array (the one a draw writes and
``fb[name]`` returns): what one pass renders, the next one samples, as GL's
``glFramebufferTexture2D``. The sampling rules are ``Texture``'s (OpenGL's, texel centres at
(i + 0.5) / n, t = 0 at the bottom row, i.e. the attachment's LAST row); the texels are the
attachment's values as GL reads its formats: rgba8 and the normalized depth formats divided by
their maximum, float formats as they are, missing channels (0, 0, 1) as GL's R / RG / RGB
textures (r32f reads (r, 0, 0, 1), a depth attachment (d, 0, 0, 1)).

A depth attachment made with ``compare=`` is a shadow sampler (GLSL's ``sampler2DShadow``):
``pr.texture(u.shadow_map, pr.vec3(s, t, ref))`` returns the comparison result in [0, 1], each
texel compared with ``ref`` first and the results then filtered (2x2 PCF with "linear", as
llvmpipe does). The sampling code is ``pyraster.frontend.render_sampling``.

Mipmaps: levels above the base are a float32 copy made by ``generate_mipmaps()`` (GL's
``glGenerateMipmap``), only when asked: after the attachment is drawn again they are stale until
regenerated.
"""
from __future__ import annotations

from typing import Sequence, Union

import numpy as np

__all__ = ["RenderTexture", "SamplerSpec", "COMPARE_FUNCS"]

# Comparison codes as compiled code sees them: result = 1 where ``ref FUNC texel`` holds (GL's
# GL_TEXTURE_COMPARE_FUNC, with r = the reference, D = the texel: "lequal" passes where r <= D).
COMPARE_FUNCS = {"never": 0, "less": 1, "lequal": 2, "equal": 3, "gequal": 4, "greater": 5,
                 "notequal": 6, "always": 7}
_WRAPS = {"repeat": 0, "clamp": 1, "clamp_to_edge": 1, "mirror": 2, "mirrored_repeat": 2}
_FILTERS = {"nearest": 0, "linear": 1}
# texel scale and whether the reference is clamped to [0, 1] (GL does so for normalized formats)
_DTYPES = {np.dtype(np.uint8): 1.0 / 255.0, np.dtype(np.uint16): 1.0 / 65535.0,
           np.dtype(np.uint32): 1.0 / float((1 << 24) - 1), np.dtype(np.float32): 1.0,
           np.dtype(np.int32): 1.0}


class SamplerSpec:
    """What compiled code may assume about a render texture (the last element of its uniform):
    the filter, wrap codes (s, t), mip count above one, comparison code (-1: none), the texel
    scale (from the attachment's dtype) and whether the reference is clamped to [0, 1].
    ``pyraster.glsl`` gives it a Numba type carrying these values (a kernel variant each).

    >>> SamplerSpec(1, (1, 1), False, 2, 1.0, False)
    SamplerSpec(filter=1, wrap=(1, 1), mipmapped=False, compare=2, scale=1.0, clamp_ref=False)
    """

    __slots__ = ("filter", "wrap", "mipmapped", "compare", "scale", "clamp_ref")

    def __init__(self, filter: int, wrap: tuple, mipmapped: bool, compare: int, scale: float,
                 clamp_ref: bool) -> None:
        self.filter, self.wrap, self.mipmapped = int(filter), tuple(int(w) for w in wrap), bool(mipmapped)
        self.compare, self.scale, self.clamp_ref = int(compare), float(scale), bool(clamp_ref)

    def key(self) -> tuple:
        """The values as a tuple (what the compiled type is keyed on)."""
        return (self.filter, self.wrap, self.mipmapped, self.compare, self.scale, self.clamp_ref)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SamplerSpec) and self.key() == other.key()

    def __hash__(self) -> int:
        return hash(self.key())

    def __repr__(self) -> str:
        return (f"SamplerSpec(filter={self.filter}, wrap={self.wrap}, mipmapped={self.mipmapped}, "
                f"compare={self.compare}, scale={self.scale}, clamp_ref={self.clamp_ref})")


def _as_rgba(base: np.ndarray, scale: float) -> np.ndarray:
    """(H, W, C) texels as float64 RGBA the way the sampler reads them, rows bottom-up."""
    h, w, c = base.shape
    out = np.zeros((h, w, 4))
    out[..., 3] = 1.0
    out[..., :c] = base[::-1].astype(np.float64) * scale
    return out


def _halve2(level: np.ndarray) -> np.ndarray:
    """The next mip level of (h, w, 4): OpenGL's sizes (floor(n/2), at least 1), 2x2 means."""
    out = level
    for axis in (0, 1):
        n = out.shape[axis]
        if n > 1:
            m = n // 2
            out = 0.5 * (np.take(out, np.arange(0, 2 * m, 2), axis=axis)
                         + np.take(out, np.arange(1, 2 * m, 2), axis=axis))
    return out


class RenderTexture:
    """A framebuffer attachment as a 2D texture: made by ``Framebuffer.texture``, sampled with
    ``pr.texture(u.NAME, uv)`` (``texture_lod`` and ``texture_grad`` with mipmaps), or as a
    shadow sampler with ``pr.texture(u.NAME, pr.vec3(s, t, ref))`` when ``compare`` is given.

    Parameters
    ----------
    framebuffer : Framebuffer
    name : str
        The attachment: "color", "depth" or an extra render target (not ``knn_*``).
    filter : "linear" or "nearest"
    wrap : "repeat", "clamp" or "mirror", or one per axis (s, t)
    mipmap : bool
        Keep a mip chain, made by ``generate_mipmaps()`` (now, and again whenever asked).
    compare : None or one of ``COMPARE_FUNCS``
        A depth attachment only: comparison sampling (a shadow map).

    Attributes: ``framebuffer``, ``name``, ``array`` (the attachment itself: ``np.shares_memory
    (rt.array, fb[name])``), ``size`` (w, h), ``spec``, ``uniform`` (what compiled shaders receive:
    (base (H, W, C) view of the attachment, mip texels float32 (n*4,), mip table int64 (L, 4) of
    (offset, w, h, 1), size, spec)).
    """

    def __init__(self, framebuffer, name: str, filter: str = "linear",
                 wrap: Union[str, Sequence[str]] = "clamp", mipmap: bool = False,
                 compare: Union[None, str] = None) -> None:
        array = framebuffer[name]
        if name in ("knn_id", "knn_depth"):
            raise ValueError(f"attachment {name!r} holds K values per pixel; it cannot be sampled as a "
                             "texture")
        if not isinstance(filter, str) or filter.lower() not in _FILTERS:
            raise ValueError(f"render texture {name!r}: filter must be 'linear' or 'nearest', got {filter!r}")
        wraps = (wrap, wrap) if isinstance(wrap, str) else tuple(wrap)
        if len(wraps) != 2 or not all(isinstance(w, str) and w.lower() in _WRAPS for w in wraps):
            raise ValueError(f"render texture {name!r}: wrap must be 'repeat', 'clamp' or 'mirror', or a "
                             f"pair of those (s, t), got {wrap!r}")
        if not isinstance(mipmap, (bool, np.bool_)):
            raise TypeError(f"render texture {name!r}: mipmap must be True or False, got {mipmap!r}")
        if array.dtype == np.int32 and filter.lower() != "nearest":
            raise ValueError(f"render texture {name!r}: an r32i attachment (ids) can only be sampled "
                             "with filter='nearest' (GL's integer textures are never filtered)")
        code = -1
        if compare is not None:
            if name != "depth" and framebuffer.formats[name][0] not in ("r32f",):
                raise ValueError(f"render texture {name!r}: compare= needs the depth attachment (or an "
                                 "r32f one), as GL's depth-comparison textures")
            if compare not in COMPARE_FUNCS:
                raise ValueError(f"render texture {name!r}: compare must be one of "
                                 f"{sorted(COMPARE_FUNCS)}, got {compare!r}")
            if mipmap:
                raise ValueError(f"render texture {name!r}: a comparison (shadow) texture has no "
                                 "mipmaps here")
            code = COMPARE_FUNCS[compare]
        self.framebuffer = framebuffer
        self.name = name
        self.array = array
        self.size = (int(array.shape[1]), int(array.shape[0]))
        self.filter = filter.lower()
        self.wrap = tuple({0: "repeat", 1: "clamp", 2: "mirror"}[_WRAPS[w.lower()]] for w in wraps)
        self.mipmap = bool(mipmap)
        self.compare = compare
        scale = _DTYPES[array.dtype]
        normalized = array.dtype in (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.uint32))
        self.spec = SamplerSpec(_FILTERS[self.filter], tuple(_WRAPS[w] for w in self.wrap), self.mipmap,
                                code, scale, normalized)
        # (H, W) -> (H, W, 1): a view, the same memory; C-contiguous, so compiled code reads it flat
        self._base = array if array.ndim == 3 else array[:, :, None]
        self._mips = np.zeros(4, np.float32)
        self._table = np.array([[0, self.size[0], self.size[1], 1]], np.int64)
        self.uniform = (self._base, self._mips, self._table, self.size, self.spec)
        if self.mipmap:
            self.generate_mipmaps()

    @property
    def levels(self) -> list[tuple[int, int]]:
        """(w, h) of every level (one until ``generate_mipmaps``, when ``mipmap=True``)."""
        return [(int(r[1]), int(r[2])) for r in self._table]

    def generate_mipmaps(self) -> "RenderTexture":
        """Rebuild the levels above the base from the attachment's current contents (GL's
        ``glGenerateMipmap``): each texel the mean of the 2x2 below it, OpenGL's sizes."""
        if not self.mipmap:
            raise ValueError(f"render texture {self.name!r} was made with mipmap=False")
        level = _as_rgba(self._base, self.spec.scale)
        chain, table, off = [], [[0, self.size[0], self.size[1], 1]], 0
        while level.shape[0] > 1 or level.shape[1] > 1:
            level = _halve2(level)
            chain.append(level.reshape(-1))
            table.append([off, level.shape[1], level.shape[0], 1])
            off += level.shape[0] * level.shape[1]
        mips = np.concatenate(chain).astype(np.float32) if chain else np.zeros(4, np.float32)
        self._mips, self._table = mips, np.array(table, np.int64)
        self.uniform = (self._base, self._mips, self._table, self.size, self.spec)
        return self

    def __repr__(self) -> str:
        extra = f", compare={self.compare!r}" if self.compare else ""
        return (f"RenderTexture({self.name!r}, size={self.size}, filter={self.filter!r}, "
                f"wrap={self.wrap}, levels={len(self._table)}{extra})")
