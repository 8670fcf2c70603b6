"""Benchmark: pyraster against Mesa llvmpipe (OpenGL through moderngl + EGL), in one process.

What is measured
----------------
For each scene, one *frame* = clear colour + depth, the scene's draw call(s), and the colour
image available in numpy (pyraster: ``fb.color`` already is; llvmpipe: ``glReadPixels`` into a
preallocated numpy array, seen row 0 at the top through a flipped view, no copy; multisampled
scenes resolve first, a blit on llvmpipe's side). Geometry and textures are prepared once,
outside the timed loop, for both renderers (numpy arrays and ``pyraster.Texture``; VBOs, VAO and
GL textures holding the same texels). After a warm-up (pyraster's first draw generates/loads and
compiles its kernels; llvmpipe's first draw compiles its shaders), ``--repeat`` frames are timed
for each renderer, alternating the two frame by frame so both see the same machine noise; the
table gives the median ms per frame and the ratio pyraster / llvmpipe (< 1: pyraster faster).

Scenes (1024x1024 by default; the GLSL beside each computes what the pyraster shaders compute)
    small-tris      100,000 random triangles a few pixels wide (vertices within +-4 px of a random
                    centre), random clip-space depth, w = 1; depth test less; unlit flat colour.
    mesh            a closed ~80k-triangle mesh (icosphere(6), or ``--mesh PATH``), per-fragment
                    Lambert (``pyraster.shaders.diffuse``), depth test less, back faces culled.
    small-scene     a terrain of 3,200 triangles at half the width and 3/8 of the size (512x384),
                    the camera low over it so that the triangles under it cross the near plane
                    (clipped), diffuse, back faces culled: the fixed cost of a draw call.
    fill-8x         one full-screen quad (2 triangles) drawn by 8 draw calls in one frame, depth
                    test off, flat colour: fill rate with nothing but the colour store.
    overdraw-8x     8 full-screen quads with per-vertex colours in one draw, back to front, depth
                    test less: every fragment passes the test, is shaded and written (8 per pixel).
    large-tris      random triangles of 50-400 px (a vertex 25-200 px from a random centre), per-
                    vertex colours and depths, depth test less, as many as give a depth complexity
                    of 4 (the sum of their areas is 4 frames): about 2 of 4 fragments pass.
    plane-bilinear  a ground plane filling the frame, seen from 1 unit above at a grazing angle
                    (the top rows 3 degrees below the horizon), a 1024x1024 RGBA8 texture repeated
                    every 4 units, bilinear, no mipmaps (GLSL ``texture`` on a LINEAR texture).
    plane-trilinear the same with the mip chain: ``pyraster.shaders.textured`` (level of detail
                    from exact per-pixel derivatives) against ``texture`` with
                    LINEAR_MIPMAP_LINEAR, whose level of detail llvmpipe computes per 2x2 quad: the
                    levels differ where the derivatives change fast, so do some colours.
    textured-mesh   spot (Keenan Crane's cow, 5,856 triangles, its 1024x1024 texture; from
                    ``--meshes DIR``, by default ../shared/data/meshes beside the repository) or,
                    without it, a textured uv-sphere of 16,128 triangles: the texture trilinear
                    times Lambert lighting, depth test, back faces culled.
    mesh-msaa4x     the mesh scene on 4x multisampled framebuffers (llvmpipe: multisampled
                    renderbuffers resolved by a blit before the read).
    lines           100,000 random segments 5-100 px long, width 1, depth tested.
    instancing      10,000 copies of an 80-triangle icosphere on a jittered 3D grid, each moved,
                    scaled and coloured by per-instance attributes (``pr.per_instance``), diffuse,
                    depth test, back faces culled: ``draw(..., instances=10000)`` against
                    glDrawElementsInstanced.
    instancing-merged  the same 800,000 triangles as one merged mesh built in numpy (the
                    attributes repeated per vertex), non-instanced on both sides: what instancing
                    must cost no more than.

Pixel agreement per scene: the fraction of pixels whose coverage (alpha > 0 over a transparent
clear) is the same in both images, and the fraction of colour channels within 2/255.

Per pixel (the second table): ms per frame over the fragments written (``DrawStats.fragments``,
summed over the frame's draws; one per pixel that passed, samples not counted), for both
renderers, and a floor measured in the same run: the least time numpy (one thread,
``ndarray.fill``, a plain vectorized store) takes to write the bytes such a frame writes at the
least, the clear (colour, and depth where tested) of every pixel and sample plus one colour and
one depth value per fragment and sample, into arrays the size of the frame's. "x floor" is how
far each renderer is from that limit. Under MSAA every fragment is counted with all its samples,
which overstates the stores of pixels on triangle edges.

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
frame and its MSAA 4x frame, all timed alternating in one loop. Ratios are to pyraster's
colour-only frame.

Compile-cost rows: the first diffuse image in a fresh ``python`` process with an empty
``PYRASTER_CACHE_DIR`` (generate + compile) and again with that folder (load from disk), and
the first draw of a second ``Program`` built from the same shader functions in this process
(must compile nothing: ``stats.compiled`` is False).

Threads: ``--threads N`` sets Numba's threads and ``LP_NUM_THREADS`` (llvmpipe reads it when its
first context is made, so it is set before). ``--scaling [1,2]`` runs the scene tables once per
thread count, each in a child process (``--main-only --json``), and prints them, the speed-up of
every row from the first count to the last for both renderers, and the goals of issue 13 each row
misses (ratio at most 0.8; speed-up at least 1.8 where a row takes over 5 ms on one thread).
Every run measures the machine's *parallel headroom* before and after its scene rows (how much
faster copies of a compute loop run on N >= 2 threads at once than one after the other: N when
the cores are free, 1 when other work holds them): a speed-up can be no better than that.

Run ``python -m pyraster.bench [--size 1024] [--repeat 15] [--mesh PATH] [--meshes DIR]
[--rows a,b] [--quick] [--big] [--outputs] [--threads N] [--scaling [1,2]] [--main-only]
[--precision float64] [--json PATH] [--markdown]``. Without moderngl / EGL only the pyraster
columns are filled. The scenes' programs are float32, the default (``Program``'s
``precision``: interpolation and depth in llvmpipe's precision); ``--precision float64`` draws
the scene table's scenes with their programs' float64 twins (the GLSL side is unchanged).
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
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
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

import pyraster as pr

CLEAR = (0.0, 0.0, 0.0, 0.0)  # transparent: coverage = alpha > 0 (every shader writes alpha 1)
LIGHT_DIR = tuple(np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]))
SHARED_MESHES = Path(__file__).resolve().parents[3] / "shared" / "data" / "meshes"  # beside the repository
SPOT = ("spot_triangulated.obj", "spot_texture.png")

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
# GLSL reserves the name ``texture`` (a function): the sampler is ``u_texture`` on the GL side.
TEXTURE_VS = """#version 330
uniform mat4 mvp;
in vec3 in_position;
in vec2 in_uv;
out vec2 v_uv;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_uv = in_uv;
}
"""
TEXTURE_FS = """#version 330
uniform sampler2D u_texture;
in vec2 v_uv;
out vec4 f_color;
void main() { f_color = texture(u_texture, v_uv); }
"""
TEXTURED_DIFFUSE_VS = """#version 330
uniform mat4 mvp;
uniform mat3 normal_matrix;
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
out vec3 v_normal;
out vec2 v_uv;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_normal = normal_matrix * in_normal;
    v_uv = in_uv;
}
"""
TEXTURED_DIFFUSE_FS = """#version 330
uniform vec3 light_dir;
uniform float ambient;
uniform sampler2D u_texture;
in vec3 v_normal;
in vec2 v_uv;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_normal);
    float lambert = max(dot(n, light_dir), 0.0);
    f_color = vec4(texture(u_texture, v_uv).rgb * (ambient + lambert), 1.0);
}
"""
GL_UNIFORM_NAMES = {"texture": "u_texture"}
# The instancing rows: each copy of the mesh moved, scaled and coloured by its instance's
# attributes (per instance in "instancing", repeated per vertex in "instancing-merged").
INSTANCED_VS = """#version 330
uniform mat4 mvp;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_offset;
in float in_scale;
in vec3 in_color;
out vec3 v_normal;
out vec3 v_color;
void main() {
    gl_Position = mvp * vec4(in_position * in_scale + in_offset, 1.0);
    v_normal = in_normal;
    v_color = in_color;
}
"""
INSTANCED_FS = """#version 330
uniform vec3 light_dir;
uniform float ambient;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_normal);
    f_color = vec4(v_color * (ambient + max(dot(n, light_dir), 0.0)), 1.0);
}
"""


# Shaders of the textured rows that pyraster.shaders does not have; the GLSL above is the same.
@pr.fragment
def fs_texture(v, u):
    return pr.texture(u.texture, v[0])  # base level with the texture's filter, as GLSL's texture()


@pr.vertex
def vs_textured_diffuse(a, u):
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))  # in clip coordinates
    n_eye = pr.mul(u.normal_matrix, a.normal)  # in eye coordinates; normalized per fragment
    return pos_clip, (n_eye, a.uv)


@pr.fragment
def fs_textured_diffuse(v, u, frag, dv):
    n = pr.normalize(v[0])
    lambert = max(pr.dot(n, u.light_dir), 0.0)
    texel = pr.texture_grad(u.texture, v[1], dv[0][1], dv[1][1])  # trilinear with a mip chain
    c = pr.mul(pr.vec3(texel), u.ambient + lambert)
    return (c[0], c[1], c[2], 1.0)


@pr.vertex
def vs_instanced(a, u):
    return u.mvp @ pr.vec4(a.position * a.scale + a.offset, 1.0), pr.varyings(n=a.normal, c=a.color)


@pr.fragment
def fs_instanced(v, u):
    n = pr.normalize(v.n)
    return pr.vec4(v.c * (u.ambient + max(pr.dot(n, u.light_dir), 0.0)), 1.0)


INSTANCED = pr.Program(vs_instanced, fs_instanced)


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
    renderers get exactly the same numbers. Uniforms may hold a ``pyraster.Texture``: llvmpipe
    gets the same texels (``gl_reference.GLRenderer.texture``).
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
    width: Optional[int] = None  # None: the benchmark's --size
    height: Optional[int] = None  # None: the width
    samples: int = 1  # 4: MSAA 4x on both sides
    notes: list[str] = field(default_factory=list)  # shown beside the row
    primitive: str = "triangles"  # GL's mode, the same on both sides
    line_width: float = 1.0  # for the line modes
    instances: Optional[int] = None  # glDraw*Instanced's count; None: not instanced
    per_instance: tuple = ()  # the attributes with one row per instance

    def size(self, default: int) -> tuple[int, int]:
        """(width, height) of this scene's framebuffers."""
        w = self.width or default
        return w, self.height or w


