"""The shading language: vec/mat types, operators, swizzles, named varyings, interpolation
qualifiers, GLSL's built-in inputs and struct uniforms, in plain Python and compiled (issue 14).

The qualifiers and built-ins are compared pixel for pixel with llvmpipe running the GLSL that
says the same thing; the rest with numpy and with the same shader called from Python.
"""
from __future__ import annotations

import dataclasses
import inspect
import itertools
import typing

import numba
import numpy as np
import pytest
from conftest import win_to_clip

import pyraster as pr
from pyraster import gl_reference, lighting, scene
from pyraster.frontend import vectors
from pyraster.shaders import phong
from pyraster.shaders.blinn_phong import shade_packed

GL = pytest.mark.skipif(not gl_reference.available(), reason="llvmpipe (moderngl + EGL) not available")
LINE = inspect.currentframe


def _line_of(fn, text: str) -> int:
    """The line number, in this file, of the first line of ``fn`` containing ``text``."""
    src, start = inspect.getsourcelines(fn)
    return start + next(i for i, s in enumerate(src) if text in s)


# ----------------------------------------------------------------------------------------------
# The types in plain Python, against numpy

def test_constructors_follow_glsl():
    p = pr.vec3(1, 2, 3)
    assert type(p) is pr.vec3 and p == (1.0, 2.0, 3.0) and all(type(c) is float for c in p)
    assert pr.vec4(p.xyz, 1.0) == (1.0, 2.0, 3.0, 1.0)
    assert pr.vec3(0.5) == (0.5, 0.5, 0.5)  # broadcast
    assert pr.vec3(pr.vec4(1, 2, 3, 4)) == (1.0, 2.0, 3.0)  # drops w
    assert pr.vec4(pr.vec2(1, 2), pr.vec2(3, 4)) == (1.0, 2.0, 3.0, 4.0)
    assert pr.vec2((5.0, 6.0)) == (5.0, 6.0)  # a plain tuple, the old style
    m4 = pr.mat4(*np.arange(16.0))
    np.testing.assert_array_equal(m4, np.arange(16.0).reshape(4, 4))  # row by row, as numpy
    np.testing.assert_array_equal(pr.mat3(m4), np.arange(16.0).reshape(4, 4)[:3, :3])
    np.testing.assert_array_equal(pr.mat3(2.0), 2.0 * np.eye(3))
    np.testing.assert_array_equal(pr.mat4(pr.mat2(1, 2, 3, 4)), [[1, 2, 0, 0], [3, 4, 0, 0], [0, 0, 1, 0],
                                                                [0, 0, 0, 1]])
    assert type(m4[1]) is pr.vec4 and m4[1] == (4.0, 5.0, 6.0, 7.0)  # m[i] is row i
    for bad in (lambda: pr.vec3(1.0, 2.0), lambda: pr.vec2(1, 2, 3), lambda: pr.mat3(1, 2),
                lambda: pr.vec3(pr.mat3(1.0))):
        with pytest.raises(pr.ShaderError):
            bad()


def test_operators_are_componentwise_with_scalars_on_either_side():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=3), rng.normal(size=3)
    va, vb = pr.vec3(*a), pr.vec3(*b)
    for got, want in ((va + vb, a + b), (va - vb, a - b), (va * vb, a * b), (va / vb, a / b),
                      (va + 2.0, a + 2.0), (2.0 + va, 2.0 + a), (3.0 - va, 3.0 - a), (va * 2, a * 2),
                      (2 * va, 2 * a), (1.0 / va, 1.0 / a), (va / 4.0, a / 4.0), (-va, -a)):
        assert type(got) is pr.vec3
        np.testing.assert_array_equal(got, want)
    m, n = rng.normal(size=(4, 4)), rng.normal(size=(4, 4))
    vm, vn, v4 = pr.mat4(*m.ravel()), pr.mat4(*n.ravel()), pr.vec4(*rng.normal(size=4))
    assert type(vm @ v4) is pr.vec4 and type(vm @ vn) is pr.mat4 and type(vm + vn) is pr.mat4
    np.testing.assert_allclose(vm @ v4, m @ np.array(v4), rtol=1e-15)
    np.testing.assert_allclose(vm @ vn, m @ n, rtol=1e-14)
    np.testing.assert_allclose(v4 @ vm, np.array(v4) @ m, rtol=1e-14)
    assert v4 @ v4 == pytest.approx(float(np.dot(v4, v4)), rel=1e-15)
    np.testing.assert_array_equal(vm * 2.0 - vn, m * 2.0 - n)
    np.testing.assert_array_equal(-vm, -m)


