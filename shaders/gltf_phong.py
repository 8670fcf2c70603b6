"""glTF materials through the Blinn-Phong model: the base colour, alpha mode and sidedness a glTF
material asks for, lit per fragment as ``pyraster.shaders.phong`` lights.

What a glTF viewer must honour even without physically based shading (glTF 2.0, section 3.9):

- the base colour is ``baseColorFactor`` times the base colour texture times the vertex colour
  (``COLOR_0``), RGBA; the factor alone when there is neither;
- ``alphaMode``: OPAQUE ignores alpha (the output alpha is 1); MASK discards the fragments whose
  alpha is below ``alphaCutoff`` and draws the rest opaque; BLEND outputs the alpha, for the
  caller to composite (``pyraster.view`` draws BLEND parts after the opaque ones, back to front,
  with ``blend="alpha"`` and no depth writes);
- ``doubleSided``: both sides are drawn and a back face is lit with its normal flipped
  (``gl_FrontFacing``); a single-sided material has its back faces culled by the caller.

Colours: this set works in display values, as the other Blinn-Phong sets do: texels as stored
(sRGB) and a base colour factor that ``pyraster.meshes.from_trimesh`` has sRGB-encoded
(``MeshData.color``), so a factor and a texture of the same colour look alike.

Attributes: ``position``, ``normal`` (x, y, z) in object space; ``uv`` (s, t) for the textured
            programs; ``color`` (r, g, b, a) for the vertex-colour programs.
Uniforms:   those of ``pyraster.shaders.phong`` (``lighting.uniforms``) and, from ``uniforms(...)``
            below: ``base_color_factor`` (vec4), ``alpha_cutoff`` (a fragment whose alpha is below
            it is discarded: the MASK cutoff, else -1), ``alpha_opaque`` (1: output alpha 1, for
            OPAQUE and MASK; 0: the base colour's alpha, for BLEND) and ``texture`` for the
            textured programs.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster.shaders.blinn_phong import shade


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal  # normalized per fragment
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye)


@pr.vertex
def vs_vertex_color(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, color=a.color)


@pr.vertex
def vs_textured(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, uv=a.uv)


@pr.vertex
def vs_textured_vertex_color(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, uv=a.uv, color=a.color)


def lit(p_eye, n_eye, front_facing, base, u):
    """The Blinn-Phong colour (RGB) of a point, lit on the side the viewer sees: a back face's
    normal is flipped (two-sided lighting; only reached when back faces are not culled)."""
    n = pr.normalize(n_eye)
    if not front_facing:
        n = -n
    return shade(p_eye, n, base, u.lighting)


def alpha_out(alpha, u):
    """The output alpha: 1 for OPAQUE and MASK materials, the base colour's alpha for BLEND."""
    if u.alpha_opaque != 0.0:
        return 1.0
    return alpha


@pr.fragment
def fs(v, u, gl_FrontFacing):
    base = u.base_color_factor
    if base.a < u.alpha_cutoff:
        return None  # MASK: below the cutoff
    return pr.vec4(lit(v.p_eye, v.n_eye, gl_FrontFacing, base.rgb, u), alpha_out(base.a, u))


@pr.fragment
def fs_vertex_color(v, u, gl_FrontFacing):
    base = u.base_color_factor * v.color
    if base.a < u.alpha_cutoff:
        return None
    return pr.vec4(lit(v.p_eye, v.n_eye, gl_FrontFacing, base.rgb, u), alpha_out(base.a, u))


@pr.fragment
def fs_textured(v, u, dv, gl_FrontFacing):
    base = u.base_color_factor * pr.texture_grad(u.texture, v.uv, dv.dx.uv, dv.dy.uv)
    if base.a < u.alpha_cutoff:
        return None
    return pr.vec4(lit(v.p_eye, v.n_eye, gl_FrontFacing, base.rgb, u), alpha_out(base.a, u))


@pr.fragment
def fs_textured_vertex_color(v, u, dv, gl_FrontFacing):
    texel = pr.texture_grad(u.texture, v.uv, dv.dx.uv, dv.dy.uv)
    base = u.base_color_factor * texel * v.color
    if base.a < u.alpha_cutoff:
        return None
    return pr.vec4(lit(v.p_eye, v.n_eye, gl_FrontFacing, base.rgb, u), alpha_out(base.a, u))


program = pr.Program(vs, fs)
program_vertex_color = pr.Program(vs_vertex_color, fs_vertex_color)
program_textured = pr.Program(vs_textured, fs_textured)
program_textured_vertex_color = pr.Program(vs_textured_vertex_color, fs_textured_vertex_color)


def pick(textured: bool, vertex_color: bool) -> "pr.Program":
    """The program for a mesh with (or without) a base colour texture and vertex colours."""
    if textured:
        return program_textured_vertex_color if vertex_color else program_textured
    return program_vertex_color if vertex_color else program


def uniforms(model, view, projection, lights=(), material=None, *, base_color_factor=(1.0, 1.0, 1.0, 1.0),
             alpha_mode: str = "OPAQUE", alpha_cutoff: float = 0.5, texture=None, **options):
    """The uniforms of this set: ``pyraster.lighting.uniforms(model, view, projection, lights,
    material, **options)`` (its colour is not used: the base colour is ``base_color_factor``,
    RGBA in display values) plus the alpha mode's ``alpha_cutoff`` and ``alpha_opaque``, and
    ``texture`` when given."""
    if alpha_mode not in ("OPAQUE", "MASK", "BLEND"):
        raise ValueError(f"alpha_mode must be 'OPAQUE', 'MASK' or 'BLEND', got {alpha_mode!r}")
    u = _lighting.uniforms(model, view, projection, lights, material, **options)
    factor = tuple(float(c) for c in base_color_factor)
    if len(factor) != 4:
        raise ValueError(f"base_color_factor must be 4 numbers (RGBA), got {base_color_factor!r}")
    u["base_color_factor"] = factor
    u["alpha_cutoff"] = float(alpha_cutoff) if alpha_mode == "MASK" else -1.0
    u["alpha_opaque"] = 0.0 if alpha_mode == "BLEND" else 1.0
    if texture is not None:
        u["texture"] = texture
    return u
