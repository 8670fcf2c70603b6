"""Batch rendering: many views of many meshes, in this process or on a Dask cluster, into a folder
of images and arrays with a manifest; resumable, and nothing lost or half-written when a worker dies.

Stage: none (a tool built on the public API, like ``view``). A ``Job`` is one view: a mesh (a
file, an in-memory mesh, or a function that makes one on the worker), a camera, a shading set or
a ``Program``, the outputs to write and their size. ``render(jobs)`` runs them on a
``distributed.Client`` (or on a ``LocalCluster`` it starts and stops: one worker process per
core, one Numba thread each) and returns the ``Manifest``. ``load_spec``, ``jobs_from_spec`` and
``main`` are the command line's ``pyraster batch SPEC -o OUTDIR``.

- The client plans: it checks the jobs, names their files, and hashes what decides each image
  (the job's ``key``). Jobs the manifest already records under the same key, whose files are
  still there with the recorded SHA-256, are skipped; the rest go out as tasks of a few jobs of
  one mesh each, in mesh order.
- A worker keeps what it loaded between tasks: meshes, one ``view.Renderer`` per mesh and
  shading, the Programs it unpickled (the kernels stay in pyraster's memory and disk caches;
  the disk cache writes under a temporary name and renames). Before the tasks, one small draw
  per program variant compiles it once on one worker; the others load it from the disk cache.
- Each output file is written under a temporary name in its folder, then renamed: it is whole
  or absent, whatever happens to the process. The manifest gets each job's line as its task
  comes back (a crash keeps them) and is rewritten in job order at the end.
- A job that fails (a missing or broken mesh, a shader that does not compile) has its error in
  its manifest line; the others go on. A task whose worker dies is run again on another worker
  by Dask (up to ``distributed.scheduler.allowed-failures`` times) and writes the same bytes.
"""
from __future__ import annotations

import collections
import contextlib
import dataclasses
import functools
import glob
import hashlib
import inspect
import io
import json
import linecache
import math
import os
import pickle
import socket
import sys
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence, Union

import numpy as np

import pyraster as pr
from pyraster import images, lighting, view

__all__ = ["Job", "Orbit", "Manifest", "BatchError", "SpecError", "render", "read_manifest",
           "write_atomic", "load_spec", "jobs_from_spec", "main"]

MANIFEST = "manifest.jsonl"
MAX_CHUNK = 8  # jobs per task at most: enough to hide Dask's few ms per task behind the draws
TASKS_PER_WORKER = 4  # at least this many tasks per worker thread, so that the last ones balance
WORKER_MESHES = 4  # meshes a worker keeps loaded (jobs arrive grouped by mesh: one would do)
WORKER_RENDERERS = 8
WARM_SIZE = (16, 16)  # the warm-up draw: the framebuffer's size is not part of a program variant
TMP_SUFFIX = ".pyraster-tmp"  # outputs being written; leftovers of a killed worker are removed
# zlib's fastest level: at Pillow's default 6, encoding a 512x512 frame of the bunny took 78 ms,
# more than drawing it (52 ms, one thread), against 28 ms at level 1 for a file 22% larger
PNG_LEVEL = 1


class BatchError(Exception):
    """A batch that cannot start as given (jobs that collide, a Program that cannot be sent, no Dask)."""


class SpecError(ValueError):
    """A batch spec file that is unreadable or says something impossible; the message names it."""


# ----------------------------------------------------------------------------------------------
# Jobs


def _number(v: Any) -> bool:
    return (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            and math.isfinite(v))


@dataclasses.dataclass(frozen=True)
class Orbit:
    """A camera on a sphere around the mesh, looking at its centre, its distance in bounding radii.

    Parameters
    ----------
    azimuth, elevation : float
        Degrees about the vertical axis (0 looks from +z, 90 from +x) and above the horizon, in
        (-90, 90).
    distance : float or None
        From the centre of the mesh's bounding box in units of its bounding radius, so that one
        orbit suits meshes of any scale; None fits the mesh into the view.
    fov : float
        Vertical field of view in degrees.
    """
    azimuth: float = 20.0
    elevation: float = 15.0
    distance: Optional[float] = None
    fov: float = 40.0

    def __post_init__(self) -> None:
        if self.distance is not None and not (_number(self.distance) and self.distance > 0):
            raise ValueError(f"Orbit distance must be a positive number of bounding radii or None, "
                             f"got {self.distance!r}")
        self.camera(1.0)  # view.Camera's checks of the angles, with its messages

    def camera(self, radius: float) -> view.Camera:
        """The ``view.Camera`` of this orbit for a mesh of bounding radius ``radius``."""
        d = None if self.distance is None else float(self.distance) * max(float(radius), 1e-9)
        return view.Camera(azimuth=self.azimuth, elevation=self.elevation, distance=d, fov=self.fov)


@dataclasses.dataclass(frozen=True)
class Job:
    """One view to render and where its files go.

    Parameters
    ----------
    mesh : path, mesh or callable
        A file trimesh reads (a scene file is drawn whole), anything ``view.Renderer`` takes
        (``scene.Mesh``, ``meshes.MeshData``, ``trimesh.Trimesh`` or ``Scene``), or a function of
        no arguments returning one, called on the worker (for meshes made there).
    output : path
        Prefix of the files, relative to ``render``'s ``outdir`` unless absolute: output NAME
        goes to ``{output}_{NAME}.png`` (colour, and ``rgba8`` outputs) or ``{output}_{NAME}.npy``
        (the others, as rendered: float32, or int32 for ids).
    camera : Orbit, view.Camera or None
        None is a scene file's own camera, else ``view.Camera()``'s fitted default.
    shading : {"flat", "gouraud", "phong", "textured", "normals", "depth"} or pyraster.Program
    outputs : sequence of str, or mapping of name to format
        ``"color"`` and the built-ins of ``pyraster.BUILTIN_OUTPUTS`` (``depth_linear``,
        ``triangle_id``, ``normal``, ...); a Program's own outputs need their attachment format
        (``{"color": None, "position": "rgb32f"}``).
    size : (int, int)
        Width and height in pixels.
    uniforms : mapping, optional
        A Program's own uniforms (see ``view.Renderer``).
    lights : list of lighting.Light, optional
        In eye space; default ``view.default_lights()``.
    material : lighting.Material, optional
        Default: from the mesh's colour (see ``view.Renderer``).
    background : 3 or 4 floats
        Clear colour in [0, 1].
    cull : {"back", "none", "front"}
    samples, supersample : int
        Anti-aliasing: MSAA (1 or 4 samples) and supersampling (1 to 16 per axis).
    name : str, optional
        How the manifest names the mesh; default its path, or its type and content hash.
    meta : mapping, optional
        JSON data copied into the job's manifest line (dataset ids, splits, ...).
    """
    mesh: Any
    output: Union[str, os.PathLike]
    camera: Union[Orbit, view.Camera, None] = None
    shading: Union[str, pr.Program] = "phong"
    outputs: Union[Sequence[str], Mapping[str, Optional[str]]] = ("color",)
    size: tuple[int, int] = (256, 256)
    uniforms: Optional[Mapping[str, Any]] = None
    lights: Optional[Sequence[lighting.Light]] = None
    material: Optional[lighting.Material] = None
    background: Sequence[float] = view.BACKGROUND
    cull: str = "back"
    samples: int = 1
    supersample: int = 1
    name: Optional[str] = None
    meta: Optional[Mapping[str, Any]] = None

    def __post_init__(self) -> None:
        mesh = self.mesh
        if mesh is None or not (isinstance(mesh, (str, os.PathLike)) or callable(mesh)
                                or hasattr(mesh, "faces") or hasattr(mesh, "geometry")):
            raise TypeError("Job mesh must be a file path, a mesh (scene.Mesh, meshes.MeshData, trimesh) "
                            f"or a function returning one, got {type(mesh).__name__}")
        if not isinstance(self.output, (str, os.PathLike)) or not os.fspath(self.output):
            raise TypeError(f"Job output must be a non-empty path prefix, got {self.output!r}")
        if self.camera is not None and not isinstance(self.camera, (Orbit, view.Camera)):
            raise TypeError(f"Job camera must be a batch.Orbit, a view.Camera or None, "
                            f"got {type(self.camera).__name__}")
        if isinstance(self.shading, str) and self.shading not in view.SHADERS:
            raise ValueError(f"Job shading must be one of {list(view.SHADERS)} or a pyraster.Program, "
                             f"got {self.shading!r}")
        if not isinstance(self.shading, (str, pr.Program)):
            raise TypeError(f"Job shading must be a name or a pyraster.Program, "
                            f"got {type(self.shading).__name__}")
        if self.uniforms is not None and not isinstance(self.shading, pr.Program):
            raise ValueError("Job uniforms are for a Program of your own; the built-in shading sets "
                             "take lights and material")
        object.__setattr__(self, "size", _check_size(self.size))
        object.__setattr__(self, "outputs", _check_outputs(self.outputs, self.shading))
        self._check_state()

    def _check_state(self) -> None:
        bg = tuple(self.background) if isinstance(self.background, (tuple, list)) else ()
        if len(bg) not in (3, 4) or not all(_number(c) for c in bg):
            raise ValueError(f"Job background must be 3 or 4 numbers in [0, 1], got {self.background!r}")
        object.__setattr__(self, "background", tuple(float(c) for c in bg) + ((1.0,) if len(bg) == 3 else ()))
        if self.cull not in ("back", "none", "front"):
            raise ValueError(f"Job cull must be 'back', 'none' or 'front', got {self.cull!r}")
        if self.lights is not None:
            if not all(isinstance(li, lighting.Light) for li in self.lights):
                raise TypeError("Job lights must be pyraster.lighting.Light objects")
            if len(self.lights) > lighting.MAX_LIGHTS:
                raise ValueError(f"at most {lighting.MAX_LIGHTS} lights, got {len(self.lights)}")
            object.__setattr__(self, "lights", tuple(self.lights))
        if self.material is not None and not isinstance(self.material, lighting.Material):
            raise TypeError(f"Job material must be a lighting.Material, got {type(self.material).__name__}")
        _check_antialiasing(self.samples, self.supersample)
        if self.name is not None and not isinstance(self.name, str):
            raise TypeError(f"Job name must be a string, got {type(self.name).__name__}")
        try:
            json.dumps(self.meta, allow_nan=False)
        except (TypeError, ValueError) as e:
            raise ValueError(f"Job meta must be JSON data (it is copied into the manifest): {e}") from None


