"""gl_PrimitiveID and the ``triangle_id`` output of points and lines: the point's or segment's
index in the draw's list (counted per instance), as GL defines it, also when the fragment shader
reads a flat varying or gl_FrontFacing (then the tile kernel reads each expanded triangle's own
corners, and the id from the primitive-id table). Against llvmpipe."""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import gl_reference

needs_gl = pytest.mark.skipif(
    not gl_reference.available(),
    reason="llvmpipe reference unavailable: needs moderngl and headless EGL (Mesa llvmpipe)")

LINES = ("lines", "line_strip", "line_loop")


@pr.vertex
def id_vs(a, u, gl_InstanceID):
    p = a.position + a.offset
    return pr.vec4(p.x, p.y, 0.0, 1.0), pr.varyings(k=pr.flat(a.k), s=a.k)


@pr.fragment
def id_fs(v, u, gl_PrimitiveID):
    # the id in two base-8 digits (exact in 1/255 steps), the flat varying in blue
    return pr.vec4((gl_PrimitiveID % 8) / 7.0, (gl_PrimitiveID // 8 % 8) / 7.0, v.k, 1.0)


@pr.fragment
def id_ff_fs(v, u, gl_PrimitiveID, gl_FrontFacing):
    g = (gl_PrimitiveID // 8 % 8) / 7.0 if gl_FrontFacing else 0.0
    return pr.vec4((gl_PrimitiveID % 8) / 7.0, g, v.s * 0.0 + v.k, 1.0)


GL_VS = """#version 330
in vec2 position; in float k; in vec2 offset;
flat out float v_k; out float v_s;
void main() { gl_Position = vec4(position + offset, 0.0, 1.0); v_k = k; v_s = k; }
"""
GL_FS = """#version 330
flat in float v_k; in float v_s; out vec4 f;
void main() {
    f = vec4(float(gl_PrimitiveID % 8) / 7.0, float(gl_PrimitiveID / 8 % 8) / 7.0, v_k, 1.0);
}
"""


def _scene(primitive: str, instances: int):
    """Random vertices and their flat values (multiples of 1/8, exact in both), one list for the
    non-instanced draw, a small one with per-instance offsets for the instanced one."""
    rng = np.random.default_rng(len(primitive) + instances)
    n = {"points": 60, "lines": 48, "line_strip": 40, "line_loop": 30}[primitive] if instances == 1 else 8
    spread = 0.9 if instances == 1 else 0.15
    pos = rng.uniform(-spread, spread, (n, 2)).astype(np.float32).astype(np.float64)
    k = rng.integers(0, 9, n) / 8.0
    offsets = np.zeros((1, 2)) if instances == 1 else \
        rng.uniform(-0.8, 0.8, (instances, 2)).astype(np.float32).astype(np.float64)
    return pos, k, offsets


def _draw_both(primitive: str, instances: int, program: pr.Program, width: float = 1.0):
    size = 128
    pos, k, offsets = _scene(primitive, instances)
    fb = pr.Framebuffer(size, size, attachments=["triangle_id"]).clear((0.0, 0.0, 0.0, 0.0))
    attrs = {"position": pos, "k": k, "offset": pr.per_instance(offsets)}
    pr.draw(fb, program, attrs, primitive=primitive, instances=instances, depth_func=None,
            point_size=3.0, line_width=width, outputs=("color", "triangle_id"))
    r = gl_reference.get_renderer(size, size)
    gl_color, _ = r.render(r.program(GL_VS, GL_FS), {"position": pos, "k": k, "offset": offsets}, None,
                           per_instance=("offset",), primitive=primitive, instances=instances,
                           depth_func=None, point_size=3.0, line_width=width)
    return fb, gl_color


@needs_gl
@pytest.mark.parametrize("instances", [1, 40])
@pytest.mark.parametrize("primitive", ["points", *LINES])
@pytest.mark.parametrize("fs", ["flat", "front_facing"])
def test_primitive_ids_of_points_and_lines_match_llvmpipe(primitive, instances, fs):
    program = pr.Program(id_vs, id_fs if fs == "flat" else id_ff_fs)
    fb, gl_color = _draw_both(primitive, instances, program)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert theirs.sum() > 300
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    # every value is exact (no interpolated one reaches the colour): within 1/255 everywhere
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.max() <= 1, (diff.max(), np.argwhere(np.abs(fb.color.astype(int) - gl_color.astype(int))
                                                     .max(-1) > 1)[:8])
    # the triangle_id output is the same id, GL's decoded from its colour
    digits = np.rint(gl_color[..., :2] / 255 * 7).astype(int)
    gl_id = digits[..., 0] + 8 * digits[..., 1]
    ids = fb.target("triangle_id")
    np.testing.assert_array_equal(ids[ours] % 64, gl_id[ours])
    assert (ids[~ours] == -1).all()
    nprim = {"points": 8, "lines": 4, "line_strip": 7, "line_loop": 8}[primitive] if instances > 1 else None
    if nprim is not None:  # counted per instance: every id of one instance, none past it
        assert set(np.unique(ids[ours])) <= set(range(nprim)) and len(np.unique(ids[ours])) > nprim // 2


@needs_gl
@pytest.mark.parametrize("primitive", LINES)
def test_wide_line_ids_match_llvmpipe(primitive):
    fb, gl_color = _draw_both(primitive, 1, pr.Program(id_vs, id_fs), width=3.0)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert (ours != theirs).sum() == 0
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    assert diff.max() <= 1


def test_ids_name_the_point_after_clipping():
    # points 0 and 2 are outside: the ids of those drawn stay their index in the list, with a
    # flat varying read (the kernel's parent is then the square's triangle)
    pos = np.array([[5.0, 5.0], [-0.5, 0.0], [-5.0, 0.0], [0.5, 0.0]])
    fb = pr.Framebuffer(32, 32, attachments=["triangle_id"]).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, pr.Program(id_vs, id_fs), {"position": pos, "k": np.full(4, 0.5),
                                            "offset": pr.per_instance(np.zeros((1, 2)))},
            primitive="points", instances=1, point_size=2.0, depth_func=None,
            outputs=("color", "triangle_id"))
    ids = fb.target("triangle_id")
    assert set(np.unique(ids)) == {-1, 1, 3}
    np.testing.assert_array_equal(np.rint(fb.color[..., 0][ids >= 0] / 255 * 7), ids[ids >= 0])
    assert (fb.color[..., 2][ids >= 0] == 128).all()


@pr.vertex
def tri_vs(a, u, gl_InstanceID):
    x = a.position.x + gl_InstanceID * 0.9 - 0.9
    return pr.vec4(x, a.position.y, 0.0, 1.0), pr.varyings(c=a.position)


@pr.fragment
def tri_bary_fs(v, u, gl_PrimitiveID, gl_BaryCoord):
    return pr.vec4(gl_PrimitiveID * 0.25, gl_BaryCoord.x * 0.0, 0.0, 1.0)


def test_primitive_id_with_barycentrics_counts_per_instance():
    # gl_BaryCoord's set-up once overwrote gl_PrimitiveID with the uncounted parent
    pos = np.array([[-0.4, -0.4], [0.0, -0.4], [-0.4, 0.0], [0.4, 0.4], [0.0, 0.4], [0.4, 0.0]])
    fb = pr.Framebuffer(96, 32, color="rgba32f", attachments=["triangle_id"]).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, pr.Program(tri_vs, tri_bary_fs), {"position": pos}, instances=3, depth_func=None,
            outputs=("color", "triangle_id"))
    ids, drawn = fb.target("triangle_id"), fb.color[..., 3] > 0
    assert set(np.unique(ids[drawn])) == {0, 1}
    np.testing.assert_array_equal(np.rint(fb.color[..., 0][drawn] * 4), ids[drawn])
