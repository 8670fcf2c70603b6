"""Study 2, depth precision: two parallel floors a small distance apart, swept over the near plane
(and the far plane), for float32, 24-bit and 16-bit depth and for reversed-Z with float32.

The camera looks 45 degrees down at a floor 10 units below it; a second floor lies ``SEPARATION``
above the first. The lower floor is drawn first, then the upper (nearer) one with the depth test
"less" ("greater" for reversed-Z): wherever the two window depths round to the same stored value
the nearer floor loses (the worst drawing order). The measured fraction of lost pixels is set
beside two theory curves from the exact (float64, ray-cast) depths of both floors at each pixel:
the exact prediction (quantize both exact depths; the nearer one loses when its stored value is
not strictly nearer) and the resolution argument (``truth.predicted_z_fighting``).

Window depth is z_w = f (d - n) / (d (f - n)) for OpenGL's mapping: its slope n f / (d^2 (f - n))
shrinks with n, and near 1 (most of the scene) float32 is as coarse as 24 bits, so both fight as
n -> 0, and 16 bits long before. Reversed-Z (z_w = n (f - d) / (d (f - n)), clip depth zero to
one) puts far depths near 0, where float32 spacing shrinks with z_w itself: the relative spacing
stays about 2^-24 whatever n, and fighting disappears.
"""
from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np

from pyraster import scene, truth

from .common import StudyResult, metadata, pyplot, save_chart, write_table

EYE_HEIGHT = 10.0  # the camera is 10 units above the lower floor, looking 45 degrees down
SEPARATION = 0.01  # between the two floors: 1e-3 of the distances seen
FOVY = 40.0
CONFIGS = (("float32", False), ("depth24", False), ("depth16", False), ("float32", True))
FAR_AT_NEAR_SWEEP = 100.0
NEAR_AT_FAR_SWEEP = 1e-3
COLORS = ((1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0))  # lower floor red, upper (nearer) green


def floors(separation: float = SEPARATION) -> list[truth.Rectangle]:
    """The lower floor (y = 0) and the upper one (y = separation), larger than the view."""
    return [truth.Rectangle((0.0, y, -13.0), (15.0, 0.0, 0.0), (0.0, 0.0, -12.0))
            for y in (0.0, separation)]


def camera() -> np.ndarray:
    """The view matrix: eye EYE_HEIGHT above the lower floor, looking 45 degrees down."""
    return scene.look_at((0.0, EYE_HEIGHT, 0.0), (0.0, 0.0, -EYE_HEIGHT))


@functools.lru_cache(maxsize=None)
def _program():
    """The floors' program, in float64: the study measures the buffer's precision, not the
    interpolation's (the float32 tier's depth is within 2 float32 ulps of it; study 7 compares
    the tiers)."""
    from pyraster.shaders import unlit

    return unlit.program_uniform_color.with_precision("float64")


