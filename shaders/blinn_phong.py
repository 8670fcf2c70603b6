"""The lighting model shared by the flat, Gouraud and Phong sets (they differ only in *where* it runs).

For a surface point ``p`` with unit normal ``n``, both in eye coordinates, and base colour ``base``:

    c = ka*base + sum over lights i of (kd*max(0, n.l)*base + ks*s**shininess) * light_colour_i

    l  unit vector from p towards the light: the light's direction (w = 0), or its position - p
    v  unit vector from p towards the eye: normalize(-p) (local viewer), or (0, 0, 1) (infinite)
    s  Blinn-Phong (default): max(0, n.h), h = normalize(l + v), the half vector
       classic Phong:         max(0, r.v), r = reflect(-l, n), the mirror direction of the light

clamped to [0, 1]. As in OpenGL's fixed-function lighting, a light adds no specular term where it
does not reach the surface (n.l <= 0), so no highlight shows on the dark side. The Python side
(lights, materials, the ``Lighting`` struct uniform) is ``pyraster.lighting``.

Where the sets call it:

    flat     once per vertex, held over the triangle (pr.flat: the provoking vertex's colour);
             program_faces: once per triangle, its face normal at its centroid (un-indexed mesh)
    gouraud  once per vertex (vertex shader); the colour is interpolated
    phong    once per pixel (fragment shader), on the interpolated, renormalized normal
"""
import pyraster as pr
from pyraster.lighting import BLINN


def shade(p_eye, n, base, lighting):
    """RGB colour of a point ``p_eye`` with unit normal ``n`` (eye space, vec3) and colour
    ``base`` (vec3), lit by ``lighting`` (a ``pyraster.lighting.Lighting`` struct uniform)."""
    diffuse, specular = terms(p_eye, n, lighting)
    return pr.saturate(base * diffuse + specular)


def spot_falloff(light, l):
    """KHR_lights_punctual's spot cone for unit ``l`` towards the light: 1 inside the inner
    cone, 0 outside the outer, ``t**2`` between (``pyraster.lighting.Light``); 1 for a light
    without a cone (``NO_CONE``), exactly, so that such lights are unchanged."""
    cone = light.spot_cone  # (cos outer, cos inner)
    t = (-pr.dot(l, light.spot_direction) - cone.x) / max(cone.y - cone.x, 1e-3)
    t = min(max(t, 0.0), 1.0)
    return t * t


def terms(p_eye, n, lighting):
    """The model split as ``c = base * diffuse + specular`` (RGB each, before clamping), so that a
    base colour known only later (a texture read per pixel) can still be lit per vertex or per
    triangle: ``diffuse = ka + sum kd*max(0, n.l)*light``, ``specular = sum ks*s**shininess*light``.
    """
    m = lighting.material
    if lighting.local_viewer != 0:
        v = pr.normalize(-p_eye)  # towards the eye, at the origin of eye space
    else:
        v = pr.vec3(0.0, 0.0, 1.0)
    diffuse = pr.vec3(m.ka)
    specular = pr.vec3(0.0)
    for i in range(lighting.num_lights):
        light = lighting.lights[i]
        lp = light.position
        color = light.color
        if lp.w == 0.0:
            l = pr.normalize(lp.xyz)  # directional: w = 0, (x, y, z) points to the light
        else:
            l = pr.normalize(lp.xyz / lp.w - p_eye)  # point light, or a spot: its cone
            if lighting.has_spots != 0:  # the same for every pixel of the draw
                color = color * spot_falloff(light, l)
        n_dot_l = pr.dot(n, l)
        if n_dot_l > 0.0:
            if lighting.specular_model == BLINN:
                s = pr.dot(n, pr.normalize(l + v))
            else:
                s = pr.dot(pr.reflect(-l, n), v)
            diffuse = diffuse + color * (m.kd * n_dot_l)
            specular = specular + color * (m.ks * max(s, 0.0) ** m.shininess)
    return diffuse, specular


def shade_packed(p_eye, n, base, light_position, light_color, num_lights, material, specular_model,
                 local_viewer):
    """Deprecated: ``shade`` before struct uniforms, on the separate uniforms of
    ``pyraster.lighting.uniforms`` (``light_position`` 4x4, ``light_color`` 4x3, ``num_lights``,
    ``material`` = (ka, kd, ks, shininess), ``specular_model``, ``local_viewer``)."""
    diffuse, specular = terms_packed(p_eye, n, light_position, light_color, num_lights, material,
                                     specular_model, local_viewer)
    return pr.saturate(pr.add(pr.mul(base, diffuse), specular))


def terms_packed(p_eye, n, light_position, light_color, num_lights, material, specular_model,
                 local_viewer):
    """Deprecated: ``terms`` on the separate uniforms (see ``shade_packed``)."""
    ka, kd, ks, shininess = material
    if local_viewer != 0:
        v = pr.normalize(pr.neg(p_eye))
    else:
        v = (0.0, 0.0, 1.0)
    diffuse = (ka, ka, ka)
    specular = (0.0, 0.0, 0.0)
    for i in range(num_lights):
        lp = light_position[i]
        if lp[3] == 0.0:
            l = pr.normalize(pr.vec3(lp))
        else:
            l = pr.normalize(pr.sub(pr.div(pr.vec3(lp), lp[3]), p_eye))
        n_dot_l = pr.dot(n, l)
        if n_dot_l > 0.0:
            if specular_model == BLINN:
                s = pr.dot(n, pr.normalize(pr.add(l, v)))
            else:
                s = pr.dot(pr.reflect(pr.neg(l), n), v)
            spec = ks * max(s, 0.0) ** shininess
            diffuse = pr.add(diffuse, pr.mul(light_color[i], kd * n_dot_l))
            specular = pr.add(specular, pr.mul(light_color[i], spec))
    return diffuse, specular
