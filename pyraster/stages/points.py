"""Points as OpenGL draws them: a square of the point size centred on the vertex, each drawn as two
triangles through the ordinary triangle path.

Stage: primitive expansion, between the vertex stage and assembly. As llvmpipe's point set-up
(core-profile points: ``lp_setup_point.c``), the centre is snapped to the 1/256-pixel grid, the
size is rounded to that grid and made at least one pixel, and the square's corners are the snapped
centre plus or minus half the snapped size; its pixels are those whose centres it covers, with
the fill rule of triangles on its edges (which is the one llvmpipe applies to points). A point is
clipped by its centre, as GL clips points: one whose centre is outside the clip volume draws
nothing, one whose centre is inside draws all of its square that lies in the framebuffer. The
varyings are the vertex's own over the whole square.
"""
from __future__ import annotations

import numpy as np

from .assembly import SUBPIXEL

__all__ = ["MAX_POINT_SIZE", "quads"]

MAX_POINT_SIZE = 255.0  # llvmpipe's LP_MAX_POINT_WIDTH


def quads(pos_clip: np.ndarray, var: np.ndarray, points: np.ndarray, size: float, width: int,
          height: int, viewport: "np.ndarray | None" = None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The squares of the points ``points`` (vertex indices) as triangles in clip space;
    ``viewport`` (a 4x4 clip-space map) moves the centres that pass the clip test onto the
    viewport.

    Returns (positions (4k, 4), varyings (4k, c), triangles (2k, 3), drawn (k,)): the points
    whose centres are inside the clip volume (and finite), in their order, ``drawn`` their
    places in ``points`` (the point ids); square j is triangles 2j and 2j + 1, counter-clockwise
    in GL's window coordinates.
    """
    p = pos_clip[points]
    x, y, z, w = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    with np.errstate(invalid="ignore"):
        inside = (w > 0) & (np.abs(x) <= w) & (np.abs(y) <= w) & (np.abs(z) <= w)
        inside &= np.isfinite(var[points]).all(axis=1) if var.shape[1] else True
    keep = np.flatnonzero(inside)
    p, vertex = p[keep], points[keep]
    if viewport is not None:
        p = p @ viewport.T
    x, y, z, w = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    # The centre in window coordinates as assembly projects vertices, snapped as it snaps them.
    iw = 1.0 / w
    cx = np.rint((x * iw + 1.0) * (0.5 * width) * SUBPIXEL)
    cy = np.rint((1.0 - y * iw) * (0.5 * height) * SUBPIXEL)
    half = float(int(np.rint(size * SUBPIXEL)) // 2)  # llvmpipe: fixed_width / 2, whole 1/256 steps
    k = len(keep)
    corners = np.empty((k, 4, 4))
    # (left, bottom), (right, bottom), (right, top), (left, top) on screen (window y down)
    for c, (sx, sy) in enumerate(((-1, 1), (1, 1), (1, -1), (-1, -1))):
        # Back to clip space at the centre's w: assembly's projection gives the snapped corner
        # again (its rounding error is ~1e-13 px, far from half a 1/256 step).
        corners[:, c, 0] = ((cx + sx * half) / SUBPIXEL / (0.5 * width) - 1.0) * w
        corners[:, c, 1] = (1.0 - (cy + sy * half) / SUBPIXEL / (0.5 * height)) * w
        corners[:, c, 2] = z
        corners[:, c, 3] = w
    base = 4 * np.arange(k, dtype=np.int64)[:, None]
    tris = (base[:, None, :] + np.array([[0, 1, 2], [0, 2, 3]], np.int64)[None]).reshape(-1, 3)
    return (corners.reshape(-1, 4), np.repeat(var[vertex], 4, axis=0), np.ascontiguousarray(tris),
            keep)
