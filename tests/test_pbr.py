"""The physically based set (``shaders/pbr.py``): its BRDF against a float64 numpy implementation
of glTF 2.0's appendix B written out here; energy (white furnace), Fresnel and metallic limits on
that reference; the compiled shader per pixel on a plane against the same reference; a
metallic x roughness sphere grid against llvmpipe running the equivalent GLSL; textures from a
glTF-like material (sRGB base colour and emissive, metallic-roughness, occlusion, normal map).

Compiled code: ``pbr.program_untextured`` (rgba32f and srgb8 framebuffers) and ``pbr.program``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np
import pytest

import pyraster as pr
from pyraster import colorspace, environment, gl_reference, lighting, scene
from pyraster.shaders import pbr

needs_gl = pytest.mark.skipif(not gl_reference.available(),
                              reason="llvmpipe (moderngl + EGL) not available")


# ----------------------------------------------------------------------------------------------
# Appendix B in numpy, float64, vectorised over the leading axes


def _unit(x):
    x = np.asarray(x, np.float64)
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def ref_brdf(n, l, v, base, metallic, roughness):
    """glTF 2.0 appendix B: mix(dielectric_brdf, metal_brdf, metallic) (alpha >= 1e-3 as pbr's)."""
    n, l, v = (np.asarray(x, np.float64) for x in (n, l, v))
    base = np.asarray(base, np.float64)
    h = _unit(l + v)
    dot = lambda a, b: np.sum(a * b, axis=-1)  # noqa: E731
    ndl, ndv, ndh, vdh, hdl = dot(n, l), dot(n, v), dot(n, h), dot(v, h), dot(h, l)
    a = np.maximum(np.asarray(roughness, np.float64) ** 2, 1e-3)
    a2 = a * a
    chi = lambda x: (x > 0).astype(np.float64)  # noqa: E731
    D = a2 * chi(ndh) / (np.pi * (ndh ** 2 * (a2 - 1) + 1) ** 2)
    V = (chi(hdl) / (np.abs(ndl) + np.sqrt(a2 + (1 - a2) * ndl ** 2))
         * chi(vdh) / (np.abs(ndv) + np.sqrt(a2 + (1 - a2) * ndv ** 2)))
    spec = (V * D)[..., None]
    w = ((1 - np.abs(vdh)) ** 5)[..., None]
    metal = spec * (base + (1 - base) * w)
    fr = 0.04 + 0.96 * w
    dielectric = (1 - fr) * base / np.pi + fr * spec
    m = np.asarray(metallic, np.float64)[..., None]
    return (1 - m) * dielectric + m * metal


def _shader_brdf(n, l, v, base, metallic, roughness):
    """pbr.brdf called from Python, as the shader runs uncompiled."""
    out = pbr.brdf(pr.vec3(*n), pr.vec3(*l), pr.vec3(*v), pr.vec3(*base), float(metallic),
                   float(roughness))
    return np.array([out.x, out.y, out.z])


def test_brdf_equals_the_numpy_appendix_b_on_random_directions():
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(300):
        n = _unit(rng.normal(size=3))
        l, v = _unit(rng.normal(size=3)), _unit(rng.normal(size=3))
        l = l if l @ n > 0 else -l  # the lit hemisphere, where the shader calls it
        v = v if v @ n > 0 else -v
        base = rng.uniform(0, 1, 3)
        metallic, rough = rng.uniform(0, 1), rng.choice([0.0, 0.02, rng.uniform(0, 1), 1.0])
        want = ref_brdf(n, l, v, base, metallic, rough)
        got = _shader_brdf(n, l, v, base, metallic, rough)
        worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want)))))
    assert worst < 1e-12


def _hemisphere(k):
    """Midpoint quadrature of the hemisphere about +z: directions (k, 2k, 3) and cos * d(omega)."""
    theta = (np.arange(k) + 0.5) * (np.pi / 2) / k
    phi = (np.arange(2 * k) + 0.5) * (2 * np.pi) / (2 * k)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
    weight = np.cos(t) * np.sin(t) * (np.pi / 2 / k) * (2 * np.pi / (2 * k))
    return d, weight


