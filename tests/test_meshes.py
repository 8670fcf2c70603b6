"""Python-side helpers of the shading sets: normals, un-indexing, procedural meshes, light packing.

Plain numpy, nothing compiled: well under a second.
"""
from __future__ import annotations

import numpy as np
import pytest

from pyraster import lighting, meshes, scene
from pyraster.shaders import depth


def _angle_deg(a, b) -> np.ndarray:
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, -1)))


def _welded(m: scene.Mesh) -> tuple[np.ndarray, np.ndarray]:
    """The mesh with coincident vertices merged (seams, the cube's split corners)."""
    key, inv = np.unique(np.round(m.positions, 9), axis=0, return_inverse=True)
    return key, inv.reshape(-1)[m.faces]


# ----------------------------------------------------------------------------------------------
# Face and vertex normals

def test_face_normals_point_out_of_ccw_triangles():
    p = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0], [5, 5, 5]])
    f = np.array([[0, 1, 2], [0, 2, 1], [0, 0, 1]])
    np.testing.assert_array_equal(meshes.face_normals(p, f), [[0, 0, 1], [0, 0, -1], [0, 0, 0]])
    np.testing.assert_array_equal(meshes.face_normals(p, f, normalize=False)[0], [0, 0, 6])  # 2 * area
    with pytest.raises(ValueError, match="outside"):
        meshes.face_normals(p, [[0, 1, 4]])


@pytest.mark.parametrize("weighting", meshes.WEIGHTINGS)
def test_averaged_normals_of_an_icosphere_are_the_analytic_ones(weighting):
    v, f = scene.icosphere(3)
    n = meshes.vertex_normals(v, f, weighting)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    # Measured: 0.26 (uniform), 0.50 (area), 0.26 (angle) degrees at most.
    assert _angle_deg(n, v).max() < 0.6


def test_cube_corners_only_angle_weighting_is_independent_of_the_triangulation():
    """Each face of the cube is split by one diagonal, so a corner lies in two triangles of some
    faces and one of others: the uniform and area averages lean towards the faces counted twice
    (all triangles have the same area, so both give the same), the angle-weighted one is exact."""
    v, f = _welded(scene.cube())
    assert len(v) == 8 and len(f) == 12
    diagonal = v / np.linalg.norm(v, axis=1, keepdims=True)
    err = {w: _angle_deg(meshes.vertex_normals(v, f, w), diagonal) for w in meshes.WEIGHTINGS}
    assert err["angle"].max() < 1e-12
    # Face counts (2, 1, 1): atan(sqrt(2)/4) = 19.47 degrees; (2, 2, 1): 15.79 degrees.
    for w in ("uniform", "area"):
        np.testing.assert_allclose(np.sort(err[w]), [15.7932] * 4 + [19.4712] * 4, atol=1e-4)


def test_weightings_differ_as_documented_on_a_big_and_a_small_triangle():
    # At the origin: a big triangle (area 50, normal +z, 90-degree corner) and a small one
    # (area 0.5, normal +y, 45-degree corner).
    p = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 1], [1, 0, 1]])
    f = np.array([[0, 1, 2], [0, 3, 4]])
    got = {w: meshes.vertex_normals(p, f, w)[0] for w in meshes.WEIGHTINGS}
    np.testing.assert_allclose(got["uniform"], np.array([0, 1, 1]) / np.sqrt(2))  # each counts once
    np.testing.assert_allclose(got["area"], np.array([0, 1, 100]) / np.sqrt(10001))  # by area
    np.testing.assert_allclose(got["angle"], np.array([0, 1, 2]) / np.sqrt(5))  # 45 vs 90 degrees
    with pytest.raises(ValueError, match="weighting"):
        meshes.vertex_normals(p, f, "mean")


def test_unused_vertices_and_degenerate_triangles_give_zero_not_nan():
    p = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [9, 9, 9]])
    n = meshes.vertex_normals(p, [[0, 1, 2]])
    assert np.isfinite(n).all() and not n.any()


