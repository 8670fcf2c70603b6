"""The tile kernel's one-thread CPU time on bench scenes, and a digest of the frame's bytes: for
A/B runs of two versions of the code on a machine shared with other work.

Each scene's draws are captured (``common.captured_raster``) and their tile kernels run alone on
the draws' own arguments, as one part on this thread, ``--repeat`` times with the colour and
depth buffers restored before each run; printed are the median and the minimum of this thread's
CPU time (``time.thread_time``: other processes' time slices do not count, their use of the
shared caches does), summed over the frame's draws, and a digest of the colour and depth bytes
of a whole frame, which must not change between versions that claim the same output. Run the old
and the new code alternately, each in its own process (and kernel cache), and compare minima and
medians. ``--precision float32`` draws the scene with the float32 twin of its program.

Run: ``python benchmarks/profile/kernel_time.py mesh small-tris mesh-msaa4x [--repeat 15]``.
"""
from __future__ import annotations

import argparse
import hashlib

from common import captured_raster, first_draw, scene, set_threads, time_draws, with_precision


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+", help="bench row names")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--precision", choices=("float64", "float32"), default=None,
                    help="draw with this precision's twin of the scene's program")
    args = ap.parse_args()
    set_threads(1)
    for name in args.scenes:
        spec = with_precision(scene(name, args.size), args.precision)
        with captured_raster() as calls:
            fb, frame = first_draw(spec, args.size)
        runs = sorted(time_draws(calls) for _ in range(args.repeat))
        frame()
        data = fb.color.tobytes() + (fb.depth.tobytes() if fb.depth is not None else b"")
        med, low = runs[len(runs) // 2] * 1e3, runs[0] * 1e3
        print(f"{name}: tile kernel median {med:.3f} ms, min {low:.3f} ms ({len(calls)} draws); "
              f"bytes {hashlib.sha1(data).hexdigest()[:10]}", flush=True)


if __name__ == "__main__":
    main()
