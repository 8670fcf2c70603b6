"""Determinism across tile sizes and CPUs, concurrent draws, and no fastmath in compiled code.

- Tile size: ``binning.TILE_SIZE`` is read at draw time; 16, 64 and 128 px tiles give the same
  bytes (thread counts are covered by test_determinism.py).
- Concurrency: two Python threads drawing into two framebuffers at once (same program, and two
  different programs) give the bytes of the same draws run one after the other.
- Reproducible profile (README, "Guarantees"): a fresh process with ``NUMBA_CPU_NAME=generic``
  (baseline x86-64, no AVX), glibc's SSE2 maths functions and empty ``NUMBA_CACHE_DIR`` /
  ``PYRASTER_CACHE_DIR`` (nothing compiled for this CPU can be reused) renders the same bytes as
  this process compiled for the host CPU, float32 colour and depth included: no fastmath, so no
  FMA contraction or reassociation that would depend on the instruction set.

Scenes reuse test_determinism's program and scene (rgba8, depth24), the shared coverage program,
the built-in diffuse shaders in rgba32f (all in float32, the default precision), and the unlit
shaders in each precision into depth24 and float32 depth.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import test_determinism
from conftest import coverage_program, win_to_clip
from numba.core.dispatcher import Dispatcher

import pyraster as pr
from pyraster import scene
from pyraster.frontend import compiler
from pyraster.shaders import diffuse
from pyraster.stages import assembly, binning, raster

HERE = Path(__file__).resolve().parent


def _digest(fb: pr.Framebuffer) -> dict:
    out = {"color": hashlib.sha256(fb.color.tobytes()).hexdigest()}
    if fb.depth is not None:
        out["depth"] = hashlib.sha256(fb.depth.tobytes()).hexdigest()
    return out


def render_coverage_scene(W: int = 257, H: int = 131, n: int = 400, seed: int = 5) -> dict:
    """Random triangles, some much larger than a tile, in a frame of partial tiles; no depth."""
    rng = np.random.default_rng(seed)
    c = rng.uniform([-20, -20], [W + 20, H + 20], (n, 1, 2))
    xy = c + rng.normal(0.0, 1.0, (n, 3, 2)) * rng.choice([2.0, 20.0, 200.0], (n, 1, 1))
    pos = win_to_clip(xy.reshape(-1, 2), W, H)
    fb = pr.Framebuffer(W, H, depth=None).clear((0.0, 0.0, 0.0, 0.0))
    s = pr.draw(fb, coverage_program(), {"position": pos}, None, {"color": (0.2, 0.4, 0.6, 1.0)},
                depth_func=None)
    return dict(_digest(fb), fragments=s.fragments)


def render_diffuse_scene(W: int = 203, H: int = 157) -> dict:
    """The built-in diffuse shaders (normalize, dot, max) into float32 colour and depth: every
    bit of the arithmetic reaches the output."""
    v, f = scene.icosphere(4)
    view, proj = scene.fit_camera(v, aspect=W / H)
    fb = pr.Framebuffer(W, H, color="rgba32f", depth="float32").clear((0.0, 0.0, 0.0, 0.0), 1.0)
    s = pr.draw(fb, diffuse.program, {"position": v, "normal": v}, f,
                {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view),
                 "light_dir": (0.36, 0.48, 0.8), "color": (0.9, 0.75, 0.55), "ambient": 0.1},
                cull="back")
    return dict(_digest(fb), fragments=s.fragments)


def render_precision_scene(precision: str, W: int = 189, H: int = 143, n: int = 120, seed: int = 9) -> dict:
    """Overlapping per-vertex-coloured triangles, larger than tiles, in ``precision``, into RGBA8
    and depth24 (both converted in float32 in the float32 tier, whose span loops are 8 lanes wide
    on AVX2) and into float32 depth, which keeps every rounding of the interpolation (a float32 row
    started at the span's first pixel in each tile gave other depth bytes for another tile size)."""
    from pyraster.shaders import unlit

    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.9, 0.9, (n, 1, 2)) + rng.uniform(-0.6, 0.6, (n, 3, 2))
    pos = np.concatenate([xy, rng.uniform(-0.9, 0.9, (n, 3, 1))], axis=2).reshape(-1, 3)
    col = rng.uniform(0.0, 1.0, (3 * n, 3))
    prog = pr.Program(unlit.vs, unlit.fs, precision=precision)
    out = {}
    for fmt in ("depth24", "float32"):
        fb = pr.Framebuffer(W, H, depth=fmt).clear((0.0, 0.0, 0.0, 0.0))
        s = pr.draw(fb, prog, {"position": pos, "color": col}, np.arange(3 * n).reshape(n, 3),
                    {"mvp": np.eye(4)})
        out[fmt] = dict(_digest(fb), fragments=s.fragments)
    return out


def render_all() -> dict:
    det = test_determinism.render()
    return {"determinism": {k: det[k] for k in ("color", "depth", "stats")},
            "coverage": render_coverage_scene(), "diffuse": render_diffuse_scene(),
            "float32": render_precision_scene("float32"), "float64": render_precision_scene("float64")}


@pytest.fixture(scope="module")
def reference() -> dict:
    return render_all()


