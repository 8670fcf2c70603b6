"""The draw call: validation, then the stages in order.

Stage: orchestration ("start reading here"). ``draw`` checks every input that will reach compiled
code into one ``DrawCall``, fetches the program variant from ``frontend/compiler.py``, then runs

    vertex kernel (generated) -> stages/assembly.py (clip, cull, set up) -> [stages/painter.py:
    drawing order, only with ``painter=``] -> stages/binning.py -> the tile kernel (generated
    from stages/raster.py: coverage, interpolation, fragment shader, depth test, blend, output
    writes) -> Framebuffer.resolve (anti-aliased framebuffers only)

Each stage takes and returns named containers (``Vertices``, ``assembly.Triangles``,
``binning.Bins``). Nothing is written to the framebuffer unless validation and compilation
succeed.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Mapping, NamedTuple, Optional, Sequence, Union

import numpy as np

from .frontend import compiler
from .frontend.compiler import State, Variant
from .frontend.program import Program
from .resources.render_textures import RenderTexture
from .stages import assembly, binning, inputs, lines, points, raster, scratch, warmup
from .stages import painter as painter_stage
from .targets.blend import Blend, as_blend
from .targets.framebuffer import K_NEAREST_OUTPUTS, Framebuffer
from .targets.stencil import Stencil, StencilFace, as_stencil

__all__ = ["DrawStats", "DrawCall", "Vertices", "draw"]

CLIP_DEPTHS = ("negative_one_to_one", "zero_to_one")  # glClipControl's depth modes
FRONT_FACES = ("ccw", "cw")
# clip coordinates with z' = 2z - w (how "zero_to_one" reaches assembly) back to the user's z
_GL_TO_ZERO_TO_ONE = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])
# built-in outputs that read the user's triangle (parent indices, clip positions) / the camera
_NEEDS_PARENT = {n for n, need in compiler.BUILTIN_NEEDS.items() if "pid" in need}
_NEEDS_PROJECTION = {n for n, need in compiler.BUILTIN_NEEDS.items() if need & {"dlin", "normal"}}


@dataclasses.dataclass
class DrawStats:
    """What one draw did. Every input triangle is counted in exactly one of the first six fields
    after ``triangles``, except that clipped ones may also produce zero to several triangles."""
    triangles: int = 0  # input triangles
    drawn: int = 0  # triangles sent to the rasterizer (clipping may split one into several)
    clipped: int = 0  # input triangles that crossed a clip plane
    culled: int = 0
    degenerate: int = 0  # zero area after snapping
    nonfinite: int = 0  # dropped: NaN or inf in a position or varying
    outside: int = 0  # entirely outside the view volume or the framebuffer
    fragments: int = 0  # fragments that passed every test and were written
    compiled: bool = False  # this draw generated and compiled a new variant
    # painter="exact" (see painter.py): the user's triangle indices of each cycle or intersection
    # found, the triangles that splitting added (also counted in ``drawn``), the candidate pairs
    # tested and the occlusion edges found (summed over the rounds of splitting)
    cycles: tuple = ()
    splits: int = 0
    painter_pairs: int = 0
    painter_edges: int = 0

    def count_setup(self, counts: np.ndarray) -> None:
        """Count what assembly did with the input triangles: ``counts[s]`` had status
        ``assembly.ST_s`` (``Triangles.status_counts``)."""
        self.clipped = int(counts[assembly.ST_CLIPPED])
        self.culled = int(counts[assembly.ST_CULLED])
        self.degenerate = int(counts[assembly.ST_DEGENERATE])
        self.nonfinite = int(counts[assembly.ST_NONFINITE])
        self.outside = int(counts[assembly.ST_OUTSIDE])


@dataclasses.dataclass(frozen=True)
class DrawCall:
    """One draw, validated and converted: everything the stages read."""
    framebuffer: Framebuffer
    program: Program
    attributes: dict  # name -> (n,) or (n, c) float64, every attribute given
    attr_spec: tuple  # (name, width) of the attributes the vertex shader reads, in kernel order
    indices: np.ndarray  # (m, 3) int64 in [0, n)
    uniforms: dict  # name -> value as shaders see it, the uniforms the shaders read
    state: State  # the per-pixel state: part of the compiled variant's key
    cull: int  # assembly.CULL_*
    front_ccw: bool
    painter: Optional[str]
    painter_key: str
    on_cycle: str
    zero_to_one: bool  # clip_depth="zero_to_one"
    builtins: frozenset  # the built-in outputs written
    inv_proj: np.ndarray  # (4, 4) inverse projection (zeros unless a built-in needs it)
    draw_id: int
    point_size: Optional[float] = None  # pixels, for primitive="points" (then indices is (m, 1))
    line_width: Optional[float] = None  # pixels, for the line modes (then indices is (m, 2))
    viewport: Optional[tuple] = None  # (x, y, w, h) rendered pixels, y from the top; None: all
    scissor: Optional[tuple] = None  # (x0, y0, x1, y1) inclusive rendered pixels; None: all
    offset: Optional[np.ndarray] = None  # polygon offset: (factor, r * units, units) float64
    depth_clamp: bool = False  # GL_DEPTH_CLAMP: no near/far clipping (triangles)
    stencil: Optional[Stencil] = None
    instance_vertices: int = 0  # the vertices of one instance (rows of a per-vertex attribute)
    instances: int = 1
    divisors: dict = dataclasses.field(default_factory=dict)  # name -> divisor, per-instance ones
    nprim: int = 0  # primitives per instance: gl_PrimitiveID and triangle_id count modulo it
    point_lower_left: bool = False  # gl_PointCoord's origin is GL_LOWER_LEFT
    # points and lines drawn as triangle pairs: (T,) the point's or segment's index (in the
    # instanced list) of each expanded triangle, the kernel's indices' 4th column (gl_PrimitiveID)
    primitive_ids: Optional[np.ndarray] = None

    @property
    def vertices(self) -> int:
        """Vertices shaded: those of one instance times the instances."""
        return self.instance_vertices * self.instances

    @property
    def size(self) -> tuple[int, int]:
        """The rendered width and height: f times the framebuffer's when supersampled."""
        f = self.framebuffer.supersample
        return self.framebuffer.width * f, self.framebuffer.height * f


class Vertices(NamedTuple):
    """The vertex stage's output."""
    pos_clip: np.ndarray  # (n, 4) float64 clip-space positions (z' = 2z - w for "zero_to_one")
    var: np.ndarray  # (n, k) float64 the varyings the fragment shader reads, flattened


