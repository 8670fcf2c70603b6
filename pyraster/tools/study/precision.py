"""Study 7, precision: the float32 tier (``Program(precision="float32")``) against the float64
default, error against time, on the two scenes where float32 is known to break first.

1. The grazing plane of study 3: a square turned from facing the camera to 89 degrees, its
   texture coordinates interpolated perspective-correctly and compared with the ray-cast (s, t)
   at every pixel centre, in texels of a 1024-texel texture.
2. A scene far from the origin: the same square at 60 degrees whose texture coordinates start at
   an offset (a tiled texture on terrain whose coordinates grow with the distance from the world's
   origin, or a world-space position used as a varying). The fragment shader subtracts the offset
   in float64, so what is left is the interpolation's own rounding: float32 keeps 24 bits, so at
   an offset of 2^k the varying's step is 2^(k-24) and the error grows with the offset, while
   float64's does not until 2^29 times further.

Coverage is the same in both tiers (exact integer edge functions), so only interpolation is
compared; ``ms`` is the median frame (clear + draw) of each tier, timed interleaved.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import pyraster as pr
from pyraster import scene, truth

from .common import StudyResult, interleaved_ms, metadata, pyplot, save_chart, write_table
from .interpolation import FOVY, grid, tilted_square

TEXELS = 1024  # texture size the errors are expressed in
TOLERANCE = 1e-4  # texels: the perspective tolerance for the float32 tier
VISIBLE = 1.0 / 16  # texels: a bilinear filter's weights move by 1/16 (4 bits of the 8 in GL)
PLANE_ANGLE = 60.0  # degrees, for the far-from-origin scene


@pr.vertex
def offset_uv_vs(a, u):
    """Position to clip space; texture coordinates plus the scene's offset as the one varying."""
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))  # in clip coordinates
    return pos_clip, (pr.add(a.uv, u.offset),)


@pr.fragment
def offset_uv_fs(v, u):
    """The interpolated coordinates less the offset (in float64: what is left is the rounding of
    the interpolation), as red and green of an rgba32f target."""
    uv = pr.sub(v[0], u.offset)
    return (uv[0], uv[1], 0.0, 1.0)


PROGRAMS = {p: pr.Program(offset_uv_vs, offset_uv_fs, precision=p) for p in ("float64", "float32")}


def measure(angle_deg: float, offset: float, precision: str, size: int) -> dict[str, Any]:
    """The texture-coordinate error (texels of a ``TEXELS`` texture) of one tier on the square at
    ``angle_deg`` with coordinates offset by ``offset``; ``row["_frame"]`` draws it again."""
    rect = tilted_square(angle_deg)
    view = np.eye(4)
    proj = scene.perspective(FOVY, 1.0, 0.1, 20.0)
    pos, uv, faces = grid(rect, 1)
    fb = pr.Framebuffer(size, size, color="rgba32f")
    u = {"mvp": proj @ view, "offset": (float(offset), float(offset))}

    def frame():
        fb.clear((0.0, 0.0, 0.0, 0.0))
        return pr.draw(fb, PROGRAMS[precision], {"position": pos, "uv": uv}, faces, u)

    frame()
    hits = truth.cast([rect], view, proj, size, size)
    both = (hits.shape_id[..., 0] == 0) & (fb.color[..., 3] > 0)
    err = np.abs(fb.color[..., :2].astype(np.float64)[both] - hits.uv[..., 0, :][both]) * TEXELS
    return {"angle": float(angle_deg), "offset": float(offset), "precision": precision,
            "pixels": int(both.sum()), "mean_texels": float(err.mean()) if err.size else 0.0,
            "max_texels": float(err.max()) if err.size else 0.0, "_frame": frame}


