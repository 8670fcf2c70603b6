"""Framebuffer: the attachments a draw writes into, and the resolve of anti-aliased samples.

Stage: output storage (the output merger writes here; see ``raster.py``). Images are stored with
row 0 at the top, as numpy and image files expect:

- ``color`` : (H, W, 4) uint8 (``"rgba8"``, the default) or float32 (``"rgba32f"``)
- ``depth`` : (H, W) float32 (``"float32"``, the default), uint32 holding 24-bit unsigned normalized
  values (``"depth24"``), uint16 (``"depth16"``), or absent (``None``).
- further named attachments (several render targets, GL's ``layout(location = N)`` outputs),
  each with its own format: ``"rgba8"``, ``"r32f"``, ``"rg32f"``, ``"rgb32f"``, ``"rgba32f"``,
  ``"r32i"``: (H, W) for one channel, (H, W, C) otherwise; ``fb["name"]`` reads one.

Anti-aliasing. With ``samples=4`` (MSAA) or ``supersample=f`` (SSAA) draws write per-sample
storage (``fb.sample_data(name)``: (H*f, W*f, S[, C]) with S = samples) and every draw ends with
``resolve()``, which fills the (H, W) images: colour-like attachments average their samples (a
box filter), ids and depths take the value of one sample, the one with the smallest depth (the
fragment nearest the camera), so ids never mix and ids, depths and normals of a pixel agree.

This module does no rendering; it owns allocation, clearing, format conversion, resolve and display.
"""
from __future__ import annotations

import dataclasses
from typing import Mapping, Optional, Sequence, Union

import numpy as np
from numba import njit

from ..resources.colorspace import srgb8, srgb_to_linear
from ..resources.images import png_bytes, save_image
from ..resources.render_textures import RenderTexture
from ..stages import parallel

MAX_SIZE = 32768  # per side; keeps window coordinates well inside the guard band's exact range
MAX_SUPERSAMPLE = 16  # per axis; 256 samples a pixel is already far past visible benefit
MSAA_SAMPLES = (1, 4)  # the standard 4x pattern (raster.MSAA4_POSITIONS); others have no fixed layout

COLOR_FORMATS = {"rgba8": np.uint8, "rgba32f": np.float32}
DEPTH_FORMATS = {"float32": np.float32, "depth24": np.uint32, "depth16": np.uint16}
DEPTH_MAX = {"float32": 1.0, "depth24": float((1 << 24) - 1), "depth16": float((1 << 16) - 1)}
# Attachment formats: numpy dtype and channel count (as GL's internal formats).
ATTACHMENT_FORMATS = {"rgba8": (np.uint8, 4), "r32f": (np.float32, 1), "rg32f": (np.float32, 2),
                      "rgb32f": (np.float32, 3), "rgba32f": (np.float32, 4), "r32i": (np.int32, 1)}
RESOLVE_MODES = ("average", "nearest")

# Built-in outputs (computed by the tile kernel, no user shader needed): format, clear value, and
# resolve. Ids clear to -1 (nothing drawn), linear depth to +inf (nothing at any distance).
BUILTIN_OUTPUTS = {
    "triangle_id": ("r32i", -1, "nearest"),   # index of the user's input triangle
    "draw_id": ("r32i", -1, "nearest"),       # draw(..., draw_id=N)
    "depth_linear": ("r32f", np.inf, "nearest"),  # eye-space distance along the view axis
    "depth_window": ("r32f", 1.0, "nearest"),  # window depth in [0, 1], as the depth test sees it
    "depth_ndc": ("r32f", 1.0, "nearest"),    # NDC z in [-1, 1]
    "normal": ("rgb32f", 0.0, "nearest"),     # eye-space unit face normal
    "uv": ("rg32f", 0.0, "nearest"),          # the "uv" attribute, perspective-correct
    "barycentric": ("rgb32f", 0.0, "nearest"),  # perspective-correct, of the input triangle
}
K_NEAREST_OUTPUTS = ("knn_id", "knn_depth")  # written together by the output "knn"


