"""Smoke tests of the benchmark script: ``python -m pyraster.bench --quick`` runs, reports every
scene with its per-pixel costs and store floor, and (where llvmpipe is available) both renderers
drew the same pixels, so the timings compare like with like; ``--scaling`` runs the scene table
once per thread count in child processes and compares them."""
from __future__ import annotations

import subprocess
import sys

import numpy as np

from pyraster import bench, gl_reference

QUICK_SIZE = 256  # --quick's framebuffer


def _tables(stdout: str) -> dict[str, dict[str, list[str]]]:
    """Markdown tables of the output by the header of their first column (the last one of a name):
    rows by first cell."""
    out: dict[str, dict[str, list[str]]] = {}
    current = None
    for line in stdout.splitlines():
        if not line.startswith("|"):
            current = None
            continue
        if line.startswith("|---"):
            continue
        cells = [c.strip() for c in line.split("|")[1:-1]]
        if current is None:
            current = out[cells[0]] = {"__header__": cells}  # a later table of that name replaces it
        else:
            current[cells[0]] = cells
    return out


def _column(tab: dict[str, list[str]], row: str, name: str) -> str:
    return tab[row][tab["__header__"].index(name)]


def test_bench_quick_runs() -> None:
    p = subprocess.run([sys.executable, "-m", "pyraster.bench", "--quick", "--markdown"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    tables = _tables(p.stdout)
    scenes, pixels = tables["scene"], tables["per pixel"]
    for name in bench.ROW_NAMES:
        assert name in scenes, f"scene {name!r} missing from output:\n{p.stdout}"
        assert name in pixels, f"scene {name!r} missing from the per-pixel table:\n{p.stdout}"
        assert float(_column(pixels, name, "pyraster ns/frag")) > 0
        assert float(_column(pixels, name, "store floor ms")) > 0
    # every fragment of the overdraw passes the depth test; the planes cover the whole frame
    assert int(_column(pixels, "overdraw-8x", "fragments")) == 8 * QUICK_SIZE ** 2
    for name in ("plane-bilinear", "plane-trilinear"):
        assert int(_column(pixels, name, "covered px")) == QUICK_SIZE ** 2, name
    assert _column(pixels, "mesh-msaa4x", "size") == f"{QUICK_SIZE}x{QUICK_SIZE}x4"
    assert _column(pixels, "small-scene", "size") == f"{QUICK_SIZE // 2}x{QUICK_SIZE * 3 // 8}"
    assert any(k.startswith("second Program") for k in tables["compile cost (diffuse)"])
    if gl_reference.available():
        for name in bench.ROW_NAMES:
            coverage = float(_column(scenes, name, "coverage agree").rstrip("%"))
            assert coverage >= 99.9, f"{name}: llvmpipe and pyraster images differ:\n{p.stdout}"
            assert float(_column(pixels, name, "llvmpipe ns/frag")) > 0
        # the same texels, the same way up (gl_reference.GLRenderer.texture): colours agree
        for name in ("plane-bilinear", "textured-mesh"):
            channels = float(_column(scenes, name, "channels <=2/255").rstrip("%"))
            assert channels >= 99.0, f"{name}: llvmpipe and pyraster colours differ:\n{p.stdout}"


def test_bench_scaling_runs_one_child_per_thread_count() -> None:
    rows = "small-scene,overdraw-8x"
    p = subprocess.run([sys.executable, "-m", "pyraster.bench", "--quick", "--markdown", "--scaling",
                        "--rows", rows, "--precision", "float64"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout + p.stderr
    for n in (1, 2):  # each child's header: Numba's threads and llvmpipe's
        assert f" {n} threads; GL: " in p.stdout and f"LP_NUM_THREADS={n}" in p.stdout, p.stdout
    # --precision reaches the children: each drew both rows with the float64 twins
    assert p.stdout.count("; precision float64") == 4, p.stdout
    scaling = _tables(p.stdout)["scene"]  # the child tables share the header; the last one wins
    assert "pyraster speed-up 1->2" in scaling["__header__"], p.stdout
    for name in rows.split(","):
        assert float(_column(scaling, name, "pyraster ms @1")) > 0
        assert float(_column(scaling, name, "pyraster speed-up 1->2")) > 0


def _result(rows: dict[str, tuple]) -> dict:
    return {"rows": [{"name": k, "pr_ms": a, "gl_ms": b} for k, (a, b) in rows.items()]}


def test_scaling_table_flags_the_goals_a_row_misses() -> None:
    results = [_result({"slow": (20.0, 10.0), "good": (8.0, 20.0), "tiny": (2.0, 4.0)}),
               _result({"slow": (15.0, 5.0), "good": (4.0, 10.0), "tiny": (1.9, 3.0)})]
    tab = _tables(bench.scaling_table([1, 2], results, markdown=True))["scene"]
    assert _column(tab, "slow", "misses") == "ratio > 0.8, speed-up < 1.8"
    assert _column(tab, "good", "misses") == "-"
    assert _column(tab, "tiny", "misses") == "-"  # under 5 ms at one thread: no scaling goal
    assert _column(tab, "slow", "pyraster speed-up 1->2") == "1.33"
    assert _column(tab, "slow", "ratio @2") == "3.000"


def test_large_tris_depth_complexity_and_sizes() -> None:
    size = 512
    spec = bench.large_tris(size)
    p = spec.draws[0].attributes["position"].reshape(-1, 3, 3)
    xy = np.stack([(p[..., 0] + 1) * size / 2, (1 - p[..., 1]) * size / 2], -1)
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert 4.0 * size ** 2 <= area.sum() < 4.0 * size ** 2 + area.max() + 1.0
    extent = (xy.max(1) - xy.min(1)).max(1)
    assert extent.max() <= 400 * size / 1024 + 1e-6 and np.median(extent) > 50 * size / 1024


def test_store_floor_grows_with_the_bytes() -> None:
    one = min(bench.store_floor(512 * 512, 512 * 512, 1) for _ in range(3))
    many = min(bench.store_floor(512 * 512, 16 * 512 * 512, 2) for _ in range(3))
    assert many > 4 * one > 0