def _albedo(metallic, rough, view_deg, d, weight):
    a = math.radians(view_deg)
    v = np.array([math.sin(a), 0.0, math.cos(a)])
    f = ref_brdf((0.0, 0.0, 1.0), d, np.broadcast_to(v, d.shape), (1.0, 1.0, 1.0), metallic, rough)
    return float(np.sum(f[..., 0] * weight))


def test_white_furnace_energy():
    """Directional albedo of a white material, the integral of f(l, v) (n.l) d(omega_l) over the
    hemisphere (400 x 800 midpoints; 600 x 1200 and 1500 x 3000 agree to 1e-4).

    - metallic 1 never reflects more than it receives, at any view angle and roughness (single
      scattering loses energy at high roughness: 0.31 at roughness 1, normal incidence).
    - metallic 0 is at most 1 up to a 45 degree view, but appendix B's fresnel_mix is not energy
      conserving at grazing views: it weights the diffuse lobe by 1 - F(v.h) light by light, not
      by the specular lobe's albedo, so the sum reaches 1.22 at 80 degrees for roughness 0.3
      (measured here, and asserted so that a change to the formula shows).
    """
    d, weight = _hemisphere(400)
    for rough in (0.3, 0.5, 1.0):
        for view_deg in (0.0, 45.0, 80.0, 89.0):
            metal = _albedo(1.0, rough, view_deg, d, weight)
            assert 0.3 < metal <= 1.0, (rough, view_deg, metal)
            dielectric = _albedo(0.0, rough, view_deg, d, weight)
            if view_deg <= 45.0:
                assert 0.95 < dielectric <= 1.0 + 2e-3, (rough, view_deg, dielectric)
    assert _albedo(1.0, 0.2, 0.0, d, weight) > 0.99  # a smooth white metal reflects (almost) all
    assert 1.2 < _albedo(0.0, 0.3, 80.0, d, weight) < 1.25  # the grazing excess of fresnel_mix
    assert _albedo(0.0, 1.0, 89.0, d, weight) < 1.0


def test_fresnel_at_normal_incidence_and_grazing():
    """Mirror configuration (h = n): the dielectric's specular weight is F0 = 0.04 at normal
    incidence and tends to 1 at grazing angles, for the metal the Fresnel term tends to white
    whatever its base colour."""
    n = (0.0, 0.0, 1.0)
    base = (0.2, 0.5, 0.9)
    rough = 0.4
    alpha = rough ** 2
    for deg in (0.0, 45.0, 80.0, 89.0, 89.9):
        a = math.radians(deg)
        v, l = (math.sin(a), 0.0, math.cos(a)), (-math.sin(a), 0.0, math.cos(a))
        cos = math.cos(a)
        spec = (1 / (math.pi * alpha ** 2)  # D(n.h = 1) = 1 / (pi alpha^2)
                / (cos + math.sqrt(alpha ** 2 + (1 - alpha ** 2) * cos ** 2)) ** 2)
        w = (1 - cos) ** 5
        fr = 0.04 + 0.96 * w
        got = _shader_brdf(n, l, v, base, 0.0, rough)
        np.testing.assert_allclose(got, (1 - fr) * np.asarray(base) / math.pi + fr * spec, rtol=1e-12)
        metal = _shader_brdf(n, l, v, base, 1.0, rough)
        np.testing.assert_allclose(metal, spec * (np.asarray(base) + (1 - np.asarray(base)) * w),
                                   rtol=1e-12)
        if deg == 0.0:
            assert fr == 0.04
        if deg >= 89.9:
            assert fr > 0.99 and np.all(metal / spec > 0.99)  # grazing: every colour reflects fully


