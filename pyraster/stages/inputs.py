"""Checking the arrays and names a draw hands to the stages, before any compiled code reads them.

Stage: none (the boundary between user data and compiled code). Vertex attributes become
contiguous float64 arrays, uniforms the values shaders see, indices in-range int64 triangles;
anything else is a clear error here, so the kernels never index with unchecked user data.
"""
from __future__ import annotations

import keyword
from typing import Any

import numpy as np
from numba import njit

from . import assembly

__all__ = ["MAX_ATTRIBUTE_WIDTH", "CULL_MODES", "PRIMITIVES", "PerInstance", "per_instance", "as_attribute",
           "as_uniform", "check_name", "as_indices", "as_triangles", "as_pixels", "as_instances",
           "instanced_primitives", "instanced_rows"]

MAX_ATTRIBUTE_WIDTH = 16
# OpenGL's modes, as ``draw(primitive=...)`` names them.
PRIMITIVES = ("triangles", "triangle_strip", "triangle_fan", "points", "lines", "line_strip", "line_loop")
LINE_MODES = ("lines", "line_strip", "line_loop")
CULL_MODES = {"none": assembly.CULL_NONE, "back": assembly.CULL_BACK, "front": assembly.CULL_FRONT}


class PerInstance:
    """An attribute with one row per instance (``per_instance``): row ``i // divisor`` for
    instance ``i``, the same for all of an instance's vertices."""
    __slots__ = ("array", "divisor")

    def __init__(self, array: Any, divisor: int = 1) -> None:
        if (isinstance(divisor, (bool, np.bool_)) or not isinstance(divisor, (int, np.integer))
                or divisor < 1):
            raise ValueError(f"per_instance divisor must be an integer >= 1, got {divisor!r}")
        self.array = array
        self.divisor = int(divisor)

    def __repr__(self) -> str:
        return f"per_instance(<{np.shape(self.array)}>, divisor={self.divisor})"


def per_instance(array: Any, divisor: int = 1) -> PerInstance:
    """Mark an attribute as per instance, as ``glVertexAttribDivisor(index, divisor)`` (or
    moderngl's ``"/i"`` buffer format) does: ``draw(..., instances=N)`` gives instance ``i``'s
    vertices row ``i // divisor`` of ``array``, which needs at least ``ceil(N / divisor)`` rows
    (more are allowed and unused, as in GL).

    Parameters
    ----------
    array : (k,) or (k, c) array
        One row per instance (per ``divisor`` instances), read by the vertex shader as ``a.NAME``
        like any attribute.
    divisor : int
        Instances per row, >= 1 (GL's divisor 0, per vertex, is a plain attribute).

    Returns
    -------
    PerInstance
        To be given as the attribute's value in ``draw``'s ``attributes`` mapping.
    """
    return PerInstance(array, divisor)


def as_instances(instances: Any) -> int:
    """``draw``'s instance count: None (one, not instanced) or an int >= 0 (0 draws nothing)."""
    if instances is None:
        return 1
    if isinstance(instances, (bool, np.bool_)) or not isinstance(instances, (int, np.integer)):
        raise TypeError(f"instances must be an integer >= 0 (or None), got {instances!r}")
    if instances < 0:
        raise ValueError(f"instances must be >= 0, got {instances}")
    return int(instances)


def instanced_primitives(prims: np.ndarray, n: int, count: int) -> np.ndarray:
    """The primitives of ``count`` instances of ``n`` vertices as one draw, in instance order (as
    GL draws instances): instance ``i``'s vertex ``j`` is shaded as vertex ``i * n + j``."""
    offsets = n * np.arange(count, dtype=np.int64)
    return np.ascontiguousarray((prims[None, :, :] + offsets[:, None, None]).reshape(-1, prims.shape[1]))


