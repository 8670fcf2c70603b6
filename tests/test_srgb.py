"""Colour spaces: sRGB textures (decoded to linear per texel before filtering, as GL_SRGB8_ALPHA8)
and sRGB framebuffers (encoded on write, blended and resolved in linear, as GL_FRAMEBUFFER_SRGB).

Hand values from the curve first; then Mesa llvmpipe with GL_SRGB8_ALPHA8 textures and colour
attachments on the same draws, within 1/255. Compiled code: the clip-space coverage program
(a variant per blend state and colour format) and one textured quad program.
"""
from __future__ import annotations

import numpy as np
import pytest
from conftest import coverage_program, win_to_clip

import pyraster as pr
from pyraster import colorspace, gl_reference

N = 8
QUAD = win_to_clip([(0, 0), (N, 0), (N, N), (0, N)], N, N)  # covers every pixel once
QUAD_IDX = np.array([[0, 1, 2], [0, 2, 3]])
needs_gl = pytest.mark.skipif(not gl_reference.available(),
                              reason="llvmpipe (moderngl + EGL) not available")


def _decode8(b):
    """The sRGB curve of the standard, written out here (not colorspace's) for bytes b."""
    s = np.asarray(b, np.float64) / 255.0
    return np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)


def test_curve_round_trips_every_byte_and_is_monotonic():
    b = np.arange(256)
    lin = colorspace.srgb_to_linear(b / 255.0)
    np.testing.assert_allclose(lin, _decode8(b), rtol=0, atol=1e-15)
    assert (np.diff(lin) > 0).all()
    assert (colorspace.srgb8(lin) == b).all()
    assert (colorspace.srgb8(lin.astype(np.float32)) == b).all()  # float32 texels round-trip too
    # the two pieces meet: no jump at the threshold
    t = colorspace.SRGB_ENCODE_LINEAR_MAX
    assert abs(12.92 * t - (1.055 * t ** (1 / 2.4) - 0.055)) < 1e-7
    assert colorspace.linear_to_srgb(np.nan) == 0.0


# ----------------------------------------------------------------------------------------------
# sRGB textures

def test_srgb_texture_decodes_colour_not_alpha():
    img = np.array([[[0, 128, 255, 128], [10, 200, 60, 7]]], dtype=np.uint8)
    tex = pr.Texture(img, filter="nearest", srgb=True)
    lvl = tex.level(0)
    np.testing.assert_allclose(lvl[..., :3], _decode8(img[..., :3]), rtol=0, atol=1e-7)
    np.testing.assert_allclose(lvl[..., 3], img[..., 3] / 255.0, rtol=0, atol=1e-7)
    assert tex.srgb and "srgb=True" in repr(tex)
    # the sampler is the linear texture's: same spec, so the same compiled code
    assert tex.spec == pr.Texture(img, filter="nearest").spec
    lin = pr.Texture(img, filter="nearest")
    assert not lin.srgb
    np.testing.assert_allclose(lin.level(0), img / 255.0, rtol=0, atol=1e-7)


def test_srgb_texture_filters_in_linear():
    """Decoded per texel before filtering: halfway between black and white is 0.5 in linear (an
    8-bit decode of 188 or so, not the decode of the mean byte)."""
    img = np.array([[0, 255]], dtype=np.uint8)
    tex = pr.Texture(img, srgb=True, wrap="clamp")
    got = pr.texture(tex, (0.5, 0.5))
    np.testing.assert_allclose(got, (0.5, 0.5, 0.5, 1.0), rtol=0, atol=1e-7)
    img3 = np.array([[[30, 90, 250], [200, 10, 120]]], dtype=np.uint8)
    tex3 = pr.Texture(img3, srgb=True, wrap="clamp")
    for s in (0.3, 0.5, 0.61):
        w = min(max(s * 2 - 0.5, 0.0), 1.0)
        want = (1 - w) * _decode8(img3[0, 0]) + w * _decode8(img3[0, 1])
        np.testing.assert_allclose(pr.texture(tex3, (s, 0.5))[:3], want, rtol=0, atol=1e-6)


