"""Running the generated kernels on several threads.

Stage: none (infrastructure). Every kernel of the pipeline is a plain ``nogil`` Numba
function taking ``(part, nparts, ...)``; this module calls one per thread at once. They are not
``prange`` loops: Numba's parfor lowering rejects nested tuples (matrix uniforms) as loop
arguments, adds seconds of compile time per shader, and its launch cost measured here (workqueue
layer, 2 cores) was about 8 ms per kernel, against tens of microseconds for this pool. Each part
writes a disjoint set of pixels, vertices or bin slots, so the result does not depend on the
thread count.
"""
from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numba
from numba.np.ufunc import parallel as _numba_parallel

_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_lock = threading.Lock()


def num_threads() -> int:
    """Threads used per draw: Numba's setting (``NUMBA_NUM_THREADS``, ``numba.set_num_threads``)."""
    # numba.get_num_threads takes a multiprocessing lock before reading its (thread-local) setting:
    # 6-10 us, at every launch (7 per draw). Once Numba's threads are up, read the setting alone
    # (0.1 us); if a Numba release renames either name, the public call still answers.
    if getattr(_numba_parallel, "_is_initialized", False):
        get = getattr(_numba_parallel, "_get_num_threads", None)
        if get is not None:
            return int(get())
    return numba.get_num_threads()


def parts(items: int, grain: int = 1) -> int:
    """How many parts ``run`` splits ``items`` of work into, ``grain`` the least worth a part."""
    return max(1, min(num_threads(), items // max(grain, 1)))


def run(kernel: Callable, *args, items: int, grain: int = 1) -> None:
    """Call ``kernel(part, nparts, *args)`` for every part, in parallel, and wait for all of them.

    ``items`` is how much work there is and ``grain`` the least worth a thread of its own: waking
    a pool thread costs tens to hundreds of microseconds, more than a small vertex stage.
    """
    n = parts(items, grain)
    if n <= 1:
        kernel(0, 1, *args)
        return
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < n:
            if _pool is not None:
                _pool.shutdown(wait=False)  # the thread count grew: don't keep the old threads
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="pyraster")
            _pool_size = n
        pool = _pool
    futures = [pool.submit(kernel, p, n, *args) for p in range(1, n)]
    kernel(0, n, *args)  # the calling thread does part 0
    for f in futures:
        f.result()