def test_size_mismatches_are_shader_errors_in_python():
    for bad in (lambda: pr.vec3(1.0) + pr.vec4(1.0), lambda: pr.mat3(1.0) @ pr.vec4(1.0),
                lambda: pr.mat3(1.0) * pr.vec3(1.0), lambda: pr.vec3(1.0) + (1.0, 2.0, 3.0),
                lambda: pr.mat2(1.0) @ 2.0):
        with pytest.raises(pr.ShaderError):
            bad()


def _all_swizzles():
    for letters in vectors.SWIZZLE_SETS:
        for k in range(1, 5):
            yield from ("".join(p) for p in itertools.product(letters, repeat=k))


def test_every_swizzle_of_every_set_in_python():
    v4 = pr.vec4(1.0, 2.0, 3.0, 4.0)
    count = 0
    for name in _all_swizzles():
        letters = next(s for s in vectors.SWIZZLE_SETS if name[0] in s)
        want = tuple(v4[letters.index(c)] for c in name)
        got = getattr(v4, name)
        assert (got,) == want if len(name) == 1 else (got == want and type(got) is vectors.VECTORS[len(name)])
        count += 1
    assert count == 3 * (4 + 16 + 64 + 256)
    v2 = pr.vec2(1.0, 2.0)
    assert v2.yx == (2.0, 1.0) and v2.ts == (2.0, 1.0) and v2.gggg == (2.0,) * 4
    for bad in ("xq", "rx", "z", "b", "p", "xyzwx"):
        with pytest.raises((pr.ShaderError, AttributeError)):
            getattr(v2, bad)
    with pytest.raises(AttributeError):
        v2.x = 3.0  # read-only


# ----------------------------------------------------------------------------------------------
# The same values compiled

def _suite(p, q, m, m3, s):
    return (p + q, p - q, p * q, p / q, p + s, s + p, s - p, p * s, s * p, p / s, s / p, -p,
            m @ p, m @ m, p @ m, p @ q, m * s, m + m, -m, m3 @ p.xyz, pr.mat3(m) @ q.zyx,
            pr.vec4(p.xyz, 1.0), pr.vec3(s), pr.vec3(q), pr.vec2(p.x, q.w), pr.mat3(s) @ p.rgb,
            pr.mat2(p.xy, q.xy) @ p.st, pr.mat4(m3), pr.normalize(p.xyz), pr.cross(p.xyz, q.xyz),
            pr.mix(p, q, 0.25), pr.clamp(p, -0.5, 0.5), pr.reflect(p.xyz, pr.normalize(q.xyz)),
            pr.maximum(p, q), pr.absolute(-q), pr.fract(p * 3.0), pr.length(p), pr.dot(p.xy, q.yx),
            pr.saturate(q), pr.transpose(m3), pr.add(p, q), pr.mul(m, q), pr.step(0.0, p),
            pr.smoothstep(-1.0, 1.0, q), pr.sqrt(pr.absolute(p)), pr.power(pr.absolute(q), 1.5))


def _flatten(x):
    if isinstance(x, tuple):
        return [c for e in x for c in _flatten(e)]
    return [x]


def test_compiled_operators_constructors_and_library_equal_python():
    rng = np.random.default_rng(2)
    p, q = pr.vec4(*rng.normal(size=4)), pr.vec4(*rng.normal(size=4))
    m, m3 = pr.mat4(*rng.normal(size=16)), pr.mat3(*rng.normal(size=9))
    py = _suite(p, q, m, m3, 0.75)
    jit = numba.njit(error_model="numpy")(_suite)(p, q, m, m3, 0.75)
    assert len(py) == len(jit)
    for i, (a, b) in enumerate(zip(py, jit)):
        assert type(a) is type(b), (i, type(a), type(b))
        assert _flatten(a) == _flatten(b), i  # bit for bit


