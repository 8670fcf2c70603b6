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
    inline   the fragment shader IR-inlined into the tile kernel (Numba's ``inline="always"``)
    c64      float32 tier: the rgba8 clamp and scale in float64 again (as before b077649; alone,
             with the int64 counter, the float32 conversion had measured no change)
    z64      float32 tier: the unorm depth scale in float64 again (as before 157f075)
    cnt64    the row's fragment counter as an int64 again (as before b077649): the float32
             tier's span loops then vectorise 4 lanes wide instead of 8
    zskip    a vectorised pass counting each row's fragments that pass the depth test; rows where
             none does are skipped
    zscan    each row's span narrowed, by scalar scans from both ends, to its first and last pixel
             that pass the depth test
    zblock   the same by blocks of 16 pixels, on spans longer than 32 (``zblock8``: blocks of 8)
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
    "o32": [(r"o = px - np\.uint64\(xa\)", "o = np.float64(np.int32(px - np.uint64(xa)))")],
    "ofl": [(r"o = px - np\.uint64\(xa\)", "o = float(np.int64(px) - np.int64(xa))")],
    "so32": [(r"so = np\.float32\(o\)", "so = np.float32(np.int32(o))")],
    "nolog": [(_TEXGRAD, "pr.texture_lod(u.texture, v[1], 0.3)")],
    "notex": [(r"texel = " + _TEXGRAD, "texel = pr.vec4(v[1][0], v[1][1], 0.5, 1.0)")],
    "nonorm": [(r"n = pr\.normalize\(v\[0\]\)", "n = v[0]")],
    "c64": [(r"min\(np\.float32\(1\.0\), max\(np\.float32\(0\.0\), np\.float32\((o\d_\d)\)\)\)",
             r"min(1.0, max(0.0, float(\1)))"),
            (r"\* np\.float32\(255\.0\)\)", "* 255.0)")],
    "z64": [(r"np\.rint\(z \* np\.float32\((\d+\.0)\)\)", r"np.rint(z * \1)")],
    "cnt64": [(r"nrow = np\.int32\(nrow \+ 1\)", "nrow += 1")],
    "inline": [(r"_pr_njit\(_pr_fs_py, \*\*_PR_COPY\)", "_pr_njit(_pr_fs_py, inline='always', **_PR_COPY)")],
}


def split(src: str) -> str:
    """The span loop in two at the line building the varyings' tuple ``v``: the first loop runs
    the per-pixel code before it (its ``continue`` on a failed depth test included) and stores
    the names the rest reads into row buffers with a flag per pixel; the second runs the rest
    for the flagged pixels."""
    a = src.index(_LOOP)
    b = src.index(_I + "nrow = np.int32(nrow + 1)", a) + len(_I + "nrow = np.int32(nrow + 1)\n")
    lines = src[a:b].split("\n")[1:]
    cut = next(i for i, x in enumerate(lines) if x.startswith(_I + "v = "))
    first, rest = lines[:cut], lines[cut:]
    defined = set(re.findall(r"^\s*(\w+) = ", "\n".join(first), re.M)) - {"o"}
    used = sorted(n for n in defined if re.search(rf"\b{n}\b", "\n".join(rest)))
    out = [_LOOP, _I + "o = px - np.uint64(xa)", _I + "sok[o] = False"]
    out += [x for x in first if x.strip() != "o = px - np.uint64(xa)"]
    out += [_I + f"sbuf[{k}, o] = {n}" for k, n in enumerate(used)] + [_I + "sok[o] = True"]
    out += [_LOOP, _I + "o = px - np.uint64(xa)", _I + "if not sok[o]:", _I + "    continue"]
    out += [_I + f"{n} = sbuf[{k}, o]" for k, n in enumerate(used)] + rest
    src = src[:a] + "\n".join(out) + src[b:]
    return src.replace("    u = _PrUniforms(*ut)\n", "    u = _PrUniforms(*ut)\n"
                       f"    sbuf = np.empty(({max(len(used), 1)}, tile), np.float64)\n"
                       "    sok = np.empty(tile, np.bool_)\n", 1)