def test_metallic_limits():
    """metallic 0 is the dielectric lobe (diffuse of the base colour + 4 % specular); metallic 1
    has no diffuse at all (black metal away from the highlight is black) and a specular tinted by
    the base colour; metallic in between is the linear mix."""
    rng = np.random.default_rng(2)
    n = np.array([0.0, 0.0, 1.0])
    for _ in range(50):
        l = _unit(rng.normal(size=3) * [1, 1, 0] + [0, 0, 1.5])
        v = _unit(rng.normal(size=3) * [1, 1, 0] + [0, 0, 1.5])
        base = rng.uniform(0, 1, 3)
        rough = rng.uniform(0.1, 1)
        d0 = _shader_brdf(n, l, v, base, 0.0, rough)
        d1 = _shader_brdf(n, l, v, base, 1.0, rough)
        np.testing.assert_allclose(_shader_brdf(n, l, v, base, 0.3, rough), 0.7 * d0 + 0.3 * d1,
                                   rtol=1e-12)
        spec_white = _shader_brdf(n, l, v, (1.0, 1.0, 1.0), 1.0, rough)  # the bare V D
        np.testing.assert_allclose(d1, spec_white * (base + (1 - base) * (1 - (v @ _unit(l + v))) ** 5),
                                   rtol=1e-12)
        black = _shader_brdf(n, l, v, (0.0, 0.0, 0.0), 0.0, rough)  # a black dielectric: specular only
        np.testing.assert_allclose(d0 - black, (1 - (0.04 + 0.96 * (1 - v @ _unit(l + v)) ** 5))
                                   * base / np.pi, rtol=1e-9, atol=1e-15)
    # far from the mirror direction a smooth black metal reflects (almost) nothing
    far = _shader_brdf(n, _unit([0.8, 0, 0.6]), _unit([0.7, 0, 0.7]), (0, 0, 0), 1.0, 0.05)
    assert np.all(far < 1e-4)


def test_factors_and_material_checks():
    with pytest.raises(ValueError, match="Factors.roughness must be in"):
        pbr.Factors(roughness=1.5)
    with pytest.raises(ValueError, match="Factors.base_color must be 4"):
        pbr.Factors(base_color=(1, 1, 1))
    with pytest.raises(ValueError, match="alpha_mode must be one of"):
        pbr.factors_of(Material(alpha_mode="MAYBE"))
    f = pbr.factors_of(Material(base_color_factor=(1, 0, 0, 0.5), alpha_mode="MASK", alpha_cutoff=0.25))
    assert f.alpha_mode == pbr.MASK and f.alpha_cutoff == 0.25 and f.base_color == (1.0, 0.0, 0.0, 0.5)


# ----------------------------------------------------------------------------------------------
# Compiled, per pixel: a plane lit by a point light, against the reference

W = H = 64
VIEW = scene.look_at((0.0, 1.2, 2.5), (0.0, 0.0, 0.0))
PROJ = scene.perspective(50.0, 1.0, 0.1, 20.0)
PLANE = np.array([[-2.0, 0.0, 2.0], [2.0, 0.0, 2.0], [2.0, 0.0, -2.0], [-2.0, 0.0, -2.0]])
PLANE_IDX = np.array([[0, 1, 2], [0, 2, 3]])


def _expected_plane(factors, lights):
    """Per pixel centre: the eye-space point of the plane y = 0 it sees, shaded with ref_brdf."""
    inv = np.linalg.inv(PROJ)
    px, py = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    ndc = np.stack([px / W * 2 - 1, 1 - py / H * 2, np.zeros_like(px), np.ones_like(px)], -1)
    eye = ndc @ inv.T
    ray = _unit(eye[..., :3] / eye[..., 3:])  # from the eye (origin) through the pixel
    n_eye = _unit(VIEW[:3, :3] @ [0.0, 1.0, 0.0])
    o = VIEW[:3, 3]  # the plane's origin in eye space
    t = (o @ n_eye) / (ray @ n_eye)
    p = ray * t[..., None]
    v = _unit(-p)
    base = np.asarray(factors.base_color[:3])
    c = np.broadcast_to(np.asarray(factors.ambient) * base + np.asarray(factors.emissive), p.shape).copy()
    for light in lights:
        lp = np.asarray(light.position)
        l = _unit(lp[:3] / lp[3] - p) if lp[3] != 0 else _unit(np.broadcast_to(lp[:3], p.shape))
        ndl = l @ n_eye
        f = ref_brdf(n_eye, l, v, base, factors.metallic, factors.roughness)
        lit = np.pi * f * np.asarray(light.color) * np.maximum(ndl, 0)[..., None]
        c += np.where((ndl > 0)[..., None], lit, 0)
    return c, t > 0


