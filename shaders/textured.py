"""Texture mapping: the base colour read from an image at each pixel, unlit or Phong-lit.

Each vertex carries texture coordinates ``uv`` = (s, t): where on the image it lies, 0..1 across
it, t = 0 at the image's bottom row (OpenGL's and OBJ's convention; ``pyraster.Texture`` reads a
numpy image with row 0 on top, so images can be given as loaded). The vertex shader passes them
on as a varying; the rasterizer interpolates them perspective-correctly, so the image stays
straight on a surface seen at an angle; the fragment shader looks the colour up.

Which texels? A pixel covers a patch of the texture, small when the surface is near (the image
is magnified: filter between the nearest texels) and large when it is far or seen edge-on
(minified: one pixel spans many texels, and reading just one of them shimmers). Mipmapping
keeps halved copies of the image and reads the one whose texels are about a pixel wide. How wide
the patch is comes from the screen-space derivatives of (s, t): the fragment shaders here take
the built-in input ``dv`` (``dv.dx.uv``, ``dv.dy.uv``: the rates of change of the varyings per pixel)
and pass those of ``uv`` to ``pr.texture_grad``, which computes GLSL's level of detail
``lambda = log2(max(|d(uv)/dx * size|, |d(uv)/dy * size|))`` (as GLSL's ``texture`` does from its
implicit derivatives). With a texture made with ``mipmap=True, filter="linear"`` this is
trilinear filtering; without mipmaps the base level is read, bilinearly or nearest.

Lit variants: ``program_phong`` lights every pixel with the texel as its base colour;
``program_gouraud`` (per vertex) and ``program_flat`` (per triangle, from ``flat_attributes``)
split the same model as ``c = base * diffuse + specular`` (``lighting.terms``), light where their
set does, and multiply in the texel per pixel. With a one-colour texture each equals its
untextured set.

Attributes: ``position`` (x, y, z) and ``uv`` (s, t); ``normal`` (x, y, z) for the lit variants.
Uniforms:   ``program``: ``mvp`` and ``texture`` (a ``pyraster.Texture``, 2D).
            the lit variants: those of ``pyraster.shaders.phong`` (``uniforms(...)`` below) and
            ``texture``; the texture's RGB is the base colour (the material's colour is not
            used), its alpha times the material's alpha the output alpha.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster import meshes as _meshes
from pyraster.shaders.blinn_phong import shade, terms


@pr.vertex
def vs(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)  # in clip coordinates
    return pos_clip, pr.varyings(uv=a.uv)  # texture coordinates, interpolated perspective-correctly


@pr.fragment
def fs(v, u, dv):
    # dv.dx.uv, dv.dy.uv: d(uv)/dx and d(uv)/dy at this pixel, for the level of detail
    return pr.texture_grad(u.texture, v.uv, dv.dx.uv, dv.dy.uv)


@pr.vertex
def vs_phong(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz  # in eye coordinates
    n_eye = u.normal_matrix @ a.normal  # in eye coordinates; normalized per fragment
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, uv=a.uv)


@pr.fragment
def fs_phong(v, u, dv):
    n_eye = pr.normalize(v.n_eye)  # interpolation shortens normals: renormalize
    texel = pr.texture_grad(u.texture, v.uv, dv.dx.uv, dv.dy.uv)  # the base colour, RGBA
    c = shade(v.p_eye, n_eye, texel.rgb, u.lighting)
    return pr.vec4(c, u.alpha * texel.a)


@pr.vertex
def vs_gouraud(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = pr.normalize(u.normal_matrix @ a.normal)
    diffuse, specular = terms(p_eye, n_eye, u.lighting)  # lit per vertex
    return pos_clip, pr.varyings(diffuse=diffuse, specular=specular, uv=a.uv)


@pr.vertex
def vs_flat(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)
    c_eye = (u.model_view @ pr.vec4(a.centroid, 1.0)).xyz  # the triangle's centroid
    n_eye = pr.normalize(u.normal_matrix @ a.normal)  # its face normal
    diffuse, specular = terms(c_eye, n_eye, u.lighting)  # lit per triangle
    return pos_clip, pr.varyings(diffuse=diffuse, specular=specular, uv=a.uv)


@pr.fragment
def fs_lit(v, u, dv):
    texel = pr.texture_grad(u.texture, v.uv, dv.dx.uv, dv.dy.uv)  # the base colour, read per pixel
    c = pr.saturate(texel.rgb * v.diffuse + v.specular)
    return pr.vec4(c, u.alpha * texel.a)


program = pr.Program(vs, fs)
program_phong = pr.Program(vs_phong, fs_phong)
program_gouraud = pr.Program(vs_gouraud, fs_lit)  # lighting per vertex, texture per pixel
program_flat = pr.Program(vs_flat, fs_lit)  # lighting per triangle: draw flat_attributes(...)


def flat_attributes(positions, faces, uvs):
    """Un-indexed attributes for ``program_flat`` (face normal and centroid at every corner, and
    the corners' uv); draw them with ``indices=None``."""
    attrs = _meshes.flat_attributes(positions, faces)
    attrs["uv"] = _meshes.unindex(faces, uv=uvs)["uv"]
    return attrs


def uniforms(model, view, projection, texture, lights=(), material=None, **options):
    """The uniforms of ``program_phong`` (those of ``pyraster.shaders.phong`` and ``texture``);
    ``program`` reads only ``mvp`` and ``texture`` of them. ``options``: ``specular``,
    ``viewer``, ``lights_in`` (see ``pyraster.lighting.uniforms``)."""
    u = _lighting.uniforms(model, view, projection, lights, material, **options)
    u["texture"] = texture
    return u