@dataclass
class Row:
    """Results of one scene."""
    name: str
    triangles: int
    width: int = 0
    height: int = 0
    samples: int = 1
    pr_ms: Optional[float] = None
    gl_ms: Optional[float] = None
    coverage: Optional[float] = None
    channels: Optional[float] = None
    pr_first_ms: Optional[float] = None  # warm-up draw, including kernel load / compile
    fragments: Optional[int] = None
    covered: Optional[int] = None  # pixels pyraster's image covers (alpha > 0)
    floor_ms: Optional[float] = None  # numpy storing the frame's least bytes (see the docstring)
    peak_mb: Optional[float] = None  # most memory one frame allocates beyond what existed before
    data_mb: Optional[float] = None  # framebuffer + attribute and index arrays
    error: Optional[str] = None
    notes: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------------------------
# Scenes

def _unlit_draw(pos_ndc: np.ndarray, colors: np.ndarray, indices: Optional[np.ndarray] = None) -> DrawSpec:
    return DrawSpec({"position": pos_ndc, "color": colors}, indices, {"mvp": np.eye(4)},
                    {"position": "in_position", "color": "in_color"})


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
    spec = SceneSpec(name, count, unlit.program, (UNLIT_VS, UNLIT_FS), [_unlit_draw(pos, col)], "none",
                     "less")
    if height is not None:
        spec.width, spec.height = size, height
    return spec


QUAD = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float64)  # full screen, in NDC
QUAD_INDICES = np.array([[0, 1, 2], [0, 2, 3]], np.int64)


def fill_8x(copies: int = 8) -> SceneSpec:
    """A full-screen quad (2 triangles) drawn ``copies`` times, depth test off, one flat colour."""
    from pyraster.shaders import unlit

    pos = np.c_[QUAD, np.zeros(4)]
    col = np.tile([0.2, 0.6, 0.9], (4, 1)).astype(np.float64)
    d = _unlit_draw(pos, col, QUAD_INDICES)
    return SceneSpec("fill-8x", 2 * copies, unlit.program, (UNLIT_VS, UNLIT_FS), [d] * copies,
                     "none", None)


def overdraw(layers: int = 8, seed: int = 4) -> SceneSpec:
    """The row "overdraw-Nx": full-screen quads drawn back to front, every fragment written.

    Parameters
    ----------
    layers : int
        Quads, in one draw, each nearer than the last (z_ndc from 0.7 down to -0.7) and with
        random per-vertex colours; depth test less, so every fragment passes, is shaded and
        written: ``layers`` fragments per pixel.
    seed : int
        For the colours.

    Returns
    -------
    SceneSpec
    """
    from pyraster.shaders import unlit

    rng = np.random.default_rng(seed)
    z = np.linspace(0.7, -0.7, layers)
    pos = np.concatenate([np.c_[QUAD, np.full(4, zk)] for zk in z])
    col = rng.uniform(0.05, 0.95, (4 * layers, 3))
    idx = np.concatenate([QUAD_INDICES + 4 * k for k in range(layers)])
    spec = SceneSpec(f"overdraw-{layers}x", 2 * layers, unlit.program, (UNLIT_VS, UNLIT_FS),
                     [_unlit_draw(pos, col, idx)], "none", "less")
    spec.notes.append("one draw, back to front")
    return spec