def test_swizzles_compiled_equal_python():
    # every 1- and 2-letter swizzle of every set, and a sample of the longer ones (compiling all
    # 1020 in one function takes minutes; they share one code path, tested in full in Python)
    rng = np.random.default_rng(0)
    names = [n for n in _all_swizzles() if len(n) <= 2]
    longer = [n for n in _all_swizzles() if len(n) > 2]
    names += [longer[i] for i in rng.choice(len(longer), 60, replace=False)]
    src = "def f(v):\n    return (" + ", ".join(f"v.{n}" for n in names) + ",)\n"
    ns: dict = {}
    exec(src, ns)  # noqa: S102 - one function reading them all
    v4 = pr.vec4(1.5, -2.0, 3.25, 4.0)
    jit = numba.njit(ns["f"])(v4)
    py = ns["f"](v4)
    assert jit == py and [type(x) for x in jit] == [type(x) for x in py]


def test_plain_tuples_unify_with_vectors():
    # old-style code: a tuple in one branch, a vector in the other
    @numba.njit
    def f(p, flag):
        if flag:
            v = (0.0, 0.0, 1.0)
        else:
            v = pr.normalize(p)
        return v + p
    assert f(pr.vec3(0.0, 3.0, 4.0), True) == (0.0, 3.0, 5.0)
    assert f(pr.vec3(0.0, 3.0, 4.0), False) == (0.0, 3.6, 4.8)


# ----------------------------------------------------------------------------------------------
# Errors: one line naming the user's file and line, before anything is drawn

QUAD = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
QUAD_IDX = np.array([[0, 1, 2], [0, 2, 3]])


@pr.vertex
def vs_pos(a, u):
    return pr.vec4(a.position, 1.0), pr.varyings(p=a.position)


@pr.fragment
def fs_mixed_sizes(v, u):
    c = v.p + pr.vec4(1.0)
    return c


@pr.fragment
def fs_bad_swizzle(v, u):
    return pr.vec4(v.p.xq, 0.0, 1.0)


@pr.fragment
def fs_out_of_range(v, u):
    q = v.p.xy
    return pr.vec4(q.z, 0.0, 0.0, 1.0)


@pr.vertex
def vs_mat3_vec4(a, u):
    return u.normal_matrix @ pr.vec4(a.position, 1.0), pr.varyings(p=a.position)


@pr.vertex
def vs_old_mul_3x3_4(a, u):
    return pr.mul(u.normal_matrix, pr.vec4(a.position, 1.0)), pr.varyings(p=a.position)


@pr.fragment
def fs_p(v, u):
    return pr.vec4(v.p, 1.0)


@pr.fragment
def fs_unknown_varying(v, u):
    return pr.vec4(v.q, 1.0)


@pytest.mark.parametrize("vs, fs, marker, what", [
    (vs_pos, fs_mixed_sizes, "c = v.p + pr.vec4(1.0)", "vec3 + vec4: the sizes differ"),
    (vs_pos, fs_bad_swizzle, "v.p.xq", "swizzle .xq mixes letter sets"),
    (vs_pos, fs_out_of_range, "q.z", "swizzle .z reads component 'z' of a vec2"),
    (vs_mat3_vec4, fs_p, "u.normal_matrix @", "mat3 @ vec4: the sizes differ"),
    (vs_old_mul_3x3_4, fs_p, "pr.mul(u.normal_matrix", "matrix with 3 columns times a 4-vector"),
])
def test_type_errors_name_the_users_file_and_line_and_draw_nothing(vs, fs, marker, what):
    fb = pr.Framebuffer(8, 8).clear((0.1, 0.2, 0.3, 1.0))
    before = fb.color.copy()
    with pytest.raises(pr.ShaderError) as e:
        pr.draw(fb, pr.Program(vs, fs), {"position": QUAD}, QUAD_IDX, {"normal_matrix": np.eye(3)})
    shader = fs if marker in inspect.getsource(fs) else vs
    msg = str(e.value)
    assert f"test_shading_language.py:{_line_of(shader, marker)}: " in msg, msg
    assert what in msg, msg
    assert "\n" not in msg and "numba" not in msg.lower() and "0x" not in msg, msg
    np.testing.assert_array_equal(fb.color, before)


def test_a_varying_the_vertex_shader_does_not_write_is_named():
    with pytest.raises(pr.ShaderError, match=r"reads the varying\(s\) \['q'\].*writes \['p'\]"):
        pr.draw(pr.Framebuffer(8, 8), pr.Program(vs_pos, fs_unknown_varying), {"position": QUAD}, QUAD_IDX)


