"""Several render targets and the built-in outputs, on tiny analytic framebuffers.

One program (a colour and an object-space position output) and one set of outputs serve most
tests, so they share one compiled variant: ids of two triangles, the depth of a plane at a known
distance (orthographic and perspective, facing the camera and tilted), face normals, uv, and
barycentrics that sum to 1 and rebuild the interpolated position (also for a triangle clipped by
the near plane, whose pieces keep their parent's id).
"""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

import pyraster as pr
from pyraster import scene
from pyraster.frontend import compiler
from pyraster.stages import binning


@pr.vertex
def vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.position,)


@pr.fragment(outputs=("color", "position"))
def fs(v, u):
    p = v[0]
    return (0.5 + 0.1 * p[0], 0.5 + 0.1 * p[1], 0.5, 1.0), p  # colour; object position (rgb32f)


PROG = pr.Program(vs, fs)
OUTPUTS = ("color", "position", "triangle_id", "draw_id", "depth_linear", "depth_window", "depth_ndc",
           "barycentric", "normal", "uv")
ATTACH = {"position": "rgb32f", "triangle_id": None, "draw_id": None, "depth_linear": None,
          "depth_window": None, "depth_ndc": None, "barycentric": None, "normal": None, "uv": None}
N = 16


def framebuffer(w: int = N, h: int = N, **kw) -> pr.Framebuffer:
    return pr.Framebuffer(w, h, attachments=ATTACH, **kw)


def draw_all(fb, positions, faces, proj, view=None, uv=None, **kw) -> pr.DrawStats:
    uv = positions[:, :2] if uv is None else uv
    view = np.eye(4) if view is None else view
    return pr.draw(fb, PROG, {"position": positions, "uv": uv}, faces, {"mvp": proj @ view},
                   outputs=OUTPUTS, projection=proj, **kw)


# A square split along its diagonal: triangle 0 counter-clockwise, triangle 1 given clockwise.
def square(half: float, z) -> np.ndarray:
    xy = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return np.column_stack([xy, z(xy[:, 0])])


FACES = np.array([[0, 1, 2], [0, 3, 2]])


def test_ids_depth_normal_uv_orthographic():
    # 1 eye unit = 1 pixel: window x = x_eye + 8, y = 8 - y_eye; the square covers [2, 14]^2 px
    proj = scene.orthographic(-8, 8, -8, 8, 0.5, 10.0)
    fb = framebuffer().clear((0, 0, 0, 1))
    st = draw_all(fb, square(6.0, lambda x: -3.0 + 0 * x), FACES, proj, draw_id=7)
    py, px = np.mgrid[0:N, 0:N]
    inside = (px >= 2) & (px <= 13) & (py >= 2) & (py <= 13)
    want = np.where(inside, np.where(px + py >= 15, 0, 1), -1)  # diagonal px + py = 15: tri 0 (top-left rule)
    np.testing.assert_array_equal(fb["triangle_id"], want)
    assert st.fragments == inside.sum()
    np.testing.assert_array_equal(fb["draw_id"], np.where(inside, 7, -1))
    np.testing.assert_array_equal(fb["depth_linear"], np.where(inside, np.float32(3.0), np.inf))
    # window depth of z_eye = -3 between near 0.5 and far 10 (affine for glOrtho)
    zw = ((3.0 - 0.5) / 9.5)
    np.testing.assert_allclose(fb["depth_window"][inside], zw, rtol=1e-6)
    np.testing.assert_array_equal(fb["depth_window"][inside], fb.depth[inside])
    np.testing.assert_allclose(fb["depth_ndc"][inside], 2 * zw - 1, rtol=1e-6)
    n = fb["normal"]
    np.testing.assert_array_equal(n[want == 0], [[0, 0, 1]] * (want == 0).sum())  # ccw: towards camera
    np.testing.assert_array_equal(n[want == 1], [[0, 0, -1]] * (want == 1).sum())
    x_eye, y_eye = px + 0.5 - 8.0, 8.0 - (py + 0.5)
    np.testing.assert_allclose(fb["uv"][inside], np.stack([x_eye, y_eye], -1)[inside], atol=1e-5)
    # barycentrics of triangle 0 = (v0, v1, v2) = ((-6,-6), (6,-6), (6,6)): b2 = (y+6)/12, b0 = (6-x)/12
    b = fb["barycentric"][want == 0]
    np.testing.assert_allclose(b[:, 0], ((6 - x_eye) / 12)[want == 0], atol=1e-6)
    np.testing.assert_allclose(b[:, 2], ((y_eye + 6) / 12)[want == 0], atol=1e-6)
    np.testing.assert_allclose(b.sum(1), 1.0, atol=1e-6)
    # the untouched pixels keep their clear values
    assert np.all(fb["barycentric"][~inside] == 0) and np.all(fb["position"][~inside] == 0)