def large_tris(size: int, complexity: float = 4.0, seed: int = 3) -> SceneSpec:
    """The row "large-tris": random triangles of 50-400 px drawn over each other.

    Each vertex lies 25-200 px (at 1024 wide; scaled with ``size``) from a random centre, clamped
    into the frame, so the sum of the areas is known exactly; there are as many triangles as make
    it ``complexity`` frames. Per-vertex colours and depths (so they cross), depth test less.

    Parameters
    ----------
    size : int
        Framebuffer width = height.
    complexity : float
        Depth complexity: the sum of the triangles' areas over the frame's.
    seed : int

    Returns
    -------
    SceneSpec
    """
    from pyraster.shaders import unlit

    rng = np.random.default_rng(seed)
    s = size / 1024.0
    n = 4 * int(complexity * 1024 ** 2 / 7000) + 16  # enough candidates (mean area about 7000 px^2)
    centre = rng.uniform(0.0, size, (n, 1, 2))
    ang = rng.uniform(0.0, 2.0 * np.pi, (n, 3))
    rad = rng.uniform(25.0 * s, 200.0 * s, (n, 3))
    p = np.clip(centre + rad[..., None] * np.stack([np.cos(ang), np.sin(ang)], -1), 0.0, size)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    count = int(np.searchsorted(np.cumsum(area), complexity * size * size)) + 1
    p = p[:count]
    ndc = np.stack([2.0 * p[..., 0] / size - 1.0, 1.0 - 2.0 * p[..., 1] / size], -1)
    z = rng.uniform(-0.9, 0.9, (count, 3, 1))
    pos = np.concatenate([ndc, z], -1).reshape(-1, 3)
    col = rng.uniform(0.05, 0.95, (3 * count, 3))
    spec = SceneSpec("large-tris", count, unlit.program, (UNLIT_VS, UNLIT_FS), [_unlit_draw(pos, col)],
                     "none", "less")
    spec.notes.append(f"depth complexity {complexity:g}")
    return spec


def bench_image(n: int = 1024, seed: int = 5) -> np.ndarray:
    """The textured rows' image: structure at every scale (smooth colour waves, 16x16 checker
    cells, per-texel noise), opaque, so filtering differences show.

    Returns
    -------
    (n, n, 4) uint8
    """
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n] / n
    checker = ((np.floor(x * 16) + np.floor(y * 16)) % 2)[..., None]
    waves = np.stack([0.5 + 0.5 * np.sin(2 * np.pi * 3 * x), 0.5 + 0.5 * np.cos(2 * np.pi * 2 * y),
                      0.5 + 0.5 * np.sin(2 * np.pi * (x + y))], -1)
    rgb = 0.25 + 0.5 * (0.6 * waves + 0.4 * checker) + rng.uniform(-0.06, 0.06, (n, n, 3))
    img = np.empty((n, n, 4), np.uint8)
    img[..., :3] = np.rint(np.clip(rgb, 0.0, 1.0) * 255.0)
    img[..., 3] = 255
    return img


def ground_plane(size: int, mipmap: bool, image: Optional[np.ndarray] = None) -> SceneSpec:
    """The rows "plane-bilinear" and "plane-trilinear": a textured ground plane filling the frame.

    The camera is 1 unit above the plane, its top rows 3 degrees below the horizon; the texture
    repeats every 4 units.

    Parameters
    ----------
    size : int
        Framebuffer width = height.
    mipmap : bool
        False: bilinear from the base level (``fs_texture``, GLSL ``texture`` on a LINEAR
        texture); True: trilinear (``pyraster.shaders.textured``, the level of detail from exact
        per-pixel derivatives, against LINEAR_MIPMAP_LINEAR).
    image : (h, w, 4) uint8, optional
        The texture (default ``bench_image()``).

    Returns
    -------
    SceneSpec
    """
    from pyraster import scene
    from pyraster.shaders import textured

    fovy, below = 60.0, 3.0  # the top rows look ``below`` degrees under the horizon
    pitch = np.radians(fovy / 2 + below)
    eye = np.array([0.0, 1.0, 0.0])
    view = scene.look_at(eye, eye + (0.0, -np.sin(pitch), -np.cos(pitch)))
    proj = scene.perspective(fovy, 1.0, 0.1, 100.0)
    # The frame's corner rays meet the ground between z = z_near and z_far; the quad reaches past
    # them (the sides and the far edge off screen, so clipped) and stays in front of the camera.
    inv = np.linalg.inv(proj @ view)
    ends = np.array([inv @ (x, y, 1.0, 1.0) for x in (-1, 1) for y in (-1, 1)])
    rays = ends[:, :3] / ends[:, 3:] - eye
    hits = eye + rays * (-eye[1] / rays[:, 1])[:, None]
    x1 = 1.2 * np.abs(hits[:, 0]).max()
    z_near, z_far = hits[:, 2].max() + 0.3, hits[:, 2].min() - 5.0
    pos = np.array([[-x1, 0.0, z_near], [x1, 0.0, z_near], [x1, 0.0, z_far], [-x1, 0.0, z_far]])
    uv = np.c_[pos[:, 0], -pos[:, 2]] / 4.0  # the texture repeats every 4 units
    img = bench_image() if image is None else image
    tex = pr.Texture(img, filter="linear", mipmap=mipmap, wrap="repeat")
    d = DrawSpec({"position": pos, "uv": uv}, QUAD_INDICES, {"mvp": proj @ view, "texture": tex},
                 {"position": "in_position", "uv": "in_uv"})
    if mipmap:
        spec = SceneSpec("plane-trilinear", 2, textured.program, (TEXTURE_VS, TEXTURE_FS), [d])
        spec.notes.append("LOD per pixel (pyraster), per 2x2 quad (llvmpipe)")
    else:
        spec = SceneSpec("plane-bilinear", 2, pr.Program(textured.vs, fs_texture), (TEXTURE_VS, TEXTURE_FS),
                         [d])
    spec.notes.append(f"texture {img.shape[1]}x{img.shape[0]} RGBA8, repeat")
    return spec


def textured_mesh(folder: Optional[Path] = None) -> SceneSpec:
    """The row "textured-mesh": trilinear texture times Lambert lighting, back faces culled.

    Parameters
    ----------
    folder : path, optional
        Where ``SPOT`` (Keenan Crane's spot and its texture) lie (default ``SHARED_MESHES``);
        without them a textured uv-sphere (128 x 64) with ``bench_image()`` is drawn.

    Returns
    -------
    SceneSpec
    """
    from pyraster import meshes, scene

    folder = SHARED_MESHES if folder is None else Path(folder)
    obj, png = (folder / name for name in SPOT)
    if obj.is_file() and png.is_file():
        m = meshes.load(str(obj))
        pos, nrm, uv, faces = (m.attributes["position"], m.attributes["normal"], m.attributes["uv"],
                               m.faces)
        tex, label = pr.Texture(str(png), mipmap=True), "spot"
    else:
        pos, nrm, uv, faces = scene.uv_sphere(128, 64)
        tex, label = pr.Texture(bench_image(), mipmap=True), f"uv-sphere ({SPOT[0]} not in {folder})"
    view, proj = scene.fit_camera(pos, aspect=1.0, direction=(-1.0, 0.3, -0.6))  # spot's face, 3/4 view
    uniforms = {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view), "light_dir": LIGHT_DIR,
                "ambient": 0.15, "texture": tex}
    d = DrawSpec({"position": pos, "normal": nrm, "uv": uv}, faces, uniforms,
                 {"position": "in_position", "normal": "in_normal", "uv": "in_uv"})
    program = pr.Program(vs_textured_diffuse, fs_textured_diffuse)
    glsl = (TEXTURED_DIFFUSE_VS, TEXTURED_DIFFUSE_FS)
    spec = SceneSpec("textured-mesh", int(faces.shape[0]), program, glsl, [d], "back", "less")
    spec.notes.append(f"{label}, texture {tex.size[0]}x{tex.size[1]} trilinear")
    return spec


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


