"""Image regression testing: compare a rendered image with a golden PNG under a tolerance.

The ``image_regression`` fixture of the pytest plugin (module ``pyraster_pytest``, registered
through the ``pytest11`` entry point, so installing pyraster is enough) and a plain function for
any test runner. Semantics follow pytest-mpl:

- a pixel *differs* when one of its channels differs from the golden by more than ``tolerance``
  (0..255); the check fails when more than ``max_fraction`` of the pixels differ, or when the
  sizes differ;
- on failure the actual image, the golden and a diff image (differing pixels in red over a dimmed
  golden) are written to ``image_failures/`` next to the test file (or ``--pyraster-results-dir``)
  and the message gives the measured difference, the tolerance and the paths;
- ``pytest --pyraster-regen-goldens`` writes the goldens instead of comparing (review them by eye
  and commit them); a missing golden fails with the command that creates it;
- the ini options ``pyraster_image_tolerance`` and ``pyraster_image_max_fraction`` set the
  defaults of a project (``check(..., tolerance=, max_fraction=)`` still wins).

In a test::

    def test_teapot(image_regression):
        fb = render_my_teapot()
        image_regression.check(fb)                   # golden/test_teapot.png beside the test file
        image_regression.check(fb, "teapot_side", tolerance=3, max_fraction=0.01)

Anywhere else: ``assert_image_equal(fb, "golden/teapot.png")`` raises ``ImageMismatch`` (an
``AssertionError``) on a difference.
"""
from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

__all__ = ["ImageMismatch", "Comparison", "compare_images", "assert_image_equal", "ImageRegression",
           "TOLERANCE", "MAX_FRACTION"]

# Defaults that survive CPU differences: shaders calling C maths functions (pow, exp) may differ
# in their last bits between CPUs (see the README's reproducible profile), which moves an 8-bit
# channel by at most 1; coverage and everything else is exact and deterministic.
TOLERANCE = 2  # per channel, in 0..255
MAX_FRACTION = 0.001  # of the pixels may differ by more than TOLERANCE

ImageLike = Union[np.ndarray, "os.PathLike[str]", str, Any]  # Any: a Framebuffer (no import here)


class ImageMismatch(AssertionError):
    """The image does not match its golden (or the golden is missing)."""


@dataclasses.dataclass
class Comparison:
    """The result of ``compare_images``: ``ok`` and the measurements behind it."""
    ok: bool
    max_difference: int  # largest channel difference, 0..255 (-1 when the shapes differ)
    fraction_differing: float  # of the pixels, beyond the tolerance
    pixels_differing: int
    tolerance: int
    max_fraction: float
    shape_actual: tuple
    shape_expected: tuple
    diff: Optional[np.ndarray] = None  # (H, W, 3) uint8 visualisation, when the shapes agree

    def describe(self) -> str:
        if self.shape_actual != self.shape_expected:
            return f"image is {self.shape_actual}, golden is {self.shape_expected}"
        return (f"{self.pixels_differing} pixels ({100 * self.fraction_differing:.4g}%) differ by more "
                f"than {self.tolerance} (allowed: {100 * self.max_fraction:.4g}%); max channel "
                f"difference {self.max_difference}")


def as_image(image: ImageLike, what: str = "image") -> np.ndarray:
    """(H, W, 4) uint8 RGBA of a Framebuffer, an (H, W), (H, W, 3) or (H, W, 4) array (uint8, or
    float in [0, 1]), or an image file."""
    if hasattr(image, "image") and hasattr(image, "color"):  # a pyraster.Framebuffer
        a = np.asarray(image.image())
    elif isinstance(image, (str, os.PathLike)):
        import imageio.v3 as iio

        a = np.asarray(iio.imread(image))
    elif isinstance(image, np.ndarray):
        a = image
    else:
        raise TypeError(f"{what} must be a pyraster.Framebuffer, a numpy image or a file path, "
                        f"got {type(image).__name__}")
    if a.dtype.kind == "f":
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{what} has non-finite values")
        a = np.rint(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
    elif a.dtype != np.uint8:
        raise TypeError(f"{what} must be uint8 or float in [0, 1], got {a.dtype}")
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4) or 0 in a.shape:
        raise ValueError(f"{what} must be (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    if a.shape[2] == 3:
        a = np.concatenate([a, np.full(a.shape[:2] + (1,), 255, np.uint8)], axis=2)
    return a


def compare_images(actual: ImageLike, expected: ImageLike, tolerance: int = TOLERANCE,
                   max_fraction: float = MAX_FRACTION) -> Comparison:
    """Compare two images channel by channel (RGBA; RGB and grey images get an opaque alpha).

    Parameters
    ----------
    actual, expected : Framebuffer, array or path
    tolerance : int
        Largest channel difference (0..255) that does not count as a difference.
    max_fraction : float
        Fraction of the pixels, in [0, 1], allowed to differ by more than ``tolerance``.
    """
    if (isinstance(tolerance, bool) or not isinstance(tolerance, (int, np.integer))
            or not 0 <= tolerance <= 255):
        raise ValueError(f"tolerance must be an int in 0..255, got {tolerance!r}")
    if (isinstance(max_fraction, bool) or not isinstance(max_fraction, (int, float))
            or not 0.0 <= max_fraction <= 1.0):
        raise ValueError(f"max_fraction must be a number in [0, 1], got {max_fraction!r}")
    a = as_image(actual, "actual")
    e = as_image(expected, "expected")
    if a.shape != e.shape:
        return Comparison(False, -1, 1.0, a.shape[0] * a.shape[1], int(tolerance), float(max_fraction),
                          a.shape, e.shape)
    d = np.abs(a.astype(np.int16) - e.astype(np.int16)).max(axis=2)  # (H, W) per-pixel max channel
    bad = d > tolerance
    n_bad = int(bad.sum())
    frac = n_bad / d.size
    # The diff image: the golden dimmed to grey, differing pixels in red (brighter = larger).
    grey = (e[..., :3].astype(np.float64) @ [0.299, 0.587, 0.114]) * 0.3
    vis = np.repeat(grey[..., None], 3, axis=2)
    scale = 255.0 / max(int(d.max()), 1)
    vis[bad] = np.stack([128 + 127 * (d[bad] * scale / 255.0), np.zeros(n_bad), np.zeros(n_bad)], 1)
    diff = np.rint(vis).astype(np.uint8)
    return Comparison(frac <= max_fraction, int(d.max()), frac, n_bad, int(tolerance), float(max_fraction),
                      a.shape, e.shape, diff)


def _write_png(path: Path, image: np.ndarray) -> None:
    import imageio.v3 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image, extension=".png")


