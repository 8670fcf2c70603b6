"""What it takes for LLVM to vectorise the span loop: the overdraw-8x pixel work in plain Numba.

Eight full-frame layers, each nearer than the last, drawn into an RGBA8 colour and a depth24
buffer at 1024x1024: per pixel the screen weights l0, l1, l2 (affine along the row), the depth
(clamped, scaled to 24 bits, rounded), the depth test and write, perspective-correct weights
(one division), four interpolated varyings, clamped, rounded and packed into one uint32 store:
what the tile kernel does per fragment for ``shaders.unlit``. Four versions of the same loop:

    as_generated       float64, ``continue`` on a failed depth test, 2D indexing with the pixel
                       index running from the span's start ``xl``, a signed run-time value, the
                       clamps written as ``x if x > 0.0 else 0.0`` (the template's code, without
                       tiles and edge functions)
    unsigned_index     the same, the pixel index a ``np.uint64``: Numba emits no negative-index
                       wrap-around for it, and LLVM vectorises the loop
    branchless_f64     float64, the same arithmetic (so the same bytes), the depth test as a
                       select (the old value stored back where it fails), a row of each buffer as
                       a 1D view, unsigned indices, clamps as min/max
    branchless_f32     the same in float32 (llvmpipe's precision); bytes may differ by rounding
    fused_f32          float32, depth and colour converted through int32

Each runs on one thread (CPU time), ns per fragment; the table also counts the packed (SIMD)
and scalar floating-point instructions in each function's machine code, and compares the images
with the first.
Run: ``python benchmarks/profile/span_loop.py [--size 1024] [--repeat 7]``.
"""
from __future__ import annotations

import argparse
import re

import numba
import numpy as np
from common import median_time

LAYERS = 8
D24 = 16777215.0


def layers(seed: int = 4) -> np.ndarray:
    """(LAYERS, 20) float64: per layer l-row constants (l_k at x = 0 of a row, d l_k / dx), z_k,
    q_k = 1/w_k (1, as the bench's quads) and the 4 varyings at the 3 vertices."""
    rng = np.random.default_rng(seed)
    out = np.zeros((LAYERS, 20))
    for k in range(LAYERS):
        out[k, 0:3] = (1.0, 0.0, 0.0)  # l at x = 0: the row starts at vertex 0's weight 1
        out[k, 3:6] = (-1.0, 1.0, 0.0)  # per pixel; scaled by 1 / width in the kernels
        out[k, 6:9] = 0.5 + 0.5 * np.linspace(0.7, -0.7, LAYERS)[k]  # window depth, constant
        out[k, 9:12] = 1.0
        out[k, 12:20] = rng.uniform(0.05, 0.95, 8)  # colours at vertex 0 and 1 (r, g, b, a)
    return out


@numba.njit(nogil=True, error_model="numpy")
def as_generated(color, depth, L, xl, xr):
    nfrag = 0
    h, w = color.shape
    inv_w = 1.0 / w
    for py in range(h):
        for k in range(L.shape[0]):
            l0s, l1s, l2s = L[k, 0], L[k, 1], L[k, 2]
            fa0, fa1, fa2 = L[k, 3] * inv_w, L[k, 4] * inv_w, L[k, 5] * inv_w
            z0, z1, z2, q0, q1, q2 = L[k, 6], L[k, 7], L[k, 8], L[k, 9], L[k, 10], L[k, 11]
            r0, r1, r2, r3 = L[k, 12], L[k, 13], L[k, 14], L[k, 15]
            s0, s1, s2, s3 = L[k, 16], L[k, 17], L[k, 18], L[k, 19]
            for px in range(xl, xr + 1):  # xl, xr: the row's span, known at run time only
                o = px - xl
                l0 = l0s + fa0 * o
                l1 = l1s + fa1 * o
                l2 = l2s + fa2 * o
                zr = l0 * z0 + l1 * z1 + l2 * z2
                z = min(max(zr, 0.0), 1.0)
                zb = np.uint32(np.rint(z * 16777215.0))
                if not (zb < depth[py, px]):
                    continue
                depth[py, px] = zb
                w0 = l0 * q0
                w1 = l1 * q1
                w2 = l2 * q2
                iw = 1.0 / (w0 + w1 + w2)
                b0 = w0 * iw
                b1 = w1 * iw
                b2 = w2 * iw
                c0 = b0 * r0 + b1 * s0 + b2 * 0.5
                c0 = c0 if c0 > 0.0 else 0.0
                c0 = c0 if c0 < 1.0 else 1.0
                c1 = b0 * r1 + b1 * s1 + b2 * 0.5
                c1 = c1 if c1 > 0.0 else 0.0
                c1 = c1 if c1 < 1.0 else 1.0
                c2 = b0 * r2 + b1 * s2 + b2 * 0.5
                c2 = c2 if c2 > 0.0 else 0.0
                c2 = c2 if c2 < 1.0 else 1.0
                c3 = b0 * r3 + b1 * s3 + b2 * 0.5
                c3 = c3 if c3 > 0.0 else 0.0
                c3 = c3 if c3 < 1.0 else 1.0
                pk = (np.uint32(np.rint(c0 * 255.0)) | (np.uint32(np.rint(c1 * 255.0)) << np.uint32(8))
                      | (np.uint32(np.rint(c2 * 255.0)) << np.uint32(16))
                      | (np.uint32(np.rint(c3 * 255.0)) << np.uint32(24)))
                color[py, px] = pk
                nfrag += 1
    return nfrag


