"""What two threads give the tile kernel alone, and how its parts shared the work.

For each bench row, every draw's tile-kernel call is captured (``common.captured_raster``) and
run on its own arguments through ``parallel.run`` on 1 and then 2 threads (wall time, medians of
``--repeat``, alternating; the framebuffer and the tile queue restored before each run): what
two threads give the kernel without the frame's other stages. On 2 threads each part's CPU time
is summed too: the parts take tiles from one queue (``raster.next_tile``), so a part on a busier
core takes fewer of them, and the two sums say how the work was shared.

Run: ``python benchmarks/profile/thread_split.py plane-bilinear textured-mesh fill-8x mesh``.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numba
from common import captured_raster, first_draw, restore, scene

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
        wall: dict[int, list[float]] = {1: [], 2: []}
        cpu = [0.0, 0.0]
        for _ in range(args.repeat):
            for n in (1, 2):
                numba.set_num_threads(n)
                total = 0.0
                for variant, kargs, before in calls:
                    kernel = variant.module._pr_raster

                    def timed(p, nparts, *a, kernel=kernel, n=n, cpu=cpu):
                        c = time.thread_time()
                        kernel(p, nparts, *a)
                        if n == 2:
                            cpu[p] += time.thread_time() - c

                    restore(kargs, before)
                    t = time.perf_counter()
                    parallel.run(timed, *kargs, items=n)
                    total += time.perf_counter() - t
                wall[n].append(total * 1e3)
        w1, w2 = statistics.median(wall[1]), statistics.median(wall[2])
        a, b = (x / args.repeat * 1e3 for x in cpu)
        print(f"{row}: kernel wall 1 thread {w1:.2f} ms, 2 threads {w2:.2f} ms ({w1 / w2:.2f}x); "
              f"on 2 threads, CPU ms per frame of part 0 {a:.2f} and part 1 {b:.2f}", flush=True)


if __name__ == "__main__":
    main()
