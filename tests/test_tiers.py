"""Tiered compilation (``pyraster/frontend/tiers.py``): a program's first draws by the quick tier
(the shader called through a pointer from a tile kernel compiled once per pipeline state) give
the same bytes as its full tier (the shader inlined), in every output and state tried; the full
kernel is compiled in the background and replaces the quick one.

Each case writes its shaders twice into files of their own, the second copy with an unused
assignment: a different program (another variant key) with the same pipeline state and varyings
layout, as a shader edit is. The first copy is the first program of its kind, so its first draw
compiles its full kernel; the second is drawn by the quick tier, then, after the background
compile, by its full tier again. Every image is compared byte for byte.
"""
from __future__ import annotations

import importlib.util
import os
import textwrap
import time
import zlib

import numpy as np
import pytest

import pyraster as pr
from pyraster import scene
from pyraster.frontend import compiler

SIZE = 48

HEAD = '''
import pyraster as pr


@pr.vertex
def vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), pr.varyings(n=a.position, k=pr.flat(a.position.x))
'''

# name: (fragment shader source, the framebuffer's and the draw's keyword arguments)
CASES = {
    "plain": ('''
@pr.fragment
def fs(v, u):
    tag = TAG
    d = max(pr.dot(pr.normalize(v.n), u.light), 0.0)
    return pr.vec4(d * u.tint, 1.0)
''', {}, {}),
    "discard_flat_blend_msaa": ('''
@pr.fragment
def fs(v, u):
    tag = TAG
    if v.n.y > 0.6:
        return None
    return pr.vec4(pr.fract(v.n * 3.0 + v.k), 0.6)
''', {"samples": 4}, {"blend": "alpha"}),
    "targets_and_builtins": ('''
@pr.fragment(outputs=("color", "pos", "ident"))
def fs(v, u, gl_FragCoord, gl_FrontFacing, gl_PrimitiveID):
    tag = TAG
    c = pr.vec4(gl_FragCoord.x / 48.0, gl_FragCoord.z, 1.0 if gl_FrontFacing else 0.0, 1.0)
    return c, pr.vec4(v.n, gl_FragCoord.w), gl_PrimitiveID * 3 + 1
''', {"attachments": {"pos": "rgba32f", "ident": "r32i"}}, {}),
    "derivatives_float32_affine": ('''
@pr.fragment
def fs(v, u, dv, gl_BaryCoord):
    tag = TAG
    w = pr.length(dv.dx.n) * 20.0 + pr.length(dv.dy.n) * 10.0
    return pr.vec4(w, gl_BaryCoord.x, gl_BaryCoord.y, 1.0)
''', {}, {"program": {"precision": "float32", "interpolation": "affine"}}),
    "texture_depth_offset": ('''
@pr.fragment
def fs(v, u):
    tag = TAG
    c = pr.texture(u.tex, pr.vec2(v.n.x * 0.5 + 0.5, v.n.y * 0.5 + 0.5))
    return pr.vec4(c.x, c.y, c.z, 1.0)
''', {"depth": "depth24"}, {"polygon_offset": (1.0, 2.0)}),
    "points": ('''
@pr.fragment
def fs(v, u, gl_PointCoord):
    tag = TAG
    return pr.vec4(gl_PointCoord.x, gl_PointCoord.y, v.n.z, 1.0)
''', {}, {"primitive": "points", "point_size": 5.0}),
    "lines_stencil": ('''
@pr.fragment
def fs(v, u):
    tag = TAG
    return pr.vec4(v.n * 0.5 + 0.5, 1.0)
''', {"stencil": True}, {"primitive": "lines", "line_width": 3.0,
                          "stencil": pr.Stencil("always", dppass="incr_wrap")}),
}


def _shaders(tmp_path, name: str, fs_src: str, tag: int):
    """The shaders of ``fs_src`` with ``tag`` in their unused assignment: a program of its own
    per test and tag (the variants of a process stay in memory from test to test)."""
    path = tmp_path / f"tier_{name}_{tag}.py"
    unique = zlib.crc32(name.encode()) * 10 + tag
    path.write_text(HEAD + textwrap.dedent(fs_src).replace("TAG", str(unique)))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.vs, mod.fs


