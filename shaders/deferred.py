"""Deferred shading: a G-buffer pass, then the lighting of many point lights in a full-screen pass.

1. G-buffer: the scene drawn once with ``fs_gbuffer`` writing two render targets, ``albedo``
   (rgba32f: the base colour) and ``n_eye`` (rgb32f: the unit normal in eye coordinates), and
   the depth attachment (float32 window depth).
2. Lighting: ``pr.fullscreen`` with ``fs_lighting`` reads the three as render textures (in place,
   "nearest"), rebuilds each pixel's eye-space position from its depth with the inverse
   projection, and sums every light: the cost is per pixel and light, not per triangle and light.

The lighting model (``shade_points``) is Blinn-Phong with N point lights, each fading to zero at
its ``radius``: ``att = max(0, 1 - d / radius)^2``,
``c = base * (ka + sum kd max(0, n.l) att light) + sum ks max(0, n.h)^shininess att light``,
clamped to [0, 1]. ``forward_program`` evaluates the very same function per fragment in one pass:
the two images agree within 1/255 (tests/test_deferred.py), the G-buffer's float32 storage of the
normal and depth being the only difference.
"""
import numpy as np

import pyraster as pr
from pyraster import scene
from pyraster.shaders import phong


def shade_points(p_eye, n, base, u):
    """RGB of eye-space point ``p_eye`` with unit normal ``n`` and colour ``base`` under the point
    lights ``u.light_pos`` (3N,: x, y, z of each, eye space) and ``u.light_color`` (3N,)."""
    v = pr.normalize(-p_eye)  # towards the eye
    diffuse = pr.vec3(u.ka, u.ka, u.ka)
    specular = pr.vec3(0.0, 0.0, 0.0)
    # flat arrays: a row of an (N, 3) one would be a new array view per light and pixel (10x slower)
    for i in range(u.light_pos.shape[0] // 3):
        lp = pr.vec3(u.light_pos[3 * i], u.light_pos[3 * i + 1], u.light_pos[3 * i + 2])
        lc = pr.vec3(u.light_color[3 * i], u.light_color[3 * i + 1], u.light_color[3 * i + 2])
        to_light = lp - p_eye
        d = pr.length(to_light)
        fade = max(1.0 - d / u.light_radius, 0.0)
        l = to_light / d
        n_dot_l = pr.dot(n, l)
        if n_dot_l > 0.0 and fade > 0.0:
            att = fade * fade
            s = max(pr.dot(n, pr.normalize(l + v)), 0.0)
            diffuse = diffuse + lc * (u.kd * n_dot_l * att)
            specular = specular + lc * (u.ks * s ** u.shininess * att)
    return pr.clamp(base * diffuse + specular, 0.0, 1.0)


@pr.fragment
def fs_forward(v, u):
    return pr.vec4(shade_points(v.p_eye, pr.normalize(v.n_eye), v.base, u), 1.0)


@pr.fragment(outputs=("albedo", "n_eye"))
def fs_gbuffer(v, u):
    return pr.vec4(v.base, 1.0), pr.normalize(v.n_eye)


@pr.fragment
def fs_lighting(v, u):
    z_w = pr.texture(u.depth, v.uv).x  # window depth in [0, 1]
    if z_w >= 1.0:
        return u.background  # nothing drawn here
    q = u.inv_proj @ pr.vec4(v.uv * 2.0 - 1.0, z_w * 2.0 - 1.0, 1.0)  # NDC -> eye, homogeneous
    p_eye = q.xyz / q.w
    n = pr.normalize(pr.texture(u.n_eye, v.uv).xyz)
    base = pr.texture(u.albedo, v.uv).rgb
    return pr.vec4(shade_points(p_eye, n, base, u), 1.0)


forward_program = pr.Program(phong.vs, fs_forward)
gbuffer_program = pr.Program(phong.vs, fs_gbuffer)
BACKGROUND = (0.05, 0.05, 0.08, 1.0)


def lights(n: int = 32, seed: int = 0, view=None):
    """(positions (n, 3) in eye space, colours (n, 3)): point lights scattered over the floor of
    ``shadow.default_scene`` at heights 0.3 to 1.5."""
    rng = np.random.default_rng(seed)
    world = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(0.3, 1.5, n), rng.uniform(-4, 4, n)])
    colors = rng.uniform(0.2, 1.0, (n, 3)) * 0.6
    view = np.eye(4) if view is None else view
    return world @ view[:3, :3].T + view[:3, 3], colors


def light_uniforms(view, n_lights: int = 32, radius: float = 3.0):
    pos, col = lights(n_lights, view=view)
    return {"light_pos": pos.ravel(), "light_color": col.ravel(), "light_radius": float(radius),
            "ka": 0.08, "kd": 0.8, "ks": 0.4, "shininess": 32.0}


def draws(objects, view, proj):
    """(mesh, uniforms of ``phong.vs``) of each object."""
    for mesh, model, color, _ in objects:
        mv = view @ model
        yield mesh, {"mvp": proj @ mv, "model_view": mv, "normal_matrix": scene.normal_matrix(mv),
                     "base_color": tuple(color)}


def forward(width, height, objects, view, proj, n_lights=32):
    """One pass: every object lit by every light per fragment (rgba8)."""
    fb = pr.Framebuffer(width, height).clear(BACKGROUND)
    lu = light_uniforms(view, n_lights)
    for mesh, u in draws(objects, view, proj):
        pr.draw(fb, forward_program, {"position": mesh.positions, "normal": mesh.normals}, mesh.faces,
                dict(u, **lu), cull="back")
    return fb


def gbuffer(width, height, objects, view, proj, gb=None):
    """Pass 1: albedo, eye-space normal and depth (into ``gb``, cleared, when given)."""
    if gb is None:
        gb = pr.Framebuffer(width, height, attachments={"albedo": "rgba32f", "n_eye": "rgb32f"})
    else:
        gb.clear()
    for mesh, u in draws(objects, view, proj):
        pr.draw(gb, gbuffer_program, {"position": mesh.positions, "normal": mesh.normals}, mesh.faces, u,
                cull="back")
    return gb


def lighting(gb, view, proj, n_lights=32, out=None, background=BACKGROUND):
    """Pass 2: the full-screen lighting of the G-buffer ``gb`` (into a new rgba8 framebuffer, or
    ``out``)."""
    out = pr.Framebuffer(gb.width, gb.height, depth=None) if out is None else out
    pr.fullscreen(out, fs_lighting, lighting_uniforms(gb, view, proj, n_lights, background))
    return out


def lighting_uniforms(gb, view, proj, n_lights=32, background=BACKGROUND) -> dict:
    """The lighting pass's uniforms: the G-buffer's attachments as textures, the lights."""
    return dict(light_uniforms(view, n_lights), depth=gb.texture("depth", filter="nearest"),
                n_eye=gb.texture("n_eye", filter="nearest"), albedo=gb.texture("albedo", filter="nearest"),
                inv_proj=np.linalg.inv(proj), background=tuple(background))


def render(width=320, height=240, n_lights=32):
    """Deferred shading of ``shadow.default_scene`` from its camera: (G-buffer, lit image)."""
    from pyraster.shaders import shadow

    view, proj = shadow.camera(width, height)
    objects = shadow.default_scene()
    gb = gbuffer(width, height, objects, view, proj)
    return gb, lighting(gb, view, proj, n_lights)
