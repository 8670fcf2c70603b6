"""Shader compilation: error messages, varyings, the in-memory and on-disk caches, GLSL helpers.

Shaders that must fail are typed and rejected (a second or so each); the working ones are few and
module-level so that their variants come from the disk cache on later runs.
"""
from __future__ import annotations

import inspect
import json
import os
import re
import subprocess
import sys
import types

import numba
import numpy as np
import pytest

import pyraster as pr
from pyraster import glsl

W = H = 8
FULL = np.array([[-1.0, -1.0, 0.0, 1.0], [3.0, -1.0, 0.0, 1.0], [-1.0, 3.0, 0.0, 1.0]])  # covers the frame
LUT = np.array([0.1, 0.5, 0.9])


@pr.vertex
def vs(a, u):
    return (a.position[0], a.position[1], a.position[2], a.position[3]), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


@pr.fragment
def fs_dot_mismatch(v, u):
    d = pr.dot(v[0], (1.0, 2.0))
    return (d, d, d, 1.0)


@pr.fragment
def fs_undefined(v, u):
    return (undefined_thing_xyz, 0.0, 0.0, 1.0)  # noqa: F821 - the point of the test


@pr.fragment
def fs_two(v, u):
    return (v[0][0], 1.0)


@pr.fragment
def fs_lut(v, u):
    return (LUT[1], 0.0, 0.0, 1.0)


@pr.vertex
def vs_2d(a, u):
    return (a.position[0], a.position[1]), (a.color,)


@pr.vertex
def vs_pos3(a, u):
    return (a.position[0], a.position[1], a.position[2]), (a.color,)


@pr.vertex
def vs_three(a, u):
    """Three varyings: a scalar, a 2-vector and a 3-vector."""
    return (a.position[0], a.position[1], a.position[2], a.position[3]), \
        (a.color[0], (a.color[1], 0.25), (0.125, 0.5, a.color[2]))


@pr.fragment
def fs_reads_2(v, u):
    return (v[2][0], v[2][1], v[2][2], 1.0)


@pr.fragment
def fs_reads_0(v, u):
    return (v[0], v[0], v[0], 1.0)


def _draw(prog, color=(0.2, 0.4, 0.6), fb=None):
    fb = fb or pr.Framebuffer(W, H)
    stats = pr.draw(fb, prog, {"position": FULL, "color": np.tile(color, (3, 1))})
    return fb, stats


def _lines(fn):
    """(first line, def line) of a module-level function in this file."""
    src, first = inspect.getsourcelines(fn)
    k = next(i for i, s in enumerate(src) if s.lstrip().startswith("def "))
    return first, first + k


def _check_message(msg: str, fn):
    assert fn.__name__ in msg
    m = re.search(re.escape(os.path.basename(__file__)) + r":(\d+)", msg)
    assert m, f"no file:line in {msg!r}"
    # the def's line, or (shading-language errors) the line of the offending statement in it
    src, first = inspect.getsourcelines(fn)
    assert int(m.group(1)) in _lines(fn) or first < int(m.group(1)) < first + len(src), msg
    assert len(msg.splitlines()) < 40, msg
    assert "numba/core" not in msg and "site-packages" not in msg, msg


# ----------------------------------------------------------------------------------------------
# Errors

def test_typing_error_names_the_function_and_line():
    fb = pr.Framebuffer(W, H)
    before = fb.color.copy()
    with pytest.raises(pr.ShaderError) as info:
        _draw(pr.Program(vs, fs_dot_mismatch), fb=fb)
    msg = str(info.value)
    _check_message(msg, fs_dot_mismatch)
    assert "pr.dot(v[0], (1.0, 2.0))" in msg  # the offending source line
    assert "3 and 2" in msg or ("3" in msg and "2" in msg)
    assert np.array_equal(fb.color, before)


def test_undefined_name_is_reported():
    with pytest.raises(pr.ShaderError) as info:
        _draw(pr.Program(vs, fs_undefined))
    msg = str(info.value)
    _check_message(msg, fs_undefined)
    assert "undefined_thing_xyz" in msg


@pytest.mark.parametrize("bad", [vs_2d, vs_pos3])
def test_vertex_shader_returning_the_wrong_structure(bad):
    with pytest.raises(pr.ShaderError) as info:
        _draw(pr.Program(bad, fs))
    msg = str(info.value)
    _check_message(msg, bad)
    assert "must return" in msg and "(x, y, z, w)" in msg and "varyings" in msg


def test_fragment_shader_returning_a_pair():
    with pytest.raises(pr.ShaderError) as info:
        _draw(pr.Program(vs, fs_two))
    msg = str(info.value)
    _check_message(msg, fs_two)
    assert "must return" in msg and "RGBA" in msg