def _draw(vs, fs, fb_kw: dict, draw_kw: dict, variants: list):
    fb = pr.Framebuffer(SIZE, SIZE, **fb_kw)
    v, f = scene.icosphere(2)
    mvp = scene.perspective(50.0, 1.0, 0.1, 10.0) @ scene.look_at((0.3, 0.4, 2.6), (0.0, 0.0, 0.0))
    rng = np.random.default_rng(3)
    tex = pr.Texture(rng.random((16, 16, 4)).astype(np.float32), filter="linear", wrap="repeat")
    uniforms = {"mvp": mvp, "light": pr.vec3(0.3, 0.5, 0.8), "tint": pr.vec3(0.9, 0.7, 0.4), "tex": tex}
    kw = dict(draw_kw)
    program = pr.Program(vs, fs, **kw.pop("program", {}))
    primitive = kw.get("primitive", "triangles")
    indices = f if primitive == "triangles" else (f[:, :2] if primitive == "lines" else None)
    pr.draw(fb, program, {"position": v}, indices, uniforms, **kw)
    out = [fb.color.tobytes()] + [None if fb.depth is None else fb.depth.tobytes()]
    out += [np.asarray(fb.attachments[n]).tobytes() for n in fb_kw.get("attachments", {})]
    if fb_kw.get("stencil"):
        out.append(fb.stencil.tobytes())
    return out, variants[-1]


@pytest.fixture
def record(monkeypatch, tmp_path):
    """An empty cache (and none of this process's quick modules in memory: each test's first
    program is the first of its kind), tiers on, and the variants the draws use."""
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(compiler, "TIERED", True)
    monkeypatch.setattr(compiler, "_quick_modules", {})
    seen = []
    real = compiler.compile_variant

    def spy(*args, **kw):
        seen.append(real(*args, **kw))
        return seen[-1]
    monkeypatch.setattr(compiler, "compile_variant", spy)
    return seen


@pytest.mark.parametrize("name", CASES)
def test_quick_tier_draws_the_full_tiers_bytes(name, tmp_path, record):
    fs_src, fb_kw, draw_kw = CASES[name]
    first = _shaders(tmp_path, name, fs_src, 1)
    edited = _shaders(tmp_path, name, fs_src, 2)

    full, var = _draw(*first, fb_kw, draw_kw, record)  # the first program of its kind: full tier
    assert var.raster_tier.pointer is None and var.module._pr_raster.overloads

    quick, var = _draw(*edited, fb_kw, draw_kw, record)  # an edit: the quick tier
    assert var.raster_tier.pointer is not None, "the edit was not drawn by the quick tier"
    assert not var.module._pr_raster.overloads, "the edit compiled its full kernel before drawing"
    assert quick == full

    assert pr.wait_compiles(timeout=600)
    again, var2 = _draw(*edited, fb_kw, draw_kw, record)  # the background compile's full kernel
    assert var2.module is var.module and var.module._pr_raster.overloads
    assert again == full


def test_exception_in_the_shader_propagates_through_the_quick_tier(tmp_path, record, monkeypatch):
    src = '''
@pr.fragment
def fs(v, u):
    tag = TAG
    i = int(v.n.x * 100.0) + 1000
    return pr.vec4(u.table[i], 0.0, 0.0, 1.0)
'''
    import numba
    if not numba.config.BOUNDSCHECK:
        pytest.skip("needs NUMBA_BOUNDSCHECK=1 (the bounds-checked CI run)")
    first, edited = (_shaders(tmp_path, "raises", src, t) for t in (1, 2))
    fb = pr.Framebuffer(16, 16)
    v, f = scene.icosphere(1)
    u = {"mvp": np.eye(4), "table": np.zeros(8)}
    for shaders in (first, edited):
        with pytest.raises(IndexError):
            pr.draw(fb, pr.Program(*shaders), {"position": v}, f, u)
    assert record[-1].raster_tier.pointer is not None


def test_tiers_off_compiles_the_full_kernel(tmp_path, record, monkeypatch):
    monkeypatch.setattr(compiler, "TIERED", False)
    fs_src, fb_kw, draw_kw = CASES["plain"]
    for tag in (1, 2):
        _, var = _draw(*_shaders(tmp_path, "off", fs_src, tag), fb_kw, draw_kw, record)
        assert var.raster_tier.pointer is None and var.module._pr_raster.overloads


# ----------------------------------------------------------------------------------------------
# The vertex kernel's tiers: an edit of the vertex shader (its fragment shader unchanged)

FS = '''
@pr.fragment
def fs(v, u):
    return pr.vec4(pr.fract(v.n * 2.0), 1.0)
'''

# name: (vertex shader source, draw keyword arguments)
VS_CASES = {
    "named_flat": ('''
@pr.vertex
def vs(a, u):
    tag = TAG
    return pr.mul(u.mvp, pr.vec4(a.position * 0.9, 1.0)), pr.varyings(n=a.position, k=pr.flat(a.position.x))
''', {}),
    "instanced_ids": ('''
@pr.vertex
def vs(a, u, gl_VertexID, gl_InstanceID):
    tag = TAG
    p = a.position * (0.4 + 0.2 * gl_InstanceID) + a.offset
    return pr.mul(u.mvp, pr.vec4(p, 1.0)), pr.varyings(n=a.position + gl_VertexID * 0.001)
''', {"instances": 3}),
    "point_size": ('''
@pr.vertex
def vs(a, u):
    tag = TAG
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), pr.varyings(n=a.position, gl_PointSize=2.0 + a.position.y)
''', {"primitive": "points"}),
}


