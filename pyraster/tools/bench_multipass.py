"""Bench rows of multi-pass frames (``python -m pyraster.bench --rows shadow,deferred``):
pyraster against the same passes in llvmpipe with equivalent GLSL.

    shadow    ``shaders.shadow``'s scene (two spheres of 5,120 triangles, a box, a floor): two
              depth-only passes into 2048^2 shadow maps (orthographic and perspective), then the lit
              pass at the frame size sampling both as shadow samplers (nearest comparison, slope-
              scaled bias). llvmpipe: depth textures (24-bit) attached to FBOs, sampler2DShadow.
    deferred  the same scene: a G-buffer pass (albedo rgba32f, eye-space normal rgb32f, depth)
              and a full-screen pass lighting it with 32 point lights (``shaders.deferred``).
              llvmpipe: an FBO of two float textures and a depth texture, then a full-screen
              triangle reading them with ``texture`` (nearest).

A frame is every pass, clears included, and the final colour image in numpy (llvmpipe: read
back). Frame sizes: the bench's ``--size`` wide, 3/4 of it high.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

import pyraster as pr

SHADOW_MAP = 2048
N_LIGHTS = 32
CLEAR = (0.0, 0.0, 0.0, 0.0)  # as the bench's: coverage is alpha > 0

GL_DEPTH_VS = """
#version 330
uniform mat4 mvp;
in vec3 in_position;
void main() { gl_Position = mvp * vec4(in_position, 1.0); }
"""
GL_DEPTH_FS = "#version 330\nvoid main() {}\n"
GL_LIT_VS = """
#version 330
uniform mat4 model, view_proj;
in vec3 in_position, in_normal;
out vec3 v_p, v_n;
void main() {
    v_p = (model * vec4(in_position, 1.0)).xyz;
    v_n = mat3(model) * in_normal;
    gl_Position = view_proj * vec4(v_p, 1.0);
}
"""
GL_LIT_FS = """
#version 330
uniform sampler2DShadow dir_map, spot_map;
uniform mat4 dir_vp, spot_vp;
uniform vec3 dir_l, dir_color, spot_pos, spot_axis, spot_color, ambient, color;
uniform float dir_texel, spot_texel, spot_cos, bias_const, bias_slope;
in vec3 v_p, v_n;
out vec4 f_color;
float visibility(sampler2DShadow m, mat4 vp, vec3 p, vec3 n, vec3 l, float texel) {
    float c = max(dot(n, l), 1e-3);
    float t = min(sqrt(1.0 - c * c) / c, 10.0);
    vec4 q = vp * vec4(p + l * ((bias_const + bias_slope * t) * texel), 1.0);
    return texture(m, q.xyz / q.w * 0.5 + 0.5);
}
void main() {
    vec3 n = normalize(v_n);
    float ndl = dot(n, dir_l);
    float vd = ndl > 0.0 ? visibility(dir_map, dir_vp, v_p, n, dir_l, dir_texel) : 0.0;
    vec3 tl = spot_pos - v_p;
    vec3 l = normalize(tl);
    float nsl = dot(n, l);
    float vs = 0.0;
    if (nsl > 0.0 && dot(-l, spot_axis) > spot_cos)
        vs = visibility(spot_map, spot_vp, v_p, n, l, spot_texel * dot(-tl, spot_axis));
    vec3 light = ambient + dir_color * (max(ndl, 0.0) * vd) + spot_color * (max(nsl, 0.0) * vs);
    f_color = vec4(clamp(color * light, 0.0, 1.0), 1.0);
}
"""
GL_GBUFFER_VS = """
#version 330
uniform mat4 mvp, model_view;
uniform mat3 normal_matrix;
uniform vec3 base_color;
in vec3 in_position, in_normal;
out vec3 v_n, v_base;
void main() {
    gl_Position = mvp * vec4(in_position, 1.0);
    v_n = normal_matrix * in_normal;
    v_base = base_color;
}
"""
GL_GBUFFER_FS = """
#version 330
in vec3 v_n, v_base;
layout(location = 0) out vec4 albedo;
layout(location = 1) out vec3 n_eye;
void main() { albedo = vec4(v_base, 1.0); n_eye = normalize(v_n); }
"""
GL_FULLSCREEN_VS = """
#version 330
in vec2 in_position;
out vec2 v_uv;
void main() { v_uv = 0.5 * (in_position + 1.0); gl_Position = vec4(in_position, 0.0, 1.0); }
"""
GL_LIGHTING_FS = f"""
#version 330
uniform sampler2D depth, n_eye, albedo;
uniform mat4 inv_proj;
uniform vec3 light_pos[{N_LIGHTS}], light_color[{N_LIGHTS}];
uniform float light_radius, ka, kd, ks, shininess;
uniform vec4 background;
in vec2 v_uv;
out vec4 f_color;
void main() {{
    float z_w = texture(depth, v_uv).x;
    if (z_w >= 1.0) {{ f_color = background; return; }}
    vec4 q = inv_proj * vec4(v_uv * 2.0 - 1.0, z_w * 2.0 - 1.0, 1.0);
    vec3 p = q.xyz / q.w;
    vec3 n = normalize(texture(n_eye, v_uv).xyz);
    vec3 base = texture(albedo, v_uv).rgb;
    vec3 v = normalize(-p);
    vec3 diffuse = vec3(ka), specular = vec3(0.0);
    for (int i = 0; i < {N_LIGHTS}; i++) {{
        vec3 tl = light_pos[i] - p;
        float d = length(tl);
        float fade = max(1.0 - d / light_radius, 0.0);
        vec3 l = tl / d;
        float ndl = dot(n, l);
        if (ndl > 0.0 && fade > 0.0) {{
            float att = fade * fade;
            float s = max(dot(n, normalize(l + v)), 0.0);
            diffuse += light_color[i] * (kd * ndl * att);
            specular += light_color[i] * (ks * pow(s, shininess) * att);
        }}
    }}
    f_color = vec4(clamp(base * diffuse + specular, 0.0, 1.0), 1.0);
}}
"""


@dataclass
class MultiPassScene:
    """A bench row of several passes: frame factories for both renderers (each returns a
    function drawing one frame and returning the (H, W, 4) uint8 image, row 0 at the top)."""
    name: str
    triangles: int  # per frame, over all passes
    width: int
    height: int
    pyraster: Callable[[], Callable[[], np.ndarray]]
    gl: Callable[[Any], Callable[[], np.ndarray]]  # takes the bench's GLBench
    notes: list[str] = field(default_factory=list)


def _set_uniforms(prog, values: dict) -> None:
    """Float uniforms written while the caller holds the context (GLRenderer.set_uniforms enters
    and leaves it, which would leave none current inside a frame); square arrays are matrices,
    numpy's rows -> GL's columns."""
    for name, v in values.items():
        if name in prog:
            a = np.asarray(v, np.float32)
            square = a.ndim == 2 and a.shape[0] == a.shape[1]
            prog[name].write(np.ascontiguousarray(a.T if square else a).tobytes())


def _scene_triangles(objects) -> int:
    return sum(len(m.faces) for m, *_ in objects)


def shadow_scene(size: int) -> MultiPassScene:
    from pyraster.shaders import shadow

    w, h = size, size * 3 // 4
    objects = shadow.default_scene()
    lights = (shadow.Directional(), shadow.Spot())
    view, proj = shadow.camera(w, h)
    vps = [light.matrices(SHADOW_MAP)[0] for light in lights]

    def pyraster_frame():
        maps = [pr.Framebuffer(SHADOW_MAP, SHADOW_MAP, depth="float32") for _ in lights]
        fb = pr.Framebuffer(w, h, depth="depth24", attachments={"shadow": "rg32f"})
        u = shadow.lit_uniforms(proj @ view, maps, lights, SHADOW_MAP)

        def frame():
            for m, vp in zip(maps, vps):
                shadow.shadow_map(objects, vp, SHADOW_MAP, fb=m)
            fb.clear(CLEAR)
            shadow.lit_pass(fb, objects, u)
            return fb.color
        return frame

    def gl_frame(gl):
        u = shadow.lit_uniforms(proj @ view, None, lights, SHADOW_MAP)
        return _gl_shadow_frame(gl, objects, vps, u, w, h)

    n = _scene_triangles(objects)
    return MultiPassScene("shadow", 3 * n, w, h, pyraster_frame, gl_frame,
                          [f"2 depth passes at {SHADOW_MAP}^2 + lit pass; {n} triangles a pass"])


def _gl_shadow_frame(gl, objects, vps, u, w, h):
    import moderngl

    r = gl.renderer(w, h, 1)
    ctx = r.ctx
    with ctx:
        ctx.error  # noqa: B018 - reading it clears a stale GL error, which depth_texture() would report
        maps, fbos = [], []
        for _ in vps:
            t = ctx.depth_texture((SHADOW_MAP, SHADOW_MAP))
            t.compare_func = "<="
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            t.repeat_x = t.repeat_y = False
            maps.append(t)
            fbos.append(ctx.framebuffer(depth_attachment=t))
        depth_prog = r.program(GL_DEPTH_VS, GL_DEPTH_FS)
        lit_prog = r.program(GL_LIT_VS, GL_LIT_FS)
    vaos = [(r.prepare(depth_prog, {"in_position": m.positions}, m.faces),
             r.prepare(lit_prog, {"in_position": m.positions, "in_normal": m.normals}, m.faces), model, col)
            for m, model, col, _ in objects]
    rest = {k: v for k, v in u.items() if k not in ("dir_map", "spot_map", "pcf")}
    r.set_uniforms(lit_prog, rest)
    with ctx:
        lit_prog["dir_map"].value, lit_prog["spot_map"].value = 0, 1
    out = np.empty((h, w, 4), np.uint8)

    def frame():
        with ctx:
            ctx.disable(moderngl.BLEND)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            ctx.disable(moderngl.CULL_FACE)
            for fbo, vp in zip(fbos, vps):
                fbo.use()
                fbo.clear(depth=1.0)
                for dvao, _, model, _ in vaos:
                    _set_uniforms(depth_prog, {"mvp": vp @ model})
                    dvao.vao.render(moderngl.TRIANGLES, vertices=dvao.vertices)
            r.fbo.use()
            r.fbo.clear(*CLEAR, depth=1.0)
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "back"
            maps[0].use(0)
            maps[1].use(1)
            for _, lvao, model, col in vaos:
                _set_uniforms(lit_prog, {"model": model, "color": col})
                lvao.vao.render(moderngl.TRIANGLES, vertices=lvao.vertices)
            r.fbo.read_into(out, viewport=(0, 0, w, h), components=4, alignment=1)
            return out[::-1]
    return frame


def deferred_scene(size: int) -> MultiPassScene:
    from pyraster.shaders import deferred, shadow

    w, h = size, size * 3 // 4
    objects = shadow.default_scene()
    view, proj = shadow.camera(w, h)

    def pyraster_frame():
        gb = pr.Framebuffer(w, h, attachments={"albedo": "rgba32f", "n_eye": "rgb32f"})
        out = pr.Framebuffer(w, h, depth=None)
        u = deferred.lighting_uniforms(gb, view, proj, N_LIGHTS, background=CLEAR)

        def frame():
            deferred.gbuffer(w, h, objects, view, proj, gb=gb)
            out.clear(CLEAR)
            pr.fullscreen(out, deferred.fs_lighting, u)
            return out.color
        return frame

    def gl_frame(gl):
        return _gl_deferred_frame(gl, list(deferred.draws(objects, view, proj)),
                                  _light_uniforms(deferred, view, proj), w, h)

    n = _scene_triangles(objects)
    return MultiPassScene("deferred", n + 1, w, h, pyraster_frame, gl_frame,
                          [f"G-buffer pass ({n} triangles) + full-screen pass, {N_LIGHTS} point lights"])


def _light_uniforms(deferred, view, proj) -> dict:
    u = dict(deferred.light_uniforms(view, N_LIGHTS), inv_proj=np.linalg.inv(proj), background=CLEAR)
    return dict(u, light_pos=u["light_pos"].reshape(-1, 3), light_color=u["light_color"].reshape(-1, 3))


def _gl_deferred_frame(gl, draws, lu, w, h):
    import moderngl

    r = gl.renderer(w, h, 1)
    ctx = r.ctx
    with ctx:
        ctx.error  # noqa: B018 - reading it clears a stale GL error, which texture() would report
        albedo = ctx.texture((w, h), 4, dtype="f4")
        normal = ctx.texture((w, h), 3, dtype="f4")
        depth = ctx.depth_texture((w, h))
        depth.compare_func = ""  # read the depth values, no comparison
        for t in (albedo, normal, depth):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
            t.repeat_x = t.repeat_y = False
        gfbo = ctx.framebuffer(color_attachments=[albedo, normal], depth_attachment=depth)
        gprog = r.program(GL_GBUFFER_VS, GL_GBUFFER_FS)
        lprog = r.program(GL_FULLSCREEN_VS, GL_LIGHTING_FS)
    vaos = [(r.prepare(gprog, {"in_position": m.positions, "in_normal": m.normals}, m.faces), u)
            for m, u in draws]
    tri = r.prepare(lprog, {"in_position": np.array([[-1, -1], [3, -1], [-1, 3]], np.float32)}, None)
    r.set_uniforms(lprog, lu)
    with ctx:
        lprog["depth"].value, lprog["n_eye"].value, lprog["albedo"].value = 0, 1, 2
    out = np.empty((h, w, 4), np.uint8)

    def frame():
        with ctx:
            ctx.disable(moderngl.BLEND)
            gfbo.use()
            gfbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "back"
            for vao, u in vaos:
                _set_uniforms(gprog, u)
                vao.vao.render(moderngl.TRIANGLES, vertices=vao.vertices)
            r.fbo.use()
            r.fbo.clear(*CLEAR, depth=1.0)
            ctx.disable(moderngl.DEPTH_TEST)
            depth.use(0)
            normal.use(1)
            albedo.use(2)
            tri.vao.render(moderngl.TRIANGLES, vertices=3)
            r.fbo.read_into(out, viewport=(0, 0, w, h), components=4, alignment=1)
            return out[::-1]
    return frame

