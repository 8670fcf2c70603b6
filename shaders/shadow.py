"""Shadow mapping: a directional and a spot light cast shadows of spheres and a box onto a floor.

Two passes per frame, as on a GPU:

1. for each light, a depth-only draw of the scene from the light (an orthographic projection for
   the directional light, a perspective one for the spot) into a depth attachment, the shadow map;
2. the lit pass from the camera samples both maps as shadow samplers
   (``Framebuffer.texture("depth", compare="lequal")``, no copy): a surface point is lit by a
   light where its depth seen from that light is not farther than the map's.

Slope-scaled depth bias: the point is moved towards the light by
``(bias_const + bias_slope * tan(theta)) * texel`` before the lookup, ``theta`` the angle between
the normal and the light and ``texel`` a shadow-map texel's width in world units at that point.
The map holds the depth at texel centres, and a receiver up to ~0.7 texel from one differs from
it by up to 0.7 * texel * tan(theta) (and PCF's taps, ``pcf`` texels away, by more: the slope
term grows by 1.5 * pcf): too little bias and surfaces shadow themselves (acne), too
much and shadows detach from their casters (peter-panning). ``pyraster.study.shadows`` measures
both against exact ray-cast shadows (``pyraster.truth.occluded``).

Outputs of the lit pass: ``color`` (Lambert diffuse with both lights, times their visibility)
and ``shadow`` (rg32f: the directional and spot lights' visibility, 0 unlit .. 1 lit, 0 outside
the spot's cone and on faces turned away from a light).
"""
import dataclasses

import numpy as np

import pyraster as pr
from pyraster import scene, truth
from pyraster.shaders import unlit

DEFAULT_BIAS = (0.5, 1.0)  # (constant, slope) in shadow-map texels


@pr.vertex
def vs_lit(a, u):
    p_world = (u.model @ pr.vec4(a.position, 1.0)).xyz
    n_world = pr.mat3(u.model) @ a.normal  # rigid motions and uniform scales only
    return u.view_proj @ pr.vec4(p_world, 1.0), pr.varyings(p_world=p_world, n_world=n_world)


def light_visibility(shadow_map, light_vp, p, n, l, texel, bias_const, bias_slope, pcf):
    """Visibility (0..1) of the light in direction ``l`` (unit, towards it) from world point ``p``
    with unit normal ``n``: the biased point's depth from the light against the shadow map."""
    c = max(pr.dot(n, l), 1e-3)
    tan_theta = min(pr.sqrt(1.0 - c * c) / c, 10.0)
    # PCF's taps reach up to 1.5 * pcf texels further along the slope: more bias, or they acne
    slope = bias_slope + 1.5 * pcf
    q = light_vp @ pr.vec4(p + l * ((bias_const + slope * tan_theta) * texel), 1.0)
    ndc = q.xyz / q.w
    coord = pr.vec3(0.5 * ndc.x + 0.5, 0.5 * ndc.y + 0.5, 0.5 * ndc.z + 0.5)  # window coordinates
    if pcf > 0:
        return pr.shadow_pcf(shadow_map, coord, pcf)
    return pr.texture(shadow_map, coord)


@pr.fragment(outputs=("color", "shadow"))
def fs_lit(v, u):
    n = pr.normalize(v.n_world)
    p = v.p_world
    # directional light: the map's texels are the same width everywhere
    ndl = pr.dot(n, u.dir_l)
    vis_d = 0.0
    if ndl > 0.0:
        vis_d = light_visibility(u.dir_map, u.dir_vp, p, n, u.dir_l, u.dir_texel, u.bias_const,
                                 u.bias_slope, u.pcf)
    # spot light: a perspective map, texels widening with the distance along its axis
    to_light = u.spot_pos - p
    l = pr.normalize(to_light)
    nsl = pr.dot(n, l)
    vis_s = 0.0
    if nsl > 0.0 and pr.dot(-l, u.spot_axis) > u.spot_cos:
        texel = u.spot_texel * pr.dot(-to_light, u.spot_axis)
        vis_s = light_visibility(u.spot_map, u.spot_vp, p, n, l, texel, u.bias_const, u.bias_slope, u.pcf)
    light = u.ambient + u.dir_color * (max(ndl, 0.0) * vis_d) + u.spot_color * (max(nsl, 0.0) * vis_s)
    return pr.vec4(pr.clamp(u.color * light, 0.0, 1.0), 1.0), pr.vec2(vis_d, vis_s)


lit_program = pr.Program(vs_lit, fs_lit)