@numba.njit(nogil=True, error_model="numpy")
def unsigned_index(color, depth, L, xl, xr):
    nfrag = 0
    h, w = color.shape
    inv_w = 1.0 / w
    for py in range(h):
        for k in range(L.shape[0]):
            l0s, l1s, l2s = L[k, 0], L[k, 1], L[k, 2]
            fa0, fa1, fa2 = L[k, 3] * inv_w, L[k, 4] * inv_w, L[k, 5] * inv_w
            z0, z1, z2, q0, q1, q2 = L[k, 6], L[k, 7], L[k, 8], L[k, 9], L[k, 10], L[k, 11]
            r0, r1, r2, r3 = L[k, 12], L[k, 13], L[k, 14], L[k, 15]
            s0, s1, s2, s3 = L[k, 16], L[k, 17], L[k, 18], L[k, 19]
            for px in range(np.uint64(xl), np.uint64(xr + 1)):  # no negative-index wrap-around
                o = px - np.uint64(xl)
                l0 = l0s + fa0 * o
                l1 = l1s + fa1 * o
                l2 = l2s + fa2 * o
                zr = l0 * z0 + l1 * z1 + l2 * z2
                z = min(max(zr, 0.0), 1.0)
                zb = np.uint32(np.rint(z * 16777215.0))
                if not (zb < depth[py, px]):
                    continue
                depth[py, px] = zb
                w0 = l0 * q0
                w1 = l1 * q1
                w2 = l2 * q2
                iw = 1.0 / (w0 + w1 + w2)
                b0 = w0 * iw
                b1 = w1 * iw
                b2 = w2 * iw
                c0 = b0 * r0 + b1 * s0 + b2 * 0.5
                c0 = c0 if c0 > 0.0 else 0.0
                c0 = c0 if c0 < 1.0 else 1.0
                c1 = b0 * r1 + b1 * s1 + b2 * 0.5
                c1 = c1 if c1 > 0.0 else 0.0
                c1 = c1 if c1 < 1.0 else 1.0
                c2 = b0 * r2 + b1 * s2 + b2 * 0.5
                c2 = c2 if c2 > 0.0 else 0.0
                c2 = c2 if c2 < 1.0 else 1.0
                c3 = b0 * r3 + b1 * s3 + b2 * 0.5
                c3 = c3 if c3 > 0.0 else 0.0
                c3 = c3 if c3 < 1.0 else 1.0
                pk = (np.uint32(np.rint(c0 * 255.0)) | (np.uint32(np.rint(c1 * 255.0)) << np.uint32(8))
                      | (np.uint32(np.rint(c2 * 255.0)) << np.uint32(16))
                      | (np.uint32(np.rint(c3 * 255.0)) << np.uint32(24)))
                color[py, px] = pk
                nfrag += 1
    return nfrag


