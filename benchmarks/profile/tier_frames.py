"""Frame times of the two compile tiers (pyraster/frontend/tiers.py) on the bench's scenes.

For each scene: a first draw (the first program of its pipeline state: its full tile kernel
compiles), then the variant is dropped from memory and its full kernel's machine code from the
disk cache, so that the next draw is by the quick tier (as a shader edit's); ``repeat`` frames are
timed so, then the background compile is finished (``pr.wait_compiles``) and ``repeat`` frames are
timed on the full kernel. Prints both medians, their ratio and whether the images are the same
bytes. Scenes are the bench's rows (``python -m pyraster.bench``), at SIZE.

    python benchmarks/profile/tier_frames.py [ROW ...] [--size 1024] [--repeat 9]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import pyraster as pr
from pyraster import cache_dir
from pyraster.frontend import compiler
from pyraster.tools import bench

SCENES = {"mesh": lambda s: bench.mesh_scene(s, 5), "fill-8x": lambda s: bench.fill_8x(),
          "overdraw-8x": lambda s: bench.overdraw(), "large-tris": bench.large_tris,
          "plane-bilinear": lambda s: bench.ground_plane(s, False),
          "plane-trilinear": lambda s: bench.ground_plane(s, True),
          "textured-mesh": lambda s: bench.textured_mesh()}


def _frames(frame, repeat: int) -> tuple[float, bytes]:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        img = frame()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), np.asarray(img).tobytes()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rows", nargs="*", default=list(SCENES))
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args()
    print(f"{'row':16} {'quick ms':>9} {'full ms':>9} {'quick/full':>10}  same bytes")
    for name in args.rows:
        spec = SCENES[name](args.size)
        fb = bench.pyraster_framebuffer(spec, args.size)
        frame = bench.pyraster_frame(spec, fb)
        frame()  # the full tier, compiled (or loaded) now
        for var in list(compiler._loaded.values()):
            compiler.forget_variant(var.key)
            for f in (cache_dir() / "__pycache__").glob(f"{var.module.__name__}._pr_raster*"):
                f.unlink()
        frame = bench.pyraster_frame(spec, fb)
        frame()  # the quick tier (its kernel compiles the first time)
        tiers = {v.raster_tier.pointer is not None for v in compiler._loaded.values()}
        quick, qimg = _frames(frame, args.repeat)
        pr.wait_compiles()
        full, fimg = _frames(frame, args.repeat)
        note = "" if tiers == {True} else f"  (tiers of the draws: {tiers})"
        print(f"{name:16} {quick * 1e3:9.2f} {full * 1e3:9.2f} {quick / full:10.2f}  {qimg == fimg}{note}")


if __name__ == "__main__":
    main()