@dataclasses.dataclass(frozen=True)
class Directional:
    """A light infinitely far in ``direction`` (towards the light), shadows in an orthographic map
    covering a sphere of ``extent`` around ``center``."""
    direction: tuple = (1.0, 0.75, 0.45)
    color: tuple = (0.75, 0.72, 0.65)
    center: tuple = (0.0, 0.5, 0.0)
    extent: float = 7.5

    def matrices(self, size: int):
        """(view-projection, texel width in world units)."""
        d = np.asarray(self.direction, float) / np.linalg.norm(self.direction)
        c = np.asarray(self.center, float)
        view = scene.look_at(c + d * 2.0 * self.extent, c, up=(0.0, 0.0, -1.0))
        e = self.extent
        return scene.orthographic(-e, e, -e, e, self.extent, 3.0 * self.extent) @ view, 2.0 * e / size


@dataclasses.dataclass(frozen=True)
class Spot:
    """A spot light at ``position`` pointing at ``target``, lighting a cone of half-angle ``cone``
    degrees; its map is a perspective view of that cone (near ``near``, far ``far``)."""
    position: tuple = (-3.0, 4.5, 2.5)
    target: tuple = (0.0, 0.0, 0.0)
    cone: float = 32.0
    color: tuple = (0.55, 0.5, 0.45)
    near: float = 1.0
    far: float = 15.0

    def axis(self) -> np.ndarray:
        a = np.asarray(self.target, float) - np.asarray(self.position, float)
        return a / np.linalg.norm(a)

    def matrices(self, size: int):
        """(view-projection, texel width per unit of distance along the axis)."""
        fov = 2.0 * self.cone + 4.0  # a margin: the cone's edge stays inside the map
        view = scene.look_at(self.position, self.target, up=(0.0, 1.0, 0.0))
        proj = scene.perspective(fov, 1.0, self.near, self.far)
        return proj @ view, 2.0 * np.tan(np.radians(fov / 2.0)) / size


def translate(x, y, z) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def default_scene():
    """Objects as (mesh, model matrix, colour, the exact shapes for ``pyraster.truth``): a floor,
    two spheres and a box."""
    objects = []
    floor = scene.plane(10.0)
    objects.append((floor, np.eye(4), (0.85, 0.85, 0.8),
                    [truth.Rectangle((0.0, 0.0, 0.0), (5.0, 0.0, 0.0), (0.0, 0.0, -5.0))]))
    spheres = (((-1.1, 0.75, 0.2), 0.75, (0.9, 0.35, 0.3)), ((1.3, 0.5, 1.0), 0.5, (0.3, 0.6, 0.9)))
    for center, r, col in spheres:
        pos, faces = scene.icosphere(4, r)
        mesh = scene.Mesh(pos, pos / r, np.zeros((len(pos), 2)), faces)
        objects.append((mesh, translate(*center), col, [truth.Sphere(center, r)]))
    box_c, h = np.array([0.7, 0.6, -1.3]), 0.6
    rects = []
    for axis in range(3):
        for sgn in (1.0, -1.0):
            nrm = np.zeros(3)
            nrm[axis] = sgn * h
            u, v = np.zeros(3), np.zeros(3)
            u[(axis + 1) % 3], v[(axis + 2) % 3] = h, h
            rects.append(truth.Rectangle(tuple(box_c + nrm), tuple(u), tuple(v)))
    objects.append((scene.cube(2 * h), translate(*box_c), (0.4, 0.8, 0.4), rects))
    return objects


def shadow_map(objects, light_vp: np.ndarray, size: int, fb=None) -> pr.Framebuffer:
    """Pass 1: the depth of the scene seen from a light (colour writes off), into a new
    framebuffer or into ``fb`` (cleared first)."""
    fb = pr.Framebuffer(size, size, depth="float32") if fb is None else fb.clear()
    for mesh, model, _, _ in objects:
        pr.draw(fb, unlit.program_uniform_color, {"position": mesh.positions}, mesh.faces,
                {"mvp": light_vp @ model, "color": (0.0, 0.0, 0.0, 1.0)}, color_mask=(False,) * 4)
    return fb


def camera(width: int, height: int):
    """(view, projection) of the picture."""
    return (scene.look_at((5.0, 4.5, 6.5), (0.0, 0.4, 0.0)),
            scene.perspective(45.0, width / height, 0.5, 40.0))


