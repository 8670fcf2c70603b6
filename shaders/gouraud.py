"""Gouraud shading: lighting evaluated per vertex, the colour interpolated (perspective-correct).

The vertex shader does all the work: it moves the vertex and its normal to eye space and evaluates
the lighting model of ``pyraster.shaders.blinn_phong`` there; the rasterizer interpolates the three
colours across the triangle. Cheap, smooth on dense meshes, but a highlight that falls inside a
triangle, away from its vertices, is missed (``phong`` catches it).

Attributes: ``position`` and ``normal`` (x, y, z) in object space; ``color`` (r, g, b) per vertex
            for ``program_vertex_color``.
Uniforms:   from ``uniforms(model, view, projection, lights, material)``; the same as ``phong``.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster.shaders.blinn_phong import shade


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj  # in clip coordinates
    p_eye = (u.model_view @ p_obj).xyz  # in eye coordinates
    n_eye = pr.normalize(u.normal_matrix @ a.normal)  # in eye coordinates, unit length
    c = shade(p_eye, n_eye, u.base_color, u.lighting)  # lit per vertex
    return pos_clip, pr.varyings(color=pr.vec4(c, u.alpha))


@pr.vertex
def vs_vertex_color(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = pr.normalize(u.normal_matrix @ a.normal)
    c = shade(p_eye, n_eye, a.color.rgb, u.lighting)
    return pos_clip, pr.varyings(color=pr.vec4(c, u.alpha))


@pr.fragment
def fs(v, u):
    return v.color  # the interpolated lit colour


program = pr.Program(vs, fs)
program_vertex_color = pr.Program(vs_vertex_color, fs)


def uniforms(model, view, projection, lights=(), material=None, **options):
    """The uniforms of this set; ``options``: ``specular``, ``viewer``, ``lights_in`` (see
    ``pyraster.lighting.uniforms``)."""
    return _lighting.uniforms(model, view, projection, lights, material, **options)