def test_srgb_mip_levels_are_averaged_in_linear_and_stored_as_srgb8():
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (8, 4, 4), dtype=np.uint8)
    tex = pr.Texture(img, mipmap=True, srgb=True)
    assert tex.levels == [(4, 8), (2, 4), (1, 2), (1, 1)]
    def exact(x):  # the float64 value of each stored 8-bit texel (levels are kept as float32)
        x = x.astype(np.float64)
        x[..., :3] = _decode8(colorspace.srgb8(x[..., :3]))
        x[..., 3] = np.rint(x[..., 3] * 255) / 255
        return x

    prev = exact(tex.level(0))
    for k in range(1, len(tex.levels)):
        lvl = exact(tex.level(k))
        h, w = lvl.shape[:2]
        mean = 0.5 * (prev[0:2 * h:2] + prev[1:2 * h:2])  # rows, then columns, as the chain
        if prev.shape[1] > 1:
            mean = 0.5 * (mean[:, 0:2 * w:2] + mean[:, 1:2 * w:2])
        want = mean.copy()
        want[..., :3] = _decode8(colorspace.srgb8(mean[..., :3]))  # stored as 8-bit sRGB
        want[..., 3] = np.rint(mean[..., 3] * 255) / 255
        np.testing.assert_allclose(lvl, want, rtol=0, atol=1e-6)
        prev = lvl
    # a level of a mid grey stays (nearly) the same grey: averaging bytes would not matter, but
    # black and white average to linear 0.5, encoded as 188, not to byte 128
    bw = pr.Texture(np.array([[0, 255], [255, 0]], np.uint8), mipmap=True, srgb=True)
    assert colorspace.srgb8(bw.level(1)[0, 0, 0]) == 188


def test_srgb_texture_bad_input():
    with pytest.raises(TypeError, match="srgb=True .* must be uint8, got dtype float32"):
        pr.Texture(np.zeros((2, 2, 3), np.float32), srgb=True)
    with pytest.raises(TypeError, match="srgb must be True or False"):
        pr.Texture(np.zeros((2, 2, 3), np.uint8), srgb="yes")
    with pytest.raises(TypeError, match=r"levels\[1\] must be uint8"):
        pr.Texture.from_levels([np.zeros((2, 2), np.uint8), np.zeros((1, 1), np.uint16)], srgb=True)
    tex = pr.Texture.from_levels([np.full((2, 2), 255, np.uint8), np.full((1, 1), 128, np.uint8)],
                                 srgb=True)
    np.testing.assert_allclose(tex.level(1)[0, 0, 0], _decode8(128), atol=1e-7)


@pr.vertex
def quad_vs(a, u):
    return a.position, pr.varyings(uv=a.uv)


@pr.fragment
def quad_fs(v, u):
    return pr.texture(u.tex, v.uv)


QUAD_PROGRAM = pr.Program(quad_vs, quad_fs)
GL_VS = """#version 330
in vec4 in_pos;
in vec2 in_uv;
out vec2 v_uv;
void main() { gl_Position = in_pos; v_uv = in_uv; }
"""
GL_FS = """#version 330
uniform sampler2D u_tex;
in vec2 v_uv;
out vec4 f_color;
void main() { f_color = texture(u_tex, v_uv); }
"""


def _perspective_quad():
    xy = np.array([[-0.9, -0.95], [0.95, -0.9], [0.8, 0.9], [-0.85, 0.95]])
    w = np.array([1.0, 1.3, 3.0, 2.6])
    pos = np.column_stack([xy[:, 0] * w, xy[:, 1] * w, np.zeros(4), w])
    uvs = np.array([[-0.7, -0.4], [1.9, -0.45], [2.05, 1.6], [-0.6, 1.55]])
    return pos, uvs


def _compare(a, b, what, tol=1, share=1.0):
    covered = (a[..., 3] > 0) | (b[..., 3] > 0)
    assert covered.sum() > 0.5 * covered.size, what
    diff = np.abs(a.astype(int) - b.astype(int)).max(axis=-1)[covered]
    ok = (diff <= tol).mean()
    print(f"{what}: max diff {diff.max()}/255, {np.mean(diff == 0):.2%} equal, {ok:.3%} within {tol}")
    assert ok >= share, f"{what}: {ok:.3%} within {tol}/255, max diff {diff.max()}"