@pytest.mark.parametrize("metallic,rough", [(0.0, 0.5), (1.0, 0.25), (0.5, 0.08)])
def test_compiled_shader_per_pixel_against_the_reference(metallic, rough):
    lights = [lighting.point((0.3, 0.8, -1.0), (1.0, 0.9, 0.8)), lighting.directional((0.2, 1.0, 0.3),
                                                                                    (0.2, 0.3, 0.4))]
    factors = pbr.Factors(base_color=(0.8, 0.5, 0.3, 1.0), metallic=metallic, roughness=rough,
                          emissive=(0.01, 0.0, 0.02))
    fb = pr.Framebuffer(W, H, color="rgba32f")
    u = pbr.uniforms(np.eye(4), VIEW, PROJ, lights, factors)
    pr.draw(fb, pbr.program_untextured, {"position": PLANE, "normal": np.tile([0.0, 1.0, 0.0], (4, 1))},
            PLANE_IDX, u)
    want, seen = _expected_plane(factors, lights)
    covered = fb.color[..., 3] > 0
    assert covered.sum() > 0.4 * covered.size and not (covered & ~seen).any()
    got = fb.color[..., :3].astype(np.float64)[covered]
    err = np.abs(got - want[covered]) / np.maximum(1.0, want[covered])
    print(f"metallic {metallic}, roughness {rough}: max relative error {err.max():.2e}, "
          f"colour range {got.min():.3f}..{got.max():.3f}")
    assert err.max() < 1e-6  # float32 storage: ~3e-8 measured
    assert got.max() > 0.2  # lit, not black


# ----------------------------------------------------------------------------------------------
# Image-based light (pyraster.environment): a white furnace and a mirror, compiled


def _ortho_sphere(factors, env, size=64):
    """A unit sphere filling an orthographic view down -z, lit only by ``env`` (no lights, no
    ambient), with v = (0, 0, 1) everywhere; the colour (rgba32f) and the true normal per pixel."""
    mesh = scene.uv_sphere(96, 48, radius=1.0)
    view = scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
    proj = scene.orthographic(-1.05, 1.05, -1.05, 1.05, 0.5, 6.0)
    fb = pr.Framebuffer(size, size, color="rgba32f")
    u = pbr.uniforms(np.eye(4), view, proj, (), factors, environment=env, viewer="infinite")
    pr.draw(fb, pbr.program_untextured, {"position": mesh.positions, "normal": mesh.normals}, mesh.faces,
            u, cull="back")
    xy = ((np.arange(size) + 0.5) / size * 2.0 - 1.0) * 1.05
    x, y = np.meshgrid(xy, xy[::-1])  # row 0 on top
    nz = np.sqrt(np.clip(1.0 - x * x - y * y, 0.0, None))
    return fb.color.astype(np.float64), np.stack([x, y, nz], -1), fb.color[..., 3] > 0


def test_image_light_white_furnace():
    """Radiance 1 from everywhere: a white dielectric reflects all of it at every view angle
    (its diffuse lobe gets what the specular one leaves), a white metal at most all of it."""
    white = environment.Environment.uniform((1.0, 1.0, 1.0))
    for metallic in (0.0, 1.0):
        for rough in (0.1, 0.5, 1.0):
            factors = pbr.Factors(base_color=(1.0, 1.0, 1.0, 1.0), metallic=metallic, roughness=rough,
                                  ambient=(0.0, 0.0, 0.0))
            c, _, covered = _ortho_sphere(factors, white)
            got = c[covered][:, :3]
            assert covered.sum() > 2000
            assert got.max() <= 1.0 + 5e-4, (metallic, rough, got.max())
            if metallic == 0.0:
                assert got.min() >= 0.995, (rough, got.min())
            else:
                assert got.min() > 0.3  # single scattering loses energy at roughness 1