def test_flat_attributes_unindex_with_face_normal_centroid_and_mean_colour():
    p = np.array([[0.0, 0, 0], [3, 0, 0], [0, 3, 0], [0, 0, 3]])
    f = np.array([[0, 1, 2], [0, 3, 1]])
    colors = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    a = meshes.flat_attributes(p, f, colors)
    np.testing.assert_array_equal(a["position"], p[f.reshape(-1)])
    np.testing.assert_array_equal(a["normal"], [[0, 0, 1]] * 3 + [[0, 1, 0]] * 3)
    np.testing.assert_allclose(a["centroid"], [[1, 1, 0]] * 3 + [[1, 0, 1]] * 3)
    np.testing.assert_allclose(a["color"][:3], [[1 / 3] * 3] * 3)
    np.testing.assert_allclose(a["color"][3:], [[2 / 3, 2 / 3, 1 / 3]] * 3)
    np.testing.assert_array_equal(meshes.unindex(f, uv=np.arange(4.0))["uv"], [0, 1, 2, 0, 3, 1])


# ----------------------------------------------------------------------------------------------
# Procedural meshes

MESHES = {
    "uv_sphere": lambda: scene.uv_sphere(24, 12, radius=1.5),
    "torus": lambda: scene.torus(1.0, 0.3, 32, 16),
    "plane": lambda: scene.plane(3.0, subdivisions=4),
    "cube": lambda: scene.cube(2.0),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_procedural_meshes_are_consistent(name):
    m = MESHES[name]()
    p, n, uv, f = m  # unpacks as a 4-tuple
    assert p.shape == n.shape and p.shape[1] == 3 and uv.shape == (len(p), 2) and f.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
    assert uv.min() >= 0.0 and uv.max() <= 1.0
    fn = meshes.face_normals(p, f)
    assert np.linalg.norm(fn, axis=1).min() > 0.99  # no degenerate triangles (poles included)
    assert (np.sum(fn * n[f].mean(1), -1) > 0.8).all()  # CCW seen from outside, as the normals
    if name != "plane":  # closed: after welding the seams every edge has exactly two triangles
        wp, wf = _welded(m)
        edges = np.sort(np.concatenate([wf[:, [0, 1]], wf[:, [1, 2]], wf[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert (counts == 2).all()
        chi = len(wp) - len(edges) // 2 + len(wf)  # Euler characteristic
        assert chi == (0 if name == "torus" else 2)


def test_procedural_mesh_geometry():
    s = scene.uv_sphere(24, 12, radius=1.5)
    np.testing.assert_allclose(s.positions, 1.5 * s.normals, atol=1e-15)
    assert len(s.faces) == 2 * 24 * 11
    np.testing.assert_allclose(s.positions[s.uvs[:, 1] == 1.0], [[0, 1.5, 0]] * 25)  # v = 1: north
    t = scene.torus(1.0, 0.3, 32, 16)
    ring = t.positions - 0.3 * t.normals  # back to the tube's centre circle
    np.testing.assert_allclose(np.linalg.norm(ring[:, [0, 2]], axis=1), 1.0)
    np.testing.assert_allclose(ring[:, 1], 0.0, atol=1e-15)
    pl = scene.plane(3.0, subdivisions=4)
    assert (pl.normals == [0, 1, 0]).all() and (pl.positions[:, 1] == 0).all()
    assert np.abs(pl.positions).max() == 1.5 and len(pl.faces) == 32
    corner = pl.positions[np.argmin(pl.uvs.sum(1))]  # uv (0, 0) at x = -1.5, z = +1.5
    np.testing.assert_array_equal(corner, [-1.5, 0, 1.5])
    c = scene.cube(2.0)
    assert len(c.positions) == 24 and len(c.faces) == 12 and np.abs(c.positions).max() == 1.0
    # uv (1, 0) - uv (0, 0) and uv (0, 1) - uv (0, 0) span each face, right-handed about its normal.
    for k in range(6):
        q = c.positions[4 * k:4 * k + 4]
        np.testing.assert_allclose(np.cross(q[1] - q[0], q[2] - q[0]) / 4.0, c.normals[4 * k])


# ----------------------------------------------------------------------------------------------
# Lights, materials, uniforms

def test_lights_pack_into_eye_space_rows():
    lights = [lighting.directional((0, 0, 2), (1, 0.5, 0.25)), lighting.point((1, 2, 3))]
    pos, col, n = lighting.pack_lights(lights)
    assert n == 2 and pos.shape == (4, 4) and col.shape == (4, 3)
    np.testing.assert_array_equal(pos[:2], [[0, 0, 1, 0], [1, 2, 3, 1]])
    np.testing.assert_array_equal(col[:2], [[1, 0.5, 0.25], [1, 1, 1]])
    assert not pos[2:].any() and not col[2:].any()
    view = scene.look_at((0, 0, 5), (0, 0, 0))
    wpos, _, _ = lighting.pack_lights(lights, view)  # world space in, eye space out
    np.testing.assert_allclose(wpos[:2], [[0, 0, 1, 0], [1, 2, -2, 1]])
    with pytest.raises(ValueError, match="at most 4"):
        lighting.pack_lights([lighting.point((0, 0, 0))] * 5)
    with pytest.raises(ValueError):
        lighting.directional((0, 0, 0))


def test_uniforms_have_fixed_types_and_options():
    m = np.diag([2.0, 1.0, 0.5, 1.0])
    view = scene.look_at((0, 1, 4), (0, 0, 0))
    proj = scene.perspective(50, 1.5, 0.1, 20)
    u = lighting.uniforms(m, view, proj, [(np.array([0, 1, 0, 0]), (1, 1, 1))],
                          lighting.Material(shininess=10, alpha=0.5), specular="phong", viewer="infinite")
    np.testing.assert_allclose(u["mvp"], proj @ view @ m)
    np.testing.assert_allclose(u["normal_matrix"] @ (view @ m)[:3, :3].T, np.eye(3), atol=1e-12)
    assert u["specular_model"] == lighting.PHONG and u["local_viewer"] == 0 and u["num_lights"] == 1
    assert type(u["material"][3]) is float and u["material"][3] == 10.0 and u["alpha"] == 0.5
    with pytest.raises(ValueError, match="specular"):
        lighting.uniforms(m, view, proj, specular="gouraud")


def test_near_far_from_projection_matrices():
    assert depth.near_far(scene.perspective(45, 1, 0.25, 40)) == pytest.approx((0.25, 40))
    assert depth.near_far(scene.orthographic(-1, 1, -1, 1, 2, 9)) == pytest.approx((2, 9))
    with pytest.raises(ValueError):
        depth.near_far(np.eye(4) * 2)


def test_edges_are_each_shared_edge_once():
    from pyraster import meshes, scene

    v, f = scene.icosphere(2)
    e = meshes.edges(f)
    # a closed triangle mesh: 3 edges per face, each shared by two faces; Euler: V - E + F = 2
    assert len(e) == 3 * len(f) // 2 and len(v) - len(e) + len(f) == 2
    assert (e[:, 0] < e[:, 1]).all() and len(np.unique(e, axis=0)) == len(e)
    assert meshes.edges(f, boundary=True).shape == (0, 2)
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(meshes.edges(quad), [[0, 1], [0, 2], [0, 3], [1, 2], [2, 3]])
    np.testing.assert_array_equal(meshes.edges(quad, boundary=True), [[0, 1], [0, 3], [1, 2], [2, 3]])
    with pytest.raises(ValueError, match="faces must be"):
        meshes.edges(np.zeros((3, 2), int))