@functools.lru_cache(maxsize=64)
def _check_antialiasing(samples: Any, supersample: Any) -> None:
    pr.Framebuffer(1, 1, samples=samples, supersample=supersample)  # its checks and messages


def _check_size(size: Any) -> tuple[int, int]:
    ok = isinstance(size, (tuple, list)) and len(size) == 2 and all(
        isinstance(n, (int, np.integer)) and not isinstance(n, bool) and 1 <= n <= 32768 for n in size)
    if not ok:
        raise ValueError(f"size must be two positive integers (width, height) up to 32768, got {size!r}")
    return int(size[0]), int(size[1])


def _check_outputs(outputs: Any, shading: Any) -> tuple[tuple[str, Optional[str]], ...]:
    """Outputs as ((name, format or None for a built-in), ...), checked against a framebuffer."""
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:  # names, a mapping of name to format, or this function's own result (name, format) pairs
        items = list(outputs.items()) if isinstance(outputs, Mapping) else [
            (o, None) if isinstance(o, str) else tuple(o) for o in outputs]
        names = [n for n, _ in items]
    except (TypeError, ValueError):
        raise TypeError(f"outputs must be a sequence of names or a mapping of name to format, "
                        f"got {outputs!r}") from None
    if not items or len(set(names)) != len(names) or not all(isinstance(n, str) for n in names):
        raise ValueError(f"outputs must be distinct names, at least one, got {outputs!r}")
    items = tuple(items)
    try:
        hash(items)
    except TypeError:
        raise TypeError(f"output formats must be strings or None, got {outputs!r}") from None
    _check_output_formats(items, shading.outputs if isinstance(shading, pr.Program) else ("color",))
    return items


@functools.lru_cache(maxsize=256)  # jobs come by the thousand with a few kinds of outputs
def _check_output_formats(items: tuple, own: tuple) -> None:
    for name, fmt in items:
        if name == "depth":
            raise ValueError("output 'depth' is the depth buffer; write 'depth_linear' (eye-space distance) "
                             "or 'depth_window' instead")
        if name == "color" or name in pr.BUILTIN_OUTPUTS:
            continue
        if name not in own:
            raise ValueError(f"output {name!r} is neither 'color', a built-in output "
                             f"{sorted(pr.BUILTIN_OUTPUTS)}, nor an output of the fragment shader "
                             f"{tuple(own)}")
        if fmt is None:
            raise ValueError(f"output {name!r} of the Program needs its attachment format, e.g. "
                             f"outputs={{'color': None, {name!r}: 'rgb32f'}}")
    pr.Framebuffer(1, 1, attachments={n: f for n, f in items if n != "color"})  # formats checked there


def _suffixes(outputs: tuple) -> dict[str, str]:
    """File suffix per output: PNG for 8-bit colour, .npy (as rendered) for the rest."""
    fb = pr.Framebuffer(1, 1, attachments={n: f for n, f in outputs if n != "color"})
    out = {}
    for name, _ in outputs:
        a = fb.color if name == "color" else fb[name]
        out[name] = ".png" if a.dtype == np.uint8 and a.shape[-1:] == (4,) else ".npy"
    return out


# ----------------------------------------------------------------------------------------------
# What decides an image: content hashes for keys, and a Program's sources for the workers


def _digest(value: Any) -> str:
    h = hashlib.sha256()
    _feed(h, value, 0)
    return h.hexdigest()[:32]


def _feed(h, v: Any, depth: int) -> None:
    """Hash ``v`` by content: numbers, strings, arrays, containers, dataclasses, functions (their
    source and closure) and objects (their attributes)."""
    if depth > 12:
        raise BatchError(f"cannot hash a {type(v).__name__} nested this deep")
    put = h.update
    if v is None or isinstance(v, (bool, int, float, complex, str, bytes)):
        put(repr((type(v).__name__, v)).encode())
    elif isinstance(v, (np.ndarray, np.generic)):
        a = np.ascontiguousarray(v)
        put(f"nd{a.dtype.str}{a.shape}".encode())
        put(a.tobytes())
    elif isinstance(v, Mapping):
        put(f"{{{type(v).__name__}".encode())
        for k in sorted(v, key=repr):
            _feed(h, k, depth + 1)
            _feed(h, v[k], depth + 1)
    elif isinstance(v, (list, tuple)):
        put(f"[{type(v).__qualname__}{len(v)}".encode())
        for x in v:
            _feed(h, x, depth + 1)
    elif dataclasses.is_dataclass(v):
        put(type(v).__qualname__.encode())
        for f in dataclasses.fields(v):
            _feed(h, getattr(v, f.name), depth + 1)
    elif inspect.isfunction(v):
        put(f"fn{v.__module__}.{v.__qualname__}".encode())
        with contextlib.suppress(OSError, TypeError):
            put(inspect.getsource(v).encode())
        _feed(h, (v.__defaults__, [c.cell_contents for c in v.__closure__ or ()]), depth + 1)
    elif type(v).__module__.startswith("trimesh"):
        _feed(h, _trimesh_content(v), depth + 1)
    elif hasattr(v, "__dict__"):
        put(type(v).__qualname__.encode())
        _feed(h, {k: x for k, x in vars(v).items() if not k.startswith("_")}, depth + 1)
    else:
        put(pickle.dumps(v))