def _diffuse_spec(name: str, v: np.ndarray, f: np.ndarray, n: np.ndarray, view: np.ndarray,
                  proj: np.ndarray) -> SceneSpec:
    from pyraster import scene
    from pyraster.shaders import diffuse

    uniforms = {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view),
                "light_dir": LIGHT_DIR, "color": (0.9, 0.75, 0.55), "ambient": 0.12}
    d = DrawSpec({"position": v, "normal": n}, f, uniforms,
                 {"position": "in_position", "normal": "in_normal"})
    return SceneSpec(name, int(f.shape[0]), diffuse.program, (DIFFUSE_VS, DIFFUSE_FS), [d], "back", "less")


def mesh_scene(size: int, subdivisions: int, path: Optional[str] = None, samples: int = 1) -> SceneSpec:
    """A closed mesh with the built-in diffuse shader, back faces culled, framed by fit_camera;
    ``samples=4``: the row "mesh-msaa4x"."""
    from pyraster import scene

    if path is None:
        v, f = scene.icosphere(subdivisions)
        n = v.copy()
    else:
        v, f, n = load_mesh(path)
    view, proj = scene.fit_camera(v, aspect=1.0)
    spec = _diffuse_spec("mesh" if samples == 1 else f"mesh-msaa{samples}x", v, f, n, view, proj)
    spec.samples = samples
    return spec


def small_scene(size: int, cells: int = 40) -> SceneSpec:
    """The row "small-scene": the fixed cost of a draw call.

    Rolling terrain of 2 * cells^2 triangles at (size / 2) x (3 size / 8), diffuse, back faces
    culled, the camera low over it, so the triangles around its feet cross the near plane.

    Parameters
    ----------
    size : int
        The bench's size; the frame is half as wide.
    cells : int
        Grid cells along each side of the terrain.

    Returns
    -------
    SceneSpec
    """
    from pyraster import meshes, scene

    m = scene.plane(24.0, cells)
    p = m.positions.copy()
    x, z = p[:, 0], p[:, 2]
    p[:, 1] = 0.25 * np.sin(1.3 * x) * np.cos(0.9 * z) + 0.1 * np.sin(3.1 * x + 2.0 * z)
    n = meshes.vertex_normals(p, m.faces)
    w, h = size // 2, size * 3 // 8
    view = scene.look_at((0.0, 0.75, 1.0), (0.0, 0.0, -8.0))
    proj = scene.perspective(60.0, w / h, 0.1, 40.0)
    spec = _diffuse_spec("small-scene", p, m.faces, n, view, proj)
    spec.width, spec.height = w, h
    spec.notes.append(f"{w}x{h}")
    return spec


# ----------------------------------------------------------------------------------------------
# Renderers: a frame function per scene, returning the (H, W, 4) uint8 image, row 0 at the top

def pyraster_framebuffer(spec: SceneSpec, size: int, **options: Any) -> Any:
    """A framebuffer for ``spec``: its size and samples, depth24 like llvmpipe's renderbuffer."""
    w, h = spec.size(size)
    return pr.Framebuffer(w, h, depth="depth24", samples=spec.samples, **options)


def _pr_attributes(spec: SceneSpec, d: DrawSpec) -> dict:
    if not spec.per_instance:
        return d.attributes
    return {k: pr.per_instance(a) if k in spec.per_instance else a for k, a in d.attributes.items()}


def pyraster_frame(spec: SceneSpec, fb: Any, program: Any = None) -> Callable[[], np.ndarray]:
    """Clear + draw(s) into ``fb``; returns ``fb.color``. Stats of the last frame in ``.stats``."""
    prog = spec.program if program is None else program

    def frame() -> np.ndarray:
        fb.clear(CLEAR, 1.0)
        frame.stats = [pr.draw(fb, prog, _pr_attributes(spec, d), d.indices, d.uniforms, cull=spec.cull,
                               depth_func=spec.depth_func, primitive=spec.primitive,
                               line_width=spec.line_width, instances=spec.instances) for d in spec.draws]
        return fb.color

    frame.stats = []
    return frame


