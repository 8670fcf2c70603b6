"""The disk cache of generated kernel modules: where they live, their keys, writing and loading.

Stage: none at draw time; the last step of shader compilation. A program variant is one Python
module, ``pyraster_k{key}.py`` in ``cache_dir()``, whose kernels use Numba's ``cache=True``, so a
new process loads their machine code from disk instead of compiling (Numba does not cache
closures over user functions; a generated module with top-level functions is what its cache
supports). The key hashes what the module's code depends on: the shaders' copied source, the input
types, the fixed-function state, and ``FINGERPRINT``, the hash of pyraster's own files whose code
ends up in generated modules (``KERNEL_SOURCES``), so a module is stale once any of them changes.

Safety, for many processes and shared machines: modules are written under a temporary name of
their own and renamed (concurrent processes never import a half-written file); the folder is
created private to the user (0700) and the files 0600; each file's first line stamps its key, the
fingerprint and the SHA-256 of the rest (``stamp``), checked before the module runs: a file whose
stamp is missing or wrong (truncated, corrupted, edited, or a key that is not its name's) is
ignored with a ``CacheWarning`` and rebuilt, and the source executed is the text that was checked,
never the file read again. A vertex kernel has a module of its own, ``pyraster_v{key}.py``, keyed
apart from the fragment shader (``compiler.py``). ``stats``, ``clear`` and ``prune`` are the
``pyraster info`` and ``pyraster cache`` commands. Not here: what the module contains
(``codegen.py``), the variants in memory (``compiler.py``).
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import stat
import sys
import time
import warnings
from pathlib import Path
from types import ModuleType
from typing import NamedTuple, Optional, Sequence

import numba
import numpy as np

__all__ = ["cache_dir", "KERNEL_SOURCES", "FINGERPRINT", "VERSION", "CacheWarning", "variant_key",
           "open_module", "forget_module", "write_module", "read_module", "run_module", "stamp",
           "CacheStats", "stats", "clear", "prune"]


class CacheWarning(RuntimeWarning):
    """A cached module was ignored (and is rebuilt): its stamp did not match, or it failed to run."""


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
                  "frontend/compiler.py", "frontend/glsl.py", "frontend/vectors.py", "stages/emitter.py",
                  "stages/raster.py", "stages/assembly.py", "stages/parallel.py", "targets/blend.py",
                  "frontend/render_sampling.py", "frontend/tiers.py")


def _version() -> str:
    # pyraster.__version__, read from its file: this layer cannot import the package's top
    # (tests/test_layers.py), and importlib.metadata costs ~0.1 s of import time.
    text = (Path(__file__).parents[1] / "__init__.py").read_text()
    m = re.search(r'^__version__ = "([^"]+)"', text, re.M)
    return m.group(1) if m else "unknown"


VERSION = _version()


def package_fingerprint() -> str:
    """Hash of what generated kernels depend on: pyraster's version and the sources of
    ``KERNEL_SOURCES``, Python's, Numba's and NumPy's versions; a module is stale once any changes."""
    h = hashlib.sha256()
    root = Path(__file__).parents[1]
    for p in (root / name for name in KERNEL_SOURCES):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    for v in (VERSION, sys.version, numba.__version__, np.__version__):
        h.update(v.encode())
    return h.hexdigest()[:16]


FINGERPRINT = package_fingerprint()


def _tolerate_damaged_numba_cache() -> None:
    """Make a damaged Numba cache file (``.nbi`` index, ``.nbc`` data: truncated by a killed
    process or a full disk, or garbage) a cache miss, as a missing one is, instead of an
    exception out of the draw: Numba unpickles them without a guard. Its next save rewrites the
    index. Applies to every Numba cache of the process (a damaged file is never of use)."""
    from numba.core import caching

    cls = caching.IndexDataCacheFile
    if getattr(cls, "_pyraster_tolerant", False):
        return
    load_index, load_data = cls._load_index, cls._load_data

    def _load_index(self):
        try:
            return load_index(self)
        except Exception as e:  # noqa: BLE001 - whatever the unpickling of a damaged file raises
            _numba_file_warning(self._index_path, e)
            return {}

    def _load_data(self, name):
        try:
            return load_data(self, name)
        except OSError:
            raise
        except Exception as e:  # noqa: BLE001
            _numba_file_warning(self._data_path(name), e)
            raise OSError(str(e)) from e  # ``load`` takes an OSError as a miss

    cls._load_index, cls._load_data, cls._pyraster_tolerant = _load_index, _load_data, True


