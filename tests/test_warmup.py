"""A cold first draw compiles assembly and binning in a helper process (``stages.warmup``) while
it compiles the program's kernels, the tile kernel ahead of assembly (``pipeline._compile_ahead``).

What must hold: the helper's compiles are the ones the draw loads (no assembly or binning
function is compiled by the drawing process), the image is the same bytes, the tile kernel
compiled ahead is the one the draw runs (same argument types, for every kind of draw), and a
helper that fails or hangs costs the draw its own compile, never an error or a wait past
``WAIT_S``.
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest

import pyraster as pr
from pyraster import scene
from pyraster.frontend import compiler
from pyraster.stages import warmup

CHILD = textwrap.dedent('''
    import hashlib, json
    from numba.core import event
    compiled = []

    class Listener(event.Listener):
        def on_start(self, ev):
            d = ev.data.get("dispatcher")
            if d is not None:
                compiled.append(f"{d.py_func.__module__}.{d.py_func.__qualname__}")

        def on_end(self, ev):
            pass

    event.register("numba:compile", Listener())
    import pyraster as pr
    from pyraster import scene
    from pyraster.stages import warmup

    status = []
    wait = warmup.wait
    warmup.wait = lambda *a: status.append(wait(*a)) or status[-1]
    cached_before = warmup.fixed_stages_cached()

    @pr.vertex
    def vs(a, u):
        return u.mvp @ pr.vec4(a.position, 1.0), pr.varyings(n=a.position)

    @pr.fragment
    def fs(v, u):
        return pr.vec4(pr.normalize(v.n) * 0.5 + 0.5, 1.0)

    v, f = scene.icosphere(2)
    fb = pr.Framebuffer(48, 40).clear((0.0, 0.0, 0.0, 1.0))
    mvp = scene.perspective(45.0, 1.2, 0.1, 10.0) @ scene.look_at((0.0, 0.5, 3.0), (0.0, 0.0, 0.0))
    pr.draw(fb, pr.Program(vs, fs), {"position": v}, f, {"mvp": mvp}, cull="back")
    print(json.dumps({"sha": hashlib.sha256(fb.color.tobytes()).hexdigest(), "compiled": compiled,
                      "status": status, "cached_before": cached_before}))
''')

FIXED = ("pyraster.stages.assembly.", "pyraster.stages.binning.")


def _child(tmp_path, **env):
    script = tmp_path / "child.py"  # a file: the shaders' source is read from it
    script.write_text(CHILD)
    full = dict(os.environ, PYRASTER_CACHE_DIR=str(tmp_path / "kcache"),
                NUMBA_CACHE_DIR=str(tmp_path / "numba"), **env)
    p = subprocess.run([sys.executable, str(script)], env=full, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the helper runs only on machines with two cores")
def test_a_cold_first_draw_loads_assembly_and_binning_from_the_helper(tmp_path):
    cold = _child(tmp_path, PYRASTER_COMPILE_HELPER="1")
    assert cold["cached_before"] is False and cold["status"] == [0]
    assert not [n for n in cold["compiled"] if n.startswith(FIXED)], "the draw compiled a fixed stage itself"
    assert any(n.endswith("._pr_raster") for n in cold["compiled"])  # the program's own kernels: here
    warm = _child(tmp_path, PYRASTER_COMPILE_HELPER="1")  # what the helper left is what a draw loads
    assert warm["cached_before"] is True and warm["status"] == [] and warm["compiled"] == []
    assert warm["sha"] == cold["sha"]


@pytest.mark.parametrize("switch", ["0", "1", None])
def test_the_helper_starts_once_on_a_cold_cache_unless_turned_off(switch, monkeypatch):
    started = []

    class Popen:  # records the command instead of starting it
        def __init__(self, argv, **kw):
            started.append(argv)

        def wait(self, timeout=None):
            return 0

    monkeypatch.setattr(warmup.subprocess, "Popen", Popen)
    monkeypatch.setattr(warmup, "fixed_stages_cached", lambda: False)
    monkeypatch.setattr(warmup, "_started", False)
    monkeypatch.setattr(warmup, "_helper", None)
    monkeypatch.setattr(warmup.os, "cpu_count", lambda: 2)
    if switch is None:
        monkeypatch.delenv("PYRASTER_COMPILE_HELPER", raising=False)
    else:
        monkeypatch.setenv("PYRASTER_COMPILE_HELPER", switch)
    warmup.start()
    warmup.start()  # once per process
    if switch == "0":
        assert started == [] and not warmup.running()
    else:
        assert len(started) == 1 and started[0][0] == sys.executable and started[0][-1] == warmup.__file__
        assert warmup.running() and warmup.wait() == 0 and not warmup.running()


# ----------------------------------------------------------------------------------------------
# In this process: the tile kernel compiled ahead, and helpers that fail


@pr.vertex
def vs(a, u):
    return u.mvp @ pr.vec4(a.position, 1.0), pr.varyings(n=a.position, c=pr.flat(a.position.x))


@pr.fragment
def fs(v, u, gl_FragCoord, gl_PointCoord):
    return pr.vec4(pr.normalize(v.n) * 0.5 + 0.5 + v.c * 0.0, gl_PointCoord.x * 0.0 + 1.0)


PROG = pr.Program(vs, fs)
V, F = scene.icosphere(1)
MVP = scene.perspective(45.0, 1.0, 0.1, 10.0) @ scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))


def _edges(faces):
    return np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1),
                     axis=0)


DRAWS = {
    "triangles": lambda: (pr.Framebuffer(40, 32), dict(cull="back")),
    "msaa, stencil and ids": lambda: (pr.Framebuffer(40, 32, samples=4, stencil=True,
                                                     attachments={"triangle_id": "r32i"}),
                                      dict(stencil=pr.Stencil("always", 1, dppass="replace"),
                                           outputs=["color", "triangle_id"])),
    "depth clamp, scissor, painter": lambda: (pr.Framebuffer(40, 32, depth=None),
                                              dict(depth_func=None, painter="sort", depth_clamp=True,
                                                   scissor=(4, 4, 20, 20))),
    "lines": lambda: (pr.Framebuffer(40, 32), dict(primitive="lines", line_width=2.0)),
    "points": lambda: (pr.Framebuffer(40, 32), dict(primitive="points", point_size=3.0)),
}


@pytest.mark.parametrize("kind", list(DRAWS))
def test_the_tile_kernel_compiled_ahead_is_the_one_the_draw_runs(kind, monkeypatch):
    ahead, ran = [], []
    real_ahead, real_raster = compiler.Variant.compile_raster, compiler.Variant.raster

    def compile_raster(self, *args):
        ahead.append(tuple(numba.typeof(a) for a in args))
        return real_ahead(self, *args)

    def raster(self, *args, tiles):
        ran.append(tuple(numba.typeof(a) for a in args))
        return real_raster(self, *args, tiles=tiles)

    monkeypatch.setattr(compiler.Variant, "compile_raster", compile_raster)
    monkeypatch.setattr(compiler.Variant, "raster", raster)
    monkeypatch.setattr(warmup, "running", lambda: True)  # as if a helper were compiling assembly
    monkeypatch.setattr(warmup, "wait", lambda *a: None)
    fb, state = DRAWS[kind]()
    faces = F if kind not in ("lines", "points") else (_edges(F) if kind == "lines" else None)
    pr.draw(fb, PROG, {"position": V}, faces, {"mvp": MVP}, **state)
    assert ran and ahead == ran


@pytest.mark.parametrize("helper", ["import sys; sys.exit(3)", "import time; time.sleep(60)"])
def test_a_failed_or_hung_helper_costs_nothing_but_its_time(helper, monkeypatch):
    def draw():
        fb = pr.Framebuffer(40, 32)
        pr.draw(fb, PROG, {"position": V}, F, {"mvp": MVP}, cull="back")
        return hashlib.sha256(fb.color.tobytes()).hexdigest()

    expected = draw()
    statuses = []
    wait = warmup.wait
    monkeypatch.setattr(warmup, "WAIT_S", 1.0)
    monkeypatch.setattr(warmup, "wait", lambda *a: statuses.append(wait(*a)))
    monkeypatch.setattr(warmup, "_helper", subprocess.Popen([sys.executable, "-c", helper]))
    assert warmup.running()
    assert draw() == expected
    assert statuses == [3 if "exit" in helper else None] and not warmup.running()


def test_a_helper_importing_another_pyraster_compiles_nothing(tmp_path):
    other = tmp_path / "warmup.py"
    other.write_text("")
    assert warmup.helper_main(str(other)) == 2
