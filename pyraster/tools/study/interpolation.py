"""Study 3, interpolation: affine (screen-space linear) against perspective-correct texture
coordinates on a plane tilted to growing grazing angles.

A 2-triangle square (or one subdivided into a grid) is turned about its horizontal axis by an
angle from 0 (facing the camera) towards 85 degrees (seen almost edge-on); its texture
coordinates are drawn as colour into an rgba32f framebuffer and compared with the exact (s, t)
of the ray-cast plane at every pixel centre, in texels of a 256-texel texture. Perspective-correct
interpolation (a/w and 1/w, linear in screen space, then divided) is exact up to rounding at
every angle; affine interpolation is exact only when w is constant over a triangle (facing the
camera) and its error grows with the spread of depth across each triangle -- with the angle,
and with the triangle's size, which is why subdividing the mesh is the old cure.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import pyraster as pr
from pyraster import scene, truth

from .common import StudyResult, interleaved_ms, median_ms, metadata, pyplot, save_chart, write_table

TEXELS = 256  # texture size the errors are expressed in
DISTANCE = 3.0  # from the eye to the plane's centre
HALF = 1.2  # half side of the square
FOVY = 50.0


@pr.vertex
def uv_vs(a, u):
    """Position to clip space; the texture coordinates as the only varying."""
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))  # in clip coordinates
    return pos_clip, (a.uv,)


@pr.fragment
def uv_fs(v, u):
    """The interpolated (s, t) written as red and green (rgba32f keeps them exact to float32)."""
    uv = v[0]
    return (uv[0], uv[1], 0.0, 1.0)  # the interpolated texture coordinates, as colour


# float64: the error of the interpolation mode itself (the float32 tier's: study 7, precision)
PERSPECTIVE = pr.Program(uv_vs, uv_fs, precision="float64")
AFFINE = pr.Program(uv_vs, uv_fs, interpolation="affine", precision="float64")


def tilted_square(angle_deg: float) -> truth.Rectangle:
    """The square turned by ``angle_deg`` about the horizontal axis through its centre."""
    a = np.radians(angle_deg)
    return truth.Rectangle((0.0, 0.0, -DISTANCE), (HALF, 0.0, 0.0),
                           (0.0, HALF * np.cos(a), -HALF * np.sin(a)))


def grid(rect: truth.Rectangle, cells: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions, uvs, faces) of ``rect`` split into cells x cells squares (2 triangles each)."""
    c, u, v = (np.asarray(x, dtype=np.float64) for x in (rect.center, rect.u_axis, rect.v_axis))
    t = np.linspace(-1.0, 1.0, cells + 1)
    b, a = np.meshgrid(t, t, indexing="ij")
    pos = c + a.reshape(-1, 1) * u + b.reshape(-1, 1) * v
    uv = np.stack([(a.ravel() + 1) / 2, (b.ravel() + 1) / 2], -1)
    return pos, uv, scene.grid_faces(cells, cells)


def measure(angle_deg: float, mode: str, size: int, cells: int = 1, repeat: int = 0,
            keep_frame: bool = False) -> dict[str, Any]:
    """Texture-coordinate error (texels) of one interpolation mode at one angle; with ``repeat``
    > 0 also the median ms per frame (clear + draw); with ``keep_frame`` the frame function
    too, as ``row["_frame"]`` (for interleaved timing)."""
    prog = AFFINE if mode == "affine" else PERSPECTIVE
    rect = tilted_square(angle_deg)
    view = np.eye(4)  # the eye at the origin looking down -z
    proj = scene.perspective(FOVY, 1.0, 0.1, 20.0)
    pos, uv, faces = grid(rect, cells)
    fb = pr.Framebuffer(size, size, color="rgba32f")
    u = {"mvp": proj @ view}

    def frame():
        fb.clear((0.0, 0.0, 0.0, 0.0))
        return pr.draw(fb, prog, {"position": pos, "uv": uv}, faces, u)

    frame()
    hits = truth.cast([rect], view, proj, size, size)
    both = (hits.shape_id[..., 0] == 0) & (fb.color[..., 3] > 0)
    err = np.abs(fb.color[..., :2].astype(np.float64)[both] - hits.uv[..., 0, :][both]) * TEXELS
    row = {"angle": float(angle_deg), "mode": mode, "cells": cells, "pixels": int(both.sum()),
           "mean_texels": float(err.mean()) if err.size else 0.0,
           "max_texels": float(err.max()) if err.size else 0.0}
    if repeat:
        row["ms"] = median_ms(frame, repeat)
    if keep_frame:
        row["_frame"] = frame
    return row


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Error and cost of both modes over the angles, for the 2-triangle square and an 8x8 grid."""
    size = 64 if quick else 256
    repeat = 3 if quick else 15
    angles = (0, 30, 60, 80) if quick else (0, 15, 30, 45, 60, 70, 75, 80, 85)
    res = StudyResult("interpolation")
    for cells in (1, 8):
        for mode in ("affine", "perspective"):
            for a in angles:
                res.rows.append(measure(a, mode, size, cells, keep_frame=True))
    frames = [r.pop("_frame") for r in res.rows]
    for r, ms in zip(res.rows, interleaved_ms(frames, repeat)):
        r["ms"] = ms
    notes = [f"{size}x{size} pixels; a {2 * HALF} square {DISTANCE} from the eye, fovy {FOVY}; "
             f"errors in texels of a {TEXELS}-texel texture over the pixels covered by both",
             "ms: median per frame (clear + draw, rgba32f), every candidate once per round in a "
             "rotating order"]
    res.files += write_table(out_dir, "interpolation", res.rows,
                             "Study 3: affine vs perspective-correct interpolation",
                             metadata(quick), notes)
    plt = pyplot()
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for k, (cells, mode) in enumerate([(1, "affine"), (8, "affine"), (1, "perspective"),
                                           (8, "perspective")]):
            rows = [r for r in res.rows if r["cells"] == cells and r["mode"] == mode]
            lab = f"{mode}, {2 * cells * cells} triangles"
            axes[0].plot([r["angle"] for r in rows], [max(r["max_texels"], 1e-9) for r in rows],
                         "o-" if mode == "affine" else "s--", color=f"C{k}", label=lab)
            axes[1].plot([r["angle"] for r in rows], [r["ms"] for r in rows],
                         "o-" if mode == "affine" else "s--", color=f"C{k}", label=lab)
        axes[0].set_yscale("log")
        axes[0].set_xlabel("angle between the plane's normal and the view axis (degrees)")
        axes[0].set_ylabel("max texture-coordinate error (texels)")
        axes[1].set_xlabel("angle (degrees)")
        axes[1].set_ylabel("ms per frame (median)")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle("Affine vs perspective-correct texture coordinates")
        res.files.append(save_chart(fig, out_dir, "interpolation"))
    return res
