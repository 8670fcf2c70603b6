"""Scratch arrays of a draw, reused by the next draw on the same thread.

A large draw's per-vertex and per-triangle arrays (the vertex stage's outputs, assembly's window
coordinates and set-up triangles, binning's tile lists) are tens of MiB. Allocated afresh per
draw, the C library maps them from the system and unmaps them at the end, so every frame touches
fresh pages: on the bench's 800,000-triangle instancing row a fifth of the frame was the kernel
zeroing and mapping pages (``perf``: ``init_pages_in_batches``, ``do_user_addr_fault``), which
also serialises the two threads on the address-space lock. ``draw_scratch`` hands the pipeline one
``Scratch`` per thread, whose named buffers keep their memory from draw to draw.

An array from ``Scratch.empty`` is valid until the next draw on its thread: the pipeline hands
none of them to the caller (``pyraster.draw`` returns counts only). A draw started while another
draw on the same thread is under way (not something the pipeline does) gets fresh arrays. The
buffers hold the largest draw's sizes until :func:`release` or the thread's end.
"""
from __future__ import annotations

import contextlib
import threading
from typing import Iterator, Optional

import numpy as np

__all__ = ["Scratch", "draw_scratch", "release", "fresh", "SMALL"]

SMALL = 1 << 16  # bytes: below this an array is allocated afresh (no page faults to save)


def fresh(name: str, shape, dtype=np.float64) -> np.ndarray:
    """``np.empty(shape, dtype)``: the allocator of code that runs outside a draw's scratch."""
    return np.empty(shape, dtype)


class Scratch:
    """Named, growing buffers; ``empty`` views one as an uninitialised array, like ``np.empty``."""

    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}
        self.busy = False

    def empty(self, name: str, shape, dtype=np.float64) -> np.ndarray:
        """A C-contiguous, aligned, writable array of ``shape`` and ``dtype`` (uninitialised) in
        buffer ``name``: distinct names never overlap; the same name is the same memory. Arrays
        under ``SMALL`` bytes are plain ``np.empty`` (the C library's heap has them already)."""
        dt = np.dtype(dtype)
        shape = (int(shape),) if isinstance(shape, (int, np.integer)) else tuple(int(d) for d in shape)
        nbytes = dt.itemsize
        for d in shape:
            nbytes *= d
        if nbytes < SMALL:
            return np.empty(shape, dt)
        buf = self._buffers.get(name)
        if buf is None or buf.shape[0] < nbytes:
            # a quarter more than asked: a scene growing by a few triangles a frame reallocates
            # rarely. np.empty's memory is aligned for every dtype used here (16 bytes or more).
            buf = np.empty(nbytes + nbytes // 4, np.uint8)
            self._buffers[name] = buf
        return np.ndarray(shape, dt, buffer=buf)

    @property
    def nbytes(self) -> int:
        """Bytes held by the buffers."""
        return sum(b.nbytes for b in self._buffers.values())

    def clear(self) -> None:
        self._buffers.clear()


_local = threading.local()


@contextlib.contextmanager
def draw_scratch() -> Iterator[Optional[Scratch]]:
    """This thread's ``Scratch`` for the duration of a draw (None while another draw on this
    thread holds it: that draw's arrays must not be reused under it)."""
    s = getattr(_local, "scratch", None)
    if s is None:
        s = _local.scratch = Scratch()
    if s.busy:
        yield None
        return
    s.busy = True
    try:
        yield s
    finally:
        s.busy = False


def release() -> int:
    """Free this thread's scratch buffers (the next draw allocates them again); returns the bytes
    they held."""
    s = getattr(_local, "scratch", None)
    if s is None or s.busy:
        return 0
    n = s.nbytes
    s.clear()
    return n
