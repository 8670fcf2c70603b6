"""Flat shading: one lit colour per triangle, with OpenGL's flat qualifier on an indexed mesh.

``program`` (GL's flat shading): the vertex shader evaluates the lighting model of
``pyraster.shaders.blinn_phong`` once per vertex of the indexed mesh, with the vertex's own
normal and position, and hands the colour on as a ``pr.flat`` varying: every fragment of a
triangle gets the colour of its provoking vertex (the last of ``indices[t]``, OpenGL's default),
so the colour is one constant per triangle, bit for bit. Nothing is duplicated: the mesh is drawn
with its ``faces`` as they are.

``program_faces`` lights each triangle with its own *face* normal at its centroid instead. Shared
vertices of an indexed mesh cannot carry a face's normal, so ``attributes(positions, faces)``
un-indexes the mesh (three vertices of their own per triangle, each with the face normal and the
centroid; no vertex normals needed): draw it with ``indices=None``. It costs three times the
vertices and the un-indexing, and draws a different picture: ``program`` shades a face as its
provoking corner (so the two triangles of a quad may differ, and a highlight sits at a vertex),
``program_faces`` as its middle.

Attributes: ``program``: ``position`` and ``normal`` (x, y, z) in object space, ``color`` (r, g, b)
            per vertex for ``program_vertex_color``. ``program_faces``: from
            ``attributes(positions, faces[, colors])``: ``position``, ``normal`` (the face normal),
            ``centroid``, and ``color`` (the triangle's mean vertex colour) for
            ``program_faces_vertex_color``.
Uniforms:   from ``uniforms(model, view, projection, lights, material)``; the same as ``phong``.
"""
import pyraster as pr
from pyraster import lighting as _lighting
from pyraster import meshes as _meshes
from pyraster.shaders.blinn_phong import shade


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj  # in clip coordinates
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = pr.normalize(u.normal_matrix @ a.normal)
    c = shade(p_eye, n_eye, u.base_color, u.lighting)
    return pos_clip, pr.varyings(color=pr.flat(pr.vec4(c, u.alpha)))  # the provoking vertex's


@pr.vertex
def vs_vertex_color(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = pr.normalize(u.normal_matrix @ a.normal)
    c = shade(p_eye, n_eye, a.color.rgb, u.lighting)
    return pos_clip, pr.varyings(color=pr.flat(pr.vec4(c, u.alpha)))


@pr.vertex
def vs_faces(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)  # in clip coordinates
    c_eye = (u.model_view @ pr.vec4(a.centroid, 1.0)).xyz  # triangle's centroid, eye space
    n_eye = pr.normalize(u.normal_matrix @ a.normal)  # its face normal, eye coordinates
    c = shade(c_eye, n_eye, u.base_color, u.lighting)
    return pos_clip, pr.varyings(color=pr.vec4(c, u.alpha))


@pr.vertex
def vs_faces_vertex_color(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)
    c_eye = (u.model_view @ pr.vec4(a.centroid, 1.0)).xyz
    n_eye = pr.normalize(u.normal_matrix @ a.normal)
    c = shade(c_eye, n_eye, a.color.rgb, u.lighting)
    return pos_clip, pr.varyings(color=pr.vec4(c, u.alpha))


@pr.fragment
def fs(v, u):
    return v.color  # flat, or the same at the three corners: constant over the triangle


program = pr.Program(vs, fs)
program_vertex_color = pr.Program(vs_vertex_color, fs)
program_faces = pr.Program(vs_faces, fs)
program_faces_vertex_color = pr.Program(vs_faces_vertex_color, fs)


def attributes(positions, faces, colors=None):
    """The un-indexed attributes of ``program_faces`` (draw them with ``indices=None``); see
    ``pyraster.meshes.flat_attributes``."""
    return _meshes.flat_attributes(positions, faces, colors)


def uniforms(model, view, projection, lights=(), material=None, **options):
    """The uniforms of this set; ``options``: ``specular``, ``viewer``, ``lights_in`` (see
    ``pyraster.lighting.uniforms``)."""
    return _lighting.uniforms(model, view, projection, lights, material, **options)
