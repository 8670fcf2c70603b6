"""Shared test helpers: a session-wide kernel cache, shared-mesh lookup and a coverage program;
the option ``--pyraster-regen-snapshots`` of tests/test_codegen.py.

Every new (program, state) pair costs ~3 s of Numba compile the first time; the cache folder below
is reused across runs, so test files should share the few programs defined here (or define one or
two of their own at module level).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

# Before pyraster compiles anything: one cache folder for the whole session, reused across runs.
os.environ.setdefault("PYRASTER_CACHE_DIR", str(Path(tempfile.gettempdir()) / "pyraster-test-cache"))

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import pyraster as pr  # noqa: E402

SHARED_MESHES = Path(__file__).resolve().parents[2] / "shared" / "data" / "meshes"


def pytest_addoption(parser) -> None:
    parser.addoption("--pyraster-regen-snapshots", action="store_true", default=False,
                     help="write the generated modules checked by tests/test_codegen.py as the new "
                          "snapshots (tests/snapshots/) instead of comparing (review the diff)")


def pytest_configure(config) -> None:
    config.pyraster_snapshots_written = []


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    if config.pyraster_snapshots_written:
        terminalreporter.section("pyraster snapshots written (review the diff before committing)")
        for p in config.pyraster_snapshots_written:
            terminalreporter.write_line(str(p))


@pytest.fixture(scope="session", autouse=True)
def pyraster_cache_dir() -> Path:
    """The kernel cache folder of this session ($PYRASTER_CACHE_DIR)."""
    path = Path(os.environ["PYRASTER_CACHE_DIR"])
    path.mkdir(parents=True, exist_ok=True)
    assert pr.cache_dir() == path
    return path


def require_shared_mesh(name: str) -> Path:
    """Path of ``shared/data/meshes/NAME``, or skip the test when it is not there."""
    path = SHARED_MESHES / name
    if not path.is_file():
        pytest.skip(f"shared mesh {name!r} not found in {SHARED_MESHES}")
    return path


@pytest.fixture
def shared_mesh():
    """``shared_mesh("bun_zipper_res4.ply") -> Path``; skips the test when the file is absent."""
    return require_shared_mesh


# ----------------------------------------------------------------------------------------------
# Coverage: clip-space positions in, a constant colour out.

@pr.vertex
def clip_vs(a, u):
    return a.position  # (n, 4) clip-space positions, as given


@pr.fragment
def uniform_color_fs(v, u):
    return u.color


_COVERAGE_PROGRAM = pr.Program(clip_vs, uniform_color_fs)
WHITE = (1.0, 1.0, 1.0, 1.0)


def coverage_program() -> pr.Program:
    """The shared program: attribute ``position`` (n, 4) in clip space, uniform ``color`` (RGBA)."""
    return _COVERAGE_PROGRAM


def count_program() -> pr.Program:
    """The program ``coverage_counts`` draws with (the coverage program; alpha > 0 marks a write)."""
    return _COVERAGE_PROGRAM


def win_to_clip(xy, width: int, height: int, z=0.0, w=1.0) -> np.ndarray:
    """Window coordinates (pixels, y down) to clip-space (n, 4), inverting the viewport transform.

    With w = 1 and dyadic inputs (multiples of 1/2, 1/256 px, ...) the round trip is exact.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    n = xy.shape[0]
    z = np.broadcast_to(np.asarray(z, dtype=np.float64), (n,))
    w = np.broadcast_to(np.asarray(w, dtype=np.float64), (n,))
    x_ndc = xy[:, 0] / (width / 2.0) - 1.0
    y_ndc = 1.0 - xy[:, 1] / (height / 2.0)
    return np.stack([x_ndc * w, y_ndc * w, z * w, w], axis=1)


_FBS: dict[tuple[int, int], pr.Framebuffer] = {}


def _coverage_fb(width: int, height: int) -> pr.Framebuffer:
    fb = _FBS.get((width, height))
    if fb is None:
        fb = _FBS[(width, height)] = pr.Framebuffer(width, height, color="rgba8", depth=None)
    return fb


def draw_coverage(width: int, height: int, pos_clip, indices=None, **state) -> np.ndarray:
    """Pixels covered by one draw of ``pos_clip`` (no depth test): (H, W) bool."""
    fb = _coverage_fb(width, height)
    fb.color[...] = 0
    pr.draw(fb, _COVERAGE_PROGRAM, {"position": pos_clip}, indices, {"color": WHITE},
            depth_func=None, **state)
    return fb.color[..., 3] > 0


def coverage_masks(width: int, height: int, pos_clip, indices) -> np.ndarray:
    """Per-triangle coverage, one draw per triangle: (m, H, W) bool. Keep meshes small (~1 ms/draw)."""
    pos_clip = np.asarray(pos_clip, dtype=np.float64)
    tris = np.asarray(indices).reshape(-1, 3)
    return np.stack([draw_coverage(width, height, pos_clip, tri[None, :]) for tri in tris])


def coverage_counts(width: int, height: int, pos_clip, indices) -> np.ndarray:
    """How many triangles cover each pixel (one draw per triangle): (H, W) int.

    Watertightness: a mesh with no overlaps must give 0 or 1 everywhere, and 1 inside it.
    """
    return coverage_masks(width, height, pos_clip, indices).sum(axis=0)