def _trimesh_content(m: Any) -> Any:
    """What a trimesh object draws as (its caches and metadata left out)."""
    if hasattr(m, "graph"):  # a Scene: every node's transform and geometry
        nodes = [(np.asarray(m.graph[n][0]), _trimesh_content(m.geometry[m.graph[n][1]]))
                 for n in sorted(m.graph.nodes_geometry)]
        return ("scene", nodes, np.asarray(m.camera_transform) if m.has_camera else None)
    visual = getattr(m, "visual", None)
    kind = getattr(visual, "kind", None)
    colors = {"vertex": "vertex_colors", "face": "face_colors", "texture": "uv"}.get(kind)
    image = getattr(getattr(visual, "material", None), "image", None) if kind == "texture" else None
    return (type(m).__name__, np.asarray(m.vertices), np.asarray(m.faces), kind,
            None if colors is None else np.asarray(getattr(visual, colors)),
            None if image is None else np.asarray(image))


def _user_functions(program: pr.Program) -> list:
    """The program's shaders and the functions they reach through globals and closures, leaving
    out pyraster's shader helpers, numpy's and Numba's."""
    out, seen, stack = [], set(), [program.vertex_shader, program.fragment_shader]
    while stack:
        f = stack.pop()
        f = getattr(f, "py_func", f)  # a Numba dispatcher: its Python function
        if not inspect.isfunction(f) or id(f) in seen:
            continue
        seen.add(id(f))
        module = f.__module__ or ""
        if module.split(".")[0] in ("numpy", "numba") or module == "pyraster.frontend.glsl":
            continue
        out.append(f)
        names = set(f.__code__.co_names)
        names.update(n for c in f.__code__.co_consts if inspect.iscode(c) for n in c.co_names)
        stack.extend(f.__globals__[n] for n in sorted(names) if n in f.__globals__)
        stack.extend(c.cell_contents for c in f.__closure__ or () if _has_contents(c))
    return out


def _has_contents(cell) -> bool:
    try:
        cell.cell_contents  # noqa: B018 - reading it is the test
    except ValueError:  # an empty cell: a name the closure assigns later
        return False
    return True


def _program_digest(program: pr.Program) -> str:
    return _digest(("program", program.interpolation, program.precision, program.outputs, pr.__version__,
                    [(f.__module__, f.__qualname__, _source(f)) for f in _user_functions(program)]))


def _source(f) -> str:
    try:
        return inspect.getsource(f)
    except (OSError, TypeError) as e:
        raise BatchError(f"the source of {f.__qualname__!r} ({f.__code__.co_filename}:"
                         f"{f.__code__.co_firstlineno}) cannot be read ({e}); shaders must be "
                         "defined in a file or a notebook cell") from None


def _program_sources(program: pr.Program) -> tuple[dict[str, str], list[tuple]]:
    """What a worker needs to compile the program's user functions from their source, as pyraster
    does: the text of their files (a worker has no copy of a notebook cell or a script), and each
    function's (module, qualname, first line, file), because cloudpickle renames the file of the
    code it sends by value to "<dynamic-code>"."""
    sources, places = {}, []
    for f in _user_functions(program):
        if f.__module__ == "pyraster" or f.__module__.startswith("pyraster."):
            continue  # installed with pyraster on the workers too
        name = f.__code__.co_filename
        if name not in sources:
            lines = linecache.getlines(name, f.__globals__)
            if not lines:
                _source(f)  # raises, naming the function
            sources[name] = "".join(lines)
        places.append((f.__module__, f.__qualname__, f.__code__.co_firstlineno, name))
    return sources, places


def _pack_program(program: pr.Program, where: str) -> bytes:
    """The Program as bytes for the workers (cloudpickle, with its sources), or a BatchError
    saying which part of it cannot be sent."""
    import cloudpickle

    sources, places = _program_sources(program)
    try:
        body = cloudpickle.dumps(program)
    except Exception as e:  # noqa: BLE001 - any pickling failure is reported, naming the part
        why = f"{type(e).__name__}: {e}"
        for role, fn in (("vertex", program.vertex_shader), ("fragment", program.fragment_shader)):
            try:
                cloudpickle.dumps(fn)
            except Exception as e2:  # noqa: BLE001
                code = getattr(getattr(fn, "py_func", fn), "__code__", None)
                at = f" ({code.co_filename}:{code.co_firstlineno})" if code else ""
                why = f"its {role} shader {fn.__name__!r}{at} does not pickle ({type(e2).__name__}: {e2})"
                break
        raise BatchError(f"{where}: the Program {program!r} cannot be sent to the workers: {why}") from None
    return pickle.dumps((sources, places, body))


def _unpack_program(blob: bytes) -> pr.Program:
    import cloudpickle

    sources, places, body = pickle.loads(blob)
    for name, text in sources.items():
        # as IPython registers its cells: an entry without mtime, which checkcache keeps
        linecache.cache[name] = (len(text), None, text.splitlines(True), name)
    try:
        program = cloudpickle.loads(body)
    except Exception as e:  # noqa: BLE001 - reported in the manifest with what to do
        raise BatchError(f"the Program cannot be loaded on this worker ({type(e).__name__}: {e}); a "
                         "shader module must be installed on the workers, or sent by value with "
                         "cloudpickle.register_pickle_by_value(module) before render()") from None
    files = {(m, q, line): name for m, q, line, name in places}
    for f in _user_functions(program):
        name = files.get((f.__module__, f.__qualname__, f.__code__.co_firstlineno))
        if name is not None and f.__code__.co_filename != name:
            f.__code__ = _in_file(f.__code__, name)  # so that its source, and errors, are found
    return program


def _in_file(code, filename: str):
    consts = tuple(_in_file(c, filename) if inspect.iscode(c) else c for c in code.co_consts)
    return code.replace(co_filename=filename, co_consts=consts)


# ----------------------------------------------------------------------------------------------
# Worker side: tasks of a few jobs of one mesh, with what they load kept between tasks


@dataclasses.dataclass(frozen=True)
class _Task:
    """A job as a worker gets it: no paths to resolve, the Program by digest, the mesh by key."""
    index: int
    mesh_key: str
    mesh_path: Optional[str]  # None: the mesh (or the function making it) comes with the task
    look_key: str  # the Renderer's: mesh, shading, lights, material, background, cull, uniforms
    shading: Any  # a shading set's name, or ("program", digest)
    camera: Union[Orbit, view.Camera, None]
    size: tuple[int, int]
    outputs: tuple
    files: dict  # output name -> absolute path
    uniforms: Optional[Mapping[str, Any]]
    lights: Optional[tuple]
    material: Optional[lighting.Material]
    background: tuple
    cull: str
    samples: int
    supersample: int
    warm: bool = False  # a warm-up draw: compile, write nothing


class _Failed(Exception):
    """A failure remembered by the worker (a broken mesh), raised again for each job it concerns."""


class _WorkerState:
    def __init__(self) -> None:
        self.meshes: collections.OrderedDict = collections.OrderedDict()  # key -> mesh or _Failed
        # per thread too: a Renderer keeps its last draw's stats, and a worker may run tasks at once
        self.renderers: collections.OrderedDict = collections.OrderedDict()
        self.programs: dict[str, pr.Program] = {}
        self.shader_errors: dict[tuple, str] = {}  # a variant that does not compile is tried once

    @staticmethod
    def remember(cache: collections.OrderedDict, key: Any, value: Any, keep: int) -> None:
        cache[key] = value
        while len(cache) > keep:
            cache.popitem(last=False)