def draw(framebuffer: Framebuffer, program: Program, attributes: Mapping[str, Any],
         indices: Any = None, uniforms: Optional[Mapping[str, Any]] = None, *,
         cull: str = "none", front_face: str = "ccw", depth_func: Optional[str] = "less",
         depth_write: bool = True, color_mask: Sequence[bool] = (True, True, True, True),
         blend: Union[None, str, Blend] = None, painter: Optional[str] = None,
         painter_key: str = "far", on_cycle: str = "split",
         clip_depth: str = "negative_one_to_one", outputs: Optional[Sequence[str]] = None,
         draw_id: int = 0, projection: Optional[Any] = None, primitive: str = "triangles",
         restart_index: Optional[int] = None, point_size: float = 1.0,
         line_width: float = 1.0, viewport: Optional[Sequence[int]] = None,
         scissor: Optional[Sequence[int]] = None,
         polygon_offset: Optional[Sequence[float]] = None, depth_clamp: bool = False,
         stencil: Union[None, Stencil, StencilFace] = None, instances: Optional[int] = None,
         point_coord_origin: str = "upper_left") -> DrawStats:
    """Draw triangles into ``framebuffer``.

    Parameters
    ----------
    framebuffer : Framebuffer
    program : Program
    attributes : mapping of str to array, each (n,) or (n, c), or a trimesh.Trimesh
        Per-vertex inputs; the vertex shader reads ``a.NAME`` (a float, or a c-tuple). A trimesh
        mesh gives ``position``, ``normal`` and, when it has them, ``uv`` and ``color`` (see
        ``pyraster.meshes.from_trimesh``), and its faces as the default ``indices``.
    indices : (m, 3) or (3m,) int array, optional
        Triangles as vertex indices; None draws vertices (0, 1, 2), (3, 4, 5), ... For a strip
        or fan, the flat sequence of its vertex indices; None takes the vertices in order.
    uniforms : mapping of str to value, optional
        Read by shaders as ``u.NAME``: numbers, tuples, matrices (arrays up to 4x4, passed as tuples
        of rows) or larger arrays.
    cull : {"none", "back", "front"}
    front_face : {"ccw", "cw"}
        Winding of front faces in OpenGL's window coordinates (y up), as ``glFrontFace``.
    depth_func : {"less", "lequal", "greater", "gequal", "equal", "notequal", "always", "never"} or None
        Depth comparison (incoming vs stored); None disables the depth test and depth writes.
    depth_write : bool
    color_mask : four bools
        Which of R, G, B, A of the colour attachment are written.
    blend : None, {"alpha", "premultiplied", "additive", "min", "max"} or Blend
        How the fragment's colour combines with the stored one (after the depth test); None
        overwrites. The names are presets of ``pyraster.Blend`` (``blend.PRESETS``): "alpha" is
        straight-alpha "over" (RGB: src_alpha, one_minus_src_alpha; alpha: one,
        one_minus_src_alpha), "premultiplied" is "over" for colours multiplied by their alpha
        (one, one_minus_src_alpha), "additive" (one, one), "min" and "max" per channel.
    painter : None, "sort" or "exact"
        Hidden surfaces by drawing order (``pyraster.painter``), after clipping and culling:
        triangles are drawn back to front, for overwriting without a depth buffer or for
        blending translucent ones. "sort" orders by ``painter_key`` (fast, wrong where a
        triangle farther by the key is in front of another); "exact" builds the occlusion graph
        of overlapping triangles and sorts it topologically (the z-buffer's image, ties aside).
        The depth test, if set, still runs. Nearer means smaller window depth, or larger when
        ``depth_func`` is "greater" or "gequal" (reversed-Z). "exact" needs ``samples=1``
        (supersampling works); "sort", an order only, works with MSAA too.
    painter_key : "far" or "centroid"
        The sort key: a triangle's farthest vertex depth, or its centroid's.
    on_cycle : "split", "zbuffer" or "error"
        For "exact", when triangles form a cycle or intersect (no order exists; ``stats.cycles``
        names them either way): split them along one another's plane until an order exists,
        draw each cycle's triangles together and let the depth test resolve them (needs
        ``depth_func``), or raise ``pyraster.painter.CycleError`` before anything is drawn.
    clip_depth : {"negative_one_to_one", "zero_to_one"}
        ``glClipControl``'s depth mode. OpenGL's default keeps -w <= z <= w (near plane
        z >= -w) and maps window depth as z_w = z_ndc / 2 + 1/2; "zero_to_one" (Direct3D's and
        Vulkan's convention) keeps 0 <= z <= w (near plane z >= 0) and uses z_w = z_ndc. With
        ``scene.perspective(..., reversed_z=True)``, ``Framebuffer.clear(depth=0.0)`` and
        ``depth_func="greater"`` it gives reversed-Z, whose float32 depth keeps its precision
        far from the near plane.
    outputs : sequence of str, optional
        What this draw writes, each into the framebuffer attachment of the same name (default:
        the fragment shader's outputs, ``("color",)`` for a plain shader). A name is one of the
        fragment shader's outputs or a built-in, computed without any shader code:

        - ``triangle_id`` (r32i): the index of the input triangle (a row of ``indices``); pieces
          of a clipped triangle keep their parent's index. -1 where nothing was drawn.
        - ``draw_id`` (r32i): the ``draw_id`` argument.
        - ``depth_linear`` (r32f): eye-space depth in scene units, -z_eye of the surface point
          (``projection`` required): the inverse projection of the pixel's NDC position, so
          right for perspective, orthographic and off-axis cameras. +inf where nothing was drawn.
        - ``depth_window`` (r32f): window depth in [0, 1] (what a float32 depth buffer holds);
          ``depth_ndc`` (r32f): 2 * depth_window - 1.
        - ``normal`` (rgb32f): the eye-space unit face normal (``projection`` required), from
          the input triangle's vertices in their given order, (e1 - e0) x (e2 - e0): towards the
          camera for counter-clockwise triangles. For smooth normals, write a shader output.
        - ``barycentric`` (rgb32f): perspective-correct barycentric coordinates of the pixel
          centre in the input triangle (weights of ``indices[t, 0..2]``; they sum to 1).
        - ``uv`` (rg32f): the ``uv`` attribute, interpolated perspective-correct.
        - ``knn``: the K nearest fragments of each pixel (a framebuffer made with
          ``k_nearest=K``): ``knn_id`` their triangle ids, ``knn_depth`` their linear depths,
          nearest first, whatever the depth test (``projection`` required).

        Like colour, outputs are written only for fragments that pass the depth test and are not
        discarded; an output not asked for costs nothing, and a draw of built-ins alone does not
        run the fragment shader unless it can discard. On a multisampled framebuffer every output
        is evaluated once per pixel, at its centre (as the fragment shader), and stored in each
        sample that is covered and passes the per-sample depth test; ``Framebuffer.resolve`` then
        runs at the end of the draw.
    draw_id : int
        Written by the ``draw_id`` output (any 32-bit integer).
    projection : (4, 4) array, optional
        The projection matrix the vertex shader applies last (clip = projection @ eye), needed by
        ``depth_linear``, ``normal`` and ``knn``; it must be invertible.
    primitive : {"triangles", "triangle_strip", "triangle_fan", "points", "lines", "line_strip", "line_loop"}
        OpenGL's mode: triangle k of a strip is (v_k, v_k+1, v_k+2), its first two vertices
        swapped when k is odd so that all wind alike (culling and ``front_face`` work on
        strips); of a fan (v_0, v_k+1, v_k+2). Fewer than three vertices draw nothing, as in GL.
        ``triangle_id`` counts the triangles so made, in order. "points" draws each vertex (or
        each entry of ``indices``) as a square of ``point_size`` pixels centred on it, clipped
        by its centre, with the vertex's varyings over the whole square (``pyraster.stages.
        points``); never culled; ``triangle_id`` is the point's index. The line modes draw
        segment k (v_2k, v_2k+1) of "lines", (v_k, v_k+1) of a strip, and a loop's closing
        (v_last, v_0), by the diamond-exit rule as llvmpipe (``pyraster.stages.lines``), clipped
        against the near and far planes, their varyings perspective-correct along the line;
        never culled; ``triangle_id`` is the segment's index.
    restart_index : int, optional
        ``glPrimitiveRestartIndex``: wherever this value appears in ``indices`` the primitive in
        progress ends and a new strip, fan or triangle begins (an incomplete one is dropped).
    point_size : float
        ``glPointSize``: the side of a point's square in pixels, clamped to [1, 255] as
        llvmpipe's range; of the final image when the framebuffer is supersampled. A vertex
        shader that writes the varying ``gl_PointSize`` (``pr.varyings(..., gl_PointSize=s)``)
        sizes each point itself instead (GL_PROGRAM_POINT_SIZE), clamped the same way; a point
        whose size is not finite is dropped.
    point_coord_origin : {"upper_left", "lower_left"}
        ``GL_POINT_SPRITE_COORD_ORIGIN``: where the fragment shader's ``gl_PointCoord`` has
        (0, 0); (1, 1) is the opposite corner of the point's square. Outside "points" draws,
        ``gl_PointCoord`` is (0, 0).
    line_width : float
        ``glLineWidth``, clamped to [1, 255]; rounded to whole pixels on single-sampled
        framebuffers (GL's non-antialiased wide lines), exact on multisampled ones (rectangles).
    viewport : (x, y, width, height) ints, optional
        ``glViewport``: normalized device coordinates map to this rectangle of the framebuffer
        (it may reach beyond it) instead of the whole, and nothing is drawn outside it. Unlike
        GL's, ``y`` counts rows from the top, as the framebuffer's arrays do:
        ``fb.color[y:y + height, x:x + width]`` is the viewport. Pixels of the final image when
        the framebuffer is supersampled.
    scissor : (x, y, width, height) ints, optional
        ``glScissor`` (with GL_SCISSOR_TEST enabled): only pixels inside this rectangle are
        written, ``y`` from the top as ``viewport``'s. An empty or off-screen rectangle draws
        nothing.
    polygon_offset : (factor, units), optional
        ``glPolygonOffset`` with GL_POLYGON_OFFSET_FILL: each triangle's window depth is offset
        by ``factor * DZ + r * units`` before the depth test (and clamped to [0, 1]), with DZ =
        max(|dz/dx|, |dz/dy|) of its depth plane in window pixels and r the depth format's
        minimum resolvable difference as llvmpipe has it: 2 / (2^24 - 1) for "depth24" (and
        without a depth test), 2 / 65535 for "depth16" (two steps of the format), and for
        "float32" 2^(e - 23) with e the exponent of the triangle's largest vertex depth.
        Negative values pull a surface nearer: draw a filled mesh with (1, 1) and its edges over
        it without z-fighting. Points and lines are not offset (GL offsets them only for
        polygons drawn in line or point mode). Changing the values compiles nothing.
    depth_clamp : bool
        ``GL_DEPTH_CLAMP``: triangles are not clipped against the near and far planes; each
        fragment's depth is clamped to [0, 1] instead (so geometry crossing the near plane
        is drawn, at depth 0; the built-in depth outputs see the clamped depth). Triangle
        modes only.
    stencil : pyraster.Stencil or StencilFace, optional
        The stencil test (``glStencilFuncSeparate``, ``glStencilOpSeparate``,
        ``glStencilMaskSeparate``, GL_STENCIL_TEST enabled) against the framebuffer's 8-bit
        stencil buffer (``Framebuffer(..., stencil=True)``), per face (gl_FrontFacing's faces;
        points and lines are front faces): after the scissor test and before the depth test,
        whose result chooses dpfail or dppass; fragments the shader discards leave the stencil
        alone. Changing its functions, operations, reference or masks compiles nothing.

    instances : int, optional
        ``glDrawArraysInstanced`` / ``glDrawElementsInstanced``: draw everything this many times,
        instance after instance (0 draws nothing; None is one, not instanced). The vertex shader
        may take ``gl_InstanceID`` (0 to instances - 1; ``gl_VertexID`` stays the vertex's index
        in the arrays); an attribute given as ``pyraster.per_instance(array)`` has one row per
        instance (``glVertexAttribDivisor`` 1), every other one per vertex. As in GL,
        ``gl_PrimitiveID`` and the ``triangle_id`` output count the primitives of each instance
        from 0; ``DrawStats.triangles`` counts those of all instances.

    Returns
    -------
    DrawStats
    """
    # A cold machine's first draw: assembly and binning compile in a second process from now on
    # (stages/warmup.py; started before validation, whose first run compiles too).
    warmup.start()
    call = _validate(framebuffer, program, attributes, indices, uniforms, cull=cull,
                     front_face=front_face, depth_func=depth_func, depth_write=depth_write,
                     color_mask=color_mask, blend=blend, painter=painter, painter_key=painter_key,
                     on_cycle=on_cycle, clip_depth=clip_depth, outputs=outputs, draw_id=draw_id,
                     projection=projection, primitive=primitive, restart_index=restart_index,
                     point_size=point_size, line_width=line_width, viewport=viewport,
                     scissor=scissor, polygon_offset=polygon_offset, depth_clamp=depth_clamp,
                     stencil=stencil, instances=instances, point_coord_origin=point_coord_origin)
    variant = compiler.compile_variant(program.vertex_shader, program.fragment_shader, call.attr_spec,
                                       call.uniforms, call.state)
    stats = DrawStats(triangles=call.indices.shape[0], compiled=variant.compiled_now)
    if stats.triangles == 0:
        return stats
    with scratch.draw_scratch() as arena:
        _stages(call, variant, stats, arena.empty if arena is not None else scratch.fresh)
    return stats


