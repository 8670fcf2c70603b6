"""Wrong arguments raise a clear exception before anything is drawn; bad numbers are survived.

One program serves the file; it reads attributes ``position`` (4 components, clip space) and
``color`` and the uniform ``scale``.
"""
from __future__ import annotations

import numpy as np
import pytest

import pyraster as pr


@pr.vertex
def vs(a, u):
    p = a.position
    return (p[0] * u.scale, p[1] * u.scale, p[2], p[3]), (a.color,)


@pr.fragment
def fs(v, u):
    return (v[0][0], v[0][1], v[0][2], 1.0)


PROG = pr.Program(vs, fs)
W = H = 8
POS = np.array([[-1.0, -1.0, 0.0, 1.0], [3.0, -1.0, 0.0, 1.0], [-1.0, 3.0, 0.0, 1.0]])
COL = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def _args(**over):
    kw = {"attributes": {"position": POS, "color": COL}, "indices": None, "uniforms": {"scale": 1.0}}
    kw.update(over)
    return kw


def _pattern_fb(**kw):
    """A framebuffer holding a recognisable pattern, to check that failed draws leave it alone."""
    fb = pr.Framebuffer(W, H, **kw)
    rng = np.random.default_rng(7)
    fb.color[...] = rng.integers(0, 256, fb.color.shape, dtype=np.uint8) if fb.color.dtype == np.uint8 \
        else rng.uniform(0, 1, fb.color.shape).astype(np.float32)
    if fb.depth is not None:
        fb.depth[...] = rng.uniform(0.2, 0.9, fb.depth.shape).astype(fb.depth.dtype) \
            if fb.depth.dtype == np.float32 else rng.integers(1, 1000, fb.depth.shape).astype(fb.depth.dtype)
    return fb


def _snapshot(fb):
    return fb.color.copy(), None if fb.depth is None else fb.depth.copy()


def _unchanged(fb, snap):
    return np.array_equal(fb.color, snap[0]) and (fb.depth is None or np.array_equal(fb.depth, snap[1]))


I3 = np.array([[0, 1, 2]])
BAD_DRAWS = {
    # indices
    "index out of range": (dict(indices=np.array([[0, 1, 3]])), ValueError, "[0, 3)"),
    "index far out of range": (dict(indices=np.array([[0, 1, 2], [0, 1, 2 ** 40]])), ValueError,
                               str(2 ** 40)),
    "negative index": (dict(indices=np.array([[0, -1, 2]])), ValueError, "-1"),
    "float indices": (dict(indices=np.array([[0.0, 1.0, 2.0]])), TypeError, "integer"),
    "bool indices": (dict(indices=np.array([[True, False, True]])), TypeError, "integer"),
    "string indices": (dict(indices=np.array([["0", "1", "2"]])), TypeError, "integer"),
    "indices (1, 4)": (dict(indices=np.array([[0, 1, 2, 0]])), ValueError, "(m, 3)"),
    "indices (1, 3, 1)": (dict(indices=np.array([[[0], [1], [2]]])), ValueError, "(m, 3)"),
    "flat indices not multiple of 3": (dict(indices=np.array([0, 1, 2, 0])), ValueError, "multiple of 3"),
    "indices to no vertices": (dict(attributes={"position": np.zeros((0, 4)), "color": np.zeros((0, 3))},
                                    indices=I3), ValueError, "[0, 0)"),
    "no indices, vertex count not multiple of 3": (
        dict(attributes={"position": POS[:2], "color": COL[:2]}), ValueError, "multiple of 3"),
    # attributes
    "attribute 3-d": (dict(attributes={"position": POS[:, :, None], "color": COL}), ValueError, "'position'"),
    "attribute 0-d": (dict(attributes={"position": POS, "color": np.float64(1.0)}), ValueError, "'color'"),
    "attribute object dtype": (dict(attributes={"position": POS, "color": COL.astype(object)}), TypeError,
                               "numeric"),
    "attribute strings": (dict(attributes={"position": POS, "color": np.array([["a"] * 3] * 3)}), TypeError,
                          "numeric"),
    "attribute ragged": (dict(attributes={"position": POS, "color": [[1.0, 2.0], [1.0], [1.0, 2.0, 3.0]]}),
                         (TypeError, ValueError), "'color'"),
    "attribute too wide": (dict(attributes={"position": POS, "color": np.zeros((3, 17))}), ValueError,
                           "components"),
    "attribute lengths differ": (dict(attributes={"position": POS, "color": np.zeros((4, 3))}), ValueError,
                                 "different vertex counts"),
    "attribute missing": (dict(attributes={"position": POS}), KeyError, "['color']"),
    "attribute misspelt": (dict(attributes={"position": POS, "colour": COL}), KeyError, "colour"),
    "attribute bad name": (dict(attributes={"position": POS, "color": COL, "_x": COL}), ValueError, "'_x'"),
    "attributes empty": (dict(attributes={}), TypeError, "attributes"),
    "attributes not a mapping": (dict(attributes=[POS, COL]), TypeError, "attributes"),
    # uniforms
    "uniform missing": (dict(uniforms={}), KeyError, "['scale']"),
    "uniform misspelt": (dict(uniforms={"scal": 1.0}), KeyError, "scal"),
    "uniforms not a mapping": (dict(uniforms=[1.0]), TypeError, "uniforms"),
    "uniform string": (dict(uniforms={"scale": "big"}), TypeError, "'scale'"),
    "uniform dict": (dict(uniforms={"scale": {"x": 1}}), TypeError, "unsupported type"),
    "uniform None": (dict(uniforms={"scale": None}), TypeError, "unsupported type"),
    "uniform object array": (dict(uniforms={"scale": np.array([object()])}), TypeError, "numeric"),
    "uniform empty array": (dict(uniforms={"scale": np.zeros(0)}), TypeError, "non-empty"),
    # fixed-function state
    "cull BACK": (dict(cull="BACK"), ValueError, "cull"),
    "cull True": (dict(cull=True), ValueError, "cull"),
    "front_face clockwise": (dict(front_face="clockwise"), ValueError, "front_face"),
    "depth_func lt": (dict(depth_func="lt"), ValueError, "depth_func"),
    "depth_func LESS": (dict(depth_func="LESS"), ValueError, "depth_func"),
    "color_mask of 3": (dict(color_mask=(True, True, True)), ValueError, "color_mask"),
}


