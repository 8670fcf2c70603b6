"""Generated code: snapshots of the module a draw compiles, for a handful of states.

Each state's whole generated module (the shaders' copies, the vertex kernel ``_pr_vertex`` and
the tile kernel ``_pr_raster``) is compared exactly with ``tests/snapshots/<state>.py``; on a
mismatch the test shows the unified diff. Any change to the generated code shows up here to be
read: layout and comments, or arithmetic (which may change images bit for bit).

The source comes from the real code path: each draw below runs ``pyraster.draw`` up to
``compiler.compile_variant``, whose arguments are captured and given to ``compiler.module_source``
(the same generation, without writing the cache or compiling the kernels: a test takes about a
second, for typing the shaders). Absolute paths in the source (the shaders' files) are made
relative to the repository, so the snapshots do not depend on the machine.

After an intended change, regenerate the snapshots and review their diff before committing::

    pytest tests/test_codegen.py --pyraster-regen-snapshots
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path

import numpy as np
import pytest

import pyraster as pr
from pyraster import scene
from pyraster.frontend import codegen, compiler

# The shaders first, so that editing the tests below does not move their line numbers (which
# the snapshots show).


@pr.vertex
def plain_vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.color,)


@pr.fragment
def plain_fs(v, u):
    c = v[0]
    return (c[0], c[1], c[2], 1.0)


@pr.fragment
def cutout_fs(v, u):
    c = v[0]
    if c[0] < u.threshold:
        return None  # discard
    return (c[0], c[1], c[2], 0.5)


@pr.vertex
def position_vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.position,)


@pr.fragment(outputs=("color", "position"))
def position_fs(v, u):
    p = v[0]
    return (0.5 + 0.1 * p[0], 0.5 + 0.1 * p[1], 0.5, 1.0), p


def offset(c, d):  # a plain function that a shader calls: copied into the module with it
    return c + SCALE * d


SCALE = 0.5  # a constant the copied function reads: a literal in the module


@pr.fragment
def gradient_fs(v, u, frag_coord, d):
    dx, dy = d
    c = v[0]
    return (offset(c[0], dx[0][0]), offset(c[1], dy[0][1]), frag_coord[2], 1.0)


@pr.fragment
def textured_fs(v, u):
    t = pr.texture(u.texture, pr.vec2(v[0][0], v[0][1]))
    return (t[0], t[1], t[2], t[3])


HERE = Path(__file__).parent
ROOT = HERE.parent
SNAPSHOTS = HERE / "snapshots"
# float64 for the snapshots of the template's paths (the default float32 tier's own lines:
# float32_derivatives, GRADIENT32)
PLAIN = pr.Program(plain_vs, plain_fs, precision="float64")
CUTOUT = pr.Program(plain_vs, cutout_fs, precision="float64")
POSITION = pr.Program(position_vs, position_fs, precision="float64")
GRADIENT = pr.Program(plain_vs, gradient_fs, interpolation="affine", precision="float64")
GRADIENT32 = pr.Program(plain_vs, gradient_fs, precision="float32")
BUILTINS = ("triangle_id", "draw_id", "depth_linear", "depth_window", "depth_ndc", "normal",
            "barycentric", "uv")
POS = np.array([[-0.5, -0.5, -2.0], [0.5, -0.5, -2.0], [0.0, 0.5, -2.0]])
COLORS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
PROJ = scene.perspective(60.0, 1.0, 0.5, 10.0)
ATTRS = {"position": POS, "color": COLORS}
U = {"mvp": PROJ}
TEXTURE = pr.Texture(np.arange(64, dtype=np.uint8).reshape(4, 4, 4), filter="linear", wrap="repeat")

# state name -> the draw whose generated module is its snapshot
STATES = {
    # rgba8 colour, float32 depth, "less"
    "plain": lambda: pr.draw(pr.Framebuffer(8, 8), PLAIN, ATTRS, None, U),
    "msaa4_depth24": lambda: pr.draw(pr.Framebuffer(8, 8, depth="depth24", samples=4), PLAIN, ATTRS, None, U),
    "discard_alpha_blend": lambda: pr.draw(pr.Framebuffer(8, 8), CUTOUT, ATTRS, None, dict(U, threshold=0.25),
                                           blend="alpha"),
    # every built-in output, beside the shader's colour and an rgb32f output of its own
    "builtin_outputs": lambda: pr.draw(
        pr.Framebuffer(8, 8, attachments=dict({"position": "rgb32f"}, **{b: None for b in BUILTINS})),
        POSITION, {"position": POS, "uv": POS[:, :2]}, None, U, outputs=("color", "position") + BUILTINS,
        projection=PROJ, draw_id=3),
    "k_nearest": lambda: pr.draw(pr.Framebuffer(8, 8, k_nearest=2), POSITION, {"position": POS}, None, U,
                                 outputs=("color", "knn"), projection=PROJ),
    # frag_coord and derivatives, affine interpolation, rgba32f colour with a mask, no depth test
    "derivatives_affine": lambda: pr.draw(pr.Framebuffer(8, 8, color="rgba32f", depth=None), GRADIENT,
                                          ATTRS, None, U, depth_func=None,
                                          color_mask=(True, True, False, True)),
    # the float32 precision: setup rounded once per triangle and row, float32 per pixel;
    # frag_coord and derivatives read the float32 values
    "float32_derivatives": lambda: pr.draw(pr.Framebuffer(8, 8, depth="depth24"), GRADIENT32, ATTRS, None, U),
    # a shader sampling a texture (the default float32 tier): its span loop stays scalar, and its
    # colour is packed with one vector of the four channels (codegen.vector_pack)
    "textured": lambda: pr.draw(pr.Framebuffer(8, 8), pr.Program(plain_vs, textured_fs), ATTRS, None,
                                dict(U, texture=TEXTURE)),
    # polygon offset (float32 depth: r from the triangle's largest z) and the stencil test
    "offset_stencil": lambda: pr.draw(pr.Framebuffer(8, 8, stencil=True), PLAIN, ATTRS, None, U,
                                      polygon_offset=(1.0, 1.0), stencil=pr.Stencil("equal", ref=1)),
}


class _Captured(Exception):
    pass


def generated_module(state: str) -> str:
    """The module source the draw of ``state`` generates, absolute paths made relative to the
    repository."""
    seen = []

    def capture(*args):
        seen.append(args)
        raise _Captured

    real = compiler.compile_variant
    compiler.compile_variant = capture  # the draw reaches it through the module
    try:
        with pytest.raises(_Captured):
            STATES[state]()
    finally:
        compiler.compile_variant = real
    src = compiler.module_source(*seen[0])
    for root in {str(ROOT), str(ROOT.resolve()), os.path.realpath(ROOT)}:
        src = src.replace(root + os.sep, "")
    return src


@pytest.mark.parametrize("state", sorted(STATES))
def test_generated_module_matches_its_snapshot(state, request):
    got = generated_module(state)
    path = SNAPSHOTS / f"{state}.py"
    if request.config.getoption("--pyraster-regen-snapshots"):
        path.parent.mkdir(exist_ok=True)
        path.write_text(got)
        request.config.pyraster_snapshots_written.append(path)
        return
    regen = "pytest tests/test_codegen.py --pyraster-regen-snapshots (and review the diff)"
    if not path.is_file():
        pytest.fail(f"no snapshot {path.relative_to(ROOT)}; write it with: {regen}", pytrace=False)
    want = path.read_text()
    if got != want:
        diff = "".join(difflib.unified_diff(want.splitlines(keepends=True), got.splitlines(keepends=True),
                                            f"tests/snapshots/{state}.py", "generated now"))
        pytest.fail(f"the generated module differs from its snapshot:\n{diff}\n"
                    f"If the change is intended, regenerate with: {regen}", pytrace=False)




@pr.vertex
def _position_vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0))


@pr.fragment
def _red_fs(v, u):
    return (1.0, 0.0, 0.0, 1.0)


@pr.fragment
def _green_fs(v, u):
    return (0.0, 1.0, 0.0, 1.0)


def test_kernels_take_the_uniforms_as_a_plain_tuple(tmp_path, monkeypatch):
    """Two programs with the same uniform names get two modules, each with its own ``_PrUniforms``
    class. Numba's dispatcher fingerprints a namedtuple argument by its fields only, so the second
    module's class resolved through Python's slow path on every kernel call (measured 260 us
    instead of 4 us); the kernels therefore take a plain tuple and build the namedtuple inside."""
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(tmp_path))
    v, f = scene.icosphere(1)
    variants = []
    for fs, want in ((_red_fs, (255, 0, 0, 255)), (_green_fs, (0, 255, 0, 255))):
        fb = pr.Framebuffer(32, 32).clear()
        stats = pr.draw(fb, pr.Program(_position_vs, fs), {"position": v}, f, {"mvp": np.eye(4)})
        assert stats.fragments > 0 and tuple(fb.color[16, 16]) == want
        variants.append(compiler._loaded[list(compiler._loaded)[-1]])
    assert variants[0].module is not variants[1].module
    for var in variants:
        assert type(var.uniforms({"mvp": tuple(map(tuple, np.eye(4)))})) is tuple


@pr.vertex
def _lit_vs(a, u):
    return u.mvp @ pr.vec4(a.position, 1.0), pr.varyings(n=u.normal_matrix @ a.position)


@pr.fragment
def _lit_fs(v, u):  # reads two of the four uniforms by name
    return pr.vec4(u.color * max(pr.dot(pr.normalize(v.n), u.light), 0.0), 1.0)


def _tint(u, c):
    return u.color * c


@pr.fragment
def _lit_whole_fs(v, u):  # the same colour, with the uniforms passed on whole
    return pr.vec4(_tint(u, max(pr.dot(pr.normalize(v.n), u.light), 0.0)), 1.0)


def test_the_fragment_shader_is_given_the_uniforms_it_reads(tmp_path, monkeypatch):
    """A shader not inlined by LLVM is called with every field of what it is given, per pixel:
    a fragment shader reading its uniforms by name gets those alone (``_PrFsUniforms``; 7-8%
    of the textured rows' tile kernels), one using them whole gets them all; the same image."""
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(tmp_path))
    v, f = scene.icosphere(2)
    mvp = scene.perspective(45.0, 1.0, 0.1, 10.0) @ scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
    u = {"mvp": mvp, "normal_matrix": np.eye(3), "color": (0.9, 0.5, 0.2), "light": (0.0, 0.6, 0.8)}
    images, sources = [], []
    for fs in (_lit_fs, _lit_whole_fs):
        fb = pr.Framebuffer(48, 48).clear()
        pr.draw(fb, pr.Program(_lit_vs, fs), {"position": v}, f, u)
        images.append(fb.color.copy())
        sources.append(compiler._loaded[list(compiler._loaded)[-1]].path.read_text())
    assert np.array_equal(images[0], images[1]) and images[0].any()
    assert "uf = _PrFsUniforms(u.color, u.light)" in sources[0] and "_pr_fs(v, uf)" in sources[0]
    assert "_PrFsUniforms" not in sources[1] and "_pr_fs(v, u)" in sources[1]