@dataclasses.dataclass(frozen=True)
class Attachment:
    """An extra render target: its format, clear value and how anti-aliased samples resolve.

    Parameters
    ----------
    format : {"rgba8", "r32f", "rg32f", "rgb32f", "rgba32f", "r32i"}
    clear : float, optional
        Value every channel is cleared to: default -1 for ``r32i``, 0 for the others (the
        built-in outputs have their own, see ``BUILTIN_OUTPUTS``).
    resolve : {"average", "nearest"}, optional
        Anti-aliasing resolve: the mean of the samples (box filter), or the value of the sample
        nearest the camera. Default "nearest" for ``r32i`` and built-in outputs, "average" otherwise.

    Examples
    --------
    >>> Attachment("rgb32f", resolve="nearest")
    Attachment(format='rgb32f', clear=None, resolve='nearest')
    """
    format: str
    clear: Optional[float] = None
    resolve: Optional[str] = None


def check_size(name: str, v) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise TypeError(f"{name} must be an int, got {type(v).__name__}")
    v = int(v)
    if not 1 <= v <= MAX_SIZE:
        raise ValueError(f"{name} must be between 1 and {MAX_SIZE}, got {v}")
    return v


def _attachment_spec(name: str, spec) -> tuple[str, float, str]:
    """(format, clear, resolve) of one attachment given as a format string or an Attachment."""
    if not isinstance(name, str) or not name.isidentifier() or name in ("color", "depth"):
        raise ValueError(f"attachment name {name!r} must be an identifier other than 'color' and 'depth'")
    fmt0, clear0, res0 = BUILTIN_OUTPUTS.get(name, (None, None, None))
    if spec is None and fmt0 is not None:
        spec = Attachment(fmt0)
    if isinstance(spec, str):
        spec = Attachment(spec)
    if not isinstance(spec, Attachment):
        raise TypeError(f"attachment {name!r} must be a format string or a pyraster.Attachment, "
                        f"got {type(spec).__name__}")
    if spec.format not in ATTACHMENT_FORMATS:
        raise ValueError(f"attachment {name!r}: format must be one of {sorted(ATTACHMENT_FORMATS)}, "
                         f"got {spec.format!r}")
    if fmt0 is not None and spec.format != fmt0:
        raise ValueError(f"attachment {name!r} holds a built-in output of format {fmt0!r}, "
                         f"got {spec.format!r}")
    integer = spec.format == "r32i"
    clear = spec.clear
    if clear is None:
        clear = clear0 if clear0 is not None else (-1 if integer else 0.0)
    if isinstance(clear, bool) or not isinstance(clear, (int, float, np.integer, np.floating)):
        raise TypeError(f"attachment {name!r}: clear must be a number, got {type(clear).__name__}")
    if integer and (not float(clear).is_integer() or not -2**31 <= clear < 2**31):
        raise ValueError(f"attachment {name!r}: an r32i clear value must be a 32-bit integer, got {clear!r}")
    if spec.format == "rgba8" and not 0.0 <= clear <= 1.0:
        raise ValueError(f"attachment {name!r}: an rgba8 clear value must be in [0, 1], got {clear!r}")
    resolve = spec.resolve or res0 or ("nearest" if integer else "average")
    if resolve not in RESOLVE_MODES:
        raise ValueError(f"attachment {name!r}: resolve must be one of {RESOLVE_MODES}, got {resolve!r}")
    if integer and resolve != "nearest":
        raise ValueError(f"attachment {name!r}: r32i attachments (ids) resolve by 'nearest', "
                         "never by averaging")
    return spec.format, clear, resolve


