"""Instanced drawing: ``draw(..., instances=N)``, per-instance attributes (``pr.per_instance``,
glVertexAttribDivisor), gl_InstanceID, and gl_PrimitiveID / ``triangle_id`` counted per instance,
against llvmpipe's glDrawArraysInstanced / glDrawElementsInstanced and against the merged mesh."""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr
from pyraster import gl_reference

needs_gl = pytest.mark.skipif(
    not gl_reference.available(),
    reason="llvmpipe reference unavailable: needs moderngl and headless EGL (Mesa llvmpipe)")


@pr.vertex
def inst_vs(a, u, gl_InstanceID):
    s = 1.0 + (gl_InstanceID % 3) * 0.25
    p = a.position * s + a.offset
    k = (gl_InstanceID % 7) / 7.0
    return pr.vec4(p.x, p.y, 0.0, 1.0), pr.varyings(color=a.color * a.tint, k=pr.flat(k))


@pr.fragment
def inst_fs(v, u):
    return pr.vec4(v.color.x, v.color.y, v.k, 1.0)


@pr.fragment
def inst_prim_fs(v, u, gl_PrimitiveID):
    return pr.vec4(v.color.x, gl_PrimitiveID * 0.125, v.k, 1.0)


INST = pr.Program(inst_vs, inst_fs)
INST_PRIM = pr.Program(inst_vs, inst_prim_fs)

GL_VS = """#version 330
in vec2 position; in vec3 color; in vec2 offset; in vec3 tint;
out vec3 v_color; flat out float v_k;
void main() {
    float s = 1.0 + float(gl_InstanceID % 3) * 0.25;
    vec2 p = position * s + offset;
    gl_Position = vec4(p, 0.0, 1.0);
    v_color = color * tint;
    v_k = float(gl_InstanceID % 7) / 7.0;
}
"""
GL_FS = """#version 330
in vec3 v_color; flat in float v_k; out vec4 f;
void main() { f = vec4(v_color.x, v_color.y, v_k, 1.0); }
"""
GL_PRIM_FS = """#version 330
in vec3 v_color; flat in float v_k; out vec4 f;
void main() { f = vec4(v_color.x, float(gl_PrimitiveID) * 0.125, v_k, 1.0); }
"""


def _mesh(rng, primitive: str):
    """A small mesh (a jittered hexagon: a fan's rim, a strip's zig-zag, or six triangles round
    its centre) on the 1/64 grid (its scaled copies exact in float32), and its indices."""
    t = np.arange(6) * np.pi / 3
    rim = np.round(np.stack([np.cos(t), np.sin(t)], -1) * 0.045 * 64 + rng.integers(-1, 2, (6, 2))) / 64
    pos = np.vstack([[0.0, 0.0], rim])
    idx = {"triangles": np.array([[0, k + 1, (k + 1) % 6 + 1] for k in range(6)]),
           "triangle_strip": np.array([1, 2, 6, 3, 5, 4]), "triangle_fan": np.array([0, 1, 2, 3, 4, 5, 6, 1]),
           "points": None, "lines": np.array([1, 2, 2, 3, 3, 4, 4, 5, 0, 6]),
           "line_strip": np.array([1, 2, 3, 4, 5, 6]), "line_loop": np.array([1, 3, 5, 0])}[primitive]
    return pos, rng.uniform(0.2, 1.0, (7, 3)), idx


def _instances(rng, n: int):
    """Per-instance offsets at random subpixel positions (float32 values, so that both sides
    start from the same numbers; off any exact grid, where ties at pixel centres would test the
    line rules rather than instancing) and tints."""
    offsets = rng.uniform(-0.88, 0.88, (n, 2)).astype(np.float32).astype(np.float64)
    return offsets, rng.uniform(0.3, 1.0, (n, 3))


@needs_gl
@pytest.mark.parametrize("primitive", ["triangles", "triangle_strip", "triangle_fan", "points", "lines",
                                       "line_strip", "line_loop"])
