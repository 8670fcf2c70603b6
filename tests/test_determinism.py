"""Output bytes do not depend on the thread count, the process, or repetition.

The scene: a few thousand random overlapping triangles (some crossing the near plane) with the
depth test, then an icosphere, at 320 x 256 (several tiles, some partial). Subprocesses import
this module to render it, so they use the same compiled variant from the disk cache
(PYRASTER_CACHE_DIR is inherited).
"""
from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import pyraster as pr
from pyraster import scene


@pr.vertex
def vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


PROG = pr.Program(vs, fs)
W, H = 320, 256  # partial tiles on the right
NTRI = 3000


def render() -> dict:
    """Render the scene; returns sha256 of colour and depth bytes and the summed stats."""
    rng = np.random.default_rng(1234)
    proj = scene.perspective(60.0, W / H, 0.5, 20.0)
    # Random triangles in a box in front of the eye (a few reach behind it).
    centres = rng.uniform([-4.0, -4.0, -15.0], [4.0, 4.0, -2.0], (NTRI, 3))
    tris = centres[:, None, :] + rng.normal(0.0, 0.8, (NTRI, 3, 3))
    tris[:50, 2, 2] = rng.uniform(0.5, 3.0, 50)  # one vertex behind the eye: clipped
    fb = pr.Framebuffer(W, H, depth="depth24").clear((0.1, 0.2, 0.3, 1.0), 1.0)
    s1 = pr.draw(fb, PROG, {"position": tris.reshape(-1, 3), "color": rng.uniform(0, 1, (3 * NTRI, 3))},
                 None, {"mvp": proj})
    v, f = scene.icosphere(3)
    model = np.eye(4)
    model[:3, 3] = (0.3, -0.2, -3.0)  # in front of most triangles, behind some
    s2 = pr.draw(fb, PROG, {"position": v, "color": v * 0.5 + 0.5}, f, {"mvp": proj @ model},
                 cull="back", depth_func="less")
    return {"color": hashlib.sha256(fb.color.tobytes()).hexdigest(),
            "depth": hashlib.sha256(fb.depth.tobytes()).hexdigest(),
            "stats": [s1.drawn, s1.clipped, s1.fragments, s2.drawn, s2.culled, s2.fragments],
            "threads": numba.get_num_threads()}


_SCRIPT = """
import json, sys
sys.path.insert(0, {here!r})
import test_determinism
print(json.dumps(test_determinism.render()))
"""


def _render_in_subprocess(threads: int) -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    code = _SCRIPT.format(here=str(Path(__file__).parent))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def reference():
    return render()


def test_scene_is_nontrivial(reference):
    drawn, clipped, frags, sdrawn, sculled, sfrags = reference["stats"]
    assert drawn > NTRI * 0.8 and clipped >= 50 and frags > W * H
    assert sdrawn > 300 and sculled > 500 and sfrags > 2000


def test_two_renders_in_one_process_are_identical(reference):
    assert render() == reference


def test_thread_count_in_process_does_not_change_bytes(reference):
    before = numba.get_num_threads()
    try:
        for n in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(n)
            got = render()
            assert got["threads"] == n
            assert {k: got[k] for k in ("color", "depth", "stats")} == \
                   {k: reference[k] for k in ("color", "depth", "stats")}
    finally:
        numba.set_num_threads(before)


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_subprocesses_with_different_thread_counts_agree(reference, threads):
    got = _render_in_subprocess(threads)
    assert got["threads"] == threads
    assert got["color"] == reference["color"]
    assert got["depth"] == reference["depth"]
    assert got["stats"] == reference["stats"]
