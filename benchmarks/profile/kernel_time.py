"""The tile kernel's one-thread CPU time on bench scenes, and a digest of the frame's bytes: for
A/B runs of two versions of the code on a machine shared with other work.

Each scene's last draw is captured (``common.captured_raster``) and its tile kernel run alone on
the draw's own arguments, as one part on this thread, ``--repeat`` times with the colour and depth
buffers restored before each run; printed are the median and the minimum of this thread's CPU
time (``time.thread_time``: other processes' time slices do not count, their use of the shared
caches does) and a digest of the colour and depth bytes of a whole frame, which must not change
between versions that claim the same output. Run the old and the new code alternately, each in
its own process (and kernel cache), and compare minima and medians.

Run: ``python benchmarks/profile/kernel_time.py mesh small-tris mesh-msaa4x [--repeat 15]``.
"""
from __future__ import annotations

import argparse
import hashlib
import time

from common import captured_raster, first_draw, scene, set_threads


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+", help="bench row names")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    set_threads(1)
    for name in args.scenes:
        spec = scene(name, args.size)
        with captured_raster() as calls:
            fb, frame = first_draw(spec, args.size)
        variant, kargs, (color0, depth0) = calls[-1]
        kernel = variant.module._pr_raster
        color, depth = kargs[13], kargs[14]
        times = []
        for _ in range(args.repeat):
            color[...] = color0
            depth[...] = depth0
            t = time.thread_time()
            kernel(0, 1, *kargs)
            times.append(time.thread_time() - t)
        times.sort()
        frame()
        data = fb.color.tobytes() + (fb.depth.tobytes() if fb.depth is not None else b"")
        med, low = times[len(times) // 2] * 1e3, times[0] * 1e3
        print(f"{name}: tile kernel median {med:.3f} ms, min {low:.3f} ms; "
              f"bytes {hashlib.sha1(data).hexdigest()[:10]}", flush=True)


if __name__ == "__main__":
    main()
