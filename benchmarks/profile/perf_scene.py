"""Profile a bench scene with Linux perf, Numba's JIT code included.

perf sees Numba's compiled kernels as anonymous ``[JIT]`` addresses. ``run`` draws a bench scene
frame after frame and, once its kernels are loaded, writes ``/tmp/perf-<pid>.map`` (the map perf
reads for JIT code: start, size and name of every function of every Numba dispatcher loaded,
from each library's object code: ``nm -S`` for sizes, the JIT's own addresses), and, with
``--dump DIR``, the machine code of the functions too, so that ``annotate`` can count samples
per instruction with objdump::

    apt-get install -y linux-perf binutils
    mkfifo /tmp/ctl /tmp/ack   # so that perf samples the frames, not the compilation before them
    perf record -e cpu-clock -F 4999 -D -1 --control=fifo:/tmp/ctl,/tmp/ack -o /tmp/plane.data -- \\
        python benchmarks/profile/perf_scene.py run plane-bilinear --frames 40 --dump /tmp/plane-code \\
        --ctl /tmp/ctl --ack /tmp/ack
    perf report -i /tmp/plane.data --stdio --sort dso,sym | head -40
    python benchmarks/profile/perf_scene.py annotate /tmp/plane.data /tmp/plane-code --top 40

Everything is compiled afresh in a temporary cache folder (Numba keeps no object code of what
it loads from its cache), about 20 s before the frames start. ``--threads 1`` keeps the profile
to one thread (the tile kernel's parts run on pool threads
otherwise; perf follows them either way).
"""
from __future__ import annotations

import argparse
import collections
import ctypes
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _dispatchers():
    from numba.core.registry import CPUDispatcher

    seen = set()
    for mod in list(sys.modules.values()):
        for obj in list(getattr(mod, "__dict__", {}).values()):
            if isinstance(obj, CPUDispatcher) and id(obj) not in seen:
                seen.add(id(obj))
                yield obj


def jit_symbols() -> list[tuple[int, int, str]]:
    """(address, size, name) of every defined function in the loaded Numba libraries."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for disp in _dispatchers():
            for cres in disp.overloads.values():
                lib = cres.library
                try:
                    obj = lib.serialize_using_object_code()[2][0]
                except Exception:  # noqa: BLE001 - a library without object code: skip it
                    continue
                path = os.path.join(tmp, "lib.o")
                Path(path).write_bytes(obj)
                nm = subprocess.run(["nm", "-S", "--defined-only", path], capture_output=True, text=True)
                for line in nm.stdout.splitlines():
                    parts = line.split()
                    if len(parts) != 4 or parts[2] not in "tTwW":
                        continue
                    addr = lib.get_pointer_to_function(parts[3])
                    if addr:
                        out[addr] = (addr, int(parts[1], 16), parts[3])
    return sorted(out.values())


def write_map(symbols, dump: str | None) -> Path:
    path = Path(f"/tmp/perf-{os.getpid()}.map")
    with open(path, "w") as fh:
        for addr, size, name in symbols:
            fh.write(f"{addr:x} {size:x} {name}\n")
    if dump:
        d = Path(dump)
        d.mkdir(parents=True, exist_ok=True)
        index = []
        for addr, size, name in symbols:
            (d / f"{addr:x}.bin").write_bytes(ctypes.string_at(addr, size))
            index.append({"addr": addr, "size": size, "name": name})
        (d / "index.json").write_text(json.dumps(index))
    return path


def _perf_control(args, command: str) -> None:
    """Switch perf's sampling on or off through its control FIFO (``perf record --control``)."""
    if not args.ctl:
        return
    with open(args.ctl, "w") as ctl:
        ctl.write(command + "\n")
    if args.ack:
        with open(args.ack) as ack:
            ack.readline()


