"""Physically based shading: glTF 2.0's metallic-roughness material, per fragment, in linear colour.

The BRDF is the one of the glTF 2.0 specification, appendix B ("BRDF Implementation"), term for
term. For unit vectors ``n`` (normal), ``l`` (to the light), ``v`` (to the eye) and
``h = normalize(l + v)``, with ``alpha = roughness**2``::

    D(h)  = alpha**2 X(n.h) / (pi ((n.h)**2 (alpha**2 - 1) + 1)**2)      GGX / Trowbridge-Reitz
    V(l, v) = X(h.l) / (|n.l| + sqrt(alpha**2 + (1 - alpha**2) (n.l)**2))
            * X(h.v) / (|n.v| + sqrt(alpha**2 + (1 - alpha**2) (n.v)**2))  Smith, height-correlated
    specular_brdf = V D
    diffuse_brdf  = base / pi                                              Lambert
    metal_brdf      = specular_brdf (base + (1 - base) (1 - |v.h|)**5)     conductor_fresnel
    dielectric_brdf = mix(diffuse_brdf, specular_brdf, 0.04 + 0.96 (1 - |v.h|)**5)
                                                                       fresnel_mix, ior 1.5
    f(l, v) = mix(dielectric_brdf, metal_brdf, metallic)

(X is the Heaviside step: 1 for a positive argument, else 0). The one liberty taken: ``alpha``
is at least ``ALPHA_MIN`` (1e-3), so that a roughness of 0 gives a very sharp highlight instead
of 0 / 0 where ``n.h = 1``.

Energy. The appendix's fresnel_mix weights the diffuse lobe by 1 - F(v.h) light by light, so
the dielectric under direct light is not exactly energy conserving: its directional albedo
(white, roughness 0.3) is at most 1 up to 45 degrees from the normal, but 1.22 at 80 degrees
(``tests/test_pbr.py``); the metal never exceeds 1. This set keeps the appendix's formula for
lights on purpose: it is what the Khronos sample viewer and the other glTF viewers evaluate, so
a file looks here as it looks there. The image-based term (below), where a grazing excess would
show over a whole surface, is energy conserving instead: its diffuse lobe gets what the specular
lobe's albedo leaves, and a white material in a white furnace reflects at most what it receives
at every view angle (tested).

The shaded colour, lit by the lights of the other sets (``pyraster.lighting``: directional,
point and spot lights, no attenuation with distance) and optionally by an environment map::

    c = sum over lights of  pi f(l, v) light_colour spot_falloff max(n.l, 0)
        + ambient base occlusion + image_light(n, v) occlusion + emissive

Light colours are scaled by pi (the light's irradiance is ``pi light_colour``), so a white matte
(roughness 1, metallic 0) surface facing a light of colour 1 is about as bright as the
Blinn-Phong sets' ``kd = 1``: the same lights look alike in every set. ``ambient`` is a constant
term (a uniform); ``image_light`` is the light of a ``pyraster.environment.Environment``
(``uniforms(..., environment=...)``), prefiltered once and read by the split sum: diffuse from
its irradiance, specular from its GGX-prefiltered map, so smooth metals mirror their
surroundings. glTF's occlusion texture darkens only these two indirect terms, as the
specification says. Without an environment the image term is 0 and costs nothing per pixel.
The result is linear: draw into ``Framebuffer(..., srgb=True)`` to see it as viewers show it.

Inputs, as glTF gives them (``from_material`` builds them from a material object):

- base colour: ``factors.base_color`` (RGBA, linear) x the vertex colour x the base-colour
  texture (sRGB: ``Texture(..., srgb=True)``, decoded to linear when sampled);
- metallic and roughness: the factors x the metallic-roughness texture's B and G channels;
- normal: the interpolated normal, perturbed by the tangent-space normal texture
  (``(2 texel - 1) * (normal_scale, normal_scale, 1)``), with the tangent frame from the
  ``tangent`` attribute (xyz and the bitangent sign w, as glTF's TANGENT; ``tangents`` computes
  one from the uvs when the mesh has none);
- occlusion: ``1 + occlusion_strength (texel.r - 1)``; emissive: ``factors.emissive`` x the
  emissive texture (sRGB);
- alpha: ``factors.alpha_mode`` OPAQUE (alpha 1), MASK (discarded below ``alpha_cutoff``, else
  alpha 1) or BLEND (the base colour's alpha); back faces flip the normal (draw with
  ``cull="none"`` for glTF's doubleSided).

Programs:
    ``program``: every texture, attributes ``position``, ``normal``, ``uv``, ``tangent`` (x, y, z,
    w) and ``color`` (RGBA); ``attributes(...)`` fills the missing ones.
    ``program_untextured``: factors only, attributes ``position`` and ``normal`` (any mesh).
Uniforms: ``uniforms(model, view, projection, lights, factors, textures, environment=...)``, or
``from_material(material, model, view, projection, lights, environment=...)``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, NamedTuple, Optional, Sequence

import numpy as np

import pyraster as pr
from pyraster import environment as _environment
from pyraster import lighting as _lighting
from pyraster.environment import ROUGH_LEVELS
from pyraster.shaders.blinn_phong import spot_falloff

PI = math.pi
ALPHA_MIN = 1e-3  # smallest alpha = roughness**2 (see the module's docstring)
OPAQUE, MASK, BLEND = 0, 1, 2
ALPHA_MODES = {"OPAQUE": OPAQUE, "MASK": MASK, "BLEND": BLEND}
DEFAULT_ROUGHNESS = 0.5  # for meshes without a material (``--shader pbr`` on any mesh)
TEXTURES = ("base_color_texture", "metallic_roughness_texture", "normal_texture",
            "occlusion_texture", "emissive_texture")


@dataclasses.dataclass(frozen=True)
class Factors:
    """The material's numbers, one struct uniform (``u.factors`` in the shaders): glTF's factors
    plus the ambient light. Fields are floats (ints for ``alpha_mode``) whatever is given, as a
    uniform's type is part of the compiled variant."""
    base_color: tuple = (1.0, 1.0, 1.0, 1.0)  # linear RGBA
    metallic: float = 1.0
    roughness: float = 1.0
    normal_scale: float = 1.0
    occlusion_strength: float = 1.0
    emissive: tuple = (0.0, 0.0, 0.0)  # linear RGB
    alpha_mode: int = OPAQUE
    alpha_cutoff: float = 0.5
    ambient: tuple = (0.03, 0.03, 0.03)  # linear RGB: a constant environment

    def __post_init__(self) -> None:
        def floats(name, n):
            try:
                vals = tuple(float(x) for x in getattr(self, name))
            except TypeError:
                raise TypeError(f"Factors.{name} must be {n} numbers, got {getattr(self, name)!r}") from None
            if len(vals) != n or not all(math.isfinite(x) for x in vals):
                raise ValueError(f"Factors.{name} must be {n} finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, vals)

        floats("base_color", 4)
        floats("emissive", 3)
        floats("ambient", 3)
        for name in ("metallic", "roughness", "normal_scale", "occlusion_strength", "alpha_cutoff"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(x):
                raise ValueError(f"Factors.{name} must be a finite number, got {x!r}")
            object.__setattr__(self, name, float(x))
        for name in ("metallic", "roughness"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"Factors.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if self.alpha_mode not in (OPAQUE, MASK, BLEND):
            raise ValueError(f"Factors.alpha_mode must be OPAQUE, MASK or BLEND (0, 1, 2), got "
                             f"{self.alpha_mode!r}")
        object.__setattr__(self, "alpha_mode", int(self.alpha_mode))


# ----------------------------------------------------------------------------------------------
# The BRDF (appendix B), and the lights


def heaviside(x):
    """X(x): 1 where x > 0, else 0."""
    return 1.0 if x > 0.0 else 0.0


def distribution_ggx(n_dot_h, alpha):
    """D: the Trowbridge-Reitz (GGX) microfacet distribution."""
    a2 = alpha * alpha
    return a2 * heaviside(n_dot_h) / (PI * (n_dot_h * n_dot_h * (a2 - 1.0) + 1.0) ** 2)


def visibility_smith(n_dot_l, n_dot_v, h_dot_l, h_dot_v, alpha):
    """V: Smith's height-correlated masking-shadowing G divided by 4 |n.l| |n.v|."""
    a2 = alpha * alpha
    vl = heaviside(h_dot_l) / (abs(n_dot_l) + math.sqrt(a2 + (1.0 - a2) * n_dot_l * n_dot_l))
    vv = heaviside(h_dot_v) / (abs(n_dot_v) + math.sqrt(a2 + (1.0 - a2) * n_dot_v * n_dot_v))
    return vl * vv


def brdf(n, l, v, base, metallic, roughness):
    """f(l, v), RGB: glTF's metallic-roughness BRDF for unit vectors n, l, v (vec3) and the
    linear base colour ``base`` (vec3)."""
    h = pr.normalize(l + v)
    n_dot_l, n_dot_v = pr.dot(n, l), pr.dot(n, v)
    n_dot_h, v_dot_h = pr.dot(n, h), pr.dot(v, h)
    alpha = max(roughness * roughness, ALPHA_MIN)
    specular_brdf = (visibility_smith(n_dot_l, n_dot_v, pr.dot(h, l), v_dot_h, alpha)
                     * distribution_ggx(n_dot_h, alpha))
    diffuse_brdf = base * (1.0 / PI)
    schlick = (1.0 - abs(v_dot_h)) ** 5  # Schlick's Fresnel weight
    metal_brdf = specular_brdf * (base + (1.0 - base) * schlick)  # conductor_fresnel, f0 = base
    dielectric_brdf = pr.mix(diffuse_brdf, pr.vec3(specular_brdf), 0.04 + 0.96 * schlick)  # ior 1.5
    return pr.mix(dielectric_brdf, metal_brdf, metallic)


def equirect(d):
    """The (s, t) of unit direction ``d`` (world space) in an equirectangular environment map
    (``pyraster.environment``: s the longitude, 0.5 towards -z; t = 1 the zenith)."""
    return pr.vec2(0.5 + math.atan2(d.x, -d.z) * (0.5 / PI),
                   0.5 + math.asin(min(max(d.y, -1.0), 1.0)) * (1.0 / PI))


def image_light(n, v, base, metallic, roughness, env, env_map, brdf_lut):
    """Light from the environment reflected towards ``v`` (unit vectors, eye space), by the
    split sum (``pyraster.environment``)::

        E_spec   = F0 A(n.v, roughness) + B(n.v, roughness),  F0 = mix(0.04, base, metallic)
        specular = L_prefiltered(r, roughness) E_spec,  r = reflect(-v, n)
        diffuse  = base (1 - metallic) (1 - E_spec(0.04)) E(n) / pi

    The diffuse lobe gets what the dielectric's specular lobe leaves (albedo scaling), so a white
    material in a white furnace reflects at most what it receives at every view angle. Zero
    when the environment's intensity is 0 (no image-based light), without sampling."""
    if env.intensity <= 0.0:
        return pr.vec3(0.0)
    m = pr.vec4(env.rotation @ n, 1.0)
    irradiance = pr.vec3(pr.dot(m, env.irradiance_r @ m), pr.dot(m, env.irradiance_g @ m),
                         pr.dot(m, env.irradiance_b @ m))
    prefiltered = pr.texture_lod(env_map, equirect(env.rotation @ pr.reflect(-v, n)),
                                 roughness * ROUGH_LEVELS).rgb
    ab = pr.texture_lod(brdf_lut, pr.vec2(max(pr.dot(n, v), 0.0), roughness), 0.0)
    e_specular = pr.mix(pr.vec3(0.04), base, metallic) * ab.r + ab.g
    e_dielectric = 0.04 * ab.r + ab.g
    diffuse = base * ((1.0 - metallic) * (1.0 - e_dielectric)) * irradiance
    return (diffuse + prefiltered * e_specular) * env.intensity


def shade(p_eye, n, base, metallic, roughness, occlusion, emissive, ambient, lighting,
          env, env_map, brdf_lut):
    """Linear RGB of a point ``p_eye`` with unit normal ``n`` (eye space): the lights through
    ``brdf``, plus ``ambient * base * occlusion``, the environment's light through
    ``image_light`` times ``occlusion``, and ``emissive`` (the module's docstring)."""
    if lighting.local_viewer != 0:
        v = pr.normalize(-p_eye)  # towards the eye, at the origin of eye space
    else:
        v = pr.vec3(0.0, 0.0, 1.0)
    c = (ambient * base * occlusion + emissive
         + image_light(n, v, base, metallic, roughness, env, env_map, brdf_lut) * occlusion)
    for i in range(lighting.num_lights):
        light = lighting.lights[i]
        lp = light.position
        color = light.color
        if lp.w == 0.0:
            l = pr.normalize(lp.xyz)  # directional: w = 0, (x, y, z) points to the light
        else:
            l = pr.normalize(lp.xyz / lp.w - p_eye)  # point light, or a spot: its cone
            if lighting.has_spots != 0:
                color = color * spot_falloff(light, l)
        n_dot_l = pr.dot(n, l)
        if n_dot_l > 0.0:
            c = c + PI * brdf(n, l, v, base, metallic, roughness) * color * n_dot_l
    return c


def output_alpha(alpha, factors):
    """glTF's alphaMode: -1 for a fragment to discard (MASK below the cutoff), else the alpha."""
    if factors.alpha_mode == MASK:
        return -1.0 if alpha < factors.alpha_cutoff else 1.0
    if factors.alpha_mode == BLEND:
        return alpha
    return 1.0


# ----------------------------------------------------------------------------------------------
# The programs


@pr.vertex
def vs(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    t_eye = pr.mat3(u.model_view) @ a.tangent.xyz  # a direction on the surface: by model_view
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye, t_eye=t_eye, t_sign=a.tangent.w,
                                 uv=a.uv, color=a.color)


@pr.fragment
def fs(v, u, dv, gl_FrontFacing):
    m = u.factors
    base = m.base_color * v.color * pr.texture_grad(u.base_color_texture, v.uv, dv.dx.uv, dv.dy.uv)
    mr = pr.texture_grad(u.metallic_roughness_texture, v.uv, dv.dx.uv, dv.dy.uv)
    metallic = m.metallic * mr.b
    roughness = m.roughness * mr.g
    occlusion = 1.0 + m.occlusion_strength * (
        pr.texture_grad(u.occlusion_texture, v.uv, dv.dx.uv, dv.dy.uv).r - 1.0)
    emissive = m.emissive * pr.texture_grad(u.emissive_texture, v.uv, dv.dx.uv, dv.dy.uv).rgb

    # The tangent frame (t, b, n), made orthonormal per pixel; flipped on back faces.
    side = 1.0 if gl_FrontFacing else -1.0
    n = pr.normalize(v.n_eye)
    t = pr.normalize(v.t_eye - n * pr.dot(n, v.t_eye))
    b = pr.cross(n, t) * (side if v.t_sign >= 0.0 else -side)
    n, t = n * side, t * side
    tn = pr.texture_grad(u.normal_texture, v.uv, dv.dx.uv, dv.dy.uv).xyz * 2.0 - 1.0
    tn = pr.vec3(tn.xy * m.normal_scale, tn.z)
    n = pr.normalize(t * tn.x + b * tn.y + n * tn.z)

    alpha = output_alpha(base.a, m)
    if alpha < 0.0:
        return None  # MASK: below the cutoff
    c = shade(v.p_eye, n, base.rgb, metallic, roughness, occlusion, emissive, pr.vec3(m.ambient),
              u.lighting, u.environment, u.environment_map, u.brdf_lut)
    return pr.vec4(c, alpha)


@pr.vertex
def vs_untextured(a, u):
    p_obj = pr.vec4(a.position, 1.0)
    pos_clip = u.mvp @ p_obj
    p_eye = (u.model_view @ p_obj).xyz
    n_eye = u.normal_matrix @ a.normal
    return pos_clip, pr.varyings(p_eye=p_eye, n_eye=n_eye)


@pr.fragment
def fs_untextured(v, u, gl_FrontFacing):
    m = u.factors
    n = pr.normalize(v.n_eye)
    if not gl_FrontFacing:
        n = -n
    base = pr.vec4(m.base_color)
    alpha = output_alpha(base.a, m)
    if alpha < 0.0:
        return None
    c = shade(v.p_eye, n, base.rgb, m.metallic, m.roughness, 1.0, pr.vec3(m.emissive),
              pr.vec3(m.ambient), u.lighting, u.environment, u.environment_map, u.brdf_lut)
    return pr.vec4(c, alpha)


program = pr.Program(vs, fs)
program_untextured = pr.Program(vs_untextured, fs_untextured)


# ----------------------------------------------------------------------------------------------
# The Python side: uniforms, textures from a material, attributes


class EnvironmentLight(NamedTuple):
    """The numbers of an environment as the shaders read them (``u.environment``)."""
    rotation: np.ndarray  # 3x3: eye space to the environment's (world) space
    irradiance_r: np.ndarray  # 4x4 each: E(n) / pi = (n, 1) . (M (n, 1)), per channel
    irradiance_g: np.ndarray
    irradiance_b: np.ndarray
    intensity: float


def environment_uniforms(environment, view) -> dict:
    """``environment``, ``environment_map`` and ``brdf_lut``: what ``image_light`` reads of a
    ``pyraster.environment.Environment`` (None: no image-based light) seen through ``view``."""
    env = _environment.none() if environment is None else environment
    if not isinstance(env, _environment.Environment):
        raise TypeError(f"environment must be a pyraster.environment.Environment or None, got "
                        f"{type(environment).__name__}")
    r = np.asarray(view, np.float64)[:3, :3]
    u_, _, vt = np.linalg.svd(r)  # the view's rotation (a scale, if any, left out)
    rot = (u_ @ vt).T  # its inverse: eye to world
    irr = env.irradiance
    return {"environment": EnvironmentLight(rot, irr[0], irr[1], irr[2], float(env.intensity)),
            "environment_map": env.specular, "brdf_lut": _environment.brdf_lut()}


def uniforms(model, view, projection, lights=(), factors: Optional[Factors] = None,
             textures: Optional[Mapping[str, Any]] = None, environment=None, **options) -> dict:
    """The uniforms of ``program`` (with ``textures``) or ``program_untextured`` (without).

    ``factors``: a ``Factors`` (default: white, metallic 1, roughness 1, glTF's defaults);
    ``textures``: name (``TEXTURES``) -> ``pyraster.Texture``; missing ones are the neutral
    1x1 texture of each (white; a flat normal). ``environment``: a
    ``pyraster.environment.Environment`` lighting the surface (None: none). ``options``:
    ``viewer``, ``lights_in`` (``pyraster.lighting.uniforms``)."""
    u = _lighting.uniforms(model, view, projection, lights, **options)
    factors = Factors() if factors is None else factors
    if not isinstance(factors, Factors):
        raise TypeError(f"factors must be a pyraster.shaders.pbr.Factors, got {type(factors).__name__}")
    u["factors"] = factors
    u.update(environment_uniforms(environment, view))
    if textures is not None:
        unknown = set(textures) - set(TEXTURES)
        if unknown:
            raise ValueError(f"unknown texture name(s) {sorted(unknown)}; the set reads {list(TEXTURES)}")
        for name in TEXTURES:
            tex = textures.get(name)
            u[name] = _neutral(name) if tex is None else tex
    return u


_NEUTRAL: dict[str, pr.Texture] = {}


def _neutral(name: str) -> pr.Texture:
    """A 1x1 texture that leaves its factor as it is (for the normal map exactly (0, 0, 1), which
    no 8-bit texel encodes). Filtered and wrapped as ``texture_of``'s, so that it has the spec
    (the compiled sampler) of a 1x1 image: each combination of specs is a kernel variant."""
    if name not in _NEUTRAL:
        texel = [0.5, 0.5, 1.0] if name == "normal_texture" else [1.0, 1.0, 1.0]
        _NEUTRAL[name] = pr.Texture(np.array([[texel]], np.float32), filter="linear", mipmap=True,
                                    wrap="repeat")
    return _NEUTRAL[name]


_BUILT: dict[tuple[int, bool], tuple[np.ndarray, pr.Texture]] = {}  # id(image), srgb -> (it, texture)


def texture_of(image, srgb: bool) -> pr.Texture:
    """A mipmapped, repeating, trilinear ``Texture`` of a material's image (HxWx3/4 uint8),
    built once per image object (kept while the image is; at most 64 remembered)."""
    if isinstance(image, pr.Texture):
        return image
    got = _BUILT.get((id(image), srgb))
    if got is not None and got[0] is image:
        return got[1]
    tex = pr.Texture(np.asarray(image), filter="linear", mipmap=True, wrap="repeat", srgb=srgb)
    if len(_BUILT) >= 64:
        _BUILT.pop(next(iter(_BUILT)))
    _BUILT[(id(image), srgb)] = (image, tex)
    return tex


def as_srgb(texture: pr.Texture) -> pr.Texture:
    """An image texture read as sRGB: ``texture`` itself if it is one, else the same texels
    (rounded to 8 bits, as an image file holds them) with the same filter, mipmaps and wrap
    modes, made with ``srgb=True`` (built once per texture)."""
    if texture.srgb:
        return texture
    got = _BUILT.get((id(texture), True))
    if got is not None and got[0] is texture:
        return got[1]
    texels = np.rint(np.clip(texture.level(0), 0.0, 1.0) * 255.0).astype(np.uint8)
    tex = pr.Texture(texels, filter=texture.filter, mipmap=texture.mipmap, wrap=texture.wrap,
                     dims=texture.dims, srgb=True)
    if len(_BUILT) >= 64:
        _BUILT.pop(next(iter(_BUILT)))
    _BUILT[(id(texture), True)] = (texture, tex)
    return tex


def factors_of(material, ambient: Sequence[float] = (0.03, 0.03, 0.03)) -> Factors:
    """The ``Factors`` of a glTF-like material object (attributes ``base_color_factor``,
    ``metallic_factor``, ``roughness_factor``, ``normal_scale``, ``occlusion_strength``,
    ``emissive_factor``, ``alpha_mode`` "OPAQUE" / "MASK" / "BLEND", ``alpha_cutoff``)."""
    mode = getattr(material, "alpha_mode", "OPAQUE")
    if mode not in ALPHA_MODES:
        raise ValueError(f"material alpha_mode must be one of {list(ALPHA_MODES)}, got {mode!r}")
    return Factors(base_color=tuple(material.base_color_factor), metallic=material.metallic_factor,
                   roughness=material.roughness_factor, normal_scale=material.normal_scale,
                   occlusion_strength=material.occlusion_strength,
                   emissive=tuple(material.emissive_factor), alpha_mode=ALPHA_MODES[mode],
                   alpha_cutoff=material.alpha_cutoff, ambient=tuple(ambient))


def from_material(material, model, view, projection, lights=(), ambient=(0.03, 0.03, 0.03),
                  environment=None, **options) -> dict:
    """The uniforms of ``program`` for a glTF-like material object (duck-typed: the fields of
    ``factors_of`` and the images ``base_color_texture``, ``metallic_roughness_texture``,
    ``normal_texture``, ``occlusion_texture``, ``emissive_texture``, each an (H, W, 3 or 4) uint8
    array or None). Base-colour and emissive images are sRGB (glTF's rule), the others linear.
    Draw with ``cull="none"`` when ``material.double_sided``, else ``cull="back"``."""
    textures = {}
    for name in TEXTURES:
        image = getattr(material, name, None)
        if image is not None:
            textures[name] = texture_of(image, srgb=name in ("base_color_texture", "emissive_texture"))
    return uniforms(model, view, projection, lights, factors_of(material, ambient), textures,
                    environment, **options)


def tangents(positions, normals, uvs, faces) -> np.ndarray:
    """(n, 4) per-vertex tangents from the uvs, as glTF's TANGENT: xyz along increasing u,
    orthogonal to the normal, w = +1 or -1 the handedness of (t, b, n) with b along increasing v.

    Each triangle's tangent and bitangent (solving its edges against its uv differences) are
    summed at its corners, then made orthogonal to the vertex normal. Corners of triangles with
    degenerate uvs get any unit vector orthogonal to the normal."""
    p = np.asarray(positions, np.float64)
    nrm = np.asarray(normals, np.float64)
    uv = np.asarray(uvs, np.float64)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    if p.ndim != 2 or p.shape[1] != 3 or nrm.shape != p.shape or uv.shape != (len(p), 2):
        raise ValueError(f"tangents needs (n, 3) positions and normals and (n, 2) uvs, got "
                         f"{p.shape}, {nrm.shape}, {uv.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(p)):
        raise ValueError(f"faces index outside the {len(p)} vertices")
    e1, e2 = p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]
    d1, d2 = uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    r = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    t_face = (e1 * d2[:, 1:] - e2 * d1[:, 1:]) * r
    b_face = (e2 * d1[:, :1] - e1 * d2[:, :1]) * r
    t, b = np.zeros_like(p), np.zeros_like(p)
    for k in range(3):
        np.add.at(t, f[:, k], t_face)
        np.add.at(b, f[:, k], b_face)
    n = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    t = t - n * np.sum(n * t, axis=1, keepdims=True)
    length = np.linalg.norm(t, axis=1, keepdims=True)
    other = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    fallback = np.cross(n, other)
    t = np.where(length > 1e-12, t / np.maximum(length, 1e-300), fallback /
                 np.linalg.norm(fallback, axis=1, keepdims=True))
    w = np.where(np.sum(np.cross(n, t) * b, axis=1) < 0.0, -1.0, 1.0)
    return np.column_stack([t, w])


def attributes(positions, normals, faces, uvs=None, tangents_=None, colors=None) -> dict:
    """Every attribute ``program`` reads: the given ones, and for the missing ones uvs of 0,
    tangents from the uvs (``tangents``), white vertex colours (RGB gets alpha 1)."""
    p = np.asarray(positions, np.float64)
    n = len(p)
    uv = np.zeros((n, 2)) if uvs is None else np.asarray(uvs, np.float64)
    if tangents_ is None:
        tan = tangents(p, normals, uv, faces)
    else:
        tan = np.asarray(tangents_, np.float64)
        if tan.shape != (n, 4):
            raise ValueError(f"tangents must be (n, 4) (xyz and the handedness w), got {tan.shape}")
    if colors is None:
        col = np.ones((n, 4))
    else:
        col = np.asarray(colors, np.float64)
        if col.ndim == 2 and col.shape[1] == 3:
            col = np.column_stack([col, np.ones(n)])
    return {"position": p, "normal": np.asarray(normals, np.float64), "uv": uv, "tangent": tan,
            "color": col}