@pytest.mark.parametrize("name", list(BAD_DRAWS))
def test_bad_draw_arguments(name):
    over, exc, text = BAD_DRAWS[name]
    fb = _pattern_fb()
    snap = _snapshot(fb)
    with pytest.raises(exc) as info:
        pr.draw(fb, PROG, **_args(**over))
    assert text in str(info.value), str(info.value)
    assert _unchanged(fb, snap), "a failed draw must not touch the framebuffer"


def test_missing_names_are_listed_in_the_key_error():
    with pytest.raises(KeyError) as info:
        pr.draw(_pattern_fb(), PROG, {"position": POS, "normal": COL}, uniforms={"scale": 1.0})
    msg = str(info.value)
    assert "color" in msg and "normal" in msg and "position" in msg
    with pytest.raises(KeyError) as info:
        pr.draw(_pattern_fb(), PROG, {"position": POS, "color": COL}, uniforms={"mvp": np.eye(4), "s": 2.0})
    msg = str(info.value)
    assert "scale" in msg and "mvp" in msg and "'s'" in msg


def test_depth_func_without_depth_attachment():
    fb = _pattern_fb(depth=None)
    snap = _snapshot(fb)
    with pytest.raises(ValueError, match="depth attachment"):
        pr.draw(fb, PROG, **_args())
    with pytest.raises(ValueError, match="depth attachment"):
        pr.draw(fb, PROG, **_args(), depth_func="always")
    assert _unchanged(fb, snap)


def test_not_a_framebuffer_or_program():
    with pytest.raises(TypeError, match="Framebuffer"):
        pr.draw(np.zeros((H, W, 4), np.uint8), PROG, **_args())
    with pytest.raises(TypeError, match="Program"):
        pr.draw(_pattern_fb(), (vs, fs), **_args())


def test_uniform_of_the_wrong_kind_for_the_shader():
    # A 2-vector where the shader multiplies a float by it: a typing error, raised as ShaderError.
    fb = _pattern_fb()
    snap = _snapshot(fb)
    with pytest.raises(pr.ShaderError) as info:
        pr.draw(fb, PROG, **_args(uniforms={"scale": (1.0, 2.0)}))
    assert "vs" in str(info.value)
    assert _unchanged(fb, snap)


