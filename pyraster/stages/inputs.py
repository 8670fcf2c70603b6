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

__all__ = ["MAX_ATTRIBUTE_WIDTH", "CULL_MODES", "as_attribute", "as_uniform", "check_name", "as_indices"]

MAX_ATTRIBUTE_WIDTH = 16
CULL_MODES = {"none": assembly.CULL_NONE, "back": assembly.CULL_BACK, "front": assembly.CULL_FRONT}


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


_TEXTURE: list = []  # the Texture class, imported at the first uniform (not at import time)


def _texture_class() -> type:
    # a function-level import statement per uniform cost 2-190 us per call here
    if not _TEXTURE:
        from ..resources.textures import Texture

        _TEXTURE.append(Texture)
    return _TEXTURE[0]


def as_uniform(name: str, value: Any):
    """Uniform values as shaders see them: numbers, vector tuples, matrices as tuples of rows,
    larger arrays as float64 (or int64) arrays; a Texture as its tuple (``Texture.uniform``)."""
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