def test_module_level_array_global_asks_for_a_uniform():
    # Compiled shaders freeze globals: a module-level array edited later (or in a new process,
    # where the disk cache would still hold the old values) silently keeps its old contents.
    with pytest.raises(pr.ShaderError) as info:
        _draw(pr.Program(vs, fs_lut))
    msg = str(info.value)
    assert "LUT" in msg and "uniform" in msg


def test_closure_array_global_asks_for_a_uniform():
    table = np.array([0.25, 0.5])

    @pr.fragment
    def fs_table(v, u):
        return (table[0], 0.0, 0.0, 1.0)

    with pytest.raises(pr.ShaderError) as info:
        _draw(pr.Program(vs, fs_table))
    assert "table" in str(info.value) and "uniform" in str(info.value)


# ----------------------------------------------------------------------------------------------
# Varyings the fragment shader does not read

def test_fragment_shader_reading_only_the_last_varying():
    fb, stats = _draw(pr.Program(vs_three, fs_reads_2), color=(0.2, 0.4, 0.6))
    assert stats.fragments == W * H
    assert np.all(fb.color == [32, 128, 153, 255])  # (0.125, 0.5, 0.6)


def test_fragment_shader_reading_only_a_scalar_varying():
    fb, stats = _draw(pr.Program(vs_three, fs_reads_0), color=(0.2, 0.4, 0.6))
    assert stats.fragments == W * H
    assert np.all(fb.color == [51, 51, 51, 255])


# ----------------------------------------------------------------------------------------------
# Caches

def test_second_program_with_the_same_shaders_compiles_nothing():
    fb1, s1 = _draw(pr.Program(vs, fs))
    fb2, s2 = _draw(pr.Program(vs, fs))
    assert s2.compiled is False
    assert np.array_equal(fb1.color, fb2.color)
    assert np.all(fb1.color == [51, 102, 153, 255])


@pr.vertex
def vs_k(a, u):
    return (a.position[0], a.position[1], a.position[2], a.position[3]), (a.color,)


@pr.fragment
def fs_k(v, u):
    return (u.k[0] * 1.0, v[0][1], v[0][2], 1.0)


def test_variant_memo_follows_the_uniforms_types_and_shapes():
    """The lookup memoises the variant on the uniforms' structure (no numba.typeof per draw): a
    uniform that changes type or shape must reach its own variant, the same one the full lookup
    (typeof and the hashed key) finds."""
    from pyraster.frontend import compiler

    state = compiler.State(depth_func=None, depth_write=False, depth_format=None, color_format="rgba8",
                           color_mask=(True, True, True, True), interpolation="perspective")
    spec = (("color", 3), ("position", 4))
    values = [(0.25, 0.5), (0.25, 0.5, 0.75), np.full(5, 0.25), np.arange(5, dtype=np.int64)]
    keys = []
    for k in values + values[::-1]:
        memoised = compiler.compile_variant(vs_k, fs_k, spec, {"k": k}, state)
        compiler._memo.clear()
        full = compiler.compile_variant(vs_k, fs_k, spec, {"k": k}, state)
        assert memoised.key == full.key and full.compiled_now is False
        keys.append(full.key)
    assert len(set(keys)) == 4 and keys[:4] == keys[4:][::-1]
    ro = np.full(5, 0.25)
    ro.flags.writeable = False  # Numba types a read-only array apart
    key = compiler._memo_key(vs_k, fs_k, spec, ("k",), {"k": ro}, state, ("color",))
    assert key != compiler._memo_key(vs_k, fs_k, spec, ("k",), {"k": np.full(5, 0.25)}, state, ("color",))
    assert compiler._memo_key(vs_k, fs_k, spec, ("k",), {"k": 2**63}, state, ("color",)) != \
        compiler._memo_key(vs_k, fs_k, spec, ("k",), {"k": 1}, state, ("color",))  # uint64 vs int64
    fb = pr.Framebuffer(W, H)
    for k in values:
        pr.draw(fb, pr.Program(vs_k, fs_k), {"position": FULL, "color": np.tile((0.2, 0.4, 0.6), (3, 1))},
                uniforms={"k": k}, depth_func=None)
        assert np.all(fb.color[..., 0] == round(float(k[0]) * 255))


@pr.fragment
def fs_tex(v, u):
    return pr.texture(u.tex, (v[0][0], v[0][1]))


