"""Lights and materials on the Python side: what the lit shader sets read, packed into uniforms.

Stage: none (inputs to a draw). The lighting model itself, which the shaders evaluate, is
``pyraster.shaders.blinn_phong.shade``; this module builds its uniforms:

>>> import numpy as np
>>> from pyraster import lighting, scene
>>> u = lighting.uniforms(np.eye(4), scene.look_at((0, 0, 3), (0, 0, 0)),
...                       scene.perspective(45, 1, 0.1, 10),
...                       [lighting.directional((0, 0, 1)), lighting.point((2, 2, 0), (1, 0.5, 0.5))],
...                       lighting.Material(color=(0.8, 0.2, 0.2), shininess=64))
>>> u["num_lights"], u["light_position"].shape, u["light_color"].shape
(2, (4, 4), (4, 3))

Lights follow OpenGL's fixed-function convention: a position ``(x, y, z, w)`` in eye space, where
``w = 0`` is a directional light (infinitely far; ``(x, y, z)`` points *towards* the light) and
``w != 0`` a point light at ``(x, y, z) / w``. At most ``MAX_LIGHTS`` lights; unused rows are zero.
There is no distance attenuation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from .scene import normal_matrix

__all__ = ["Light", "Material", "Lighting", "directional", "point", "spot", "NO_CONE", "pack_lights",
           "uniforms", "MAX_LIGHTS", "BLINN", "PHONG"]

MAX_LIGHTS = 4
BLINN = 0  # specular_model: Blinn-Phong, max(0, n . h) ** shininess with h = normalize(l + v)
PHONG = 1  # specular_model: classic Phong, max(0, r . v) ** shininess with r = reflect(-l, n)


NO_CONE = (-3.0, -2.0)  # a spot_cone no direction falls outside: every light not a spot


@dataclass(frozen=True)
class Light:
    """A light: ``position`` (x, y, z, w), ``w = 0`` directional, else point; ``color`` (r, g, b).

    A spot light (``spot``) is a point light with a cone: ``spot_direction`` the way it shines
    and ``spot_cone`` the cosines of its outer and inner angles; light falls off as
    KHR_lights_punctual says, ``t**2`` with ``t = clamp((cos(angle to the axis) - cos_outer) /
    (cos_inner - cos_outer), 0, 1)``. The default cone (``NO_CONE``) cuts nothing.
    """
    position: tuple[float, float, float, float]
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    spot_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    spot_cone: tuple[float, float] = NO_CONE


def directional(direction: Sequence[float], color: Sequence[float] = (1.0, 1.0, 1.0)) -> Light:
    """A directional light shining from ``direction`` (the vector towards the light; any length)."""
    d = np.asarray(direction, dtype=np.float64)
    n = np.linalg.norm(d)
    if d.shape != (3,) or not n > 0:
        raise ValueError(f"direction must be a non-zero 3-vector, got {direction!r}")
    return Light(tuple(float(x) for x in d / n) + (0.0,), tuple(float(c) for c in color))


def point(position: Sequence[float], color: Sequence[float] = (1.0, 1.0, 1.0)) -> Light:
    """A point light at ``position`` (x, y, z)."""
    p = np.asarray(position, dtype=np.float64)
    if p.shape != (3,):
        raise ValueError(f"position must be a 3-vector, got {position!r}")
    return Light(tuple(float(x) for x in p) + (1.0,), tuple(float(c) for c in color))


def spot(position: Sequence[float], direction: Sequence[float], color: Sequence[float] = (1.0, 1.0, 1.0),
         inner_angle: float = 0.0, outer_angle: float = math.pi / 4.0) -> Light:
    """A spot light at ``position`` shining along ``direction`` (any length), full inside
    ``inner_angle`` and dark outside ``outer_angle`` (radians from the axis, 0 <= inner < outer
    <= pi / 2, as KHR_lights_punctual's ``innerConeAngle`` and ``outerConeAngle``)."""
    p = np.asarray(position, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be a finite 3-vector, got {position!r}")
    norm = np.linalg.norm(d)
    if d.shape != (3,) or not norm > 0 or not np.isfinite(norm):
        raise ValueError(f"direction must be a non-zero finite 3-vector, got {direction!r}")
    if not 0.0 <= inner_angle < outer_angle <= math.pi / 2.0:
        raise ValueError(f"spot angles must satisfy 0 <= inner < outer <= pi/2, got inner "
                         f"{inner_angle!r} and outer {outer_angle!r}")
    return Light(tuple(float(x) for x in p) + (1.0,), tuple(float(c) for c in color),
                 tuple(float(x) for x in d / norm),
                 (float(math.cos(outer_angle)), float(math.cos(inner_angle))))


@dataclass(frozen=True)
class Material:
    """``c = ka*color + sum over lights (kd*max(0, n.l)*color + ks*spec**shininess) * light_color``."""
    color: tuple[float, float, float] = (0.8, 0.8, 0.8)  # base colour (when not per vertex)
    ka: float = 0.1
    kd: float = 0.7
    ks: float = 0.4
    shininess: float = 32.0
    alpha: float = 1.0


@dataclass(frozen=True)
class Lighting:
    """Everything the lighting model reads, as one struct uniform (``u.lighting`` in the lit
    sets): ``lights`` (``MAX_LIGHTS`` of them, in eye space; the first ``num_lights`` are used),
    ``material``, ``specular_model`` (``BLINN`` or ``PHONG``), ``local_viewer`` (1 or 0) and
    ``has_spots`` (1 when a light has a cone).
    Shaders read its fields by name: ``u.lighting.lights[i].position``, ``u.lighting.material.kd``."""
    lights: tuple[Light, ...]
    num_lights: int
    material: Material
    specular_model: int = BLINN
    local_viewer: int = 1
    has_spots: int = 0  # 1 when a light has a cone: the shaders skip the fall-off otherwise


def pack_lights(lights: Iterable[Light],
                view: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, int]:
    """``(light_position (4, 4), light_color (4, 3), num_lights)``, rows past ``num_lights`` zero.

    With ``view`` given the lights are in world space and are moved to eye space by it (a
    directional light's direction by its upper 3x3, as OpenGL does with ``glLightfv``).
    """
    lights = list(lights)
    if len(lights) > MAX_LIGHTS:
        raise ValueError(f"at most {MAX_LIGHTS} lights, got {len(lights)}")
    pos = np.zeros((MAX_LIGHTS, 4))
    col = np.zeros((MAX_LIGHTS, 3))
    for i, light in enumerate(lights):
        if not isinstance(light, Light):
            light = Light(*light)
        p = np.asarray(light.position, dtype=np.float64)
        c = np.asarray(light.color, dtype=np.float64)
        if p.shape != (4,) or c.shape != (3,):
            raise ValueError(f"light {i}: position must be 4 numbers and color 3, got {light!r}")
        if view is not None:
            p = np.asarray(view, dtype=np.float64) @ p
            if p[3] == 0.0:
                p[:3] /= max(np.linalg.norm(p[:3]), 1e-300)
        pos[i], col[i] = p, c
    return pos, col, len(lights)


def _spot_cones(lights: Iterable[Light], view: np.ndarray | None) -> list[tuple]:
    """Per light slot (``MAX_LIGHTS``) its ``(spot_direction, spot_cone)``, the direction moved to
    eye space by ``view``'s upper 3x3 when given (lights in world space)."""
    out = [((0.0, 0.0, -1.0), NO_CONE)] * MAX_LIGHTS
    for i, light in enumerate(lights):
        if not isinstance(light, Light):
            light = Light(*light)
        d = np.asarray(light.spot_direction, np.float64)
        cone = np.asarray(light.spot_cone, np.float64)
        if d.shape != (3,) or cone.shape != (2,) or not np.all(np.isfinite(d)) \
                or not np.all(np.isfinite(cone)):
            raise ValueError(f"light {i}: spot_direction must be 3 finite numbers and spot_cone 2, "
                             f"got {light!r}")
        if view is not None:
            d = np.asarray(view, np.float64)[:3, :3] @ d
        d = d / max(np.linalg.norm(d), 1e-300)
        out[i] = (tuple(float(x) for x in d), (float(cone[0]), float(cone[1])))
    return out


def uniforms(model: np.ndarray, view: np.ndarray, projection: np.ndarray, lights: Iterable[Light] = (),
             material: Material | None = None, *, specular: str = "blinn", viewer: str = "local",
             lights_in: str = "eye") -> dict:
    """Every uniform the lit sets (flat, gouraud, phong) read, from the scene's matrices and lights.

    - ``mvp`` = projection @ view @ model, ``model_view`` = view @ model, and ``normal_matrix``, the
      inverse transpose of model_view's upper 3x3.
    - ``light_position``, ``light_color``, ``num_lights``: see :func:`pack_lights`; ``lights_in``
      is ``"eye"`` (default) or ``"world"`` (moved to eye space by ``view``).
    - ``base_color``, ``material`` = (ka, kd, ks, shininess), ``alpha``: from ``material``.
    - ``specular_model``: ``BLINN`` (``specular="blinn"``, the half vector) or ``PHONG``
      (``"phong"``, the reflection vector). ``local_viewer``: 1 for ``viewer="local"`` (the eye
      vector towards the eye at each point), 0 for ``"infinite"`` (constant (0, 0, 1)).
    - ``lighting``: all of the lighting above as one ``Lighting`` struct (lights in eye space,
      with their spot cones), what ``pyraster.shaders.blinn_phong.shade`` takes; the separate
      entries are kept for shaders written against them.
    """
    lights = list(lights)  # read twice: positions and colours, then the spot cones
    if specular not in ("blinn", "phong"):
        raise ValueError(f"specular must be 'blinn' or 'phong', got {specular!r}")
    if viewer not in ("local", "infinite"):
        raise ValueError(f"viewer must be 'local' or 'infinite', got {viewer!r}")
    if lights_in not in ("eye", "world"):
        raise ValueError(f"lights_in must be 'eye' or 'world', got {lights_in!r}")
    m = material or Material()
    model, view, projection = (np.asarray(x, dtype=np.float64) for x in (model, view, projection))
    mv = view @ model
    pos, col, n = pack_lights(lights, view if lights_in == "world" else None)
    # Numbers have fixed types (int flags, float factors): a uniform's type is part of the compiled
    # variant, so a different type would compile the program again.
    # All fields floats (ints for the flags), whatever the caller gave: the struct's type is part
    # of the compiled variant.
    mat = Material(tuple(float(c) for c in m.color), float(m.ka), float(m.kd), float(m.ks),
                   float(m.shininess), float(m.alpha))
    cones = _spot_cones(lights, view if lights_in == "world" else None)
    packed = tuple(Light(tuple(float(x) for x in pos[i]), tuple(float(x) for x in col[i]), *cones[i])
                   for i in range(MAX_LIGHTS))
    return {
        "lighting": Lighting(packed, int(n), mat, BLINN if specular == "blinn" else PHONG,
                             1 if viewer == "local" else 0,
                             int(any(cone != NO_CONE for _, cone in cones[:n]))),
        "mvp": projection @ mv,
        "model_view": mv,
        "normal_matrix": normal_matrix(mv),
        "light_position": pos,
        "light_color": col,
        "num_lights": int(n),
        "base_color": tuple(float(c) for c in m.color),
        "material": (float(m.ka), float(m.kd), float(m.ks), float(m.shininess)),
        "alpha": float(m.alpha),
        "specular_model": BLINN if specular == "blinn" else PHONG,
        "local_viewer": 1 if viewer == "local" else 0,
    }
