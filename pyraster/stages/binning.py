"""Binning: which triangles touch which screen tile, in submission order.

Stage: between triangle setup (``assembly.py``) and rasterization (``raster.py``).

Inputs
    tbox : (T, 4) int32   each triangle's pixel box x0, y0, x1, y1 (inclusive)
Outputs (``Bins``)
    start : (ntiles + 1,) int64   tile t's triangles are items[start[t]:start[t + 1]]
    items : (total,) int32        triangle ids, increasing within each tile

Tiles are numbered row-major. The work is split into chunks of consecutive triangles; chunks count
and then fill their slots in parallel (``parallel.py``), and slots are laid out tile-major then
chunk-major, so the order within a tile is submission order however many threads run: the
rasterizer's output is deterministic. Binning is by bounding box: a tile may list a triangle that
misses it, which costs the rasterizer a few empty rows, never a wrong pixel.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from . import parallel

TILE_SIZE = 128  # px; long rows amortise per-row span setup (64 px was 25% slower); 64 tiles at 1024x1024
CHUNK = 4096  # triangles per binning chunk


@njit(cache=True, nogil=True, error_model="numpy")
def _count(part, nparts, tbox, tile, ntx, nchunks, counts):
    for c in range(part, nchunks, nparts):
        lo = c * CHUNK
        hi = min(lo + CHUNK, tbox.shape[0])
        for t in range(lo, hi):
            for ty in range(tbox[t, 1] // tile, tbox[t, 3] // tile + 1):
                for tx in range(tbox[t, 0] // tile, tbox[t, 2] // tile + 1):
                    counts[ty * ntx + tx, c] += 1


@njit(cache=True, nogil=True, error_model="numpy")
def _fill(part, nparts, tbox, tile, ntx, nchunks, cursor, items):
    for c in range(part, nchunks, nparts):
        lo = c * CHUNK
        hi = min(lo + CHUNK, tbox.shape[0])
        for t in range(lo, hi):
            for ty in range(tbox[t, 1] // tile, tbox[t, 3] // tile + 1):
                for tx in range(tbox[t, 0] // tile, tbox[t, 2] // tile + 1):
                    b = ty * ntx + tx
                    items[cursor[b, c]] = t
                    cursor[b, c] += 1


def tile_grid(width: int, height: int, tile: int = TILE_SIZE) -> tuple[int, int]:
    """Number of tiles across and down."""
    return (width + tile - 1) // tile, (height + tile - 1) // tile


class Bins(NamedTuple):
    """Triangles per screen tile, in submission order (the module docstring gives the layout)."""
    start: np.ndarray  # (ntx * nty + 1,) int64: tile t's triangles are items[start[t]:start[t + 1]]
    items: np.ndarray  # (total,) int32: triangle ids
    tile: int  # tile size in px
    ntx: int  # tiles across
    nty: int  # tiles down

    @property
    def busy(self) -> int:
        """Tiles with at least one triangle: how many parts the tile kernel's work splits into."""
        return int(np.count_nonzero(np.diff(self.start)))


def bin_triangles(tbox: np.ndarray, width: int, height: int, tile: int = TILE_SIZE) -> Bins:
    """Bin the triangles with pixel boxes ``tbox`` (T, 4) to the tiles of a width x height frame."""
    ntx, nty = tile_grid(width, height, tile)
    ntiles = ntx * nty
    T = tbox.shape[0]
    nchunks = max(1, (T + CHUNK - 1) // CHUNK)
    counts = np.zeros((ntiles, nchunks), np.int64)
    if T:
        parallel.run(_count, tbox, tile, ntx, nchunks, counts, items=nchunks)
    flat = counts.ravel()
    start_flat = np.cumsum(flat) - flat
    total = int(flat.sum())
    cursor = start_flat.reshape(ntiles, nchunks).copy()
    bin_start = np.empty(ntiles + 1, np.int64)
    bin_start[:ntiles] = cursor[:, 0]
    bin_start[ntiles] = total
    items = np.empty(total, np.int32)
    if T:
        parallel.run(_fill, tbox, tile, ntx, nchunks, cursor, items, items=nchunks)
    return Bins(bin_start, items, tile, ntx, nty)