@pytest.mark.parametrize("args, exc, text", [
    ((0, 5), ValueError, "width"),
    ((5, 0), ValueError, "height"),
    ((-3, 5), ValueError, "width"),
    ((5, 40000), ValueError, "height"),
    ((5.5, 5), TypeError, "width"),
    ((5, 5.0), TypeError, "height"),
    ((True, 5), TypeError, "width"),
    (("5", 5), TypeError, "width"),
    ((None, 5), TypeError, "width"),
])
def test_bad_framebuffer_size(args, exc, text):
    with pytest.raises(exc, match=text):
        pr.Framebuffer(*args)


@pytest.mark.parametrize("kw, text", [
    (dict(color="rgb8"), "color format"),
    (dict(color="RGBA8"), "color format"),
    (dict(color=None), "color format"),
    (dict(depth="depth32"), "depth format"),
    (dict(depth="float64"), "depth format"),
    (dict(depth=24), "depth format"),
])
def test_bad_framebuffer_format(kw, text):
    with pytest.raises(ValueError, match=text):
        pr.Framebuffer(4, 4, **kw)


@pytest.mark.parametrize("kw", [dict(color=(1.0, 1.0, 1.0)), dict(color=(0.0, np.nan, 0.0, 1.0)),
                                dict(depth=1.5), dict(depth=-0.1), dict(depth=float("nan"))])
def test_bad_clear_values(kw):
    fb = _pattern_fb()
    with pytest.raises(ValueError):
        fb.clear(**kw)


def test_numpy_integer_sizes_are_accepted():
    fb = pr.Framebuffer(np.int64(4), np.int32(3))
    assert fb.color.shape == (3, 4, 4)


@pytest.mark.parametrize("args, exc", [
    ((fs, fs), pr.ShaderError), ((vs, vs), pr.ShaderError), ((fs, vs), pr.ShaderError),
    ((1, fs), TypeError), ((vs, None), TypeError),
])
def test_bad_program(args, exc):
    with pytest.raises(exc):
        pr.Program(*args)


def test_bad_interpolation():
    with pytest.raises(ValueError, match="interpolation"):
        pr.Program(vs, fs, interpolation="flat")


# ----------------------------------------------------------------------------------------------
# Non-finite numbers are not errors: the triangles that have them are dropped and counted.

def _small_tri(cx, cy, r=0.4):
    return np.array([[cx - r, cy - r, 0.0, 1.0], [cx + r, cy - r, 0.0, 1.0], [cx, cy + r, 0.0, 1.0]])


@pytest.mark.parametrize("where, value", [
    ("x", np.nan), ("y", np.inf), ("z", -np.inf), ("w", np.nan), ("w", np.inf), ("color", np.nan),
    ("color", np.inf),
])
def test_nonfinite_vertices_drop_their_triangles_only(where, value):
    good = np.vstack([_small_tri(-0.5, -0.5), _small_tri(0.5, 0.5)])
    bad = np.vstack([_small_tri(0.5, -0.5), _small_tri(-0.5, 0.5), _small_tri(0.0, 0.0, 2.0)])
    col = np.full((9, 3), 0.6)
    if where == "color":
        col[[0, 4, 8], 1] = value
    else:
        bad[[0, 4, 8], "xyzw".index(where)] = value
    pos = np.vstack([good[:3], bad[:3], good[3:], bad[3:]])
    colors = np.vstack([np.full((3, 3), 0.6), col[:3], np.full((3, 3), 0.6), col[3:]])
    fb = pr.Framebuffer(W, H).clear((0.1, 0.1, 0.1, 1.0), 1.0)
    stats = pr.draw(fb, PROG, {"position": pos, "color": colors}, uniforms={"scale": 1.0})
    assert stats.triangles == 5 and stats.nonfinite == 3 and stats.drawn == 2
    ref = pr.Framebuffer(W, H).clear((0.1, 0.1, 0.1, 1.0), 1.0)
    rs = pr.draw(ref, PROG, {"position": good, "color": np.full((6, 3), 0.6)}, uniforms={"scale": 1.0})
    assert np.array_equal(fb.color, ref.color) and np.array_equal(fb.depth, ref.depth)
    assert stats.fragments == rs.fragments > 0