def test_a_lambda_shader_is_a_shader_error_saying_what_to_do():
    with pytest.raises(pr.ShaderError, match="not a lambda.*write def"):
        pr.Program(lambda a, u: a.position, fs_p)


def test_qualifiers_outside_varyings_are_refused():
    @pr.vertex
    def vs(a, u):
        return pr.vec4(a.position, 1.0), pr.varyings(p=a.position * pr.flat(1.0))
    with pytest.raises(pr.ShaderError, match="go inside varyings"):
        pr.draw(pr.Framebuffer(8, 8), pr.Program(vs, fs_p), {"position": QUAD}, QUAD_IDX)


# ----------------------------------------------------------------------------------------------
# Named varyings

@pr.vertex
def vs_named_ab(a, u):
    return pr.vec4(a.position, 1.0), pr.varyings(first=a.color.rgb, second=a.position.xy)


@pr.vertex
def vs_named_ba(a, u):  # the same varyings in the other order
    return pr.vec4(a.position, 1.0), pr.varyings(second=a.position.xy, first=a.color.rgb)


@pr.fragment
def fs_named(v, u):
    return pr.vec4(v.first.r, v.second.x * 0.5 + 0.5, v.first.b, 1.0)


COLORS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 0.0]])


def _draw(prog, attrs, idx=QUAD_IDX, size=16, color="rgba32f", uniforms=None, **kw):
    fb = pr.Framebuffer(size, size, color=color).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, prog, attrs, idx, uniforms, **kw)
    return fb.color.copy()


def test_reordering_named_varyings_changes_nothing():
    attrs = {"position": QUAD, "color": COLORS}
    a = _draw(pr.Program(vs_named_ab, fs_named), attrs)
    b = _draw(pr.Program(vs_named_ba, fs_named), attrs)
    assert a[..., 3].all()
    np.testing.assert_array_equal(a, b)
    # only what is read is stored: r and b of `first`, x of `second` live in 5 floats (3 + 2)
    from pyraster.frontend import compiler
    var = compiler.compile_variant(vs_named_ab, fs_named, (("color", 3), ("position", 3)), {},
                                   compiler.State(None, False, None, "rgba32f", (True,) * 4, "perspective"))
    assert var.nvar == 5


@pr.fragment
def fs_reads_one(v, u):
    return pr.vec4(v.second, 0.0, 1.0)


def test_only_the_varyings_read_are_stored():
    from pyraster.frontend import compiler
    var = compiler.compile_variant(vs_named_ab, fs_reads_one, (("color", 3), ("position", 3)), {},
                                   compiler.State(None, False, None, "rgba32f", (True,) * 4, "perspective"))
    assert var.nvar == 2


@pr.vertex
def vs_uv(a, u):
    return u.mvp @ pr.vec4(a.position, 1.0), pr.varyings(color=a.color.rgb, uv=a.position.xy * 3.0)


@pr.fragment
def fs_dv_named(v, u, dv):
    return pr.vec4(dv.dx.uv, dv.dy.uv.y, 1.0)


@pr.fragment
def fs_dv_positional(v, u, frag, d):
    return pr.vec4(d[0][1], d[1][1][1], 1.0)


def test_derivatives_by_name_equal_the_positional_ones():
    mvp = scene.perspective(50.0, 1.0, 0.1, 10.0) @ scene.look_at((0.3, -1.2, 2.0), (0, 0, 0))
    attrs = {"position": QUAD, "color": COLORS}
    a = _draw(pr.Program(vs_uv, fs_dv_named), attrs, uniforms={"mvp": mvp})
    b = _draw(pr.Program(vs_uv, fs_dv_positional), attrs, uniforms={"mvp": mvp})
    assert a[..., 3].any() and np.abs(a[..., :3]).max() > 0
    np.testing.assert_array_equal(a, b)


# ----------------------------------------------------------------------------------------------
# Interpolation qualifiers and built-in inputs, against llvmpipe

GL_VS = """#version 330
in vec4 in_pos;
in vec4 in_color;
flat out vec4 v_flat;
noperspective out vec4 v_noper;
smooth out vec4 v_smooth;
void main() {
    gl_Position = in_pos;
    v_flat = in_color;
    v_noper = in_color;
    v_smooth = in_color;
}
"""
GL_FS = """#version 330
flat in vec4 v_flat;
noperspective in vec4 v_noper;
smooth in vec4 v_smooth;
uniform int which;
out vec4 f_color;
void main() {
    f_color = which == 0 ? v_flat : (which == 1 ? v_noper : v_smooth);
}
"""


