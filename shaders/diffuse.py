"""Diffuse (Lambert) lighting per fragment, one directional light.

    c = base * (ambient + max(0, n . l))      clamped to [0, 1] by the framebuffer

Attributes: ``position`` (x, y, z) and ``normal`` (x, y, z), in object space.
Uniforms:   ``mvp`` (object -> clip), ``normal_matrix`` (3x3 inverse transpose of the model-view
            matrix: object normals -> eye space), ``light_dir`` (unit vector towards the light, in
            eye space), ``color`` (r, g, b) base colour, ``ambient`` (float).
"""
import pyraster as pr


@pr.vertex
def vs(a, u):
    pos_clip = u.mvp @ pr.vec4(a.position, 1.0)  # in clip coordinates
    n_eye = u.normal_matrix @ a.normal  # in eye coordinates; normalized per fragment
    return pos_clip, pr.varyings(n_eye=n_eye)


@pr.fragment
def fs(v, u):
    n = pr.normalize(v.n_eye)  # interpolation shortens normals: renormalize
    lambert = max(pr.dot(n, u.light_dir), 0.0)
    return pr.vec4(u.color.rgb * (u.ambient + lambert), 1.0)


program = pr.Program(vs, fs)