def _vertex_shaders(tmp_path, name: str, vs_src: str, tag: int):
    path = tmp_path / f"vtier_{name}_{tag}.py"
    unique = zlib.crc32(name.encode()) * 10 + tag
    path.write_text("import pyraster as pr\n" + textwrap.dedent(vs_src).replace("TAG", str(unique))
                    + textwrap.dedent(FS))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.vs, mod.fs


def _vdraw(vs, fs, draw_kw: dict, variants: list):
    fb = pr.Framebuffer(SIZE, SIZE)
    v, f = scene.icosphere(2)
    mvp = scene.perspective(50.0, 1.0, 0.1, 10.0) @ scene.look_at((0.3, 0.4, 2.6), (0.0, 0.0, 0.0))
    attrs = {"position": v}
    if draw_kw.get("instances"):
        attrs["offset"] = pr.per_instance(np.array([[-0.6, 0.0, 0.0], [0.0, 0.3, 0.0], [0.6, 0.0, -0.2]]))
    indices = None if draw_kw.get("primitive") == "points" else f
    pr.draw(fb, pr.Program(vs, fs), attrs, indices, {"mvp": mvp}, **draw_kw)
    return [fb.color.tobytes(), fb.depth.tobytes()], variants[-1]


@pytest.mark.parametrize("name", VS_CASES)
def test_quick_vertex_tier_draws_the_full_tiers_bytes(name, tmp_path, record):
    vs_src, draw_kw = VS_CASES[name]
    first = _vertex_shaders(tmp_path, name, vs_src, 1)
    edited = _vertex_shaders(tmp_path, name, vs_src, 2)

    full, var = _vdraw(*first, draw_kw, record)
    assert var.vertex_tier.pointer is None and var.vertex_module._pr_vertex.overloads

    quick, var = _vdraw(*edited, draw_kw, record)
    assert var.vertex_tier.pointer is not None, "the vertex edit was not drawn by the quick tier"
    assert not var.vertex_module._pr_vertex.overloads
    assert quick == full

    assert pr.wait_compiles(timeout=600)
    again, var2 = _vdraw(*edited, draw_kw, record)
    assert var2.vertex_module is var.vertex_module and var.vertex_module._pr_vertex.overloads
    assert var.module._pr_raster.overloads  # the tile kernel's full tier too
    assert again == full


@pytest.mark.skipif(not hasattr(os, "fork"), reason="os.fork: POSIX only")
def test_a_process_forked_with_compiles_queued_draws_and_exits(tmp_path, record):
    fs_src, fb_kw, draw_kw = CASES["plain"]
    _draw(*_shaders(tmp_path, "fork", fs_src, 1), fb_kw, draw_kw, record)
    edited = _shaders(tmp_path, "fork", fs_src, 2)
    _draw(*edited, fb_kw, draw_kw, record)  # quick tier: its full kernel is queued
    assert record[-1].raster_tier.pointer is not None
    pid = os.fork()
    if pid == 0:  # the child: a queue of its own (empty), and a draw
        code = 1
        try:
            _draw(*edited, fb_kw, draw_kw, record)
            code = 0 if pr.wait_compiles(timeout=60) else 2
        finally:
            os._exit(code)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        time.sleep(0.1)
    else:
        os.kill(pid, 9)
        pytest.fail("the forked child hung")
    assert os.waitstatus_to_exitcode(status) == 0
    assert pr.wait_compiles(timeout=600)


def _broken_kernel(*args):
    return undefined_name  # noqa: F821 - a quick kernel that does not compile


def test_a_quick_kernel_that_fails_to_compile_falls_back_to_the_full_one(tmp_path, record, monkeypatch):
    import types

    import numba
    fs_src, fb_kw, draw_kw = CASES["plain"]
    full, _ = _draw(*_shaders(tmp_path, "broken", fs_src, 1), fb_kw, draw_kw, record)
    broken = types.SimpleNamespace(_pr_raster=numba.njit(_broken_kernel))
    monkeypatch.setattr(compiler, "_quick_module", lambda key: broken)
    with pytest.warns(RuntimeWarning, match="did not compile"):
        again, var = _draw(*_shaders(tmp_path, "broken", fs_src, 2), fb_kw, draw_kw, record)
    assert again == full and var.module._pr_raster.overloads

