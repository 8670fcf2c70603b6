"""The barycentric built-in inputs and the wireframe set, against numpy references.

References are computed here from the clip positions alone: the vertices projected to the window
in float64, each pixel centre's screen barycentrics from 2D areas, the distance to the line of
each projected edge as |cross| / length, the perspective-correct barycentrics as l_k / w_k
renormalised, and their derivatives by central differences. The pixel's triangle comes from the
``triangle_id`` built-in of the same draw.
"""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import lighting, scene
from pyraster.shaders import wireframe
from pyraster.shaders.wireframe import edge_distance

W, H = 96, 80
VIEW = scene.look_at((0.3, 0.7, 2.6), (0.0, 0.0, 0.0))
PROJ = scene.perspective(45.0, W / H, 0.5, 10.0)
SPHERE_V, SPHERE_F = scene.icosphere(1)  # 80 triangles: edges a few pixels apart, an indexed mesh
MVP = PROJ @ VIEW


@pr.vertex
def vs_probe(a, u):
    return u.mvp @ pr.vec4(a.position, 1.0)


@pr.fragment(outputs=("color", "nop", "dbx", "dby"))
def fs_probe(v, u, gl_BaryCoord, gl_BaryCoordNoPersp, dBaryCoord, dBaryCoordNoPersp):
    d = edge_distance(gl_BaryCoordNoPersp, dBaryCoordNoPersp)
    return pr.vec4(gl_BaryCoord, d), gl_BaryCoordNoPersp, dBaryCoord.dx, dBaryCoord.dy


def _window() -> np.ndarray:
    """(n, 3): window x, y (pixels, y down the rows as gl_FragCoord) and w of each vertex."""
    h = np.c_[SPHERE_V, np.ones(len(SPHERE_V))] @ MVP.T
    return np.c_[(h[:, 0] / h[:, 3] + 1.0) * W / 2, (1.0 - h[:, 1] / h[:, 3]) * H / 2, h[:, 3]]


def _reference(tid: np.ndarray, x: np.ndarray, y: np.ndarray, win: np.ndarray):
    """Per pixel (x, y) of triangle tid: screen barycentrics, edge distances, perspective ones."""
    p = win[SPHERE_F[tid]]  # (n, 3 vertices, 3)

    def screen(px, py):
        ls = []
        for a, b in ((1, 2), (2, 0), (0, 1)):
            ls.append((p[:, b, 0] - p[:, a, 0]) * (py - p[:, a, 1])
                      - (p[:, b, 1] - p[:, a, 1]) * (px - p[:, a, 0]))
        ls = np.stack(ls, 1)
        return ls / ls.sum(1, keepdims=True)

    def perspective(px, py):
        q = screen(px, py) / p[:, :, 2]
        return q / q.sum(1, keepdims=True)

    lsc = screen(x, y)
    dist = []
    for a, b in ((1, 2), (2, 0), (0, 1)):
        e = p[:, b, :2] - p[:, a, :2]
        cross = e[:, 0] * (y - p[:, a, 1]) - e[:, 1] * (x - p[:, a, 0])
        dist.append(np.abs(cross) / np.hypot(e[:, 0], e[:, 1]))
    step = 1e-3
    dbx = (perspective(x + step, y) - perspective(x - step, y)) / (2 * step)
    dby = (perspective(x, y + step) - perspective(x, y - step)) / (2 * step)
    return lsc, np.min(dist, 0), perspective(x, y), dbx, dby


@pytest.fixture(scope="module")
def probe():
    targets = {"nop": "rgb32f", "dbx": "rgb32f", "dby": "rgb32f", "triangle_id": None}
    fb = pr.Framebuffer(W, H, color="rgba32f", attachments=targets)
    fb.clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, pr.Program(vs_probe, fs_probe), {"position": SPHERE_V}, SPHERE_F, {"mvp": MVP}, cull="back",
            outputs=("color", "nop", "dbx", "dby", "triangle_id"))
    tid = fb["triangle_id"]
    py, px = np.nonzero(tid >= 0)
    return fb, tid[py, px], px + 0.5, py + 0.5, (py, px)


