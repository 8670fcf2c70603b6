"""Benchmark: pyraster against Mesa llvmpipe (OpenGL through moderngl + EGL), in one process.

What is measured
----------------
For each scene, one *frame* = clear colour + depth, the scene's draw call(s), and the colour
image available in numpy (pyraster: ``fb.color`` already is; llvmpipe: ``glReadPixels`` into a
preallocated numpy array, seen row 0 at the top through a flipped view, no copy). Geometry is
prepared once, outside the timed loop, for both renderers (numpy arrays; VBOs + VAO). After a
warm-up (pyraster's first draw generates/loads and compiles its kernels; llvmpipe's first draw
compiles its shaders), ``--repeat`` frames are timed for each renderer, alternating the two
frame by frame so both see the same machine noise; the table gives the median ms per frame and
the ratio pyraster / llvmpipe (< 1: pyraster faster).

Scenes (1024x1024 by default)
    small-tris  100,000 random triangles a few pixels wide (vertices within +-4 px of a random
                centre), random clip-space depth, w = 1; depth test less; unlit flat colour.
    fill-8x     one full-screen quad (2 triangles) drawn by 8 draw calls in one frame, depth test
                off, flat colour: fill rate.
    mesh        a closed ~80k-triangle mesh (icosphere(6), or ``--mesh PATH``), per-fragment
                Lambert (``pyraster.shaders.diffuse``), depth test less, back faces culled.

Pixel agreement per scene: the fraction of pixels whose coverage (alpha > 0 over a transparent
clear) is the same in both images, and the fraction of colour channels within 2/255.

Memory per scene (pyraster): "frame peak MiB" is the most memory a frame holds beyond what existed
before it (``tracemalloc`` over one extra, untimed frame: numpy arrays of the vertex stage,
clipping, setup and binning; Numba's small internal temporaries are not seen); "fb+geom MiB" is
what the frame works on: the framebuffer's colour and depth plus the attribute and index arrays.
The process's peak resident set size (``ru_maxrss``) is printed after the tables.

Painter rows (pyraster only): the small-tris scene at growing triangle counts, drawn with the
z-buffer (depth test less), with ``painter="sort"`` and with ``painter="exact"`` (both without a
depth test), frames alternating; "order ms" is ``pyraster.painter.order`` alone (setup and the
ordering, exact mode), with the candidate pairs it tested (pairs sharing a bin with overlapping
boxes; all pairs would be n(n-1)/2), the occlusion edges, cycles and splits, and the fraction of
pixels equal to the z-buffer image for each mode.

``--big`` adds the row "big-4k": 1,000,000 small triangles (as small-tris) at 3840x2160,
pyraster only, 3 timed frames.

Extra outputs and anti-aliasing (the mesh scene; not with ``--quick`` unless ``--outputs``):
median ms per frame of the same draw writing colour only (the baseline), colour plus one
built-in output (``triangle_id``, ``depth_linear``, ``normal``, ``barycentric``), colour plus all
four, ``triangle_id`` alone, MSAA 4x (colour, resolved every frame) and SSAA 2x, each on its own
framebuffer holding just what it writes (clear included); beside them llvmpipe's single-sampled
frame and its MSAA 4x frame (multisampled renderbuffers, resolved by a blit before the read), all
timed alternating in one loop. Ratios are to pyraster's colour-only frame.

Compile-cost rows: the first diffuse image in a fresh ``python`` process with an empty
``PYRASTER_CACHE_DIR`` (generate + compile) and again with that folder (load from disk), and
the first draw of a second ``Program`` built from the same shader functions in this process
(must compile nothing: ``stats.compiled`` is False).

Run ``python -m pyraster.bench [--size 1024] [--repeat 15] [--mesh PATH] [--quick] [--big]
[--outputs] [--threads N] [--markdown]``. Without moderngl / EGL only the pyraster columns are filled.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

import numpy as np

CLEAR = (0.0, 0.0, 0.0, 0.0)  # transparent: coverage = alpha > 0 (every shader writes alpha 1)
LIGHT_DIR = tuple(np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]))

UNLIT_VS = """#version 330
uniform mat4 mvp;
in vec3 in_position;
in vec3 in_color;
out vec4 v_color;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_color = vec4(in_color, 1.0);
}
"""
UNLIT_FS = """#version 330
in vec4 v_color;
out vec4 f_color;
void main() { f_color = v_color; }
"""
DIFFUSE_VS = """#version 330
uniform mat4 mvp;
uniform mat3 normal_matrix;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_normal;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_normal = normal_matrix * in_normal;
}
"""
DIFFUSE_FS = """#version 330
uniform vec3 light_dir;
uniform vec3 color;
uniform float ambient;
in vec3 v_normal;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_normal);
    float lambert = max(dot(n, light_dir), 0.0);
    f_color = vec4(color * (ambient + lambert), 1.0);
}
"""

# Run in a fresh interpreter for the compile-cost rows; prints one JSON line.
_FRESH_SCRIPT = r"""
import json, time
t0 = time.perf_counter()
import numpy as np
import pyraster as pr
from pyraster import scene
from pyraster.shaders import diffuse
t1 = time.perf_counter()
v, f = scene.icosphere(3)
view, proj = scene.fit_camera(v)
fb = pr.Framebuffer(128, 128)
s = pr.draw(fb, diffuse.program, {"position": v, "normal": v}, f,
            {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view),
             "light_dir": (0.0, 0.0, 1.0), "color": (0.9, 0.75, 0.55), "ambient": 0.1}, cull="back")
