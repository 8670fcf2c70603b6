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

from typing import Callable, NamedTuple, Optional

import numpy as np
from numba import njit

from . import parallel, scratch
from .raster import ROW_BLOCK

TILE_SIZE = 128  # px, dividing raster.ROW_BLOCK; long rows amortise per-row set-up (64 px was 25% slower)
CHUNK = 4096  # triangles per binning chunk
# A triangle's fixed cost in the tile kernel (set-up, bin traversal, row spans), in pixels' worth:
# only the tile kernel's schedule reads it (``raster.tile_order``), never the output.
TRIANGLE_COST = 16


@njit(cache=True, nogil=True, error_model="numpy")
def _chunks(nchunks, part, nparts):
    """Part ``part``'s contiguous range of chunks: the triangles it reads are contiguous, and its
    counters (a row per chunk) share no cache line with another part's."""
    return nchunks * part // nparts, nchunks * (part + 1) // nparts


@njit(cache=True, nogil=True, error_model="numpy")
def _count(part, nparts, tbox, tile, ntx, nchunks, counts, work):
    """Each chunk's triangles per tile, and the work they are estimated to give the tile kernel
    (``TRIANGLE_COST`` plus half the pixels of the box within the tile, in pixel-costs)."""
    c0, c1 = _chunks(nchunks, part, nparts)
    for c in range(c0, c1):
        lo = c * CHUNK
        hi = min(lo + CHUNK, tbox.shape[0])
        for t in range(lo, hi):
            x0, y0, x1, y1 = tbox[t, 0], tbox[t, 1], tbox[t, 2], tbox[t, 3]
            for ty in range(y0 // tile, y1 // tile + 1):
                h = min(y1, ty * tile + tile - 1) - max(y0, ty * tile) + 1
                for tx in range(x0 // tile, x1 // tile + 1):
                    w = min(x1, tx * tile + tile - 1) - max(x0, tx * tile) + 1
                    counts[c, ty * ntx + tx] += 1
                    work[c, ty * ntx + tx] += TRIANGLE_COST + (w * h) // 2


@njit(cache=True, nogil=True, error_model="numpy")
def _fill(part, nparts, tbox, tile, ntx, nchunks, cursor, items):
    c0, c1 = _chunks(nchunks, part, nparts)
    for c in range(c0, c1):
        lo = c * CHUNK
        hi = min(lo + CHUNK, tbox.shape[0])
        for t in range(lo, hi):
            for ty in range(tbox[t, 1] // tile, tbox[t, 3] // tile + 1):
                for tx in range(tbox[t, 0] // tile, tbox[t, 2] // tile + 1):
                    b = ty * ntx + tx
                    items[cursor[c, b]] = t
                    cursor[c, b] += 1


@njit(cache=True, nogil=True, error_model="numpy")
def _bin_one_chunk(tbox, tile, ntx, ntiles):
    """All of binning for one chunk (at most CHUNK triangles), in one call: count, prefix sum,
    fill; the same layout as the chunked passes, without their launches and numpy glue (a
    small draw's binning took 45-75 us, most of it outside the kernels)."""
    counts = np.zeros((1, ntiles), np.int64)
    work = np.zeros((1, ntiles), np.int64)
    zero = np.int64(0)  # part 0 of 1 chunk as int64, not literals (assembly._assemble_one_part's note)
    one = zero + 1
    _count(zero, one, tbox, tile, ntx, one, counts, work)
    start = np.empty(ntiles + 1, np.int64)
    acc = 0
    for b in range(ntiles):
        start[b] = acc
        acc += counts[0, b]
    start[ntiles] = acc
    cursor = np.empty((1, ntiles), np.int64)
    for b in range(ntiles):  # not a slice assignment (assembly._assemble_one_part's note)
        cursor[0, b] = start[b]
    items = np.empty(acc, np.int32)
    _fill(zero, one, tbox, tile, ntx, one, cursor, items)
    return start, items, work[0]


def tile_grid(width: int, height: int, tile: int) -> tuple[int, int]:
    """Number of tiles across and down."""
    return (width + tile - 1) // tile, (height + tile - 1) // tile


class Bins(NamedTuple):
    """Triangles per screen tile, in submission order (the module docstring gives the layout)."""
    start: np.ndarray  # (ntx * nty + 1,) int64: tile t's triangles are items[start[t]:start[t + 1]]
    items: np.ndarray  # (total,) int32: triangle ids
    tile: int  # tile size in px
    ntx: int  # tiles across
    nty: int  # tiles down
    work: np.ndarray  # (ntx * nty,) int64: estimated tile-kernel work per tile (``_count``)

    @property
    def busy(self) -> int:
        """Tiles with at least one triangle: how many parts the tile kernel's work splits into."""
        return int(np.count_nonzero(self.work))  # work > 0 exactly where a tile has a triangle


def no_bins() -> Bins:
    """Bins of one tile holding nothing, of the types ``bin_triangles`` returns: for compiling
    the tile kernel before any triangle is binned (``pipeline``'s cold start)."""
    return Bins(np.zeros(2, np.int64), np.empty(0, np.int32), TILE_SIZE, 1, 1, np.zeros(1, np.int64))


def bin_triangles(tbox: np.ndarray, width: int, height: int, tile: Optional[int] = None,
                  alloc: Callable[..., np.ndarray] = scratch.fresh) -> Bins:
    """Bin the triangles with pixel boxes ``tbox`` (T, 4) to the tiles of a width x height frame,
    ``tile`` px square (None: ``TILE_SIZE`` as it is at the call, so that the tests can change
    it); ``alloc(name, shape, dtype)`` gives the tile lists (``assembly.assemble``'s ``alloc``)."""
    tile = TILE_SIZE if tile is None else int(tile)
    if tile < 1 or ROW_BLOCK % tile:
        raise ValueError(f"tile size must divide raster.ROW_BLOCK ({ROW_BLOCK}), got {tile}")
    ntx, nty = tile_grid(width, height, tile)
    ntiles = ntx * nty
    T = tbox.shape[0]
    nchunks = max(1, (T + CHUNK - 1) // CHUNK)
    if nchunks == 1:  # one part either way (items=nchunks below)
        start, items, work = _bin_one_chunk(tbox, tile, ntx, ntiles)
        return Bins(start, items, tile, ntx, nty, work)
    counts = np.zeros((nchunks, ntiles), np.int64)  # chunk-major: see _chunks
    work = np.zeros((nchunks, ntiles), np.int64)
    if T:
        parallel.run(_count, tbox, tile, ntx, nchunks, counts, work, items=nchunks)
    flat = counts.T.ravel()  # slots are tile-major, then chunk-major
    start_flat = np.cumsum(flat) - flat
    total = int(start_flat[-1] + flat[-1])
    cursor = np.ascontiguousarray(start_flat.reshape(ntiles, nchunks).T)
    bin_start = np.empty(ntiles + 1, np.int64)
    bin_start[:ntiles] = cursor[0]
    bin_start[ntiles] = total
    items = alloc("binning.items", total, np.int32)
    if T:
        parallel.run(_fill, tbox, tile, ntx, nchunks, cursor, items, items=nchunks)
    return Bins(bin_start, items, tile, ntx, nty, work.sum(axis=0))
