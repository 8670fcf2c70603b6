"""Digest of the full tile kernels' machine code for bench scenes, to show that a change left the
final kernels alone (same digest: same instructions, so the same frame time by construction).

The generated modules' names (which hash the package's sources) and the mangled symbols are
replaced before hashing; so are the assembler's comments and debug lines. Run it on two
checkouts with fresh caches and compare:

    PYTHONPATH=OTHER_CHECKOUT PYRASTER_CACHE_DIR=$(mktemp -d) python benchmarks/profile/asm_digest.py
    PYRASTER_CACHE_DIR=$(mktemp -d) python benchmarks/profile/asm_digest.py
"""
from __future__ import annotations

import hashlib
import os
import re

os.environ["PYRASTER_TIERED"] = "0"  # every first draw compiles the full kernel

from pyraster.frontend import compiler  # noqa: E402
from pyraster.tools import bench  # noqa: E402

SCENES = {"fill-8x": lambda: bench.fill_8x(), "plane-trilinear": lambda: bench.ground_plane(256, True),
          "mesh": lambda: bench.mesh_scene(256, 3), "textured-mesh": lambda: bench.textured_mesh(),
          "large-tris": lambda: bench.large_tris(256)}


def digest(asm: str) -> tuple[int, str]:
    asm = re.sub(r"pyraster_[kvq][0-9a-f]{20}", "MOD", asm)
    asm = re.sub(r"\b_ZN\w+", "SYM", asm)
    lines = [x for x in asm.splitlines() if not x.strip().startswith((".file", ".loc", "#", ".ident"))]
    return len(lines), hashlib.sha256("\n".join(lines).encode()).hexdigest()[:16]


def main() -> None:
    for name, make in SCENES.items():
        compiler._loaded.clear()
        compiler._memo.clear()
        spec = make()
        bench.pyraster_frame(spec, bench.pyraster_framebuffer(spec, 256))()
        for var in list(compiler._loaded.values()):
            kernel = var.module._pr_raster
            for sig in kernel.overloads:
                n, h = digest(kernel.inspect_asm(sig))
                print(f"{name:16} {n:6d} lines  {h}")


if __name__ == "__main__":
    main()