def _stages(call: DrawCall, variant: Variant, stats: DrawStats, alloc) -> None:
    """The draw's stages, filling ``stats``; ``alloc(name, shape, dtype)`` gives the large
    per-draw arrays (``stages.scratch``: memory kept from the last draw on this thread)."""
    framebuffer, program = call.framebuffer, call.program
    u = variant.uniforms(call.uniforms)
    verts = _vertex_stage(call, variant, u, alloc)
    point_ids = None
    if call.viewport is not None and call.point_size is None and call.line_width is None:
        verts = Vertices(verts.pos_clip @ _viewport_map(call.size, call.viewport).T, verts.var)
    if call.point_size is not None or call.line_width is not None:
        call, verts, point_ids = _expand_stage(call, verts, variant.point_size_column,
                                               "point_coord" in program.fragment_inputs,
                                               variant.flat_columns, alloc)
        if point_ids.size == 0:
            stats.clipped = stats.triangles  # every point or segment clipped away
            return
    width, height = call.size
    if warmup.running():
        _compile_ahead(call, variant, u, verts)
        warmup.wait()
    srange = raster.MSAA4_RANGE if framebuffer.samples > 1 else assembly.CENTRE_RANGE
    tris = _assemble(call, verts, srange, parents=(bool(call.builtins & _NEEDS_PARENT) or variant.needs_parent
                                                   or call.painter is not None or call.stencil is not None),
                     alloc=alloc)
    if point_ids is not None:
        stats.clipped = stats.triangles - len(point_ids)  # points or segments clipped away
    else:
        stats.count_setup(tris.status_counts)
    if call.painter is not None and tris.tri.shape[0]:
        tris = _painter_stage(call, tris, stats)
    if call.scissor is not None:
        tris = _scissor(tris, call.scissor)
    stats.drawn = int(tris.tri.shape[0])
    if stats.drawn == 0:
        return
    bins = binning.bin_triangles(tris.tbox, width, height, alloc=alloc)
    stats.fragments = _raster_stage(call, variant, u, verts, tris, bins, alloc)
    framebuffer.resolve()