t2 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "draw": t2 - t1, "compiled": s.compiled, "fragments": s.fragments}))
"""


# ----------------------------------------------------------------------------------------------
# Scene description shared by both renderers

@dataclass
class DrawSpec:
    """One draw call: pyraster inputs plus the GL attribute names for the same arrays.

    Attributes are rounded to float32 values (kept as float64 for pyraster) so that both
    renderers get exactly the same numbers.
    """
    attributes: dict[str, np.ndarray]  # pyraster name -> (n, c) float64 holding float32 values
    indices: Optional[np.ndarray]  # (m, 3) or None
    uniforms: dict[str, Any]
    gl_names: dict[str, str]  # pyraster attribute name -> GLSL attribute name

    def __post_init__(self) -> None:
        self.attributes = {k: np.asarray(a, np.float32).astype(np.float64)
                           for k, a in self.attributes.items()}


@dataclass
class SceneSpec:
    """Geometry, shaders and fixed-function state of one benchmark scene."""
    name: str
    triangles: int  # per frame, over all draw calls
    program: Any  # pyraster.Program
    glsl: tuple[str, str]
    draws: list[DrawSpec]
    cull: str = "none"
    depth_func: Optional[str] = "less"


@dataclass
class Row:
    """Results of one scene."""
    name: str
    triangles: int
    pr_ms: Optional[float] = None
    gl_ms: Optional[float] = None
    coverage: Optional[float] = None
    channels: Optional[float] = None
    pr_first_ms: Optional[float] = None  # warm-up draw, including kernel load / compile
    fragments: Optional[int] = None
    peak_mb: Optional[float] = None  # most memory one frame allocates beyond what existed before
    data_mb: Optional[float] = None  # framebuffer + attribute and index arrays
    error: Optional[str] = None
    notes: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------------------------
# Scenes

def small_tris(size: int, count: int, seed: int = 1, height: Optional[int] = None,
               name: str = "small-tris") -> SceneSpec:
    """``count`` random triangles within +-4 px of random centres, random depth, flat colours.

    ``size`` is the framebuffer width, ``height`` its height (default ``size``)."""
    from pyraster.shaders import unlit

    rng = np.random.default_rng(seed)
    centre = rng.uniform(-1.0, 1.0, (count, 1, 2))
    px = 2.0 / np.array([size, size if height is None else height], np.float64)
    offset = rng.uniform(-4.0, 4.0, (count, 3, 2)) * px  # px -> NDC
    xy = centre + offset
    z = rng.uniform(-0.9, 0.9, (count, 1, 1)) + rng.uniform(-0.05, 0.05, (count, 3, 1))
    pos = np.concatenate([xy, z], axis=2).reshape(-1, 3)
    col = np.repeat(rng.uniform(0.05, 1.0, (count, 1, 3)), 3, axis=1).reshape(-1, 3)
    d = DrawSpec({"position": pos, "color": col}, None, {"mvp": np.eye(4)},
                 {"position": "in_position", "color": "in_color"})
    return SceneSpec(name, count, unlit.program, (UNLIT_VS, UNLIT_FS), [d], "none", "less")


def fill_8x(copies: int = 8) -> SceneSpec:
    """A full-screen quad (2 triangles) drawn ``copies`` times, depth test off, one flat colour."""
    from pyraster.shaders import unlit

    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float64)
    col = np.tile([0.2, 0.6, 0.9], (4, 1)).astype(np.float64)
    idx = np.array([[0, 1, 2], [0, 2, 3]], np.int64)
    d = DrawSpec({"position": pos, "color": col}, idx, {"mvp": np.eye(4)},
                 {"position": "in_position", "color": "in_color"})
    return SceneSpec("fill-8x", 2 * copies, unlit.program, (UNLIT_VS, UNLIT_FS), [d] * copies,
                     "none", None)


def load_mesh(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(vertices scaled into [-1, 1]^3 around the bounding-box centre, faces, vertex normals)."""
    import trimesh

    mesh = trimesh.load(path, force="mesh")
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path}: no triangles found")
    v = np.asarray(mesh.vertices, np.float64)
    lo, hi = v.min(0), v.max(0)
    v = (v - (lo + hi) / 2.0) * (2.0 / max(float((hi - lo).max()), 1e-30))
    return v, np.asarray(mesh.faces, np.int64), np.asarray(mesh.vertex_normals, np.float64)