def measure(near: float, far: float, depth_format: str, reversed_z: bool, size: int,
            separation: float = SEPARATION) -> dict[str, Any]:
    """Render the two floors once; the measured and predicted fraction of z-fighting pixels.

    Returns a row: near, far, format, method, measured, exact (prediction from quantized exact
    depths), expected (resolution theory) and the number of pixels where the upper floor is seen.
    """
    import pyraster as pr

    view = camera()
    proj = scene.perspective(FOVY, 1.0, near, far, reversed_z=reversed_z)
    shapes = floors(separation)
    fb = pr.Framebuffer(size, size, color="rgba8", depth=depth_format)
    fb.clear((0.0, 0.0, 0.0, 0.0), depth=0.0 if reversed_z else 1.0)
    opts = dict(depth_func="greater" if reversed_z else "less",
                clip_depth="zero_to_one" if reversed_z else "negative_one_to_one")
    for rect, color in zip(shapes, COLORS):
        pos, _ = rect.corners()
        pr.draw(fb, _program(), {"position": pos}, np.array([[0, 1, 2], [0, 2, 3]]),
                {"mvp": proj @ view, "color": color}, **opts)
    drawn = np.where(fb.color[..., 1] > 0, 1, np.where(fb.color[..., 0] > 0, 0, -1))
    # Theory from the exact depths of both floors at every pixel centre, each cast alone.
    d_lo = truth.cast(shapes[:1], view, proj, size, size).distance[..., 0]
    d_hi = truth.cast(shapes[1:], view, proj, size, size).distance[..., 0]
    both = np.isfinite(d_lo) & np.isfinite(d_hi)
    nearer = np.where(both, 1, -1)  # the upper floor is nearer wherever both are hit
    z_hi = truth.window_depth(d_hi[both], near, far, reversed_z)
    z_lo = truth.window_depth(d_lo[both], near, far, reversed_z)
    exact, expected = truth.predicted_z_fighting(z_hi, z_lo, depth_format, reversed_z)
    return {"near": near, "far": far, "format": depth_format,
            "method": "reversed-Z" if reversed_z else "standard",
            "measured": truth.z_fight_fraction(drawn, nearer), "exact": exact,
            "expected": expected, "pixels": int(both.sum())}


def _label(fmt: str, rev: bool) -> str:
    return f"{fmt}{' reversed-Z' if rev else ''}"


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Sweep near (far = 100) and far (near = 1e-3) for every depth configuration."""
    size = 48 if quick else 256
    nears = np.logspace(-5, 0, 6 if quick else 16)
    fars = np.logspace(np.log10(30.0), 7, 4 if quick else 10)
    res = StudyResult("depth")
    for fmt, rev in CONFIGS:
        for n in nears:
            res.rows.append({"sweep": "near", **measure(float(n), FAR_AT_NEAR_SWEEP, fmt, rev, size)})
        for f in fars:
            res.rows.append({"sweep": "far", **measure(NEAR_AT_FAR_SWEEP, float(f), fmt, rev, size)})
    meta = metadata(quick)
    notes = [f"{size}x{size} pixels; floors {SEPARATION} apart, {EYE_HEIGHT} below the eye, seen at "
             "45 degrees (eye depths 11 to 24); the lower floor drawn first",
             "measured: fraction of pixels where the nearer floor lost; exact: predicted by "
             "quantizing the exact float64 depths; expected: mean of max(0, 1 - dz/step)"]
    res.files += write_table(out_dir, "depth", res.rows, "Study 2: depth precision (z-fighting)",
                             meta, notes)
    plt = pyplot()
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        for ax, sweep, key in ((axes[0], "near", "near"), (axes[1], "far", "far")):
            for k, (fmt, rev) in enumerate(CONFIGS):
                rows = [r for r in res.rows if r["sweep"] == sweep and r["format"] == fmt
                        and (r["method"] == "reversed-Z") == rev]
                x = [r[key] for r in rows]
                c = f"C{k}"
                ax.plot(x, [r["expected"] for r in rows], "-", color=c, alpha=0.6)
                ax.plot(x, [r["exact"] for r in rows], ":", color=c)
                mk = "oxs^"[k]  # float32 and 24 bits coincide at OpenGL's mapping: tell them apart
                ax.plot(x, [r["measured"] for r in rows], mk, color=c, label=_label(fmt, rev),
                        ms=10 if k == 0 else 7, mfc="none" if k == 0 else c)
            ax.set_xscale("log")
            ax.set_xlabel(f"{key} plane distance" + (f" (far = {FAR_AT_NEAR_SWEEP:g})" if key == "near"
                                                      else f" (near = {NEAR_AT_FAR_SWEEP:g})"))
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel("fraction of pixels where the nearer floor loses")
        axes[0].legend(title="marks: measured; line: theory;\ndotted: exact prediction", fontsize=8,
                       title_fontsize=8, loc="center left")
        fig.suptitle(f"Depth precision: floors {SEPARATION} apart at distance 11-24")
        res.files.append(save_chart(fig, out_dir, "depth"))
    return res