def test_variant_memo_keys_texture_uniforms():
    """A texture's uniform ends in its spec (a TextureSpec, or a render texture's SamplerSpec),
    typed by its values: the lookup memoises it too (it used to fall back to numba.typeof and the
    hashed key on every textured draw, 1.2 ms each), and textures of different specs reach their
    own variants, the ones the full lookup finds."""
    from pyraster.frontend import compiler

    state = compiler.State(depth_func=None, depth_write=False, depth_format=None, color_format="rgba8",
                           color_mask=(True, True, True, True), interpolation="perspective")
    spec = (("color", 3), ("position", 4))
    img = np.random.default_rng(3).random((4, 8, 4)).astype(np.float32)
    target = pr.Framebuffer(8, 4, color="rgba32f")
    textures = [pr.Texture(img, filter="linear", wrap="repeat"),
                pr.Texture(img, filter="nearest", wrap="clamp"),
                pr.Texture(img[:, :6], filter="linear", wrap="repeat", mipmap=True), target.texture()]
    keys = []
    for t in textures + textures[::-1]:
        memo = compiler._memo_key(vs_k, fs_tex, spec, ("tex",), {"tex": t.uniform}, state, ("color",))
        assert memo is not None
        memoised = compiler.compile_variant(vs_k, fs_tex, spec, {"tex": t.uniform}, state)
        again = compiler.compile_variant(vs_k, fs_tex, spec, {"tex": t.uniform}, state)
        compiler._memo.clear()
        full = compiler.compile_variant(vs_k, fs_tex, spec, {"tex": t.uniform}, state)
        assert memoised.key == again.key == full.key and full.compiled_now is False
        keys.append(full.key)
    assert len(set(keys)) == 4 and keys[:4] == keys[4:][::-1]


_MODULE = '''
import pyraster as pr

@pr.vertex
def vs(a, u):
    return (a.position[0] * u.k, a.position[1], 0.0, 1.0), (a.position[0],)

@pr.fragment
def fs(v, u):
    return (0.25, 0.5, v[0] * 0.0 + 0.75, 1.0)
'''

_PROBE = '''
import time
t0 = time.perf_counter()
import json, sys
sys.path.insert(0, {folder!r})
import numpy as np
import pyraster as pr
import pr_cache_probe_mod as m
fb = pr.Framebuffer(8, 8)
s = pr.draw(fb, pr.Program(m.vs, m.fs), {{"position": np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]])}},
            uniforms={{"k": 1.0}})
t1 = time.perf_counter()
print(json.dumps({{"compiled": s.compiled, "seconds": t1 - t0, "fragments": s.fragments,
                  "pixel": fb.color[3, 3].tolist(), "cache": str(pr.cache_dir())}}))
'''


