"""Where the tile kernel's time goes, per part of the span loop: ablation of the generated code.

For a bench scene, the program variant's generated module (``Variant.path``) is copied and
re-compiled with parts of the per-pixel code taken out one after the other, each step keeping
what the next parts read alive (stored into a scratch array, see ``steps``), and every
version runs on the very arguments the draw passed to the tile kernel, on one thread
(part 0 of 1), the framebuffer restored before each run:

    full kernel
    - colour clamp, pack and store      (the shader's outputs, summed, go to the scratch array)
    - fragment shader                   (its outputs become the interpolated varyings)
    - perspective division              (iw = 1: no divide per pixel)
    - varying interpolation             (f_j = b0 + b1 + b2)
    - depth test and write              (z goes to the scratch array)
    - per-pixel weights and depth       (the loop body stores px)
    - the pixel loop                    (nfrag += span length: setup and row spans only)
    - the row loop (row_span per row)   (what is left: the bins' traversal and triangle setup)

The difference between two steps is the cost of the part taken out, in ns per fragment the
full kernel wrote. Run: ``python benchmarks/profile/span_ablation.py overdraw-8x plane-bilinear``
(``--size``, ``--repeat``). Needs the generated source as compiler.py writes it at the commit
named in docs/performance.md; a step whose pattern is not found is reported, not skipped silently.
"""
from __future__ import annotations

import argparse
import importlib.util
import re
import sys
import tempfile
from pathlib import Path

from common import captured_raster, first_draw, median_time, scene

I24 = " " * 24
# the pixel loop's first line: signed, as at a0efaba, or over np.uint64 indices (main since 54049ae)
PIXEL_LOOP = (r"                    for px in range\("
              r"(?:xl, xr \+ 1|np\.uint64\(xl\), np\.uint64\(xr \+ 1\))\):\n")


def _sub(src: str, pattern: str, repl: str, what: str, flags: int = re.M) -> str:
    out, n = re.subn(pattern, repl, src, flags=flags)
    if n == 0:
        raise ValueError(f"ablation step {what!r}: pattern not found in the generated kernel")
    return out


def _varyings(src: str) -> list[str]:
    return re.findall(rf"^{I24}(f\d+) = b0 \* ", src, re.M)