# ----------------------------------------------------------------------------------------------
# The stages' calls


def _viewport_map(size: tuple[int, int], viewport: tuple) -> np.ndarray:
    """The clip-space map that puts the whole framebuffer's NDC square onto the viewport
    (x, y, w, h; y from the top): x and y scaled and shifted in proportion to w, so it commutes
    with the perspective divide and interpolation, and leaves z and w alone."""
    W, H = size
    x, y, w, h = viewport
    m = np.eye(4)
    m[0, 0], m[0, 3] = w / W, (2.0 * x + w) / W - 1.0
    m[1, 1], m[1, 3] = h / H, 1.0 - (2.0 * y + h) / H
    return m


def _faces(call: DrawCall, verts: Vertices, tris: assembly.Triangles) -> np.ndarray:
    """(T,) uint8: 1 where the triangle is a back face, for the stencil state of its face: the
    orientation of its user triangle as gl_FrontFacing has it (``codegen.fragment_inputs``);
    points and lines are front faces."""
    if call.point_size is not None or call.line_width is not None:
        return np.zeros(tris.tri.shape[0], np.uint8)
    h = verts.pos_clip[:, [0, 1, 3]][call.indices]  # (m, 3 vertices, x y w)
    det = np.linalg.det(h) if h.shape[0] else np.zeros(0)
    back = (det > 0.0) != call.front_ccw
    return np.ascontiguousarray(back[tris.parent].astype(np.uint8))


def _assemble(call: DrawCall, verts: Vertices, srange: tuple, parents: bool,
              alloc=scratch.fresh) -> assembly.Triangles:
    """``assembly.assemble`` on the draw's vertices. With depth clamping, clip-space z goes to
    assembly as 0 (inside the near and far planes, so they never clip) and travels as an extra
    last varying column instead, which clipping against the other planes interpolates in clip
    space as it would z; each vertex's window depth z/w/2 + 1/2 is then made from it, unclamped
    (the tile kernel clamps each fragment's depth to [0, 1], as GL_DEPTH_CLAMP). The kernel
    never reads the extra column."""
    pos, var = verts.pos_clip, verts.var
    if call.depth_clamp:
        var = np.ascontiguousarray(np.hstack([var, pos[:, 2:3]]))
        pos = pos.copy()
        pos[:, 2] = 0.0
    width, height = call.size
    tris = assembly.assemble(pos, var, call.indices, width, height, call.cull, call.front_ccw,
                             sample_range=srange, parents=parents, alloc=alloc)
    if call.depth_clamp:
        tris.win[:, 2] = tris.var[:, -1] * tris.win[:, 3] * 0.5 + 0.5
    return tris


def _scissor(tris: assembly.Triangles, box: tuple) -> assembly.Triangles:
    """Triangles whose pixel boxes are cut to the scissor box (inclusive x0, y0, x1, y1), those
    left with none dropped: the tile kernel visits only pixels in a triangle's box, so this is
    the scissor test, at no cost per pixel."""
    tb = tris.tbox.copy()
    np.maximum(tb[:, :2], np.array(box[:2], tb.dtype), out=tb[:, :2])
    np.minimum(tb[:, 2:], np.array(box[2:], tb.dtype), out=tb[:, 2:])
    keep = (tb[:, 0] <= tb[:, 2]) & (tb[:, 1] <= tb[:, 3])
    parent = tris.parent[keep] if tris.parent.shape[0] else tris.parent
    return tris._replace(tri=np.ascontiguousarray(tris.tri[keep]), tbox=np.ascontiguousarray(tb[keep]),
                         parent=np.ascontiguousarray(parent))


