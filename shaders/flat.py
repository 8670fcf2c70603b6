"""Flat shading: one lit colour per triangle, from the triangle's own normal.

Each triangle is lit with its own face normal, at its centroid. Shared vertices of an indexed
mesh cannot carry a face's normal, so ``attributes(positions, faces)`` un-indexes the mesh: each
triangle owns its three vertices, all three with the triangle's face normal (from its positions;
no vertex normals needed) and its centroid. Draw with ``indices=None``. The vertex shader
evaluates the lighting model of ``pyraster.shaders.blinn_phong`` with those: the three vertices
of a triangle compute the same colour, so the interpolated colour is one constant per triangle.
(``pr.flat`` on an indexed mesh gives GL's flat shading instead: the provoking vertex's colour,
lit with that vertex's normal, a different picture.)

Attributes: from ``attributes(positions, faces[, colors])``: ``position``, ``normal`` (the face
            normal), ``centroid``, all (x, y, z) in object space, and ``color`` (the triangle's mean
            vertex colour) for ``program_vertex_color``.
Uniforms:   from ``uniforms(model, view, projection, lights, material)``; the same as ``phong``.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster import meshes as _meshes
from pyraster.shaders.blinn_phong import shade


@pr.vertex
def vs(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)  # in clip coordinates
    c_eye = (u.model_view @ pr.vec4(a.centroid, 1.0)).xyz  # triangle's centroid, eye space
    n_eye = pr.normalize(u.normal_matrix @ a.normal)  # its face normal, eye coordinates
    c = shade(c_eye, n_eye, u.base_color, u.lighting)
    return pos_clip, pr.varyings(color=pr.vec4(c, u.alpha))


@pr.vertex
def vs_vertex_color(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)
    c_eye = (u.model_view @ pr.vec4(a.centroid, 1.0)).xyz
    n_eye = pr.normalize(u.normal_matrix @ a.normal)
    c = shade(c_eye, n_eye, a.color.rgb, u.lighting)
    return pos_clip, pr.varyings(color=pr.vec4(c, u.alpha))


@pr.fragment
def fs(v, u):
    return v.color  # the same colour at the three vertices: constant over the triangle


program = pr.Program(vs, fs)
program_vertex_color = pr.Program(vs_vertex_color, fs)


def attributes(positions, faces, colors=None):
    """The un-indexed attributes of this set (draw them with ``indices=None``); see
    ``pyraster.meshes.flat_attributes``."""
    return _meshes.flat_attributes(positions, faces, colors)


def uniforms(model, view, projection, lights=(), material=None, **options):
    """The uniforms of this set; ``options``: ``specular``, ``viewer``, ``lights_in`` (see
    ``pyraster.lighting.uniforms``)."""
    return _lighting.uniforms(model, view, projection, lights, material, **options)
