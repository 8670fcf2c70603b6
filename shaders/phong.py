"""Phong shading: position and normal interpolated, lighting evaluated per fragment.

The vertex shader only moves the surface to eye space; the fragment shader renormalizes the
interpolated normal (interpolation shortens it) and evaluates the lighting model of
``pyraster.shaders.blinn_phong`` at every pixel, so highlights smaller than a triangle still show.

Attributes: ``position`` and ``normal`` (x, y, z) in object space; ``color`` (r, g, b) per vertex
            for ``program_vertex_color``.
Uniforms:   from ``uniforms(model, view, projection, lights, material)``: ``mvp``, ``model_view``,
            ``normal_matrix`` (inverse transpose of model_view's 3x3), ``lighting`` (the lights,
            material and model, a ``pyraster.lighting.Lighting`` struct), ``base_color``, ``alpha``.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster.shaders.blinn_phong import shade


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj  # in clip coordinates
    p_eye = (u.model_view @ p_obj).xyz  # in eye coordinates
    n_eye = u.normal_matrix @ a.normal  # in eye coordinates; normalized per fragment
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, base=u.base_color)


@pr.vertex
def vs_vertex_color(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, base=a.color.rgb)  # interpolated


@pr.fragment
def fs(v, u):
    n_eye = pr.normalize(v.n_eye)  # interpolation shortens normals: renormalize
    c = shade(v.p_eye, n_eye, v.base, u.lighting)
    return pr.vec4(c, u.alpha)


program = pr.Program(vs, fs)
program_vertex_color = pr.Program(vs_vertex_color, fs)


def uniforms(model, view, projection, lights=(), material=None, **options):
    """The uniforms of this set; ``options``: ``specular``, ``viewer``, ``lights_in`` (see
    ``pyraster.lighting.uniforms``)."""
    return _lighting.uniforms(model, view, projection, lights, material, **options)