@pytest.mark.parametrize("tilt", [0.0, 0.5])
def test_depth_and_normal_of_a_plane_in_perspective(tilt):
    proj = scene.perspective(60.0, 1.0, 0.5, 10.0)
    fb = framebuffer().clear((0, 0, 0, 1))
    draw_all(fb, square(1.5, lambda x: -4.0 - tilt * x), FACES, proj)
    ids = fb["triangle_id"]
    drawn = ids >= 0
    assert drawn.sum() > 60
    # the ray through a pixel centre meets z_eye = -4 - tilt * x_eye at distance 4 / (1 - tilt x_ndc / P00)
    xn = (np.arange(N) + 0.5) * 2.0 / N - 1.0
    want = 4.0 / (1.0 - tilt * xn / proj[0, 0])
    got = fb["depth_linear"]
    np.testing.assert_allclose(got[drawn], np.broadcast_to(want, (N, N))[drawn], rtol=2e-6)
    assert np.all(np.isinf(got[~drawn]))
    n = np.array([tilt, 0.0, 1.0]) / np.hypot(tilt, 1.0)
    np.testing.assert_allclose(fb["normal"][ids == 0], np.broadcast_to(n, ((ids == 0).sum(), 3)), atol=1e-6)
    np.testing.assert_allclose(fb["normal"][ids == 1], np.broadcast_to(-n, ((ids == 1).sum(), 3)), atol=1e-6)


def test_barycentrics_rebuild_positions_also_after_clipping():
    rng = np.random.default_rng(5)
    W, H = 48, 40
    proj = scene.perspective(70.0, W / H, 0.5, 30.0)
    tris = rng.uniform([-3, -3, -12], [3, 3, -2], (40, 1, 3)) + rng.normal(0, 1.2, (40, 3, 3))
    tris[0] = [[-2.0, -1.0, 1.0], [2.5, -1.5, -6.0], [0.0, 2.5, -6.0]]  # a vertex behind the eye
    pos = tris.reshape(-1, 3)
    faces = np.arange(pos.shape[0]).reshape(-1, 3)
    fb = framebuffer(W, H).clear((0, 0, 0, 1))
    st = draw_all(fb, pos, faces, proj)
    assert st.clipped >= 1
    ids = fb["triangle_id"]
    drawn = ids >= 0
    assert np.count_nonzero(ids == 0) > 50  # the clipped triangle shows, with its own id
    assert drawn.sum() <= st.fragments  # fragments also counts overdraw
    b = fb["barycentric"][drawn].astype(np.float64)
    np.testing.assert_allclose(b.sum(1), 1.0, atol=2e-6)
    assert b.min() > -1e-5 and b.max() < 1 + 1e-5
    verts = pos[faces[ids[drawn]]]  # (k, 3 vertices, 3)
    rebuilt = np.einsum("kv,kvc->kc", b, verts)
    np.testing.assert_allclose(rebuilt, fb["position"][drawn], atol=2e-5 * np.abs(verts).max())
    # with the identity view, linear depth is -z of the surface point
    np.testing.assert_allclose(fb["depth_linear"][drawn], -fb["position"][drawn][:, 2], rtol=2e-6)
    np.testing.assert_array_equal(fb["depth_window"], np.where(drawn, fb.depth, 1.0))