def instanced_rows(a: np.ndarray, n: int, count: int, divisor: int) -> np.ndarray:
    """An attribute's rows per shaded vertex of ``count`` instances of ``n`` vertices: a per-vertex
    one (``divisor`` 0) repeated instance after instance, a per-instance one's row
    ``i // divisor`` repeated over instance ``i``'s vertices (the vertex kernel reads the rows
    so without copying; this is for what reads them per shaded vertex after it)."""
    if divisor:
        return np.ascontiguousarray(np.repeat(a[np.arange(count) // divisor], n, axis=0))
    return np.ascontiguousarray(np.tile(a, (count,) + (1,) * (a.ndim - 1)))


def as_attribute(name: str, value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception as e:  # noqa: BLE001 - anything numpy cannot convert
        raise TypeError(f"attribute {name!r} is not array-like: {e}") from None
    if arr.dtype.kind not in "fiub":
        raise TypeError(f"attribute {name!r} must be numeric, got dtype {arr.dtype}")
    if arr.ndim not in (1, 2):
        raise ValueError(f"attribute {name!r} must have shape (n,) or (n, c), got {arr.shape}")
    if arr.ndim == 2 and not 1 <= arr.shape[1] <= MAX_ATTRIBUTE_WIDTH:
        raise ValueError(f"attribute {name!r} must have 1 to {MAX_ATTRIBUTE_WIDTH} components, "
                         f"got {arr.shape[1]}")
    return np.ascontiguousarray(arr, dtype=np.float64)


_TEXTURE: list = []  # the texture classes, imported at the first uniform (not at import time)


def _texture_class() -> tuple:
    # a function-level import statement per uniform cost 2-190 us per call here
    if not _TEXTURE:
        from ..resources.render_textures import RenderTexture
        from ..resources.textures import Texture

        _TEXTURE.append((Texture, RenderTexture))
    return _TEXTURE[0]


def as_uniform(name: str, value: Any):
    """Uniform values as shaders see them: numbers, vector tuples, matrices as tuples of rows,
    larger arrays as float64 (or int64) arrays; a Texture or RenderTexture as its tuple (``.uniform``)."""
    if isinstance(value, _texture_class()):
        return value.uniform
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, (tuple, list, np.ndarray)):
        try:
            arr = np.asarray(value)
        except Exception as e:  # noqa: BLE001
            raise TypeError(f"uniform {name!r} cannot be converted to an array: {e}") from None
        if arr.dtype.kind not in "fiub" or arr.size == 0:
            raise TypeError(f"uniform {name!r} must be numeric and non-empty, got {arr.dtype} {arr.shape}")
        if arr.ndim == 0:
            return as_uniform(name, arr.item())
        # tolist() makes Python floats in one call: a float() per numpy scalar cost ~35 us for a
        # 4x4 matrix, per draw
        if arr.ndim == 1 and arr.shape[0] <= 4:
            return tuple(arr.astype(np.float64).tolist())
        if arr.ndim == 2 and arr.shape[0] <= 4 and arr.shape[1] <= 4:
            return tuple(map(tuple, arr.astype(np.float64).tolist()))
        if arr.dtype.kind in "iu":
            return np.ascontiguousarray(arr, dtype=np.int64)
        return np.ascontiguousarray(arr, dtype=np.float64)
    raise TypeError(f"uniform {name!r} has unsupported type {type(value).__name__}: use numbers, "
                    "tuples or numpy arrays")


def check_name(kind: str, name: str) -> None:
    if (not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name)
            or name.startswith("_")):
        raise ValueError(f"{kind} name {name!r} must be a Python identifier not starting with '_'")


@njit(cache=True, nogil=True, error_model="numpy")
def _min_max(a):
    """(min, max) of a non-empty 1-D int64 array in one pass (numpy's two reductions took 250 us
    on an 82k-triangle mesh's indices)."""
    lo = a[0]
    hi = a[0]
    for i in range(1, a.shape[0]):
        v = a[i]
        lo = min(lo, v)
        hi = max(hi, v)
    return lo, hi


def as_indices(indices: Any, n: int) -> np.ndarray:
    if indices is None:
        if n % 3:
            raise ValueError(f"without indices the vertex count must be a multiple of 3, got {n}")
        return np.arange(n, dtype=np.int64).reshape(-1, 3)
    arr = np.asarray(indices)
    if arr.dtype.kind not in "iu":
        raise TypeError(f"indices must be integers, got dtype {arr.dtype}")
    if arr.ndim == 1:
        if arr.shape[0] % 3:
            raise ValueError(f"flat indices must have a multiple of 3 entries, got {arr.shape[0]}")
        arr = arr.reshape(-1, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"indices must have shape (m, 3) or (3m,), got {np.shape(indices)}")
    if arr.size:
        if arr.dtype.kind == "i" and arr.dtype.itemsize <= 8:  # exact in int64: one compiled pass
            arr = np.ascontiguousarray(arr, dtype=np.int64)
            lo, hi = (int(x) for x in _min_max(arr.reshape(-1)))
        else:
            lo, hi = int(arr.min()), int(arr.max())
        if lo < 0 or hi >= n:
            bad = lo if lo < 0 else hi
            raise ValueError(f"indices must lie in [0, {n}) for {n} vertices; found {bad}")
    return np.ascontiguousarray(arr, dtype=np.int64)



def as_pixels(name: str, value: Any, largest: float) -> float:
    """A size in pixels (``point_size``, ``line_width``): a finite number > 0, clamped to
    [1, ``largest``] as GL clamps to the implementation's range (llvmpipe's)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise TypeError(f"{name} must be a number of pixels, got {value!r}")
    size = float(value)
    if not (np.isfinite(size) and size > 0.0):
        raise ValueError(f"{name} must be a finite number of pixels > 0, got {value!r}")
    return min(max(size, 1.0), largest)


def as_triangles(primitive: str, indices: Any, n: int, restart_index: Any = None) -> np.ndarray:
    """The (m, 3) int64 triangles of a draw in OpenGL's mode ``primitive`` over ``n`` vertices;
    for "points", the (m, 1) vertices drawn as points; for the line modes, the (m, 2) segments.

    ``indices`` is None (vertices 0, 1, ..., n - 1 in order, as ``glDrawArrays``) or the index
    sequence (``glDrawElements``): (m, 3) or (3m,) for "triangles", one dimension for strips and
    fans. ``restart_index`` (``glPrimitiveRestartIndex``) ends the primitive in progress wherever
    it appears in ``indices`` and starts a new one: an incomplete triangle before it is dropped,
    a strip's or fan's next vertices begin a new strip or fan.

    Triangle k of a strip is (v_k, v_k+1, v_k+2) for even k and (v_k+1, v_k, v_k+2) for odd k,
    so every triangle of a strip winds like its first (culling works on strips); triangle k of a
    fan is (v_0, v_k+1, v_k+2). The last vertex of each is GL's provoking vertex. Fewer than
    three vertices make no triangle: an empty draw, as in GL. Segment k of "lines" is
    (v_2k, v_2k+1), of a strip (v_k, v_k+1); a loop adds (v_last, v_0); one vertex makes none.
    """
    if primitive not in PRIMITIVES:
        raise ValueError(f"primitive must be one of {PRIMITIVES}, got {primitive!r}")
    restart = _restart_value(restart_index)
    if primitive == "triangles" and restart is None:
        return as_indices(indices, n)
    if indices is None:
        seq = np.arange(n, dtype=np.int64)
    else:
        seq = np.asarray(indices)
        if seq.dtype.kind not in "iu":
            raise TypeError(f"indices must be integers, got dtype {seq.dtype}")
        if primitive not in ("triangles", "points", "lines") and seq.ndim != 1:
            raise ValueError(f"{primitive} indices must be a flat sequence (k,), got shape {seq.shape}")
        seq = seq.reshape(-1).astype(np.int64)
    cut = seq == restart if restart is not None and indices is not None else np.zeros(len(seq), bool)
    kept = seq[~cut]
    if kept.size and (kept.min() < 0 or kept.max() >= n):
        bad = int(kept.min()) if kept.min() < 0 else int(kept.max())
        raise ValueError(f"indices must lie in [0, {n}) for {n} vertices"
                         + (f" (or equal restart_index {restart})" if restart is not None else "")
                         + f"; found {bad}")
    if primitive == "points":
        return np.ascontiguousarray(kept.reshape(-1, 1))
    if primitive in LINE_MODES:
        return _segments(primitive, seq, cut)
    return _assemble(primitive, seq, cut)


def _restart_value(restart_index: Any) -> "int | None":
    if restart_index is None:
        return None
    if isinstance(restart_index, (bool, np.bool_)) or not isinstance(restart_index, (int, np.integer)):
        raise TypeError(f"restart_index must be an integer or None, got {restart_index!r}")
    if not 0 <= int(restart_index) < 2**32:
        raise ValueError(f"restart_index must lie in [0, 2**32) as GL's unsigned indices, "
                         f"got {restart_index}")
    return int(restart_index)


def _runs(cut: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each position of an index sequence whose restarts are ``cut``: the run it belongs to
    (a restart opens the next) and the first position of that run."""
    starts = np.flatnonzero(np.concatenate([[True], cut[:-1]]))
    first = np.zeros(len(cut), np.int64)
    first[starts] = starts
    return np.cumsum(cut), np.maximum.accumulate(first)


def _segments(primitive: str, seq: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """The (m, 2) segments of the line mode ``primitive`` over the restart-separated ``seq``."""
    if len(seq) < 2:
        return np.zeros((0, 2), np.int64)
    segment, first = _runs(cut)
    p = np.arange(len(seq) - 1)
    whole = ~cut[:-1] & ~cut[1:] & (segment[:-1] == segment[1:])
    if primitive == "lines":
        whole &= (p - first[:-1]) % 2 == 0
    pairs = np.stack([seq[p[whole]], seq[p[whole] + 1]], axis=1)
    if primitive != "line_loop":
        return pairs
    # each run of two or more vertices closes: its last vertex back to its first
    run_first = first[~cut]
    run_last = np.flatnonzero(~cut)
    ends = np.flatnonzero(np.concatenate([run_first[1:] != run_first[:-1], [True]]))
    closing = [(seq[run_last[e]], seq[run_first[e]]) for e in ends if run_last[e] > run_first[e]]
    if not closing:
        return pairs
    # in drawing order: each loop's closing segment right after its own segments
    order = np.concatenate([first[p[whole]], [run_first[e] for e in ends if run_last[e] > run_first[e]]])
    rank = np.concatenate([p[whole], [run_last[e] for e in ends if run_last[e] > run_first[e]]])
    allp = np.vstack([pairs, np.array(closing, np.int64)])
    return allp[np.lexsort((rank, order))]


def _assemble(primitive: str, seq: np.ndarray, cut: np.ndarray) -> np.ndarray:
    """Triangles of the segments of ``seq`` between the positions ``cut`` (restarts)."""
    if len(seq) < 3:
        return np.zeros((0, 3), np.int64)
    segment, first = _runs(cut)
    pos = np.arange(len(seq))
    k = pos - first  # the vertex's place in its primitive
    p = pos[:-2]
    whole = (~cut[:-2] & ~cut[1:-1] & ~cut[2:]) & (segment[:-2] == segment[2:])
    if primitive == "triangles":
        ok = whole & (k[:-2] % 3 == 0)
        return np.stack([seq[p[ok]], seq[p[ok] + 1], seq[p[ok] + 2]], axis=1)
    if primitive == "triangle_strip":
        odd = (k[:-2] % 2).astype(bool)
        a = np.where(odd, p + 1, p)[whole]
        b = np.where(odd, p, p + 1)[whole]
        return np.stack([seq[a], seq[b], seq[p[whole] + 2]], axis=1)
    return np.stack([seq[first[:-2][whole]], seq[p[whole] + 1], seq[p[whole] + 2]], axis=1)  # fan