def _expand_stage(call: DrawCall, verts: Vertices, column: Optional[int] = None,
                  coord: bool = False, flat: Optional[dict] = None,
                  alloc=scratch.fresh) -> tuple[DrawCall, Vertices, np.ndarray]:
    """Each point's square or each segment's parallelogram as two triangles (``stages.points``,
    ``stages.lines``): the call and vertices that draw them, and the index of the point or
    segment each pair of triangles belongs to. ``column``: the varying column of the vertex
    shader's gl_PointSize; ``coord``: gl_PointCoord into the last two varying columns;
    ``flat``: the flat varying columns (``Variant.flat_columns``); ``alloc``: the draw's scratch
    (``_stages``), for the segments' arrays."""
    width, height = call.size
    f = call.framebuffer.supersample
    vp = None if call.viewport is None else _viewport_map(call.size, call.viewport)
    if call.point_size is not None:
        size = call.point_size if column is None else verts.var[:, column]  # the shader's gl_PointSize
        pos, var, tris, kept = points.quads(verts.pos_clip, verts.var, call.indices[:, 0], size * f,
                                            width, height, viewport=vp, coord=coord,
                                            lower_left=call.point_lower_left)
    else:
        p0, p1, v0, v1, clipped = lines.clip(verts.pos_clip, verts.var, call.indices, width, height, alloc)
        if vp is not None:  # clipped to the view volume first, as GL: then onto the viewport
            p0, p1 = p0 @ vp.T, p1 @ vp.T
        pos, var, tris, drawn = lines.quads(p0, p1, v0, v1, call.line_width * f, width, height,
                                            rectangular=call.framebuffer.samples > 1,
                                            perspective=call.state.interpolation == "perspective",
                                            alloc=alloc)
        kept = clipped[drawn]
        for which, end in (("flat_last", 1), ("flat_first", 0)):  # GL's provoking vertex, unclipped
            cols = (flat or {}).get(which, [])
            if cols:
                var[:, cols] = np.repeat(verts.var[call.indices[kept, end]][:, cols], 4, axis=0)
    # The parent stays the expanded triangle, whose corners carry the provoking vertex's flat
    # values; gl_PrimitiveID and triangle_id read the point's or segment's index from the table.
    call = dataclasses.replace(call, indices=tris, cull=assembly.CULL_NONE, front_ccw=True,
                               primitive_ids=np.repeat(kept, 2))
    return call, Vertices(pos, var), kept


def _vertex_stage(call: DrawCall, variant: Variant, u, alloc=scratch.fresh) -> Vertices:
    n = call.vertices
    pos = alloc("vertex.pos", (n, 4), np.float64)
    # gl_PointCoord: two columns after the varyings (set for points by stages/points.py, 0 else)
    coord = 2 if "point_coord" in call.program.fragment_inputs else 0
    var = alloc("vertex.var", (n, variant.nvar + coord), np.float64)
    var[:, variant.nvar:] = 0.0
    divs = np.array([call.divisors.get(name, 0) for name, _ in call.attr_spec] or [0], np.int64)
    variant.vertex(n, call.instance_vertices, divs, *(call.attributes[name] for name, _ in call.attr_spec),
                   u, pos, var)
    if call.zero_to_one:
        # z' = 2z - w maps 0 <= z <= w onto OpenGL's -w <= z' <= w, so assembly clips at z >= 0
        # and its z'/w/2 + 1/2 is z/w, up to a few float64 roundings (about 1e-16 absolute): far
        # below float32's spacing wherever z_w > 1e-9. Default mode: untouched, bit for bit.
        pos[:, 2] = 2.0 * pos[:, 2] - pos[:, 3]
    return Vertices(pos, var)


def _painter_stage(call: DrawCall, tris: assembly.Triangles, stats: DrawStats) -> assembly.Triangles:
    # Reversed-Z: nearer is larger depth. Negating z is exact and linear, so sorting and
    # splitting in painter.py (which takes nearer as smaller) commute with it.
    reversed_z = call.state.depth_func in ("greater", "gequal")
    if reversed_z:
        tris.win[:, 2] = -tris.win[:, 2]
    tris, order = painter_stage.arrange(tris, *call.size, call.painter, call.painter_key, call.on_cycle)
    if reversed_z:
        tris.win[:, 2] = -tris.win[:, 2]
    stats.cycles, stats.splits = order.cycles, order.splits
    stats.painter_pairs, stats.painter_edges = order.pairs, order.edges
    return tris._replace(parent=tris.parent.astype(np.int32))  # split pieces keep their user triangle


def _compile_ahead(call: DrawCall, variant: Variant, u, verts: Vertices) -> None:
    """Compile the tile kernel now, for the types this draw will give it, while the helper
    process compiles assembly and binning (``stages.warmup``): from no triangles and no bins,
    whose arrays have the types of any. Then the framebuffer's resolve, by running it: it makes
    the images from the samples as they are, which the draw's own resolve does again after."""
    tris = assembly.no_triangles(verts.var.shape[1])
    args, _ = _raster_args(call, variant, u, verts, tris, binning.no_bins())
    variant.compile_raster(*args)
    call.framebuffer.resolve()


def _raster_stage(call: DrawCall, variant: Variant, u, verts: Vertices, tris: assembly.Triangles,
                  bins: binning.Bins, alloc=scratch.fresh) -> int:
    """Run the tile kernel over the bins; returns the number of fragments written."""
    args, frags = _raster_args(call, variant, u, verts, tris, bins, alloc)
    variant.raster(*args, tiles=bins.busy)
    return int(frags.sum())


def _raster_args(call: DrawCall, variant: Variant, u, verts: Vertices, tris: assembly.Triangles,
                 bins: binning.Bins, alloc=scratch.fresh) -> tuple[tuple, np.ndarray]:
    """The tile kernel's arguments after (part, nparts), and among them the per-tile fragment
    counts it fills; ``alloc`` gives the large arrays, as in ``_stages``."""
    fb = call.framebuffer

    def target(name: str) -> np.ndarray:
        a = fb.target(name)
        # single-sampled storage of a supersampled framebuffer: drop its sample axis of length 1
        return a.reshape(a.shape[:2] + a.shape[3:]) if fb.antialiased and fb.samples == 1 else a

    depth = target("depth") if call.state.depth_func is not None else np.zeros((1, 1), np.float32)
    color = target("color")
    if compiler.packed_color(call.state):
        color = color.view(np.uint32).reshape(color.shape[:-1])
    targets = []
    for name, _, _ in call.state.outputs:
        if name == "knn":
            targets += [target("knn_id"), target("knn_depth")]
        elif name != "color":
            targets.append(target(name))
    if call.offset is not None:  # after the render targets (codegen.tile_slots)
        targets.append(call.offset)
    if call.stencil is not None:
        targets += [fb.stencil, call.stencil.table(), _faces(call, verts, tris)]
    uv = call.attributes["uv"] if "uv" in call.builtins else np.zeros((0, 2))
    if "uv" in call.builtins and (call.instances != 1 or "uv" in call.divisors):  # per shaded vertex
        uv = inputs.instanced_rows(uv, call.instance_vertices, call.instances, call.divisors.get("uv", 0))
    width, height = call.size
    frags = np.zeros(bins.ntx * bins.nty, np.int64)
    return (bins.tile, bins.ntx, bins.nty, width, height, bins.start, bins.items, tris.tri, tris.tbox,
            tris.fix, tris.win, tris.var, u, color, depth, frags, tuple(targets), tris.parent, verts.pos_clip,
            _kernel_indices(call, alloc), call.inv_proj, uv, call.draw_id, call.nprim or 2**62, bins.work,
            raster.tile_queue()), frags