def test_image_light_mirror_reflects_the_environment():
    """A smooth white metal shows the environment in the reflection direction r = reflect(-v, n):
    the map's level 0 read at r (numpy), times the split sum's A + B (about 1)."""
    d = environment.directions(128, 64)
    sky = np.stack([1.0 + 0.6 * d[..., 0] + 0.3 * d[..., 1] ** 2, 0.8 + 0.5 * d[..., 1],
                    0.6 + 0.4 * d[..., 2] * d[..., 0] + 0.2 * d[..., 2]], -1)
    env = environment.Environment(sky)
    factors = pbr.Factors(base_color=(1.0, 1.0, 1.0, 1.0), metallic=1.0, roughness=0.0,
                          ambient=(0.0, 0.0, 0.0))
    c, n, covered = _ortho_sphere(factors, env)
    inner = covered & (n[..., 2] > 0.3)
    r = 2.0 * n[..., 2:] * n - np.array([0.0, 0.0, 1.0])
    lut = environment.brdf_lut().level(0)
    ab = lut[-1, np.clip((n[..., 2] * 32).astype(int), 0, 31)]  # roughness 0: the bottom row
    want = env.radiance(r) * (ab[..., 0] + ab[..., 1])[..., None]
    err = np.abs(c[..., :3] - want)[inner] / want[inner]
    print(f"mirror: {inner.sum()} pixels, max relative error {err.max():.2e}")
    assert inner.sum() > 1500 and err.max() < 0.02
    # the sky's brighter +x side shows on the sphere's right (x > 0 there reflects towards +x)
    assert c[32, 44, 0] > c[32, 20, 0] + 0.3


# ----------------------------------------------------------------------------------------------
# A metallic x roughness sphere grid against llvmpipe

GL_VS = """#version 330
uniform mat4 mvp, model_view;
uniform mat3 normal_matrix;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_p_eye;
out vec3 v_n_eye;
void main() {
    vec4 p = vec4(in_position, 1.0);
    gl_Position = mvp * p;
    v_p_eye = (model_view * p).xyz;
    v_n_eye = normal_matrix * in_normal;
}
"""
GL_FS = """#version 330
const float PI = 3.14159265358979323846;
uniform vec4 light_position[4];
uniform vec3 light_color[4];
uniform int num_lights;
uniform vec4 base_color;
uniform float metallic, roughness;
uniform vec3 emissive, ambient;
uniform mat3 env_rotation;
uniform mat4 irradiance_r, irradiance_g, irradiance_b;
uniform float env_intensity;
uniform sampler2D environment_map, brdf_lut;
in vec3 v_p_eye;
in vec3 v_n_eye;
out vec4 f_color;
float heaviside(float x) { return x > 0.0 ? 1.0 : 0.0; }
float D_ggx(float NdotH, float a) {
    float a2 = a * a;
    float d = NdotH * NdotH * (a2 - 1.0) + 1.0;
    return a2 * heaviside(NdotH) / (PI * d * d);
}
float V_smith(float NdotL, float NdotV, float HdotL, float HdotV, float a) {
    float a2 = a * a;
    return heaviside(HdotL) / (abs(NdotL) + sqrt(a2 + (1.0 - a2) * NdotL * NdotL))
         * heaviside(HdotV) / (abs(NdotV) + sqrt(a2 + (1.0 - a2) * NdotV * NdotV));
}
vec3 brdf(vec3 n, vec3 l, vec3 v, vec3 base, float metallic, float roughness) {
    vec3 h = normalize(l + v);
    float a = max(roughness * roughness, 1e-3);
    float spec = V_smith(dot(n, l), dot(n, v), dot(h, l), dot(v, h), a) * D_ggx(dot(n, h), a);
    float x = 1.0 - abs(dot(v, h));
    float w = x * x * x * x * x;
    vec3 metal = spec * (base + (1.0 - base) * w);
    vec3 dielectric = mix(base / PI, vec3(spec), 0.04 + 0.96 * w);
    return mix(dielectric, metal, metallic);
}
vec2 equirect(vec3 d) {
    return vec2(0.5 + atan(d.x, -d.z) * (0.5 / PI), 0.5 + asin(clamp(d.y, -1.0, 1.0)) / PI);
}
vec3 image_light(vec3 n, vec3 v, vec3 base, float metallic, float roughness) {
    if (env_intensity <= 0.0) return vec3(0.0);
    vec4 m = vec4(env_rotation * n, 1.0);
    vec3 irradiance = vec3(dot(m, irradiance_r * m), dot(m, irradiance_g * m), dot(m, irradiance_b * m));
    vec3 pre = textureLod(environment_map, equirect(env_rotation * reflect(-v, n)), roughness * 5.0).rgb;
    vec2 ab = textureLod(brdf_lut, vec2(max(dot(n, v), 0.0), roughness), 0.0).rg;
    vec3 e_specular = mix(vec3(0.04), base, metallic) * ab.x + ab.y;
    float e_dielectric = 0.04 * ab.x + ab.y;
    return (base * ((1.0 - metallic) * (1.0 - e_dielectric)) * irradiance + pre * e_specular) * env_intensity;
}
void main() {
    vec3 n = normalize(v_n_eye);
    if (!gl_FrontFacing) n = -n;
    vec3 v = normalize(-v_p_eye);
    vec3 c = ambient * base_color.rgb + emissive + image_light(n, v, base_color.rgb, metallic, roughness);
    for (int i = 0; i < num_lights; i++) {
        vec4 lp = light_position[i];
        vec3 l = lp.w == 0.0 ? normalize(lp.xyz) : normalize(lp.xyz / lp.w - v_p_eye);
        float ndl = dot(n, l);
        if (ndl > 0.0) c += PI * brdf(n, l, v, base_color.rgb, metallic, roughness) * light_color[i] * ndl;
    }
    f_color = vec4(c, 1.0);
}
"""

