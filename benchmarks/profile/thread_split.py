"""How the tile kernel's work splits over two threads, and what two threads give it alone.

For each bench row, every draw's tile-kernel call is captured (``common.captured_raster``) and
run on its own arguments, the framebuffer restored before each run:

- part 0 and part 1 of 2, one after the other on this thread (CPU time): the split
  ``raster.tile_share`` makes, and the best speed-up two threads could give (the whole over the
  larger part);
- the whole kernel through ``parallel.run`` on 1 and then 2 threads (wall time, medians of
  ``--repeat``, alternating): what two threads give the kernel alone, without the frame's other
  stages.

Run: ``python benchmarks/profile/thread_split.py plane-bilinear textured-mesh fill-8x mesh``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numba
from common import captured_raster, first_draw, restore, scene, time_draws

from pyraster.stages import parallel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("rows", nargs="+", help="bench row names")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    for row in args.rows:
        numba.set_num_threads(1)
        with captured_raster() as calls:
            first_draw(scene(row, args.size), args.size)
        cpu = [0.0, 0.0, 0.0]  # part 0 of 2, part 1 of 2, the whole
        for _ in range(args.repeat):
            for i, (part, nparts) in enumerate(((0, 2), (1, 2), (0, 1))):
                cpu[i] += time_draws(calls, part=part, nparts=nparts)
        a, b, whole = (x / args.repeat * 1e3 for x in cpu)
        wall: dict[int, list[float]] = {1: [], 2: []}
        for _ in range(args.repeat):
            for n in (1, 2):
                numba.set_num_threads(n)
                total = 0.0
                for variant, kargs, before in calls:
                    restore(kargs, before)
                    t = time.perf_counter()
                    parallel.run(variant.module._pr_raster, *kargs, items=n)
                    total += time.perf_counter() - t
                wall[n].append(total * 1e3)
        w1, w2 = statistics.median(wall[1]), statistics.median(wall[2])
        print(f"{row}: parts {a:.2f} + {b:.2f} ms of {whole:.2f} (best speed-up {whole / max(a, b):.2f}); "
              f"kernel wall 1 thread {w1:.2f} ms, 2 threads {w2:.2f} ms ({w1 / w2:.2f}x)", flush=True)


if __name__ == "__main__":
    main()