def test_instances_match_llvmpipe(primitive):
    rng = np.random.default_rng(len(primitive))
    size, count = 256, 300
    pos, color, idx = _mesh(rng, primitive)
    offsets, tints = _instances(rng, count)
    prim_id = primitive.startswith("triangle")  # gl_PrimitiveID: the triangle modes
    fb = pr.Framebuffer(size, size).clear((0.0, 0.0, 0.0, 0.0))
    attrs = {"position": pos, "color": color, "offset": pr.per_instance(offsets),
             "tint": pr.per_instance(tints)}
    stats = pr.draw(fb, INST_PRIM if prim_id else INST, attrs, idx, primitive=primitive,
                    instances=count, depth_func=None, point_size=3.0)
    r = gl_reference.get_renderer(size, size)
    prog = r.program(GL_VS, GL_PRIM_FS if prim_id else GL_FS)
    gl_idx = None if idx is None else idx.reshape(-1)
    buffers = {"position": pos, "color": color, "offset": offsets, "tint": tints}
    gl_color, _ = r.render(prog, buffers, gl_idx, per_instance=("offset", "tint"), primitive=primitive,
                           instances=count, depth_func=None, point_size=3.0)
    ours, theirs = fb.color[..., 3] > 0, gl_color[..., 3] > 0
    assert stats.triangles % count == 0 and theirs.sum() > 1000
    assert (ours != theirs).sum() == 0, np.argwhere(ours != theirs)[:8]
    diff = np.abs(fb.color.astype(int) - gl_color.astype(int)).max(-1)[ours]
    if primitive in ("lines", "line_strip", "line_loop"):
        # as tests/test_primitives.py's lines: llvmpipe's float32 interpolation along a line
        # differs by more than 1/255 at a few pixels (0.05% here, up to 10/255, the same when
        # the merged mesh is drawn without instancing on both sides)
        assert np.mean(diff <= 1) >= 0.999, (np.mean(diff <= 1), diff.max())
    else:
        assert diff.max() <= 1, diff.max()


@pr.vertex
def merged_vs(a, u):
    s = 1.0 + a.inst_k * 0.25
    p = a.position * s + a.offset
    return pr.vec4(p.x, p.y, 0.0, 1.0), pr.varyings(color=a.color * a.tint, k=pr.flat(a.k))


MERGED = pr.Program(merged_vs, inst_fs)


def _merged(pos, color, idx, offsets, tints, div: int = 1):
    """The instances as one mesh, built by hand: what instancing must draw."""
    n, count = len(pos), len(offsets) * div
    inst = np.repeat(np.arange(count), n)
    rows = inst // div
    attrs = {"position": np.tile(pos, (count, 1)), "color": np.tile(color, (count, 1)),
             "offset": offsets[rows], "tint": tints[rows], "inst_k": (inst % 3).astype(float),
             "k": (inst % 7) / 7.0}
    return attrs, (idx[None] + n * np.arange(count)[:, None, None]).reshape(-1, idx.shape[-1])