# ----------------------------------------------------------------------------------------------
# Tile size

@pytest.mark.parametrize("tile", [16, 64, 128])
def test_tile_size_does_not_change_bytes(reference, monkeypatch, tile):
    monkeypatch.setattr(binning, "TILE_SIZE", tile)
    got = render_all()
    for name in reference:
        assert got[name] == reference[name], f"{name}: different bytes with {tile} px tiles"


@pytest.mark.parametrize("tile", [0, 48, 256])
def test_a_tile_size_that_does_not_divide_the_row_block_is_refused(tile):
    from pyraster.stages import raster

    with pytest.raises(ValueError, match="tile size must divide raster.ROW_BLOCK"):
        binning.bin_triangles(np.zeros((1, 4), np.int32), 64, 64, tile)
    assert raster.ROW_BLOCK % binning.TILE_SIZE == 0


# ----------------------------------------------------------------------------------------------
# Concurrency

def _in_threads(*fns):
    """Run the functions in threads released together; their results in order."""
    barrier = threading.Barrier(len(fns))
    results: list = [None] * len(fns)
    errors: list = []

    def run(i, fn):
        try:
            barrier.wait()
            results[i] = fn()
        except BaseException as e:  # noqa: BLE001 - re-raised below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(i, fn)) for i, fn in enumerate(fns)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    if errors:
        raise errors[0]
    assert not any(t.is_alive() for t in threads), "a draw thread hung"
    return results


def test_two_threads_same_program(reference):
    for _ in range(5):
        a, b = _in_threads(test_determinism.render, test_determinism.render)
        for got in (a, b):
            assert {k: got[k] for k in ("color", "depth", "stats")} == reference["determinism"]


def test_two_threads_different_programs(reference):
    for _ in range(5):
        det, cov, dif = _in_threads(test_determinism.render, render_coverage_scene, render_diffuse_scene)
        assert {k: det[k] for k in ("color", "depth", "stats")} == reference["determinism"]
        assert cov == reference["coverage"]
        assert dif == reference["diffuse"]


def _dispatchers(module) -> dict:
    return {name: obj for name, obj in vars(module).items() if isinstance(obj, Dispatcher)}


def test_kernels_release_the_gil_and_use_no_fastmath():
    variant = next(iter(compiler._loaded.values()), None)
    if variant is None:
        render_coverage_scene(8, 8, 4)
        variant = next(iter(compiler._loaded.values()))
    kernels = {**_dispatchers(assembly), **_dispatchers(binning), **_dispatchers(raster)}
    generated = {**_dispatchers(variant.module), **_dispatchers(variant.vertex_module)}
    assert {"_pr_vertex", "_pr_raster"} <= set(generated)
    for name, d in {**kernels, **generated}.items():
        assert not d.targetoptions.get("fastmath"), f"{name} is compiled with fastmath"
    for name in ("project_vertices", "setup_count", "setup_write", "_count", "_fill"):
        assert kernels[name].targetoptions.get("nogil"), f"{name} holds the GIL"
    for name in ("_pr_vertex", "_pr_raster"):
        assert generated[name].targetoptions.get("nogil"), f"{name} holds the GIL"
    assert "fastmath" not in variant.path.read_text()
    assert "fastmath" not in Path(variant.vertex_module.__spec__.origin).read_text()


# ----------------------------------------------------------------------------------------------
# Reproducible profile: generic x86-64, fresh caches

_PROFILE_SCRIPT = """
import json, sys
sys.path.insert(0, {here!r})
import test_reliability
from numba.core.registry import cpu_target
out = test_reliability.render_all()
cg = cpu_target.target_context.codegen()
from pyraster.frontend import compiler
# the tile kernels, compiled in this process (assembly comes from the helper process's cache,
# compiled under the same NUMBA_CPU_NAME: its bytes are checked with the rest)
asm = "".join(a for v in compiler._loaded.values() for a in v.module._pr_raster.inspect_asm().values())
out["cpu"] = [cg._get_host_cpu_name(), cg._get_host_cpu_features(), "ymm" in asm or "zmm" in asm, len(asm)]
print(json.dumps(out))
"""


def test_generic_cpu_profile_gives_the_host_bytes(reference, tmp_path):
    # The README's profile; GLIBC_TUNABLES only matters to shaders calling libm (pow, exp, sin...).
    env = dict(os.environ, NUMBA_CPU_NAME="generic", GLIBC_TUNABLES="glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4",
               NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYRASTER_CACHE_DIR=str(tmp_path / "pyraster"))
    p = subprocess.run([sys.executable, "-c", _PROFILE_SCRIPT.format(here=str(HERE))], env=env,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    got = json.loads(p.stdout.strip().splitlines()[-1])
    cpu, features, wide_registers, asm_len = got.pop("cpu")
    assert cpu == "generic" and features == "", (cpu, features)
    assert asm_len > 1000 and not wide_registers, "the generic build used AVX registers"
    assert list((tmp_path / "pyraster").glob("pyraster_k*.py")), "nothing was compiled fresh"
    for name in reference:
        assert got[name] == reference[name], f"{name}: generic-CPU bytes differ from the host's"