def run(args) -> None:
    from common import first_draw, scene, set_threads

    if args.threads:
        set_threads(args.threads)
    spec = scene(args.scene, args.size)
    fb, frame = first_draw(spec, args.size)
    path = write_map(jit_symbols(), args.dump)
    print(f"perf map: {path}", file=sys.stderr)
    _perf_control(args, "enable")
    t = time.perf_counter()
    for _ in range(args.frames):
        frame()
    dt = (time.perf_counter() - t) / args.frames
    _perf_control(args, "disable")
    print(f"{args.scene}: {dt * 1e3:.2f} ms per frame over {args.frames} frames", file=sys.stderr)


def annotate(args) -> None:
    """Samples per instruction of the JIT functions, from ``perf script`` and the dumped code."""
    index = json.loads((Path(args.code) / "index.json").read_text())
    ips = subprocess.run(["perf", "script", "-i", args.data, "-F", "ip"], capture_output=True,
                         text=True).stdout.split()
    counts = collections.Counter(int(x, 16) for x in ips)
    total = sum(counts.values())
    per_fn = []
    for fn in index:
        n = sum(c for ip, c in counts.items() if fn["addr"] <= ip < fn["addr"] + fn["size"])
        if n:
            per_fn.append((n, fn))
    per_fn.sort(key=lambda x: -x[0])
    print(f"{total} samples; JIT functions:")
    for n, fn in per_fn[:8]:
        print(f"  {100 * n / total:5.1f}%  {fn['name'][:100]}")
    n, fn = per_fn[0]
    code = str(Path(args.code) / f"{fn['addr']:x}.bin")
    cmd = ["objdump", "-D", "-b", "binary", "-mi386:x86-64", f"--adjust-vma={fn['addr']}", code]
    dis = subprocess.run(cmd, capture_output=True, text=True).stdout
    rows = []
    for line in dis.splitlines():
        head, _, rest = line.partition(":")
        try:
            ip = int(head.strip(), 16)
        except ValueError:
            continue
        text = rest.split("\t")[-1].strip()
        rows.append((ip, counts.get(ip, 0), text))
    print(f"\nhottest function: {100 * n / total:.1f}% of samples; its {args.top} hottest instructions "
          "(a sample is charged to the instruction after the one that waited):")
    for ip, c, text in sorted(rows, key=lambda r: -r[1])[:args.top]:
        print(f"  {100 * c / n:5.1f}%  {ip - fn['addr']:#7x}  {text}")
    if args.listing:
        Path(args.listing).write_text("\n".join(f"{c:6d}  {ip - fn['addr']:#7x}  {t}" for ip, c, t in rows))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="draw a bench scene in a loop (the command to profile)")
    r.add_argument("scene")
    r.add_argument("--size", type=int, default=1024)
    r.add_argument("--frames", type=int, default=40)
    r.add_argument("--threads", type=int, default=None)
    r.add_argument("--dump", default=None, help="folder for the JIT functions' machine code")
    r.add_argument("--ctl", default=None, help="perf's control FIFO: sample the frames only")
    r.add_argument("--ack", default=None, help="perf's acknowledgement FIFO")
    a = sub.add_parser("annotate", help="samples per instruction of the hottest JIT function")
    a.add_argument("data", help="perf.data of a 'run'")
    a.add_argument("code", help="the --dump folder of that run")
    a.add_argument("--top", type=int, default=30)
    a.add_argument("--listing", default=None, help="write every instruction with its samples here")
    args = ap.parse_args()
    if args.cmd == "run":
        # Numba keeps the object code (symbol sizes, for the map) only of what it compiles in this
        # process, not of what it loads from its cache: compile everything afresh, here (no helper
        # process compiling assembly and binning beside the first draw: pyraster/stages/warmup.py).
        tmp = tempfile.mkdtemp(prefix="pyraster-perf-")
        os.environ["PYRASTER_COMPILE_HELPER"] = "0"
        os.environ["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba")
        os.environ["PYRASTER_CACHE_DIR"] = os.path.join(tmp, "pyraster")
        run(args)
    else:
        annotate(args)


if __name__ == "__main__":
    main()