def test_ids_are_deterministic_and_builtins_alone_skip_the_shader():
    rng = np.random.default_rng(7)
    W, H = 70, 50
    proj = scene.perspective(60.0, W / H, 0.5, 20.0)
    tris = rng.uniform([-4, -3, -12], [4, 3, -3], (300, 1, 3)) + rng.normal(0, 0.7, (300, 3, 3))
    pos = tris.reshape(-1, 3)
    faces = np.arange(pos.shape[0]).reshape(-1, 3)
    ref = framebuffer(W, H)
    draw_all(ref, pos, faces, proj)
    threads, tile = numba.get_num_threads(), binning.TILE_SIZE
    try:
        numba.set_num_threads(1)
        binning.TILE_SIZE = 16
        again = framebuffer(W, H)
        draw_all(again, pos, faces, proj)
    finally:
        numba.set_num_threads(threads)
        binning.TILE_SIZE = tile
    for name in ref.attachments:
        assert ref[name].tobytes() == again[name].tobytes(), name
    # ids alone: the same ids, from a kernel that never calls the fragment shader
    only = pr.Framebuffer(W, H, attachments=("triangle_id",))
    pr.draw(only, PROG, {"position": pos}, faces, {"mvp": proj}, outputs=("triangle_id",))
    np.testing.assert_array_equal(only["triangle_id"], ref["triangle_id"])
    assert np.all(only.color == 0)
    src = {k: v.path.read_text() for k, v in compiler._loaded.items()}
    # the kernels (of any test so far) writing one built-in target and no colour
    ids_only = [s for s in src.values() if "targets[0]" in s and "targets[1]" not in s and "vs_py" in s
                and "parent[ti]" in s and "color[py, px" not in s.split("def _pr_raster")[1]]
    assert ids_only and all("_pr_fs(" not in s.split("def _pr_raster")[1] for s in ids_only)


def test_plain_programs_compile_no_builtin_code():
    @pr.fragment
    def plain(v, u):
        return (1.0, 0.0, 0.0, 1.0)

    fb = pr.Framebuffer(8, 8)
    pr.draw(fb, pr.Program(vs, plain), {"position": square(0.5, lambda x: -1 + 0 * x)}, FACES,
            {"mvp": np.eye(4)})
    assert fb.color[4, 4].tolist() == [255, 0, 0, 255]
    var = [v for v in compiler._loaded.values() if "return (1.0, 0.0, 0.0, 1.0)" in v.path.read_text()][0]
    kernel = var.path.read_text().split("def _pr_raster")[1].split("):\n", 1)[1]  # its body
    for used in ("parent", "targets", "inv_proj", "pos_clip", "uvattr", "draw_id", "indices"):
        assert used not in kernel, used


def test_k_nearest_fragments():
    # three squares at depths 2, 3 and 4 drawn far to near; K = 2 keeps the two nearest
    proj = scene.orthographic(-4, 4, -4, 4, 0.5, 10.0)
    layers = [square(3.0, lambda x, d=d: -d + 0 * x) for d in (4.0, 2.0, 3.0)]
    pos = np.concatenate(layers)
    faces = np.concatenate([FACES + 4 * k for k in range(3)])  # ids 0,1 at 4; 2,3 at 2; 4,5 at 3
    fb = pr.Framebuffer(8, 8, k_nearest=2)
    pr.draw(fb, PROG, {"position": pos}, faces, {"mvp": proj}, outputs=("color", "knn"), projection=proj)
    inside = np.zeros((8, 8), bool)
    inside[1:7, 1:7] = True
    d = fb["knn_depth"]
    np.testing.assert_array_equal(d[inside], [[2.0, 3.0]] * inside.sum())
    assert np.all(np.isinf(d[~inside])) and np.all(fb["knn_id"][~inside] == -1)
    ids = fb["knn_id"][inside]
    assert set(ids[:, 0]) <= {2, 3} and set(ids[:, 1]) <= {4, 5}
    # the same pixel is in the same half of each square: ids differ by exactly 2
    np.testing.assert_array_equal(ids[:, 1] - ids[:, 0], 2)