class GLBench:
    """llvmpipe side: one GLRenderer (context + offscreen framebuffer) per frame size and sample
    count, shared by the scenes of that size."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._renderers: dict[tuple[int, int, int], Any] = {}
        first = self.renderer(size, size, 1)
        self.name: str = first.ctx.info["GL_RENDERER"]
        self.version: str = first.ctx.info["GL_VERSION"]
        self._handles: list = []  # (renderer, gl_reference.Prepared)

    def renderer(self, width: int, height: int, samples: int) -> Any:
        """The cached ``gl_reference.GLRenderer`` of that size (multisampled for samples > 1)."""
        from pyraster import gl_reference

        key = (width, height, samples)
        if key not in self._renderers:
            self._renderers[key] = gl_reference.GLRenderer(width, height, depth=True,
                                                           samples=samples if samples > 1 else 0)
        return self._renderers[key]

    def frame(self, spec: SceneSpec) -> Callable[[], np.ndarray]:
        """Upload the scene once (VBOs, VAO, textures, uniforms); the returned function draws one
        frame: state, clear, draws, the MSAA resolve (a blit) when multisampled, read-back."""
        import moderngl

        w, h = spec.size(self.size)
        r = self.renderer(w, h, spec.samples)
        prog = r.program(*spec.glsl)
        handles = {}
        for d in spec.draws:  # repeated draws of one DrawSpec share one VAO
            if id(d) not in handles:
                bufs = {d.gl_names[k]: np.asarray(a, np.float32) for k, a in d.attributes.items()}
                handles[id(d)] = r.prepare(prog, bufs, d.indices,
                                           per_instance=[d.gl_names[k] for k in spec.per_instance])
                self._handles.append((r, handles[id(d)]))
        uniforms = {GL_UNIFORM_NAMES.get(k, k): v for k, v in spec.draws[0].uniforms.items()}
        rest, textures = r.bind_textures(prog, uniforms)  # one program: uniforms shared by the draws
        r.set_uniforms(prog, rest)
        seq = [handles[id(d)] for d in spec.draws]
        ctx, fbo, out = r.ctx, r.fbo, np.empty((h, w, 4), np.uint8)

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
                for unit, gtex in enumerate(textures):  # other scenes use the same units
                    gtex.use(unit)
                fbo.depth_mask = True
                fbo.clear(*CLEAR, depth=1.0)
                if spec.depth_func is None:
                    ctx.disable(moderngl.DEPTH_TEST)
                else:
                    ctx.enable(moderngl.DEPTH_TEST)
                    ctx.depth_func = {"less": "<", "lequal": "<="}[spec.depth_func]
                ctx.line_width = spec.line_width
                mode = {"triangles": moderngl.TRIANGLES, "lines": moderngl.LINES}[spec.primitive]
                for hd in seq:
                    hd.vao.render(mode, vertices=hd.vertices, instances=spec.instances or 1)
                if r.resolve_fbo is not fbo:
                    ctx.copy_framebuffer(r.resolve_fbo, fbo)  # the MSAA resolve
                r.resolve_fbo.read_into(out, viewport=(0, 0, w, h), components=4, alignment=1)
                return out[::-1]  # a view: row 0 at the top

        return frame

    def release(self) -> None:
        """Free buffers, textures and the contexts."""
        for r, hd in self._handles:
            with r.ctx:  # GL objects are released in their own context
                hd.release()
        self._handles.clear()
        for r in self._renderers.values():
            r.release()
        self._renderers.clear()


def _painter_frame(fb, program, d, images: dict, mode: Optional[str]) -> Callable[[], None]:
    """One frame of the painter table: z-buffer (mode None) or painter ``mode``, keeping its image."""
    def run() -> None:
        fb.clear(CLEAR, 1.0)
        pr.draw(fb, program, d.attributes, d.indices, d.uniforms,
                depth_func="less" if mode is None else None, painter=mode)
        images[mode] = fb.color.copy()
    return run


def painter_rows(size: int, counts: Sequence[int], repeat: int) -> list[list[str]]:
    """The painter table: z-buffer against painter "sort" and "exact" as the triangle count grows."""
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
    """Run the frame functions in turn, ``repeat`` rounds (order rotating); seconds per call.
    Frames are timed on pyraster's full kernels: the ones a warm-up drew by the quick tier
    (README, "Tiered compilation") are compiled first, and each frame runs once untimed."""
    if pr.wait_compiles(timeout=900) is False:
        raise RuntimeError("the background compiles did not end in 15 minutes")
    for f in frames:
        f()
    times: list[list[float]] = [[] for _ in frames]
    k = len(frames)
    for i in range(repeat):
        for j in range(k):
            which = (i + j) % k
            t = time.perf_counter()
            frames[which]()
            times[which].append(time.perf_counter() - t)
    return times


def store_floor(pixels: int, fragments: int, layers: int, repeat: int = 9) -> float:
    """The memory floor of a frame: numpy storing the bytes it writes at the least.

    The least time numpy takes (one thread, ``ndarray.fill``, a plain vectorized store) to clear
    ``layers`` uint32 arrays of ``pixels`` elements once and then store ``fragments`` values into
    each. The arrays have the frame's size, so they sit in the same level of the cache hierarchy
    as the framebuffer; writing whole arrays in turn is the fastest order there is. The least of
    ``repeat`` runs, not the median: a floor, and other work on the machine only adds to it.

    Parameters
    ----------
    pixels : int
        Pixels (or samples) of the frame.
    fragments : int
        Values stored into each array after the clear.
    layers : int
        1 (colour) or 2 (colour and depth).
    repeat : int

    Returns
    -------
    float
        Seconds.
    """
    bufs = [np.zeros(pixels, np.uint32) for _ in range(layers)]
    full, rest = divmod(fragments, pixels)
    times = []
    for i in range(repeat):
        v = np.uint32(i)
        t = time.perf_counter()
        for _ in range(full + 1):  # the clear, then the fragments' whole frames
            for b in bufs:
                b.fill(v)
        for b in bufs:
            b[:rest].fill(v)
        times.append(time.perf_counter() - t)
    return min(times)


@functools.lru_cache(maxsize=1)
def _spin_kernel() -> Callable[[int], float]:
    import numba

    @numba.njit(nogil=True, cache=True)
    def spin(n: int) -> float:
        s = 0.0
        for _ in range(n):
            s = s * 0.999999 + 1.0  # a dependent chain: compute only, no memory traffic
        return s

    spin(1)
    return spin


def parallel_headroom(threads: int, iterations: int = 4_000_000) -> float:
    """How much faster ``threads`` copies of a compute loop run on ``threads`` threads at once
    than one after the other, right now (the least of 3 interleaved runs of each).

    About ``threads`` on an idle machine, 1 when other work holds every other core: a
    thread-scaling measurement made at the same time can show no more than this.

    Parameters
    ----------
    threads : int
    iterations : int
        Of the loop (a dependent multiply-add chain, no memory traffic), per copy.

    Returns
    -------
    float
    """
    from concurrent.futures import ThreadPoolExecutor

    spin = _spin_kernel()
    serial, parallel = [], []
    with ThreadPoolExecutor(max_workers=threads) as pool:
        for _ in range(3):  # interleaved, so both see the same machine
            t = time.perf_counter()
            for _ in range(threads):
                spin(iterations)
            serial.append(time.perf_counter() - t)
            t = time.perf_counter()
            list(pool.map(spin, [iterations] * threads))
            parallel.append(time.perf_counter() - t)
    # each at its least: other work only adds time, and a ratio of two samples taken in one round
    # overstates when only the serial one was disturbed
    return min(serial) / min(parallel)


def frame_peak_bytes(frame: Callable[[], Any]) -> int:
    """Most bytes ``frame()`` holds at once beyond what was allocated before it (tracemalloc)."""
    tracemalloc.start()
    try:
        frame()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def data_bytes(spec: SceneSpec, fb: Any) -> int:
    """Framebuffer colour + depth (samples and resolved images), and every attribute and index
    array the scene draws."""
    arrays = {id(a): a for d in spec.draws for a in [*d.attributes.values(), d.indices] if a is not None}
    for name in ("color",) + (("depth",) if fb.depth is not None else ()):
        arrays[id(fb.target(name))] = fb.target(name)
        arrays[id(fb[name])] = fb[name]
    return sum(a.nbytes for a in arrays.values())


def peak_rss_mb() -> float:
    """Peak resident set size of this process so far, MiB (Linux reports KiB, macOS bytes)."""
    r = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return r / 2 ** 20 if sys.platform == "darwin" else r / 2 ** 10


def _warm_up(spec: SceneSpec, size: int, row: Row) -> tuple[Any, Callable[[], np.ndarray], np.ndarray]:
    """pyraster's framebuffer, frame function and first image; fills the row's first-draw time,
    fragments and covered pixels."""
    fb = pyraster_framebuffer(spec, size)
    prf = pyraster_frame(spec, fb)
    t = time.perf_counter()
    img = prf().copy()
    row.pr_first_ms = (time.perf_counter() - t) * 1e3
    if any(s.compiled for s in prf.stats):
        row.notes.append("compiled on first draw")
    prf()
    row.fragments = sum(s.fragments for s in prf.stats)
    row.covered = int(np.count_nonzero(img[..., 3]))
    return fb, prf, img


def bench_scene(spec: SceneSpec, size: int, repeat: int, gl: Optional[GLBench]) -> Row:
    """Warm up, time alternating frames, compare the images, measure the store floor, then one
    frame's memory."""
    w, h = spec.size(size)
    row = Row(spec.name, spec.triangles, w, h, spec.samples)
    try:
        fb, prf, pr_img = _warm_up(spec, size, row)
    except Exception as e:  # noqa: BLE001 - report and go on with the other scenes
        row.error = f"pyraster: {type(e).__name__}: {e}"
        return row
    frames = [prf]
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
    layers = 1 + (spec.depth_func is not None)
    row.floor_ms = store_floor(w * h * spec.samples, row.fragments * spec.samples, layers) * 1e3
    row.peak_mb = frame_peak_bytes(prf) / 2 ** 20  # untimed: tracing slows allocations
    row.data_mb = data_bytes(spec, fb) / 2 ** 20
    row.notes = spec.notes + row.notes
    return row


def bench_multipass(spec: Any, repeat: int, gl: Optional[GLBench]) -> Row:
    """The row of a multi-pass scene (``bench_multipass.MultiPassScene``): warm-up, alternating
    timed frames, agreement of the images."""
    row = Row(spec.name, spec.triangles, spec.width, spec.height)
    try:
        prf = spec.pyraster()
        t = time.perf_counter()
        pr_img = prf().copy()
        row.pr_first_ms = (time.perf_counter() - t) * 1e3
        prf()
    except Exception as e:  # noqa: BLE001 - report and go on with the other scenes
        row.error = f"pyraster: {type(e).__name__}: {e}"
        return row
    frames = [prf]
    if gl is not None:
        try:
            glf = spec.gl(gl)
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
    row.covered = int(np.count_nonzero(pr_img[..., 3]))
    row.notes = spec.notes + row.notes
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
    from pyraster import scene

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
        for label, samples in (("llvmpipe, single-sampled", 1), ("llvmpipe, MSAA 4x", 4)):
            frames.append(gl.frame(dataclasses.replace(spec, samples=samples)))
            labels.append(label)
            frames[-1]()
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
    return rows


