"""Smoke test of the benchmark script: ``python -m pyraster.bench --quick`` runs, reports every
scene, and (where llvmpipe is available) both renderers drew the same pixels, so the timings
compare like with like."""
from __future__ import annotations

import subprocess
import sys

from pyraster import gl_reference

SCENES = ("small-tris", "fill-8x", "mesh")


def test_bench_quick_runs() -> None:
    p = subprocess.run([sys.executable, "-m", "pyraster.bench", "--quick", "--markdown"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[1:-1]]
            for line in p.stdout.splitlines() if line.startswith("| ")}
    for name in SCENES:
        assert name in rows, f"scene {name!r} missing from output:\n{p.stdout}"
    assert any(k.startswith("second Program") for k in rows)
    if gl_reference.available():
        for name in SCENES:
            coverage = float(rows[name][5].rstrip("%"))  # "coverage agree" column
            assert coverage >= 99.9, f"{name}: llvmpipe and pyraster images differ:\n{p.stdout}"