class Framebuffer:
    """Colour and depth attachments of one size, optional extra render targets and anti-aliasing.

    Parameters
    ----------
    width, height : int
        Size in pixels, 1 to 32768 each (after resolve; supersampled storage is ``f`` times larger).
    color : {"rgba8", "rgba32f"}
        Colour format: unsigned normalized 8-bit (clamped to [0, 1], ``rint(c * 255)``; NaN gives 0)
        or float32.
    depth : {"float32", "depth24", "depth16"} or None
        Depth format; None for no depth attachment (draws must then disable the depth test).
    attachments : mapping of name to format or Attachment, or a sequence of built-in names
        Extra render targets, written by fragment shaders with several outputs or by built-in
        outputs (``BUILTIN_OUTPUTS``: ``triangle_id``, ``draw_id``, ``depth_linear``,
        ``depth_window``, ``depth_ndc``, ``normal``, ``uv``, ``barycentric``); a built-in name
        alone gets its own format.
    samples : {1, 4}
        Multisampling: 4 gives MSAA with the standard 4x sample positions (coverage and depth per
        sample, the fragment shader run once per pixel).
    supersample : int
        Supersampling factor per axis (1 to 16): everything is rendered at f times the size and
        resolved with a box filter.
    k_nearest : int
        With K > 0, the attachments ``knn_id`` (H, W, K) int32 and ``knn_depth`` (H, W, K) float32
        hold the K nearest fragments of each pixel (draw output ``"knn"``), nearest first.
    stencil : bool
        An 8-bit stencil buffer, ``fb.stencil`` uint8, for ``draw(..., stencil=
        pr.Stencil(...))``; cleared by ``clear(..., stencil=0)``. One value per sample, as GL's,
        never resolved: (H, W) single-sampled, (H, W, 4) with ``samples=4``, (f H, f W) with
        ``supersample=f`` and (f H, f W, 4) with both (the shape of ``sample_data`` without a
        sample axis of length 1).
    srgb : bool
        An sRGB colour attachment (``rgba8`` only), as GL_SRGB8_ALPHA8 with GL_FRAMEBUFFER_SRGB
        enabled: shaders write linear colour, which is encoded to sRGB on write (RGB; alpha stays
        linear); blending decodes the stored colour and blends in linear; the clear colour is
        given in linear and the anti-aliasing resolve averages in linear. ``color`` holds the
        encoded bytes, ready to display or save.

    Examples
    --------
    >>> fb = Framebuffer(4, 2)
    >>> fb.color.shape, fb.depth.dtype
    ((2, 4, 4), dtype('float32'))
    >>> fb = Framebuffer(4, 2, attachments=("triangle_id", "depth_linear"), samples=4)
    >>> int(fb["triangle_id"][0, 0]), float(fb["depth_linear"][0, 0]), fb.sample_data("triangle_id").shape
    (-1, inf, (2, 4, 4))
    """

    def __init__(self, width: int, height: int, color: str = "rgba8",
                 depth: Optional[str] = "float32",
                 attachments: Union[Mapping[str, Union[str, Attachment]], Sequence[str], None] = None,
                 samples: int = 1, supersample: int = 1, k_nearest: int = 0, stencil: bool = False,
                 srgb: bool = False) -> None:
        self.width = check_size("width", width)
        self.height = check_size("height", height)
        if color not in COLOR_FORMATS:
            raise ValueError(f"color format must be one of {sorted(COLOR_FORMATS)}, got {color!r}")
        if depth is not None and depth not in DEPTH_FORMATS:
            raise ValueError(f"depth format must be one of {sorted(DEPTH_FORMATS)} or None, got {depth!r}")
        for name, v in (("samples", samples), ("supersample", supersample), ("k_nearest", k_nearest)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"{name} must be an int, got {type(v).__name__}")
        if samples not in MSAA_SAMPLES:
            raise ValueError(f"samples must be one of {MSAA_SAMPLES}, got {samples}")
        if not 1 <= supersample <= MAX_SUPERSAMPLE:
            raise ValueError(f"supersample must be between 1 and {MAX_SUPERSAMPLE}, got {supersample}")
        if (self.width * supersample > MAX_SIZE) or (self.height * supersample > MAX_SIZE):
            raise ValueError(f"{self.width}x{self.height} supersampled {supersample}x exceeds "
                             f"{MAX_SIZE} a side")
        if not 0 <= k_nearest <= 64:
            raise ValueError(f"k_nearest must be between 0 and 64, got {k_nearest}")
        if k_nearest and (samples > 1 or supersample > 1):
            raise ValueError("k_nearest collects fragments per pixel centre; it cannot be combined "
                             "with samples or supersample")
        if not isinstance(stencil, (bool, np.bool_)):
            raise TypeError(f"stencil must be a bool, got {stencil!r}")
        if not isinstance(srgb, (bool, np.bool_)):
            raise TypeError(f"srgb must be True or False, got {srgb!r}")
        if srgb and color != "rgba8":
            raise ValueError(f"srgb=True needs the 8-bit colour format 'rgba8' (as GL_SRGB8_ALPHA8), "
                             f"got color={color!r}; a float framebuffer holds linear values")
        self.color_format = color
        self.srgb = bool(srgb)
        self.depth_format = depth
        self.samples = int(samples)
        self.supersample = int(supersample)
        self.k_nearest = int(k_nearest)
        if attachments is None:
            attachments = {}
        if not isinstance(attachments, Mapping):
            if isinstance(attachments, str) or not all(isinstance(a, str) for a in attachments):
                raise TypeError("attachments must be a mapping of name to format, or a sequence of "
                                "built-in output names")
            attachments = {a: None for a in attachments}
        # name -> (format, clear, resolve); "color" and "depth" are the fixed attachments
        self.formats: dict[str, tuple[str, float, str]] = {
            "color": (color, 0.0, "average")}
        if depth is not None:
            self.formats["depth"] = (depth, 1.0, "nearest")
        for name, spec in attachments.items():
            if name in K_NEAREST_OUTPUTS:
                raise ValueError(f"{name!r} is made by k_nearest=K, not given as an attachment")
            self.formats[name] = _attachment_spec(name, spec)
        if k_nearest:
            self.formats["knn_id"] = ("r32i", -1, "nearest")
            self.formats["knn_depth"] = ("r32f", np.inf, "nearest")
        self.attachments: dict[str, np.ndarray] = {}
        self._samples: dict[str, np.ndarray] = {}  # per-sample storage when anti-aliased
        H, W = self.height, self.width
        for name, (fmt, _, _) in self.formats.items():
            shape, dtype = self._layout(name, fmt)
            self.attachments[name] = np.zeros((H, W) + shape, dtype)
            if self.antialiased:
                f = self.supersample
                self._samples[name] = np.zeros((H * f, W * f, self.samples) + shape, dtype)
        self.color = self.attachments["color"]
        self.depth = self.attachments.get("depth")
        # not an attachment: nothing writes it but the stencil test, and it never resolves
        shape = (H * self.supersample, W * self.supersample) + ((self.samples,) if self.samples > 1 else ())
        self.stencil: Optional[np.ndarray] = np.zeros(shape, np.uint8) if stencil else None
        self.clear()

    def _layout(self, name: str, fmt: str) -> tuple[tuple[int, ...], type]:
        if name == "color":
            return (4,), COLOR_FORMATS[fmt]
        if name == "depth":
            return (), DEPTH_FORMATS[fmt]
        if name in K_NEAREST_OUTPUTS:
            return (self.k_nearest,), ATTACHMENT_FORMATS[fmt][0]
        dtype, ch = ATTACHMENT_FORMATS[fmt]
        return (() if ch == 1 else (ch,)), dtype

    @property
    def antialiased(self) -> bool:
        """Whether draws write per-sample storage that ``resolve`` turns into the images."""
        return self.samples > 1 or self.supersample > 1

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width), as numpy."""
        return self.height, self.width

    def __getitem__(self, name: str) -> np.ndarray:
        """The (resolved) image of attachment ``name``: "color", "depth" or an extra one."""
        try:
            return self.attachments[name]
        except KeyError:
            raise KeyError(f"this framebuffer has no attachment {name!r}; "
                           f"it has {sorted(self.attachments)}") from None

    def texture(self, name: str = "color", filter: str = "linear", wrap="clamp", mipmap: bool = False,
                compare: Optional[str] = None) -> RenderTexture:
        """Attachment ``name`` as a texture for later draws, without a copy (render to texture):
        its base level is ``fb[name]`` itself, so what the next draws into it, the texture shows.
        ``compare`` (the depth attachment) makes a shadow sampler. A draw that writes an
        attachment it also samples raises an error (GL's feedback loop). See
        ``pyraster.resources.render_textures.RenderTexture``.

        >>> fb = Framebuffer(4, 2)
        >>> import numpy as np
        >>> np.shares_memory(fb.texture("depth", compare="lequal").uniform[0], fb.depth)
        True
        """
        return RenderTexture(self, name, filter=filter, wrap=wrap, mipmap=mipmap, compare=compare)

    def sample_data(self, name: str) -> np.ndarray:
        """Per-sample storage of ``name``: (H*f, W*f, samples, ...); the image itself when not
        anti-aliased."""
        if not self.antialiased:
            return self[name]
        self[name]
        return self._samples[name]

    def target(self, name: str) -> np.ndarray:
        """What a draw writes for ``name``: the per-sample storage, or the image itself."""
        return self._samples[name] if self.antialiased else self.attachments[name]

    def clear(self, color: Sequence[float] = (0.0, 0.0, 0.0, 0.0), depth: float = 1.0,
              stencil: int = 0) -> "Framebuffer":
        """Fill colour with ``color`` (RGBA in [0, 1]), depth with ``depth`` (in [0, 1]), the
        stencil buffer with ``stencil`` (an int in [0, 255]) and every other attachment with its
        clear value."""
        if (isinstance(stencil, (bool, np.bool_)) or not isinstance(stencil, (int, np.integer))
                or not 0 <= stencil <= 255):
            raise ValueError(f"clear stencil must be an int in [0, 255], got {stencil!r}")
        c = np.asarray(color, dtype=np.float64)
        if c.shape != (4,) or not np.all(np.isfinite(c)):
            raise ValueError(f"clear color must be 4 finite numbers, got {color!r}")
        if self.depth is not None:
            d = float(depth)
            if not 0.0 <= d <= 1.0:
                raise ValueError(f"clear depth must be in [0, 1], got {depth!r}")
        for arrays in (self.attachments, self._samples):
            if not arrays:
                continue
            col = arrays["color"]
            if self.color_format == "rgba8":
                px = np.rint(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)
                if self.srgb:  # as glClear with GL_FRAMEBUFFER_SRGB: the colour is encoded
                    px[:3] = srgb8(c[:3])
                # fill() on a one-word-per-pixel view is ~20x faster than broadcasting 4 bytes
                col.view(np.uint32).fill(px.view(np.uint32)[0])
            else:
                col[...] = c.astype(np.float32)
            if self.depth is not None:
                arrays["depth"].fill(self.encode_depth(d))
            if self.stencil is not None and arrays is self.attachments:
                self.stencil.fill(stencil)
            for name, (fmt, value, _) in self.formats.items():
                if name not in ("color", "depth"):
                    arrays[name].fill(np.rint(value * 255.0) if fmt == "rgba8" else value)
        return self

    def encode_depth(self, z):
        """Window depth in [0, 1] to this framebuffer's stored depth value (nearest, ties to even)."""
        m = DEPTH_MAX[self.depth_format]
        if self.depth_format == "float32":
            return np.float32(z)
        return np.rint(np.clip(z, 0.0, 1.0) * m).astype(self.depth.dtype)

    def resolve(self) -> "Framebuffer":
        """Turn the per-sample storage into the images (``draw`` calls this after each draw).

        A pixel's samples are its f x f supersamples times its MSAA samples. "average" attachments
        take their mean (rgba8: of the 8-bit values, rounded to nearest); "nearest" ones the value
        of the sample with the smallest stored depth (the lowest-numbered one on ties; sample 0
        without a depth attachment), the same sample for all of them.
        """
        if not self.antialiased:
            return self
        H, W, f = self.height, self.width, self.supersample

        pick = np.empty((H, W, 3), np.int64)  # storage row, column and sample of each pixel's pick
        if self.depth is None:  # the first sample
            pick[..., 0] = np.arange(H)[:, None] * f
            pick[..., 1] = np.arange(W)[None, :] * f
            pick[..., 2] = 0
        else:
            d = self._samples["depth"]
            parallel.run(_resolve_pick, d, f, pick, items=H, grain=64)
        for name, (_, _, mode) in self.formats.items():
            src = self._samples[name]
            src = src.reshape(src.shape[:3] + (-1,))
            out = self.attachments[name]
            out = out.reshape((H, W, -1))
            if mode == "nearest":
                parallel.run(_resolve_nearest, src, f, pick, out, items=H, grain=64)
            elif name == "color" and self.srgb:
                out[...] = _resolve_mean_srgb(self._samples[name], f)
            elif src.dtype == np.uint8:  # rgba8: whole pixels as 32-bit words
                parallel.run(_resolve_mean_rgba8, src.view(np.uint32)[..., 0], f,
                             out.view(np.uint32)[..., 0], items=H, grain=64)
            else:
                parallel.run(_resolve_mean, src, f, out, items=H, grain=64)
        return self

    def depth_values(self) -> np.ndarray:
        """Depth as float64 window depth in [0, 1], whatever the stored format: (H, W)."""
        if self.depth is None:
            raise ValueError("this framebuffer has no depth attachment")
        return self.depth.astype(np.float64) / DEPTH_MAX[self.depth_format]

    def image(self, name: str = "color") -> np.ndarray:
        """An attachment as (H, W, 4) uint8 for display: colour as it is (a float one clamped and
        rounded); others mapped to grey or colours (see ``visualize``)."""
        if name != "color":
            return visualize(self[name])
        if self.color_format == "rgba8":
            return self.color
        c = np.nan_to_num(self.color.astype(np.float64), nan=0.0)
        return np.rint(np.clip(c, 0.0, 1.0) * 255.0).astype(np.uint8)

    def save(self, path: str, name: str = "color") -> None:
        """Write an attachment (default the colour) to an image file (PNG recommended; other
        formats through imageio)."""
        save_image(path, self.image(name))

    def _repr_png_(self) -> bytes:
        return png_bytes(self.image())

    def __repr__(self) -> str:
        options = (("samples", self.samples), ("supersample", self.supersample),
                   ("k_nearest", self.k_nearest))
        extra = "".join(f", {k}={v!r}" for k, v in options if v > 1 or (k == "k_nearest" and v))
        extra += ", srgb=True" if self.srgb else ""
        names = [n for n in self.formats if n not in ("color", "depth")]
        return (f"Framebuffer({self.width}x{self.height}, color={self.color_format!r}, "
                f"depth={self.depth_format!r}" + (f", attachments={names}" if names else "") + extra + ")")


def visualize(a: np.ndarray) -> np.ndarray:
    """An auxiliary image as (H, W, 4) uint8 for viewing.

    Integer ids get a fixed pseudo-random colour each (-1, nothing drawn, is black); one float
    channel (depth) is mapped to grey, near white to far black, over its finite range; two to four
    float channels (normals, uv, barycentrics) as (x + 1) / 2 when any is negative, else as they are.
    """
    a = np.asarray(a)
    H, W = a.shape[:2]
    out = np.zeros((H, W, 4), np.uint8)
    out[..., 3] = 255
    if a.dtype.kind in "iu":
        ids = a if a.ndim == 2 else a[..., 0]
        h = (ids.astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(40)
        for c in range(3):
            out[..., c] = np.where(ids >= 0, 64 + ((h >> np.uint64(8 * c)) & np.uint64(0xFF)) % 192, 0)
        return out
    f = a.astype(np.float64)
    if f.ndim == 2:
        ok = np.isfinite(f)
        lo, hi = (f[ok].min(), f[ok].max()) if ok.any() else (0.0, 1.0)
        g = np.where(ok, 1.0 - (f - lo) / max(hi - lo, 1e-30) * 0.85, 0.0)
        out[..., :3] = np.rint(np.clip(g, 0, 1) * 255)[..., None].astype(np.uint8)
        return out
    f = np.nan_to_num(f, nan=0.0, posinf=0.0, neginf=0.0)
    if (f < 0).any():
        f = (f + 1.0) * 0.5
    ch = min(f.shape[2], 3)
    out[..., :ch] = np.rint(np.clip(f[..., :ch], 0, 1) * 255).astype(np.uint8)
    return out


def _resolve_mean_srgb(src: np.ndarray, f: int) -> np.ndarray:
    """(H, W, 4) uint8: the mean of each pixel's samples of the sRGB colour (H*f, W*f, S, 4),
    taken in linear (colour decoded, averaged, encoded again; alpha averaged as it is), as GL
    resolves sRGB samples with GL_FRAMEBUFFER_SRGB enabled."""
    Hf, Wf, S, _ = src.shape
    x = srgb_to_linear(np.arange(256) / 255.0)[src]  # a table: 256 decodes, not one per sample
    x[..., 3] = src[..., 3] / 255.0
    m = x.reshape(Hf // f, f, Wf // f, f, S, 4).mean(axis=(1, 3, 4))
    out = np.empty(m.shape, np.uint8)
    out[..., :3] = srgb8(m[..., :3])
    out[..., 3] = np.rint(m[..., 3] * 255.0)
    return out


# Resolve kernels, over a share of the output rows (``parallel.run``). Storage is (H*f, W*f, S, C):
# the samples of output pixel (y, x) are rows y*f .. y*f+f-1, columns x*f .. x*f+f-1, all S.

@njit(cache=True, nogil=True, error_model="numpy")
def _resolve_pick(part, nparts, depth, f, pick):
    """Per output pixel, the storage (row, column, sample) with the smallest depth: the first in
    the order rows, columns, samples on ties."""
    H, W = pick.shape[:2]
    S = depth.shape[2]
    for y in range(H * part // nparts, H * (part + 1) // nparts):
        for x in range(W):
            best = depth[y * f, x * f, 0]
            br, bc, bs = y * f, x * f, 0
            for r in range(y * f, y * f + f):
                for c in range(x * f, x * f + f):
                    for s in range(S):
                        v = depth[r, c, s]
                        if v < best:
                            best, br, bc, bs = v, r, c, s
            pick[y, x, 0] = br
            pick[y, x, 1] = bc
            pick[y, x, 2] = bs


@njit(cache=True, nogil=True, error_model="numpy")
def _resolve_nearest(part, nparts, src, f, pick, out):
    H, W, C = out.shape
    for y in range(H * part // nparts, H * (part + 1) // nparts):
        for x in range(W):
            r, q, s = pick[y, x, 0], pick[y, x, 1], pick[y, x, 2]
            for c in range(C):
                out[y, x, c] = src[r, q, s, c]


@njit(cache=True, nogil=True, error_model="numpy")
def _resolve_mean_rgba8(part, nparts, src, f, out):
    """Rounded mean of RGBA8 samples, exact in integers: (sum + n/2) // n per channel. Pixels are
    read as one 32-bit word (4 bytes, in memory order) and their bytes summed in registers."""
    H, W = out.shape
    S = src.shape[2]
    n = f * f * S
    h = n // 2
    # (t + h) // n as floor((t + h + 0.5) / n) by a multiplication: the half keeps the exact
    # quotient at least 0.5 / n away from an integer, far beyond the product's rounding error.
    rn = 1.0 / n
    for y in range(H * part // nparts, H * (part + 1) // nparts):
        for x in range(W):
            t0 = t1 = t2 = t3 = np.uint32(0)
            for fy in range(f):
                for fx in range(f):
                    for s in range(S):
                        w = src[y * f + fy, x * f + fx, s]
                        t0 += w & np.uint32(255)
                        t1 += (w >> np.uint32(8)) & np.uint32(255)
                        t2 += (w >> np.uint32(16)) & np.uint32(255)
                        t3 += w >> np.uint32(24)
            q0 = np.uint32((t0 + h + 0.5) * rn)  # truncation = floor: positive
            q1 = np.uint32((t1 + h + 0.5) * rn)
            q2 = np.uint32((t2 + h + 0.5) * rn)
            q3 = np.uint32((t3 + h + 0.5) * rn)
            out[y, x] = q0 | (q1 << np.uint32(8)) | (q2 << np.uint32(16)) | (q3 << np.uint32(24))


@njit(cache=True, nogil=True, error_model="numpy")
def _resolve_mean(part, nparts, src, f, out):
    """Mean in float64, samples summed in a fixed order (deterministic), stored as float32."""
    H, W, C = out.shape
    S = src.shape[2]
    n = f * f * S
    acc = np.empty((W, C), np.float64)
    for y in range(H * part // nparts, H * (part + 1) // nparts):
        acc[:] = 0.0
        for fy in range(f):
            for x in range(W):
                for fx in range(f):
                    for s in range(S):
                        for c in range(C):
                            acc[x, c] += src[y * f + fy, x * f + fx, s, c]
        for x in range(W):
            for c in range(C):
                out[y, x, c] = acc[x, c] / n
