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
  A ``pyraster.Texture`` (2D) goes to a ``sampler2D`` uniform: :meth:`GLRenderer.texture`
  uploads the very texels pyraster samples (every mip level, rounded to RGBA8) with the
  same filter and wrap modes, and :meth:`GLRenderer.draw` binds it to a texture unit.
- Fixed-function state: culling, front face, depth function / write, clear
  values, blending (a ``pyraster.Blend``; off by default); the viewport is the
  whole framebuffer.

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
llvmpipe (LLVM 15.0.6, 256 bits), single-sampled RGBA8 + D24 FBO as above.
Image coordinates: row 0 at the top, x to the right, y DOWN; pixel (px, py)
has its centre at (px + 0.5, py + 0.5), ``x_win = (x_ndc + 1) * W / 2``,
``y_down = (1 - y_ndc) * H / 2``; GL's own window y is ``y_gl = H - y_down``.
Experiments: 8x8/16x16/64x32/100x60 framebuffers, each triangle drawn in both
vertex orders; "model" = the numpy re-implementation of rules 1-4 (+7, 8).

1. Tie rule: a pixel whose centre lies exactly on an edge (after snapping,
   rule 4) is drawn iff the edge is a LEFT edge, or a horizontal BOTTOM edge
   (interior ABOVE it), in image coordinates -- GL's top-left rule stated in
   y-up window space.  With n the edge normal pointing into the triangle
   (image coords, y down): drawn iff ``n_x > 0 or (n_x == 0 and n_y < 0)``.
   A centre exactly on a vertex is drawn iff both edges there own it.
   - horizontal edge y = 4.5 through row-4 centres: triangle below it (its
     top edge) -> row 4 not drawn; triangle above it (bottom edge) -> drawn.
2. - vertical edge x = 4.5: triangle to its right (left edge) -> column 4
     drawn; triangle to its left (right edge) -> column 4 not drawn.
3. - sloped edges through centres: y = x with interior x > y (n = (+,-)):
     14/14 inner on-edge centres drawn; interior x < y: 0/14.  x + y = 16,
     interior below-right (n = (+,+)): drawn; above-left: not.  Lines of
     slope 2 and 1/2: drawn iff the interior is to the right (n_x > 0).
4. Snapping: vertices go to fixed point with 8 fractional bits, ROUND HALF
   TO EVEN, on GL window coords: ``X = rint(x_win * 256)``,
   ``Y_gl = rint(y_gl * 256)`` (llvmpipe snaps ``x - 0.5``; same result).
   As 256*H is even, ``Y_down = 256*H - Y_gl = rint(y_down * 256)`` when
   y_down is computed exactly from the float32 y_gl.  Coverage is then the
   exact integer edge functions at centres (256*px + 128, 256*py + 128) plus
   rule 1; zero snapped area draws nothing.
   - vertical left edge at centre + d: d = +1/1024, +1/600, +1/512 -> column
     drawn (snapped onto the centre); d = +1/512 + 2**-20, +1/300, +1/256 ->
     not drawn (snapped to centre + 1/256).  Horizontal top edge at
     centre + d: d = -1/512, -1/600 -> row not drawn (on the centre);
     d = -1/512 - 2**-20, -1/300 -> drawn.  Columns 4 and 5, rows 4 and 5.
   - half-even, not half-up/down: edge (1151/256, 3.5) -> (1153.5/256, 5.5),
     interior right: x = 1153.5/256 snaps to 1154/256, so pixel (4, 4) is
     not drawn (half-down would put its centre on the edge -> drawn).  In y:
     top edge (3.5, 1150.5/256) -> (5.5, 1153/256): drawn, as half-even on
     y_gl predicts.
   - model vs llvmpipe: 0 differing pixels over 4,500 random in-viewport
     triangles (vertices on 1/2, 1/512, 1/4096 grids, 64x32) + 500 tiny ones.
5. Winding: coverage is identical for CCW and CW vertex order (asserted in
   every experiment above; cull='none').  Faces are GL's: with
   front_face='ccw', front = counter-clockwise in y-up GL window space =
   counter-clockwise as seen in the returned image = NEGATIVE image-coords
   area ``(x1-x0)*(y2-y0) - (x2-x0)*(y1-y0)``.  (2,2),(12,2),(2,12) (image
   coords, clockwise on screen) is culled by cull='back', front_face='ccw'
   and drawn by cull='front' or front_face='cw'.  For draws needing no
   clipping, the sign of the snapped fixed-point area decides (30/30
   near-degenerate triangles whose float and fixed area signs disagree).