@needs_gl
@pytest.mark.parametrize("filt,fb_srgb", [("linear", False), ("nearest", False), ("linear", True)])
def test_srgb_texture_matches_llvmpipe(filt, fb_srgb):
    """An sRGB texture on a perspective quad (bilinear: filtered in linear), into a linear and an
    sRGB framebuffer, against llvmpipe's GL_SRGB8_ALPHA8 texture."""
    rng = np.random.default_rng(11)
    img = rng.integers(0, 256, (7, 13, 4), dtype=np.uint8)
    W, H = 96, 80
    tex = pr.Texture(img, filter=filt, srgb=True)
    pos, uvs = _perspective_quad()
    fb = pr.Framebuffer(W, H, depth=None, srgb=fb_srgb).clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, QUAD_PROGRAM, {"position": pos, "uv": uvs}, QUAD_IDX, {"tex": tex}, depth_func=None)
    r = gl_reference.get_renderer(W, H, depth=False, srgb=fb_srgb)
    ref, _ = r.render(r.program(GL_VS, GL_FS), {"in_pos": pos.astype(np.float32),
                                                "in_uv": uvs.astype(np.float32)},
                      QUAD_IDX, {"u_tex": tex}, depth_func=None)
    _compare(fb.color, ref, f"sRGB texture, {filt}, sRGB framebuffer {fb_srgb}")


def test_srgb_texture_into_srgb_framebuffer_gives_back_the_image():
    """Decode then encode: a texture drawn 1:1 (nearest) into an sRGB framebuffer is its image."""
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, (N, N, 4), dtype=np.uint8)
    uvs = np.array([[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]])  # image row 0 at the top
    fb = pr.Framebuffer(N, N, depth=None, srgb=True)
    pr.draw(fb, QUAD_PROGRAM, {"position": QUAD, "uv": uvs}, QUAD_IDX,
            {"tex": pr.Texture(img, filter="nearest", srgb=True)}, depth_func=None)
    assert (fb.color == img).all()


# ----------------------------------------------------------------------------------------------
# sRGB framebuffers

def test_srgb_framebuffer_encodes_writes_and_clear():
    c = (0.2158605, 0.5, 0.001, 0.25)  # the decodes of bytes 128 and ~188; the linear segment
    fb = pr.Framebuffer(N, N, depth=None, srgb=True).clear(c)
    want = np.append(colorspace.srgb8(c[:3]), np.rint(0.25 * 255)).astype(np.uint8)
    assert (fb.color == want).all() and tuple(want[:3]) == (128, 188, 3)
    src = (0.05, 0.8, 0.0031, 0.6)
    pr.draw(fb, coverage_program(), {"position": QUAD}, QUAD_IDX, {"color": src}, depth_func=None)
    want = np.append(colorspace.srgb8(src[:3]), np.rint(0.6 * 255)).astype(np.uint8)
    assert (fb.color == want).all()
    # masked channels (the unpacked store) encode the same way
    fb.clear((0, 0, 0, 0))
    pr.draw(fb, coverage_program(), {"position": QUAD}, QUAD_IDX, {"color": src}, depth_func=None,
            color_mask=(True, False, True, True))
    assert (fb.color[..., 0] == want[0]).all() and (fb.color[..., 1] == 0).all()
    assert "srgb=True" in repr(fb)


def test_srgb_framebuffer_blends_in_linear():
    dst, src = (0.0, 1.0, 0.5, 1.0), (1.0, 0.0, 0.5, 0.5)
    fb = pr.Framebuffer(N, N, depth=None, srgb=True).clear(dst)
    pr.draw(fb, coverage_program(), {"position": QUAD}, QUAD_IDX, {"color": src}, depth_func=None,
            blend="alpha")
    d = _decode8(colorspace.srgb8(dst[:3]))  # what the clear stored, decoded
    want = colorspace.srgb8(0.5 * np.asarray(src[:3]) + 0.5 * d)
    assert (fb.color[..., :3] == want).all()
    assert tuple(want[:2]) == (188, 188)  # half red over green: 0.5 linear each, not 128


def test_srgb_framebuffer_bad_input():
    with pytest.raises(ValueError, match="srgb=True needs the 8-bit colour format 'rgba8'"):
        pr.Framebuffer(4, 4, color="rgba32f", srgb=True)
    with pytest.raises(TypeError, match="srgb must be True or False"):
        pr.Framebuffer(4, 4, srgb=1)