def _early_test(src: str) -> tuple[int, int, str, list[str]]:
    """Where the span loop starts and its body begins, the early depth test's condition, and the
    body's lines before that test (the interpolation of z and its encoding)."""
    a = src.index(_LOOP)
    head = src.index("\n", a) + 1
    m = re.compile(r"^" + _I + r"if not \((.*)\):\n" + _I + r"    continue\n", re.M).search(src, head)
    if m is None:
        raise SystemExit("the span loop has no early depth test to rewrite")
    body = [x for x in src[head:m.start()].split("\n") if x.strip() and not x.strip().startswith("#")]
    return a, head, m.group(1), body


def zskip(src: str) -> str:
    """Before each row's span loop, a loop of its own counting the span's pixels that pass the
    depth test (interpolation of z, encoding, comparison: no stores, so LLVM vectorises it); a row
    where none passes is skipped."""
    a, _, cond, body = _early_test(src)
    pre = [_I[4:] + "nvis = 0", _LOOP] + body + [_I + f"nvis += 1 if {cond} else 0",
                                               _I[4:] + "if nvis == 0:", _I + "xr = xl - 1"]
    return src[:a] + "\n".join(pre) + "\n" + src[a:]


def zscan(src: str) -> str:
    """Each row's span narrowed to its first and last pixel that pass the depth test, found by
    scalar scans from both ends (the same interpolation, encoding and comparison as the span
    loop's; ``o`` still counts from the span's left end, so the bytes are the same)."""
    a, head, cond, body = _early_test(src)
    j = _I[4:]
    pre = [j + "xq = xl", j + "while xq <= xr:", _I + "px = np.uint64(xq)"] + body + [
        _I + f"if {cond}:", _I + "    break", _I + "xq += 1",
        j + "xe = xr", j + "while xe > xq:", _I + "px = np.uint64(xe)"] + body + [
        _I + f"if {cond}:", _I + "    break", _I + "xe -= 1",
        j + "for px in range(np.uint64(xq), np.uint64(xe + 1)):"]
    return src[:a] + "\n".join(pre) + "\n" + src[head:]


def zblock(src: str, b: int = 16) -> str:
    """On spans of more than 2 blocks of ``b`` pixels, whole blocks at either end in which no
    pixel passes the depth test are cut off the span before its loop: each block's test is a
    loop of ``b`` iterations counting the pixels that pass (no stores: LLVM vectorises it). The
    span loop still tests every pixel it runs, from the same ``o``: same bytes."""
    a, head, cond, body = _early_test(src)
    j = _I[4:]
    k1, k2 = _I + "    ", _I + "        "
    count = [k2 + x.strip() for x in body] + [k2 + f"nv += 1 if {cond} else 0"]
    pre = [j + "xq = xl", j + "xe = xr", j + f"if xr - xl >= {2 * b}:",
           _I + f"while xq + {b - 1} <= xr:", k1 + "nv = 0", k1 + f"for k in range({b}):",
           k2 + "px = np.uint64(xq + k)"] + count + [
           k1 + "if nv > 0:", k2 + "break", k1 + f"xq += {b}",
           _I + f"while xe - {b - 1} >= xq:", k1 + "nv = 0", k1 + f"for k in range({b}):",
           k2 + f"px = np.uint64(xe - {b - 1} + k)"] + count + [
           k1 + "if nv > 0:", k2 + "break", k1 + f"xe -= {b}",
           j + "for px in range(np.uint64(xq), np.uint64(xe + 1)):"]
    return src[:a] + "\n".join(pre) + "\n" + src[head:]


# the edits that rewrite the source's structure rather than substitute patterns
REWRITES = {"split": split, "zskip": zskip, "zscan": zscan, "zblock": zblock,
            "zblock8": lambda s: zblock(s, 8)}


def edited(src: str, combo: list[str]) -> str:
    for e in combo:
        if e in REWRITES:
            src = REWRITES[e](src)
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
