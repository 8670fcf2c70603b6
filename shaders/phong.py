"""Phong shading: position and normal interpolated, lighting evaluated per fragment.

The vertex shader only moves the surface to eye space; the fragment shader renormalizes the
interpolated normal (interpolation shortens it) and evaluates the lighting model of
``pyraster.shaders.blinn_phong`` at every pixel, so highlights smaller than a triangle still show.

Attributes: ``position`` and ``normal`` (x, y, z) in object space; ``color`` (r, g, b) per vertex
            for ``program_vertex_color``.
Uniforms:   from ``uniforms(model, view, projection, lights, material)``: ``mvp``, ``model_view``,
            ``normal_matrix`` (inverse transpose of model_view's 3x3), ``light_position`` (4x4,
            eye space), ``light_color`` (4x3), ``num_lights``, ``base_color``, ``material`` (ka, kd,
            ks, shininess), ``alpha``, ``specular_model``, ``local_viewer``.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster.shaders.blinn_phong import shade


@pr.vertex
def vs(a, u):
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))  # in clip coordinates
    p_eye = pr.vec3(pr.mul(u.model_view, pr.vec4(a.position, 1.0)))  # in eye coordinates
    n_eye = pr.mul(u.normal_matrix, a.normal)  # in eye coordinates; normalized per fragment
    return pos_clip, (p_eye, n_eye, u.base_color)


@pr.vertex
def vs_vertex_color(a, u):
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))
    p_eye = pr.vec3(pr.mul(u.model_view, pr.vec4(a.position, 1.0)))
    n_eye = pr.mul(u.normal_matrix, a.normal)
    return pos_clip, (p_eye, n_eye, pr.vec3(a.color))  # the base colour, interpolated


@pr.fragment
def fs(v, u):
    p_eye = v[0]
    n_eye = pr.normalize(v[1])  # interpolation shortens normals: renormalize
    c = shade(p_eye, n_eye, v[2], u.light_position, u.light_color, u.num_lights, u.material,
              u.specular_model, u.local_viewer)
    return pr.vec4(c, u.alpha)


program = pr.Program(vs, fs)
program_vertex_color = pr.Program(vs_vertex_color, fs)


def uniforms(model, view, projection, lights=(), material=None, **options):
    """The uniforms of this set; ``options``: ``specular``, ``viewer``, ``lights_in`` (see
    ``pyraster.lighting.uniforms``)."""
    return _lighting.uniforms(model, view, projection, lights, material, **options)
