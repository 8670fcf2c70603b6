"""Shared helpers of the diagnosis scripts in this folder (see docs/performance.md).

They reach into pyraster's internals on purpose (the compiled variant, the tile kernel's
arguments, the stages' functions), which the package itself and its tools never do; they are
measuring instruments for the code as it is at the commit named in docs/performance.md, not API.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import statistics
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Optional

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import pyraster as pr  # noqa: E402
from pyraster import bench  # noqa: E402
from pyraster.frontend import compiler  # noqa: E402


def scene(name: str, size: int = 1024, **options: Any) -> bench.SceneSpec:
    """A scene of ``python -m pyraster.bench`` by row name, as the full (not --quick) run builds it."""
    args = argparse.Namespace(quick=False, mesh=options.get("mesh"), meshes=options.get("meshes"))
    return bench.scene_factories(args, size)[name]()


@contextlib.contextmanager
def captured_raster() -> Iterator[list]:
    """Record ``(variant, args)`` of every tile-kernel run in the block, ``args`` without the
    (part, nparts) pair, with copies of the colour and depth buffers as they were before it."""
    calls: list = []
    original = compiler.Variant.raster

    def raster(self, *args, tiles):
        # the draw's own arrays: a draw's set-up triangles and tile lists are scratch memory that
        # the next draw reuses (pyraster/stages/scratch.py)
        # (the framebuffer's colour and depth, 13 and 14 in RASTER_TEMPLATE's order, stay shared)
        kept = tuple(a.copy() if isinstance(a, np.ndarray) and i not in (13, 14) else a
                     for i, a in enumerate(args))
        before = (args[13].copy(), args[14].copy())
        calls.append((self, kept, before))
        return original(self, *args, tiles=tiles)

    compiler.Variant.raster = raster
    try:
        yield calls
    finally:
        compiler.Variant.raster = original


def with_precision(spec: bench.SceneSpec, precision: Optional[str]) -> bench.SceneSpec:
    """The scene drawn with its program's twin in ``precision`` ("float64", "float32"; None: as is)."""
    if not precision:
        return spec
    return dataclasses.replace(spec, program=spec.program.with_precision(precision))


def restore(args: tuple, before: tuple) -> None:
    """Put back the colour and depth buffers a captured draw found (``captured_raster``), and
    empty its tile queue's count (the kernel's last argument, ``raster.tile_queue``)."""
    args[13][...] = before[0]
    args[14][...] = before[1]
    args[-1][...] = 0


def time_draws(calls: list, kernels: Optional[list] = None) -> float:
    """This thread's CPU seconds running every captured draw's tile kernel (or ``kernels[i]`` for
    draw i) on its own arguments, as one part, buffers and tile queue restored first."""
    total = 0.0
    for i, (variant, args, before) in enumerate(calls):
        kernel = kernels[i] if kernels else variant.module._pr_raster
        restore(args, before)
        t = time.thread_time()
        kernel(0, 1, *args)
        total += time.thread_time() - t
    return total


def median_time(fn: Callable[[], Any], repeat: int, setup: Callable[[], Any] = lambda: None,
                clock: Callable[[], float] = time.thread_time) -> float:
    """Median seconds of ``fn()`` over ``repeat`` runs, ``setup()`` untimed before each.

    The default clock is this thread's CPU time: on a machine shared with other jobs, wall time
    of single-threaded code also counts the time slices the others got; CPU time does not (the
    caches they share still do). Pass ``time.perf_counter`` for wall time (threaded code)."""
    times = []
    for _ in range(repeat):
        setup()
        t = clock()
        fn()
        times.append(clock() - t)
    return statistics.median(times)


def first_draw(spec: bench.SceneSpec, size: int) -> tuple[Any, Callable[[], np.ndarray]]:
    """The scene's pyraster framebuffer and frame function, after one frame (kernels loaded)."""
    fb = bench.pyraster_framebuffer(spec, size)
    frame = bench.pyraster_frame(spec, fb)
    frame()
    return fb, frame


def set_threads(n: int) -> None:
    import numba

    numba.set_num_threads(n)


__all__ = ["pr", "bench", "compiler", "scene", "captured_raster", "median_time", "first_draw", "set_threads"]
