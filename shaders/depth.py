"""Depth visualization: the distance along the viewing axis as grey, black at near, white at far.

    g = (d - near) / (far - near),   d = -z_eye

Linear in eye-space depth, unlike the depth buffer's window z (which crowds towards 1 under a
perspective projection). ``d`` is affine on each triangle in eye space, so perspective-correct
interpolation gives it exactly at every pixel.

Attributes: ``position`` (x, y, z) in object space.
Uniforms:   ``mvp``, ``model_view`` and ``depth_range`` (near, far), from
            ``uniforms(model, view, projection)`` (near and far read from the projection matrix
            unless given).
"""
import numpy as np

import pyraster as pr


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj  # in clip coordinates
    p_eye = u.model_view @ p_obj  # in eye coordinates
    return pos_clip, pr.varyings(d=-p_eye.z)  # distance in front of the eye, along the viewing axis


@pr.fragment
def fs(v, u):
    near, far = u.depth_range
    g = pr.saturate((v.d - near) / (far - near))
    return pr.vec4(pr.vec3(g), 1.0)


program = pr.Program(vs, fs)


def near_far(projection) -> tuple[float, float]:
    """The near and far distances of an OpenGL perspective or orthographic projection matrix."""
    m = np.asarray(projection, dtype=np.float64)
    a, b = m[2, 2], m[2, 3]
    if m[3, 2] == -1.0 and m[3, 3] == 0.0:  # perspective: a = (f+n)/(n-f), b = 2fn/(n-f)
        return b / (a - 1.0), b / (a + 1.0)
    if m[3, 2] == 0.0 and m[3, 3] == 1.0:  # orthographic: a = -2/(f-n), b = -(f+n)/(f-n)
        return (b + 1.0) / a, (b - 1.0) / a
    raise ValueError("not an OpenGL perspective or orthographic matrix: give near and far")


def uniforms(model, view, projection, near=None, far=None):
    """``mvp``, ``model_view`` and ``depth_range`` (near, far) for these matrices."""
    model, view, projection = (np.asarray(x, dtype=np.float64) for x in (model, view, projection))
    if near is None or far is None:
        n, f = near_far(projection)
        near = n if near is None else near
        far = f if far is None else far
    mv = view @ model
    return {"mvp": projection @ mv, "model_view": mv, "depth_range": (float(near), float(far))}