def _random_triangles(rng, n, size):
    pts = np.rint(rng.uniform(-0.2 * size, 1.2 * size, (3 * n, 2)) * 4.0) / 4.0
    return win_to_clip(pts, size, size)


@needs_gl
@pytest.mark.parametrize("blend", [None, "alpha", "additive", "premultiplied"])
def test_srgb_framebuffer_matches_llvmpipe(blend):
    """Triangles of random colours, each drawn over GL's previous image (so each blend is compared
    on its own), into GL_SRGB8_ALPHA8 with GL_FRAMEBUFFER_SRGB."""
    size = 32
    rng = np.random.default_rng(8)
    tris = _random_triangles(rng, 12, size)
    colors = rng.uniform(0.0, 1.0, (12, 4))
    dst = (0.3, 0.1, 0.7, 0.5)
    fb = pr.Framebuffer(size, size, depth=None, srgb=True).clear(dst)
    r = gl_reference.get_renderer(size, size, depth=False, srgb=True)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    state = pr.Blend.preset(blend) if blend else None
    gl_img, worst = None, 0
    for i in range(12):
        pos = tris[3 * i:3 * i + 3]
        if gl_img is not None:
            fb.color[...] = gl_img
        pr.draw(fb, coverage_program(), {"position": pos}, None, {"color": tuple(colors[i])},
                depth_func=None, blend=blend)
        gl_img, _ = r.render(prog, {"in_pos": pos.astype(np.float32),
                                    "in_color": np.repeat(colors[i:i + 1], 3, 0).astype(np.float32)},
                             None, depth_func=None, blend=state, clear=i == 0, clear_color=dst)
        worst = max(worst, int(np.abs(fb.color.astype(int) - gl_img.astype(int)).max()))
    print(f"sRGB framebuffer, blend {blend}: max |pyraster - llvmpipe| per draw = {worst}/255, "
          f"last image {np.mean(fb.color == gl_img):.2%} equal")
    assert worst <= 1


def _msaa_pair(srgb, tris, colors):
    size = 32
    fb = pr.Framebuffer(size, size, depth=None, samples=4, srgb=srgb).clear((0.0, 0.0, 0.0, 1.0))
    for i in range(len(tris) // 3):
        pr.draw(fb, coverage_program(), {"position": tris[3 * i:3 * i + 3]}, None,
                {"color": tuple(colors[3 * i])}, depth_func=None)
    r = gl_reference.get_renderer(size, size, depth=False, samples=4, srgb=srgb)
    prog = r.program(gl_reference.PASSTHROUGH_VS, gl_reference.PASSTHROUGH_FS)
    ref, _ = r.render(prog, {"in_pos": tris.astype(np.float32), "in_color": colors.astype(np.float32)},
                      None, depth_func=None, clear_color=(0.0, 0.0, 0.0, 1.0))
    return fb, ref


@needs_gl
def test_srgb_msaa_resolve_matches_llvmpipe():
    """4x MSAA into an sRGB attachment: samples resolved in linear, as llvmpipe's blit. Compared
    where the same draws into rgba8 agree within 1/255 (a pixel or so of this scene has a sample that
    llvmpipe covers and we do not, whatever the colour space)."""
    rng = np.random.default_rng(9)
    tris = _random_triangles(rng, 6, 32)
    colors = np.repeat(rng.uniform(0.0, 1.0, (6, 4)), 3, axis=0)
    colors[:, 3] = 1.0
    fb8, ref8 = _msaa_pair(False, tris, colors)
    ours8 = fb8.color
    same = np.abs(ours8.astype(int) - ref8.astype(int)).max(axis=-1) <= 1
    assert same.mean() > 0.99
    fb, ref = _msaa_pair(True, tris, colors)
    ours = fb.color.copy()
    ours[~same] = ref[~same] = 0
    _compare(ours, ref, "sRGB MSAA 4x resolve")
    # an edge pixel between two colours differs from the rgba8 resolve: the mean is in linear
    naive = np.rint(fb.sample_data("color")[..., :3].mean(axis=2))  # the mean of the encoded bytes
    edge = same & (np.abs(ours[..., :3] - naive).max(-1) > 2)
    assert edge.sum() > 10