def steps(src: str) -> list[tuple[str, str]]:
    """(label, kernel source) for each cumulative ablation step.

    What a step no longer consumes is stored into ``sinkbuf`` (a small array read at the end), so
    LLVM keeps computing it: one store per pixel, no chain from pixel to pixel. A sink summed in a
    register would serialise the pixels on its adds, and one converted to int at the end is dead
    code to LLVM (float to int of a NaN is poison), so neither measures the right thing."""
    head, kernel = src.split("@njit(cache=True, nogil=True, error_model=\"numpy\")\ndef _pr_raster", 1)
    kernel = "@njit(cache=True, nogil=True, error_model=\"numpy\")\ndef _pr_raster" + kernel
    kernel = _sub(kernel, r"^(    for t in range\(part, ntx \* nty, nparts\):.*)$",
                  r"    sinkbuf = np.zeros(256)\n\1", "sink")
    kernel = _sub(kernel, r"^        frags\[t\] = nfrag$",
                  "        frags[t] = nfrag + (1 if sinkbuf[0] == -1.5 else 0)", "sink out")
    sink = f"{I24}sinkbuf[px & 255] = "
    out = [("full kernel", kernel)]
    fs = _varyings(kernel)
    # colour: from the first clamp to the packed store
    k = _sub(kernel, rf"^{I24}ch0 = float\(o0_0\)\n(?:.*\n)*?{I24}color\[py, px\] = pk$",
             f"{sink}o0_0 + o0_1 + o0_2 + o0_3", "colour store")
    out.append(("- colour clamp, pack and store", k))
    outs = ", ".join(fs[c % len(fs)] for c in range(4)) if fs else "0.0, 0.0, 0.0, 1.0"
    k = _sub(k, rf"^{I24}res = _pr_fs\(.*\)\n{I24}o0_0, o0_1, o0_2, o0_3 = res$",
             f"{I24}o0_0, o0_1, o0_2, o0_3 = {outs}", "fragment shader")
    out.append(("- fragment shader", k))
    k = _sub(k, rf"^{I24}iw = 1.0 / ws$", f"{I24}iw = 1.0", "perspective division")
    out.append(("- perspective division", k))
    k = _sub(k, rf"^{I24}(f\d+) = b0 \* .*$", rf"{I24}\1 = b0 + b1 + b2", "interpolation")
    out.append(("- varying interpolation", k))
    k = _sub(k, rf"^{I24}zb = .*\n{I24}if not \(.*\):\n{I24}    continue\n(?:{I24}depth\[py, px\] = zb\n)?",
             f"{I24}sinkbuf[(px + 128) & 255] = z\n", "depth test")
    out.append(("- depth test and write", k))
    body = re.compile(rf"^({PIXEL_LOOP})((?:{I24}.*\n)+)", re.M)
    m = body.search(k)
    if m is None:
        raise ValueError("ablation step 'weights': the pixel loop was not found")
    k = k[:m.start()] + m.group(1) + f"{sink}px\n{I24}nfrag += 1\n" + k[m.end():]
    out.append(("- per-pixel weights and depth", k))
    k = _sub(k, rf"^{PIXEL_LOOP}(?:{I24}.*\n)+", "                    nfrag += xr - xl + 1\n", "pixel loop")
    out.append(("- the pixel loop", k))
    rows = (r"^            for py in range\(by0, by1 \+ 1\):\n"
            r"(?:(?:                .*)?\n)*?                c2 \+= d2\n")
    k = _sub(k, rows,
             "            sinkbuf[k & 255] = float(c0 + c1 + c2 + d0 + d1 + d2) + ia + fa0 + fb0 + z0 + q0\n"
             "            nfrag += by1 - by0 + 1\n", "row loop")
    out.append(("- the row loop (row_span per row)", k))
    return [(label, head + body_) for label, body_ in out]


def load(src: str, folder: Path, name: str):
    path = folder / f"{name}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def ablate(name: str, size: int, repeat: int) -> tuple[list[tuple[str, float]], str]:
    """(label, ns per fragment) of each step for bench scene ``name``, one thread; the frame size."""
    spec = scene(name, size)
    with captured_raster() as calls:
        fb, frame = first_draw(spec, size)
    variant, args, (color0, depth0) = calls[-1]
    fragments = sum(s.fragments for s in frame.stats[-1:])
    color, depth, frags = args[13], args[14], args[15]

    def reset() -> None:
        color[...] = color0
        depth[...] = depth0
        frags[...] = 0

    results = []
    with tempfile.TemporaryDirectory(prefix="pyraster-ablation-") as tmp:
        for i, (label, src) in enumerate(steps(variant.path.read_text())):
            mod = load(src, Path(tmp), f"ablation_{variant.key}_{i}")
            kern = mod._pr_raster
            reset()
            kern(0, 1, *args)  # compile
            if i == 0:
                assert int(frags.sum()) == fragments, (int(frags.sum()), fragments)
            sec = median_time(lambda k=kern: k(0, 1, *args), repeat, reset)
            results.append((label, sec * 1e9 / fragments))
            print(f"  {name}: {label}: {results[-1][1]:.2f} ns/fragment", file=sys.stderr, flush=True)
    w, h = spec.size(size)
    return results, f"{w}x{h}, {fragments} fragments"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="+")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=11)
    args = ap.parse_args()
    for name in args.scenes:
        res, what = ablate(name, args.size, args.repeat)
        print(f"\n| {name} ({what}, 1 thread) | ns per fragment | part taken out: ns |")
        print("|---|---|---|")
        for i, (label, ns) in enumerate(res):
            part = "" if i == 0 else f"{res[i - 1][1] - ns:.2f}"
            print(f"| {label} | {ns:.2f} | {part} |")


if __name__ == "__main__":
    main()
