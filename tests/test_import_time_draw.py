"""Regression: a draw that compiles a new variant while the shaders' own module is still being
imported, with several threads, used to deadlock (a worker thread compiling the kernel waited for
the module's import lock, held by the main thread, which waited for Numba's compiler lock).

Runs in a subprocess with a fresh kernel cache (the hang needs a cold compile), ~5-8 s.
"""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

MODULE = textwrap.dedent('''
    import numpy as np
    import pyraster as pr

    @pr.vertex
    def vs(a, u):
        return a.position

    @pr.fragment
    def fs(v, u):
        return (1.0, 1.0, 1.0, 1.0)

    fb = pr.Framebuffer(8, 8, depth=None)
    pos = np.array([[-0.5, -0.5, 0, 1], [0.5, -0.5, 0, 1], [0, 0.5, 0, 1]], float)
    stats = pr.draw(fb, pr.Program(vs, fs), {"position": pos}, depth_func=None)
    print("fragments", stats.fragments, "compiled", stats.compiled)
''')


def test_draw_at_import_time_with_threads_does_not_deadlock(tmp_path):
    (tmp_path / "shadermod.py").write_text(MODULE)
    env = dict(os.environ, PYRASTER_CACHE_DIR=str(tmp_path / "cache"), NUMBA_NUM_THREADS="2")
    try:
        out = subprocess.run([sys.executable, "-c", "import shadermod"], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        raise AssertionError("draw() during the import of the shader module hung (deadlock)") from None
    assert out.returncode == 0, out.stderr[-3000:]
    assert "fragments 8 compiled True" in out.stdout, out.stdout + out.stderr[-2000:]