def second_program(spec: SceneSpec, size: int) -> tuple[Optional[float], Optional[bool], Optional[str]]:
    """First draw of a new Program from ``spec.program``'s shader functions: (ms, compiled, error)."""
    try:
        p = pr.Program(spec.program.vertex_shader, spec.program.fragment_shader,
                       interpolation=spec.program.interpolation)
        f = pyraster_frame(spec, pyraster_framebuffer(spec, size), p)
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


def load_average() -> str:
    """The 1, 5 and 15 minute load averages ('?' where the system does not tell)."""
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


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


def random_lines(size: int, count: int, seed: int = 3) -> SceneSpec:
    """``count`` random segments 5-100 px long across the frame, width 1, random depth and
    per-vertex colour, depth tested (issue 16's lines row)."""
    from pyraster.shaders import unlit

    rng = np.random.default_rng(seed)
    a = rng.uniform(-1.0, 1.0, (count, 2))
    ang = rng.uniform(0.0, 2 * np.pi, count)
    length = rng.uniform(5.0, 100.0, count) * 2.0 / size  # px -> NDC
    b = a + length[:, None] * np.stack([np.cos(ang), np.sin(ang)], -1)
    xy = np.stack([a, b], 1).reshape(-1, 2)
    z = rng.uniform(-0.9, 0.9, (2 * count, 1))
    col = rng.uniform(0.05, 1.0, (2 * count, 3))
    spec = SceneSpec("lines", count, unlit.program, (UNLIT_VS, UNLIT_FS),
                     [_unlit_draw(np.hstack([xy, z]), col)], "none", "less", primitive="lines")
    spec.notes.append(f"{count} segments, width 1")
    return spec