@pytest.mark.parametrize("div", [1, 3])
def test_instances_draw_the_merged_mesh_bit_for_bit(div):
    rng = np.random.default_rng(3)
    pos, color, idx = _mesh(rng, "triangles")
    offsets, tints = _instances(rng, 20)
    fb = pr.Framebuffer(96, 96, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    attrs = {"position": pos, "color": color, "offset": pr.per_instance(offsets, divisor=div),
             "tint": pr.per_instance(tints, divisor=div)}
    stats = pr.draw(fb, INST, attrs, idx, instances=20 * div, depth_func=None)
    assert stats.triangles == 6 * 20 * div
    ref = pr.Framebuffer(96, 96, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    mattrs, midx = _merged(pos, color, idx, offsets, tints, div)
    pr.draw(ref, MERGED, mattrs, midx, depth_func=None)
    assert fb.color[..., 3].sum() > 200
    np.testing.assert_array_equal(fb.color, ref.color)


def test_triangle_ids_and_primitive_ids_restart_per_instance():
    rng = np.random.default_rng(4)
    pos, color, idx = _mesh(rng, "triangles")
    offsets = np.array([[-0.5, -0.5], [0.5, 0.5], [0.5, -0.5]])
    fb = pr.Framebuffer(64, 64, color="rgba32f", attachments=["triangle_id"]).clear((0.0, 0.0, 0.0, 0.0))
    attrs = {"position": pos * 8, "color": color, "offset": pr.per_instance(offsets),
             "tint": pr.per_instance(np.ones((3, 3)))}
    pr.draw(fb, INST_PRIM, attrs, idx, instances=3, depth_func=None, outputs=("color", "triangle_id"))
    ids, drawn = fb.target("triangle_id"), fb.color[..., 3] > 0
    assert set(np.unique(ids[drawn])) == set(range(6)) and (ids[~drawn] == -1).all()
    # gl_PrimitiveID as green (id / 8): the same per-instance count
    np.testing.assert_array_equal(np.rint(fb.color[..., 1][drawn] * 8), ids[drawn])
    # each of the three instances has all six
    for cx, cy in ((16, 48), (48, 16), (48, 48)):
        assert set(np.unique(ids[cy - 10:cy + 10, cx - 10:cx + 10])) == set(range(-1, 6))


@pr.vertex
def ids_vs(a, u, gl_VertexID, gl_InstanceID):
    return (pr.vec4(a.position.x + gl_InstanceID * 0.5, a.position.y, 0.0, 1.0),
            pr.varyings(c=pr.flat(pr.vec3(gl_VertexID * 0.25, gl_InstanceID * 0.25, 0.0))))


@pr.fragment
def ids_fs(v, u):
    return pr.vec4(v.c, 1.0)


def test_vertex_id_stays_per_vertex_and_instance_id_counts_instances():
    # three triangles per instance, no indices: gl_VertexID 2, 5, 8 provoke them in every instance
    x = np.array([-0.95, -0.8, -0.95])
    pos = np.vstack([np.stack([x, np.array(y)], -1) for y in ([0.6, 0.6, 0.9], [0.1, 0.1, 0.4],
                                                               [-0.4, -0.4, -0.1])])
    fb = pr.Framebuffer(64, 64, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, pr.Program(ids_vs, ids_fs), {"position": pos}, instances=4, depth_func=None)
    for i in range(4):
        for t in range(3):
            px = int(((-0.9 + 0.5 * i) + 1) * 32)
            py = int((1 - (0.7 - 0.5 * t)) * 32)
            np.testing.assert_allclose(fb.color[py, px, :2], [(3 * t + 2) * 0.25, i * 0.25])


def test_zero_instances_draw_nothing():
    rng = np.random.default_rng(5)
    pos, color, idx = _mesh(rng, "triangles")
    fb = pr.Framebuffer(16, 16).clear()
    attrs = {"position": pos, "color": color, "offset": pr.per_instance(np.zeros((0, 2))),
             "tint": pr.per_instance(np.zeros((0, 3)))}
    stats = pr.draw(fb, INST, attrs, idx, instances=0)
    assert stats.triangles == 0 and stats.fragments == 0 and not fb.color.any()


@pytest.mark.parametrize("kwargs, attrs, error, match", [
    (dict(instances=-1), {}, ValueError, "instances must be >= 0"),
    (dict(instances=2.0), {}, TypeError, "instances must be an integer"),
    (dict(instances=True), {}, TypeError, "instances must be an integer"),
    (dict(instances="3"), {}, TypeError, "instances must be an integer"),
    (dict(instances=5), {}, ValueError, r"'offset' has 4 rows; 5 instances with divisor 1 read 5"),
    (dict(instances=9), {"offset": pr.per_instance(np.zeros((4, 2)), divisor=2)}, ValueError,
     "divisor 2 read 5"),
    (dict(instances=2), {"position": pr.per_instance(np.zeros((7, 2))),
                         "color": pr.per_instance(np.zeros((7, 3)))}, ValueError,
     "every attribute is per instance"),
    (dict(instances=2), {"tint": np.ones((5, 3))}, ValueError, "different vertex counts"),
])
def test_bad_instancing_input_is_a_clear_error(kwargs, attrs, error, match):
    rng = np.random.default_rng(6)
    pos, color, idx = _mesh(rng, "triangles")
    base = {"position": pos, "color": color, "offset": pr.per_instance(np.zeros((4, 2))),
            "tint": pr.per_instance(np.ones((4, 3)))}
    fb = pr.Framebuffer(16, 16).clear()
    with pytest.raises(error, match=match):
        pr.draw(fb, INST, {**base, **attrs}, idx, **kwargs)
    assert not fb.color.any()


@pytest.mark.parametrize("divisor", [0, -1, 1.5, True])
def test_bad_divisor_is_a_clear_error(divisor):
    with pytest.raises(ValueError, match="divisor must be an integer >= 1"):
        pr.per_instance(np.zeros((3, 2)), divisor=divisor)


def test_a_shader_called_from_python_sees_its_instance_row():
    offsets = np.array([[0.0, 0.0], [0.5, -0.5], [1.0, 1.0]])
    attrs = {"position": np.array([[0.25, 0.5]]), "color": np.ones((1, 3)),
             "offset": pr.per_instance(offsets, divisor=2), "tint": pr.per_instance(np.full((4, 3), 0.5))}
    a = pr.as_attributes(attrs, 0, instance=3)  # divisor 2: instance 3 reads row 1
    assert tuple(a.offset) == (0.5, -0.5) and tuple(a.tint) == (0.5, 0.5, 0.5)
    pos, v = inst_vs(a, pr.as_uniforms({}), 3)  # gl_InstanceID 3: scale 1 + (3 % 3) * 0.25
    assert tuple(pos) == (0.75, 0.0, 0.0, 1.0) and v.k == 3 / 7