def _kernel_indices(call: DrawCall, alloc=scratch.fresh) -> np.ndarray:
    """The tile kernel's ``indices``: the draw's triangles, and for points and lines a 4th
    column, the point's or segment's index of each expanded triangle (``codegen``'s gl_PrimitiveID
    and triangle_id read it when there is one); in ``alloc``'s memory (a fresh 6 MiB a frame for
    the bench's 100,000 segments)."""
    if call.primitive_ids is None:
        return call.indices
    m = call.indices.shape[0]
    out = alloc("pipeline.kernel_indices", (m, call.indices.shape[1] + 1), call.indices.dtype)
    out[:, :-1] = call.indices
    out[:, -1] = call.primitive_ids
    return out


# ----------------------------------------------------------------------------------------------
# Validation


def _validate(framebuffer, program, attributes, indices, uniforms, *, cull, front_face, depth_func,
              depth_write, color_mask, blend, painter, painter_key, on_cycle, clip_depth, outputs,
              draw_id, projection, primitive="triangles", restart_index=None,
              point_size=1.0, line_width=1.0, viewport=None, scissor=None, polygon_offset=None,
              depth_clamp=False, stencil=None, instances=None,
              point_coord_origin="upper_left") -> DrawCall:
    """Every argument of ``draw`` checked and converted, before anything compiles or is written."""
    if not isinstance(framebuffer, Framebuffer):
        raise TypeError(f"framebuffer must be a pyraster.Framebuffer, got {type(framebuffer).__name__}")
    if not isinstance(program, Program):
        raise TypeError(f"program must be a pyraster.Program, got {type(program).__name__}")
    if cull not in inputs.CULL_MODES:
        raise ValueError(f"cull must be one of {sorted(inputs.CULL_MODES)}, got {cull!r}")
    if front_face not in FRONT_FACES:
        raise ValueError(f"front_face must be 'ccw' or 'cw', got {front_face!r}")
    if depth_func is not None and depth_func not in compiler.DEPTH_FUNCS:
        raise ValueError(f"depth_func must be one of {sorted(compiler.DEPTH_FUNCS)} or None, "
                         f"got {depth_func!r}")
    if depth_func is not None and framebuffer.depth is None:
        raise ValueError("depth_func is set but the framebuffer has no depth attachment; "
                         "pass depth_func=None")
    if clip_depth not in CLIP_DEPTHS:
        raise ValueError(f"clip_depth must be one of {list(CLIP_DEPTHS)}, got {clip_depth!r}")
    mask = tuple(bool(m) for m in color_mask)
    if len(mask) != 4:
        raise ValueError(f"color_mask must have 4 entries, got {len(mask)}")
    blend_state = as_blend(blend)
    _check_painter(framebuffer, painter, painter_key, on_cycle, depth_func)
    size, lwidth = _check_points_and_lines(primitive, point_size, line_width, painter, outputs)
    attributes, indices, uniforms = _as_mesh(attributes, indices, uniforms)
    if point_coord_origin not in ("upper_left", "lower_left"):
        raise ValueError("point_coord_origin must be 'upper_left' or 'lower_left', "
                         f"got {point_coord_origin!r}")
    count = inputs.as_instances(instances)
    arrays, attr_spec, tris, uvals, divisors = _vertex_inputs(program, attributes, indices, uniforms,
                                                              primitive, restart_index, count)
    nv, nprim = next(a.shape[0] for k, a in arrays.items() if k not in divisors), tris.shape[0]
    if count != 1:  # the vertex kernel reads the attributes' rows per instance (divisors)
        tris = inputs.instanced_primitives(tris, nv, count)
    out_spec, builtins = _output_spec(framebuffer, program, outputs)
    _check_feedback(framebuffer, uniforms, out_spec, any(mask), depth_func is not None and depth_write)
    if (isinstance(draw_id, bool) or not isinstance(draw_id, (int, np.integer))
            or not -2**31 <= int(draw_id) < 2**31):
        raise ValueError(f"draw_id must be a 32-bit integer, got {draw_id!r}")
    vp, box = _check_rectangles(framebuffer, viewport, scissor, primitive)
    offset = _check_offset(polygon_offset, framebuffer.depth_format if depth_func is not None else None,
                           primitive)
    if not isinstance(depth_clamp, (bool, np.bool_)):
        raise TypeError(f"depth_clamp must be a bool, got {depth_clamp!r}")
    if depth_clamp and primitive in ("points",) + inputs.LINE_MODES:
        raise ValueError(f"depth_clamp=True is supported for the triangle modes, not {primitive!r}")
    stencil = as_stencil(stencil)
    if stencil is not None and framebuffer.stencil is None:
        raise ValueError("stencil= needs a framebuffer with a stencil buffer: "
                         "Framebuffer(..., stencil=True)")
    inv_proj = np.zeros((4, 4))
    if builtins & _NEEDS_PROJECTION:
        inv_proj = _inverse_projection(projection, builtins & _NEEDS_PROJECTION)
        if clip_depth == "zero_to_one":
            # the kernel sees z' = 2z - w (see _vertex_stage); z = (z' + w) / 2 undoes it first
            inv_proj = np.ascontiguousarray(inv_proj @ _GL_TO_ZERO_TO_ONE)
        if vp is not None:  # the kernel sees the viewport's clip coordinates: undo that map first
            f = framebuffer.supersample
            m = _viewport_map((framebuffer.width * f, framebuffer.height * f), vp)
            inv_proj = np.ascontiguousarray(inv_proj @ np.linalg.inv(m))
    if "uv" in builtins:
        if "uv" not in arrays:
            raise KeyError(f"the built-in output 'uv' reads the attribute 'uv', which was not given; "
                           f"given: {sorted(arrays)}")
        if arrays["uv"].ndim != 2 or arrays["uv"].shape[1] != 2:
            raise ValueError(f"the built-in output 'uv' needs an (n, 2) attribute 'uv', got shape "
                             f"{arrays['uv'].shape}")
    state = State(depth_func=depth_func, depth_write=bool(depth_write) and depth_func is not None,
                  depth_format=framebuffer.depth_format if depth_func is not None else None,
                  color_format="srgb8" if framebuffer.srgb else framebuffer.color_format, color_mask=mask,
                  interpolation=program.interpolation, blend=blend_state, outputs=out_spec,
                  samples=framebuffer.samples, precision=program.precision,
                  front_ccw=(front_face == "ccw") if "front_facing" in program.fragment_inputs else None,
                  depth_offset=offset is not None, stencil=stencil is not None)
    return DrawCall(framebuffer, program, arrays, attr_spec, tris, uvals, state, inputs.CULL_MODES[cull],
                    front_face == "ccw", painter, painter_key, on_cycle, clip_depth == "zero_to_one",
                    frozenset(builtins), inv_proj, int(draw_id), size, lwidth, vp, box, offset,
                    bool(depth_clamp), stencil, nv, count, divisors, nprim,
                    point_coord_origin == "lower_left")