@pr.vertex
def vs_qualifiers(a, u):
    return a.position, pr.varyings(flat=pr.flat(a.color), noper=pr.noperspective(a.color),
                                   smooth=a.color)


@pr.fragment
def fs_qualifiers(v, u):
    if u.which == 0:
        return v.flat
    if u.which == 1:
        return v.noper
    return v.smooth


@pr.vertex
def vs_flat_first(a, u):
    return a.position, pr.varyings(c=pr.flat(a.color, provoking="first"))


@pr.fragment
def fs_c(v, u):
    return v.c


def _perspective_mesh(n=6, size=32, seed=5):
    """``n`` triangles with very different w at their vertices (strong perspective), indexed
    with shared vertices, and distinct colours per vertex."""
    rng = np.random.default_rng(seed)
    pts = np.rint(rng.uniform(0.0, size, (3 * n, 2)) * 8) / 8
    w = rng.uniform(0.3, 3.0, 3 * n)
    pos = win_to_clip(pts, size, size, z=rng.uniform(-0.5, 0.5, 3 * n), w=w)
    color = np.concatenate([rng.uniform(0.0, 1.0, (3 * n, 3)), np.ones((3 * n, 1))], axis=1)
    idx = np.arange(3 * n).reshape(n, 3)
    idx = np.concatenate([idx, idx[:, ::-1][:, [1, 2, 0]]])  # shared vertices, other orders
    return pos, color, idx


@GL
@pytest.mark.parametrize("which", [0, 1, 2], ids=["flat", "noperspective", "smooth"])
def test_qualifiers_match_llvmpipe(which):
    size = 32
    pos, color, idx = _perspective_mesh(size=size)
    prog = pr.Program(vs_qualifiers, fs_qualifiers)
    ours = _draw(prog, {"position": pos, "color": color}, idx, size=size, color="rgba8",
                 uniforms={"which": which}, depth_func=None)
    r = gl_reference.get_renderer(size, size)
    gl_img, _ = r.render(r.program(GL_VS, GL_FS), {"in_pos": pos.astype(np.float32),
                                                  "in_color": color.astype(np.float32)},
                         idx, {"which": which}, depth_func=None)
    covered = ours[..., 3] > 0
    np.testing.assert_array_equal(covered, gl_img[..., 3] > 0)
    diff = np.abs(ours.astype(int) - gl_img.astype(int))[covered]
    print(f"which={which}: max |pyraster - llvmpipe| = {diff.max()}/255, "
          f"{np.mean(diff == 0):.1%} of channels equal")
    if which == 0:
        assert diff.max() == 0  # flat: the last vertex's value exactly, as GL's default
    else:
        assert diff.max() <= 1


def test_flat_takes_the_provoking_vertex_also_through_clipping():
    # one triangle crossing the near plane (clipped into a polygon, new vertices): every
    # fragment carries the last (or first) vertex's colour
    pos = np.array([[-0.8, -0.8, -2.0, 1.0], [0.9, -0.6, 0.5, 1.0], [0.0, 0.9, 0.2, 1.0]])
    color = np.array([[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0]])
    prog = pr.Program(vs_qualifiers, fs_qualifiers)
    last = _draw(prog, {"position": pos, "color": color}, np.array([[0, 1, 2]]), uniforms={"which": 0})
    first = _draw(pr.Program(vs_flat_first, fs_c), {"position": pos, "color": color},
                  np.array([[0, 1, 2]]))
    covered = last[..., 3] > 0
    assert covered.sum() > 20
    np.testing.assert_array_equal(last[covered], np.tile(color[2], (covered.sum(), 1)))
    np.testing.assert_array_equal(first[covered], np.tile(color[0], (covered.sum(), 1)))
    smooth = _draw(prog, {"position": pos, "color": color}, np.array([[0, 1, 2]]), uniforms={"which": 2})
    assert len(np.unique(smooth[covered], axis=0)) > 10  # while smooth varies


GL_VS_POS = """#version 330
in vec4 in_pos;
void main() { gl_Position = in_pos; }
"""
GL_FS_BUILTINS = """#version 330
uniform int which;
out vec4 f_color;
void main() {
    if (which == 0)
        f_color = gl_FrontFacing ? vec4(1.0, 0.0, 0.0, 1.0) : vec4(0.0, 0.0, 1.0, 1.0);
    else
        f_color = vec4(float(gl_PrimitiveID) / 255.0, float(gl_PrimitiveID % 7) / 7.0, 0.0, 1.0);
}
"""


