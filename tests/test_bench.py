"""Smoke test of the benchmark script: ``python -m pyraster.bench --quick`` runs and reports every scene."""
from __future__ import annotations

import subprocess
import sys

SCENES = ("small-tris", "fill-8x", "mesh")


def test_bench_quick_runs() -> None:
    p = subprocess.run([sys.executable, "-m", "pyraster.bench", "--quick"], capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    for name in SCENES:
        assert name in p.stdout, f"scene {name!r} missing from output:\n{p.stdout}"
    assert "second Program" in p.stdout
