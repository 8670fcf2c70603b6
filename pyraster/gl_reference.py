"""Mesa llvmpipe reference renderer (OpenGL 3.3 core through moderngl + EGL).

Stage
-----
This module is a *reference*, not part of the pyraster pipeline: tests and
benchmarks use it to render the same scene with a real OpenGL implementation
(Mesa's llvmpipe software rasterizer) and compare pixels and speed.  Nothing in
the core package imports it.

moderngl is an optional dependency (``pip install moderngl`` or
``pip install 'pyraster[compare]'``).  It is imported lazily; :func:`available`
tells whether a headless EGL context can be created, and every other entry
point raises :class:`RuntimeError` with install hints when it cannot.

Inputs
------
- GLSL ``#version 330`` vertex/fragment sources (attributes named ``in_*``).
- ``buffers``: attribute name -> ``(n,)`` or ``(n, c)`` float32 array
  (int arrays become integer attributes).
- ``indices``: ``(m, 3)`` integer triangle list (uploaded as uint32), or
  ``None`` for a non-indexed triangle list of ``n`` vertices.
- ``uniforms``: name -> scalar / tuple / ndarray.  Matrices are given in the
  numpy (row-major, mathematical) convention, so ``u_mvp * v`` in GLSL equals
  ``u_mvp @ v`` in numpy; they are transposed to GL's column-major order here.
- Fixed-function state: culling, front face, depth function / write, clear
  values.  Blending is always off; the viewport is the whole framebuffer.

Outputs
-------
- ``color``: ``(H, W, 4)`` uint8 RGBA, **row 0 at the top** (GL's bottom-up
  readback is flipped).
- ``depth``: ``(H, W)`` float32 window depth in ``[0, 1]``, row 0 at the top,
  when ``read_depth=True`` (else ``None``).  The depth buffer is
  ``GL_DEPTH_COMPONENT24``, so values are multiples of ``1 / (2**24 - 1)``.

With ``samples > 0`` the framebuffer is multisampled and resolved (blit) into a
single-sample one before readback.  llvmpipe's thread count can be set with the
``LP_NUM_THREADS`` environment variable (before the first context is made).

llvmpipe conventions measured here (Mesa 22.3.6)
------------------------------------------------
Image coordinates: row 0 at the top, x to the right, y DOWN; pixel (px, py)
has its centre at window (px + 0.5, py + 0.5) with
``x_win = (x_ndc + 1) * W / 2`` and ``y_win_down = (1 - y_ndc) * H / 2``.

(filled in below by the measurement script; see the report)
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

if TYPE_CHECKING:  # pragma: no cover - typing only
    import moderngl

__all__ = [
    "available",
    "GLRenderer",
    "Prepared",
    "render_clip_space",
    "get_renderer",
    "PASSTHROUGH_VS",
    "PASSTHROUGH_FS",
]

_INSTALL_HINT = (
    "pyraster.gl_reference needs moderngl and a working headless EGL "
    "(Mesa llvmpipe): pip install moderngl  (or pip install 'pyraster[compare]'), "
    "plus the system EGL/Mesa libraries (e.g. apt-get install libegl1 libgl1-mesa-dri)."
)

_DEPTH_FUNCS = {
    "never": "0",
    "less": "<",
    "equal": "==",
    "lequal": "<=",
    "greater": ">",
    "notequal": "!=",
    "gequal": ">=",
    "always": "1",
}

# GL matrix uniform types -> they need a row-major -> column-major transpose.
_GL_MATRIX_TYPES = {
    0x8B5A, 0x8B5B, 0x8B5C,  # mat2 mat3 mat4
    0x8B65, 0x8B66, 0x8B67, 0x8B68, 0x8B69, 0x8B6A,  # mat2x3 ... mat4x3
}
_GL_INT_TYPES = {
    0x1404, 0x8B53, 0x8B54, 0x8B55,  # int ivec2 ivec3 ivec4
    0x1405, 0x8DC6, 0x8DC7, 0x8DC8,  # uint uvec2 uvec3 uvec4
    0x8B56, 0x8B57, 0x8B58, 0x8B59,  # bool bvec2 bvec3 bvec4
}

PASSTHROUGH_VS = """#version 330
in vec4 in_pos;
in vec4 in_color;
out vec4 v_color;
void main() {
    gl_Position = in_pos;
    v_color = in_color;
}
"""

PASSTHROUGH_FS = """#version 330
in vec4 v_color;
out vec4 f_color;
void main() {
    f_color = v_color;
}
"""


def _import_moderngl():
    """Import moderngl or raise a RuntimeError with install hints."""
    try:
        import moderngl  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on environment
        raise RuntimeError(_INSTALL_HINT) from exc
    return moderngl


def _create_context():
    """Create a standalone EGL OpenGL 3.3+ context (prefers Mesa llvmpipe)."""
    moderngl = _import_moderngl()
    # Ask Mesa for its software rasterizer (no effect on non-Mesa drivers).
    os.environ.setdefault("LIBGL_ALWAYS_SOFTWARE", "1")
    os.environ.setdefault("GALLIUM_DRIVER", "llvmpipe")
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as exc:  # moderngl raises plain Exception on EGL failure
        raise RuntimeError(f"{_INSTALL_HINT} (context creation failed: {exc})") from exc


@functools.lru_cache(maxsize=1)
def available() -> bool:
    """Whether moderngl is installed and a headless EGL context can be made.

    Returns
    -------
    bool
        ``True`` if :class:`GLRenderer` will work; never raises.  Cached.
    """
    try:
        ctx = _create_context()
    except Exception:
        return False
    ctx.release()
    return True


@dataclass
class Prepared:
    """Uploaded geometry (vertex array + buffers) reusable across draws.

    Attributes
    ----------
    vao : moderngl.VertexArray
        Vertex array bound to ``program``.
    program : moderngl.Program
        The program the vertex array was built for.
    vertices : int
        Number of indices (indexed) or vertices (non-indexed) drawn.
    buffers : list
        The GL buffers owned by this handle (released by :meth:`release`).
    """

    vao: Any
    program: Any
    vertices: int
    buffers: list = field(default_factory=list)

    def release(self) -> None:
        """Free the vertex array and its buffers."""
        if self.vao is not None:
            self.vao.release()
            self.vao = None
        for b in self.buffers:
            b.release()
        self.buffers = []


class GLRenderer:
    """One standalone EGL context + an offscreen framebuffer, reused across draws.

    Benchmarks can therefore time only clear + draw + readback (use
    :meth:`prepare` once and :meth:`draw` repeatedly).

    Parameters
    ----------
    width, height : int
        Framebuffer size in pixels (the viewport is always the full buffer).
    depth : bool
        Attach a 24-bit depth renderbuffer.
    samples : int
        MSAA sample count (0 = single-sampled).
    """

    def __init__(self, width: int, height: int, depth: bool = True, samples: int = 0):
        self.width = int(width)
        self.height = int(height)
        self.has_depth = bool(depth)
        self.samples = int(samples)
        self.ctx = _create_context()
        ctx = self.ctx
        size = (self.width, self.height)
        self._attachments: list = []
        color = ctx.renderbuffer(size, components=4, samples=self.samples)
        depth_rb = ctx.depth_renderbuffer(size, samples=self.samples) if depth else None
        self._attachments += [color] + ([depth_rb] if depth_rb is not None else [])
        self.fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth_rb)
        if self.samples > 0:
            rcolor = ctx.renderbuffer(size, components=4)
            rdepth = ctx.depth_renderbuffer(size) if depth else None
            self._attachments += [rcolor] + ([rdepth] if rdepth is not None else [])
            self.resolve_fbo = ctx.framebuffer(color_attachments=[rcolor], depth_attachment=rdepth)
        else:
            self.resolve_fbo = self.fbo
        self.fbo.viewport = (0, 0, self.width, self.height)
        self._programs: dict[tuple[str, str], Any] = {}

    # ------------------------------------------------------------------ info
    @property
    def renderer_name(self) -> str:
        """The ``GL_RENDERER`` string (e.g. ``'llvmpipe (LLVM 15.0.6, 256 bits)'``)."""
        return self.ctx.info["GL_RENDERER"]

    # -------------------------------------------------------------- programs
    def program(self, vertex_glsl: str, fragment_glsl: str) -> "moderngl.Program":
        """Compile (or fetch from the cache) a program from GLSL sources.

        Parameters
        ----------
        vertex_glsl, fragment_glsl : str
            ``#version 330`` shader sources.

        Returns
        -------
        moderngl.Program
        """
        key = (vertex_glsl, fragment_glsl)
        prog = self._programs.get(key)
        if prog is None:
            prog = self.ctx.program(vertex_shader=vertex_glsl, fragment_shader=fragment_glsl)
            self._programs[key] = prog
        return prog

    # -------------------------------------------------------------- geometry
    def prepare(
        self,
        program: "moderngl.Program",
        buffers: Mapping[str, np.ndarray],
        indices: np.ndarray | None,
    ) -> Prepared:
        """Upload vertex attributes (and indices) into a reusable vertex array.

        Parameters
        ----------
        program : moderngl.Program
            Program whose active attributes are bound (others are ignored).
        buffers : dict[str, ndarray]
            Attribute name -> ``(n,)`` or ``(n, c)`` array, ``c <= 4``.
        indices : ndarray or None
            ``(m, 3)`` triangle indices, or ``None`` to draw vertices in order.

        Returns
        -------
        Prepared
            Handle for :meth:`draw`; call ``handle.release()`` when done.
        """
        ctx = self.ctx
        content = []
        owned = []
        n_vertices = None
        for name, arr in buffers.items():
            if name not in program:
                continue  # inactive / optimised-out attribute
            a = np.asarray(arr)
            if a.ndim == 1:
                a = a[:, None]
            if a.ndim != 2 or not 1 <= a.shape[1] <= 4:
                raise ValueError(f"attribute {name!r}: expected (n,) or (n, c<=4), got {np.shape(arr)}")
            if a.dtype.kind in "iub":
                a = np.ascontiguousarray(a, dtype=np.int32)
                fmt = f"{a.shape[1]}i"
            else:
                a = np.ascontiguousarray(a, dtype=np.float32)
                fmt = f"{a.shape[1]}f"
            if n_vertices is None:
                n_vertices = a.shape[0]
            elif a.shape[0] != n_vertices:
                raise ValueError("all attribute arrays must have the same length")
            buf = ctx.buffer(a.tobytes())
            owned.append(buf)
            content.append((buf, fmt, name))
        ibo = None
        if indices is not None:
            idx = np.ascontiguousarray(np.asarray(indices).reshape(-1), dtype=np.uint32)
            ibo = ctx.buffer(idx.tobytes())
            owned.append(ibo)
            count = idx.size
        else:
            count = n_vertices or 0
        vao = ctx.vertex_array(program, content, index_buffer=ibo, index_element_size=4)
        return Prepared(vao=vao, program=program, vertices=int(count), buffers=owned)

    # -------------------------------------------------------------- uniforms
    @staticmethod
    def set_uniforms(program: "moderngl.Program", uniforms: Mapping[str, Any] | None) -> None:
        """Set uniforms on ``program`` (unknown / inactive names are ignored).

        Matrices use the numpy convention (shape ``(rows, cols)``, or
        ``(k, rows, cols)`` for arrays) and are transposed for GL.
        """
        if not uniforms:
            return
        for name, value in uniforms.items():
            if name not in program:
                continue
            u = program[name]
            gl_type = getattr(u, "gl_type", None)
            if gl_type in _GL_MATRIX_TYPES:
                m = np.asarray(value, dtype=np.float32)
                u.write(np.ascontiguousarray(np.swapaxes(m, -1, -2)).tobytes())
            elif isinstance(value, np.ndarray):
                dt = np.int32 if gl_type in _GL_INT_TYPES else np.float32
                if gl_type in (0x1405, 0x8DC6, 0x8DC7, 0x8DC8):
                    dt = np.uint32
                u.write(np.ascontiguousarray(value, dtype=dt).tobytes())
            else:
                u.value = value

    # ------------------------------------------------------------------ draw
    def draw(
        self,
        handle: Prepared,
        uniforms: Mapping[str, Any] | None = None,
        cull: str = "none",
        front_face: str = "ccw",
        depth_func: str | None = "less",
        depth_write: bool = True,
        clear_color: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        clear_depth: float = 1.0,
        read_depth: bool = False,
        clear: bool = True,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Clear, draw a prepared vertex array as triangles and read back.

        Parameters
        ----------
        handle : Prepared
            From :meth:`prepare`.
        uniforms : dict, optional
            See :meth:`set_uniforms`.
        cull : {'none', 'back', 'front'}
        front_face : {'ccw', 'cw'}
            Winding (in GL window space, y up) of front faces.
        depth_func : {'never', 'less', 'equal', 'lequal', 'greater', 'notequal', 'gequal', 'always'} or None
            ``None`` disables the depth test (and depth writes).
        depth_write : bool
            Depth mask while drawing.
        clear_color : 4 floats
        clear_depth : float
        read_depth : bool
            Also return the depth buffer.
        clear : bool
            Clear before drawing (``False`` accumulates over earlier draws).

        Returns
        -------
        color : ndarray, (H, W, 4) uint8
            Row 0 at the top.
        depth : ndarray, (H, W) float32 or None
            Window depth in [0, 1], row 0 at the top, if ``read_depth``.
        """
        moderngl = _import_moderngl()
        ctx = self.ctx
        fbo = self.fbo
        fbo.use()
        fbo.viewport = (0, 0, self.width, self.height)
        ctx.disable(moderngl.BLEND)
        ctx.scissor = None

        if cull not in ("none", "back", "front"):
            raise ValueError(f"cull must be 'none', 'back' or 'front', got {cull!r}")
        if front_face not in ("ccw", "cw"):
            raise ValueError(f"front_face must be 'ccw' or 'cw', got {front_face!r}")
        if cull == "none":
            ctx.disable(moderngl.CULL_FACE)
        else:
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = cull
        ctx.front_face = front_face

        if clear:
            fbo.depth_mask = True
            fbo.color_mask = (True, True, True, True)
            r, g, b, a = clear_color
            fbo.clear(r, g, b, a, depth=clear_depth)

        if depth_func is None or not self.has_depth:
            ctx.disable(moderngl.DEPTH_TEST)
        else:
            if depth_func not in _DEPTH_FUNCS:
                raise ValueError(f"depth_func must be one of {sorted(_DEPTH_FUNCS)} or None, got {depth_func!r}")
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = _DEPTH_FUNCS[depth_func]
        fbo.depth_mask = bool(depth_write)

        self.set_uniforms(handle.program, uniforms)
        if handle.vertices > 0:
            handle.vao.render(moderngl.TRIANGLES, vertices=handle.vertices)
        fbo.depth_mask = True
        return self.read(read_depth)

    def read(self, read_depth: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """Read back the framebuffer (resolving MSAA first), row 0 at the top.

        Returns
        -------
        color : ndarray, (H, W, 4) uint8
        depth : ndarray, (H, W) float32 or None
        """
        if self.samples > 0:
            self.ctx.copy_framebuffer(self.resolve_fbo, self.fbo)
        src = self.resolve_fbo
        vp = (0, 0, self.width, self.height)
        raw = src.read(viewport=vp, components=4, alignment=1)
        color = np.frombuffer(raw, dtype=np.uint8).reshape(self.height, self.width, 4)[::-1].copy()
        depth = None
        if read_depth:
            if not self.has_depth:
                raise ValueError("read_depth=True needs a renderer created with depth=True")
            rawd = src.read(viewport=vp, components=1, attachment=-1, alignment=1, dtype="f4")
            depth = np.frombuffer(rawd, dtype=np.float32).reshape(self.height, self.width)[::-1].copy()
        return color, depth

    def render(
        self,
        program: "moderngl.Program",
        buffers: Mapping[str, np.ndarray],
        indices: np.ndarray | None,
        uniforms: Mapping[str, Any] | None = None,
        **state: Any,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Upload, draw and read back in one call (``prepare`` + ``draw``).

        ``state`` takes the keyword arguments of :meth:`draw` (``cull``,
        ``front_face``, ``depth_func``, ``depth_write``, ``clear_color``,
        ``clear_depth``, ``read_depth``, ``clear``).
        """
        handle = self.prepare(program, buffers, indices)
        try:
            return self.draw(handle, uniforms, **state)
        finally:
            handle.release()

    def release(self) -> None:
        """Free every GL object and the context."""
        for p in self._programs.values():
            p.release()
        self._programs.clear()
        if self.resolve_fbo is not self.fbo:
            self.resolve_fbo.release()
        self.fbo.release()
        for a in self._attachments:
            a.release()
        self._attachments = []
        self.ctx.release()

    def __enter__(self) -> "GLRenderer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


_RENDERERS: dict[tuple[int, int, bool, int], GLRenderer] = {}


def get_renderer(width: int, height: int, depth: bool = True, samples: int = 0) -> GLRenderer:
    """Module-level cached :class:`GLRenderer` per ``(width, height, depth, samples)``."""
    key = (int(width), int(height), bool(depth), int(samples))
    r = _RENDERERS.get(key)
    if r is None:
        r = GLRenderer(*key)
        _RENDERERS[key] = r
    return r


def render_clip_space(
    width: int,
    height: int,
    pos_clip: np.ndarray,
    indices: np.ndarray | None,
    colors: np.ndarray | None = None,
    *,
    samples: int = 0,
    **state: Any,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Rasterize clip-space triangles with a pass-through shader.

    Parameters
    ----------
    width, height : int
    pos_clip : ndarray, (n, 4)
        Clip-space positions (``gl_Position = in_pos``).
    indices : ndarray, (m, 3) or None
    colors : ndarray, (n, 4) float, optional
        Per-vertex colours interpolated as a varying (white if omitted).
    samples : int
        MSAA samples of the cached renderer.
    **state
        Keyword arguments of :meth:`GLRenderer.draw`.

    Returns
    -------
    color : ndarray, (H, W, 4) uint8
    depth : ndarray, (H, W) float32 or None
    """
    pos = np.asarray(pos_clip, dtype=np.float32)
    if pos.ndim != 2 or pos.shape[1] != 4:
        raise ValueError(f"pos_clip must be (n, 4), got {pos.shape}")
    if colors is None:
        col = np.ones((pos.shape[0], 4), dtype=np.float32)
    else:
        col = np.asarray(colors, dtype=np.float32)
    r = get_renderer(width, height, True, samples)
    prog = r.program(PASSTHROUGH_VS, PASSTHROUGH_FS)
    return r.render(prog, {"in_pos": pos, "in_color": col}, indices, **state)