def mesh_scene(size: int, subdivisions: int, path: Optional[str] = None) -> SceneSpec:
    """A closed mesh with the built-in diffuse shader, back faces culled, framed by fit_camera."""
    from pyraster import scene
    from pyraster.shaders import diffuse

    if path is None:
        v, f = scene.icosphere(subdivisions)
        n = v.copy()
    else:
        v, f, n = load_mesh(path)
    view, proj = scene.fit_camera(v, aspect=1.0)
    uniforms = {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view),
                "light_dir": LIGHT_DIR, "color": (0.9, 0.75, 0.55), "ambient": 0.12}
    d = DrawSpec({"position": v, "normal": n}, f, uniforms,
                 {"position": "in_position", "normal": "in_normal"})
    return SceneSpec("mesh", int(f.shape[0]), diffuse.program, (DIFFUSE_VS, DIFFUSE_FS), [d],
                     "back", "less")


# ----------------------------------------------------------------------------------------------
# Renderers: a frame function per scene, returning the (H, W, 4) uint8 image, row 0 at the top

def pyraster_frame(spec: SceneSpec, fb: Any, program: Any = None) -> Callable[[], np.ndarray]:
    """Clear + draw(s) into ``fb``; returns ``fb.color``. Stats of the last frame in ``.stats``."""
    import pyraster as pr

    prog = spec.program if program is None else program

    def frame() -> np.ndarray:
        fb.clear(CLEAR, 1.0)
        frame.stats = [pr.draw(fb, prog, d.attributes, d.indices, d.uniforms, cull=spec.cull,
                               depth_func=spec.depth_func) for d in spec.draws]
        return fb.color

    frame.stats = []
    return frame


