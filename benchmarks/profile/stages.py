"""Where a frame's time goes, stage by stage, at 1 and 2 threads: the fixed cost of a draw call
and why some frames do not scale.

Each stage function the pipeline calls is wrapped with a timer (wall time, as the stages run on
the thread pool): ``compiler.compile_variant`` (the variant lookup), ``Variant.uniforms``, the
vertex kernel, ``assembly.assemble`` (projection, clipping, culling, setup; its kernels apart),
``binning.bin_triangles``, the tile kernel, ``Framebuffer.resolve``, and every
``parallel.run`` by kernel; besides them the frame's ``Framebuffer.clear`` and the draw calls as a
whole. "draw: rest" is what no stage accounts for (validation, ``DrawStats``, glue); "kernel
launches" are ``parallel.run`` calls, each waking the pool's threads. Numbers are medians over
``--repeat`` frames per thread count (the thread count is changed in this process: pyraster
reads Numba's setting at each draw).

Around each scene, ``bench.parallel_headroom(2)`` says whether a second core was free at all
(2.00) while the 2-thread frames ran. (The tile kernel's parts take tiles from a shared queue,
``raster.next_tile``, so there is no fixed split to measure apart any more.)

Also measured: the cost of one ``parallel.run`` of a kernel that does nothing, on 1 and 2
threads, and of calling the tile kernel's dispatcher with no tile to do (argument typing).

Run: ``python benchmarks/profile/stages.py small-scene mesh bunny [--repeat 15]``; ``bunny`` is
the Stanford bunny (69,451 triangles, ../shared/data/meshes/stanford-bunny.obj) at 600x600,
diffuse, the scene whose frame did not get faster with a second thread.
"""
from __future__ import annotations

import argparse
import collections
import statistics
import time
from typing import Callable

import numba
import numpy as np
from common import bench, captured_raster, first_draw, pr, scene, set_threads

from pyraster.stages import assembly, binning, parallel
from pyraster.targets import framebuffer

TIMES: dict[str, float] = collections.defaultdict(float)
COUNTS: dict[str, int] = collections.defaultdict(int)


def _timed(name: str, fn: Callable) -> Callable:
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TIMES[name] += time.perf_counter() - t
            COUNTS[name] += 1
    return wrapper


def _timed_run(fn: Callable) -> Callable:
    def run(kernel, *args, **kwargs):
        name = "launch " + getattr(getattr(kernel, "py_func", kernel), "__name__", "?")
        t = time.perf_counter()
        try:
            return fn(kernel, *args, **kwargs)
        finally:
            TIMES[name] += time.perf_counter() - t
            COUNTS[name] += 1
    return run


def install() -> None:
    """Wrap the stage functions (module attributes, which the pipeline looks up at each call)."""
    from pyraster.frontend import compiler

    compiler.compile_variant = _timed("compile_variant (lookup)", compiler.compile_variant)
    compiler.Variant.uniforms = _timed("Variant.uniforms", compiler.Variant.uniforms)
    compiler.Variant.vertex = _timed("vertex stage", compiler.Variant.vertex)
    compiler.Variant.raster = _timed("tile kernel (raster)", compiler.Variant.raster)
    assembly.assemble = _timed("assembly (clip, cull, setup)", assembly.assemble)
    binning.bin_triangles = _timed("binning", binning.bin_triangles)
    framebuffer.Framebuffer.resolve = _timed("resolve", framebuffer.Framebuffer.resolve)
    framebuffer.Framebuffer.clear = _timed("clear", framebuffer.Framebuffer.clear)
    parallel.run = _timed_run(parallel.run)
    pr.draw = _timed("draw (whole)", pr.draw)


def bunny() -> bench.SceneSpec:
    spec = bench.mesh_scene(600, 0, str(bench.SHARED_MESHES / "stanford-bunny.obj"))
    spec.width = spec.height = 600
    spec.name = "bunny"
    return spec


def profile(spec: bench.SceneSpec, size: int, threads: int, repeat: int) -> dict[str, float]:
    """Median ms per frame of each timer at ``threads`` threads."""
    set_threads(threads)
    fb, frame = first_draw(spec, size)
    per: dict[str, list[float]] = collections.defaultdict(list)
    calls: dict[str, int] = {}
    for _ in range(repeat):
        TIMES.clear()
        COUNTS.clear()
        t = time.perf_counter()
        frame()
        TIMES["frame"] = time.perf_counter() - t
        for k, v in TIMES.items():
            per[k].append(v)
        calls = dict(COUNTS)
    out = {k: statistics.median(v) * 1e3 for k, v in per.items()}
    staged = ("compile_variant (lookup)", "Variant.uniforms", "vertex stage", "assembly (clip, cull, setup)",
              "binning", "tile kernel (raster)", "resolve")
    out["draw: rest (validation, glue)"] = out["draw (whole)"] - sum(out.get(k, 0.0) for k in staged)
    out["kernel launches per frame"] = float(sum(v for k, v in calls.items() if k.startswith("launch")))
    out["draw calls per frame"] = float(calls.get("draw (whole)", 0))
    return out


def launch_costs() -> dict[str, float]:
    """µs per parallel.run of an empty kernel, at 1 and 2 threads; µs of a tile-kernel dispatch."""
    @numba.njit(nogil=True)
    def nothing(part, nparts, a):
        a[part] = part

    a = np.zeros(16)
    nothing(0, 1, a)
    out = {}
    for n in (1, 2):
        set_threads(n)
        times = []
        for _ in range(2000):
            t = time.perf_counter()
            parallel.run(nothing, a, items=16)
            times.append(time.perf_counter() - t)
        out[f"parallel.run of an empty kernel, {n} thread(s), us"] = statistics.median(times) * 1e6
    spec = scene("small-scene", 1024)
    with captured_raster() as calls:
        first_draw(spec, 1024)
    variant, args, _ = calls[-1]
    kern = variant.module._pr_raster
    args = args[:-1] + (np.zeros(0, np.int64),)  # an empty tile queue: the tile loop runs no iteration
    times = []
    for _ in range(2000):
        t = time.perf_counter()
        kern(0, 1, *args)
        times.append(time.perf_counter() - t)
    key = "tile kernel dispatch with no tile (argument typing and unboxing), us"
    out[key] = statistics.median(times) * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+", help="bench row names, or 'bunny'")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    costs = launch_costs()
    install()
    for name in args.scenes:
        spec = bunny() if name == "bunny" else scene(name, args.size)
        before = bench.parallel_headroom(2)
        res = {n: profile(spec, args.size, n, args.repeat) for n in (1, 2)}
        after = bench.parallel_headroom(2)
        w, h = spec.size(args.size)
        print(f"\n| {name} ({w}x{h}, {spec.triangles} triangles): ms per frame | 1 thread | 2 threads "
              "| speed-up |")
        print("|---|---|---|---|")
        keys = ["frame"] + [k for k in res[1] if k != "frame"]
        for k in keys:
            a, b = res[1].get(k, 0.0), res[2].get(k, 0.0)
            up = f"{a / b:.2f}" if b > 0.005 and not k.endswith("per frame") else ""
            print(f"| {k} | {a:.3f} | {b:.3f} | {up} |")
        print(f"| parallel headroom before and after (2.00: a free core) | {before:.2f} | {after:.2f} | |")
    print("\n| fixed costs | us |")
    print("|---|---|")
    for k, v in costs.items():
        print(f"| {k} | {v:.1f} |")


if __name__ == "__main__":
    main()