@numba.njit(nogil=True, error_model="numpy")
def branchless_f64(color, depth, L, xl, xr):
    nfrag = 0
    h, w = color.shape
    inv_w = 1.0 / w
    for py in range(h):
        crow = color[py]
        drow = depth[py]
        for k in range(L.shape[0]):
            l0s, l1s, l2s = L[k, 0], L[k, 1], L[k, 2]
            fa0, fa1, fa2 = L[k, 3] * inv_w, L[k, 4] * inv_w, L[k, 5] * inv_w
            z0, z1, z2, q0, q1, q2 = L[k, 6], L[k, 7], L[k, 8], L[k, 9], L[k, 10], L[k, 11]
            r0, r1, r2, r3 = L[k, 12], L[k, 13], L[k, 14], L[k, 15]
            s0, s1, s2, s3 = L[k, 16], L[k, 17], L[k, 18], L[k, 19]
            for i in range(np.uint64(xl), np.uint64(xr + 1)):
                o = float(i - np.uint64(xl))
                l0 = l0s + fa0 * o
                l1 = l1s + fa1 * o
                l2 = l2s + fa2 * o
                zr = l0 * z0 + l1 * z1 + l2 * z2
                z = min(max(zr, 0.0), 1.0)
                zb = np.uint32(np.rint(z * 16777215.0))
                old = drow[i]
                ok = zb < old
                drow[i] = zb if ok else old
                w0 = l0 * q0
                w1 = l1 * q1
                w2 = l2 * q2
                iw = 1.0 / (w0 + w1 + w2)
                b0 = w0 * iw
                b1 = w1 * iw
                b2 = w2 * iw
                c0 = min(max(b0 * r0 + b1 * s0 + b2 * 0.5, 0.0), 1.0)
                c1 = min(max(b0 * r1 + b1 * s1 + b2 * 0.5, 0.0), 1.0)
                c2 = min(max(b0 * r2 + b1 * s2 + b2 * 0.5, 0.0), 1.0)
                c3 = min(max(b0 * r3 + b1 * s3 + b2 * 0.5, 0.0), 1.0)
                pk = (np.uint32(np.rint(c0 * 255.0)) | (np.uint32(np.rint(c1 * 255.0)) << np.uint32(8))
                      | (np.uint32(np.rint(c2 * 255.0)) << np.uint32(16))
                      | (np.uint32(np.rint(c3 * 255.0)) << np.uint32(24)))
                crow[i] = pk if ok else crow[i]
                nfrag += 1 if ok else 0
    return nfrag


@numba.njit(nogil=True, error_model="numpy")
def branchless_f32(color, depth, L, xl, xr):
    nfrag = 0
    h, w = color.shape
    inv_w = np.float32(1.0 / w)
    one, zero, d24, c255, half = (np.float32(1.0), np.float32(0.0), np.float32(16777215.0),
                                  np.float32(255.0), np.float32(0.5))
    for py in range(h):
        crow = color[py]
        drow = depth[py]
        for k in range(L.shape[0]):
            l0s, l1s, l2s = np.float32(L[k, 0]), np.float32(L[k, 1]), np.float32(L[k, 2])
            fa0 = np.float32(L[k, 3]) * inv_w
            fa1 = np.float32(L[k, 4]) * inv_w
            fa2 = np.float32(L[k, 5]) * inv_w
            z0, z1, z2 = np.float32(L[k, 6]), np.float32(L[k, 7]), np.float32(L[k, 8])
            q0, q1, q2 = np.float32(L[k, 9]), np.float32(L[k, 10]), np.float32(L[k, 11])
            r0, r1, r2, r3 = (np.float32(L[k, 12]), np.float32(L[k, 13]), np.float32(L[k, 14]),
                              np.float32(L[k, 15]))
            s0, s1, s2, s3 = (np.float32(L[k, 16]), np.float32(L[k, 17]), np.float32(L[k, 18]),
                              np.float32(L[k, 19]))
            for i in range(np.uint64(xl), np.uint64(xr + 1)):
                o = np.float32(i - np.uint64(xl))
                l0 = l0s + fa0 * o
                l1 = l1s + fa1 * o
                l2 = l2s + fa2 * o
                z = min(max(l0 * z0 + l1 * z1 + l2 * z2, zero), one)
                zb = np.uint32(np.rint(z * d24))
                old = drow[i]
                ok = zb < old
                drow[i] = zb if ok else old
                w0 = l0 * q0
                w1 = l1 * q1
                w2 = l2 * q2
                iw = one / (w0 + w1 + w2)
                b0, b1, b2 = w0 * iw, w1 * iw, w2 * iw
                c0 = min(max(b0 * r0 + b1 * s0 + b2 * half, zero), one)
                c1 = min(max(b0 * r1 + b1 * s1 + b2 * half, zero), one)
                c2 = min(max(b0 * r2 + b1 * s2 + b2 * half, zero), one)
                c3 = min(max(b0 * r3 + b1 * s3 + b2 * half, zero), one)
                pk = (np.uint32(np.rint(c0 * c255)) | (np.uint32(np.rint(c1 * c255)) << np.uint32(8))
                      | (np.uint32(np.rint(c2 * c255)) << np.uint32(16))
                      | (np.uint32(np.rint(c3 * c255)) << np.uint32(24)))
                crow[i] = pk if ok else crow[i]
                nfrag += 1 if ok else 0
    return nfrag