def assert_image_equal(actual: ImageLike, golden: Union[str, os.PathLike], *, tolerance: int = TOLERANCE,
                       max_fraction: float = MAX_FRACTION, results_dir: Union[str, os.PathLike, None] = None,
                       regenerate: bool = False) -> Comparison:
    """Check ``actual`` against the golden PNG at ``golden``; raise ``ImageMismatch`` if it differs.

    On failure ``NAME-actual.png``, ``NAME-expected.png`` and ``NAME-diff.png`` are written to
    ``results_dir`` (default: ``image_failures/`` beside the golden's folder) and the message says
    where. ``regenerate=True`` writes ``actual`` as the new golden instead of comparing.
    """
    __tracebackhide__ = True  # pytest shows the user's test line, not this helper's
    golden = Path(golden)
    img = as_image(actual, "actual")
    if regenerate:
        _write_png(golden, img)
        return Comparison(True, 0, 0.0, 0, int(tolerance), float(max_fraction), img.shape, img.shape)
    out = Path(results_dir) if results_dir is not None else golden.parent.parent / "image_failures"
    stem = golden.stem
    if not golden.is_file():
        _write_png(out / f"{stem}-actual.png", img)
        actual = out / (stem + "-actual.png")
        raise ImageMismatch(f"no golden image {golden}; the actual image is in {actual}\n"
                            "create the golden with: pytest --pyraster-regen-goldens (and review it)")
    c = compare_images(img, golden, tolerance, max_fraction)
    if not c.ok:
        written = [out / f"{stem}-actual.png", out / f"{stem}-expected.png"]
        _write_png(written[0], img)
        _write_png(written[1], as_image(golden))
        if c.diff is not None:
            written.append(out / f"{stem}-diff.png")
            _write_png(written[2], c.diff)
        raise ImageMismatch(f"image differs from {golden}: {c.describe()}\nwrote "
                            + ", ".join(str(p) for p in written))
    return c


class ImageRegression:
    """The ``image_regression`` fixture: ``check(image, name=None, tolerance=..., max_fraction=...)``.

    Goldens live in ``golden/NAME.png`` beside the test file (``NAME`` defaults to the test's name,
    parameters included); failures go to ``image_failures/`` beside the test file, or to
    ``--pyraster-results-dir``.
    """

    def __init__(self, test_dir: Path, test_name: str, regenerate: bool,
                 results_dir: Optional[Path], tolerance: int = TOLERANCE,
                 max_fraction: float = MAX_FRACTION) -> None:
        self.golden_dir = test_dir / "golden"
        self.results_dir = results_dir if results_dir is not None else test_dir / "image_failures"
        self.test_name = test_name
        self.regenerate = regenerate
        self.tolerance, self.max_fraction = tolerance, max_fraction
        self.regenerated: list[Path] = []

    def golden_path(self, name: Optional[str] = None) -> Path:
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name or self.test_name).strip("_")
        return self.golden_dir / f"{safe}.png"

    def check(self, image: ImageLike, name: Optional[str] = None, *, tolerance: Optional[int] = None,
              max_fraction: Optional[float] = None) -> Comparison:
        """Compare ``image`` with its golden; see ``assert_image_equal``."""
        __tracebackhide__ = True
        path = self.golden_path(name)
        c = assert_image_equal(image, path,
                               tolerance=self.tolerance if tolerance is None else tolerance,
                               max_fraction=self.max_fraction if max_fraction is None else max_fraction,
                               results_dir=self.results_dir, regenerate=self.regenerate)
        if self.regenerate:
            self.regenerated.append(path)
        return c