class GLBench:
    """llvmpipe side: one GLRenderer (context + offscreen framebuffer) shared by every scene."""

    def __init__(self, size: int) -> None:
        from pyraster import gl_reference

        self.size = size
        self.renderer = gl_reference.GLRenderer(size, size, depth=True)
        self.name: str = self.renderer.ctx.info["GL_RENDERER"]
        self.version: str = self.renderer.ctx.info["GL_VERSION"]
        self._out = np.empty((size, size, 4), np.uint8)
        self._handles: list = []

    def frame(self, spec: SceneSpec) -> Callable[[], np.ndarray]:
        """Upload the scene once (VBOs, VAO, uniforms); the returned function draws one frame."""
        import moderngl

        r = self.renderer
        prog = r.program(*spec.glsl)
        handles = {}
        for d in spec.draws:  # repeated draws of one DrawSpec share one VAO
            if id(d) not in handles:
                bufs = {d.gl_names[k]: np.asarray(a, np.float32) for k, a in d.attributes.items()}
                handles[id(d)] = r.prepare(prog, bufs, d.indices)
                self._handles.append(handles[id(d)])
        r.set_uniforms(prog, spec.draws[0].uniforms)  # one program: uniforms shared by the draws
        seq = [handles[id(d)] for d in spec.draws]
        ctx, fbo, out, s = r.ctx, r.fbo, self._out, self.size

        def frame() -> np.ndarray:
            with ctx:  # moderngl draws into whichever context is current
                fbo.use()
                ctx.disable(moderngl.BLEND)
                if spec.cull == "none":
                    ctx.disable(moderngl.CULL_FACE)
                else:
                    ctx.enable(moderngl.CULL_FACE)
                    ctx.cull_face = spec.cull
                ctx.front_face = "ccw"
                fbo.depth_mask = True
                fbo.clear(*CLEAR, depth=1.0)
                if spec.depth_func is None:
                    ctx.disable(moderngl.DEPTH_TEST)
                else:
                    ctx.enable(moderngl.DEPTH_TEST)
                    ctx.depth_func = {"less": "<", "lequal": "<="}[spec.depth_func]
                for h in seq:
                    h.vao.render(moderngl.TRIANGLES, vertices=h.vertices)
                fbo.read_into(out, viewport=(0, 0, s, s), components=4, alignment=1)
                return out[::-1]  # a view: row 0 at the top

        return frame

    def release(self) -> None:
        """Free buffers and the context."""
        for h in self._handles:
            h.release()
        self.renderer.release()


def _painter_frame(fb, program, d, images: dict, mode: Optional[str]) -> Callable[[], None]:
    """One frame of the painter table: z-buffer (mode None) or painter ``mode``, keeping its image."""
    import pyraster as pr

    def run() -> None:
        fb.clear(CLEAR, 1.0)
        pr.draw(fb, program, d.attributes, d.indices, d.uniforms,
                depth_func="less" if mode is None else None, painter=mode)
        images[mode] = fb.color.copy()
    return run