@pr.vertex
def vs_clip(a, u):
    return a.position


@pr.fragment
def fs_builtins(v, u, gl_PrimitiveID, gl_FrontFacing):
    if u.which == 0:
        if gl_FrontFacing:
            return pr.vec4(1.0, 0.0, 0.0, 1.0)
        return pr.vec4(0.0, 0.0, 1.0, 1.0)
    return pr.vec4(gl_PrimitiveID / 255.0, (gl_PrimitiveID % 7) / 7.0, 0.0, 1.0)


@GL
@pytest.mark.parametrize("which, front_face", [(0, "ccw"), (0, "cw"), (1, "ccw")],
                         ids=["gl_FrontFacing-ccw", "gl_FrontFacing-cw", "gl_PrimitiveID"])
def test_front_facing_and_primitive_id_match_llvmpipe(which, front_face):
    size = 32
    pos, _, idx = _perspective_mesh(n=8, size=size, seed=9)  # both windings
    prog = pr.Program(vs_clip, fs_builtins)
    ours = _draw(prog, {"position": pos}, idx, size=size, color="rgba8", uniforms={"which": which},
                 depth_func=None, front_face=front_face)
    r = gl_reference.get_renderer(size, size)
    gl_img, _ = r.render(r.program(GL_VS_POS, GL_FS_BUILTINS), {"in_pos": pos.astype(np.float32)},
                         idx, {"which": which}, depth_func=None, front_face=front_face)
    np.testing.assert_array_equal(ours, gl_img)
    if which == 0:
        assert (ours[..., 0] == 255).any() and (ours[..., 2] == 255).any()  # both faces drawn


@pr.vertex
def vs_vertex_id(a, u, gl_VertexID):
    return pr.vec4(a.position, 1.0), pr.varyings(c=pr.flat(pr.vec4(gl_VertexID / 8.0, 0.0, 0.0, 1.0)))


@pr.fragment
def fs_frag_coord(v, u, gl_FragCoord):
    return pr.vec4(gl_FragCoord.xy / 16.0, gl_FragCoord.z, gl_FragCoord.w)


def test_vertex_id_and_frag_coord():
    img = _draw(pr.Program(vs_vertex_id, fs_c), {"position": QUAD}, QUAD_IDX)
    # the quad's two triangles end at vertices 2 and 3: the bottom-right half holds vertex 2's id
    assert img[15, 15, 0] == np.float32(2 / 8) and img[0, 0, 0] == np.float32(3 / 8)
    img = _draw(pr.Program(vs_pos, fs_frag_coord), {"position": QUAD * [1, 1, 0]}, QUAD_IDX)
    ys, xs = np.mgrid[0:16, 0:16]
    np.testing.assert_array_equal(img[..., 0], (xs + 0.5) / 16.0)
    np.testing.assert_array_equal(img[..., 1], (ys + 0.5) / 16.0)
    np.testing.assert_array_equal(img[..., 2:], np.tile([0.5, 1.0], (16, 16, 1)))


# ----------------------------------------------------------------------------------------------
# Struct uniforms

@dataclasses.dataclass(frozen=True)
class Light:
    position: tuple
    color: tuple


class Surface(typing.NamedTuple):
    kd: float
    tint: tuple


@pr.fragment
def fs_structs(v, u):
    c = pr.vec3(0.0)
    for i in range(len(u.lights)):
        light = u.lights[i]
        c = c + light.color * (u.surface.kd * light.position.w)
    return pr.vec4(c * u.surface.tint, 1.0)