GRID_METALLIC = (0.0, 0.25, 0.5, 0.75, 1.0)
GRID_ROUGHNESS = (0.05, 0.25, 0.5, 0.75, 1.0)
GRID_LIGHTS = (lighting.directional((-0.4, 0.6, 1.0), (1.0, 0.95, 0.9)),
               lighting.point((3.0, 2.0, 4.0), (0.4, 0.45, 0.6)))


def sphere_grid(size: int = 200, srgb: bool = True, gl: Optional[object] = None, env=None):
    """The metallic (rows, top 0 to bottom 1) x roughness (columns, left 0.05 to right 1) grid
    of red-orange spheres, drawn by pyraster, or by llvmpipe (``gl``: a GLRenderer) with GL_FS;
    lit by ``env`` (an Environment) too when given."""
    mesh = scene.uv_sphere(48, 24, radius=0.42)
    view = scene.look_at((0.0, 0.0, 9.0), (0.0, 0.0, 0.0))
    proj = scene.perspective(30.0, 1.0, 1.0, 20.0)
    fb = pr.Framebuffer(size, size, srgb=srgb).clear((0.02, 0.02, 0.025, 1.0))
    handle = None
    if gl is not None:
        prog = gl.program(GL_VS, GL_FS)
        handle = gl.prepare(prog, {"in_position": mesh.positions.astype(np.float32),
                                   "in_normal": mesh.normals.astype(np.float32)}, mesh.faces)
    img = None
    for i, metallic in enumerate(GRID_METALLIC):
        for j, rough in enumerate(GRID_ROUGHNESS):
            model = np.eye(4)
            model[:3, 3] = ((j - 2) * 1.0, (2 - i) * 1.0, 0.0)
            factors = pbr.Factors(base_color=(0.9, 0.35, 0.15, 1.0), metallic=metallic, roughness=rough)
            u = pbr.uniforms(model, view, proj, GRID_LIGHTS, factors, environment=env)
            if gl is None:
                pr.draw(fb, pbr.program_untextured, {"position": mesh.positions, "normal": mesh.normals},
                        mesh.faces, u, cull="back")
                continue
            img, _ = gl.draw(handle, {
                "mvp": u["mvp"], "model_view": u["model_view"], "normal_matrix": u["normal_matrix"],
                "light_position": u["light_position"], "light_color": u["light_color"],
                "num_lights": u["num_lights"], "base_color": factors.base_color,
                "metallic": metallic, "roughness": rough, "emissive": factors.emissive,
                "ambient": factors.ambient, "env_rotation": u["environment"].rotation,
                "irradiance_r": u["environment"].irradiance_r, "irradiance_g": u["environment"].irradiance_g,
                "irradiance_b": u["environment"].irradiance_b, "env_intensity": u["environment"].intensity,
                "environment_map": u["environment_map"], "brdf_lut": u["brdf_lut"]},
                cull="back", clear=img is None,
                clear_color=(0.02, 0.02, 0.025, 1.0))
    if handle is not None:
        handle.release()
        return img
    return fb.color