def painter_rows(size: int, counts: Sequence[int], repeat: int) -> list[list[str]]:
    """The painter table: z-buffer against painter "sort" and "exact" as the triangle count grows."""
    import pyraster as pr

    out = []
    for n in counts:
        spec = small_tris(size, n, seed=2)
        d = spec.draws[0]
        fb = pr.Framebuffer(size, size)
        images: dict[str, np.ndarray] = {}
        frames = [_painter_frame(fb, spec.program, d, images, mode) for mode in (None, "sort", "exact")]
        for f in frames:
            f()  # warm-up: compile or load the kernels
        times = time_frames(frames, repeat)
        pos_clip = np.c_[d.attributes["position"], np.ones(len(d.attributes["position"]))]
        otimes = []
        for _ in range(max(3, repeat // 3)):
            t = time.perf_counter()
            o = pr.painter.order(pos_clip, d.indices, size, size)
            otimes.append(time.perf_counter() - t)
        ms = [statistics.median(t) * 1e3 for t in times]
        same = {m: float(np.mean(np.all(images[m] == images[None], axis=2))) for m in ("sort", "exact")}
        out.append([str(n), _f(ms[0]), _f(ms[1]), _f(ms[2]), _f(ms[2] / ms[0], 2),
                    _f(statistics.median(otimes) * 1e3), f"{o.pairs} ({o.pairs / n:.1f}/tri)",
                    str(o.edges), str(len(o.cycles)), str(o.splits), str(o.bin_size),
                    _pct(same["sort"]), _pct(same["exact"])])
        print(f"  done painter {n}", file=sys.stderr, flush=True)
    return out


def gl_msaa_frame(spec: SceneSpec, r: Any) -> Callable[[], np.ndarray]:
    """llvmpipe frame of a one-draw scene on the multisampled renderer ``r``: clear, draw, resolve
    (blit into the single-sampled framebuffer), read. ``.release()`` frees its buffers."""
    import moderngl

    prog = r.program(*spec.glsl)
    d = spec.draws[0]
    h = r.prepare(prog, {d.gl_names[k]: np.asarray(a, np.float32) for k, a in d.attributes.items()},
                  d.indices)
    r.set_uniforms(prog, d.uniforms)
    size = r.width
    out = np.empty((size, size, 4), np.uint8)

    def frame() -> np.ndarray:
        with r.ctx:
            r.fbo.use()
            r.ctx.disable(moderngl.BLEND)
            if spec.cull == "none":
                r.ctx.disable(moderngl.CULL_FACE)
            else:
                r.ctx.enable(moderngl.CULL_FACE)
                r.ctx.cull_face = spec.cull
            r.ctx.front_face = "ccw"
            r.fbo.depth_mask = True
            r.fbo.clear(*CLEAR, depth=1.0)
            if spec.depth_func is None:
                r.ctx.disable(moderngl.DEPTH_TEST)
            else:
                r.ctx.enable(moderngl.DEPTH_TEST)
                r.ctx.depth_func = {"less": "<", "lequal": "<="}[spec.depth_func]
            h.vao.render(moderngl.TRIANGLES, vertices=h.vertices)
            r.ctx.copy_framebuffer(r.resolve_fbo, r.fbo)  # the MSAA resolve
            r.resolve_fbo.read_into(out, viewport=(0, 0, size, size), components=4, alignment=1)
            return out[::-1]

    frame.release = h.release
    return frame


def gl_unavailable_reason() -> Optional[str]:
    """None if llvmpipe can be used, else why not."""
    try:
        from pyraster import gl_reference
    except Exception as e:  # noqa: BLE001 - any import problem means "no reference"
        return f"pyraster.gl_reference failed to import: {e}"
    try:
        import moderngl  # noqa: F401
    except ImportError:
        return "moderngl is not installed (pip install moderngl)"
    if not gl_reference.available():
        return "no headless EGL context could be created"
    return None


# ----------------------------------------------------------------------------------------------
# Measurement

def agreement(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(fraction of pixels with the same coverage, fraction of channels within 2/255)."""
    cov = float(np.mean((a[..., 3] > 0) == (b[..., 3] > 0)))
    close = float(np.mean(np.abs(a.astype(np.int16) - b.astype(np.int16)) <= 2))
    return cov, close


def time_frames(frames: Sequence[Callable[[], Any]], repeat: int) -> list[list[float]]:
    """Run the frame functions in turn, ``repeat`` rounds (order rotating); seconds per call."""
    times: list[list[float]] = [[] for _ in frames]
    k = len(frames)
    for i in range(repeat):
        for j in range(k):
            which = (i + j) % k
            t = time.perf_counter()
            frames[which]()
            times[which].append(time.perf_counter() - t)
    return times


def frame_peak_bytes(frame: Callable[[], Any]) -> int:
    """Most bytes ``frame()`` holds at once beyond what was allocated before it (tracemalloc)."""
    tracemalloc.start()
    try:
        frame()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def data_bytes(spec: SceneSpec, fb: Any) -> int:
    """Framebuffer colour + depth, and every attribute and index array the scene draws."""
    arrays = {id(a): a for d in spec.draws for a in [*d.attributes.values(), d.indices] if a is not None}
    depth = 0 if fb.depth is None else fb.depth.nbytes
    return fb.color.nbytes + depth + sum(a.nbytes for a in arrays.values())


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MiB (Linux reports KiB, macOS bytes)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 2 ** 20 if sys.platform == "darwin" else r / 2 ** 10


def bench_scene(spec: SceneSpec, size: int, repeat: int, gl: Optional[GLBench],
                height: Optional[int] = None) -> Row:
    """Warm up, time alternating frames, compare the images, then measure one frame's memory."""
    import pyraster as pr

    row = Row(spec.name, spec.triangles)
    frames: list[Callable[[], np.ndarray]] = []
    try:
        fb = pr.Framebuffer(size, size if height is None else height, depth="depth24")  # as GL's
        prf = pyraster_frame(spec, fb)
        t = time.perf_counter()
        pr_img = prf().copy()
        row.pr_first_ms = (time.perf_counter() - t) * 1e3
        if any(s.compiled for s in prf.stats):
            row.notes.append("compiled on first draw")
        prf()
        row.fragments = sum(s.fragments for s in prf.stats)
        frames.append(prf)
    except Exception as e:  # noqa: BLE001 - report and go on with the other scenes
        row.error = f"pyraster: {type(e).__name__}: {e}"
        return row
    if gl is not None:
        try:
            glf = gl.frame(spec)
            gl_img = glf().copy()
            glf()
            frames.append(glf)
            row.coverage, row.channels = agreement(pr_img, gl_img)
        except Exception as e:  # noqa: BLE001
            row.notes.append(f"llvmpipe failed: {type(e).__name__}: {e}")
    times = time_frames(frames, repeat)
    row.pr_ms = statistics.median(times[0]) * 1e3
    if len(times) > 1:
        row.gl_ms = statistics.median(times[1]) * 1e3
    row.peak_mb = frame_peak_bytes(prf) / 2 ** 20  # untimed: tracing slows allocations
    row.data_mb = data_bytes(spec, fb) / 2 ** 20
    return row


# (label, framebuffer keyword arguments, draw outputs); None: the default colour-only draw
OUTPUT_VARIANTS = [
    ("colour only", {}, None),
    ("+ triangle_id", {"attachments": ("triangle_id",)}, ("color", "triangle_id")),
    ("+ depth_linear", {"attachments": ("depth_linear",)}, ("color", "depth_linear")),
    ("+ normal", {"attachments": ("normal",)}, ("color", "normal")),
    ("+ barycentric", {"attachments": ("barycentric",)}, ("color", "barycentric")),
    ("+ all four", {"attachments": ("triangle_id", "depth_linear", "normal", "barycentric")},
     ("color", "triangle_id", "depth_linear", "normal", "barycentric")),
    ("triangle_id alone", {"attachments": ("triangle_id",)}, ("triangle_id",)),
    ("MSAA 4x colour", {"samples": 4}, None),
    ("SSAA 2x colour", {"supersample": 2}, None),
]


def bench_outputs(spec: SceneSpec, size: int, repeat: int, gl: Optional[GLBench]) -> list[list[str]]:
    """Rows of the extra-outputs table for ``spec`` (one draw): see the module docstring."""
    import pyraster as pr
    from pyraster import gl_reference, scene

    d = spec.draws[0]
    _, proj = scene.fit_camera(d.attributes["position"], aspect=1.0)
    labels, frames, firsts = [], [], []
    for label, fbkw, outputs in OUTPUT_VARIANTS:
        fb = pr.Framebuffer(size, size, depth="depth24", **fbkw)
        extra = {} if outputs is None else {"outputs": outputs, "projection": proj}

        def frame(fb=fb, extra=extra) -> np.ndarray:
            fb.clear(CLEAR, 1.0)
            pr.draw(fb, spec.program, d.attributes, d.indices, d.uniforms, cull=spec.cull,
                    depth_func=spec.depth_func, **extra)
            return fb.color

        t = time.perf_counter()
        frame()
        firsts.append((time.perf_counter() - t) * 1e3)
        labels.append(label)
        frames.append(frame)
    if gl is not None:
        frames.append(gl.frame(spec))
        labels.append("llvmpipe, single-sampled")
        ms = gl_reference.GLRenderer(size, size, depth=True, samples=4)
        gl_msaa = gl_msaa_frame(spec, ms)

        frames.append(gl_msaa)
        labels.append("llvmpipe, MSAA 4x")
        for f in frames[-2:]:
            f()
    times = time_frames(frames, repeat)
    msaa_note = ""
    if gl is not None:  # how close the two MSAA images are
        i = labels.index("MSAA 4x colour")
        _, close = agreement(frames[i]().copy(), frames[-1]().copy())
        msaa_note = f"vs llvmpipe MSAA: {_pct(close)} of channels within 2/255"
    med = [statistics.median(t) * 1e3 for t in times]
    base = med[0]
    rows = []
    for i, label in enumerate(labels):
        pr_side = i < len(OUTPUT_VARIANTS)
        rows.append([label, _f(med[i]), _f(med[i] / base, 2), _f(firsts[i], 1) if pr_side else "-",
                     msaa_note if label == "MSAA 4x colour" else ""])
    if gl is not None:
        gl_msaa.release()
        ms.release()
    return rows


def second_program(spec: SceneSpec, size: int) -> tuple[Optional[float], Optional[bool], Optional[str]]:
    """First draw of a new Program from ``spec.program``'s shader functions: (ms, compiled, error)."""
    import pyraster as pr

    try:
        p = pr.Program(spec.program.vertex_shader, spec.program.fragment_shader,
                       interpolation=spec.program.interpolation)
        f = pyraster_frame(spec, pr.Framebuffer(size, size, depth="depth24"), p)
        t = time.perf_counter()
        f()
        ms = (time.perf_counter() - t) * 1e3
        return ms, any(s.compiled for s in f.stats), None
    except Exception as e:  # noqa: BLE001
        return None, None, f"{type(e).__name__}: {e}"


def fresh_process(cache: str, threads: Optional[int]) -> dict[str, Any]:
    """Run the first-image script in a new interpreter with ``PYRASTER_CACHE_DIR=cache``."""
    env = dict(os.environ, PYRASTER_CACHE_DIR=cache)
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    t = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _FRESH_SCRIPT], env=env, capture_output=True,
                       text=True, timeout=600)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        tail = (p.stderr or p.stdout).strip().splitlines()[-1:] or ["?"]
        return {"error": f"exit {p.returncode}: {tail[0]}", "wall": wall}
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["wall"] = wall
    return out


# ----------------------------------------------------------------------------------------------
# Report

def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo, else platform.processor()."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def table(header: list[str], rows: list[list[str]], markdown: bool) -> str:
    """A plain (aligned) or Markdown table."""
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    w = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    fmt = lambda r: "  ".join(c.rjust(w[i]) if i else c.ljust(w[i]) for i, c in enumerate(r))  # noqa: E731
    return "\n".join([fmt(header), "  ".join("-" * x for x in w)] + [fmt(r) for r in rows])


def _f(x: Optional[float], nd: int = 2) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def _pct(x: Optional[float]) -> str:
    return "-" if x is None else f"{100 * x:.3f}%"


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m pyraster.bench", description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=None, help="framebuffer width = height (default 1024)")
    ap.add_argument("--repeat", type=int, default=None, help="timed frames per renderer (default 15)")
    ap.add_argument("--mesh", default=None, help="mesh file for the 'mesh' scene (read with trimesh)")
    ap.add_argument("--quick", action="store_true",
                    help="256x256, 10k small triangles, icosphere(4), repeat 3 (smoke test)")
    ap.add_argument("--big", action="store_true",
                    help="add a 3840x2160 row with 1,000,000 small triangles (pyraster only)")
    ap.add_argument("--outputs", action="store_true",
                    help="run the extra-outputs / anti-aliasing table also with --quick")
    ap.add_argument("--threads", type=int, default=None,
                    help="numba threads (also LP_NUM_THREADS for llvmpipe unless already set)")
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    return ap


def _print_header(size: int, repeat: int, gl: Optional[GLBench], reason: Optional[str],
                  argv: Optional[list[str]]) -> None:
    import numba

    cmd = "python -m pyraster.bench" + ("" if argv is None and len(sys.argv) < 2 else
                                        " " + shlex.join(sys.argv[1:] if argv is None else argv))
    gl_text = (f"{gl.name}; {gl.version}; LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'default')}"
               if gl else f"llvmpipe UNAVAILABLE ({reason}): pyraster rows only")
    print(f"# pyraster bench, {size}x{size}, median of {repeat} frames "
          f"(frame = clear + draw + colour in numpy)")
    print(f"# machine: {cpu_model()}, {os.cpu_count()} logical CPUs, {platform.system()} "
          f"{platform.release()}, Python {platform.python_version()}")
    print(f"# numba {numba.__version__}, {numba.get_num_threads()} threads; GL: {gl_text}")
    print(f"# command: {cmd}")
    print()


def _scene_rows(args, size: int, repeat: int, gl: Optional[GLBench]) -> tuple[list[Row], Optional[SceneSpec]]:
    """The main table's rows (pyraster against llvmpipe), and the mesh scene for later tables."""
    ntris = 10_000 if args.quick else 100_000
    subdiv = 4 if args.quick else 6
    specs: list[Callable[[], SceneSpec]] = [
        lambda: small_tris(size, ntris), fill_8x, lambda: mesh_scene(size, subdiv, args.mesh)]
    rows: list[Row] = []
    mesh_spec: Optional[SceneSpec] = None
    for make in specs:
        try:
            spec = make()
        except Exception as e:  # noqa: BLE001
            name = "mesh" if make is specs[-1] else "?"
            rows.append(Row(name, 0, error=f"setup: {type(e).__name__}: {e}"))
            continue
        if spec.name == "mesh":
            mesh_spec = spec
        rows.append(bench_scene(spec, size, repeat, gl))
        print(f"  done {spec.name}", file=sys.stderr, flush=True)
    if args.big:
        rows.append(bench_scene(small_tris(3840, 1_000_000, height=2160, name="big-4k"), 3840,
                                args.repeat or 3, None, height=2160))
        rows[-1].notes.append("3840x2160, pyraster only")
        print("  done big-4k", file=sys.stderr, flush=True)
    return rows, mesh_spec


def _scene_table(rows: list[Row], markdown: bool) -> str:
    header = ["scene", "triangles", "pyraster ms", "llvmpipe ms", "ratio pr/gl", "coverage agree",
              "channels <=2/255", "pr first draw ms", "frame peak MiB", "fb+geom MiB", "notes"]
    body = []
    for r in rows:
        ratio = r.pr_ms / r.gl_ms if r.pr_ms and r.gl_ms else None
        notes = "; ".join(([r.error] if r.error else []) + r.notes +
                          ([f"{r.fragments} fragments"] if r.fragments is not None else []))
        body.append([r.name, str(r.triangles), _f(r.pr_ms), _f(r.gl_ms), _f(ratio, 3),
                     _pct(r.coverage), _pct(r.channels), _f(r.pr_first_ms, 1), _f(r.peak_mb, 1),
                     _f(r.data_mb, 1), notes])
    return table(header, body, markdown)


def _compile_table(mesh_spec: Optional[SceneSpec], size: int, threads: Optional[int], markdown: bool) -> str:
    crow = []
    with tempfile.TemporaryDirectory(prefix="pyraster-bench-cache-") as cache:
        for label in ("cold (empty PYRASTER_CACHE_DIR)", "warm (same cache dir)"):
            res = fresh_process(cache, threads)
            if "error" in res:
                crow.append([f"fresh process, {label}", "-", "-", _f(res["wall"] * 1e3, 0), res["error"]])
            else:
                crow.append([f"fresh process, {label}", _f(res["import"] * 1e3, 0),
                             _f(res["draw"] * 1e3, 0), _f(res["wall"] * 1e3, 0),
                             f"compiled={res['compiled']}"])
    if mesh_spec is not None:
        ms, compiled, err = second_program(mesh_spec, size)
        crow.append(["second Program, same shaders, same process", "-", _f(ms, 1), "-",
                     err or f"compiled={compiled} (must be False); mesh scene frame"])
    return table(["compile cost (diffuse)", "import ms", "first draw ms", "process wall ms", "notes"],
                 crow, markdown)


def main(argv: Optional[list[str]] = None) -> int:
    """Parse arguments, run every scene and the compile-cost rows, print the tables."""
    args = _parser().parse_args(argv)
    size = args.size or (256 if args.quick else 1024)
    repeat = args.repeat or (3 if args.quick else 15)
    if args.threads:
        os.environ.setdefault("LP_NUM_THREADS", str(args.threads))  # before any GL context
        import numba

        numba.set_num_threads(args.threads)
    reason = gl_unavailable_reason()
    gl = GLBench(size) if reason is None else None
    _print_header(size, repeat, gl, reason, argv)

    rows, mesh_spec = _scene_rows(args, size, repeat, gl)
    print(_scene_table(rows, args.markdown))
    print(f"# peak resident memory of this process (ru_maxrss): {peak_rss_mb():.0f} MiB")
    print()
    counts = (1_000, 10_000) if args.quick else (1_000, 10_000, 100_000)
    print(table(["painter: small-tris", "z-buffer ms", "sort ms", "exact ms", "exact / z-buffer",
                 "order ms", "candidate pairs", "edges", "cycles", "splits", "bin px",
                 "sort = z-buffer", "exact = z-buffer"],
                painter_rows(size, counts, repeat), args.markdown))
    print()
    failed_outputs = False
    if mesh_spec is not None and (args.outputs or not args.quick):
        try:
            head = ["mesh scene, one draw", "ms", "ratio to colour only", "first draw ms", "notes"]
            print(table(head, bench_outputs(mesh_spec, size, repeat, gl), args.markdown))
        except Exception as e:  # noqa: BLE001 - report and go on
            print(f"# extra outputs table failed: {type(e).__name__}: {e}")
            failed_outputs = True
        print()
    print(_compile_table(mesh_spec, size, args.threads, args.markdown))
    if gl is not None:
        gl.release()
    failed = any(r.error for r in rows) or failed_outputs
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