def instanced_meshes(size: int, count: int, merged: bool = False, subdivisions: int = 1,
                     seed: int = 7) -> SceneSpec:
    """``count`` copies of a small mesh (icosphere(1), 80 triangles) on a jittered 3D grid in
    front of the camera, each with its offset, scale and colour, diffuse, depth test, back faces
    culled: drawn instanced (glDrawElementsInstanced, issue 16's row) or, ``merged``, as one mesh
    of all the copies built in numpy (the same triangles, the same image)."""
    from pyraster import scene

    v, f = scene.icosphere(subdivisions)
    rng = np.random.default_rng(seed)
    side = int(np.ceil(count ** (1 / 3)))
    cells = np.stack(np.unravel_index(np.arange(count), (side, side, side)), -1)
    offset = (cells + rng.uniform(-0.2, 0.2, (count, 3)) - (side - 1) / 2) * (2.0 / side)
    scale = rng.uniform(0.25, 0.45, count) * (2.0 / side)
    color = rng.uniform(0.2, 1.0, (count, 3))
    view = scene.look_at((0.6, 0.5, 3.2), (0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    mvp = scene.perspective(40.0, 1.0, 1.0, 6.0) @ view
    uniforms = {"mvp": mvp, "light_dir": LIGHT_DIR, "ambient": 0.15}
    names = {"position": "in_position", "normal": "in_normal", "offset": "in_offset", "scale": "in_scale",
             "color": "in_color"}
    name, per = ("instancing-merged", ()) if merged else ("instancing", ("offset", "scale", "color"))
    if merged:
        n = len(v)
        attrs = {"position": np.tile(v, (count, 1)), "normal": np.tile(v, (count, 1)),
                 "offset": np.repeat(offset, n, 0), "scale": np.repeat(scale, n),
                 "color": np.repeat(color, n, 0)}
        d = DrawSpec(attrs, (f[None] + n * np.arange(count)[:, None, None]).reshape(-1, 3), uniforms, names)
    else:
        d = DrawSpec({"position": v, "normal": v, "offset": offset, "scale": scale, "color": color},
                     np.asarray(f), uniforms, names)
    spec = SceneSpec(name, count * len(f), INSTANCED, (INSTANCED_VS, INSTANCED_FS), [d], "back", "less",
                     instances=None if merged else count, per_instance=per)
    spec.notes.append(f"{count} copies of a {len(f)}-triangle mesh, " + ("merged" if merged else "instanced"))
    return spec


def _div(a: Optional[float], b: Optional[float]) -> Optional[float]:
    return a / b if a is not None and b else None


ROW_NAMES = ("small-tris", "mesh", "small-scene", "fill-8x", "overdraw-8x", "large-tris", "plane-bilinear",
             "plane-trilinear", "textured-mesh", "mesh-msaa4x", "lines", "instancing", "instancing-merged")
MULTIPASS_ROWS = ("shadow", "deferred")  # several passes a frame (bench_multipass.py); only with --rows
SCALING_GOALS = (0.8, 1.8, 5.0)  # issue 13: ratio pr/gl at most 0.8; speed-up 1 -> 2 threads >= 1.8 over 5 ms


def scene_factories(args: argparse.Namespace, size: int) -> dict[str, Callable[[], SceneSpec]]:
    """The main table's scenes by row name (``ROW_NAMES``), built when called."""
    ntris = 10_000 if args.quick else 100_000
    subdiv = 4 if args.quick else 6
    return {
        "small-tris": lambda: small_tris(size, ntris),
        "mesh": lambda: mesh_scene(size, subdiv, args.mesh),
        "small-scene": lambda: small_scene(size),
        "fill-8x": fill_8x,
        "overdraw-8x": overdraw,
        "large-tris": lambda: large_tris(size),
        "plane-bilinear": lambda: ground_plane(size, mipmap=False),
        "plane-trilinear": lambda: ground_plane(size, mipmap=True),
        "textured-mesh": lambda: textured_mesh(args.meshes),
        "mesh-msaa4x": lambda: mesh_scene(size, subdiv, args.mesh, samples=4),
        "lines": lambda: random_lines(size, 10_000 if args.quick else 100_000),
        "instancing": lambda: instanced_meshes(size, 1_000 if args.quick else 10_000),
        "instancing-merged": lambda: instanced_meshes(size, 1_000 if args.quick else 10_000, merged=True),
        # several passes each (pyraster/tools/bench_multipass.py)
        "shadow": lambda: _multipass().shadow_scene(size),
        "deferred": lambda: _multipass().deferred_scene(size),
    }


def _multipass():
    from pyraster import bench_multipass  # the scenes; their row is bench_multipass() below

    return bench_multipass


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m pyraster.bench", description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=None, help="framebuffer width = height (default 1024)")
    ap.add_argument("--repeat", type=int, default=None, help="timed frames per renderer (default 15)")
    ap.add_argument("--mesh", default=None, help="mesh file for the 'mesh' scenes (read with trimesh)")
    ap.add_argument("--meshes", default=None,
                    help=f"folder holding {SPOT[0]} and {SPOT[1]} for 'textured-mesh' "
                         f"(default {SHARED_MESHES})")
    ap.add_argument("--rows", default=None,
                    help="comma-separated rows of the scene table to run (default all: "
                         + ",".join(ROW_NAMES) + "; also the multi-pass rows "
                         + ",".join(MULTIPASS_ROWS) + ")")
    ap.add_argument("--quick", action="store_true",
                    help="256x256, 10k small triangles, icosphere(4), repeat 3 (smoke test)")
    ap.add_argument("--big", action="store_true",
                    help="add a 3840x2160 row with 1,000,000 small triangles (pyraster only)")
    ap.add_argument("--outputs", action="store_true",
                    help="run the extra-outputs / anti-aliasing table also with --quick")
    ap.add_argument("--threads", type=int, default=None,
                    help="numba threads, and LP_NUM_THREADS for llvmpipe")
    ap.add_argument("--scaling", nargs="?", const="1,2", default=None, metavar="COUNTS",
                    help="run the scene tables at each thread count (default 1,2), each in a child "
                         "process, and print the speed-up per row")
    ap.add_argument("--precision", choices=("float32", "float64"), default=None,
                    help="draw the scene table's scenes with their programs' twins in this precision "
                         "(Program's precision=; default: each scene's program as it is, float32)")
    ap.add_argument("--main-only", action="store_true", help="only the scene and per-pixel tables")
    ap.add_argument("--json", default=None, metavar="PATH", help="also write the scene rows as JSON")
    ap.add_argument("--markdown", action="store_true", help="print Markdown tables")
    ap.add_argument("--compile", action="store_true",
                    help="only the compile-latency table (pyraster/tools/latency.py): a shader edit in a "
                         "warm process, a new process on the disk cache, import, a cold first image; "
                         "--repeat runs per row (default 3), --json writes the raw times")
    return ap


def _selected(ap: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    if args.rows is None:
        return list(ROW_NAMES)
    names = [n.strip() for n in args.rows.split(",") if n.strip()]
    unknown = [n for n in names if n not in ROW_NAMES + MULTIPASS_ROWS]
    if unknown or not names:
        ap.error(f"--rows: unknown row(s) {unknown}; choose from {','.join(ROW_NAMES + MULTIPASS_ROWS)}")
    return names


def _print_header(size: int, repeat: int, gl: Optional[GLBench], reason: Optional[str],
                  argv: Optional[list[str]], headroom: float) -> None:
    import numba

    cmd = "python -m pyraster.bench" + ("" if argv is None and len(sys.argv) < 2 else
                                        " " + shlex.join(sys.argv[1:] if argv is None else argv))
    gl_text = (f"{gl.name}; {gl.version}; LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'default')}"
               if gl else f"llvmpipe UNAVAILABLE ({reason}): pyraster rows only")
    print(f"# pyraster bench, {size}x{size}, median of {repeat} frames "
          f"(frame = clear + draw + colour in numpy)")
    print(f"# machine: {cpu_model()}, {os.cpu_count()} logical CPUs, {platform.system()} "
          f"{platform.release()}, Python {platform.python_version()}; load average {load_average()}")
    print(f"# numba {numba.__version__}, {numba.get_num_threads()} threads; GL: {gl_text}")
    print(f"# {_headroom_text(max(numba.get_num_threads(), 2), headroom)}")
    print(f"# command: {cmd}")
    print()


def _headroom_text(threads: int, headroom: float) -> str:
    return (f"parallel headroom: {threads} copies of a compute loop on {threads} threads ran {headroom:.2f}x "
            f"as fast as one after another ({threads:.2f} = a free core each)")


def _scene_rows(args, names: Sequence[str], size: int, repeat: int, gl: Optional[GLBench]) -> list[Row]:
    """The main table's rows (pyraster against llvmpipe)."""
    factories = scene_factories(args, size)
    rows: list[Row] = []
    for name in names:
        try:
            spec = factories[name]()
        except Exception as e:  # noqa: BLE001
            rows.append(Row(name, 0, error=f"setup: {type(e).__name__}: {e}"))
            continue
        if isinstance(spec, SceneSpec):
            if args.precision is not None:
                spec = in_precision(spec, args.precision)
            rows.append(bench_scene(spec, size, repeat, gl))
        else:  # a multi-pass scene
            rows.append(bench_multipass(spec, repeat, gl))
        print(f"  done {spec.name}", file=sys.stderr, flush=True)
    if args.big:
        rows.append(bench_scene(small_tris(3840, 1_000_000, height=2160, name="big-4k"), 3840,
                                args.repeat or 3, None))
        rows[-1].notes.append("3840x2160, pyraster only")
        print("  done big-4k", file=sys.stderr, flush=True)
    return rows


def in_precision(spec: SceneSpec, precision: str) -> SceneSpec:
    """``spec`` drawn by its program's twin in ``precision`` ("float64" or "float32"), noted
    beside the row when that is not the program's own."""
    if spec.program.precision == precision:
        return spec
    return dataclasses.replace(spec, program=spec.program.with_precision(precision),
                               notes=[*spec.notes, f"precision {precision}"])


def _scene_table(rows: list[Row], markdown: bool) -> str:
    header = ["scene", "triangles", "pyraster ms", "llvmpipe ms", "ratio pr/gl", "coverage agree",
              "channels <=2/255", "pr first draw ms", "frame peak MiB", "fb+geom MiB", "notes"]
    body = []
    for r in rows:
        notes = "; ".join(([r.error] if r.error else []) + r.notes +
                          ([f"{r.fragments} fragments"] if r.fragments is not None else []))
        body.append([r.name, str(r.triangles), _f(r.pr_ms), _f(r.gl_ms), _f(_div(r.pr_ms, r.gl_ms), 3),
                     _pct(r.coverage), _pct(r.channels), _f(r.pr_first_ms, 1), _f(r.peak_mb, 1),
                     _f(r.data_mb, 1), notes])
    return table(header, body, markdown)


def _pixel_table(rows: list[Row], markdown: bool) -> str:
    """ns per fragment written for both renderers, against the numpy store floor (docstring)."""
    header = ["per pixel", "size", "fragments", "covered px", "pyraster ns/frag", "llvmpipe ns/frag",
              "store floor ms", "floor ns/frag", "pyraster x floor", "llvmpipe x floor"]
    body = []
    for r in rows:
        if not r.fragments:
            continue
        ns = lambda ms, n=r.fragments: None if ms is None else ms * 1e6 / n  # noqa: E731
        size = f"{r.width}x{r.height}" + (f"x{r.samples}" if r.samples > 1 else "")
        body.append([r.name, size, str(r.fragments), str(r.covered), _f(ns(r.pr_ms)), _f(ns(r.gl_ms)),
                     _f(r.floor_ms, 3), _f(ns(r.floor_ms)), _f(_div(r.pr_ms, r.floor_ms), 1),
                     _f(_div(r.gl_ms, r.floor_ms), 1)])
    return table(header, body, markdown)


def _compile_table(mesh_spec: SceneSpec, size: int, threads: Optional[int], markdown: bool) -> str:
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
    ms, compiled, err = second_program(mesh_spec, size)
    crow.append(["second Program, same shaders, same process", "-", _f(ms, 1), "-",
                 err or f"compiled={compiled} (must be False); mesh scene frame"])
    return table(["compile cost (diffuse)", "import ms", "first draw ms", "process wall ms", "notes"],
                 crow, markdown)


def _other_tables(args, size: int, repeat: int, gl: Optional[GLBench]) -> bool:
    """The painter, extra-outputs and compile-cost tables; True when one of them failed."""
    counts = (1_000, 10_000) if args.quick else (1_000, 10_000, 100_000)
    print(table(["painter: small-tris", "z-buffer ms", "sort ms", "exact ms", "exact / z-buffer",
                 "order ms", "candidate pairs", "edges", "cycles", "splits", "bin px",
                 "sort = z-buffer", "exact = z-buffer"],
                painter_rows(size, counts, repeat), args.markdown))
    print()
    failed = False
    mesh_spec = scene_factories(args, size)["mesh"]()
    if args.outputs or not args.quick:
        try:
            head = ["mesh scene, one draw", "ms", "ratio to colour only", "first draw ms", "notes"]
            print(table(head, bench_outputs(mesh_spec, size, repeat, gl), args.markdown))
        except Exception as e:  # noqa: BLE001 - report and go on
            print(f"# extra outputs table failed: {type(e).__name__}: {e}")
            failed = True
        print()
    print(_compile_table(mesh_spec, size, args.threads, args.markdown))
    return failed


def write_json(path: str, rows: list[Row], gl: Optional[GLBench],
               headroom: Sequence[float]) -> None:
    """The scene rows and what they ran on, for ``--scaling`` (one file per thread count);
    ``headroom``: ``parallel_headroom`` (of at least 2 threads) before and after the scene rows."""
    import numba

    head = {"threads": numba.get_num_threads(), "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
            "gl": gl.name if gl else None, "load_average": load_average(), "headroom": list(headroom)}
    with open(path, "w") as fh:
        json.dump({"header": head, "rows": [dataclasses.asdict(r) for r in rows]}, fh)


# ----------------------------------------------------------------------------------------------
# Thread scaling: one child process per thread count (llvmpipe fixes its threads per process)

def _child_argv(args: argparse.Namespace, threads: int, json_path: str) -> list[str]:
    """The command line of the child that runs the scene tables at ``threads`` threads."""
    out = ["--main-only", "--threads", str(threads), "--json", json_path]
    for opt in ("size", "repeat", "mesh", "meshes", "rows", "precision"):
        if getattr(args, opt) is not None:
            out += [f"--{opt}", str(getattr(args, opt))]
    out += [f"--{opt}" for opt in ("quick", "big", "markdown") if getattr(args, opt)]
    return out


def run_scaling(args: argparse.Namespace, counts: Sequence[int]) -> int:
    """Run the scene tables once per thread count in child processes (``NUMBA_NUM_THREADS`` and
    ``LP_NUM_THREADS`` set in their environment), print their output and the speed-up table."""
    results, failed = [], False
    for n in counts:
        with tempfile.TemporaryDirectory(prefix="pyraster-bench-") as tmp:
            path = os.path.join(tmp, "rows.json")
            env = dict(os.environ, NUMBA_NUM_THREADS=str(n), LP_NUM_THREADS=str(n))
            cmd = [sys.executable, "-m", "pyraster.bench", *_child_argv(args, n, path)]
            print(f"# {n} thread(s): {shlex.join(['python', *cmd[1:]])}", flush=True)
            p = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, text=True)
            print(p.stdout, flush=True)
            if not os.path.exists(path):
                print(f"# the {n}-thread run failed (exit {p.returncode})")
                return 1
            failed |= p.returncode != 0
            with open(path) as fh:
                results.append(json.load(fh))
    print(scaling_table(counts, results, args.markdown))
    for n, res in zip(counts, results):
        h = res["header"].get("headroom", [])
        if h:
            print(f"# the {n}-thread run: parallel headroom {' and '.join(f'{x:.2f}' for x in h)} before and "
                  "after its rows (2.00: two free cores; the most speed-up the machine allowed)")
    return 1 if failed else 0


def scaling_table(counts: Sequence[int], results: Sequence[dict], markdown: bool) -> str:
    """The thread-scaling table of ``--scaling``.

    Parameters
    ----------
    counts : sequence of int
        The thread counts, in the order run.
    results : sequence of dict
        Per count, the ``--json`` output of that run (``{"header": ..., "rows": [Row as dict]}``).
    markdown : bool

    Returns
    -------
    str
        Per row: both renderers' ms at each count, the ratio, the speed-up from the first count
        to the last, and the goals of issue 13 it misses (``SCALING_GOALS``).
    """
    lo, hi = counts[0], counts[-1]
    header = (["scene"] + [f"pyraster ms @{n}" for n in counts] + [f"llvmpipe ms @{n}" for n in counts]
              + [f"ratio @{n}" for n in counts]
              + [f"pyraster speed-up {lo}->{hi}", f"llvmpipe speed-up {lo}->{hi}", "misses"])
    max_ratio, min_speedup, over_ms = SCALING_GOALS
    by_count = [{r["name"]: r for r in res["rows"]} for res in results]
    body = []
    for name in [r["name"] for r in results[0]["rows"]]:
        rs = [rows.get(name, {}) for rows in by_count]
        prs = [r.get("pr_ms") for r in rs]
        gls = [r.get("gl_ms") for r in rs]
        ratios = [_div(a, b) for a, b in zip(prs, gls)]
        pr_up, gl_up = _div(prs[0], prs[-1]), _div(gls[0], gls[-1])
        misses = []
        if ratios[-1] is not None and ratios[-1] > max_ratio:
            misses.append(f"ratio > {max_ratio:g}")
        if pr_up is not None and prs[0] > over_ms and pr_up < min_speedup:
            misses.append(f"speed-up < {min_speedup:g}")
        body.append([name] + [_f(x) for x in prs] + [_f(x) for x in gls] + [_f(x, 3) for x in ratios]
                    + [_f(pr_up), _f(gl_up), ", ".join(misses) or "-"])
    return table(header, body, markdown)


def main(argv: Optional[list[str]] = None) -> int:
    """Parse arguments, run every scene and the other tables (or the thread scaling), print them."""
    ap = _parser()
    args = ap.parse_args(argv)
    names = _selected(ap, args)
    if args.compile:
        from pyraster.tools import latency

        return latency.main(args.repeat, args.threads, args.markdown, args.json)
    if args.scaling is not None:
        try:
            counts = [int(x) for x in args.scaling.split(",")]
        except ValueError:
            ap.error(f"--scaling takes thread counts such as 1,2, got {args.scaling!r}")
        if len(counts) < 2 or min(counts) < 1:
            ap.error("--scaling needs at least two thread counts, each >= 1")
        return run_scaling(args, counts)
    size = args.size or (256 if args.quick else 1024)
    repeat = args.repeat or (3 if args.quick else 15)
    import numba

    if args.threads:
        os.environ["LP_NUM_THREADS"] = str(args.threads)  # before any GL context
        numba.set_num_threads(args.threads)
    reason = gl_unavailable_reason()
    gl = GLBench(size) if reason is None else None
    threads = max(numba.get_num_threads(), 2)  # on one thread too: were the other cores busy?
    headroom = [parallel_headroom(threads)]
    _print_header(size, repeat, gl, reason, argv, headroom[0])

    rows = _scene_rows(args, names, size, repeat, gl)
    print(_scene_table(rows, args.markdown))
    print()
    print(_pixel_table(rows, args.markdown))
    print(f"# peak resident memory of this process (ru_maxrss): {peak_rss_mb():.0f} MiB; load average "
          f"{load_average()}")
    headroom.append(parallel_headroom(threads))
    print(f"# after the scene rows, {_headroom_text(threads, headroom[1])}")
    print()
    if args.json:
        write_json(args.json, rows, gl, headroom)
    failed = any(r.error for r in rows)
    if not args.main_only:
        failed |= _other_tables(args, size, repeat, gl)
    if gl is not None:
        gl.release()
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
