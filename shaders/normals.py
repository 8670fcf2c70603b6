"""Normals as colour: the eye-space unit normal n mapped to RGB as 0.5 + 0.5*n.

A debugging view: x (right) shows red, y (up) green, z (towards the viewer) blue, so a surface
facing the camera is lavender (0.5, 0.5, 1.0). Normals are interpolated and renormalized per
fragment, as ``phong`` does; a wrong normal matrix shows up here first.

Attributes: ``position`` and ``normal`` (x, y, z) in object space.
Uniforms:   ``mvp`` and ``normal_matrix`` (inverse transpose of the model-view's 3x3), from
            ``uniforms(model, view, projection)``.
"""
import numpy as np

import pyraster as pr
from pyraster.scene import normal_matrix as _normal_matrix


@pr.vertex
def vs(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)  # in clip coordinates
    n_eye = u.normal_matrix @ a.normal  # in eye coordinates; normalized per fragment
    return pos_clip, pr.varyings(n_eye=n_eye)


@pr.fragment
def fs(v, u):
    n = pr.normalize(v.n_eye)
    return pr.vec4(n * 0.5 + 0.5, 1.0)


program = pr.Program(vs, fs)


def uniforms(model, view, projection):
    """``mvp`` and ``normal_matrix`` for these matrices."""
    model, view, projection = (np.asarray(x, dtype=np.float64) for x in (model, view, projection))
    mv = view @ model
    return {"mvp": projection @ mv, "normal_matrix": _normal_matrix(mv)}