def test_struct_and_array_of_struct_uniforms():
    lights = [Light((0.0, 0.0, 1.0, 0.5), (1.0, 0.5, 0.25)), Light((1.0, 0.0, 0.0, 0.25), (0.0, 1.0, 1.0))]
    surface = Surface(0.5, (1.0, 0.5, 2.0))
    want = sum(np.array(li.color) * (surface.kd * li.position[3]) for li in lights) * surface.tint
    img = _draw(pr.Program(vs_pos, fs_structs), {"position": QUAD}, QUAD_IDX,
                uniforms={"lights": lights, "surface": surface})
    np.testing.assert_array_equal(img[..., :3], np.tile(want.astype(np.float32), (16, 16, 1)))
    # the same shader called from Python
    u = pr.as_uniforms({"lights": lights, "surface": surface})
    assert fs_structs(None, u) == pr.vec4(*want, 1.0)
    with pytest.raises(TypeError, match="array of structs"):
        pr.draw(pr.Framebuffer(8, 8), pr.Program(vs_pos, fs_structs), {"position": QUAD}, QUAD_IDX,
                {"lights": [Light((0.0,) * 4, (1.0,) * 3), Light((0.0,) * 3, (1.0,) * 3)],
                 "surface": surface})


# ----------------------------------------------------------------------------------------------
# Old-style shaders draw the same images; a shader called from Python gives the compiled values

@pr.vertex
def vs_phong_tuples(a, u):  # shaders/phong.py before this change, on the separate uniforms
    pos_clip = pr.mul(u.mvp, pr.vec4(a.position, 1.0))
    p_eye = pr.vec3(pr.mul(u.model_view, pr.vec4(a.position, 1.0)))
    n_eye = pr.mul(u.normal_matrix, a.normal)
    return pos_clip, (p_eye, n_eye, u.base_color)


@pr.fragment
def fs_phong_tuples(v, u):
    p_eye = v[0]
    n_eye = pr.normalize(v[1])
    c = shade_packed(p_eye, n_eye, v[2], u.light_position, u.light_color, u.num_lights,
                     u.material, u.specular_model, u.local_viewer)
    return pr.vec4(c, u.alpha)


def test_tuple_style_phong_draws_the_same_image_as_the_new_style():
    v, f = scene.icosphere(2)
    view = scene.look_at((0.0, 0.5, 3.0), (0, 0, 0))
    proj = scene.perspective(45.0, 1.0, 0.1, 10.0)
    u = phong.uniforms(np.eye(4), view, proj, [lighting.point((1.0, 2.0, 2.0)),
                                                lighting.directional((-1.0, 0.0, 1.0), (0.3, 0.3, 0.5))],
                       lighting.Material(color=(0.8, 0.3, 0.2), shininess=20.0), specular="phong")
    attrs = {"position": v, "normal": v}
    new = _draw(phong.program, attrs, f, size=48, uniforms=u)
    old = _draw(pr.Program(vs_phong_tuples, fs_phong_tuples), attrs, f, size=48, uniforms=u)
    assert new[..., 3].sum() > 100
    np.testing.assert_array_equal(new, old)


@pr.fragment
def fs_pattern(v, u, gl_FragCoord):
    p = gl_FragCoord.xy / u.size
    q = u.m @ pr.vec3(p, 1.0)
    c = pr.mix(u.a, u.b, pr.fract(q.x * 3.0)) + pr.vec3(q.y * q.z) * 0.25
    return pr.vec4(pr.saturate(c.bgr), 1.0)


def test_a_shader_called_from_python_gives_the_compiled_values():
    rng = np.random.default_rng(7)
    uniforms = {"size": (16.0, 16.0), "m": rng.normal(size=(3, 3)), "a": (0.1, 0.5, 0.9),
                "b": (1.0, 0.2, 0.0)}
    img = _draw(pr.Program(vs_pos, fs_pattern), {"position": QUAD}, QUAD_IDX, uniforms=uniforms)
    u = pr.as_uniforms(uniforms)
    want = np.array([[fs_pattern(None, u, pr.vec4(x + 0.5, y + 0.5, 0.5, 1.0)) for x in range(16)]
                     for y in range(16)], dtype=np.float32)
    np.testing.assert_array_equal(img, want)


def test_built_in_set_called_from_python():
    u = phong.uniforms(np.eye(4), scene.look_at((0, 0, 3), (0, 0, 0)), scene.perspective(45, 1, 0.1, 10),
                       [lighting.directional((0, 0, 1))])
    a = pr.as_attributes({"position": np.array([[0.0, 0.0, 1.0]]), "normal": np.array([[0.0, 0.0, 1.0]])})
    pos, var = phong.vs(a, pr.as_uniforms(u))
    assert type(pos) is pr.vec4 and var._fields == ("p_eye", "n_eye", "base")
    c = phong.fs(var, pr.as_uniforms(u))
    assert type(c) is pr.vec4 and 0.0 < c.r <= 1.0
