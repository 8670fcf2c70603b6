"""Study 5, texture filtering: nearest, bilinear, and mipmapped (nearest-mipmap-nearest and
trilinear) on a checkerboard floor receding to the horizon, against a supersampled truth.

The floor repeats a 64x64 checkerboard texture (8 texels per check) 50 times each way; the camera
is 1 unit above it looking at the horizon. Near the camera the texture is magnified and every
filter is close; towards the horizon one pixel covers many checks, the true pixel (the mean of
an 8x8 grid of exact ray-cast samples, ``truth.render(samples=8)``) is grey, and a filter that
reads one spot of the base level (nearest, bilinear) returns black or white at random: aliasing.
Mipmaps read pre-averaged levels chosen from the screen-space derivatives of the texture
coordinates. Errors are over the whole image (sky included, where every method is exact);
``far_mean`` is the mean error over the upper half of the floor, where minification is strongest.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import pyraster as pr
from pyraster import scene, truth

from .common import StudyResult, interleaved_ms, median_ms, metadata, pyplot, save_chart, write_table

TEX = 64  # texels per side of the texture
CHECKS = 8  # checks per side of the texture
REPEAT = 50.0  # texture repeats across the floor, each way
FILTERS = {"nearest": ("nearest", False), "bilinear": ("linear", False),
           "nearest-mipmap": ("nearest", True), "trilinear": ("linear", True)}


def checker_texture() -> np.ndarray:
    """(TEX, TEX) uint8 luminance checkerboard, CHECKS x CHECKS squares, texel-aligned."""
    i = np.arange(TEX) // (TEX // CHECKS)
    return (((i[:, None] + i[None, :]) % 2) * 255).astype(np.uint8)


def floor() -> truth.Rectangle:
    """The floor: 100 x 100 units in the plane y = 0, the texture repeated REPEAT times."""
    return truth.Rectangle((0.0, 0.0, -50.0), (50.0, 0.0, 0.0), (0.0, 0.0, -50.0),
                           uv_repeat=(REPEAT, REPEAT))


def camera(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(view, projection): 1 unit above the floor, looking slightly down towards the horizon."""
    view = scene.look_at((0.0, 1.0, 0.0), (0.0, 0.6, -10.0))
    return view, scene.perspective(50.0, 1.0, 0.1, 200.0)


def supersampled_truth(size: int, samples: int = 8) -> np.ndarray:
    """The box-filtered true image (H, W, 4): each pixel the mean of samples^2 exact samples of
    the texture seen as a piecewise-constant function of (s, t) (texel k of n covers
    [k/n, (k+1)/n); row 0 of the image at the top, t = 1), with GL_REPEAT."""
    view, proj = camera(size)
    img = checker_texture().astype(np.float64) / 255.0

    def surface(h: truth.Hits) -> np.ndarray:
        st = np.nan_to_num(h.uv, nan=0.0)
        col = np.floor((st[..., 0] % 1.0) * TEX).astype(np.int64) % TEX
        row = (TEX - 1 - np.floor((st[..., 1] % 1.0) * TEX).astype(np.int64)) % TEX
        return np.repeat(img[row, col][..., None], 3, axis=-1)

    return truth.render([floor()], view, proj, size, size, samples=samples, surface=surface)


def measure(name: str, size: int, ref: np.ndarray, repeat: int = 0,
            keep_frame: bool = False) -> dict[str, Any]:
    """Error against ``ref`` (supersampled truth) and, with ``repeat`` > 0, median ms of one
    filter; with ``keep_frame`` the frame function too, as ``row["_frame"]``."""
    from pyraster.shaders import textured

    filt, mip = FILTERS[name]
    tex = pr.Texture(checker_texture(), filter=filt, mipmap=mip, wrap="repeat")
    view, proj = camera(size)
    pos, uv = floor().corners()
    fb = pr.Framebuffer(size, size, color="rgba32f")
    u = {"mvp": proj @ view, "texture": tex}
    idx = np.array([[0, 1, 2], [0, 2, 3]])

    def frame():
        fb.clear((0.0, 0.0, 0.0, 0.0))
        return pr.draw(fb, textured.program, {"position": pos, "uv": uv}, idx, u)

    frame()
    img = fb.color[..., :3].astype(np.float64)
    e = truth.errors(img, ref[..., :3])
    rows = np.nonzero(ref[..., 3].max(axis=1) > 0)[0]  # rows where the floor is seen
    far = np.zeros(ref.shape[:2], bool)
    if rows.size:
        top, bottom = rows.min(), rows.max()
        far[top:(top + bottom) // 2] = True
    e_far = truth.errors(img, ref[..., :3], far & (ref[..., 3] > 0))
    row = {"filter": name, "mean": e.mean, "max": e.max, "psnr": float(e.psnr), "wrong": e.wrong,
           "far_mean": e_far.mean}
    if repeat:
        row["ms"] = median_ms(frame, repeat)
    if keep_frame:
        row["_frame"] = frame
    return row


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Every filter: error against the supersampled truth, and median ms per frame."""
    size = 64 if quick else 256
    repeat = 3 if quick else 15
    ref = supersampled_truth(size, 4 if quick else 8)
    res = StudyResult("filtering")
    for name in FILTERS:
        res.rows.append(measure(name, size, ref, keep_frame=True))
    frames = [r.pop("_frame") for r in res.rows]
    for r, ms in zip(res.rows, interleaved_ms(frames, repeat)):
        r["ms"] = ms
    notes = [f"{size}x{size} pixels; truth: {4 if quick else 8}^2 exact samples per pixel; "
             f"{TEX}^2 checkerboard texture, {CHECKS}^2 checks, repeated {REPEAT:g}x",
             "ms: median per frame (clear + draw, rgba32f), the filters once per round in a "
             "rotating order"]
    res.files += write_table(out_dir, "filtering", res.rows, "Study 5: texture filtering",
                             metadata(quick), notes)
    plt = pyplot()
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for k, r in enumerate(res.rows):
            axes[0].plot(r["ms"], r["mean"], "o", color=f"C{k}", ms=9, label=r["filter"])
            axes[0].plot(r["ms"], r["far_mean"], "^", color=f"C{k}", ms=9)
        axes[0].set_xlabel("ms per frame (median)")
        axes[0].set_ylabel("mean |error| vs supersampled truth\n(circles: image, triangles: far half)")
        axes[0].grid(True, alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[1].imshow(ref[..., :3], interpolation="nearest")
        axes[1].set_title("supersampled truth")
        axes[1].axis("off")
        fig.suptitle("Texture filtering on a receding checkerboard")
        res.files.append(save_chart(fig, out_dir, "filtering"))
    return res
