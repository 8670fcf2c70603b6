"""Points as OpenGL draws them: a square of the point size centred on the vertex, each drawn as two
triangles through the ordinary triangle path.

Stage: primitive expansion, between the vertex stage and assembly. As llvmpipe's point set-up
(core-profile points: ``lp_setup_point.c``), the centre is snapped to the 1/256-pixel grid, the
size is rounded to that grid and made at least one pixel, and the square's corners are the snapped
centre plus or minus half the snapped size; its pixels are those whose centres it covers, with
the fill rule of triangles on its edges (which is the one llvmpipe applies to points). A point is
clipped by its centre, as GL clips points: one whose centre is outside the clip volume draws
nothing, one whose centre is inside draws all of its square that lies in the framebuffer. The
varyings are the vertex's own over the whole square. The size is the draw's or each vertex's
(the vertex shader's ``gl_PointSize``), clamped to [1, 255] as llvmpipe's range.

gl_PointCoord, as llvmpipe computes it (``lp_setup_point.c``'s ``texcoord_coef``): s = 1/2 +
(x - x_c) / size at the pixel centre x, with x_c the centre before snapping and size the snapped
one, and t likewise along y, downwards from the top for GL's default origin (upper left),
upwards for GL_LOWER_LEFT. It is affine in the window, so it is given at the square's corners
as two extra varying columns, which the tile kernel interpolates with the screen barycentrics.
"""
from __future__ import annotations

import numpy as np

from .assembly import SUBPIXEL

__all__ = ["MAX_POINT_SIZE", "quads"]

MAX_POINT_SIZE = 255.0  # llvmpipe's LP_MAX_POINT_WIDTH


def quads(pos_clip: np.ndarray, var: np.ndarray, points: np.ndarray, size: "float | np.ndarray",
          width: int, height: int, viewport: "np.ndarray | None" = None, coord: bool = False,
          lower_left: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The squares of the points ``points`` (vertex indices) as triangles in clip space;
    ``viewport`` (a 4x4 clip-space map) moves the centres that pass the clip test onto the
    viewport. ``size`` is one size in pixels or one per vertex (n,); ``coord``: the last two
    columns of ``var`` are set to gl_PointCoord at the corners (origin upper left, or lower
    left).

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
    if np.ndim(size):
        size = np.clip(np.asarray(size, np.float64)[vertex], 1.0, MAX_POINT_SIZE)
    if viewport is not None:
        p = p @ viewport.T
    x, y, z, w = p[:, 0], p[:, 1], p[:, 2], p[:, 3]
    # The centre in window coordinates as assembly projects vertices, snapped as it snaps them.
    iw = 1.0 / w
    cx = np.rint((x * iw + 1.0) * (0.5 * width) * SUBPIXEL)
    cy = np.rint((1.0 - y * iw) * (0.5 * height) * SUBPIXEL)
    fixed = np.rint(np.asarray(size, np.float64) * SUBPIXEL)  # llvmpipe's fixed_width, 1/256 px
    half = fixed // 2  # its fixed_width / 2, whole 1/256 steps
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
    var_out = np.repeat(var[vertex], 4, axis=0)
    if coord:
        _point_coords(var_out, x * iw, y * iw, fixed, half, width, height, lower_left)
    base = 4 * np.arange(k, dtype=np.int64)[:, None]
    tris = (base[:, None, :] + np.array([[0, 1, 2], [0, 2, 3]], np.int64)[None]).reshape(-1, 3)
    return corners.reshape(-1, 4), var_out, np.ascontiguousarray(tris), keep


def _point_coords(var: np.ndarray, xn: np.ndarray, yn: np.ndarray, fixed, half, width: int, height: int,
                  lower_left: bool) -> None:
    """gl_PointCoord (s, t) at the corners into the last two columns of ``var`` (4 rows per
    point): 1/2 + (corner - unsnapped centre) / snapped size, in window pixels, y down."""
    cx = (xn + 1.0) * (0.5 * width)
    cy = (1.0 - yn) * (0.5 * height)
    snap_x = np.rint(cx * SUBPIXEL)
    snap_y = np.rint(cy * SUBPIXEL)
    size = fixed / SUBPIXEL
    for c, (sx, sy) in enumerate(((-1, 1), (1, 1), (1, -1), (-1, -1))):  # as quads' corners
        x = (snap_x + sx * half) / SUBPIXEL
        y = (snap_y + sy * half) / SUBPIXEL
        var[c::4, -2] = 0.5 + (x - cx) / size
        t = 0.5 + (y - cy) / size
        var[c::4, -1] = 1.0 - t if lower_left else t
