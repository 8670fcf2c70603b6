"""Screen-space derivatives of varyings (a fragment shader's 4th argument, GLSL's dFdx/dFdy).

The grazing quad of test_rasterization has u = 0 on its near edge and 1 on its far edge; its exact
u at any screen point comes from casting the ray through that point onto the ground plane, so
du/dx and du/dy are known analytically (central differences of the exact u, step 1e-3 px).
"""
from __future__ import annotations

import numpy as np
from test_rasterization import _grazing_quad

import pyraster as pr


@pr.vertex
def vs(a, u):
    return a.position, (a.color,)


@pr.fragment
def fs_derivatives(v, u, frag, dv):
    v_dx, v_dy = dv
    return (v_dx[0][0], v_dy[0][0], v[0][0], 1.0)  # du/dx, du/dy, u


DERIV = pr.Program(vs, fs_derivatives)
DERIV_AFFINE = pr.Program(vs, fs_derivatives, interpolation="affine")


def _exact_u(mvp, z_near, z_far, x, y, W):
    """u of the ground point seen through window point (x, y) (y down), exactly."""
    inv = np.linalg.inv(mvp)
    ndc = np.stack([x / (W / 2) - 1, 1 - y / (W / 2)], -1)

    def unproject(z):
        p = np.concatenate([ndc, np.full(ndc.shape[:-1] + (1,), z), np.ones(ndc.shape[:-1] + (1,))], -1)
        q = p @ inv.T
        return q[..., :3] / q[..., 3:]

    p0, p1 = unproject(-1.0), unproject(1.0)
    t = p0[..., 1] / (p0[..., 1] - p1[..., 1])
    hit = p0 + t[..., None] * (p1 - p0)
    return (hit[..., 2] - z_near) / (z_far - z_near)


def _render(program, W=64):
    mvp, pos, colors, tris, (z_near, z_far) = _grazing_quad(W)
    fb = pr.Framebuffer(W, W, color="rgba32f", depth=None).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, program, {"position": pos, "color": colors}, tris, depth_func=None)
    covered = fb.color[..., 3] > 0
    yy, xx = np.mgrid[0:W, 0:W] + 0.5
    h = 1e-3
    def u_at(x, y):
        return _exact_u(mvp, z_near, z_far, x, y, W)

    du_dx = (u_at(xx + h, yy) - u_at(xx - h, yy)) / (2 * h)
    du_dy = (u_at(xx, yy + h) - u_at(xx, yy - h)) / (2 * h)
    return fb.color.astype(np.float64), covered, du_dx, du_dy


def test_perspective_derivatives_are_exact():
    img, covered, du_dx, du_dy = _render(DERIV)
    assert covered.sum() > 800
    scale = np.abs(du_dy[covered]).max()
    assert scale > 0.01  # u changes down the screen (the quad recedes)
    np.testing.assert_allclose(img[..., 0][covered], du_dx[covered], atol=1e-6 * scale + 1e-7)
    np.testing.assert_allclose(img[..., 1][covered], du_dy[covered], rtol=1e-4, atol=1e-6)
    # du/dy grows towards the horizon: what a texture's level of detail depends on
    rows = np.where(covered.any(1))[0]
    top, bottom = rows.min(), rows.max()
    assert abs(img[top, covered[top]][:, 1]).mean() > 4 * abs(img[bottom, covered[bottom]][:, 1]).mean()


def test_affine_derivatives_are_constant_per_triangle():
    img, covered, _, _ = _render(DERIV_AFFINE)
    # screen-linear u: one gradient per triangle, so at most two distinct values over the quad
    values = {tuple(np.round(p[:2], 9)) for p in img[covered]}
    assert 1 <= len(values) <= 2
