"""What one texture sample costs, and why: pyraster's samplers in a plain Numba loop.

The texture coordinates are those of the bench's ``plane-bilinear`` frame (each pixel's uv as
pyraster interpolates it, read back from an rgba32f framebuffer), so the access pattern is the
real one: magnified near the bottom of the frame, minified many times near the top. Each loop
stores one value per sample (no chain between samples) and runs on one thread; times are CPU
time, ns per sample:

    texture 1024 bilinear    ``pr.texture`` on the bench's 1024x1024 texture (float32 RGBA texels,
                             16 bytes each: 16 MiB), all pixels / the bottom quarter / the top quarter
    texture 64 bilinear      the same uv on a 64x64 texture (64 KiB, cache-resident)
    ... wrapped              the plane's uv brought into [0, 1) in numpy first: no remainder in the
                             sampler's repeat wrap (the texels read are the same)
    texture 1024 nearest     ``filter="nearest"``
    texture_lod trilinear    ``pr.texture_lod`` on the mip chain, the level of detail from the
                             uv differences between neighbouring pixels (numpy, outside the loop)
    texture_grad trilinear   ``pr.texture_grad`` with those differences as derivatives (what
                             ``shaders.textured`` calls: the level of detail computed per sample)
    rgba8 float32 sketch     a bilinear sampler written for speed, as a reference for what the
                             work costs: texels packed 4 bytes each (uint32), power-of-two
                             repeat by masking, float32 weights; it is compared with ``pr.texture``

Run: ``python benchmarks/profile/sampler.py [--size 1024] [--repeat 7]``.
"""
from __future__ import annotations

import argparse

import numba
import numpy as np
from common import bench, median_time, pr


@pr.fragment
def fs_uv(v, u):
    return (v[0][0], v[0][1], 0.0, 1.0)  # the interpolated uv, as colour


def plane_uv(size: int) -> np.ndarray:
    """(size * size, 2) float64: each pixel's uv in the plane-bilinear frame, rows top to bottom."""
    from pyraster.shaders import textured

    spec = bench.ground_plane(size, mipmap=False)
    spec.program = pr.Program(textured.vs, fs_uv)
    fb = pr.Framebuffer(size, size, color="rgba32f", depth="depth24")
    d = spec.draws[0]
    fb.clear((0.0, 0.0, 0.0, 0.0), 1.0)
    pr.draw(fb, spec.program, d.attributes, d.indices, d.uniforms, depth_func="less")
    assert (fb.color[..., 3] == 1.0).all(), "the plane covers the frame"
    return fb.color[..., :2].reshape(-1, 2).astype(np.float64)