@needs_gl
@pytest.mark.parametrize("lit_by", ["lights", "lights and studio"])
def test_sphere_grid_matches_llvmpipe(lit_by):
    size = 200
    env = environment.Environment.studio() if "studio" in lit_by else None
    ours = sphere_grid(size, env=env)
    r = gl_reference.get_renderer(size, size, depth=True, srgb=True)
    ref = sphere_grid(size, gl=r, env=env)
    bg = colorspace.srgb8((0.02, 0.02, 0.025))
    covered = (ours[..., :3] != bg).any(-1) | (ref[..., :3] != bg).any(-1)
    assert covered.sum() > 0.3 * covered.size
    diff = np.abs(ours.astype(int) - ref.astype(int)).max(-1)[covered]
    ok = (diff <= 2).mean()
    print(f"sphere grid: {covered.sum()} covered pixels, {np.mean(diff == 0):.2%} equal, "
          f"{ok:.3%} within 2/255, max diff {diff.max()}")
    assert ok >= 0.999


# ----------------------------------------------------------------------------------------------
# Textures from a glTF-like material


@dataclasses.dataclass
class Material:
    """The fields of a glTF material as the glTF loader gives them (duck-typed by pbr)."""
    name: str = "m"
    base_color_factor: tuple = (1.0, 1.0, 1.0, 1.0)
    base_color_texture: Optional[np.ndarray] = None
    metallic_factor: float = 1.0
    roughness_factor: float = 1.0
    metallic_roughness_texture: Optional[np.ndarray] = None
    normal_texture: Optional[np.ndarray] = None
    normal_scale: float = 1.0
    occlusion_texture: Optional[np.ndarray] = None
    occlusion_strength: float = 1.0
    emissive_texture: Optional[np.ndarray] = None
    emissive_factor: tuple = (0.0, 0.0, 0.0)
    alpha_mode: str = "OPAQUE"
    alpha_cutoff: float = 0.5
    double_sided: bool = False


def _facing_quad():
    """A quad facing the camera filling the view: uv (0, 0) bottom left, normal +z."""
    pos = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    nrm = np.tile([0.0, 0.0, 1.0], (4, 1))
    return pos, nrm, uv, PLANE_IDX


QUAD_VIEW = scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
QUAD_PROJ = scene.orthographic(-1.0, 1.0, -1.0, 1.0, 0.1, 10.0)


def _draw_material(material, lights, size=16, **kw):
    pos, nrm, uv, faces = _facing_quad()
    fb = pr.Framebuffer(size, size, color="rgba32f", depth=None)
    u = pbr.from_material(material, np.eye(4), QUAD_VIEW, QUAD_PROJ, lights, ambient=(0.0, 0.0, 0.0),
                          viewer="infinite")  # v = (0, 0, 1) at every pixel
    pr.draw(fb, pbr.program, pbr.attributes(pos, nrm, faces, uvs=uv, **kw), faces, u, depth_func=None)
    return fb.color.astype(np.float64)