def render(width: int = 320, height: int = 240, map_size: int = 2048, bias=DEFAULT_BIAS, pcf: int = 0,
           objects=None, lights=(Directional(), Spot()), maps=None):
    """Both passes: returns (the lit framebuffer with ``color`` and ``shadow``, the two shadow-map
    framebuffers). ``maps`` reuses shadow maps of an earlier call (same lights and size)."""
    objects = default_scene() if objects is None else objects
    sun, spot = lights
    dir_vp, dir_texel = sun.matrices(map_size)
    spot_vp, spot_texel = spot.matrices(map_size)
    if maps is None:
        maps = (shadow_map(objects, dir_vp, map_size), shadow_map(objects, spot_vp, map_size))
    view, proj = camera(width, height)
    fb = pr.Framebuffer(width, height, attachments={"shadow": "rg32f"}).clear((0.55, 0.65, 0.8, 1.0))
    lit_pass(fb, objects, lit_uniforms(proj @ view, maps, lights, map_size, bias, pcf))
    return fb, maps


def lit_uniforms(view_proj, maps, lights, map_size: int, bias=DEFAULT_BIAS, pcf: int = 0) -> dict:
    """The lit pass's uniforms (but ``model`` and ``color``, per object): the camera, both
    lights and their shadow maps (``maps``: the two framebuffers of ``shadow_map``) as shadow
    samplers."""
    sun, spot = lights
    dir_vp, dir_texel = sun.matrices(map_size)
    spot_vp, spot_texel = spot.matrices(map_size)
    d = np.asarray(sun.direction, float) / np.linalg.norm(sun.direction)
    u = {"view_proj": view_proj, "dir_l": tuple(d), "dir_vp": dir_vp, "dir_texel": dir_texel,
         "dir_map": maps and maps[0].texture("depth", filter="nearest", compare="lequal"),
         "dir_color": sun.color, "spot_pos": spot.position, "spot_axis": tuple(spot.axis()),
         "spot_cos": float(np.cos(np.radians(spot.cone))), "spot_vp": spot_vp, "spot_texel": spot_texel,
         "spot_map": maps and maps[1].texture("depth", filter="nearest", compare="lequal"),
         "spot_color": spot.color, "ambient": (0.18, 0.2, 0.24), "bias_const": float(bias[0]),
         "bias_slope": float(bias[1]), "pcf": int(pcf)}
    if maps is None:  # the numbers alone (for equivalent GLSL, which binds its own maps)
        del u["dir_map"], u["spot_map"]
    return u


def lit_pass(fb, objects, u: dict) -> None:
    """Pass 2: every object drawn with the lit program (``u`` from ``lit_uniforms``)."""
    for mesh, model, color, _ in objects:
        pr.draw(fb, lit_program, {"position": mesh.positions, "normal": mesh.normals}, mesh.faces,
                dict(u, model=model, color=color), cull="back")


def truth_visibility(width: int = 320, height: int = 240, objects=None, lights=(Directional(), Spot())):
    """Exact visibility of both lights at each pixel's ray-cast surface point: (vis (H, W, 2) bool,
    hit (H, W) bool), with the lit pass's rules (0 where the face is turned away, outside the cone)."""
    objects = default_scene() if objects is None else objects
    shapes = [s for *_, shs in objects for s in shs]
    view, proj = camera(width, height)
    hits = truth.cast(shapes, view, proj, width, height)
    hit = hits.shape_id[..., 0] >= 0
    inv = np.linalg.inv(view)
    p = hits.position[..., 0, :] @ inv[:3, :3].T + inv[:3, 3]
    n = hits.normal[..., 0, :] @ inv[:3, :3].T
    sun, spot = lights
    d = np.asarray(sun.direction, float) / np.linalg.norm(sun.direction)
    origin = p + n * 1e-7
    vis_d = (n @ d > 0) & ~truth.occluded(shapes, origin, np.broadcast_to(d, p.shape))
    to_light = np.asarray(spot.position, float) - p
    dist = np.linalg.norm(to_light, axis=-1)
    lw = to_light / dist[..., None]
    cone = (-lw @ spot.axis()) > np.cos(np.radians(spot.cone))
    vis_s = (np.einsum("...i,...i", n, lw) > 0) & cone & ~truth.occluded(shapes, origin, to_light, 1.0)
    return np.stack([vis_d, vis_s], -1) & hit[..., None], hit


def agreement(fb: pr.Framebuffer, vis: np.ndarray, hit: np.ndarray) -> dict:
    """Per light: the fraction of surface pixels (seen by both renders) whose visibility agrees
    (pyraster's >= 0.5 as lit), the fraction wrongly shadowed (acne) and wrongly lit (peter-panning)."""
    drawn = fb.depth < 1.0
    both = hit & drawn
    out = {}
    for k, name in enumerate(("directional", "spot")):
        lit = fb["shadow"][..., k][both] >= 0.5
        want = vis[..., k][both]
        out[name] = {"agree": float((lit == want).mean()), "acne": float((~lit & want).mean()),
                     "peter_panning": float((lit & ~want).mean())}
    return out
