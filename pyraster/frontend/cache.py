"""The disk cache of generated kernel modules: where they live, their keys, writing and loading.

Stage: none at draw time; the last step of shader compilation. A program variant is one Python
module, ``pyraster_k{key}.py`` in ``cache_dir()``, whose kernels use Numba's ``cache=True``, so a
new process loads their machine code from disk instead of compiling (Numba does not cache
closures over user functions; a generated module with top-level functions is what its cache
supports). The key hashes what the module's code depends on: the shaders' copied source, the input
types, the fixed-function state, and ``FINGERPRINT``, the hash of pyraster's own files whose code
ends up in generated modules (``KERNEL_SOURCES``), so a module is stale once any of them changes.

Modules are written atomically (concurrent processes never import a half-written file) and are
plain readable Python: delete one to recompile it. Not here: what the module contains
(``codegen.py``), the variants in memory (``compiler.py``).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Sequence

import numba
import numpy as np

__all__ = ["cache_dir", "KERNEL_SOURCES", "FINGERPRINT", "variant_key", "open_module", "forget_module",
           "write_module", "run_module"]


def cache_dir() -> Path:
    """Folder of generated kernel modules: ``$PYRASTER_CACHE_DIR``, else ``~/.cache/pyraster``."""
    env = os.environ.get("PYRASTER_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "pyraster"


# The modules whose code or constants end up inside generated kernel modules (relative to the
# package): the code generators, the template and emitter, the blend code, the helpers kernels call.
KERNEL_SOURCES = ("frontend/analysis.py", "frontend/shader_types.py", "frontend/codegen.py",
                  "frontend/compiler.py", "frontend/glsl.py", "stages/emitter.py", "stages/raster.py",
                  "stages/assembly.py", "stages/parallel.py", "targets/blend.py")


def package_fingerprint() -> str:
    """Hash of the sources generated kernels depend on: a generated module is stale once any changes."""
    h = hashlib.sha256()
    root = Path(__file__).parents[1]
    for p in (root / name for name in KERNEL_SOURCES):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    h.update(numba.__version__.encode())
    h.update(np.__version__.encode())
    return h.hexdigest()[:16]


FINGERPRINT = package_fingerprint()


def variant_key(parts: Sequence[str]) -> str:
    """The key of the module generated from what ``parts`` describe (with ``FINGERPRINT``)."""
    return hashlib.sha256("\n".join([FINGERPRINT, *parts]).encode()).hexdigest()[:20]


def open_module(key: str) -> tuple[ModuleType, Path]:
    """The (not yet executed) module of ``key``, registered in ``sys.modules`` (Numba's cache
    finds the module's globals and types by name), and its file (which may not exist yet)."""
    modname = f"pyraster_k{key}"
    path = cache_dir() / f"{modname}.py"
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    return mod, path


def forget_module(mod: ModuleType) -> None:
    """Undo ``open_module`` (its source could not be generated)."""
    del sys.modules[mod.__name__]


def write_module(path: Path, src: str) -> None:
    """Write a generated module atomically: concurrent processes never import a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    # a name of its own: processes of two machines sharing the folder may have one pid
    tmp = path.with_name(f"{path.name}.{os.getpid()}-{os.urandom(4).hex()}.tmp")
    tmp.write_text(src)
    os.replace(tmp, path)


def run_module(mod: ModuleType, preset: dict) -> None:
    """Execute the module's file; ``preset`` holds the objects it may reuse (``_PR_PRESET``)."""
    mod._PR_PRESET = preset
    mod.__spec__.loader.exec_module(mod)