def _check_offset(polygon_offset, depth_format: Optional[str], primitive: str) -> Optional[np.ndarray]:
    """glPolygonOffset's (factor, units) as the kernel's (factor, r * units, units), or None when
    there is no offset: (0, 0), or points and lines, which GL offsets only for polygons drawn in
    line or point polygon mode (GL_POLYGON_OFFSET_LINE/POINT), a mode ``draw`` does not have."""
    if polygon_offset is None:
        return None
    try:
        vals = tuple(polygon_offset)
    except TypeError:
        raise TypeError(f"polygon_offset must be (factor, units), got {polygon_offset!r}") from None
    if len(vals) != 2 or not all(isinstance(v, (int, float, np.integer, np.floating))
                                 and not isinstance(v, (bool, np.bool_)) for v in vals):
        raise TypeError(f"polygon_offset must be two numbers (factor, units), got {polygon_offset!r}")
    factor, units = float(vals[0]), float(vals[1])
    if not (np.isfinite(factor) and np.isfinite(units)):
        raise ValueError(f"polygon_offset must be finite, got {polygon_offset!r}")
    if (factor == 0.0 and units == 0.0) or primitive in ("points",) + inputs.LINE_MODES:
        return None
    # r, the minimum resolvable difference: of the unorm formats a constant, twice the format's
    # step as llvmpipe's (measured: units=-3 moves a depth16 fragment by 6 steps; its default is
    # 24 bits without a depth buffer); float32's depends on the triangle (codegen.depth_offset)
    bits = {"depth16": 16, "float32": None}.get(depth_format, 24)
    r = 0.0 if bits is None else 2.0 / ((1 << bits) - 1)
    return np.array([factor, r * units, units if bits is None else 0.0])


def _rectangle(name: str, rect) -> tuple[int, int, int, int]:
    try:
        vals = tuple(rect)
    except TypeError:
        raise TypeError(f"{name} must be (x, y, width, height), got {rect!r}") from None
    if len(vals) != 4 or not all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
                                 for v in vals):
        raise TypeError(f"{name} must be four ints (x, y, width, height), got {rect!r}")
    x, y, w, h = (int(v) for v in vals)
    if w < 0 or h < 0 or (name == "viewport" and (w == 0 or h == 0)):
        raise ValueError(f"{name} width and height must be {'positive' if name == 'viewport' else '>= 0'}, "
                         f"got {rect!r}")
    return x, y, w, h


def _check_rectangles(fb: Framebuffer, viewport, scissor,
                      primitive: str) -> tuple[Optional[tuple], Optional[tuple]]:
    """(viewport, scissor box) in rendered pixels: the viewport as (x, y, w, h) or None for the
    whole framebuffer, and the inclusive box (x0, y0, x1, y1) pixels may be written in (the
    framebuffer, the scissor rectangle and, for triangles, the viewport intersected) or None
    for all. As llvmpipe's, a wide point or line near the viewport's edge draws beyond it."""
    f = fb.supersample
    W, H = fb.width * f, fb.height * f
    box = [0, 0, W - 1, H - 1]
    vp = None
    for name, rect in (("viewport", viewport), ("scissor", scissor)):
        if rect is None:
            continue
        x, y, w, h = (v * f for v in _rectangle(name, rect))
        if name == "viewport" and (x, y, w, h) != (0, 0, W, H):
            vp = (x, y, w, h)
        if name == "viewport" and primitive in ("points",) + inputs.LINE_MODES:
            continue
        box = [max(box[0], x), max(box[1], y), min(box[2], x + w - 1), min(box[3], y + h - 1)]
    return vp, (None if box == [0, 0, W - 1, H - 1] else tuple(box))


def _check_points_and_lines(primitive, point_size, line_width, painter,
                            outputs) -> tuple[Optional[float], Optional[float]]:
    """(point size, line width), each None unless drawing points or lines; what points and lines
    cannot do is an error."""
    if primitive not in ("points",) + inputs.LINE_MODES:
        return None, None
    if primitive == "points":
        size, width = inputs.as_pixels("point_size", point_size, points.MAX_POINT_SIZE), None
    else:
        size, width = None, inputs.as_pixels("line_width", line_width, lines.MAX_LINE_WIDTH)
    if painter is not None:
        raise ValueError(f"painter= orders triangles; {primitive} are drawn in order (use the depth test)")
    names = (outputs,) if isinstance(outputs, str) else tuple(outputs or ())
    bad = sorted(set(names) & {"barycentric", "normal"})
    if bad:
        raise ValueError(f"the built-in outputs {bad} are defined for triangles, not {primitive}")
    return size, width


def _check_painter(framebuffer: Framebuffer, painter, painter_key, on_cycle, depth_func) -> None:
    painter_stage.check_options(painter, painter_key, on_cycle)
    # "sort" only reorders whole triangles (a stable sort of the set-up triangles, parents kept),
    # which holds at every sample point; "exact" builds its occlusion graph at pixel centres.
    if painter == "exact" and framebuffer.samples > 1:
        raise ValueError("painter='exact' needs a single-sampled framebuffer (samples=1): it decides "
                         "which triangle is in front at pixel centres, not at MSAA sample points; use "
                         "supersample= for anti-aliasing with it (painter='sort' works with MSAA)")
    if painter == "exact" and on_cycle == "zbuffer" and depth_func is None:
        raise ValueError("on_cycle='zbuffer' resolves cycles with the depth test: set depth_func "
                         "(e.g. 'less') on a framebuffer with a depth attachment")


