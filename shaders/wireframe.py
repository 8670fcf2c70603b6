"""Wireframe over a shaded surface: every triangle's edges drawn by its own fragments.

Each fragment knows how far it is from its triangle's three edges, in pixels, from the built-in
screen-linear barycentrics ``gl_BaryCoordNoPersp`` and their derivatives ``dBaryCoordNoPersp``
(GL_EXT_fragment_shader_barycentric's; see docs/shading-language.md)::

    d_k = |l_k| / |grad l_k|        distance to the line of edge k (opposite vertex k), exact
    d   = min(d_0, d_1, d_2)
    edge coverage = clamp(width / 2 + 1/2 - d, 0, 1)   a one-pixel box filter across the edge

so the lines keep ``line_width`` pixels whatever the triangle's depth or slant, and their edges are
anti-aliased. The surface under them is Blinn-Phong lit per fragment (as ``phong``). The edges are
part of the surface's own fragments, so the depth test that hides the surface hides its edges too:
no depth offset, no second pass, and an indexed mesh is drawn as it is (no un-indexing: the
barycentrics come from the rasterizer, not from attributes). An edge shared by two triangles is
drawn half by each. Clipped triangles keep their own edges: the barycentrics belong to the user's
triangle, so the cuts of clipping draw no lines.

Attributes: ``position`` and ``normal`` (x, y, z) in object space.
Uniforms:   from ``uniforms(model, view, projection, lights, material, line_color=, line_width=)``:
            ``phong``'s, plus ``line_color`` (r, g, b, a: ``a`` scales the edge's coverage) and
            ``line_width`` (pixels).

``edge_distance(b, db)`` and ``edge_coverage(d, width)`` can be called from any fragment shader to
add edges to another set.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster.shaders.blinn_phong import shade


def edge_distance(b, db):
    """Distance in pixels to the nearest edge of the triangle, from the screen-linear
    barycentrics ``b`` (``gl_BaryCoordNoPersp``) and their derivatives ``db``."""
    grad = pr.sqrt(db.dx * db.dx + db.dy * db.dy)  # |grad l_k| per pixel
    d = pr.absolute(b) / pr.maximum(grad, pr.vec3(1e-300))  # a degenerate edge is far away
    return min(d.x, min(d.y, d.z))


def edge_coverage(d, width):
    """How much of a pixel at distance ``d`` from an edge a line ``width`` pixels wide covers:
    1 inside, 0 beyond, linear over the one pixel across its border (a box filter)."""
    return pr.saturate(0.5 * width + 0.5 - d)


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj  # in clip coordinates
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye)


@pr.fragment
def fs(v, u, gl_BaryCoordNoPersp, dBaryCoordNoPersp):
    surface = shade(v.p_eye, pr.normalize(v.n_eye), u.base_color, u.lighting)
    d = edge_distance(gl_BaryCoordNoPersp, dBaryCoordNoPersp)
    t = edge_coverage(d, u.line_width) * u.line_color.a
    return pr.vec4(pr.mix(surface, u.line_color.rgb, t), u.alpha)


program = pr.Program(vs, fs)


def uniforms(model, view, projection, lights=(), material=None, *, line_color=(0.05, 0.05, 0.05, 1.0),
             line_width: float = 1.0, **options):
    """The uniforms of this set: ``phong``'s (``options``: ``specular``, ``viewer``,
    ``lights_in``; see ``pyraster.lighting.uniforms``) and the lines' colour and width in pixels."""
    width = float(line_width)
    if not width >= 0.0 or width == float("inf"):
        raise ValueError(f"line_width must be a finite number of pixels >= 0, got {line_width!r}")
    color = tuple(float(c) for c in line_color)
    if len(color) == 3:
        color += (1.0,)
    if len(color) != 4:
        raise ValueError(f"line_color must be (r, g, b) or (r, g, b, a), got {line_color!r}")
    u = _lighting.uniforms(model, view, projection, lights, material, **options)
    u.update(line_color=color, line_width=width)
    return u