def _probe(folder, cache):
    env = dict(os.environ, PYRASTER_CACHE_DIR=str(cache))
    out = subprocess.run([sys.executable, "-c", _PROBE.format(folder=str(folder))], env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_fresh_process_loads_compiled_shaders_from_disk(tmp_path):
    (tmp_path / "pr_cache_probe_mod.py").write_text(_MODULE)
    cache = tmp_path / "cache"
    first = _probe(tmp_path, cache)
    assert first["compiled"] is True and first["cache"] == str(cache)
    assert first["fragments"] == 64 and first["pixel"] == [64, 128, 191, 255]
    second = _probe(tmp_path, cache)
    assert second["compiled"] is False
    assert second["fragments"] == 64 and second["pixel"] == [64, 128, 191, 255]
    assert second["seconds"] < 3.0, f"{second['seconds']:.2f} s from start to first image with a warm cache"


# ----------------------------------------------------------------------------------------------
# GLSL helpers: the same results in Python and in compiled code

def glsl_suite(a, b, c2, m, n, t):
    """Run in Python and compiled with numba.njit; each helper costs compile time, so a few only."""
    v4 = glsl.vec4(a, 1.0)
    return (
        glsl.dot(a, b),
        glsl.cross(a, b),
        glsl.normalize(a),
        glsl.normalize((0.0, 0.0, 0.0)),
        glsl.length(a),
        glsl.mix(a, b, t),
        glsl.mix(a, b, (0.0, 0.5, 1.0)),
        glsl.clamp(a, -0.5, 0.5),
        glsl.smoothstep(-1.0, 1.0, a),
        glsl.smoothstep(0.0, 1.0, t),
        glsl.reflect(a, glsl.normalize(b)),
        glsl.refract(glsl.normalize(a), glsl.normalize(b), 0.7),
        glsl.mul(m, v4),
        glsl.mul(m, n),
        glsl.mul(a, 2.0),
        v4,
        glsl.vec4(c2, c2),
        glsl.sub(a, 1.0),
        glsl.fract(a),
        glsl.transpose(m),
        glsl.mul(glsl.mat3(m), a),
    )


NAMES = ["dot", "cross", "normalize", "normalize0", "length", "mix", "mix_vec_t", "clamp", "smoothstep",
         "smoothstep_scalar", "reflect", "refract", "mul_mat_vec", "mul_mat_mat", "mul_scale",
         "vec4_from_vec3_float", "vec4_from_2_2", "sub", "fract", "transpose", "mul_mat3_vec"]


@pytest.fixture(scope="module")
def glsl_results():
    rng = np.random.default_rng(3)
    a = tuple(float(x) for x in rng.uniform(-2, 2, 3))
    b = tuple(float(x) for x in rng.uniform(-2, 2, 3))
    c2 = (0.3, -1.7)
    m = tuple(tuple(float(x) for x in row) for row in rng.uniform(-1, 1, (4, 4)))
    n = tuple(tuple(float(x) for x in row) for row in rng.uniform(-1, 1, (4, 4)))
    t = 0.375
    py = glsl_suite(a, b, c2, m, n, t)
    jit = numba.njit(glsl_suite)(a, b, c2, m, n, t)
    return py, jit, (a, b, c2, m, n, t)


def test_glsl_suite_names_match(glsl_results):
    assert len(glsl_results[0]) == len(NAMES)


@pytest.mark.parametrize("k", range(len(NAMES)), ids=NAMES)
def test_glsl_python_and_compiled_agree(glsl_results, k):
    py, jit, _ = glsl_results
    p, j = np.asarray(py[k], float), np.asarray(jit[k], float)
    assert p.shape == j.shape
    np.testing.assert_allclose(j, p, rtol=1e-14, atol=1e-15)


def test_glsl_python_results_are_right(glsl_results):
    py, _, (a, b, c2, m, n, t) = glsl_results
    A, B, M, N = np.array(a), np.array(b), np.array(m), np.array(n)
    r = dict(zip(NAMES, py))
    assert np.isclose(r["dot"], A @ B)
    assert np.allclose(r["cross"], np.cross(A, B))
    assert np.allclose(r["normalize"], A / np.linalg.norm(A)) and r["normalize0"] == (0.0, 0.0, 0.0)
    assert np.allclose(r["mix"], A * (1 - t) + B * t)
    assert np.allclose(r["clamp"], np.clip(A, -0.5, 0.5))
    x = np.clip((A + 1) / 2, 0, 1)
    assert np.allclose(r["smoothstep"], x * x * (3 - 2 * x))
    nb = B / np.linalg.norm(B)
    assert np.allclose(r["reflect"], A - 2 * (nb @ A) * nb)
    assert np.allclose(r["mul_mat_vec"], M @ np.append(A, 1.0))
    assert np.allclose(r["mul_mat_mat"], M @ N)
    assert r["vec4_from_vec3_float"] == a + (1.0,)
    assert np.allclose(r["transpose"], M.T) and np.allclose(r["mul_mat3_vec"], M[:3, :3] @ A)


@pr.fragment
def fs_glsl(v, u):
    n = pr.normalize(u.normal)
    light = pr.normalize(pr.sub(u.light, u.point))
    diffuse = pr.clamp(pr.dot(n, light), 0.0, 1.0)
    r = pr.reflect(pr.neg(light), n)
    spec = pr.smoothstep(0.2, 0.9, pr.maximum(r[2], 0.0))
    p = pr.mul(u.m, pr.vec4(u.point, 1.0))
    base = pr.mix(u.color, (1.0, 1.0, 1.0), spec)
    return pr.vec4(pr.mul(base, diffuse * 0.8 + 0.1 * pr.fract(p[0])), 1.0)


def test_shader_using_glsl_helpers_matches_its_python_call():
    m = np.array([[0.9, 0.1, 0.0, 0.3], [0.0, 1.0, 0.2, 0.0], [0.1, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    uniforms = {"normal": (0.2, 0.3, 1.0), "light": (2.0, 3.0, 4.0), "point": (0.5, -0.25, 0.1),
                "m": m, "color": (0.8, 0.3, 0.2)}
    fb = pr.Framebuffer(W, H)
    stats = pr.draw(fb, pr.Program(vs, fs_glsl), {"position": FULL, "color": np.ones((3, 3))}, None, uniforms)
    assert stats.fragments == W * H
    u = types.SimpleNamespace(**{k: (tuple(map(tuple, v)) if isinstance(v, np.ndarray) else v)
                                 for k, v in uniforms.items()})
    rgba = fs_glsl(((1.0, 1.0, 1.0),), u)
    want = np.floor(np.clip(rgba, 0, 1) * 255 + 0.5)
    assert 0 < want[:3].min() and want[:3].max() < 255
    assert np.all(fb.color == want)
