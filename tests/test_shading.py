"""The shading sets (flat, Gouraud, Phong, normals, depth) against float64 references and llvmpipe.

References are computed here, independently of the shaders: each pixel centre's eye ray is cast
against the mesh in numpy (Moller-Trumbore), and the hit's barycentric coordinates give the
inputs the pipeline should have interpolated there (perspective-correct interpolation is
barycentric interpolation on the triangle in eye space); the lighting formula is then evaluated in
float64 on those. Renders go to rgba32f framebuffers, so the comparison is not hidden by 8-bit
rounding, and one framebuffer format keeps the compiled variants to one per program (six in all,
~4 s each on a cold cache).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import require_shared_mesh

import pyraster as pr
from pyraster import lighting, meshes, scene
from pyraster.shaders import depth, flat, gouraud, normals, phong

W = H = 128
VIEW = scene.look_at((0.0, 0.6, 3.2), (0.0, 0.0, 0.0))
PROJ = scene.perspective(40.0, W / H, 0.5, 10.0)


def _rot(axis, deg) -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    a /= np.linalg.norm(a)
    t = np.radians(deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * (k @ k)
    return m


MODEL = _rot((0.3, 1.0, 0.2), 35.0)
MODEL[:3, 3] = (0.1, -0.05, 0.0)
LIGHTS = [lighting.directional((0.4, 0.6, 1.0), (0.8, 0.8, 0.75)),
          lighting.point((1.3, 0.9, -1.6), (1.0, 0.6, 0.4)),  # eye space: near the sphere's front
          lighting.directional((-1.0, -0.2, 0.3), (0.2, 0.3, 0.6))]
MATERIAL = lighting.Material(color=(0.7, 0.5, 0.3), ka=0.15, kd=0.6, ks=0.5, shininess=24.0, alpha=0.75)
SPHERE_V, SPHERE_F = scene.icosphere(2)  # 320 triangles, vertex normals = positions
# float64 where a test holds a lighting model to 1e-6 against its float64 reference through
# fall-offs as steep as a spot light's cone (the float32 tier's interpolation: 1.4e-6 there)
PHONG64 = phong.program.with_precision("float64")


def _fb() -> pr.Framebuffer:
    return pr.Framebuffer(W, H, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))


def _uniforms(model=MODEL, lights=LIGHTS, material=MATERIAL, **options) -> dict:
    u = lighting.uniforms(model, VIEW, PROJ, lights, material, **options)
    u["light_position"][len(lights):] = 1e3  # rows past num_lights must be ignored
    u["light_color"][len(lights):] = 1e3
    lt = u["lighting"]  # the struct uniform the sets read: the same poison past num_lights
    bad = lighting.Light((1e3,) * 4, (1e3,) * 3)
    u["lighting"] = dataclasses.replace(lt, lights=lt.lights[:len(lights)]
                                        + (bad,) * (lighting.MAX_LIGHTS - len(lights)))
    return u


# ----------------------------------------------------------------------------------------------
# The float64 reference

def _eye_rays(proj, width, height) -> np.ndarray:
    """Eye-space direction through each pixel centre, (H, W, 3); the eye is at the origin."""
    xs = 2.0 * (np.arange(width) + 0.5) / width - 1.0
    ys = 1.0 - 2.0 * (np.arange(height) + 0.5) / height
    x, y = np.meshgrid(xs, ys)
    ndc = np.stack([x, y, -np.ones_like(x), np.ones_like(x)], -1)
    e = ndc @ np.linalg.inv(proj).T
    return e[..., :3] / e[..., 3:]


def raycast(pos_eye, faces, proj=PROJ, width=W, height=H):
    """Nearest hit of every pixel centre's ray: (triangle (H, W), -1 for none; barycentrics (H, W, 3))."""
    d = _eye_rays(proj, width, height).reshape(-1, 3)
    best_t = np.full(len(d), np.inf)
    tri = np.full(len(d), -1)
    bary = np.zeros((len(d), 3))
    f = np.asarray(faces)
    for lo in range(0, len(f), 64):
        v0, v1, v2 = (pos_eye[f[lo:lo + 64, k]] for k in range(3))
        e1, e2 = v1 - v0, v2 - v0
        pv = np.cross(d[:, None, :], e2[None])  # (P, T, 3)
        det = np.einsum("ptk,tk->pt", pv, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            tv = -v0  # ray origin (0, 0, 0) minus v0
            u = np.einsum("ptk,tk->pt", pv, tv) * inv
            qv = np.cross(tv, e1)  # (T, 3)
            v = np.einsum("pk,tk->pt", d, qv) * inv
            t = np.einsum("tk,tk->t", e2, qv)[None, :] * inv
        ok = (np.abs(det) > 1e-300) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        t = np.where(ok, t, np.inf)
        j = np.argmin(t, axis=1)
        tj = t[np.arange(len(d)), j]
        better = tj < best_t
        best_t[better] = tj[better]
        tri[better] = lo + j[better]
        uj, vj = u[np.arange(len(d)), j], v[np.arange(len(d)), j]
        bary[better] = np.stack([1 - uj - vj, uj, vj], -1)[better]
    return tri.reshape(height, width), bary.reshape(height, width, 3)


def interp(values, faces, tri, bary) -> np.ndarray:
    """Per-vertex ``values`` interpolated at the hits: (k, c) for the k pixels with a hit."""
    hit = tri >= 0
    f = np.asarray(faces)[tri[hit]]
    return np.einsum("pk,pkc->pc", bary[hit], np.asarray(values)[f])


def _unit(x) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def ref_shade(p, n, base, u) -> np.ndarray:
    """The lighting model in float64 numpy: (k, 3) colours at points p with unit normals n."""
    ka, kd, ks, shininess = u["material"]
    base = np.broadcast_to(np.asarray(base, dtype=np.float64), p.shape)
    v = _unit(-p) if u["local_viewer"] else np.broadcast_to([0.0, 0.0, 1.0], p.shape)
    c = ka * base
    for i in range(u["num_lights"]):
        lp, lc = u["light_position"][i], u["light_color"][i]
        l = np.broadcast_to(_unit(lp[:3]), p.shape) if lp[3] == 0 else _unit(lp[:3] / lp[3] - p)
        ndl = np.sum(n * l, -1, keepdims=True)
        light = u["lighting"].lights[i]  # a spot's cone (KHR_lights_punctual's fall-off)
        cos_outer, cos_inner = light.spot_cone
        t = np.clip((-(l @ np.asarray(light.spot_direction)) - cos_outer) / max(cos_inner - cos_outer, 1e-3),
                    0.0, 1.0)
        lc = lc * (t * t)[..., None]
        if u["specular_model"] == lighting.BLINN:
            s = np.sum(n * _unit(l + v), -1, keepdims=True)
        else:
            s = np.sum((2 * ndl * n - l) * v, -1, keepdims=True)  # reflect(-l, n) . v
        term = (kd * ndl * base + ks * np.maximum(s, 0.0) ** shininess) * lc
        c = c + np.where(ndl > 0, term, 0.0)
    return np.clip(c, 0.0, 1.0)


def _eye(pos, model=MODEL) -> np.ndarray:
    mv = VIEW @ model
    return pos @ mv[:3, :3].T + mv[:3, 3]


def _interior(tri, bary, margin=1e-3) -> np.ndarray:
    """Hit pixels away from every edge: there, the pipeline's triangle is surely the ray's.
    (Coverage uses vertices snapped to 1/256 pixel; at pixels within that of an edge the
    neighbouring triangle may own the centre and extrapolate its own plane to it.)"""
    return (tri >= 0) & (bary.min(-1) > margin)


def _compare(img, ref, tri, mask):
    """Max |rendered - reference| over ``mask`` (pixels with a hit); covered pixels must match hits."""
    covered = img[..., 3] > 0
    hit = tri >= 0
    assert (covered != hit).sum() <= 0.01 * hit.sum(), "coverage differs from the ray cast"
    full = np.zeros((H, W, 3))
    full[hit] = ref
    sel = mask & covered
    return np.abs(img[..., :3][sel] - full[sel]).max(), sel.sum()


# ----------------------------------------------------------------------------------------------
# Per-pixel references

@pytest.mark.parametrize("options", [{}, {"specular": "phong"}, {"viewer": "infinite"},
                                     {"specular": "phong", "viewer": "infinite"}])
def test_phong_matches_float64_reference_per_pixel(options):
    u = _uniforms(**options)
    fb = _fb()
    pr.draw(fb, phong.program, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull="back")
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    n_eye = SPHERE_V @ u["normal_matrix"].T
    ref = ref_shade(interp(p_eye, SPHERE_F, tri, bary), _unit(interp(n_eye, SPHERE_F, tri, bary)),
                    MATERIAL.color, u)
    err, n = _compare(fb.color, ref, tri, _interior(tri, bary))
    assert n > 0.3 * W * H and err < 1e-6, err  # float32 storage: 3e-8 measured
    # Every pixel, edges included (a neighbour may own a centre within 1/256 px of its edge and
    # extrapolate its plane there; smooth inputs hardly change across the edge).
    err_all, _ = _compare(fb.color, ref, tri, tri >= 0)
    assert err_all < 1e-4, err_all
    assert np.all(fb.color[..., 3][tri >= 0] == np.float32(MATERIAL.alpha))
    if not options:  # the highlight of the point light is there and strong
        assert fb.color[..., 0].max() > 0.95


def test_spot_light_cone_per_pixel():
    """A spot light (``lighting.spot``) in front of the sphere: the Phong set against the
    reference with KHR_lights_punctual's fall-off, which cuts the light off on most of the sphere
    (unlike the same light as a point light) and fades it in between the cones."""
    centre = _eye(np.zeros((1, 3)))[0]
    at = centre + np.array([0.6, 0.5, 1.6])
    spot = lighting.spot(at, centre - at, (1.0, 0.9, 0.8), inner_angle=0.2, outer_angle=0.45)
    fill = lighting.directional((-1.0, -0.2, 0.3), (0.2, 0.3, 0.6))
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    images = {}
    for name, lights in (("spot", [spot, fill]), ("point", [lighting.point(at, spot.color), fill]),
                         ("fill", [fill])):
        u = _uniforms(lights=lights)
        fb = _fb()
        pr.draw(fb, PHONG64, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull="back")
        n_eye = SPHERE_V @ u["normal_matrix"].T
        ref = ref_shade(interp(p_eye, SPHERE_F, tri, bary), _unit(interp(n_eye, SPHERE_F, tri, bary)),
                        MATERIAL.color, u)
        err, n = _compare(fb.color, ref, tri, _interior(tri, bary))
        assert n > 0.3 * W * H and err < 1e-6, (name, err)
        images[name] = fb.color[..., :3]
    # where the point light adds light: the cone leaves much of it dark, and inside the inner
    # cone the spot gives exactly the point light's colour
    lit = (tri >= 0) & ((images["point"] - images["fill"]).max(-1) > 0.05)
    darker = (images["point"] - images["spot"]).max(-1)[lit]
    assert lit.sum() > 500
    assert (darker > 0.05).mean() > 0.3
    assert (np.abs(darker) < 1e-7).mean() > 0.05
    with pytest.raises(ValueError, match="spot angles"):
        lighting.spot(at, (0.0, 0.0, -1.0), inner_angle=0.5, outer_angle=0.4)
    with pytest.raises(ValueError, match="direction"):
        lighting.spot(at, (0.0, 0.0, 0.0))


def test_gouraud_matches_float64_reference_per_pixel():
    u = _uniforms()
    fb = _fb()
    pr.draw(fb, gouraud.program, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull="back")
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    c_vertex = ref_shade(p_eye, _unit(SPHERE_V @ u["normal_matrix"].T), MATERIAL.color, u)
    ref = interp(c_vertex, SPHERE_F, tri, bary)  # colours interpolated perspective-correctly
    err, n = _compare(fb.color, ref, tri, _interior(tri, bary))
    assert n > 0.3 * W * H and err < 1e-6, err


def test_flat_gives_one_colour_per_triangle_from_its_face_normal_at_its_centroid():
    u = _uniforms()
    fb = _fb()
    stats = pr.draw(fb, flat.program_faces, flat.attributes(SPHERE_V, SPHERE_F), None, u, cull="back")
    assert stats.triangles == len(SPHERE_F)
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    inner = _interior(tri, bary, 2e-3) & (fb.color[..., 3] > 0)
    fn = meshes.face_normals(p_eye, SPHERE_F)  # the triangle's real normal, in eye space
    ref_tri = ref_shade(p_eye[SPHERE_F].mean(1), fn, MATERIAL.color, u)  # at each centroid
    img = fb.color
    seen = np.unique(tri[inner])
    assert len(seen) > 100
    for t in seen:
        pix = img[inner & (tri == t)]
        assert len(np.unique(pix, axis=0)) == 1, f"triangle {t}: {len(np.unique(pix, axis=0))} colours"
    err = np.abs(img[inner][:, :3] - ref_tri[tri[inner]]).max()
    assert err < 1e-6, err
    # Whole image, edges included: no more colours than triangles drawn.
    covered = img[..., 3] > 0
    assert len(np.unique(img[covered], axis=0)) <= stats.drawn
    # The point light near the front makes where it is evaluated matter: at a vertex instead of
    # the centroid the colours would differ far beyond the tolerance.
    at_vertex = ref_shade(p_eye[SPHERE_F[:, 0]], fn, MATERIAL.color, u)
    assert np.abs(img[inner][:, :3] - at_vertex[tri[inner]]).max() > 1e-2


def test_flat_on_an_indexed_mesh_gives_each_triangle_its_provoking_vertex_colour():
    """``flat.program``: pr.flat on the indexed mesh, GL's flat shading: every pixel of triangle t
    has the colour lit at its last vertex ``faces[t, 2]`` with that vertex's normal."""
    u = _uniforms()
    fb = _fb()
    stats = pr.draw(fb, flat.program, {"position": SPHERE_V, "normal": SPHERE_V}, SPHERE_F, u, cull="back")
    assert stats.triangles == len(SPHERE_F)
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    inner = _interior(tri, bary, 2e-3) & (fb.color[..., 3] > 0)
    c_vertex = ref_shade(p_eye, _unit(SPHERE_V @ u["normal_matrix"].T), MATERIAL.color, u)
    img = fb.color
    seen = np.unique(tri[inner])
    assert len(seen) > 100
    for t in seen:
        pix = img[inner & (tri == t)]
        assert len(np.unique(pix, axis=0)) == 1, f"triangle {t}: {len(np.unique(pix, axis=0))} colours"
    err = np.abs(img[inner][:, :3] - c_vertex[SPHERE_F[tri[inner], 2]]).max()
    assert err < 1e-6, err
    covered = img[..., 3] > 0
    assert len(np.unique(img[covered], axis=0)) <= stats.drawn  # edges included
    # the provoking vertex matters: the first vertex's colour is far off
    assert np.abs(img[inner][:, :3] - c_vertex[SPHERE_F[tri[inner], 0]]).max() > 1e-2


def test_per_vertex_base_colour_is_interpolated_and_lit_per_fragment():
    u = _uniforms()
    colors = 0.5 + 0.5 * np.stack([SPHERE_V[:, 0], SPHERE_V[:, 1] ** 2, -SPHERE_V[:, 2]], 1)
    fb = _fb()
    pr.draw(fb, phong.program_vertex_color, {"position": SPHERE_V, "normal": SPHERE_V, "color": colors},
            SPHERE_F, u, cull="back")
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    n_eye = SPHERE_V @ u["normal_matrix"].T
    ref = ref_shade(interp(p_eye, SPHERE_F, tri, bary), _unit(interp(n_eye, SPHERE_F, tri, bary)),
                    interp(colors, SPHERE_F, tri, bary), u)
    err, n = _compare(fb.color, ref, tri, _interior(tri, bary))
    assert n > 0.3 * W * H and err < 1e-6, err


def test_depth_shader_shows_linear_eye_depth():
    u = depth.uniforms(MODEL, VIEW, PROJ, near=2.0, far=4.0)
    assert depth.near_far(PROJ) == pytest.approx((0.5, 10.0))
    fb = _fb()
    pr.draw(fb, depth.program, {"position": SPHERE_V}, SPHERE_F, u, cull="back")
    p_eye = _eye(SPHERE_V)
    tri, bary = raycast(p_eye, SPHERE_F)
    d = -interp(p_eye, SPHERE_F, tri, bary)[:, 2]
    g = np.clip((d - 2.0) / 2.0, 0.0, 1.0)
    err, _ = _compare(fb.color, np.repeat(g[:, None], 3, 1), tri, tri >= 0)
    assert err < 1e-6, err


# ----------------------------------------------------------------------------------------------
# Shaders are plain Python too (nothing compiled here)

class _Record:
    def __init__(self, **kw):
        conv = pr.as_uniforms(kw)  # what the shaders see: vectors, matrices, structs
        self.__dict__.update(conv._asdict())


def test_lighting_function_called_from_python_is_the_reference_formula():
    from pyraster.shaders.blinn_phong import shade, shade_packed

    rng = np.random.default_rng(3)
    p = rng.uniform(-1, 1, (200, 3)) + [0.0, 0.0, -3.0]
    n = _unit(rng.normal(size=(200, 3)))
    base = rng.uniform(0, 1, (200, 3))
    for options in ({}, {"specular": "phong"}, {"viewer": "infinite"}):
        u = _uniforms(**options)
        su = _Record(**u)
        got = np.array([shade(pr.vec3(*p[i]), pr.vec3(*n[i]), pr.vec3(*base[i]), su.lighting)
                        for i in range(len(p))])
        np.testing.assert_allclose(got, ref_shade(p, n, base, u), rtol=0, atol=1e-12)
        # the deprecated form, on the separate uniforms, gives the same
        old = np.array([shade_packed(tuple(p[i]), tuple(n[i]), tuple(base[i]), su.light_position,
                                     su.light_color, su.num_lights, su.material, su.specular_model,
                                     su.local_viewer) for i in range(len(p))])
        np.testing.assert_array_equal(old, got)


@pytest.mark.parametrize("module", [flat, gouraud, phong])
def test_vertex_colour_variants_equal_the_uniform_colour_ones(module):
    u = _Record(**_uniforms())
    a = _Record(position=(0.3, 0.2, 0.9), normal=(0.2, 0.1, 1.0), centroid=(0.25, 0.3, 0.8),
                color=MATERIAL.color)
    assert module.vs_vertex_color(a, u) == module.vs(a, u)
    pos, var = module.vs(a, u)
    np.testing.assert_allclose(pos, MODEL_MVP @ np.append(a.position, 1.0))
    assert len(module.fs(var, u)) == 4 and module.fs(var, u)[3] == MATERIAL.alpha


MODEL_MVP = PROJ @ VIEW @ MODEL


# ----------------------------------------------------------------------------------------------
# What the three sets are for

def test_gouraud_misses_a_highlight_inside_a_triangle_that_phong_catches():
    """A floor of two triangles, a point light just above the middle of one of them: the highlight
    is far from every vertex, so Gouraud (lighting at the vertices) never sees it."""
    floor = scene.plane(4.0, subdivisions=1)
    view = scene.look_at((0.0, 3.0, 0.0), (0.0, 0.0, 0.0), up=(0.0, 0.0, -1.0))  # straight down
    proj = scene.perspective(60.0, 1.0, 0.5, 10.0)
    p = np.array([0.8, 0.0, 0.6])  # inside triangle (a, b, e) of the cell's two: x > -z
    light = lighting.point((view @ np.append(p + [0.0, 0.3, 0.0], 1.0))[:3])
    mat = lighting.Material(color=(1.0, 1.0, 1.0), ka=0.0, kd=0.1, ks=1.0, shininess=80.0)
    u = lighting.uniforms(np.eye(4), view, proj, [light], mat)
    attrs = {"position": floor.positions, "normal": floor.normals}
    imgs = {}
    for name, prog in (("phong", phong.program), ("gouraud", gouraud.program)):
        fb = pr.Framebuffer(W, H, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
        pr.draw(fb, prog, attrs, floor.faces, u, cull="back")
        imgs[name] = fb.color[..., :3].max(-1)
    # The region: 10 px around where p projects.
    c = proj @ view @ np.append(p, 1.0)
    x, y = (c[0] / c[3] + 1) * W / 2, (1 - c[1] / c[3]) * H / 2
    region = (slice(int(y) - 10, int(y) + 10), slice(int(x) - 10, int(x) + 10))
    bright_phong, bright_gouraud = imgs["phong"][region].max(), imgs["gouraud"][region].max()
    assert bright_phong > 0.95 and bright_gouraud < 0.2, (bright_phong, bright_gouraud)
    # Phong's brightest pixel is the highlight's: under the light (local viewer above it too).
    py, px = np.unravel_index(np.argmax(imgs["phong"]), imgs["phong"].shape)
    assert abs(px + 0.5 - x) < 6 and abs(py + 0.5 - y) < 6


def _angle_deg(a, b) -> np.ndarray:
    """Angle between rows, well conditioned near 0 (atan2 of |a x b| and a . b)."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, -1)))


def test_normals_need_the_inverse_transpose_under_non_uniform_scale():
    """An ellipsoid (a sphere scaled 2.2 x 0.6 x 1, then rotated): normals transformed by the
    inverse transpose stay perpendicular to the surface; by the plain model-view they do not.

    The sphere's vertex normals are its vertex positions, so the interpolated normal at a pixel is
    the interpolated position q and, mapped by the inverse transpose, exactly the gradient of the
    ellipsoid's implicit function at the surface point: the analytic normal, with no faceting error.
    """
    model = _rot((0.2, 0.3, 1.0), 30.0) @ np.diag([2.2, 0.6, 1.0, 1.0])
    model[:3, 3] = (0.0, 0.0, -1.0)
    attrs = {"position": SPHERE_V, "normal": SPHERE_V}
    p_eye = _eye(SPHERE_V, model)
    tri, bary = raycast(p_eye, SPHERE_F)
    hit = tri >= 0
    mv = VIEW @ model
    # The true ellipsoid's normal at each hit: the gradient of |A^-1 (x - t)|^2, A = mv's 3x3.
    q = interp(p_eye, SPHERE_F, tri, bary) - mv[:3, 3]
    a_inv = np.linalg.inv(mv[:3, :3])
    true_n = _unit(q @ (a_inv.T @ a_inv).T)
    inner = _interior(tri, bary)[hit]
    errors = {}
    for name, nm in (("inverse transpose", scene.normal_matrix(mv)), ("model-view", mv[:3, :3])):
        fb = _fb()
        pr.draw(fb, normals.program, attrs, SPHERE_F, {"mvp": PROJ @ mv, "normal_matrix": nm}, cull="back")
        assert (fb.color[..., 3] > 0).sum() == hit.sum()
        got = fb.color[..., :3][hit].astype(np.float64) * 2.0 - 1.0  # the colour back to a normal
        expect = interp(SPHERE_V @ nm.T, SPHERE_F, tri, bary)  # what this matrix should give
        own = _angle_deg(got, expect)  # the normals shader itself is exact (but at edges, see _interior)
        assert own[inner].max() < 1e-4 and own.max() < 0.05
        ang = _angle_deg(got, true_n)
        errors[name] = (ang.max(), ang.mean(), ang[inner].max())
    # Measured: inverse transpose 6e-6 degrees (0.009 at the two pixels within 1/256 px of an
    # edge); model-view 59.5 degrees at most, 35 on average.
    assert errors["inverse transpose"][2] < 1e-4 and errors["inverse transpose"][0] < 0.05, errors
    assert errors["model-view"][0] > 45.0 and errors["model-view"][1] > 20.0, errors
    # The lit sets get the inverse transpose from their uniforms helper.
    u = lighting.uniforms(model, VIEW, PROJ, LIGHTS, MATERIAL)
    np.testing.assert_allclose(u["normal_matrix"], np.linalg.inv(mv[:3, :3]).T)


# ----------------------------------------------------------------------------------------------
# Against Mesa llvmpipe, with the same shaders in GLSL

GLSL_UNIFORMS = """
uniform mat4 mvp;
uniform mat4 model_view;
uniform mat3 normal_matrix;
uniform vec4 light_position[4];
uniform vec3 light_color[4];
uniform int num_lights;
uniform vec3 base_color;
uniform vec4 material;  // ka, kd, ks, shininess
uniform float alpha;
uniform int specular_model;  // 0 Blinn-Phong, 1 Phong
uniform int local_viewer;
"""
GLSL_SHADE = """
vec3 shade(vec3 p, vec3 n, vec3 base) {
    vec3 v = local_viewer != 0 ? normalize(-p) : vec3(0.0, 0.0, 1.0);
    vec3 c = material.x * base;
    for (int i = 0; i < num_lights; i++) {
        vec4 lp = light_position[i];
        vec3 l = lp.w == 0.0 ? normalize(lp.xyz) : normalize(lp.xyz / lp.w - p);
        float ndl = dot(n, l);
        if (ndl > 0.0) {
            float s = specular_model == 0 ? dot(n, normalize(l + v)) : dot(reflect(-l, n), v);
            c += (material.y * ndl * base + material.z * pow(max(s, 0.0), material.w)) * light_color[i];
        }
    }
    return clamp(c, 0.0, 1.0);
}
"""
# Gouraud and flat light per vertex: their fragment shader only passes the colour on.
GLSL_VARYING_COLOR_FS = "#version 330\n" + GLSL_UNIFORMS + """
in vec4 v_color;
out vec4 f_color;
void main() {
    f_color = v_color;
}
"""
GLSL = {
    "phong": ("#version 330\n" + GLSL_UNIFORMS + """
in vec3 in_position;
in vec3 in_normal;
out vec3 v_p;
out vec3 v_n;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_p = (model_view * vec4(in_position, 1.0)).xyz;
    v_n = normal_matrix * in_normal;
}
""", "#version 330\n" + GLSL_UNIFORMS + GLSL_SHADE + """
in vec3 v_p;
in vec3 v_n;
out vec4 f_color;
void main() {
    f_color = vec4(shade(v_p, normalize(v_n), base_color), alpha);
}
"""),
    "gouraud": ("#version 330\n" + GLSL_UNIFORMS + GLSL_SHADE + """
in vec3 in_position;
in vec3 in_normal;
out vec4 v_color;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    vec3 p = (model_view * vec4(in_position, 1.0)).xyz;
    v_color = vec4(shade(p, normalize(normal_matrix * in_normal), base_color), alpha);
}
""", GLSL_VARYING_COLOR_FS),
    "flat": ("#version 330\n" + GLSL_UNIFORMS + GLSL_SHADE + """
