"""A/B of the texture sampler in the bench's textured rows: the specialised sampler against the
generic one, in one process, on the same scene, one thread.

``Texture.uniform`` ends in a ``TextureSpec``, whose Numba type makes ``pr.texture`` and friends
compile a sampler specialised on the filter, wrap modes, mip count and power-of-two sizes. A
copy of the texture whose uniform ends in the plain filter code instead (what a hand-made tuple
has) gets the generic sampler, with every one of those decided at run time. Both variants draw
the same frame; the script prints the median CPU time of a frame (``time.thread_time``: other
processes' time slices do not count) for each, in alternating rounds, and whether the colour
bytes agree.

Run: ``python benchmarks/profile/sampler_ab.py [rows] [--repeat 9] [--rounds 3]``.
"""
from __future__ import annotations

import argparse
import copy
import statistics

import numpy as np
from common import bench, median_time, pr, scene, set_threads


def generic_copy(tex: pr.Texture) -> pr.Texture:
    """The texture with the plain filter code in place of its TextureSpec: the generic sampler."""
    g = copy.copy(tex)
    g.uniform = tex.uniform[:4] + (tex.spec.filter,)
    return g


def with_texture(spec: bench.SceneSpec, fn) -> bench.SceneSpec:
    out = copy.copy(spec)
    out.draws = [copy.copy(d) for d in spec.draws]
    for d in out.draws:
        d.uniforms = {k: (fn(v) if isinstance(v, pr.Texture) else v) for k, v in d.uniforms.items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("rows", nargs="*", default=["plane-bilinear", "plane-trilinear", "textured-mesh"])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    set_threads(1)
    for row in args.rows:
        base = scene(row, args.size)
        specs = {"generic": with_texture(base, generic_copy), "specialised": base}
        frames, images = {}, {}
        for name, s in specs.items():
            fb = bench.pyraster_framebuffer(s, args.size)
            frames[name] = bench.pyraster_frame(s, fb)
            frames[name]()
            images[name] = fb
        times: dict = {k: [] for k in specs}
        for _ in range(args.rounds):
            for name in specs:
                times[name].append(median_time(frames[name], args.repeat))
        med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
        a, b = (np.asarray(images[k].color) for k in specs)
        diff = np.abs(a.astype(int) - b.astype(int))
        print(f"{row:16s} generic {med['generic']:8.2f} ms  specialised {med['specialised']:8.2f} ms  "
              f"speed-up {med['generic'] / med['specialised']:.2f}x  bytes differing {int((diff > 0).sum())} "
              f"(max {int(diff.max())})", flush=True)


if __name__ == "__main__":
    main()