6. Depth: ``z_win = fma(f32(z_clip * f32(1/w)), 0.5, 0.5)`` in float32
   (gl_FragCoord.z of constant planes equals it exactly: z_ndc 0 -> 0.5,
   0.5 -> 0.75, -0.5 -> 0.25).  z_ndc = -1 and +1 exactly are inside (drawn,
   read 0.0 / 1.0); the next float outside is clipped.  The D24 buffer stores
   ``q = rint_half_even(f32(z_win * 16777215))`` (f32 products 4589107.5 ->
   4589108, 6203590.5 -> 6203590), read back as f32(q / 16777215): a z_ndc = 0
   plane reads 0.50000006 (q = 8388608), not 0.5.  The depth TEST compares
   the 24-bit integers: z_win 0.29999998 after 0.30000001 (both q = 5033164)
   fails 'less', passes 'lequal'/'equal'.  Sloped planes: z is the plane
   through the UNSNAPPED float window positions, evaluated at pixel centres,
   within 8.4e-7 of the exact plane (<= 15 D24 steps, mean 0.7) -- close, not
   bit-reproducible (the snapped-vertex plane is off by up to 3e-3).
   Colour: ``byte = rint_half_even(f32(clamp(c, 0, 1) * 255))``, exact on
   65,536 float32 inputs incl. every (k+0.5)/255 and +-4 ulps (half-up:
   131 wrong, truncation: 32,892 wrong).  0.5 -> 128, 0.25 -> 64,
   0.75 -> 191, 1/255 -> 1, 128/255 -> 128; f32((k+0.5)/255), whose f32
   product is exactly k + 0.5, gives the even one (k = 0 -> 0, 1 -> 2,
   127 -> 128, 200 -> 200, 254 -> 254); 1-2 ulps above gives k + 1.
   A constant varying stays exact (0.1 -> 26, 1/3 -> 85).
7. Vertex -> window (vertices that need no clipping):
   ``x_win = fma(f32(x_clip * f32(1/w)), W/2, W/2)``, same for y_gl with H:
   multiply by the reciprocal (designed tie cases: 300/300 agree,
   x_clip / w: 0/300) and a FUSED multiply-add (designed cases at W = 100:
   300/300 agree, unfused: 23/300).
8. Clipping: no guard band.  A triangle with any vertex outside
   -w <= x, y, z <= w is clipped in clip space, float32, unfused: planes in
   the order x <= w, x >= -w, y <= w, y >= -w, z >= -w, z <= w, distance
   dp = w - x, w + x, ...; a vertex is out iff dp < 0; a new vertex is
   ``A + t * (B - A)`` with A the endpoint with the smaller |dp| (the inside
   one on a tie), t = dp_A / (dp_A - dp_B); new vertices get UNFUSED
   ``(x * (1/w)) * (W/2) + W/2``; the polygon is fanned as
   (v[i-1], v[i], v[0]), each fan triangle rasterized by rules 1-4.  Model:
   0 differing triangles in 19,300: 9,000 at 64x32, w = 1, vertices up to
   500 px off-screen; 6,000 at 100x60, random w in [0.3, 4]; 4,000 with z
   outside [-w, w] and/or w < 0; 300 at 1920x1080 and 333x217.
   Without it 2-4% of such triangles differ by a pixel within 0.002 px of an
   edge.  Unfused vs fused clip projection: 20/20 designed cases unfused;
   "nearer endpoint" vs "always from the outside one": 1/1 designed case.
   Culling of clipped triangles: each fan triangle (v0, v1, v2) =
   (v[i-1], v[i], v[0]) must ALSO pass the draw module's float32 test
   ``det = (x0-x2)*(y1-y2) - (y0-y2)*(x1-x2)`` on x_win, y_gl (det > 0 is
   CCW; det == 0 is dropped), besides the fixed-point area (80/80
   near-degenerate cases).  That float test applies to every triangle of a
   draw in which any vertex needed clipping: a near-degenerate in-viewport
   triangle drawn with an off-screen one followed "both tests" in 30/30.  It
   only matters for near-degenerate triangles, and not at all with
   cull='none'.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Mapping, Sequence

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


