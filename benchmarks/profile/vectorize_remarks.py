"""Why LLVM leaves a texture-sampling span loop scalar: its loop vectoriser's remarks on the
smallest such loop (docs/performance.md, section 9).

The loop reads a float32 texel array at computed, clamped indices (a gather) and stores one
packed value per pixel, as the tile kernel's span loop does with ``pr.texture``. LLVM's remark
is "cannot identify array bounds": to vectorise it must check at run time that the stores cannot
overlap the reads, and it cannot bound a read whose index comes from a float-to-integer
conversion and a clamp, so it gives up before weighing gathers at all. The same loop reading the
texels at the pixel's own index vectorises (printed second, for contrast).

Run: ``python benchmarks/profile/vectorize_remarks.py``; the remarks are LLVM's own (options
``-pass-remarks*=loop-vectorize``), printed on stderr as the loops compile.
"""
from __future__ import annotations

import math
import time

import llvmlite.binding as llvm
import numba
import numpy as np

for option in ("-pass-remarks=loop-vectorize", "-pass-remarks-missed=loop-vectorize",
               "-pass-remarks-analysis=loop-vectorize"):
    llvm.set_option("", option)


@numba.njit(error_model="numpy")
def gathered(tex, u, out, s):
    last = tex.shape[0] - 1
    for i in range(np.uint64(0), np.uint64(u.shape[0])):
        x = u[i] * s
        fl = math.floor(x)
        a = x - fl
        j = min(max(int(fl), 0), last)
        k = min(max(int(fl) + 1, 0), last)
        out[i] = np.uint32(np.int32(np.rint(255.0 * ((1.0 - a) * tex[j] + a * tex[k]))))


@numba.njit(error_model="numpy")
def streamed(tex, u, out, s):
    for i in range(np.uint64(0), np.uint64(u.shape[0])):
        a = u[i] * s - math.floor(u[i] * s)
        out[i] = np.uint32(np.int32(np.rint(255.0 * ((1.0 - a) * tex[i] + a * tex[i]))))


def main() -> None:
    n = 1 << 20
    tex = np.random.default_rng(0).random(n).astype(np.float32)
    u = np.random.default_rng(1).random(n)
    out = np.zeros(n, np.uint32)
    for fn in (gathered, streamed):
        print(f"--- {fn.__name__}: compiling (LLVM's remarks follow)", flush=True)
        fn(tex, u, out, float(n - 1))
        t = time.perf_counter()
        for _ in range(10):
            fn(tex, u, out, float(n - 1))
        ns = (time.perf_counter() - t) / 10 / n * 1e9
        asm = fn.inspect_asm(fn.signatures[0])
        packed = sum(asm.count(op) for op in ("vmulpd", "vaddpd", "vfmadd"))
        print(f"{fn.__name__}: {ns:.2f} ns per element; {asm.count('vgather')} gathers, "
              f"{packed} packed double multiplies and adds in its machine code", flush=True)


if __name__ == "__main__":
    main()
