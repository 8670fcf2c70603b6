"""Face culling and degenerate triangles.

Winding is judged as OpenGL does: counter-clockwise (CCW) in window coordinates with y up, which
is the same as CCW in NDC (pyraster's images have row 0 at the top, so a CCW triangle appears
clockwise in the numpy image). One program for the whole file: clip-space positions as given.
"""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import scene


@pr.vertex
def vs(a, u):
    return (a.position[0], a.position[1], a.position[2], a.position[3]), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


PROG = pr.Program(vs, fs)
W = H = 16

# CCW in NDC (y up): (-0.6, -0.6) -> (0.6, -0.6) -> (0, 0.6) turns left.
CCW = np.array([[-0.6, -0.6, 0.0, 1.0], [0.6, -0.6, 0.0, 1.0], [0.0, 0.6, 0.0, 1.0]])
CW = CCW[[0, 2, 1]]
COLOR = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def _fresh():
    return pr.Framebuffer(W, H).clear((0.0, 0.0, 0.0, 0.0), 1.0)


def _draw(fb, pos, col=None, indices=None, **state):
    pos = np.asarray(pos, float)
    col = np.full((len(pos), 3), 0.5) if col is None else col
    return pr.draw(fb, PROG, {"position": pos, "color": col}, indices, **state)


def _signed_area_ndc(p):
    (x0, y0), (x1, y1), (x2, y2) = p[:, :2] / p[:, 3:]
    return (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)


def test_winding_of_the_test_triangles():
    assert _signed_area_ndc(CCW) > 0 > _signed_area_ndc(CW)


@pytest.mark.parametrize("winding", ["ccw", "cw"])
@pytest.mark.parametrize("front_face", ["ccw", "cw"])
@pytest.mark.parametrize("cull", ["none", "back", "front"])
def test_cull_and_front_face(cull, front_face, winding):
    pos = CCW if winding == "ccw" else CW
    col = COLOR if winding == "ccw" else COLOR[[0, 2, 1]]  # same colour at the same place
    is_front = winding == front_face
    drawn = cull == "none" or (cull == "back") == is_front
    fb = _fresh()
    stats = _draw(fb, pos, col, cull=cull, front_face=front_face)
    assert stats.triangles == 1 and stats.degenerate == 0
    if drawn:
        ref = _fresh()
        _draw(ref, CCW, COLOR)  # the same pixels whatever the winding and state
        assert stats.culled == 0 and stats.drawn == 1
        assert stats.fragments == (ref.color[..., 3] > 0).sum() > 40
        assert np.array_equal(fb.color, ref.color) and np.array_equal(fb.depth, ref.depth)
    else:
        assert stats.culled == 1 and stats.drawn == 0 and stats.fragments == 0
        assert not fb.color.any() and np.all(fb.depth == 1.0)


def test_mixed_windings_in_one_draw():
    left = CCW * [0.5, 1, 1, 1] - [0.5, 0, 0, 0]  # x scaled by 0.5 keeps the winding
    right = CW * [0.5, 1, 1, 1] + [0.5, 0, 0, 0]
    pos = np.vstack([left, right])
    col = np.vstack([np.tile([1.0, 0.0, 0.0], (3, 1)), np.tile([0.0, 1.0, 0.0], (3, 1))])
    for cull, front_face, want_red, want_green in [("back", "ccw", True, False),
                                                   ("front", "ccw", False, True),
                                                   ("back", "cw", False, True), ("none", "cw", True, True)]:
        fb = _fresh()
        stats = _draw(fb, pos, col, cull=cull, front_face=front_face)
        assert stats.culled == 2 - want_red - want_green
        assert (fb.color[..., 0] == 255).any() == want_red
        assert (fb.color[..., 1] == 255).any() == want_green


def test_culling_uses_the_winding_after_projection():
    # Perspective: a triangle facing the camera (CCW seen from the eye) is front; seen from behind
    # (camera turned round via the model matrix rotating the triangle 180 degrees) it is back.
    proj = scene.perspective(60.0, 1.0, 0.1, 10.0)
    tri = np.array([[-1.0, -1.0, -3.0, 1.0], [1.0, -1.0, -3.0, 1.0], [0.0, 1.0, -3.0, 1.0]])  # CCW from +z
    clip = tri @ proj.T
    flipped = (tri * [-1, 1, 1, 1])  # mirrored in x: now CW seen from the eye
    clip2 = flipped @ proj.T
    fb = _fresh()
    assert _draw(fb, clip, cull="back").culled == 0
    assert _draw(_fresh(), clip2, cull="back").culled == 1
    assert _draw(_fresh(), clip2, cull="front").culled == 0
    # All of w negated: the same point in homogeneous space, the same winding after the divide.
    # (Such a triangle is behind the eye in clip space and must not be drawn at all.)
    stats = _draw(_fresh(), -clip, cull="none")
    assert stats.fragments == 0