def _current(method):
    """Run a GLRenderer method with its own context current: moderngl acts on whichever GL context
    is current, so with two renderers alive (two sizes) the other one's would be drawn into.
    Re-entrant: leaving a nested ``with ctx`` would leave no context current."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if getattr(self, "_in_context", False):
            return method(self, *args, **kwargs)
        with self.ctx:
            self._in_context = True
            try:
                return method(self, *args, **kwargs)
            finally:
                self._in_context = False
    return wrapper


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
    depth_format : {"depth24", "float32", "depth16"}
        The depth buffer's format, as pyraster's ``Framebuffer(depth=...)``.
    stencil : bool
        Attach an 8-bit stencil buffer too (with "depth24" or "float32" depth). With
        ``samples`` it is multisampled (a value per sample, as pyraster's); GL cannot read a
        multisampled stencil or depth buffer back, so only the resolved colour is read then.
    srgb : bool
        The colour attachments are ``GL_SRGB8_ALPHA8`` and draws run with
        ``GL_FRAMEBUFFER_SRGB`` enabled (encoded on write, blended in linear); read back as the
        stored (encoded) bytes.
    """

    def __init__(self, width: int, height: int, depth: bool = True, samples: int = 0,
                 depth_format: str = "depth24", stencil: bool = False, srgb: bool = False):
        self.width = int(width)
        self.height = int(height)
        self.has_depth = bool(depth)
        self.samples = int(samples)
        self.depth_format = depth_format
        self.has_stencil = bool(stencil)
        if depth_format not in _GL_DEPTH_FORMATS:
            raise ValueError(f"depth_format must be one of {sorted(_GL_DEPTH_FORMATS)}, got {depth_format!r}")
        raw = depth and (depth_format != "depth24" or stencil)
        if raw and ((samples and not stencil) or (stencil and depth_format not in _GL_DEPTH_STENCIL_FORMATS)):
            raise ValueError("other depth formats are single-sampled, and the stencil buffer needs "
                             f"depth24 or float32 depth (got samples={samples}, {depth_format})")
        self.srgb = bool(srgb)
        self.ctx = _create_context()
        ctx = self.ctx
        size = (self.width, self.height)
        self._attachments: list = []
        self._raw_depth = None  # the GL name of a depth(-stencil) renderbuffer made through _RawGL

        def color_buffer(samples):
            if self.srgb:
                return ctx.texture(size, 4, samples=samples, internal_format=_GL_SRGB8_ALPHA8)
            return ctx.renderbuffer(size, components=4, samples=samples)

        color = color_buffer(self.samples)
        depth_rb = ctx.depth_renderbuffer(size, samples=self.samples) if depth and not raw else None
        self._attachments += [color] + ([depth_rb] if depth_rb is not None else [])
        self.fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth_rb)
        self.gl = _RawGL()
        if self.samples > 0:
            rcolor = color_buffer(0)
            # none beside a raw depth-stencil buffer: the resolve's blit then skips depth
            rdepth = ctx.depth_renderbuffer(size) if depth and not raw else None
            self._attachments += [rcolor] + ([rdepth] if rdepth is not None else [])
            self.resolve_fbo = ctx.framebuffer(color_attachments=[rcolor], depth_attachment=rdepth)
        else:
            self.resolve_fbo = self.fbo
        if raw:  # last: leaving its ``with ctx`` releases the context moderngl's calls above need
            self._attach_raw_depth(depth_format, stencil)
        self.fbo.viewport = (0, 0, self.width, self.height)
        self._programs: dict[tuple[str, str], Any] = {}
        self._textures: dict[int, tuple[Any, Any]] = {}  # id(pyraster.Texture) -> (it, GL texture)

    def _attach_raw_depth(self, depth_format: str, stencil: bool) -> None:
        import ctypes

        gl = self.gl
        name = ctypes.c_uint()
        with self.ctx:
            gl.GenRenderbuffers(1, ctypes.addressof(name))
            gl.BindRenderbuffer(0x8D41, name.value)  # GL_RENDERBUFFER
            fmt = (_GL_DEPTH_STENCIL_FORMATS if stencil else _GL_DEPTH_FORMATS)[depth_format]
            if self.samples:
                gl.RenderbufferStorageMultisample(0x8D41, self.samples, fmt, self.width, self.height)
            else:
                gl.RenderbufferStorage(0x8D41, fmt, self.width, self.height)
            gl.BindFramebuffer(0x8D40, self.fbo.glo)  # GL_FRAMEBUFFER
            # GL_DEPTH_STENCIL_ATTACHMENT or GL_DEPTH_ATTACHMENT
            gl.FramebufferRenderbuffer(0x8D40, 0x821A if stencil else 0x8D00, 0x8D41, name.value)
        self._raw_depth = name

    # ------------------------------------------------------------------ info
    @property
    def renderer_name(self) -> str:
        """The ``GL_RENDERER`` string (e.g. ``'llvmpipe (LLVM 15.0.6, 256 bits)'``)."""
        return self.ctx.info["GL_RENDERER"]

    # -------------------------------------------------------------- programs
    @_current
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


    # -------------------------------------------------------------- textures
    @_current
    def texture(self, tex: Any) -> "moderngl.Texture":
        """The GL texture holding ``tex`` (a 2D ``pyraster.Texture``), uploaded on first use.

        Every level of ``tex`` (its mip chain when it has one) is uploaded as RGBA8 when the
        base level's float32 texels are all 8-bit values (every uint8 image, and sRGB
        textures: levels rounded from the float32 texels pyraster samples), else as RGBA32F
        (float data: HDR environment maps, lookup tables), so both renderers filter the same
        texels; the filter (``linear`` with mipmaps is LINEAR_MIPMAP_LINEAR,
        ``nearest`` with mipmaps NEAREST_MIPMAP_NEAREST) and the wrap modes are the texture's.

        Parameters
        ----------
        tex : pyraster.Texture
            A 2D texture with wrap modes ``repeat`` or ``clamp`` (moderngl cannot set mirrored
            repeat).

        Returns
        -------
        moderngl.Texture
            Owned by this renderer (released with it).
        """
        moderngl = _import_moderngl()
        got = self._textures.get(id(tex))
        if got is not None and got[0] is tex:
            return got[1]
        if getattr(tex, "dims", None) != 2:
            raise ValueError(f"only 2D pyraster.Texture objects can be uploaded, got {tex!r}")
        if any(w not in ("repeat", "clamp") for w in tex.wrap):
            raise ValueError(f"moderngl sets only repeat or clamp wrap modes, got {tex.wrap}")
        srgb = bool(getattr(tex, "srgb", False))
        exact8 = srgb or _is_8bit(tex, 0)  # an 8-bit image; its mip levels are rounded as GL's
        levels = [_level_rgba8(tex, k) if exact8 else _level_f32(tex, k) for k in range(len(tex.levels))]
        w, h = tex.size
        gtex = self.ctx.texture((w, h), 4, levels[0].tobytes(), alignment=1,
                                dtype="f1" if exact8 else "f4",
                                internal_format=_GL_SRGB8_ALPHA8 if srgb else None)
        if len(levels) > 1:
            gtex.build_mipmaps()  # allocates the chain; its contents are replaced by pyraster's
            for k in range(1, len(levels)):
                gtex.write(levels[k].tobytes(), level=k, alignment=1)
        lin, near = moderngl.LINEAR, moderngl.NEAREST
        if tex.mipmap:
            gtex.filter = ((moderngl.LINEAR_MIPMAP_LINEAR, lin) if tex.filter == "linear"
                           else (moderngl.NEAREST_MIPMAP_NEAREST, near))
        else:
            gtex.filter = (lin, lin) if tex.filter == "linear" else (near, near)
        gtex.repeat_x = tex.wrap[0] == "repeat"
        gtex.repeat_y = tex.wrap[1] == "repeat"
        self._textures[id(tex)] = (tex, gtex)
        return gtex

    @_current
    def bind_textures(self, program: "moderngl.Program",
                      uniforms: Mapping[str, Any] | None) -> tuple[dict, list]:
        """Bind the ``pyraster.Texture`` values of ``uniforms`` to texture units 0, 1, ... (in the
        order given) and point the program's samplers of those names at them.

        Returns
        -------
        rest : dict
            The other uniforms, for :meth:`set_uniforms`.
        bound : list of moderngl.Texture
            The GL textures by unit: a caller drawing with other textures in between binds them
            again with ``bound[k].use(k)``.
        """
        rest, bound = {}, []
        for name, value in (uniforms or {}).items():
            if not _is_texture(value):
                rest[name] = value
                continue
            gtex = self.texture(value)
            gtex.use(len(bound))
            if name in program:
                program[name].value = len(bound)
            bound.append(gtex)
        return rest, bound

    # -------------------------------------------------------------- geometry
    @_current
    def prepare(
        self,
        program: "moderngl.Program",
        buffers: Mapping[str, np.ndarray],
        indices: np.ndarray | None,
        per_instance: Sequence[str] = (),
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
        per_instance : names in ``buffers``
            Attributes with one row per instance (moderngl's ``"/i"`` format: divisor 1), for
            :meth:`draw`'s ``instances``; they may have any number of rows.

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
            if name in per_instance:
                buf = ctx.buffer(a.tobytes())
                owned.append(buf)
                content.append((buf, fmt + "/i", name))
                continue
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
        with program.ctx:  # the program's own context must be current (see _current)
            GLRenderer._write_uniforms(program, uniforms)

    @staticmethod
    def _write_uniforms(program: "moderngl.Program", uniforms: Mapping[str, Any]) -> None:
        for name, value in uniforms.items():
            if name not in program:
                continue
            u = program[name]
            gl_type = getattr(u, "gl_type", None)
            if _is_texture(value):
                raise TypeError(f"uniform {name!r} is a texture: bind it with GLRenderer.bind_textures "
                                "(GLRenderer.draw does)")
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
    @_current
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
        blend: Any = None,
        primitive: str = "triangles",
        point_size: float = 1.0,
        line_width: float = 1.0,
        viewport: tuple[int, int, int, int] | None = None,
        scissor: tuple[int, int, int, int] | None = None,
        polygon_offset: tuple[float, float] | None = None,
        depth_clamp: bool = False,
        stencil: Any = None,
        clear_stencil: int = 0,
        instances: int | None = None,
        program_point_size: bool = False,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Clear, draw a prepared vertex array (any of GL's modes but the adjacency ones) and read
        back.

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
        blend : pyraster.Blend or None
            Blend state (``glBlendFuncSeparate``, ``glBlendEquationSeparate``); ``None`` is off.
            moderngl cannot set ``glBlendColor``, so a constant colour other than GL's default
            (0, 0, 0, 0) raises ``ValueError``.
        primitive : str
            The GL mode: 'triangles', 'triangle_strip', 'triangle_fan', 'points', 'lines',
            'line_strip' or 'line_loop'. moderngl keeps primitive restart on with the largest index
            (0xFFFFFFFF for the 4-byte indices of :meth:`prepare`).
        point_size : float
            ``glPointSize`` for "points" (the shader does not write gl_PointSize).
        line_width : float
            ``glLineWidth`` for the line modes.
        viewport, scissor : (x, y, width, height), optional
            ``glViewport`` and ``glScissor`` (enabling the scissor test), with ``y`` counted from
            the top row as ``pyraster.draw``'s (converted here to GL's bottom-left origin).
        polygon_offset : (factor, units), optional
            ``glPolygonOffset`` (moderngl enables GL_POLYGON_OFFSET_FILL, _LINE and _POINT).
        depth_clamp : bool
            ``glEnable(GL_DEPTH_CLAMP)``.
        stencil : pyraster.Stencil, optional
            The stencil test and operations per face (``glStencilFuncSeparate``,
            ``glStencilOpSeparate``, ``glStencilMaskSeparate``); needs ``stencil=True``.
            :meth:`read_stencil` reads the buffer back.
        clear_stencil : int
            The stencil clear value (when ``clear``).
        instances : int, optional
            ``glDrawArraysInstanced`` / ``glDrawElementsInstanced`` with this many instances
            (per-instance attributes: :meth:`prepare`'s ``per_instance``).
        program_point_size : bool
            Enable GL_PROGRAM_POINT_SIZE: the vertex shader's ``gl_PointSize`` sizes each point
            instead of ``point_size``.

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
        def gl_rect(r):
            x, y, w, h = r
            return (x, self.height - y - h, w, h)

        fbo.viewport = (0, 0, self.width, self.height) if viewport is None else gl_rect(viewport)
        (ctx.enable_direct if self.srgb else ctx.disable_direct)(_GL_FRAMEBUFFER_SRGB)
        ctx.disable(moderngl.BLEND)
        ctx.scissor = None
        if blend is not None:
            if blend.uses_constant() and tuple(blend.color) != (0.0, 0.0, 0.0, 0.0):
                raise ValueError("moderngl cannot set glBlendColor: only the default constant "
                                 "colour (0, 0, 0, 0) can be compared")
            ctx.enable(moderngl.BLEND)
            ctx.blend_func = tuple(_GL_BLEND_FACTORS[f] for f in (blend.src_rgb, blend.dst_rgb,
                                                                  blend.src_alpha, blend.dst_alpha))
            ctx.blend_equation = (_GL_BLEND_EQUATIONS[blend.equation_rgb],
                                  _GL_BLEND_EQUATIONS[blend.equation_alpha])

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
            if self._raw_depth is not None:  # moderngl does not know the depth-stencil buffer
                self.gl.DepthMask(1)
                self.gl.StencilMaskSeparate(0x0408, 0xFF)  # GL_FRONT_AND_BACK
                self.gl.ClearDepth(float(clear_depth))
                self.gl.ClearStencil(int(clear_stencil))
                self.gl.Clear(0x0100 | (0x0400 if self.has_stencil else 0))
        if scissor is not None:
            fbo.scissor = gl_rect(scissor)

        if depth_func is None or not self.has_depth:
            ctx.disable(moderngl.DEPTH_TEST)
        else:
            if depth_func not in _DEPTH_FUNCS:
                raise ValueError(f"depth_func must be one of {sorted(_DEPTH_FUNCS)} or None, "
                                 f"got {depth_func!r}")
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = _DEPTH_FUNCS[depth_func]
        fbo.depth_mask = bool(depth_write)

        if uniforms:
            uniforms, _ = self.bind_textures(handle.program, uniforms)
            self._write_uniforms(handle.program, uniforms)  # already in this context
        modes = {"triangles": moderngl.TRIANGLES, "triangle_strip": moderngl.TRIANGLE_STRIP,
                 "triangle_fan": moderngl.TRIANGLE_FAN, "points": moderngl.POINTS,
                 "lines": moderngl.LINES, "line_strip": moderngl.LINE_STRIP,
                 "line_loop": moderngl.LINE_LOOP}
        if primitive not in modes:
            raise ValueError(f"primitive must be one of {sorted(modes)}, got {primitive!r}")
        self._fixed_state(polygon_offset, depth_clamp, stencil)
        if program_point_size:
            ctx.enable(moderngl.PROGRAM_POINT_SIZE)  # the vertex shader's gl_PointSize
        else:
            ctx.disable(moderngl.PROGRAM_POINT_SIZE)  # the size is glPointSize's
        ctx.point_size = float(point_size)
        ctx.line_width = float(line_width)
        count = 1 if instances is None else int(instances)
        if handle.vertices > 0 and count > 0:
            handle.vao.render(modes[primitive], vertices=handle.vertices, instances=count)
        fbo.scissor = None
        fbo.depth_mask = True
        self._fixed_state(None, False, None)
        return self.read(read_depth)

    def _fixed_state(self, polygon_offset, depth_clamp: bool, stencil: Any) -> None:
        """Polygon offset, depth clamping and the stencil state of a draw (None, False, None:
        GL's defaults, as every draw leaves them)."""
        self.ctx.polygon_offset = (0.0, 0.0) if polygon_offset is None else tuple(map(float, polygon_offset))
        gl = self.gl
        (gl.Enable if depth_clamp else gl.Disable)(_GL_DEPTH_CLAMP)
        if stencil is None:
            gl.Disable(_GL_STENCIL_TEST)
            return
        if not self.has_stencil:
            raise ValueError("stencil= needs a renderer created with stencil=True")
        gl.Enable(_GL_STENCIL_TEST)
        for face, st in zip((_GL_FRONT, _GL_BACK), _stencil_faces(stencil)):
            gl.StencilFuncSeparate(face, _GL_STENCIL_FUNCS[st.func], int(st.ref), int(st.read_mask))
            gl.StencilOpSeparate(face, *(_GL_STENCIL_OPS[o] for o in (st.sfail, st.dpfail, st.dppass)))
            gl.StencilMaskSeparate(face, int(st.write_mask))

    @_current
    def read_stencil(self) -> np.ndarray:
        """The stencil buffer, (H, W) uint8, row 0 at the top."""
        if not self.has_stencil:
            raise ValueError("read_stencil needs a renderer created with stencil=True")
        if self.samples:
            raise ValueError("GL cannot read a multisampled stencil buffer back (glReadPixels)")
        out = np.zeros((self.height, self.width), np.uint8)
        self.fbo.use()
        self.gl.ReadPixels(0, 0, self.width, self.height, 0x1901, 0x1401, out.ctypes.data)
        return out[::-1].copy()

    @_current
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
            if self.samples and self._raw_depth is not None:
                raise ValueError("GL cannot read a multisampled depth-stencil buffer back")
            if self._raw_depth is not None:  # GL_DEPTH_COMPONENT as GL_FLOAT
                depth = np.zeros((self.height, self.width), np.float32)
                src.use()
                self.gl.ReadPixels(0, 0, self.width, self.height, 0x1902, 0x1406, depth.ctypes.data)
                return color, depth[::-1].copy()
            rawd = src.read(viewport=vp, components=1, attachment=-1, alignment=1, dtype="f4")
            depth = np.frombuffer(rawd, dtype=np.float32).reshape(self.height, self.width)[::-1].copy()
        return color, depth

    def render(
        self,
        program: "moderngl.Program",
        buffers: Mapping[str, np.ndarray],
        indices: np.ndarray | None,
        uniforms: Mapping[str, Any] | None = None,
        per_instance: Sequence[str] = (),
        **state: Any,
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Upload, draw and read back in one call (``prepare`` + ``draw``).

        ``state`` takes the keyword arguments of :meth:`draw` (``cull``,
        ``front_face``, ``depth_func``, ``depth_write``, ``clear_color``,
        ``clear_depth``, ``read_depth``, ``clear``).
        """
        handle = self.prepare(program, buffers, indices, per_instance)
        try:
            return self.draw(handle, uniforms, **state)
        finally:
            handle.release()

    def release(self) -> None:
        """Free every GL object and the context."""
        for p in self._programs.values():
            p.release()
        self._programs.clear()
        for _, gtex in self._textures.values():
            gtex.release()
        self._textures.clear()
        if self.resolve_fbo is not self.fbo:
            self.resolve_fbo.release()
        self.fbo.release()
        if self._raw_depth is not None:
            import ctypes

            with self.ctx:
                self.gl.DeleteRenderbuffers(1, ctypes.addressof(self._raw_depth))
            self._raw_depth = None
        for a in self._attachments:
            a.release()
        self._attachments = []
        self.ctx.release()

    def __enter__(self) -> "GLRenderer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


def _is_texture(value: Any) -> bool:
    """A pyraster.Texture, by its attributes: this module imports nothing of pyraster's."""
    return hasattr(value, "uniform") and hasattr(value, "levels") and hasattr(value, "mipmap")


def _level_f32(tex: Any, k: int) -> np.ndarray:
    """Level ``k`` of a 2D pyraster.Texture as (h, w, 4) float32 texels, rows bottom-up."""
    off, w, h, _ = (int(x) for x in tex.table[k])
    return np.ascontiguousarray(np.asarray(tex.data[4 * off:4 * (off + w * h)], np.float32).reshape(h, w, 4))


def _is_8bit(tex: Any, k: int) -> bool:
    """Whether level ``k``'s texels are all k / 255 values in [0, 1] (as float32 holds them)."""
    x = _level_f32(tex, k)
    q = np.rint(np.clip(x, 0.0, 1.0) * 255.0)
    return bool(np.array_equal((q / 255.0).astype(np.float32), x))


def _level_rgba8(tex: Any, k: int) -> np.ndarray:
    """Level ``k`` of a 2D pyraster.Texture as (h, w, 4) uint8, rows bottom-up (GL's order).

    ``tex.data`` holds every level's RGBA float32 texels, rows already from t = 0 upwards;
    ``tex.table`` row k is (offset in texels, w, h, d). An sRGB texture's texels (decoded to
    linear by pyraster) are encoded again, which gives back its 8-bit sRGB texels exactly."""
    x = _level_f32(tex, k).astype(np.float64)
    if getattr(tex, "srgb", False):
        c = np.clip(x[..., :3], 0.0, 1.0)
        x[..., :3] = np.where(c < 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)
    return np.ascontiguousarray(np.rint(np.clip(x, 0.0, 1.0) * 255.0).astype(np.uint8))


# GL enum values (moderngl passes them through; it names only some of them).
_GL_SRGB8_ALPHA8 = 0x8C43
_GL_FRAMEBUFFER_SRGB = 0x8DB9
_GL_BLEND_FACTORS = {
    "zero": 0, "one": 1, "src_color": 0x0300, "one_minus_src_color": 0x0301, "src_alpha": 0x0302,
    "one_minus_src_alpha": 0x0303, "dst_alpha": 0x0304, "one_minus_dst_alpha": 0x0305,
    "dst_color": 0x0306, "one_minus_dst_color": 0x0307, "src_alpha_saturate": 0x0308,
    "constant_color": 0x8001, "one_minus_constant_color": 0x8002, "constant_alpha": 0x8003,
    "one_minus_constant_alpha": 0x8004,
}
_GL_BLEND_EQUATIONS = {"add": 0x8006, "min": 0x8007, "max": 0x8008, "subtract": 0x800A,
                       "reverse_subtract": 0x800B}


# Depth-stencil renderbuffer formats (glRenderbufferStorage) of pyraster's depth formats, and of
# each with an 8-bit stencil buffer (GL has no 16-bit depth with stencil: D24S8 stands in, its
# stencil alone being compared).
_GL_DEPTH_FORMATS = {"depth24": 0x81A6, "float32": 0x8CAC, "depth16": 0x81A5}
_GL_DEPTH_STENCIL_FORMATS = {"depth24": 0x88F0, "float32": 0x8CAD}
_GL_STENCIL_FUNCS = {"never": 0x0200, "less": 0x0201, "equal": 0x0202, "lequal": 0x0203,
                     "greater": 0x0204, "notequal": 0x0205, "gequal": 0x0206, "always": 0x0207}
_GL_STENCIL_OPS = {"keep": 0x1E00, "zero": 0, "replace": 0x1E01, "incr": 0x1E02, "decr": 0x1E03,
                   "invert": 0x150A, "incr_wrap": 0x8507, "decr_wrap": 0x8508}
_GL_FRONT, _GL_BACK = 0x0404, 0x0405
_GL_DEPTH_CLAMP, _GL_STENCIL_TEST = 0x864F, 0x0B90


class _RawGL:
    """The few GL entry points moderngl does not wrap (depth formats other than its 24-bit one,
    the stencil buffer and its state, depth clamping), called through ctypes on the current
    context: EGL hands out core function pointers by name."""

    _SIGNATURES = {
        "glGenRenderbuffers": ("i", "p"), "glDeleteRenderbuffers": ("i", "p"),
        "glBindRenderbuffer": ("u", "u"), "glRenderbufferStorage": ("u", "u", "i", "i"),
        "glRenderbufferStorageMultisample": ("u", "i", "u", "i", "i"),
        "glBindFramebuffer": ("u", "u"), "glFramebufferRenderbuffer": ("u", "u", "u", "u"),
        "glReadPixels": ("i", "i", "i", "i", "u", "u", "p"), "glClearStencil": ("i",),
        "glClearDepth": ("d",), "glClear": ("u",), "glEnable": ("u",), "glDisable": ("u",),
        "glStencilFuncSeparate": ("u", "u", "i", "u"), "glStencilOpSeparate": ("u", "u", "u", "u"),
        "glStencilMaskSeparate": ("u", "u"), "glDepthMask": ("u",),
    }

    def __init__(self) -> None:
        import ctypes

        egl = ctypes.CDLL("libEGL.so.1")
        egl.eglGetProcAddress.restype = ctypes.c_void_p
        egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
        kinds = {"i": ctypes.c_int, "u": ctypes.c_uint, "d": ctypes.c_double, "p": ctypes.c_void_p}
        for name, sig in self._SIGNATURES.items():
            ptr = egl.eglGetProcAddress(name.encode())
            if not ptr:
                raise RuntimeError(f"EGL has no {name}")
            setattr(self, name[2:], ctypes.CFUNCTYPE(None, *(kinds[k] for k in sig))(ptr))


def _stencil_faces(stencil: Any) -> tuple:
    """(front, back) of a ``pyraster.Stencil``, read by attribute (nothing of pyraster is imported)."""
    return stencil.front, stencil.back


_RENDERERS: dict[tuple, GLRenderer] = {}


def get_renderer(width: int, height: int, depth: bool = True, samples: int = 0,
                 depth_format: str = "depth24", stencil: bool = False, srgb: bool = False) -> GLRenderer:
    """Module-level cached :class:`GLRenderer` per ``(width, height, depth, samples,
    depth_format, stencil, srgb)``."""
    key = (int(width), int(height), bool(depth), int(samples), str(depth_format), bool(stencil), bool(srgb))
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
    depth_format: str = "depth24",
    stencil_buffer: bool = False,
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
    depth_format : {"depth24", "float32", "depth16"}
    stencil_buffer : bool
        Whether the cached renderer has a stencil buffer (``get_renderer(..., stencil=True)``).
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
    r = get_renderer(width, height, True, samples, depth_format, stencil_buffer)
    prog = r.program(PASSTHROUGH_VS, PASSTHROUGH_FS)
    return r.render(prog, {"in_pos": pos, "in_color": col}, indices, **state)