in vec3 in_position;
in vec3 in_normal;
in vec3 in_centroid;
out vec4 v_color;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    vec3 c = (model_view * vec4(in_centroid, 1.0)).xyz;
    v_color = vec4(shade(c, normalize(normal_matrix * in_normal), base_color), alpha);
}
""", GLSL_VARYING_COLOR_FS),
}
PROGRAMS = {"phong": phong.program, "gouraud": gouraud.program}
GL_W = GL_H = 256


@pytest.fixture(scope="module")
def gl():
    pytest.importorskip("moderngl", reason="moderngl is optional (pip install moderngl)")
    from pyraster import gl_reference
    if not gl_reference.available():
        pytest.skip("no headless EGL context (Mesa llvmpipe) could be created")
    return gl_reference.get_renderer(GL_W, GL_H)


def _agreement(gl, name, positions, normals_, faces, u, cull):
    """Fraction of covered pixels (by either) within 2/255 in every channel, and the max difference."""
    fb = pr.Framebuffer(GL_W, GL_H, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, PROGRAMS[name], {"position": positions, "normal": normals_}, faces, u, cull=cull)
    ours = np.rint(np.clip(fb.color, 0.0, 1.0) * 255.0).astype(np.int32)  # as an rgba8 target stores it
    prog = gl.program(*GLSL[name])
    theirs, _ = gl.render(prog, {"in_position": positions, "in_normal": normals_}, faces, u,
                          cull=cull, depth_func="less")
    theirs = theirs.astype(np.int32)
    covered = (ours[..., 3] > 0) | (theirs[..., 3] > 0)
    diff = np.abs(ours - theirs).max(-1)[covered]
    return (diff <= 2).mean(), diff.max(), covered.sum()


@pytest.mark.parametrize("name", ["phong", "gouraud"])
def test_sphere_agrees_with_llvmpipe(gl, name):
    v, f = scene.icosphere(3)
    for options in ({}, {"specular": "phong", "viewer": "infinite"}):
        u = lighting.uniforms(MODEL, VIEW, PROJ, LIGHTS, MATERIAL, **options)
        frac, worst, n = _agreement(gl, name, v, v, f, u, "back")
        # Measured (Mesa 22.3.6): 100% of 40,030 covered pixels within 1/255.
        assert n > 20000 and frac >= 0.999, (options, frac, worst)


@pytest.mark.parametrize("mesh", ["bun_zipper_res4.ply", "suzanne.obj"])
@pytest.mark.parametrize("name", ["phong", "gouraud"])
def test_shared_mesh_agrees_with_llvmpipe(gl, name, mesh):
    trimesh = pytest.importorskip("trimesh")
    m = trimesh.load(require_shared_mesh(mesh), force="mesh", process=False)
    v = np.asarray(m.vertices, dtype=np.float64)
    f = np.asarray(m.faces, dtype=np.int64)
    n = meshes.vertex_normals(v, f, weighting="angle")
    view, proj = scene.fit_camera(v, 1.0)
    lights = [lighting.directional((0.3, 0.5, 1.0)), lighting.point((0.0, 0.0, 0.0), (0.5, 0.5, 0.6))]
    u = lighting.uniforms(np.eye(4), view, proj, lights, lighting.Material(shininess=48.0))
    frac, worst, covered = _agreement(gl, name, v, n, f, u, "none")
    # Measured: 100% within 1/255 (bunny 15,536 pixels, suzanne 11,580).
    assert covered > 10000 and frac >= 0.999, (frac, worst)


def test_flat_agrees_with_llvmpipe(gl):
    """Flat by face: the same un-indexed attributes (face normal and centroid at each corner) in GLSL."""
    v, f = scene.icosphere(2)
    attrs = flat.attributes(v, f)
    u = lighting.uniforms(MODEL, VIEW, PROJ, LIGHTS, MATERIAL)
    fb = pr.Framebuffer(GL_W, GL_H, color="rgba32f").clear((0.0, 0.0, 0.0, 0.0))
    pr.draw(fb, flat.program_faces, attrs, None, u, cull="back")
    ours = np.rint(np.clip(fb.color, 0.0, 1.0) * 255.0).astype(np.int32)
    prog = gl.program(*GLSL["flat"])
    theirs, _ = gl.render(prog, {"in_position": attrs["position"], "in_normal": attrs["normal"],
                                 "in_centroid": attrs["centroid"]}, None, u, cull="back",
                          depth_func="less")
    theirs = theirs.astype(np.int32)
    covered = (ours[..., 3] > 0) | (theirs[..., 3] > 0)
    diff = np.abs(ours - theirs).max(-1)[covered]
    assert covered.sum() > 20000 and (diff <= 2).mean() >= 0.999, (diff.max(), (diff <= 2).mean())


def test_unlit_uniform_colour_fills_exactly_the_triangle():
    from pyraster.shaders import unlit

    fb = pr.Framebuffer(8, 8)
    tri = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, 1.0, 0.0]])  # lower-left half (y up)
    stats = pr.draw(fb, unlit.program_uniform_color, {"position": tri}, None,
                    {"mvp": np.eye(4), "color": (0.2, 0.4, 0.6, 1.0)})
    drawn = fb.color[..., 3] > 0
    # 7 + 6 + ... + 1 = 28: the 8 centres on the diagonal lie on its right edge, which it does not own
    assert stats.fragments == drawn.sum() == 28
    assert (fb.color[drawn] == (51, 102, 153, 255)).all()