def _as_mesh(attributes, indices, uniforms) -> tuple[Mapping, Any, Mapping]:
    """A trimesh.Trimesh drawn directly becomes its attributes and faces; the mappings checked."""
    if type(attributes).__module__.startswith("trimesh"):
        from .resources.meshes import from_trimesh

        mesh = from_trimesh(attributes)
        attributes = mesh.attributes
        indices = mesh.faces if indices is None else indices
    if not isinstance(attributes, Mapping) or not attributes:
        raise TypeError("attributes must be a non-empty mapping of name to per-vertex array")
    uniforms = {} if uniforms is None else uniforms
    if not isinstance(uniforms, Mapping):
        raise TypeError(f"uniforms must be a mapping of name to value, got {type(uniforms).__name__}")
    for name in attributes:
        inputs.check_name("attribute", name)
    for name in uniforms:
        inputs.check_name("uniform", name)
    return attributes, indices, uniforms


def _vertex_inputs(program: Program, attributes: Mapping, indices, uniforms: Mapping,
                   primitive: str = "triangles", restart_index: Optional[int] = None, instances: int = 1):
    """(arrays, attribute spec, primitives, uniform values, divisors of the per-instance
    attributes): what the shaders read, converted; the primitives are one instance's."""
    want_attrs = sorted(attributes) if program.reads_all_attributes else sorted(program.attributes_read)
    missing = [a for a in want_attrs if a not in attributes]
    if missing:
        raise KeyError(f"the vertex shader reads attribute(s) {missing} that were not given; "
                       f"given: {sorted(attributes)}")
    want_unif = sorted(uniforms) if program.reads_all_uniforms else sorted(program.uniforms_read)
    missing = [a for a in want_unif if a not in uniforms]
    if missing:
        raise KeyError(f"the shaders read uniform(s) {missing} that were not given; "
                       f"given: {sorted(uniforms)}")
    divisors = {name: a.divisor for name, a in attributes.items() if isinstance(a, inputs.PerInstance)}
    arrays = {name: inputs.as_attribute(name, a.array if name in divisors else a)
              for name, a in attributes.items()}
    lengths = {name: a.shape[0] for name, a in arrays.items() if name not in divisors}
    if not lengths:
        raise ValueError("every attribute is per instance: give at least one per-vertex attribute "
                         "(its rows are the vertices of each instance)")
    if len(set(lengths.values())) > 1:
        raise ValueError(f"attributes have different vertex counts: {lengths}")
    for name, div in divisors.items():
        need = -(-instances // div)
        if arrays[name].shape[0] < need:
            raise ValueError(f"per-instance attribute {name!r} has {arrays[name].shape[0]} rows; "
                             f"{instances} instances with divisor {div} read {need}")
    tris = inputs.as_triangles(primitive, indices, next(iter(lengths.values())), restart_index)
    uvals = {name: compiler.as_uniform(name, uniforms[name], inputs.as_uniform) for name in want_unif}
    spec = tuple((name, 0 if arrays[name].ndim == 1 else arrays[name].shape[1]) for name in want_attrs)
    return arrays, spec, tris, uvals, divisors


def _output_spec(fb: Framebuffer, program: Program, outputs) -> tuple[tuple, set]:
    """(State.outputs, built-in names) for what a draw writes; validates names and attachments."""
    if outputs is None:
        outputs = program.outputs
    elif isinstance(outputs, str):
        outputs = (outputs,)
    try:
        outputs = tuple(outputs)
    except TypeError:
        raise TypeError(f"outputs must be a sequence of names, got {type(outputs).__name__}") from None
    if len(set(outputs)) != len(outputs) or not all(isinstance(o, str) for o in outputs):
        raise ValueError(f"outputs must be distinct names, got {outputs!r}")
    spec, builtins = [], set()
    for name in outputs:
        if name in program.outputs:
            slot = program.outputs.index(name)
        elif name in compiler.BUILTINS:
            slot = -1
            builtins.add(name)
        else:
            raise ValueError(f"output {name!r} is neither an output of the fragment shader "
                             f"{program.outputs} nor a built-in output {sorted(compiler.BUILTINS)}")
        if name == "knn":
            if not fb.k_nearest:
                raise ValueError("output 'knn' needs a framebuffer made with k_nearest=K")
            spec.append((name, slot, "knn"))
            continue
        if name == "depth" or name in K_NEAREST_OUTPUTS or name not in fb.formats:
            raise ValueError(f"output {name!r} has no attachment of that name in the framebuffer; it has "
                             f"{sorted(n for n in fb.formats if n not in ('depth',) + K_NEAREST_OUTPUTS)} "
                             f"(add it with Framebuffer(..., attachments=...))")
        spec.append((name, slot, fb.formats[name][0]))  # built-ins' formats: checked by Framebuffer
    return tuple(spec), builtins


def _check_feedback(fb: Framebuffer, uniforms: Mapping, out_spec: tuple, color: bool, depth: bool) -> None:
    """GL's rendering feedback loop as an error: a uniform samples an attachment this draw writes
    (render textures read the attachment's memory in place, so the result would depend on the
    order pixels are drawn in)."""
    written = {"depth"} if depth else set()
    for name, _, _ in out_spec:
        if name == "knn":
            written |= set(K_NEAREST_OUTPUTS)
        elif name != "color" or color:
            written.add(name)
    for uname, value in uniforms.items():
        if isinstance(value, RenderTexture) and value.framebuffer is fb and value.name in written:
            raise ValueError(f"uniform {uname!r} samples the attachment {value.name!r} that this draw also "
                             f"writes (a feedback loop, undefined in GL): render into another framebuffer, "
                             f"or disable the write (depth_write=False, color_mask, outputs=)")


def _inverse_projection(projection, why: set) -> np.ndarray:
    if projection is None:
        raise ValueError(f"the output(s) {sorted(why)} need the camera: pass projection=, the (4, 4) "
                         "matrix the vertex shader applies last")
    try:
        p = np.asarray(projection, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"projection must be a (4, 4) numeric array: {e}") from None
    if p.shape != (4, 4) or not np.all(np.isfinite(p)):
        raise ValueError(f"projection must be a finite (4, 4) array, got shape {p.shape}")
    try:
        inv = np.linalg.inv(p)
    except np.linalg.LinAlgError:
        raise ValueError("projection must be invertible") from None
    if not np.all(np.isfinite(inv)) or np.linalg.cond(p) > 1e12:
        raise ValueError(f"projection is too close to singular (condition number {np.linalg.cond(p):.3g})")
    return np.ascontiguousarray(inv)