@pytest.mark.parametrize("tri", [
    [[1e300, 0.0, 0.0, 1.0], [-1e300, 0.5, 0.0, 1.0], [0.0, -1e300, 0.0, 1.0]],
    [[1e308, 0.0, 0.0, 1.0], [-1e308, 0.5, 0.0, 1.0], [0.0, -1e308, 0.0, 1.0]],
    [[0.5, 0.0, 0.0, 0.0], [-0.5, 0.5, 0.0, 1.0], [0.0, -0.5, 0.0, 1.0]],  # w = 0
    [[0.5, 0.0, 0.0, 5e-324], [-0.5, 0.5, 0.0, 1.0], [0.0, -0.5, 0.0, 1.0]],  # w denormal
    [[1e200, 1e200, 0.0, -1e200], [-1e-200, 0.5, 0.0, 1e-200], [0.0, -0.5, 0.0, 1.0]],
    [[1e307, 1e307, 0.0, 1e308], [-1e307, 1e307, 0.0, 1e308], [0.0, -1e307, 0.0, 1e308]],
], ids=["1e300", "1e308", "w=0", "w=denormal", "mixed-w-huge", "w=1e308"])
def test_extreme_finite_positions_do_not_corrupt_other_pixels(tri):
    good = np.vstack([_small_tri(-0.5, -0.5), _small_tri(0.5, 0.5)])
    good[:, 2] = -0.5  # nearer than the extreme triangle (z = 0), so it cannot overwrite them
    pos = np.vstack([good[:3], np.array(tri), good[3:]])
    col = np.vstack([np.full((3, 3), 0.2), np.full((3, 3), 0.6), np.full((3, 3), 0.2)])
    fb = pr.Framebuffer(W, H).clear((0.0, 0.0, 0.0, 0.0), 1.0)
    stats = pr.draw(fb, PROG, {"position": pos, "color": col}, uniforms={"scale": 1.0})
    ref = pr.Framebuffer(W, H).clear((0.0, 0.0, 0.0, 0.0), 1.0)
    pr.draw(ref, PROG, {"position": good, "color": np.full((6, 3), 0.2)}, uniforms={"scale": 1.0})
    mine = ref.color[..., 3] > 0
    assert np.array_equal(fb.color[mine], ref.color[mine]) and np.array_equal(fb.depth[mine], ref.depth[mine])
    other = fb.color[~mine]
    assert np.all((other == 0).all(-1) | (other == [153, 153, 153, 255]).all(-1))
    assert np.all((fb.depth[~mine] == 1.0) | (fb.depth[~mine] == np.float32(0.5)))
    # (the extreme triangle may also have drawn under the second good one before it was drawn)
    others = (other == [153, 153, 153, 255]).all(-1).sum()
    assert stats.triangles == 3 and stats.fragments >= mine.sum() + others


def test_nonfinite_through_an_index_buffer_and_uniform():
    # A shared NaN vertex drops every triangle that uses it; a NaN uniform makes every position NaN.
    pos = np.vstack([_small_tri(-0.5, -0.5), [[np.nan, 0.0, 0.0, 1.0]]])
    idx = np.array([[0, 1, 2], [0, 1, 3], [3, 2, 1]])
    fb = pr.Framebuffer(W, H)
    s = pr.draw(fb, PROG, {"position": pos, "color": np.ones((4, 3))}, idx, {"scale": 1.0})
    assert s.nonfinite == 2 and s.drawn == 1
    fb2 = pr.Framebuffer(W, H)
    s = pr.draw(fb2, PROG, {"position": pos, "color": np.ones((4, 3))}, idx, {"scale": float("nan")})
    assert s.nonfinite == 3 and s.fragments == 0 and not fb2.color.any() and np.all(fb2.depth == 1.0)


def test_empty_mesh():
    fb = _pattern_fb()
    snap = _snapshot(fb)
    for attrs, idx in [({"position": POS, "color": COL}, np.zeros((0, 3), np.int64)),
                       ({"position": POS, "color": COL}, np.zeros(0, np.int32)),
                       ({"position": np.zeros((0, 4)), "color": np.zeros((0, 3))}, None),
                       ({"position": np.zeros((0, 4)), "color": np.zeros((0, 3))}, np.zeros((0, 3), int))]:
        s = pr.draw(fb, PROG, attrs, idx, {"scale": 1.0})
        assert s.triangles == 0 and s.drawn == 0 and s.fragments == 0
        assert (s.clipped, s.culled, s.degenerate, s.nonfinite, s.outside) == (0, 0, 0, 0, 0)
    assert _unchanged(fb, snap)