def test_material_textures_are_read_as_gltf_says():
    """A quad facing the camera and a light along the view axis: each texture enters where the
    specification puts it (sRGB base colour and emissive decoded, metallic in B, roughness in G,
    occlusion darkening only the ambient term, the normal map tilting the normal)."""
    light = [lighting.directional((0.0, 0.0, 1.0))]
    n = np.array([0.0, 0.0, 1.0])
    # base colour: an sRGB image (red 200, green 60), metallic 0, roughness 1
    img = np.array([[[200, 60, 0]]], np.uint8)
    rough_dielectric = Material(base_color_texture=img, metallic_factor=0.0, roughness_factor=1.0)
    got = _draw_material(rough_dielectric, light, size=16)
    v = np.array([0.0, 0.0, 1.0])
    f = ref_brdf(n, v, v, colorspace.srgb_to_linear(np.array([200, 60, 0]) / 255), 0.0, 1.0)
    np.testing.assert_allclose(got[8, 8, :3], np.pi * f, rtol=1e-5)
    # metallic-roughness texture: B = 255 metallic, G = 0 smooth, against factors alone
    mr = np.zeros((1, 1, 3), np.uint8)
    mr[..., 2] = 255
    mr_mat = Material(base_color_factor=(0.5, 0.5, 0.5, 1.0), metallic_roughness_texture=mr,
                      roughness_factor=1.0)
    got = _draw_material(mr_mat, light)
    f = ref_brdf(n, v, v, (0.5, 0.5, 0.5), 1.0, 0.0)
    np.testing.assert_allclose(got[8, 8, :3], np.pi * f, rtol=1e-5)
    # emissive (sRGB) adds, unlit: no lights at all
    em = np.full((1, 1, 3), 128, np.uint8)
    got = _draw_material(Material(emissive_texture=em, emissive_factor=(1.0, 0.5, 0.0)), [])
    np.testing.assert_allclose(got[8, 8, :3], colorspace.srgb_to_linear(128 / 255) * np.array([1, 0.5, 0]),
                               rtol=1e-5)
    # occlusion leaves direct light alone (no ambient here)
    occ = np.zeros((1, 1, 3), np.uint8)
    plain = _draw_material(Material(metallic_factor=0.0), light)
    occluded = _draw_material(Material(metallic_factor=0.0, occlusion_texture=occ), light)
    np.testing.assert_allclose(occluded, plain, rtol=0, atol=1e-7)
    # a normal map tilting the normal towards +x (texel (255, 128, 255) ~ (1, 0, 1) / sqrt 2)
    nm = np.array([[[218, 128, 218]]], np.uint8)
    tilted = _draw_material(Material(metallic_factor=0.0, normal_texture=nm), light)
    t = (np.array([218, 128, 218]) / 255.0) * 2 - 1
    n_t = _unit(t)
    f = ref_brdf(n_t, v, v, (1.0, 1.0, 1.0), 0.0, 1.0)
    np.testing.assert_allclose(tilted[8, 8, :3], np.pi * f * (n_t @ v), rtol=1e-4)
    assert tilted[8, 8, 0] < plain[8, 8, 0]


def test_tangents_from_uvs():
    pos, nrm, uv, faces = _facing_quad()
    t = pbr.tangents(pos, nrm, uv, faces)
    np.testing.assert_allclose(t, np.tile([1.0, 0.0, 0.0, 1.0], (4, 1)), atol=1e-12)
    flipped = pbr.tangents(pos, nrm, uv * [1, -1], faces)  # v mirrored: left-handed frame
    np.testing.assert_allclose(flipped[:, 3], -1.0)
    m = scene.uv_sphere(16, 8)
    ts = pbr.tangents(m.positions, m.normals, m.uvs, m.faces)
    np.testing.assert_allclose(np.linalg.norm(ts[:, :3], axis=1), 1.0, atol=1e-9)
    assert np.abs(np.sum(ts[:, :3] * m.normals, axis=1)).max() < 1e-9
    with pytest.raises(ValueError, match="tangents needs"):
        pbr.tangents(pos, nrm, uv[:2], faces)


def test_viewer_pbr_set_on_any_mesh():
    """``pr.show(shader="pbr")`` (and ``pyraster render --shader pbr``): an sRGB framebuffer whose
    background is the display colour asked for, and a lit mesh in front of it."""
    from pyraster import view

    fb = view.show(shader="pbr", size=(48, 36), quiet=True, background=(51 / 255, 77 / 255, 0.4, 1.0))
    assert fb.srgb
    assert tuple(fb.color[0, 0]) == (51, 77, 102, 255)
    centre = fb.color[18, 24, :3].astype(int)
    assert centre.max() > 120 and (centre != (51, 77, 102)).any()


def test_viewer_environment_option(tmp_path):
    """``environment="studio"`` (``--environment studio``) adds the studio's light to the pbr set:
    the same sphere comes out brighter; a bad value is a clear error, and the CLI refuses it for
    a set it does not light."""
    from pyraster import cli, view

    plain = view.show(shader="pbr", size=(48, 36), quiet=True)
    lit = view.show(shader="pbr", size=(48, 36), quiet=True, environment="studio")
    assert lit.color[18, 24, :3].astype(int).sum() > plain.color[18, 24, :3].astype(int).sum() + 30
    with pytest.raises(TypeError, match="environment must be"):
        view.Renderer(shader="pbr", environment=3)
    with pytest.raises(FileNotFoundError, match="not found"):
        view.Renderer(shader="pbr", environment=str(tmp_path / "sky.hdr.png"))
    with pytest.raises(SystemExit) as e:
        cli.main(["render", "-o", str(tmp_path / "x.png"), "--environment", "studio"])
    assert e.value.code == 2