_STATE = _WorkerState()


def _run_chunk(tasks: list[_Task], programs: Mapping[str, Any], mesh: Any,
               numba_threads: Optional[int]) -> list[Optional[dict]]:
    """Render ``tasks`` (jobs of one mesh) here; one result per task (None for a warm-up)."""
    import numba

    try:
        from distributed import get_worker

        who = get_worker().address
    except (ImportError, ValueError):
        who = "local"
    before = numba.get_num_threads()  # per thread in Numba: set for this task, then put back
    if numba_threads:
        numba.set_num_threads(max(1, min(int(numba_threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        return [_run_task(t, programs, mesh, who) for t in tasks]
    finally:
        numba.set_num_threads(before)


def _result(**fields: Any) -> dict:
    """A job's manifest fields from its task: every line has them all, filled or null."""
    out = {"error": None, "sha256": {}, "stats": None, "view_matrix": None, "projection_matrix": None,
           "seconds": None, "render_seconds": None, "loaded_mesh": False, "worker": None, "pid": None,
           "host": None}
    out.update(fields)
    return out


def _run_task(task: _Task, programs: Mapping[str, Any], mesh: Any, who: str) -> Optional[dict]:
    t0 = time.perf_counter()
    out = _result(worker=who, pid=os.getpid(), host=socket.gethostname())
    variant = (task.look_key, task.outputs, task.samples, task.supersample)
    try:
        renderer, out["loaded_mesh"] = _renderer(task, programs, mesh)
        if variant in _STATE.shader_errors:
            raise _Failed(_STATE.shader_errors[variant])
        cam = task.camera.camera(renderer.radius) if isinstance(task.camera, Orbit) else task.camera
        w, h = WARM_SIZE if task.warm else task.size
        fb = pr.Framebuffer(w, h, attachments={n: f for n, f in task.outputs if n != "color"},
                            samples=task.samples, supersample=task.supersample)
        t1 = time.perf_counter()
        renderer.render(cam, framebuffer=fb, outputs=[n for n, _ in task.outputs])
        out["render_seconds"] = time.perf_counter() - t1
        if task.warm:
            return None
        view_m, proj = renderer.camera_matrices(cam, w / h)
        out["sha256"] = _write_outputs(fb, task.files)
        out.update(error=None, stats=_stats(renderer.last_stats), view_matrix=view_m.tolist(),
                   projection_matrix=proj.tolist())
    except Exception as e:  # noqa: BLE001 - a job's failure is recorded; the other jobs go on
        if isinstance(e, pr.ShaderError):
            _STATE.shader_errors[variant] = f"ShaderError: {e}"
        if task.warm:
            return None
        for path in task.files.values():  # files of an earlier run would pass for this job's
            with contextlib.suppress(OSError):
                os.unlink(path)
        out.update(error=str(e) if isinstance(e, _Failed) else f"{type(e).__name__}: {e}", sha256={})
    out["seconds"] = time.perf_counter() - t0
    return out


def _renderer(task: _Task, programs: Mapping[str, Any], mesh: Any) -> tuple[view.Renderer, bool]:
    """The worker's Renderer for this job's mesh and shading, and whether the mesh was loaded now."""
    key = (threading.get_ident(), task.look_key)  # the look includes the mesh
    got = _STATE.renderers.get(key)
    if got is not None:
        _STATE.renderers.move_to_end(key)
        if isinstance(got, _Failed):
            raise got
        return got, False
    source, loaded = _mesh(task, mesh)
    shading = task.shading
    if not isinstance(shading, str):
        shading = _program(shading[1], programs)
    try:
        got = view.Renderer(source, shading, lights=task.lights, background=task.background, cull=task.cull,
                            uniforms=task.uniforms, material=task.material)
    except (ValueError, TypeError) as e:  # e.g. "textured" on a mesh without texture coordinates
        got = _Failed(f"{type(e).__name__}: {e}")
    _STATE.remember(_STATE.renderers, key, got, WORKER_RENDERERS)
    if isinstance(got, _Failed):
        raise got
    return got, loaded


def _mesh(task: _Task, mesh: Any) -> tuple[Any, bool]:
    got = _STATE.meshes.get(task.mesh_key)
    if got is not None:
        _STATE.meshes.move_to_end(task.mesh_key)
        if isinstance(got, _Failed):
            raise got
        return got, False
    try:
        if task.mesh_path is not None:
            got = view.load(task.mesh_path)
        else:
            if isinstance(mesh, bytes):  # pickled by the client; unpickled once per worker
                import cloudpickle

                mesh = cloudpickle.loads(mesh)
            got = mesh() if callable(mesh) else mesh
    except Exception as e:  # noqa: BLE001 - a broken mesh or mesh function fails its jobs only
        got = _Failed(f"{type(e).__name__}: {e}")
    _STATE.remember(_STATE.meshes, task.mesh_key, got, WORKER_MESHES)
    if isinstance(got, _Failed):
        raise got
    return got, True


def _program(digest: str, programs: Mapping[str, Any]) -> pr.Program:
    got = _STATE.programs.get(digest)
    if got is None:
        got = programs[digest]
        if not isinstance(got, pr.Program):
            got = _unpack_program(got)
        _STATE.programs[digest] = got
    return got


def _stats(stats: Sequence[pr.DrawStats]) -> dict:
    """The draws' counters summed over the parts of the mesh."""
    out: dict[str, Any] = {}
    for s in stats:
        for k, v in dataclasses.asdict(s).items():
            if isinstance(v, bool):
                out[k] = out.get(k, False) or v
            elif isinstance(v, int):
                out[k] = out.get(k, 0) + v
    return out


def _write_outputs(fb: pr.Framebuffer, files: Mapping[str, str]) -> dict[str, str]:
    """Write each output (PNG or .npy) atomically; their SHA-256 by name."""
    sha = {}
    for name, path in files.items():
        a = fb.color if name == "color" else fb[name]
        if path.endswith(".png"):
            data = images.png_bytes(a, compress_level=PNG_LEVEL)
        else:
            buf = io.BytesIO()
            np.save(buf, np.ascontiguousarray(a), allow_pickle=False)
            data = buf.getvalue()
        write_atomic(path, data)
        sha[name] = hashlib.sha256(data).hexdigest()
    return sha


def write_atomic(path: Union[str, os.PathLike], data: bytes) -> None:
    """Write ``data`` to ``path`` so that it is whole or absent: to a temporary name in the same
    folder, flushed to disk, then renamed over ``path`` (``os.replace`` is atomic)."""
    path = os.fspath(path)
    folder, base = os.path.split(path)
    os.makedirs(folder or ".", exist_ok=True)
    tmp = os.path.join(folder, f".{base}.{uuid.uuid4().hex[:12]}{TMP_SUFFIX}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())  # the rename must not reach the disk before the bytes do
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


# ----------------------------------------------------------------------------------------------
# Client side: the plan, the manifest, and running the tasks


@dataclasses.dataclass
class _Planned:
    task: _Task
    record: dict  # the manifest line's fields known before rendering
    mesh: Any  # the job's mesh (pickled, for Dask) when it travels with the task, else None
    variant: tuple  # what decides the compiled program (the warm-up draws one per variant)


def _camera_record(camera: Union[Orbit, view.Camera, None]) -> dict:
    if camera is None:
        return {"default": True}
    d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(camera).items()}
    d["distance_units"] = "bounding radius" if isinstance(camera, Orbit) else "scene"
    return d


def _mesh_identity(mesh: Any) -> tuple[str, Optional[str], str]:
    """(key, absolute path or None, manifest name) of a job's mesh."""
    if isinstance(mesh, (str, os.PathLike)):
        path = os.path.abspath(os.fspath(mesh))
        try:
            st = os.stat(path)
            ident = ("file", path, st.st_size, st.st_mtime_ns)  # an edited file is a new mesh
        except OSError:
            ident = ("file", path, "missing")
        return _digest(ident), path, os.fspath(mesh)
    key = _digest(("mesh", mesh))
    kind = getattr(mesh, "__qualname__", None) if callable(mesh) else type(mesh).__name__
    return key, None, f"<{kind} {key[:12]}>"


def _plan(jobs: Sequence[Job], outdir: Path, ship: bool) -> tuple[list[_Planned], dict[str, Any]]:
    """Tasks and manifest records of ``jobs``, and the Programs by digest (as bytes when ``ship``)."""
    programs: dict[str, Any] = {}
    meshes: dict[str, bytes] = {}
    memo: dict[Any, Any] = {}  # digests and pickles of what many jobs share, by id
    files_seen: dict[str, int] = {}
    plan = []
    for i, job in enumerate(jobs):
        if id(job.mesh) not in memo:
            memo[id(job.mesh)] = _mesh_identity(job.mesh)
        mesh_key, mesh_path, mesh_name = memo[id(job.mesh)]
        shading, shading_name = job.shading, job.shading
        if isinstance(job.shading, pr.Program):
            if id(job.shading) not in memo:
                digest = memo[id(job.shading)] = _program_digest(job.shading)
                programs[digest] = _pack_program(job.shading, f"job {i}") if ship else job.shading
            shading, shading_name = ("program", memo[id(job.shading)]), repr(job.shading)
        if ship and job.uniforms is not None and id(job.uniforms) not in memo:
            memo[id(job.uniforms)] = _pickled(job.uniforms, f"job {i}: its uniforms")
        payload = None
        if mesh_path is not None:
            pass
        elif not ship:
            payload = job.mesh
        else:  # pickled here, once per mesh: sent once per worker, and errors come before any work
            payload = meshes[mesh_key] = meshes.get(mesh_key) or _pickled(job.mesh, f"job {i}: its mesh")
        ids = (mesh_key, id(job.shading), id(job.lights), id(job.material), job.background, job.cull,
               id(job.uniforms))
        if ids not in memo:  # hashed once for the jobs that share them: uniforms may be large
            memo[ids] = _digest((mesh_key, shading, job.lights, job.material, job.background, job.cull,
                                 job.uniforms))
        look = memo[ids]
        if job.outputs not in memo:
            memo[job.outputs] = _suffixes(job.outputs)
        prefix = Path(job.output) if Path(job.output).is_absolute() else outdir / job.output
        files = {n: os.path.abspath(f"{prefix}_{n}{s}") for n, s in memo[job.outputs].items()}
        for path in files.values():
            if path in files_seen:
                raise BatchError(f"jobs {files_seen[path]} and {i} both write {path}; "
                                 "give them different outputs")
            files_seen[path] = i
        task = _Task(i, mesh_key, mesh_path, look, shading, job.camera, job.size, job.outputs, files,
                     job.uniforms, job.lights, job.material, job.background, job.cull, job.samples,
                     job.supersample)
        cam = _camera_record(job.camera)
        rel = {n: _relative(p, outdir) for n, p in files.items()}
        key = _digest((look, cam, job.size, job.outputs, job.samples, job.supersample, rel, pr.__version__))
        record = {"index": i, "mesh": job.name or mesh_name, "camera": cam, "shading": shading_name,
                  "size": list(job.size), "outputs": rel, "key": key, "meta": job.meta}
        plan.append(_Planned(task, record, payload, (shading, job.outputs, job.samples, job.supersample)))
    return plan, programs


def _pickled(value: Any, what: str) -> bytes:
    import cloudpickle

    try:
        return cloudpickle.dumps(value)
    except Exception as e:  # noqa: BLE001 - named in the error
        raise BatchError(f"{what} cannot be sent to the workers ({type(e).__name__}: {e})") from None


def _relative(path: str, outdir: Path) -> str:
    rel = os.path.relpath(path, os.path.abspath(outdir))
    return path if rel.startswith("..") else rel.replace(os.sep, "/")


def read_manifest(path: Union[str, os.PathLike]) -> list[dict]:
    """The entries of a manifest (JSON lines); a line cut short by a crash is left out."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            with contextlib.suppress(json.JSONDecodeError):
                entry = json.loads(line)
                if isinstance(entry, dict):
                    out.append(entry)
    return out


def _sha256(path: str) -> Optional[str]:
    try:
        with open(path, "rb") as f:
            return hashlib.file_digest(f, "sha256").hexdigest() if hasattr(hashlib, "file_digest") \
                else hashlib.sha256(f.read()).hexdigest()
    except OSError:
        return None


def _up_to_date(entry: Optional[dict], p: _Planned) -> bool:
    """Whether ``entry`` (from an earlier run) rendered this very job and its files are intact."""
    if not entry or entry.get("error") is not None or entry.get("key") != p.record["key"]:
        return False
    if entry.get("outputs") != p.record["outputs"]:
        return False
    sha = entry.get("sha256") or {}
    return all(_sha256(path) == sha.get(name) for name, path in p.task.files.items())


@dataclasses.dataclass
class Manifest:
    """What a batch did: one entry per job in job order (the manifest file's lines), and counts.

    Each entry has ``index``, ``mesh``, ``camera``, ``shading``, ``size``, ``outputs`` (output
    name -> file path relative to the manifest's folder), ``error`` (None when it rendered),
    ``sha256`` of each file, ``stats`` (the draws' ``DrawStats`` counters, summed over a scene's
    parts), ``view_matrix`` and ``projection_matrix``, ``seconds`` (the job, writing included) and
    ``render_seconds`` (the draws), ``worker``, ``pid`` and ``host``, ``loaded_mesh`` (whether this
    job loaded the mesh on its worker), ``key`` (the hash of what decides the image) and ``meta``.
    Every line has every field; those a failed job did not reach are null.
    """
    path: Path
    entries: list[dict]
    rendered: int
    skipped: int
    failed: int
    seconds: float
    workers: int  # worker threads; 0 for this process
    warmup_seconds: float = 0.0

    @property
    def views_per_second(self) -> float:
        """Views rendered (failures included, skipped ones not) per second of the whole run."""
        return (self.rendered + self.failed) / self.seconds if self.seconds > 0 else 0.0

    @property
    def failures(self) -> list[dict]:
        """The entries of the jobs that failed, in job order."""
        return [e for e in self.entries if e.get("error") is not None]

    def summary(self) -> str:
        """One line: views rendered, skipped and failed, views per second, the first failure."""
        where = "in this process" if self.workers == 0 else f"on {self.workers} workers"
        text = (f"{len(self.entries)} views {where}: {self.rendered} rendered, {self.skipped} skipped "
                f"(already done), {self.failed} failed, in {self.seconds:.1f} s "
                f"({self.views_per_second:.1f} views/s")
        text += f", warm-up {self.warmup_seconds:.1f} s)" if self.workers else ")"
        if self.failed:
            first = self.failures[0]
            text += f"; first failure: {first['mesh']}: {first['error']}"
        return text + f"; manifest {self.path}"


def _last_byte(path: Path) -> bytes:
    with open(path, "rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1)


class _Progress:
    """tqdm's bar on stderr when it is installed; else a line at every tenth of the views, which
    suits the logs of cluster jobs as well as a terminal."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.n, self.t0, self.enabled = total, 0, time.perf_counter(), enabled
        self._tqdm = None
        if enabled:
            with contextlib.suppress(ImportError):
                from tqdm import tqdm

                self._tqdm = tqdm(total=total, desc="batch", unit="view", file=sys.stderr)

    def update(self) -> None:
        self.n += 1
        if self._tqdm is not None:
            self._tqdm.update(1)
        elif self.enabled and (10 * self.n) // self.total > (10 * (self.n - 1)) // self.total:
            dt = time.perf_counter() - self.t0
            eta = dt / self.n * (self.total - self.n)
            print(f"batch: {self.n}/{self.total} views, {self.n / dt:.1f} views/s, {eta:.0f} s to go",
                  file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._tqdm is not None:
            self._tqdm.close()


class _ManifestLog:
    """Lines appended as jobs finish (so a crash keeps them), rewritten whole and in order at the end."""

    def __init__(self, path: Path, fresh: bool) -> None:
        self.path = path
        self.entries: dict[int, dict] = {}
        self._file = open(path, "w" if fresh else "a", encoding="utf-8")  # noqa: SIM115
        if not fresh and self._file.tell() and _last_byte(path) != b"\n":
            self._file.write("\n")  # after a line cut short by a crash: the next line starts clean

    def keep(self, entry: dict) -> None:
        """An earlier run's entry for a job skipped now (already in the file)."""
        self.entries[entry["index"]] = entry

    def add(self, entry: dict) -> None:
        self.entries[entry["index"]] = entry
        self._file.write(json.dumps(entry) + "\n")
        self._file.flush()

    def close(self) -> list[dict]:
        self._file.close()
        entries = [self.entries[i] for i in sorted(self.entries)]
        write_atomic(self.path, "".join(json.dumps(e) + "\n" for e in entries).encode())
        return entries


def render(jobs: Iterable[Job], client: Any = None, *, outdir: Union[str, os.PathLike] = ".",
           manifest: Union[str, os.PathLike] = MANIFEST, workers: Optional[int] = None,
           resume: bool = True, chunk: Optional[int] = None, numba_threads: Optional[int] = None,
           progress: bool = True) -> Manifest:
    """Render ``jobs``, writing their files and the manifest; returns the ``Manifest``.

    Parameters
    ----------
    jobs : iterable of Job
    client : distributed.Client, optional
        Runs the jobs on its cluster, whose workers must see ``outdir`` and the mesh files at the
        same paths (one machine, or a shared file system). None starts a ``LocalCluster`` of
        ``workers`` processes for this call and stops it after.
    outdir : path
        Folder of the outputs (the jobs' relative ``output`` prefixes) and of the manifest.
    manifest : path
        The manifest file (JSON lines), relative to ``outdir`` unless absolute.
    workers : int, optional
        Worker processes of the local cluster, default one per core; 0 renders in this process,
        one job after another, without Dask.
    resume : bool
        Skip the jobs that ``manifest`` records with the same key whose files still have the
        recorded SHA-256; False renders everything and starts a new manifest.
    chunk : int, optional
        Jobs per Dask task (always of one mesh); default enough for about four tasks per worker
        thread, at most ``MAX_CHUNK``.
    numba_threads : int, optional
        Numba threads per draw on Dask workers, default 1: Dask runs a task per worker thread,
        and a process per core measured faster than threads (see the README). In this process
        (``workers=0``), Numba's own setting unless given.
    progress : bool
        A progress bar on stderr.

    Raises
    ------
    BatchError
        Before anything runs: two jobs that write one file, a Program that cannot be sent, or
        Dask missing. Failures of single jobs are not raised: see the manifest's ``error``.
    """
    jobs = list(jobs)
    for i, job in enumerate(jobs):
        if not isinstance(job, Job):
            raise TypeError(f"jobs must be batch.Job objects; job {i} is a {type(job).__name__}")
    for name, v, least in (("workers", workers, 0), ("chunk", chunk, 1), ("numba_threads", numba_threads, 1)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < least):
            raise ValueError(f"{name} must be an integer >= {least} or None, got {v!r}")
    if client is not None and workers is not None:
        raise ValueError("give either a client or a number of local workers, not both")
    here = client is None and workers == 0
    if not here:
        _require_dask()
    out = Path(outdir)
    mpath = Path(manifest) if Path(manifest).is_absolute() else out / manifest
    plan, programs = _plan(jobs, out, ship=not here)  # refusals come before anything is written
    mpath.parent.mkdir(parents=True, exist_ok=True)
    before = {e.get("key"): e for e in read_manifest(mpath)} if resume and mpath.is_file() else {}
    log = _ManifestLog(mpath, fresh=not resume)
    todo = []
    for p in plan:
        if _up_to_date(before.get(p.record["key"]), p):
            log.keep({**before[p.record["key"]], "index": p.task.index})
        else:
            todo.append(p)
    records = {p.task.index: p.record for p in todo}
    t0 = time.perf_counter()
    bar = _Progress(len(todo), progress and bool(todo))

    def finished(tasks: list[_Task], results: list[dict]) -> None:
        for task, result in zip(tasks, results):
            log.add({**records[task.index], **result})
            bar.update()

    ran = {"workers": 0, "warm": 0.0}
    try:
        if todo and here:
            _run_here(todo, programs, numba_threads, finished)
        elif todo:
            ran = _run_dask(client, workers, numba_threads, todo, programs, chunk, finished)
    finally:  # interrupted too: the manifest keeps the jobs that finished, for the next run
        bar.close()
        entries = log.close()
    _remove_leftovers(todo)
    failed = sum(1 for p in todo if log.entries[p.task.index]["error"] is not None)
    return Manifest(mpath, entries, len(todo) - failed, len(plan) - len(todo), failed,
                    time.perf_counter() - t0, ran["workers"], ran["warm"])


def _run_here(todo: list[_Planned], programs: dict, numba_threads: Optional[int], finished: Callable) -> None:
    for p in todo:
        finished([p.task], _run_chunk([p.task], programs, p.mesh, numba_threads))


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def _dask_client(client: Any, workers: Optional[int]):
    """(client, worker threads): the given client, or a LocalCluster's for the duration."""
    distributed = _require_dask()
    if client is not None:
        yield client, max(1, sum(client.nthreads().values()))
        return
    n = workers or _cores()
    try:
        # The Numba threads per draw are set by each task (numba.set_num_threads is per thread).
        # Not NUMBA_NUM_THREADS in the workers' environment: a worker that imported Numba before
        # it was set (a script importing pyraster is imported again by each worker) would then
        # refuse to compile anything, its pool already launched with another size.
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None)
    except (RuntimeError, OSError) as e:
        raise BatchError(f"could not start a local Dask cluster ({e}); a script that starts one must "
                         "run it under `if __name__ == '__main__':`, as its worker processes import "
                         "the script") from None
    with cluster, distributed.Client(cluster) as local:
        yield local, n


def _require_dask() -> Any:
    try:
        import cloudpickle  # noqa: F401 - a dependency of dask, which sends Programs with it
        import distributed
    except ImportError:
        raise BatchError("rendering on Dask workers needs dask and distributed: pip install "
                         "'pyraster[batch]'; or render in this process with workers=0 "
                         "(--workers 0)") from None
    return distributed


def _identity(x: Any) -> Any:
    return x


def _in_mesh_order(todo: list[_Planned], size: int) -> list[list[_Planned]]:
    """Chunks of at most ``size`` jobs of one mesh, the meshes in order of first appearance."""
    groups: dict[str, list[_Planned]] = {}
    for p in todo:
        groups.setdefault(p.task.mesh_key, []).append(p)
    return [g[i:i + size] for g in groups.values() for i in range(0, len(g), size)]


def _run_dask(client: Any, workers: Optional[int], numba_threads: Optional[int], todo: list[_Planned],
              programs: dict, chunk: Optional[int], finished: Callable) -> dict:
    with _dask_client(client, workers) as (c, threads):
        from distributed import as_completed  # after _dask_client: it says how to install it

        nt = numba_threads or 1
        run = uuid.uuid4().hex[:8]
        # in-memory meshes as tasks of their own: shipped once, recomputed if their worker dies
        meshes = {}
        for p in todo:
            if p.mesh is not None and p.task.mesh_key not in meshes:
                meshes[p.task.mesh_key] = c.submit(_identity, p.mesh, pure=False,
                                                   key=f"pyraster-mesh-{run}-{p.task.mesh_key[:12]}")

        def submit(tasks: list[_Task], key: str):
            blobs = {t.shading[1]: programs[t.shading[1]] for t in tasks if not isinstance(t.shading, str)}
            return c.submit(_run_chunk, tasks, blobs, meshes.get(tasks[0].mesh_key), nt, pure=False,
                            retries=1, key=key)

        t0 = time.perf_counter()
        firsts: dict[tuple, _Planned] = {}
        for p in todo:
            firsts.setdefault(p.variant, p)
        warm = [submit([dataclasses.replace(p.task, warm=True)], f"pyraster-warm-{run}-{i}")
                for i, p in enumerate(firsts.values())]
        for f in as_completed(warm):
            f.release()  # its failure, if any, is the jobs' to report
        warm_s = time.perf_counter() - t0
        size = chunk or max(1, min(MAX_CHUNK, len(todo) // (TASKS_PER_WORKER * threads)))
        futures = {submit([p.task for p in ch], f"pyraster-batch-{run}-{i}"): ch
                   for i, ch in enumerate(_in_mesh_order(todo, size))}
        try:
            for f in as_completed(list(futures)):
                chunk_jobs = futures.pop(f)
                try:
                    results = f.result()
                except Exception as e:  # noqa: BLE001 - e.g. KilledWorker: its workers kept dying
                    results = [_lost(p, e) for p in chunk_jobs]
                f.release()
                finished([p.task for p in chunk_jobs], results)
        finally:
            if futures:  # interrupted: the rest never starts
                c.cancel(list(futures))
        return {"workers": threads, "warm": warm_s}


def _lost(p: _Planned, e: BaseException) -> dict:
    for path in p.task.files.values():  # a job recorded as failed has no files
        with contextlib.suppress(OSError):
            os.unlink(path)
    return _result(error=f"{type(e).__name__}: {e}")


def _remove_leftovers(todo: list[_Planned]) -> None:
    """Temporary files of writes that a dying worker never finished."""
    for folder in sorted({os.path.dirname(f) for p in todo for f in p.task.files.values()}):
        for tmp in glob.glob(os.path.join(glob.escape(folder), f".*{TMP_SUFFIX}")):
            with contextlib.suppress(OSError):
                os.unlink(tmp)


# ----------------------------------------------------------------------------------------------
# Spec files and the command line

SPEC_KEYS = {
    "meshes": "mesh files or glob patterns, relative to the spec's folder",
    "cameras": "{'orbit': {'azimuths', 'elevations', 'distance', 'fov'}} and/or "
               "{'eye': [...], 'target': ...}",
    "shading": f"one of {list(view.SHADERS)} (default phong)",
    "outputs": "'color' and built-in outputs such as 'depth_linear', 'triangle_id', 'normal'",
    "size": "[width, height] in pixels (default [256, 256])",
    "background": "[r, g, b] or [r, g, b, a] in 0..1",
    "cull": "'back' (default), 'none' or 'front'",
    "samples": "1 or 4 (MSAA)",
    "supersample": "1 to 16 per axis (SSAA)",
    "lights": "up to 4 directional lights, [x, y, z] or [x, y, z, r, g, b] each, in camera space",
}
REQUIRED_KEYS = ("meshes", "cameras")
ORBIT_KEYS = ("azimuths", "elevations", "distance", "fov")


def load_spec(path: Union[str, os.PathLike]) -> dict:
    """The contents of a spec file: TOML for ``.toml``, else JSON. Raises ``SpecError``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"{p}: cannot read it ({getattr(e, 'strerror', None) or e})") from None
    if p.suffix.lower() == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib
            except ImportError:
                raise SpecError(f"{p}: reading TOML needs Python 3.11 or the tomli package; "
                                "or write the spec as JSON") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SpecError(f"{p}: not valid TOML ({e})") from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise SpecError(f"{p}: not valid JSON (line {e.lineno}, column {e.colno}: {e.msg})") from None
    if not isinstance(data, dict):
        raise SpecError(f"{p}: a spec is an object of keys ({', '.join(SPEC_KEYS)}), "
                        f"got a {type(data).__name__}")
    return data


def jobs_from_spec(spec: Mapping[str, Any], base: Union[str, os.PathLike] = ".", *,
                   where: str = "spec") -> list[Job]:
    """The jobs a spec describes: every mesh from every camera, each mesh's files in a folder of
    its own (``MESH/view_000_color.png``, ...). Relative mesh paths and patterns are relative to
    ``base`` (the spec file's folder). Raises ``SpecError`` naming the problem (``where`` is
    the spec's name in messages)."""
    unknown = sorted(set(spec) - set(SPEC_KEYS))
    if unknown:
        raise SpecError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))}; a spec has "
                        f"{', '.join(SPEC_KEYS)}")
    for key in REQUIRED_KEYS:
        if key not in spec:
            raise SpecError(f"{where}: missing key {key!r} ({SPEC_KEYS[key]})")
    meshes = _spec_meshes(spec["meshes"], Path(base), where)
    cameras = _spec_cameras(spec["cameras"], where)
    shading = spec.get("shading", "phong")
    if not isinstance(shading, str) or shading not in view.SHADERS:
        raise SpecError(f"{where}: unknown shading {shading!r}; use one of {', '.join(view.SHADERS)}")
    outputs = spec.get("outputs", ["color"])
    if not isinstance(outputs, list) or not all(isinstance(o, str) for o in outputs):
        raise SpecError(f"{where}: 'outputs' must be a list of names ({SPEC_KEYS['outputs']}), "
                        f"got {outputs!r}")
    options: dict[str, Any] = {"outputs": outputs, "shading": shading}
    for key in ("size", "background", "cull", "samples", "supersample"):
        if key in spec:
            options[key] = tuple(spec[key]) if isinstance(spec[key], list) else spec[key]
    if "lights" in spec:
        options["lights"] = _spec_lights(spec["lights"], where)
    digits = max(3, len(str(len(cameras) - 1)))
    try:
        return [Job(mesh=path, output=f"{folder}/view_{k:0{digits}d}", camera=cam, name=name, **options)
                for (path, name), folder in zip(meshes, _mesh_folders([n for _, n in meshes]))
                for k, cam in enumerate(cameras)]
    except (TypeError, ValueError) as e:
        raise SpecError(f"{where}: {e}") from None


def _spec_meshes(value: Any, base: Path, where: str) -> list[tuple[str, str]]:
    """(path, name as written or matched) of each mesh, in order, each once."""
    patterns = [value] if isinstance(value, str) else value
    if not isinstance(patterns, list) or not patterns or not all(isinstance(x, str) and x for x in patterns):
        raise SpecError(f"{where}: 'meshes' must be a list of file paths or glob patterns, got {value!r}")
    found: dict[str, str] = {}
    for pat in patterns:
        full = pat if os.path.isabs(pat) else os.path.join(base, pat)
        if not any(c in pat for c in "*?["):
            found.setdefault(os.path.abspath(full), pat)
            continue
        matches = sorted(m for m in glob.glob(full, recursive=True) if os.path.isfile(m))
        if not matches:
            raise SpecError(f"{where}: the pattern {pat!r} matches no file (relative to {base.resolve()})")
        for m in matches:
            name = m if os.path.isabs(pat) else os.path.relpath(m, base).replace(os.sep, "/")
            found.setdefault(os.path.abspath(m), name)
    return list(found.items())


def _mesh_folders(names: Sequence[str]) -> list[str]:
    """A distinct folder name per mesh: its stem, with its suffix or a number where stems clash."""
    stems = [Path(n).stem or "mesh" for n in names]
    counts = collections.Counter(stems)
    folders = [s if counts[s] == 1 else f"{s}_{Path(n).suffix.lstrip('.') or 'mesh'}"
               for s, n in zip(stems, names)]
    seen: collections.Counter = collections.Counter()
    out = []
    for f in folders:
        seen[f] += 1
        out.append(f if seen[f] == 1 else f"{f}_{seen[f]}")
    return out


def _numbers(value: Any, what: str, where: str, scalar_ok: bool = True) -> list[float]:
    vals = [value] if scalar_ok and _number(value) else value
    if not isinstance(vals, list) or not vals or not all(_number(v) for v in vals):
        kinds = "a number or a list of numbers" if scalar_ok else "a list of numbers"
        raise SpecError(f"{where}: {what} must be {kinds}, got {value!r}")
    return [float(v) for v in vals]


def _spec_cameras(value: Any, where: str) -> list:
    if not isinstance(value, dict) or not ({"orbit", "eye"} & set(value)):
        raise SpecError(f"{where}: 'cameras' must be {SPEC_KEYS['cameras']}, got {value!r}")
    unknown = sorted(set(value) - {"orbit", "eye", "target", "fov"})
    if unknown:
        raise SpecError(f"{where}: unknown key(s) in 'cameras': {', '.join(map(repr, unknown))} "
                        "(it has 'orbit', 'eye', 'target', 'fov')")
    fov = _numbers(value.get("fov", 40.0), "cameras.fov", where)[0]
    cams: list = []
    try:
        if "orbit" in value:
            cams += _spec_orbit(value["orbit"], fov, where)
        if "eye" in value:
            cams += _spec_eyes(value["eye"], value.get("target"), fov, where)
        elif "target" in value:
            raise SpecError(f"{where}: cameras.target needs cameras.eye (an orbit looks at the "
                            "mesh's centre)")
    except (TypeError, ValueError) as e:
        if isinstance(e, SpecError):
            raise
        raise SpecError(f"{where}: cameras: {e}") from None
    return cams


def _spec_orbit(o: Any, fov: float, where: str) -> list[Orbit]:
    if not isinstance(o, dict) or "azimuths" not in o:
        raise SpecError(f"{where}: cameras.orbit must be an object with 'azimuths' (a count, or a "
                        "list of degrees) and optionally 'elevations', 'distance' (bounding radii), "
                        f"'fov'; got {o!r}")
    unknown = sorted(set(o) - set(ORBIT_KEYS))
    if unknown:
        raise SpecError(f"{where}: unknown key(s) in cameras.orbit: {', '.join(map(repr, unknown))} "
                        f"(it has {', '.join(ORBIT_KEYS)})")
    az = o["azimuths"]
    if isinstance(az, int) and not isinstance(az, bool):
        if not 1 <= az <= 100000:
            raise SpecError(f"{where}: cameras.orbit.azimuths must be a count >= 1 or a list of "
                            f"degrees, got {az}")
        azimuths = [360.0 * k / az for k in range(az)]
    else:
        azimuths = _numbers(az, "cameras.orbit.azimuths", where, scalar_ok=False)
    elevations = _numbers(o.get("elevations", 15.0), "cameras.orbit.elevations", where)
    d = o.get("distance")
    distances = [None] if d is None else _numbers(d, "cameras.orbit.distance (bounding radii)", where)
    fov = _numbers(o.get("fov", fov), "cameras.orbit.fov", where)[0]
    return [Orbit(a, e, dist, fov) for dist in distances for e in elevations for a in azimuths]


def _spec_eyes(eye: Any, target: Any, fov: float, where: str) -> list[view.Camera]:
    def points(v: Any, what: str) -> list[tuple]:
        pts = [v] if isinstance(v, list) and len(v) == 3 and all(_number(x) for x in v) else v
        if not isinstance(pts, list) or not pts or not all(
                isinstance(p, list) and len(p) == 3 and all(_number(x) for x in p) for p in pts):
            raise SpecError(f"{where}: {what} must be a point [x, y, z] or a list of points, got {v!r}")
        return [tuple(float(x) for x in p) for p in pts]

    eyes = points(eye, "cameras.eye")
    targets = [None] * len(eyes) if target is None else points(target, "cameras.target")
    if len(targets) == 1:
        targets *= len(eyes)
    if len(targets) != len(eyes):
        raise SpecError(f"{where}: cameras.target has {len(targets)} points for {len(eyes)} eyes; give one "
                        "target, one per eye, or none (the mesh's centre)")
    for e, t in zip(eyes, targets):
        if t is not None and e == t:
            raise SpecError(f"{where}: a camera's eye and target are both {list(e)}")
    return [view.Camera(eye=e, target=t, fov=fov) for e, t in zip(eyes, targets)]


def _spec_lights(value: Any, where: str) -> list[lighting.Light]:
    if not isinstance(value, list) or not all(
            isinstance(v, list) and len(v) in (3, 6) and all(_number(x) for x in v) for v in value):
        raise SpecError(f"{where}: 'lights' must be a list of [x, y, z] or [x, y, z, r, g, b], got {value!r}")
    if len(value) > lighting.MAX_LIGHTS:
        raise SpecError(f"{where}: at most {lighting.MAX_LIGHTS} lights, got {len(value)}")
    try:
        return [lighting.directional(v[:3], v[3:] if len(v) == 6 else (1.0, 1.0, 1.0)) for v in value]
    except ValueError as e:
        raise SpecError(f"{where}: lights: {e}") from None


EXIT_CODES = """Exit codes: 0 every view rendered (or was already done); 3 some views failed (their
errors are in the manifest, the other views were written); 2 a bad command line or spec, an
unreachable scheduler, or a batch that cannot start; 4 OUTDIR cannot be written; 130 interrupted
(the finished views are kept: the same command again resumes)."""


def main(spec: Union[str, os.PathLike], outdir: Union[str, os.PathLike], *, workers: Optional[int] = None,
         scheduler: Optional[str] = None, resume: bool = True, quiet: bool = False) -> int:
    """``pyraster batch SPEC -o OUTDIR``; returns the exit code (see ``EXIT_CODES``)."""
    def error(msg: Any) -> None:
        print(f"pyraster: error: {msg}", file=sys.stderr)

    try:
        jobs = jobs_from_spec(load_spec(spec), Path(spec).parent, where=os.fspath(spec))
    except SpecError as e:
        error(e)
        return 2
    try:
        Path(outdir).mkdir(parents=True, exist_ok=True)
        write_atomic(Path(outdir) / ".pyraster-write-test", b"")
        os.unlink(Path(outdir) / ".pyraster-write-test")
    except OSError as e:
        error(f"{outdir}: cannot write there ({e.strerror or e})")
        return 4
    client = None
    try:
        if scheduler:
            client = _connect(scheduler)
        done = render(jobs, client, outdir=outdir, workers=workers, resume=resume, progress=not quiet)
    except BatchError as e:
        error(e)
        return 2
    except KeyboardInterrupt:
        print("pyraster: interrupted; the views that finished are in the manifest: run the same "
              "command again to resume", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    if not quiet or done.failed:
        print(done.summary(), file=sys.stdout if not done.failed else sys.stderr)
    return 3 if done.failed else 0


def _connect(address: str) -> Any:
    try:
        from distributed import Client
    except ImportError:
        raise BatchError("--scheduler needs dask and distributed: pip install 'pyraster[batch]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as e:
        raise BatchError(f"cannot reach the Dask scheduler at {address!r} "
                         f"({type(e).__name__}: {e})") from None
