"""Unlit: a colour per vertex, interpolated across the triangle (perspective-correct), or one
colour for the whole draw.

Attributes: ``position`` (x, y, z) in object space; for ``program``, ``color`` (r, g, b) (a fourth
            component, as trimesh's vertex colours have, is ignored: the output is opaque).
Uniforms:   ``mvp``, the 4x4 model-view-projection matrix (object -> clip); for
            ``program_uniform_color``, ``color`` (r, g, b, a).
"""
import pyraster as pr


@pr.vertex
def vs(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)  # in clip coordinates
    return pos_clip, pr.varyings(color=pr.vec4(a.color.rgb, 1.0))


@pr.fragment
def fs(v, u):
    return v.color  # the interpolated RGBA colour


@pr.vertex
def vs_position(a, u):
    return u.mvp @ pr.vec4(a.position, 1.0)  # no varyings at all


@pr.fragment
def fs_uniform_color(v, u):
    return u.color


program = pr.Program(vs, fs)
program_uniform_color = pr.Program(vs_position, fs_uniform_color)