def breaking_point(rows: list[dict[str, Any]], key: str, limit: float) -> "float | None":
    """The smallest ``key`` value whose max error exceeds ``limit``, None when none does."""
    over = [r[key] for r in rows if r["max_texels"] > limit]
    return min(over) if over else None


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Both scenes in both tiers: errors, frame times, and where float32 breaks."""
    size = 64 if quick else 512
    repeat = 3 if quick else 15
    angles = (0, 60, 85, 89) if quick else (0, 30, 60, 75, 80, 85, 88, 89)
    offsets = ((0.0, 1e2, 1e4, 1e6) if quick else
               (0.0, 1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7))
    res = StudyResult("precision")
    for precision in PROGRAMS:
        res.rows += [dict(measure(a, 0.0, precision, size), scene="grazing") for a in angles]
        res.rows += [dict(measure(PLANE_ANGLE, d, precision, size), scene="far") for d in offsets]
    frames = [r.pop("_frame") for r in res.rows]
    for r, ms in zip(res.rows, interleaved_ms(frames, repeat)):
        r["ms"] = ms
    for precision in PROGRAMS:
        for name, key in (("grazing", "angle"), ("far", "offset")):
            rows = [r for r in res.rows if r["scene"] == name and r["precision"] == precision]
            for limit, what in ((TOLERANCE, f"{TOLERANCE:g} texel"), (VISIBLE, "1/16 texel")):
                at = breaking_point(rows, key, limit)
                unit = " degrees" if key == "angle" else ""
                res.notes.append(f"{precision}, {name}: max error over {what} "
                                 + (f"from {key} {at:g}{unit}" if at is not None
                                    else f"nowhere up to {key} {max(r[key] for r in rows):g}{unit}"))
    ms = {p: float(np.median([r["ms"] for r in res.rows if r["precision"] == p])) for p in PROGRAMS}
    res.notes.append(f"median ms per frame over all rows: float64 {ms['float64']:.3f}, "
                     f"float32 {ms['float32']:.3f}")
    notes = [f"{size}x{size} pixels, rgba32f target; errors in texels of a {TEXELS}-texel texture "
             f"over the pixels covered; the far scene's square at {PLANE_ANGLE:g} degrees",
             "ms: median per frame (clear + draw), every candidate once per round in a rotating "
             "order"] + res.notes
    res.files += write_table(out_dir, "precision", res.rows,
                             "Study 7: float32 against float64 interpolation", metadata(quick), notes)
    chart(res, out_dir)
    return res


def chart(res: StudyResult, out_dir: Path) -> None:
    """Error against angle, error against offset, and error against ms, for both tiers."""
    plt = pyplot()
    if plt is None:
        return
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for k, precision in enumerate(PROGRAMS):
        style = dict(color=f"C{k}", label=precision, marker="o" if k == 0 else "s")
        for ax, name, key in ((axes[0], "grazing", "angle"), (axes[1], "far", "offset")):
            rows = [r for r in res.rows if r["scene"] == name and r["precision"] == precision]
            xs = [max(r[key], 0.1) if key == "offset" else r[key] for r in rows]
            ax.plot(xs, [max(r["max_texels"], 1e-12) for r in rows], **style)
        rows = [r for r in res.rows if r["precision"] == precision]
        axes[2].scatter([r["ms"] for r in rows], [max(r["max_texels"], 1e-12) for r in rows],
                        color=f"C{k}", label=precision)
    axes[1].set_xscale("log")
    axes[0].set_xlabel("angle between the plane's normal and the view axis (degrees)")
    axes[1].set_xlabel("offset of the texture coordinates (0 drawn at 0.1)")
    axes[2].set_xlabel("ms per frame (median)")
    for ax in axes:
        ax.set_yscale("log")
        ax.set_ylabel("max error (texels)")
        for limit, what in ((TOLERANCE, "1e-4 texel"), (VISIBLE, "1/16 texel")):
            ax.axhline(limit, color="grey", lw=0.8, ls=":")
            ax.annotate(what, (0.01, limit), xycoords=("axes fraction", "data"), fontsize=7)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("float32 against float64 interpolation: error and time")
    res.files.append(save_chart(fig, out_dir, "precision"))