@pr.vertex
def _uv_vs(a, u):
    return pr.vec4(a.position, 1.0), pr.varyings(uv=a.uv)


@pr.fragment
def _sampling_fs(v, u):  # channels below 0 and above 1 too, for the clamps
    t = pr.texture(u.texture, v.uv)
    return pr.vec4(t[0] * 3.0 - 1.0, t[1], 1.0 - 2.0 * t[2], t[3] * 1.5)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_a_sampling_shader_packs_its_colour_as_one_vector(tmp_path, monkeypatch, precision):
    """A span loop that samples a texture stays scalar, and packs its RGBA8 colour with one vector
    of the four channels (``blend.pack_rgba8_*``: 13-34% of the textured rows' tile kernels); an
    untextured loop keeps the scalar lines, which LLVM vectorises across pixels. The same image
    either way."""
    rng = np.random.default_rng(3)
    tex = pr.Texture(rng.integers(0, 256, (32, 32, 4), dtype=np.uint8), filter="linear", wrap="repeat")
    pos = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    uv = np.array([[-0.3, 0.0], [2.7, 0.1], [2.9, 3.1], [0.2, 2.2]])
    program = pr.Program(_uv_vs, _sampling_fs, precision=precision)
    images, sources = [], []
    for vector in (True, False):
        monkeypatch.setenv("PYRASTER_CACHE_DIR", str(tmp_path / str(vector)))
        if not vector:
            monkeypatch.setattr(codegen, "vector_pack", lambda info, quick: False)
        fb = pr.Framebuffer(61, 47).clear()
        pr.draw(fb, program, {"position": pos, "uv": uv}, np.array([[0, 1, 2], [0, 2, 3]]), {"texture": tex})
        key = list(compiler._loaded)[-1]
        sources.append(compiler._loaded[key].path.read_text())
        compiler.forget_variant(key)
        images.append(fb.color.copy())
    call = f"pk = _pr_pack_rgba8_{precision}(o0_0, o0_1, o0_2, o0_3)"
    assert call in sources[0] and "_pr_pack_rgba8_" + precision + "(" not in sources[1]
    assert np.array_equal(images[0], images[1])
    assert len(np.unique(images[0].reshape(-1, 4), axis=0)) > 1000
    assert (images[0][..., 0] == 0).any() and (images[0][..., 0] == 255).any()
    # a shader that samples nothing: the scalar lines (its span loop may vectorise)
    monkeypatch.undo()
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(tmp_path / "plain"))
    fb = pr.Framebuffer(16, 16).clear()
    pr.draw(fb, pr.Program(plain_vs, plain_fs, precision=precision), ATTRS, None, U)
    plain = compiler._loaded[list(compiler._loaded)[-1]].path.read_text()
    assert "_pr_pack_rgba8_" + precision + "(" not in plain