def test_barycentric_inputs_match_numpy(probe):
    fb, tid, x, y, at = probe
    assert len(tid) > 1500  # the sphere fills much of the view
    lsc, dist, bary, dbx, dby = _reference(tid, x, y, _window())
    np.testing.assert_allclose(fb["nop"][at], lsc, atol=2e-5)
    np.testing.assert_allclose(fb.color[at][:, :3], bary, atol=2e-5)
    np.testing.assert_allclose(fb["dbx"][at], dbx, atol=2e-5, rtol=1e-3)
    np.testing.assert_allclose(fb["dby"][at], dby, atol=2e-5, rtol=1e-3)
    # the distance to the nearest edge, in pixels: exact (float32 storage), also far from edges
    np.testing.assert_allclose(fb.color[at][:, 3], dist, rtol=1e-5, atol=2e-4)
    assert dist.max() > 4.0 and dist.min() < 0.2


def _edges_image(width: float, cull="none") -> np.ndarray:
    """The wireframe set on a black unlit surface with white lines: the image is the edge coverage."""
    black = lighting.Material(color=(0.0, 0.0, 0.0), ka=0.0, kd=0.0, ks=0.0)
    u = wireframe.uniforms(np.eye(4), VIEW, PROJ, [lighting.directional((0.0, 0.0, 1.0))], black,
                           line_color=(1.0, 1.0, 1.0), line_width=width)
    fb = pr.Framebuffer(W, H).clear((0.0, 0.0, 0.0, 1.0))
    pr.draw(fb, wireframe.program, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull=cull)
    return fb.color[:, :, 0].astype(np.float64) / 255.0


def _back_edge_distance(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Each pixel's distance to the nearest edge segment of a triangle facing away (hidden)."""
    win = _window()
    p = win[SPHERE_F][:, :, :2]
    area = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
            - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))
    back = p[area > 0]  # counter-clockwise in GL's y-up window is clockwise here (y down): front
    best = np.full(x.shape, np.inf)
    q = np.c_[x, y]
    for a, b in ((0, 1), (1, 2), (2, 0)):
        s0, s1 = back[:, a], back[:, b]
        e = s1 - s0
        t = np.clip(((q[:, None] - s0) * e).sum(2) / (e * e).sum(1), 0.0, 1.0)
        d = np.linalg.norm(q[:, None] - (s0 + t[..., None] * e), axis=2)
        best = np.minimum(best, d.min(1))
    return best


def test_wireframe_width_antialiasing_and_hidden_edges(probe):
    fb, tid, x, y, at = probe
    width = 1.5
    img = _edges_image(width)
    dist = _reference(tid, x, y, _window())[1]
    # the coverage of a line `width` pixels wide: a box filter across its border (8-bit rounding)
    expected = np.clip(0.5 * width + 0.5 - dist, 0.0, 1.0)
    np.testing.assert_allclose(img[at], expected, atol=0.6 / 255)
    assert np.count_nonzero((expected > 0.05) & (expected < 0.95)) > 200  # anti-aliased borders exist
    # hidden edges: where only a back triangle's edge passes, the front surface shows, no line
    hidden = (_back_edge_distance(x, y) < 0.4) & (dist > width + 1.0)
    assert np.count_nonzero(hidden) > 100
    assert np.all(img[at][hidden] == 0.0)
    # ... and they are back edges the set draws when the front is taken away (culled)
    assert np.mean(_edges_image(width, cull="front")[at][hidden] > 0.5) > 0.95


def test_wireframe_width_is_in_pixels_and_bad_width():
    thin, wide = _edges_image(1.0, cull="back"), _edges_image(3.0, cull="back")
    assert 2.0 < wide.sum() / thin.sum() < 3.5  # three times the width, less where lines meet
    with pytest.raises(ValueError, match="line_width"):
        wireframe.uniforms(np.eye(4), VIEW, PROJ, line_width=float("nan"))
    with pytest.raises(ValueError, match="line_color"):
        wireframe.uniforms(np.eye(4), VIEW, PROJ, line_color=(1.0, 0.0))