def _numba_file_warning(path, e: Exception) -> None:
    warnings.warn(f"pyraster: ignoring Numba's damaged cache file {path} ({type(e).__name__}: {e}); "
                  "compiling again", CacheWarning, stacklevel=2)


_tolerate_damaged_numba_cache()


def variant_key(parts: Sequence[str]) -> str:
    """The key of the module generated from what ``parts`` describe (with ``FINGERPRINT``)."""
    return hashlib.sha256("\n".join([FINGERPRINT, *parts]).encode()).hexdigest()[:20]


def open_module(key: str, prefix: str = "pyraster_k") -> tuple[ModuleType, Path]:
    """The (not yet executed) module of ``key``, registered in ``sys.modules`` (Numba's cache
    finds the module's globals and types by name), and its file (which may not exist yet)."""
    modname = f"{prefix}{key}"
    path = cache_dir() / f"{modname}.py"
    spec = importlib.util.spec_from_file_location(modname, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[modname] = mod
    return mod, path


def forget_module(mod: ModuleType) -> None:
    """Undo ``open_module`` (its source could not be generated, or the module failed to run)."""
    sys.modules.pop(mod.__name__, None)


_STAMP = re.compile(r"# pyraster-cache key=(\w+) fingerprint=(\w+) sha256=([0-9a-f]{64})\n")


def stamp(key: str, src: str) -> str:
    """The first line of a cached module: its key, ``FINGERPRINT`` and the SHA-256 of ``src``."""
    return f"# pyraster-cache key={key} fingerprint={FINGERPRINT} sha256={_sha(src)}\n"


def _sha(src: str) -> str:
    return hashlib.sha256(src.encode()).hexdigest()


_checked_folders: set[str] = set()


def _private_dir(folder: Path) -> None:
    """Create the cache folder private to the user; a folder that exists keeps its mode, with a
    warning (once per process) when others may write to it: they could replace its modules."""
    if not folder.is_dir():
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            folder.mkdir(mode=0o700)
        except FileExistsError:
            pass  # another process made it first
    if str(folder) in _checked_folders:
        return
    _checked_folders.add(str(folder))
    st = folder.stat()
    if st.st_mode & 0o022 or (hasattr(os, "getuid") and st.st_uid != os.getuid()):
        warnings.warn(f"pyraster: the kernel cache folder {folder} is not private to you (mode "
                      f"{stat.filemode(st.st_mode)}, owner uid {st.st_uid}): others could replace "
                      "the modules it runs; point PYRASTER_CACHE_DIR at a folder of your own",
                      CacheWarning, stacklevel=4)


def write_module(path: Path, src: str, key: str) -> None:
    """Write a generated module, stamped, atomically: concurrent processes never import a
    half-written file (the file of each is whole, and the last rename wins)."""
    _private_dir(path.parent)
    # a name of its own: processes of two machines sharing the folder may have one pid
    tmp = path.with_name(f"{path.name}.{os.getpid()}-{os.urandom(4).hex()}.tmp")
    data = (stamp(key, src) + src).encode()
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def read_module(path: Path, key: str) -> Optional[str]:
    """The checked source of the cached module of ``key`` at ``path``; None when there is none, or
    when its stamp is missing or does not match its key, this fingerprint or its content (the
    file is then removed, with a ``CacheWarning``, so that it is rebuilt)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as e:
        return _reject(path, f"cannot be read ({e})")
    try:
        text = data.decode()
    except UnicodeDecodeError:
        return _reject(path, "is not UTF-8 text")
    head, _, src = text.partition("\n")
    m = _STAMP.fullmatch(head + "\n")
    if m is None:
        return _reject(path, "has no pyraster stamp")
    if m.group(1) != key or m.group(2) != FINGERPRINT:
        return _reject(path, f"is stamped for key {m.group(1)}, fingerprint {m.group(2)}")
    if m.group(3) != _sha(src):
        return _reject(path, "does not match its stamp's hash (truncated or modified)")
    return src


def _reject(path: Path, why: str) -> None:
    warnings.warn(f"pyraster: ignoring the cached module {path}: it {why}; compiling it again",
                  CacheWarning, stacklevel=4)
    try:
        path.unlink()
    except OSError:
        pass  # another process removed or replaced it; ours is written under a new name anyway
    return None


def run_module(mod: ModuleType, preset: dict, src: str) -> None:
    """Execute ``src`` (the checked text of the module's file) as the module; ``preset`` holds the
    objects it may reuse (``_PR_PRESET``). The code object is compiled with the file's name, as
    Numba's cache and tracebacks look it up."""
    mod._PR_PRESET = preset
    exec(compile(src, mod.__spec__.origin, "exec"), mod.__dict__)  # noqa: S102 - our checked module


# ----------------------------------------------------------------------------------------------
# Size, clearing and pruning (``pyraster info``, ``pyraster cache``)


class CacheStats(NamedTuple):
    folder: Path
    modules: int  # generated modules of this fingerprint (vertex and tile kernels)
    stale: int  # modules of another fingerprint (other pyraster, Numba, NumPy or Python versions)
    bytes: int  # the modules and Numba's cached machine code beside them


def _modules(folder: Path) -> list[Path]:
    return sorted(folder.glob("pyraster_[kvq]*.py")) if folder.is_dir() else []


def _fingerprint_of(path: Path) -> Optional[str]:
    try:
        with open(path, "rb") as fh:
            m = _STAMP.fullmatch(fh.readline().decode(errors="replace"))
    except OSError:
        return None
    return m.group(2) if m else None


def _files_of(module: Path) -> list[Path]:
    """The module and what Numba cached of it in the ``__pycache__`` beside it."""
    return [module] + sorted((module.parent / "__pycache__").glob(module.stem + ".*"))


def stats() -> CacheStats:
    """The cache folder's modules, how many are stale, and the bytes of ours in it."""
    folder = cache_dir()
    mods = _modules(folder)
    stale = sum(_fingerprint_of(p) != FINGERPRINT for p in mods)
    size = sum(f.stat().st_size for p in mods for f in _files_of(p) if f.is_file())
    size += sum(f.stat().st_size for f in folder.glob("pyraster_[kvq]*.tmp")) if folder.is_dir() else 0
    return CacheStats(folder, len(mods) - stale, stale, size)


def _remove(paths) -> int:
    n = 0
    for f in paths:
        try:
            n += f.stat().st_size
            f.unlink()
        except FileNotFoundError:
            pass
    return n


def clear() -> int:
    """Remove every generated module of the cache folder and Numba's files of them (nothing else
    of the folder); returns the bytes freed. Processes running keep what they loaded."""
    folder = cache_dir()
    freed = _remove(f for p in _modules(folder) for f in _files_of(p))
    return freed + _remove(folder.glob("pyraster_[kvq]*.tmp") if folder.is_dir() else [])


def prune(tmp_age: float = 3600.0) -> int:
    """Remove the modules of other fingerprints (never loaded again), their Numba files, and
    temporary files older than ``tmp_age`` seconds (left by a killed writer); returns bytes freed."""
    folder = cache_dir()
    freed = _remove(f for p in _modules(folder) if _fingerprint_of(p) != FINGERPRINT for f in _files_of(p))
    old = time.time() - tmp_age
    tmps = folder.glob("pyraster_[kvq]*.tmp") if folder.is_dir() else []
    return freed + _remove(f for f in tmps if f.stat().st_mtime < old)