@pytest.mark.parametrize("cull", ["none", "back"])
def test_clipped_triangles_are_culled_by_their_winding(cull):
    # One vertex behind the eye (w < 0): after near-plane clipping the winding is still the
    # winding seen from the eye.
    proj = scene.perspective(90.0, 1.0, 0.1, 10.0)
    world = np.array([[-1.0, -0.5, -2.0, 1.0], [1.0, -0.5, -2.0, 1.0], [0.0, -0.5, 2.0, 1.0]])
    clip = world @ proj.T
    assert clip[2, 3] < 0
    # The winding of the visible part, in NDC: the two front vertices and the point where the
    # edge to the vertex behind the eye meets the near plane (z = -w).
    a, b = clip[0], clip[1]
    t = (a[2] + a[3]) / ((a[2] + a[3]) - (clip[2, 2] + clip[2, 3]))
    c = a + t * (clip[2] - a)
    front_ccw = _signed_area_ndc(np.array([a, b, c])) > 0
    for front_face, is_front in (("ccw", front_ccw), ("cw", not front_ccw)):
        fb = _fresh()
        stats = _draw(fb, clip, cull=cull, front_face=front_face)
        assert stats.clipped == 1
        visible = cull == "none" or is_front
        assert (stats.fragments > 0) == visible
        assert (stats.drawn > 0) == visible


# ----------------------------------------------------------------------------------------------
# Degenerate triangles: zero area after snapping. Nothing is drawn even where pixel centres lie
# exactly on them, and each is counted in stats.degenerate.

_YC = 1.0 - 2.0 * 8.5 / H  # NDC y of the centres of row 8
_XC = 2.0 * 4.5 / W - 1.0  # NDC x of the centres of column 4
DEGENERATE = {
    "one point": [[0.1, 0.1], [0.1, 0.1], [0.1, 0.1]],
    "repeated vertex": [[-0.5, -0.5], [0.5, 0.7], [-0.5, -0.5]],
    "repeated vertex at a centre": [[_XC, _YC], [_XC, _YC], [0.5, 0.5]],
    "collinear": [[-0.8, -0.8], [0.1, 0.1], [0.7, 0.7]],
    "collinear through row centres": [[-1.0, _YC], [0.2, _YC], [1.0, _YC]],
    "collinear through column centres": [[_XC, -1.0], [_XC, 1.0], [_XC, 0.3]],
    "collinear, middle vertex last": [[-0.9, 0.3], [0.9, -0.3], [0.0, 0.0]],
    "below the subpixel grid": [[0.0, 0.0], [0.5, 0.0], [0.25, 1e-6]],
}


@pytest.mark.parametrize("cull", ["none", "back"])
@pytest.mark.parametrize("name", list(DEGENERATE))
def test_degenerate_triangles_draw_nothing(name, cull):
    xy = np.array(DEGENERATE[name])
    pos = np.column_stack([xy, np.zeros(3), np.ones(3)])
    fb = _fresh()
    stats = _draw(fb, pos, cull=cull)
    assert stats.degenerate == 1 and stats.drawn == 0 and stats.fragments == 0
    assert stats.culled == 0 and stats.outside == 0
    assert not fb.color.any() and np.all(fb.depth == 1.0)


def test_degenerate_triangles_among_normal_ones():
    tris = [np.column_stack([np.array(DEGENERATE[k]), np.zeros(3), np.ones(3)]) for k in DEGENERATE]
    pos = np.vstack(tris[:3] + [CCW] + tris[3:])
    fb = _fresh()
    stats = _draw(fb, pos, np.tile(COLOR, (len(DEGENERATE) + 1, 1)))
    assert stats.triangles == len(DEGENERATE) + 1
    assert stats.degenerate == len(DEGENERATE) and stats.drawn == 1
    ref = _fresh()
    _draw(ref, CCW, COLOR)
    assert np.array_equal(fb.color, ref.color) and np.array_equal(fb.depth, ref.depth)


def test_degenerate_through_an_index_buffer():
    pos = np.vstack([CCW, [[0.9, 0.9, 0.0, 1.0]]])
    idx = np.array([[0, 1, 2], [0, 0, 1], [2, 2, 2], [3, 3, 0]])
    fb = _fresh()
    stats = _draw(fb, pos, indices=idx)
    assert stats.triangles == 4 and stats.degenerate == 3 and stats.drawn == 1
