"""Features that meet in one draw: blending under MSAA, the painter with extra outputs, reversed-Z
with linear depth. Each was built and tested alone; these pin down how they combine."""
import numpy as np
import pytest
from test_outputs import FACES, draw_all, framebuffer, square
from test_painter import PROGRAM, S2, STICK_A, STICK_B, STICK_C, _sticks, zbuffer

import pyraster as pr
from pyraster import scene


def _quad(z: float, color) -> tuple[dict, np.ndarray]:
    pos = np.array([[-1.0, -1.0, z, 1.0], [1.0, -1.0, z, 1.0], [1.0, 1.0, z, 1.0], [-1.0, 1.0, z, 1.0]])
    return {"position": pos, "color": np.tile(color, (4, 1))}, np.array([[0, 1, 2], [0, 2, 3]])


def test_blending_under_msaa_reads_each_sample():
    # GL blends per sample. A half-covered edge pixel holds red in some samples and the clear in
    # the others; blending a translucent quad over it and resolving must equal blending over the
    # resolved image (the blend is linear in the destination).
    S = 24
    tri = {"position": np.array([[-0.9, -0.8, 0.0, 1.0], [0.85, -0.3, 0.0, 1.0], [-0.2, 0.9, 0.0, 1.0]]),
           "color": np.tile([1.0, 0.0, 0.0, 1.0], (3, 1))}
    green = [0.0, 1.0, 0.0, 0.5]
    fb = pr.Framebuffer(S, S, color="rgba32f", depth=None, samples=4).clear((0.0, 0.0, 0.2, 1.0))
    pr.draw(fb, PROGRAM, tri, depth_func=None)
    under = fb.color.copy()
    partial = np.any((under[..., 0] > 0) & (under[..., 0] < 1))
    assert partial, "the triangle's edges must cover some pixels partly"
    pr.draw(fb, PROGRAM, *_quad(0.0, green), depth_func=None, blend="alpha")
    want = under.astype(np.float64) * 0.5
    want[..., 1] += 0.5
    want[..., 3] = 0.5 + under[..., 3] * 0.5  # alpha: one, one_minus_src_alpha
    np.testing.assert_allclose(fb.color, want, atol=1e-6)


def test_painter_split_pieces_keep_their_triangle_ids():
    attrs, idx = _sticks()
    ref_color = zbuffer(attrs, idx, S2)
    fb = pr.Framebuffer(S2, S2, attachments=["triangle_id"]).clear((0.0, 0.0, 0.0, 1.0))
    pr.draw(fb, PROGRAM, attrs, idx, outputs=("color", "triangle_id"))
    ref_ids = fb["triangle_id"].copy()
    fb = pr.Framebuffer(S2, S2, depth=None, attachments=["triangle_id"]).clear((0.0, 0.0, 0.0, 1.0))
    stats = pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, painter="exact",
                    outputs=("color", "triangle_id"))
    assert stats.splits > 0  # the sticks' cycle was split...
    np.testing.assert_array_equal(fb.color, ref_color)
    ids = fb["triangle_id"]
    assert set(np.unique(ids)) == set(range(len(idx))) | {-1}
    # Pieces report the user's triangle. Each stick is two triangles, (p0, p1, p2) and (p0, p2, p3):
    # a pixel centre exactly on their shared diagonal goes to one of them by the fill rule, and a
    # cut vertex snapped onto the 1/256 grid beside that diagonal may tip it to the other one. So:
    # the same stick everywhere, and the same triangle except at centres on a diagonal.
    np.testing.assert_array_equal(ids // 2, ref_ids // 2)
    for y, x in np.argwhere(ids != ref_ids):
        (x0, y0), _, (x2, y2), _ = (STICK_A, STICK_B, STICK_C)[ref_ids[y, x] // 2]
        d = abs((x2 - x0) * (y + 0.5 - y0) - (y2 - y0) * (x + 0.5 - x0)) / np.hypot(x2 - x0, y2 - y0)
        assert d < 1 / 256, (y, x, d)


def test_painter_splits_right_with_reversed_z():
    # Reversed-Z hands the painter negated depths: cut vertices must keep them (a [0, 1] clamp
    # once flattened them to 0 and drew the sticks wrong).
    attrs, idx = _sticks()
    ref = zbuffer(attrs, idx, S2)
    flipped = dict(attrs, position=attrs["position"] * np.array([1.0, 1.0, -1.0, 1.0]))
    fb = pr.Framebuffer(S2, S2).clear((0.0, 0.0, 0.0, 1.0), depth=0.0)
    stats = pr.draw(fb, PROGRAM, flipped, idx, depth_func="greater", depth_write=False,
                    painter="exact")
    assert stats.cycles == ((0, 1, 2, 3, 4, 5),) and stats.splits > 0
    np.testing.assert_array_equal(fb.color, ref)


def test_painter_refuses_multisampled_framebuffers():
    attrs, idx = _sticks()
    fb = pr.Framebuffer(S2, S2, depth=None, samples=4)
    with pytest.raises(ValueError, match="single-sampled"):
        pr.draw(fb, PROGRAM, attrs, idx, depth_func=None, painter="exact")


def test_linear_depth_with_reversed_z():
    # depth_linear inverts the projection; with clip_depth="zero_to_one" the kernel sees z rewritten
    # for OpenGL's clipping, which the inversion must undo: same eye depth as the GL projection.
    near, far = 0.5, 10.0
    got = {}
    for rev in (False, True):
        proj = scene.perspective(60.0, 1.0, near, far, reversed_z=rev)
        fb = framebuffer().clear((0, 0, 0, 1), depth=0.0 if rev else 1.0)
        kw = dict(depth_func="greater", clip_depth="zero_to_one") if rev else {}
        draw_all(fb, square(1.5, lambda x: -4.0 - 0.5 * x), FACES, proj, **kw)
        got[rev] = fb["depth_linear"].copy()
    drawn = np.isfinite(got[False])
    assert drawn.sum() > 60 and np.array_equal(drawn, np.isfinite(got[True]))
    np.testing.assert_allclose(got[True][drawn], got[False][drawn], rtol=2e-6)