def test_bad_outputs_are_refused_before_drawing():
    fb = framebuffer()
    attrs = {"position": square(1.0, lambda x: -2 + 0 * x)}
    u = {"mvp": np.eye(4)}
    with pytest.raises(ValueError, match="no attachment"):
        pr.draw(pr.Framebuffer(8, 8), PROG, attrs, FACES, u, outputs=("color", "triangle_id"))
    with pytest.raises(ValueError, match="no attachment"):  # the shader's own outputs need theirs
        pr.draw(pr.Framebuffer(8, 8), PROG, attrs, FACES, u)
    with pytest.raises(ValueError, match="neither"):
        pr.draw(fb, PROG, attrs, FACES, u, outputs=("colour",))
    with pytest.raises(ValueError, match="projection"):
        pr.draw(fb, PROG, attrs, FACES, u, outputs=("depth_linear",))
    with pytest.raises(ValueError, match="invertible"):
        pr.draw(fb, PROG, attrs, FACES, u, outputs=("normal",), projection=np.zeros((4, 4)))
    with pytest.raises(KeyError, match="uv"):
        pr.draw(fb, PROG, attrs, FACES, u, outputs=("uv",))
    with pytest.raises(ValueError, match="draw_id"):
        pr.draw(fb, PROG, attrs, FACES, u, outputs=("draw_id",), draw_id=2**31)
    with pytest.raises(ValueError, match="k_nearest"):
        pr.draw(fb, PROG, attrs, FACES, u, outputs=("knn",), projection=np.eye(4))
    with pytest.raises(ValueError, match="format"):
        pr.Framebuffer(8, 8, attachments={"triangle_id": "r32f"})
    with pytest.raises(ValueError, match="format"):
        pr.Framebuffer(8, 8, attachments={"extra": "rgb16"})
    with pytest.raises(ValueError, match="samples"):
        pr.Framebuffer(8, 8, samples=2)
    with pytest.raises(ValueError, match="distinct"):
        pr.fragment(outputs=("a", "a"))
    assert np.all(fb["triangle_id"] == -1) and np.all(fb.color == 0)


def test_integer_targets_need_integer_outputs():
    @pr.fragment(outputs=("color", "label"))
    def labels(v, u):
        return (1.0, 1.0, 1.0, 1.0), v[0][0] * 3.0  # a float, not an id

    fb = pr.Framebuffer(8, 8, attachments={"label": "r32i"})
    with pytest.raises(pr.ShaderError, match="r32i"):
        pr.draw(fb, pr.Program(vs, labels), {"position": square(1.0, lambda x: -2 + 0 * x)}, FACES,
                {"mvp": np.eye(4)})
    assert np.all(fb["label"] == -1)


def test_readme_outputs_example_runs(tmp_path):
    readme = Path(__file__).resolve().parents[1] / "README.md"
    block = [b for b in re.findall(r"```python\n(.*?)```", readme.read_text(), re.S) if "triangle_id" in b][0]
    (tmp_path / "example.py").write_text(block)
    out = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    tid, depth = out.stdout.split()
    assert int(tid) >= 0 and abs(float(depth) - 2.0) < 0.05  # the sphere's front, 2 units away
    assert (tmp_path / "ids.png").is_file()


def test_a_discarding_shader_returns_one_number_as_a_1_tuple():
    @pr.fragment(outputs=("value",))
    def maybe(v, u):
        if v[0][0] < 0.0:
            return None
        return v[0][0]

    fb = pr.Framebuffer(8, 8, attachments={"value": "r32f"})
    with pytest.raises(pr.ShaderError, match="1-tuple"):
        pr.draw(fb, pr.Program(vs, maybe), {"position": square(1.0, lambda x: -2 + 0 * x)}, FACES,
                {"mvp": np.eye(4)})


@pr.fragment
def fs_cut(v, u):
    if v[0][0] > 2.0:  # discards the right column of the squares
        return None
    return (1.0, 1.0, 1.0, 1.0)


def test_k_nearest_sees_no_discarded_fragment():
    proj = scene.orthographic(-4, 4, -4, 4, 0.5, 10.0)
    pos = np.concatenate([square(3.0, lambda x, d=d: -d + 0 * x) for d in (4.0, 2.0, 3.0)])
    faces = np.concatenate([FACES + 4 * k for k in range(3)])
    fb = pr.Framebuffer(8, 8, k_nearest=4)
    pr.draw(fb, pr.Program(vs, fs_cut), {"position": pos}, faces, {"mvp": proj}, outputs=("knn",),
            projection=proj)
    d = fb["knn_depth"]
    np.testing.assert_array_equal(d[1:7, 1:6], np.broadcast_to([2.0, 3.0, 4.0, np.inf], (6, 5, 4)))
    assert np.all(np.isinf(d[:, 6:])) and np.all(fb["knn_id"][:, 6:] == -1)  # x_eye > 2: discarded
