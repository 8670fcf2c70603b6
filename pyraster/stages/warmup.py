"""Assembly compiled by a helper process while a cold first draw compiles the program's kernels.

Stage: none at draw time but two calls, ``start`` at the beginning of a draw and ``wait`` before
assembly. On a machine whose Numba disk cache lacks the fixed stages (a fresh install), the first
draw compiles, one after the other: the program's vertex kernel, assembly (projection, clipping,
set-up: about 40% of the 20-30 s of a cold start), binning and the tile kernel. Numba compiles
one function at a time per process (its global compiler lock), so a second core sits idle. Here a
second process (``compile_fixed_stages`` in a new interpreter) compiles assembly and binning into
the disk cache while the drawing process compiles the program's kernels, the tile kernel ahead of
assembly; the draw then loads assembly and binning from the cache, as every later process does.

The helper compiles the same functions for the same argument types as a draw (the stages'
arguments are arrays of fixed dtypes and plain ints, whatever the program), with the same
environment, so what it writes is what the draw would have compiled; Numba writes its cache
files under temporary names first. If the helper fails or is late, the draw compiles the stages
itself: it never waits longer than ``WAIT_S``. ``PYRASTER_COMPILE_HELPER=0`` turns it off.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
from typing import Optional

import numpy as np

from . import assembly, binning

__all__ = ["start", "wait", "running", "fixed_stages_cached", "compile_fixed_stages", "helper_main", "WAIT_S"]

WAIT_S = 300.0  # the longest a draw waits for the helper before compiling assembly itself

# -c rather than -m: run as __main__, this module would be imported a second time by the package
_HELPER = "import sys; from pyraster.stages import warmup; sys.exit(warmup.helper_main(sys.argv[1]))"
_lock = threading.Lock()
_started = False
_helper: Optional[subprocess.Popen] = None


def fixed_stages_cached() -> bool:
    """Whether Numba's disk cache (or this process) has assembly compiled for this source: its
    last kernel's cache index lists an overload whose source stamp is current. True when that
    cannot be told (a Numba without these internals): then no helper is started."""
    disp = assembly.setup_write
    if disp.overloads:
        return True
    try:
        return bool(disp._cache._cache_file._load_index())  # noqa: SLF001 - numba 0.59-0.68
    except Exception:  # noqa: BLE001 - unreadable index: Numba recompiles; no helper for it
        return True


def start() -> None:
    """Start the helper process, once per process, if assembly is not compiled yet and the
    machine has a second core; returns at once."""
    global _started, _helper
    if _started:
        return
    with _lock:
        if _started:
            return
        _started = True
        if os.environ.get("PYRASTER_COMPILE_HELPER", "1") == "0" or (os.cpu_count() or 1) < 2:
            return
        if fixed_stages_cached():
            return
        try:
            _helper = subprocess.Popen([sys.executable, "-c", _HELPER, __file__],
                                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)  # this environment: NUMBA_* flags too
        except OSError:  # no interpreter to start (a frozen app): the draw compiles as before
            _helper = None


def running() -> bool:
    """Whether a helper was started by this process and has not been waited for."""
    return _helper is not None


def wait(timeout: Optional[float] = None) -> Optional[int]:
    """Wait for the helper to finish (at most ``timeout`` seconds, ``WAIT_S`` if None; then it is
    stopped) and return its exit status, or None if none was running or it was stopped. Either
    way the draw goes on: it loads the stages from the disk cache where the helper wrote them,
    or compiles them."""
    global _helper
    proc = _helper
    if proc is None:
        return None
    try:  # draws on other threads wait for the same helper (Popen.wait is thread-safe)
        status = proc.wait(WAIT_S if timeout is None else timeout)
    except subprocess.TimeoutExpired:
        proc.kill()  # Numba writes to a temporary name, then renames: nothing half-written
        proc.wait()
        status = None
    with _lock:
        if _helper is proc:
            _helper = None
    return status


def _after_fork_in_child() -> None:
    global _started, _helper
    _started, _helper = True, None  # the helper is the parent's to wait for


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)


def helper_main(expected_file: str) -> int:
    """The helper process's work: compile the fixed stages, if this is the drawing process's
    pyraster (``expected_file``, its ``warmup.py``); exit status 0, or 2 when it is another
    (found first on the helper's path): that one's cache entries would be of no use to the draw."""
    if not os.path.samefile(__file__, expected_file):
        return 2
    compile_fixed_stages()
    return 0


def compile_fixed_stages() -> None:
    """Compile assembly and binning as a draw calls them, on one small triangle: their one-part
    kernels, which call the multi-part paths' kernels for the same argument types."""
    pos = np.array([[-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 0.0, 1.0], [0.0, 0.5, 0.0, 1.0]])
    var = np.zeros((3, 1))
    indices = np.array([[0, 1, 2]], np.int64)
    tris = assembly.assemble(pos, var, indices, 8, 8, assembly.CULL_NONE, True, parents=False)
    binning.bin_triangles(tris.tbox, 8, 8)
