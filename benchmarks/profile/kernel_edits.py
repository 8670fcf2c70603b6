"""Textual edits of a bench row's generated tile module, each compiled and run on the row's own
captured tile-kernel arguments: the instrument of docs/performance.md, section 8.

For the row, every draw's tile-kernel call is captured (``common.captured_raster``); the
variant's generated module is then copied with each combination of edits applied (regular
expressions on its source, or the ``split`` rewrite), compiled, and all versions run in turn on
the captured arguments, one thread, CPU time, ``--repeat`` rounds alternating the versions (so the
machine's load falls on all alike). Printed per version: the median and the minimum of the
frame's kernel time (all its draws) and a digest of the colour and depth bytes of the last draw,
to compare with the unchanged kernel's ("base").

Edits (an edit whose pattern is not in the source stops the run: the code has changed):

    clamp    the rgba8 clamps as ``min(1.0, max(0.0, x))`` (on main since 37dd572)
    cvt32    unorm conversions through int32 (on main since 37dd572)
    o32      the pixel offset o through int32 before its conversion to double
    ofl      the pixel offset as a signed int64 difference, converted to double
    so32     float32 tier: the offset through int32 (on main since 96728c1)
    nolog    textured-mesh's ``texture_grad`` replaced by ``texture_lod`` at level 0.3
    notex    textured-mesh's texture replaced by a constant colour from the uv
    nonorm   textured-mesh's ``normalize`` removed
    split    the span loop in two: everything up to the varyings' tuple per pixel into row
             buffers (the depth test included), then the shader and the stores

Run: ``python benchmarks/profile/kernel_edits.py plane-bilinear base split [--precision float32]``
(edits combine with ``+``: ``clamp+cvt32``).
"""
from __future__ import annotations

import argparse
import hashlib
import importlib.util
import re
import statistics
import tempfile
from pathlib import Path

from common import captured_raster, first_draw, scene, set_threads, time_draws, with_precision

_I = " " * 24  # the pixel loop body's indent in the generated module
_LOOP = " " * 20 + "for px in range(np.uint64(xl), np.uint64(xr + 1)):"
_TEXGRAD = r"pr\.texture_grad\(u\.texture, v\[1\], dv\[0\]\[1\], dv\[1\]\[1\]\)"
EDITS = {
    "clamp": [(r"(ch\d) = \1 if \1 > 0\.0 else 0\.0\n(\s*)\1 = \1 if \1 < 1\.0 else 1\.0",
               r"\1 = min(1.0, max(0.0, \1))")],
    "cvt32": [(r"np\.uint32\(np\.rint\(([^()]*(?:\([^()]*\))?[^()]*)\)\)",
               r"np.uint32(np.int32(np.rint(\1)))")],
    "o32": [(r"o = px - np\.uint64\(xl\)", "o = np.float64(np.int32(px - np.uint64(xl)))")],
    "ofl": [(r"o = px - np\.uint64\(xl\)", "o = float(np.int64(px) - np.int64(xl))")],
    "so32": [(r"so = np\.float32\(o\)", "so = np.float32(np.int32(o))")],
    "nolog": [(_TEXGRAD, "pr.texture_lod(u.texture, v[1], 0.3)")],
    "notex": [(r"texel = " + _TEXGRAD, "texel = pr.vec4(v[1][0], v[1][1], 0.5, 1.0)")],
    "nonorm": [(r"n = pr\.normalize\(v\[0\]\)", "n = v[0]")],
}


def split(src: str) -> str:
    """The span loop in two at the line building the varyings' tuple ``v``: the first loop runs
    the per-pixel code before it (its ``continue`` on a failed depth test included) and stores
    the names the rest reads into row buffers with a flag per pixel; the second runs the rest
    for the flagged pixels."""
    a = src.index(_LOOP)
    b = src.index(_I + "nfrag += 1", a) + len(_I + "nfrag += 1\n")
    lines = src[a:b].split("\n")[1:]
    cut = next(i for i, x in enumerate(lines) if x.startswith(_I + "v = "))
    first, rest = lines[:cut], lines[cut:]
    defined = set(re.findall(r"^\s*(\w+) = ", "\n".join(first), re.M)) - {"o"}
    used = sorted(n for n in defined if re.search(rf"\b{n}\b", "\n".join(rest)))
    out = [_LOOP, _I + "o = px - np.uint64(xl)", _I + "sok[o] = False"]
    out += [x for x in first if x.strip() != "o = px - np.uint64(xl)"]
    out += [_I + f"sbuf[{k}, o] = {n}" for k, n in enumerate(used)] + [_I + "sok[o] = True"]
    out += [_LOOP, _I + "o = px - np.uint64(xl)", _I + "if not sok[o]:", _I + "    continue"]
    out += [_I + f"{n} = sbuf[{k}, o]" for k, n in enumerate(used)] + rest
    src = src[:a] + "\n".join(out) + src[b:]
    return src.replace("    u = _PrUniforms(*ut)\n", "    u = _PrUniforms(*ut)\n"
                       f"    sbuf = np.empty(({max(len(used), 1)}, tile), np.float64)\n"
                       "    sok = np.empty(tile, np.bool_)\n", 1)


def edited(src: str, combo: list[str]) -> str:
    for e in combo:
        if e == "split":
            src = split(src)
            continue
        for pat, rep in EDITS[e]:
            src, n = re.subn(pat, rep, src)
            if not n:
                raise SystemExit(f"edit {e!r}: its pattern is not in the generated module")
    return src


def load(src: str, tag: str):
    path = Path(tempfile.mkdtemp()) / f"pr_edit_{tag}.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module._pr_raster


def run(kernel, calls) -> tuple[float, str]:
    total = time_draws(calls, [kernel] * len(calls))
    last = calls[-1][1]
    return total, hashlib.sha1(last[13].tobytes() + last[14].tobytes()).hexdigest()[:10]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("row", help="bench row name")
    ap.add_argument("versions", nargs="+", help="'base' or edits joined by '+'")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--precision", choices=("float64", "float32"), default=None)
    args = ap.parse_args()
    set_threads(1)
    spec = with_precision(scene(args.row, args.size), args.precision)
    with captured_raster() as calls:
        first_draw(spec, args.size)
    src = calls[-1][0].path.read_text()
    kernels = []
    for v in args.versions:
        combo = [] if v == "base" else v.split("+")
        kernel = load(edited(src, combo), "_".join(combo) or "base")
        run(kernel, calls)  # compiles
        kernels.append((v, kernel))
    times: dict[str, list[float]] = {v: [] for v, _ in kernels}
    digest = {}
    for _ in range(args.repeat):
        for v, kernel in kernels:
            t, digest[v] = run(kernel, calls)
            times[v].append(t)
    for v, _ in kernels:
        print(f"{args.row} {v}: median {statistics.median(times[v]) * 1e3:.2f} ms, "
              f"min {min(times[v]) * 1e3:.2f} ms; bytes {digest[v]}", flush=True)


if __name__ == "__main__":
    main()