@numba.njit(nogil=True, error_model="numpy")
def fused_f32(color, depth, L, xl, xr):
    """As branchless_f32, with the float -> int conversions of int32 (cvtps2dq-able) values."""
    nfrag = 0
    h, w = color.shape
    inv_w = np.float32(1.0 / w)
    one, zero, d24, c255, half = (np.float32(1.0), np.float32(0.0), np.float32(16777215.0),
                                  np.float32(255.0), np.float32(0.5))
    for py in range(h):
        crow = color[py]
        drow = depth[py]
        for k in range(L.shape[0]):
            l0s, l1s, l2s = np.float32(L[k, 0]), np.float32(L[k, 1]), np.float32(L[k, 2])
            fa0 = np.float32(L[k, 3]) * inv_w
            fa1 = np.float32(L[k, 4]) * inv_w
            fa2 = np.float32(L[k, 5]) * inv_w
            z0, z1, z2 = np.float32(L[k, 6]), np.float32(L[k, 7]), np.float32(L[k, 8])
            q0, q1, q2 = np.float32(L[k, 9]), np.float32(L[k, 10]), np.float32(L[k, 11])
            r0, r1, r2, r3 = (np.float32(L[k, 12]), np.float32(L[k, 13]), np.float32(L[k, 14]),
                              np.float32(L[k, 15]))
            s0, s1, s2, s3 = (np.float32(L[k, 16]), np.float32(L[k, 17]), np.float32(L[k, 18]),
                              np.float32(L[k, 19]))
            for i in range(np.uint64(xl), np.uint64(xr + 1)):
                o = np.float32(i - np.uint64(xl))
                l0 = l0s + fa0 * o
                l1 = l1s + fa1 * o
                l2 = l2s + fa2 * o
                z = min(max(l0 * z0 + l1 * z1 + l2 * z2, zero), one)
                zb = np.int32(np.rint(z * d24))
                old = np.int32(drow[i])
                ok = zb < old
                drow[i] = np.uint32(zb if ok else old)
                w0 = l0 * q0
                w1 = l1 * q1
                w2 = l2 * q2
                iw = one / (w0 + w1 + w2)
                b0, b1, b2 = w0 * iw, w1 * iw, w2 * iw
                c0 = np.int32(np.rint(min(max(b0 * r0 + b1 * s0 + b2 * half, zero), one) * c255))
                c1 = np.int32(np.rint(min(max(b0 * r1 + b1 * s1 + b2 * half, zero), one) * c255))
                c2 = np.int32(np.rint(min(max(b0 * r2 + b1 * s2 + b2 * half, zero), one) * c255))
                c3 = np.int32(np.rint(min(max(b0 * r3 + b1 * s3 + b2 * half, zero), one) * c255))
                pk = np.uint32(c0 | (c1 << 8) | (c2 << 16) | (c3 << 24))
                crow[i] = pk if ok else crow[i]
                nfrag += 1 if ok else 0
    return nfrag


def packed_ops(fn) -> dict[str, int]:
    """Counts of packed (SIMD: ps/pd on xmm, ymm or zmm registers) and of scalar (ss/sd) floating
    point arithmetic instructions in the machine code of ``fn`` (all its compiled signatures)."""
    asm = "\n".join(fn.inspect_asm().values())
    arith = r"\tv(?:add|sub|mul|div|min|max|fmadd\w*|rndscale|round|sqrt|cvt\w*?)"
    return {"packed": len(re.findall(arith + r"p[sd]\s", asm)),
            "packed ymm/zmm": len(re.findall(arith + r"p[sd]\s+[^\n]*[yz]mm", asm)),
            "scalar": len(re.findall(arith + r"s[sd]\s", asm))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    L = layers()
    n = args.size
    color = np.zeros((n, n), np.uint32)
    depth = np.zeros((n, n), np.uint32)

    def reset() -> None:
        color.fill(0)
        depth.fill(16777215)

    images, rows = {}, []
    xl, xr = np.int64(0), np.int64(n - 1)  # full rows, passed as run-time values as the kernel's are
    for fn in (as_generated, unsigned_index, branchless_f64, branchless_f32, fused_f32):
        reset()
        frags = fn(color, depth, L, xl, xr)
        images[fn.__name__] = color.copy()
        sec = median_time(lambda f=fn: f(color, depth, L, xl, xr), args.repeat, reset)
        ops = packed_ops(fn)
        rows.append((fn.__name__, sec * 1e9 / frags, ops))
        print(f"  {fn.__name__}: {rows[-1][1]:.2f} ns/fragment, {ops}", flush=True)
    ref = images["as_generated"].view(np.uint8).astype(int)
    print(f"\n| span loop, {LAYERS} layers at {n}x{n}, 1 thread | ns per fragment | packed arithmetic "
          "(of which ymm/zmm) | scalar arithmetic | bytes differing from 'as generated' (max difference) |")
    print("|---|---|---|---|---|")
    for name, ns, ops in rows:
        d = np.abs(images[name].view(np.uint8).astype(int) - ref)
        print(f"| {name} | {ns:.2f} | {ops['packed']} ({ops['packed ymm/zmm']}) | {ops['scalar']} | "
              f"{np.count_nonzero(d)} ({d.max()}) |")


if __name__ == "__main__":
    main()
