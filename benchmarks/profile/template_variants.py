"""Candidate changes to the generated tile kernel, measured before anyone makes them.

For each bench scene, the program variant's generated module is copied and compiled with a
change applied, run on the draw's own tile-kernel arguments on one thread (CPU time; the
framebuffer restored before each run), and its colour and depth bytes compared with the
unchanged kernel's. Changes:

    unsigned-index   the pixel loop runs over ``np.uint64`` indices: Numba then emits no
                     negative-index wrap-around for ``depth[py, px]`` and ``color[py, px]``, and
                     LLVM vectorises the span loop (its packed SIMD instructions are counted)
    inline-sampler   the fragment shader's ``pr.texture`` / ``pr.texture_grad`` call replaced by
                     the same generated sampler source (``glsl``'s, private) compiled with Numba's
                     ``inline="always"``: no call per pixel, so no reference counting of the
                     texture's arrays per sample (``NRT_incref`` / ``NRT_decref``)
    both             the two together

Run: ``python benchmarks/profile/template_variants.py overdraw-8x plane-bilinear``. Reads the
generated source as compiler.py writes it at the commit named in docs/performance.md.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from common import captured_raster, first_draw, median_time, scene
from span_ablation import load
from span_loop import packed_ops

I20, I24 = " " * 20, " " * 24
PIXEL_LOOP = f"{I20}for px in range(xl, xr + 1):\n{I24}o = px - xl\n"
UNSIGNED_LOOP = f"{I20}for px in range(np.uint64(xl), np.uint64(xr + 1)):\n{I24}o = px - np.uint64(xl)\n"


def unsigned_index(src: str) -> str:
    if UNSIGNED_LOOP in src:
        raise ValueError("unsigned-index: the kernel's pixel loop is unsigned already (main since 54049ae)")
    if PIXEL_LOOP not in src:
        raise ValueError("unsigned-index: the pixel loop was not found in the generated kernel")
    return src.replace(PIXEL_LOOP, UNSIGNED_LOOP)


def inline_sampler(src: str) -> str:
    """Route the shader's sampler call through an inline="always" copy of the same sampler."""
    from pyraster.frontend import glsl

    calls = {
        "pr.texture(": ("tex, coord", glsl._tex_setup(["coord[0]", "coord[1]"]), "0.0"),
        "pr.texture_grad(": ("tex, coord, d_dx, d_dy",
                             glsl._tex_setup(["coord[0]", "coord[1]"])
                             + glsl._tex_lambda_src(["d_dx[0]", "d_dx[1]"], ["d_dy[0]", "d_dy[1]"]),
                             "lam_grad"),
    }
    out, found = src, False
    for call, (params, setup, lam) in calls.items():
        if call not in out:
            continue
        found = True
        name = "_inline_" + call[3:-1]
        impl = glsl._tex_sampler_src(params, setup, 2, lam).replace("def impl(", f"def {name}_py(")
        out = out.replace(call, f"{name}(")
        wrapped = f"\n{impl}\n{name} = _numba_njit(inline='always')({name}_py)\n"
        out = out.replace("\n_PrAttributes = ", wrapped + "\n_PrAttributes = ", 1)
    if not found:
        raise ValueError("inline-sampler: the shader calls no 2D sampler")
    return out


CHANGES = {"unsigned-index": [unsigned_index], "inline-sampler": [inline_sampler],
           "both": [unsigned_index, inline_sampler]}


def measure(name: str, changes: list[str], size: int, repeat: int) -> list[tuple]:
    spec = scene(name, size)
    with captured_raster() as calls:
        fb, frame = first_draw(spec, size)
    variant, args, (color0, depth0) = calls[-1]
    color, depth, frags = args[13], args[14], args[15]

    def reset() -> None:
        color[...] = color0
        depth[...] = depth0
        frags[...] = 0

    src0 = variant.path.read_text()
    rows, ref = [], None
    with tempfile.TemporaryDirectory(prefix="pyraster-variants-") as tmp:
        for i, label in enumerate(["as generated"] + changes):
            src = src0
            try:
                for change in CHANGES.get(label, []):
                    src = change(src)
            except ValueError as e:
                rows.append((label, None, None, None, str(e)))
                continue
            kern = load(src, Path(tmp), f"variant_{variant.key}_{i}")._pr_raster
            reset()
            kern(0, 1, *args)
            got = (color.copy(), depth.copy())
            n = int(frags.sum())
            ref = got if ref is None else ref
            same = np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
            sec = median_time(lambda k=kern: k(0, 1, *args), repeat, reset)
            packed = packed_ops(kern)["packed"]
            rows.append((label, sec * 1e9 / n, packed, same, ""))
            print(f"  {name}: {label}: {rows[-1][1]:.2f} ns/fragment, {packed} packed, same bytes {same}",
                  file=sys.stderr, flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--changes", default=",".join(CHANGES))
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    changes = args.changes.split(",")
    print("| scene | kernel | ns per fragment | speed-up | packed (SIMD) arithmetic | same bytes |")
    print("|---|---|---|---|---|---|")
    for name in args.scenes:
        rows = measure(name, changes, args.size, args.repeat)
        base = rows[0][1]
        for label, ns, packed, same, err in rows:
            if ns is None:
                print(f"| {name} | {label} | - | - | - | {err} |")
            else:
                same_text = "yes" if same else "NO"
                print(f"| {name} | {label} | {ns:.2f} | {base / ns:.2f} | {packed} | {same_text} |")


if __name__ == "__main__":
    main()
