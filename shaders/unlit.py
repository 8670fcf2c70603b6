"""Unlit: each vertex's colour, interpolated across the triangle (perspective-correct).

Attributes: ``position`` (x, y, z) in object space, ``color`` (r, g, b) (a fourth component, as
            trimesh's vertex colours have, is ignored: the output is opaque).
Uniforms:   ``mvp``, the 4x4 model-view-projection matrix (object -> clip).
"""
import pyraster as pr


@pr.vertex
def vs(a, u):
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))  # in clip coordinates
    return pos_clip, (pr.vec4(pr.vec3(a.color), 1.0),)


@pr.fragment
def fs(v, u):
    return v[0]  # the interpolated RGBA colour


program = pr.Program(vs, fs)