def lod_of(uv: np.ndarray, size: int, tex_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lambda, d uv / dx, d uv / dy) per pixel from forward differences of neighbouring pixels."""
    g = uv.reshape(size, size, 2)
    dx = np.diff(g, axis=1, append=g[:, -1:] * 2 - g[:, -2:-1])
    dy = np.diff(g, axis=0, append=g[-1:] * 2 - g[-2:-1])
    rho2 = np.maximum(((dx * tex_size) ** 2).sum(-1), ((dy * tex_size) ** 2).sum(-1))
    lam = 0.5 * np.log2(np.maximum(rho2, 1e-30))
    return lam.reshape(-1), dx.reshape(-1, 2), dy.reshape(-1, 2)


@numba.njit(nogil=True, error_model="numpy")
def loop_texture(tex, uv, out):
    for i in range(uv.shape[0]):
        c = pr.texture(tex, (uv[i, 0], uv[i, 1]))
        out[i] = c[0] + c[1] + c[2] + c[3]


@numba.njit(nogil=True, error_model="numpy")
def loop_texture_lod(tex, uv, lam, out):
    for i in range(uv.shape[0]):
        c = pr.texture_lod(tex, (uv[i, 0], uv[i, 1]), lam[i])
        out[i] = c[0] + c[1] + c[2] + c[3]


@numba.njit(nogil=True, error_model="numpy")
def loop_texture_grad(tex, uv, dx, dy, out):
    for i in range(uv.shape[0]):
        c = pr.texture_grad(tex, (uv[i, 0], uv[i, 1]), (dx[i, 0], dx[i, 1]), (dy[i, 0], dy[i, 1]))
        out[i] = c[0] + c[1] + c[2] + c[3]


@numba.njit(nogil=True, error_model="numpy", fastmath=False)
def loop_rgba8(texels, shift, uv, out):
    """Bilinear, repeat, on a power-of-two square of packed RGBA8 texels, float32 arithmetic."""
    n = np.int64(1) << shift
    mask = n - 1
    nf = np.float32(n)
    inv = np.float32(1.0 / 255.0)
    for i in range(uv.shape[0]):
        x = np.float32(uv[i, 0]) * nf - np.float32(0.5)
        y = np.float32(uv[i, 1]) * nf - np.float32(0.5)
        fx = np.floor(x)
        fy = np.floor(y)
        ax = x - fx
        ay = y - fy
        x0 = np.int64(fx) & mask
        y0 = np.int64(fy) & mask
        x1 = (x0 + 1) & mask
        y1 = (y0 + 1) & mask
        t00 = texels[(y0 << shift) | x0]
        t01 = texels[(y0 << shift) | x1]
        t10 = texels[(y1 << shift) | x0]
        t11 = texels[(y1 << shift) | x1]
        acc = np.float32(0.0)
        for c in range(4):
            s = np.uint32(8 * c)
            a = np.float32((t00 >> s) & np.uint32(255))
            b = np.float32((t01 >> s) & np.uint32(255))
            d = np.float32((t10 >> s) & np.uint32(255))
            e = np.float32((t11 >> s) & np.uint32(255))
            top = a + (b - a) * ax
            bot = d + (e - d) * ax
            acc += (top + (bot - top) * ay) * inv
        out[i] = acc


def packed(tex: pr.Texture) -> np.ndarray:
    """The base level of a square power-of-two texture as uint32 RGBA8, rows from t = 0 up."""
    w, h = tex.size
    x = np.rint(np.clip(tex.data[:4 * w * h], 0, 1) * 255).astype(np.uint8)
    return x.view(np.uint32).copy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    size = args.size
    uv = plane_uv(size)
    img = bench.bench_image()
    quarter = size * size // 4
    parts = {"all": uv, "bottom quarter (magnified)": uv[-quarter:],
             "top quarter (minified)": uv[:quarter]}
    tex = pr.Texture(img)
    small = pr.Texture(img[::16, ::16])
    near = pr.Texture(img, filter="nearest")
    mip = pr.Texture(img, mipmap=True)
    lam, dx, dy = lod_of(uv, size, 1024)
    rows = []

    def timed(label: str, fn, n: int) -> None:
        fn()
        sec = median_time(fn, args.repeat)
        rows.append((label, sec * 1e9 / n))
        print(f"  {label}: {rows[-1][1]:.1f} ns/sample", flush=True)

    for part, coords in parts.items():
        out = np.empty(len(coords))
        for label, t in (("texture 1024 bilinear", tex), ("texture 64 bilinear", small)):
            timed(f"{label}, {part}", lambda c=coords, o=out, t=t: loop_texture(t.uniform, c, o), len(coords))
    out = np.empty(len(uv))
    wrapped = uv - np.floor(uv)  # the same texels: repeat wraps whole periods
    outside = float(np.mean((uv < 0.0) | (uv >= 1.0)))
    timed(f"texture 1024 bilinear, uv wrapped into [0, 1) beforehand ({100 * outside:.0f}% were outside)",
          lambda: loop_texture(tex.uniform, wrapped, out), len(uv))
    timed("texture 1024 nearest, all", lambda: loop_texture(near.uniform, uv, out), len(uv))
    timed("texture_lod trilinear, all", lambda: loop_texture_lod(mip.uniform, uv, lam, out), len(uv))
    timed("texture_grad trilinear, all", lambda: loop_texture_grad(mip.uniform, uv, dx, dy, out), len(uv))
    texels = packed(tex)
    timed("rgba8 float32 sketch, all", lambda: loop_rgba8(texels, 10, uv, out), len(uv))
    ref = np.empty(len(uv))
    loop_texture(tex.uniform, uv, ref)
    loop_rgba8(texels, 10, uv, out)
    print(f"\nsketch vs pr.texture: max |difference| of the channel sums {np.abs(out - ref).max():.2e}")
    print(f"\n| sampler, plane-bilinear's uv ({size}x{size}), 1 thread | ns per sample |")
    print("|---|---|")
    for label, ns in rows:
        print(f"| {label} | {ns:.1f} |")


if __name__ == "__main__":
    main()
