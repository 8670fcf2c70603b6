"""Viewing: a mesh, a file or a whole ``trimesh.Scene`` drawn with a built-in shading set, framed by
an orbit camera. What the command line, ``show()`` in Jupyter and the orbit widget share.

Stage: none (a client of ``pipeline.draw``, as a user's script would be). A ``Renderer`` prepares
the geometry once (attributes, faces, textures, node transforms); each ``render(camera, size)``
then only builds matrices and draws, so a turntable or a slider reuses the compiled programs.

>>> from pyraster import view
>>> fb = view.Renderer(shader="normals").render(view.Camera(azimuth=30.0), size=(32, 24))
>>> fb.color.shape
(24, 32, 4)
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from pyraster import DrawStats, Framebuffer, Program, colorspace, draw, gltf, lighting, meshes, scene

__all__ = ["SHADERS", "Camera", "SceneCamera", "Part", "Renderer", "load", "show", "default_lights",
           "three_point_lights", "file_lights", "default_shader"]

SHADERS = ("flat", "gouraud", "phong", "textured", "normals", "depth", "pbr", "wireframe")
BACKGROUND = (0.08, 0.08, 0.1, 1.0)
FIT_MARGIN = 1.08  # a fitted camera backs off this much further, so the mesh never touches the border


def default_shader(mesh) -> str:
    """The shading set a file is shown with when none is asked for (the command line's default).

    glTF files (``.glb``/``.gltf`` paths) get "pbr", the glTF 2.0 metallic-roughness BRDF their
    materials are written for; everything else (OBJ/PLY/STL, arrays, trimesh objects) "phong"."""
    if isinstance(mesh, (str, os.PathLike)) and Path(mesh).suffix.lower() in (".glb", ".gltf"):
        return "pbr"
    return "phong"


def default_lights() -> list[lighting.Light]:
    """A key light above and right of the camera and a dim fill light from the left (eye space)."""
    return [lighting.directional((0.3, 0.6, 1.0), (0.85, 0.85, 0.85)),
            lighting.directional((-0.7, 0.1, 0.5), (0.25, 0.25, 0.3))]


def three_point_lights() -> list[lighting.Light]:
    """The photographer's three-point rig (eye space), for scene files that bring no lights: a key
    light above and right of the camera, a dimmer fill from the left and a rim light from behind
    and above that outlines the silhouette."""
    return [lighting.directional((0.5, 0.6, 0.8), (0.8, 0.8, 0.8)),
            lighting.directional((-0.8, 0.1, 0.4), (0.3, 0.3, 0.33)),
            lighting.directional((0.0, 0.7, -0.7), (0.45, 0.45, 0.45))]


def file_lights(lights: Sequence[gltf.SceneLight], centre: Sequence[float]) -> list[lighting.Light]:
    """A file's KHR_lights_punctual lights as world-space lights for the Blinn-Phong sets.

    Those sets have no physical units and no fall-off with distance: a light's colour is its
    colour times its illuminance at the scene's ``centre`` (lux for a directional light, candela
    / d**2 for a point or spot light), all scaled so that the brightest light's strongest channel
    is 1 (the exposure). A spot light keeps its cone (``lighting.spot``: dark outside the outer
    angle, fading in to the inner one). ``range`` is not used. At most ``lighting.MAX_LIGHTS``,
    the brightest, are kept (with a warning).
    """
    centre = np.asarray(centre, np.float64)
    got = []
    for li in lights:
        if li.kind == "directional":
            lux = li.intensity
            light = lighting.Light(tuple(-float(x) for x in li.direction) + (0.0,))
        else:
            d2 = max(float(np.sum((np.asarray(li.position) - centre) ** 2)), 1e-12)
            lux = li.intensity / d2
            if li.kind == "spot":
                outer = min(max(float(li.outer_cone), 1e-6), math.pi / 2.0)
                inner = min(max(float(li.inner_cone), 0.0), outer * (1.0 - 1e-9))
                light = lighting.spot(li.position, li.direction, inner_angle=inner, outer_angle=outer)
            else:
                light = lighting.Light(tuple(li.position) + (1.0,))
        got.append((lux * max(max(li.color), 1e-12), lux, light, li))
    got = [g for g in got if g[0] > 0]
    got.sort(key=lambda g: -g[0])
    if len(got) > lighting.MAX_LIGHTS:
        warnings.warn(f"the file has {len(got)} lights; drawing the {lighting.MAX_LIGHTS} brightest "
                      f"({', '.join(g[3].name for g in got[:lighting.MAX_LIGHTS])})", stacklevel=2)
        got = got[:lighting.MAX_LIGHTS]
    if not got:
        return []
    exposure = 1.0 / got[0][0]
    return [dataclasses.replace(light, color=tuple(float(c) * lux * exposure for c in li.color))
            for _, lux, light, li in got]


# ----------------------------------------------------------------------------------------------
# Camera


@dataclasses.dataclass(frozen=True)
class Camera:
    """An orbit camera around a target, or a fixed eye looking at it.

    Parameters
    ----------
    azimuth : float
        Degrees about the vertical (+y) axis; 0 looks from +z, 90 from +x.
    elevation : float
        Degrees above the horizontal plane through the target, in (-90, 90).
    distance : float or None
        From the target, in scene units; None fits the bounding sphere into the view.
    target : (3,) float or None
        The point looked at; None is the centre of the bounding box.
    fov : float
        Vertical field of view in degrees (horizontal when the image is taller than wide).
    eye : (3,) float or None
        An explicit eye position; overrides azimuth, elevation and distance.
    """
    azimuth: float = 20.0
    elevation: float = 15.0
    distance: Optional[float] = None
    target: Optional[tuple[float, float, float]] = None
    fov: float = 40.0
    eye: Optional[tuple[float, float, float]] = None

    def __post_init__(self) -> None:
        for name in ("azimuth", "elevation", "fov"):
            v = getattr(self, name)
            if (isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
                    or not math.isfinite(v)):
                raise TypeError(f"Camera {name} must be a finite number, got {v!r}")
        if not -90.0 < self.elevation < 90.0:
            raise ValueError(f"Camera elevation must be in (-90, 90) degrees, got {self.elevation}")
        if not 0.0 < self.fov < 180.0:
            raise ValueError(f"Camera fov must be in (0, 180) degrees, got {self.fov}")
        if self.distance is not None and not (isinstance(self.distance, (int, float, np.number))
                                              and math.isfinite(self.distance) and self.distance > 0):
            raise ValueError(f"Camera distance must be a positive number or None, got {self.distance!r}")
        for name in ("target", "eye"):
            v = getattr(self, name)
            if v is not None and (np.shape(v) != (3,)
                                  or not np.all(np.isfinite(np.asarray(v, dtype=np.float64)))):
                raise ValueError(f"Camera {name} must be 3 finite numbers or None, got {v!r}")

    def orbited(self, degrees: float) -> "Camera":
        """The same camera turned ``degrees`` further about the vertical axis (a turntable step):
        through the target for an orbit camera; for an explicit ``eye``, through ``target``, or
        through the origin when no target is set."""
        if self.eye is not None:
            eye = _rotate_y(np.asarray(self.eye, np.float64) - self._t0, degrees) + self._t0
            return dataclasses.replace(self, eye=tuple(eye))
        return dataclasses.replace(self, azimuth=self.azimuth + degrees)

    @property
    def _t0(self) -> np.ndarray:
        return np.zeros(3) if self.target is None else np.asarray(self.target, np.float64)

    def fit_distance(self, radius: float, aspect: float) -> float:
        """The distance at which a sphere of ``radius`` touches the narrower side of the view."""
        half_y = math.radians(self.fov) / 2.0
        half_x = math.atan(math.tan(half_y) * aspect)  # the horizontal half-angle
        return FIT_MARGIN * max(float(radius), 1e-9) / math.sin(min(half_x, half_y))

    def matrices(self, centre: Sequence[float], radius: float,
                 aspect: float) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection) for a scene inside the sphere (``centre``, ``radius``), width/height
        ``aspect``."""
        centre = np.asarray(centre, dtype=np.float64)
        radius = max(float(radius), 1e-9)
        target = centre if self.target is None else np.asarray(self.target, np.float64)
        if self.eye is not None:
            eye = np.asarray(self.eye, np.float64)
        else:
            if self.distance is None:
                dist = self.fit_distance(radius, aspect) + float(np.linalg.norm(target - centre))
            else:
                dist = float(self.distance)
            az, el = math.radians(self.azimuth), math.radians(self.elevation)
            direction = (math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az))
            eye = target + dist * np.array(direction)
        d = float(np.linalg.norm(eye - centre))
        # Near and far hug the bounding sphere (depth precision); an eye inside it gets a small near.
        near = max(d - radius * 1.05, (d + radius) * 1e-3)
        far = d + radius * 1.05
        view = scene.look_at(eye, target)
        return view, scene.perspective(self.fov, aspect, near, far)


@dataclasses.dataclass(frozen=True)
class SceneCamera:
    """One of the scene file's own cameras (``Renderer.scene_cameras``), placed by its node's world
    transform through every parent node.

    Parameters
    ----------
    name : str or None
        The camera's name (a glTF camera's, else its node's); None is the file's first camera.
    turn : float
        Degrees the camera is orbited about the vertical axis through the scene's centre (what a
        turntable adds; 0 is the file's view).
    """
    name: Optional[str] = None
    turn: float = 0.0

    def orbited(self, degrees: float) -> "SceneCamera":
        """The same camera turned ``degrees`` further about the vertical through the scene centre."""
        return dataclasses.replace(self, turn=self.turn + float(degrees))


def _rotate_y(v: np.ndarray, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]])


# ----------------------------------------------------------------------------------------------
# Geometry


@dataclasses.dataclass
class Part:
    """One mesh of a scene: its data (``meshes.MeshData``) and its model matrix (4, 4).

    ``gltf_material``: the mesh has a glTF (PBR) material, whose alpha mode and sidedness are
    honoured (``pyraster.shaders.gltf_phong`` under the "phong" and "textured" sets); an OBJ's
    material is drawn by the classic sets as before."""
    mesh: meshes.MeshData
    model: np.ndarray
    name: str = ""
    gltf_material: bool = False


def load(path: str | os.PathLike):
    """Read a mesh file as trimesh does, keeping a scene's nodes and materials.

    Returns a ``trimesh.Trimesh`` or ``trimesh.Scene``. Raises ``FileNotFoundError`` for a path
    that does not exist and ``ValueError`` for a file trimesh cannot read or that has no triangles.
    """
    import trimesh

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such file")
    if not p.is_file():
        raise ValueError(f"{p}: not a file")
    try:
        loaded = trimesh.load(str(p), process=False)
    except Exception as e:  # noqa: BLE001 - trimesh raises many kinds for unreadable files
        raise ValueError(f"{p}: cannot read it as a mesh ({type(e).__name__}: {e})") from None
    if isinstance(loaded, trimesh.Scene):
        if not any(isinstance(g, trimesh.Trimesh) and len(g.faces) for g in loaded.geometry.values()):
            raise ValueError(f"{p}: no triangles found")
    elif not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError(f"{p}: no triangles found (trimesh read it as {type(loaded).__name__})")
    return loaded


def _default_scene() -> list[Part]:
    m = scene.uv_sphere(64, 32)
    data = meshes.MeshData({"position": m.positions, "normal": m.normals, "uv": m.uvs}, m.faces, None,
                           (0.9, 0.75, 0.55, 1.0))
    return [Part(data, np.eye(4), "sphere")]


def _parts(source) -> tuple[list[Part], list[gltf.SceneCamera], list[gltf.SceneLight], bool]:
    """Parts of anything ``Renderer`` takes, the scene's cameras and lights (world space), and
    whether it is a scene (a file of nodes and materials, rather than a lone mesh)."""
    if source is None:
        return _default_scene(), [], [], False
    doc = None
    if isinstance(source, (str, os.PathLike)):
        if Path(source).suffix.lower() in (".glb", ".gltf") and Path(source).is_file():
            doc = gltf.read_json(source)  # trimesh keeps one camera, misplaced under parents
        source = load(source)
    if isinstance(source, meshes.MeshData):
        return [Part(source, np.eye(4))], [], [], False
    if isinstance(source, scene.Mesh):
        data = meshes.MeshData({"position": source.positions, "normal": source.normals, "uv": source.uvs},
                               source.faces, None, (0.8, 0.8, 0.8, 1.0))
        return [Part(data, np.eye(4))], [], [], False
    import trimesh  # only here: ~1 s of import that the built-in scene and pyraster's meshes do without

    if isinstance(source, trimesh.Trimesh):
        return [Part(meshes.from_trimesh(source), np.eye(4), "", _is_pbr(source))], [], [], False
    if isinstance(source, trimesh.Scene):
        parts = []
        for node in source.graph.nodes_geometry:
            transform, geom_name = source.graph[node]
            geom = source.geometry.get(geom_name)
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue  # points and paths have no triangles to draw
            parts.append(Part(meshes.from_trimesh(geom), np.asarray(transform, np.float64), str(node),
                              _is_pbr(geom)))
        if not parts:
            raise ValueError("the trimesh.Scene has no triangle meshes")
        if doc is not None:
            return parts, gltf.cameras(doc), gltf.lights(doc), True  # a glTF file: three-point default
        cams = []
        if source.has_camera:
            # trimesh's camera looks down its own -z with +y up, as OpenGL's eye space does.
            cams = [gltf.SceneCamera(str(source.camera.name or "camera0"),
                                     np.asarray(source.camera_transform, np.float64),
                                     yfov=float(np.asarray(source.camera.fov)[1]))]
        return parts, cams, [], False
    raise TypeError("mesh must be None, a file path, a trimesh.Trimesh or trimesh.Scene, a "
                    f"pyraster.scene.Mesh or a pyraster.meshes.MeshData; got {type(source).__name__}")


def _is_pbr(mesh) -> bool:
    return type(getattr(getattr(mesh, "visual", None), "material", None)).__name__ == "PBRMaterial"


def _alpha_mode(part: Part) -> str:
    m = part.mesh.material
    return "OPAQUE" if m is None or not part.gltf_material else m.alpha_mode


def _rgba(color: np.ndarray) -> np.ndarray:
    """Vertex colours as RGBA (an RGB file's alpha is 1)."""
    c = np.asarray(color, np.float64)
    return c if c.shape[1] == 4 else np.concatenate([c[:, :3], np.ones((len(c), 1))], axis=1)


def _checker(n: int = 8, size: int = 256) -> Any:
    from pyraster.textures import Texture

    cells = (np.add.outer(np.arange(size) * n // size, np.arange(size) * n // size) % 2).astype(np.float64)
    rgb = np.stack([0.9 - 0.55 * cells, 0.88 - 0.5 * cells, 0.8 - 0.35 * cells], -1)
    return Texture(rgb, mipmap=True, filter="linear", wrap="repeat")


# ----------------------------------------------------------------------------------------------
# Rendering


def _environment_of(environment):
    """An ``Environment`` (or None) from what ``Renderer`` takes for ``environment``."""
    if environment is None:
        return None
    from pyraster import environment as env_module

    if isinstance(environment, env_module.Environment):
        return environment
    if isinstance(environment, str) and environment == "studio":
        return env_module.Environment.studio()
    if isinstance(environment, (str, os.PathLike)):
        return env_module.Environment(environment)
    raise TypeError(f"environment must be 'studio', an image path, a pyraster.environment.Environment "
                    f"or None, got {type(environment).__name__}")


class Renderer:
    """Geometry prepared once, drawn from any camera at any size with one shading set.

    Parameters
    ----------
    mesh : None, path, trimesh.Trimesh, trimesh.Scene, pyraster.scene.Mesh or meshes.MeshData
        What to draw; None is the built-in default scene (a sphere). A ``trimesh.Scene`` is drawn
        as a whole: each node's geometry with its transform, material, texture and colours, seen
        framed as a whole by default; its own cameras (``Renderer.scene_cameras``) on request, with
        ``render(SceneCamera(...))``; its KHR_lights_punctual lights (``file_lights``) when it has
        them and ``lights`` is not given, else ``three_point_lights()``.
    shader : {"flat", "gouraud", "phong", "textured", "normals", "depth", "pbr", "wireframe"} or Program
        A built-in set; None (the default) is ``default_shader(mesh)``: "pbr" for a glTF file,
        else "phong". flat, Gouraud and Phong are lit by ``lights`` (their base colour is the
        mesh's texture, else its vertex or face colours, else its material colour); "wireframe"
        is the triangles' edges over a Phong-lit surface of the material colour (``uniforms`` may
        set ``line_width`` in pixels and ``line_color``, see ``pyraster.shaders.wireframe``); "textured" is
        Phong with the texture, or a checkerboard on meshes that have texture coordinates but no
        image. A ``Program`` of your own gets the attributes ``position``, ``normal`` (and ``uv``,
        ``color`` when the mesh has them) and the uniforms of ``lighting.uniforms`` plus
        ``depth_range``, ``texture`` when there is one, and ``uniforms``.
    lights : list of lighting.Light, optional
        In eye space (they move with the camera); default ``default_lights()`` for a mesh, the
        file's lights or a three-point rig for a scene (see ``mesh``).
    background : 4 floats
        Clear colour, RGBA in [0, 1].
    cull : {"back", "none", "front"}
    uniforms : mapping, optional
        Extra uniforms for a ``Program`` of your own, or the wireframe set's line options.
    material : lighting.Material, optional
        The material of every part (lit sets and a ``Program``'s lighting uniforms); by default
        each part's base colour with ka 0.15, kd 0.75, ks 0.35 and shininess 40.
    texture : pyraster.Texture, image path or image array, optional
        The texture of the parts that have texture coordinates and no texture of their own (a
        mesh without a material); ``ValueError`` when no part has texture coordinates.
    environment : "studio", image path, pyraster.environment.Environment or None
        Image-based light for the "pbr" set (``pyraster.environment``): "studio" is the built-in
        procedural studio, a path an equirectangular image; None (default) none, the constant
        ambient term only. Prefiltered once, here.
    """

    def __init__(self, mesh=None, shader: str | Program | None = None, *,
                 lights: Optional[Sequence[lighting.Light]] = None,
                 background: Sequence[float] = BACKGROUND, cull: str = "back",
                 uniforms: Optional[dict] = None, material: Optional[lighting.Material] = None,
                 texture=None, environment=None) -> None:
        if shader is None:
            shader = default_shader(mesh)
        if isinstance(shader, str):
            if shader not in SHADERS:
                raise ValueError(f"shader must be one of {list(SHADERS)} or a pyraster.Program, "
                                 f"got {shader!r}")
        elif not isinstance(shader, Program):
            raise TypeError(f"shader must be a name from {list(SHADERS)} or a pyraster.Program, "
                            f"got {type(shader).__name__}")
        if cull not in ("back", "none", "front"):
            raise ValueError(f"cull must be 'back', 'none' or 'front', got {cull!r}")
        bg = np.asarray(background, dtype=np.float64)
        if bg.shape != (4,) or not np.all(np.isfinite(bg)):
            raise ValueError(f"background must be 4 finite numbers (RGBA), got {background!r}")
        if lights is not None and len(lights) > lighting.MAX_LIGHTS:
            raise ValueError(f"at most {lighting.MAX_LIGHTS} lights, got {len(lights)}")
        self.parts, self.scene_cameras, self.scene_lights, is_scene = _parts(mesh)
        if texture is not None:
            self._give_texture(texture)
        self.environment = _environment_of(environment)
        self.shader, self.background, self.cull = shader, tuple(float(x) for x in bg), cull
        self.uniforms = dict(uniforms or {})
        if material is not None and not isinstance(material, lighting.Material):
            raise TypeError(f"material must be a pyraster.lighting.Material, got {type(material).__name__}")
        self.material = material
        if shader == "textured":
            missing = [p.name or "the mesh" for p in self.parts if "uv" not in p.mesh.attributes]
            if missing:
                raise ValueError(f"shader 'textured' needs texture coordinates; {', '.join(missing)} "
                                 "has none (use flat, gouraud or phong)")
        world = []
        for p in self.parts:
            pos = p.mesh.attributes["position"]
            w = pos @ p.model[:3, :3].T + p.model[:3, 3]
            if not np.all(np.isfinite(w)):
                raise ValueError(f"{p.name or 'the mesh'} has non-finite vertex positions")
            world.append(w)
        self._part_centres = [(w.min(0) + w.max(0)) / 2.0 for w in world]
        allw = np.concatenate(world)
        self.bounds = np.stack([allw.min(0), allw.max(0)])  # (2, 3) world-space box
        self.centre = (self.bounds[0] + self.bounds[1]) / 2.0
        # The sphere about the box centre through the farthest vertex: tighter than the box's.
        self.radius = float(np.sqrt(((allw - self.centre) ** 2).sum(1).max()))
        self.lights_in = "eye"  # the file's lights are placed in the world, the others by the eye
        if lights is not None:
            self.lights = list(lights)
        elif self.scene_lights and file_lights(self.scene_lights, self.centre):
            self.lights, self.lights_in = file_lights(self.scene_lights, self.centre), "world"
        else:
            self.lights = three_point_lights() if is_scene else default_lights()
        self._flat_cache: dict[Any, dict] = {}  # per part: attributes (and textures) built once
        self._checker = None
        self.last_stats: list[DrawStats] = []
        self.last_seconds = 0.0
        self.last_compiled = False

    def _give_texture(self, texture) -> None:
        from pyraster.textures import Texture

        takers = [i for i, p in enumerate(self.parts) if "uv" in p.mesh.attributes and p.mesh.texture is None]
        if not takers:
            raise ValueError("the texture needs a mesh with texture coordinates and no texture of its own; "
                             + ("this one has none" if not any("uv" in p.mesh.attributes for p in self.parts)
                                else "every part already has one"))
        if isinstance(texture, (str, os.PathLike)):
            import imageio.v3 as iio

            try:
                texture = iio.imread(texture)
            except Exception as e:  # noqa: BLE001 - imageio raises many kinds for unreadable files
                raise ValueError(f"{texture}: cannot read it as an image ({type(e).__name__}: {e})") from None
        if not isinstance(texture, Texture):
            texture = Texture(np.asarray(texture), mipmap=True, filter="linear", wrap="repeat")
        for i in takers:
            self.parts[i].mesh = self.parts[i].mesh._replace(texture=texture)

    def camera_matrices(self, camera, aspect: float) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection): a ``Camera``'s, one of the file's (``SceneCamera``), or, for None,
        the default orbit camera that frames the whole scene."""
        if isinstance(camera, SceneCamera):
            return self._scene_camera_matrices(camera, aspect)
        return (camera or Camera()).matrices(self.centre, self.radius, aspect)

    def scene_camera(self, camera: SceneCamera) -> gltf.SceneCamera:
        """The file's camera that ``camera`` names; ``ValueError`` listing the names when none does."""
        names = [c.name for c in self.scene_cameras]
        if not self.scene_cameras:
            raise ValueError("the scene has no camera of its own (use the default framing or an orbit "
                             "camera)")
        if camera.name is None:
            return self.scene_cameras[0]
        for c in self.scene_cameras:
            if c.name == camera.name:
                return c
        raise ValueError(f"the scene has no camera named {camera.name!r}; its cameras: "
                         f"{', '.join(repr(n) for n in names)}")

    def _scene_camera_matrices(self, camera: SceneCamera, aspect: float) -> tuple[np.ndarray, np.ndarray]:
        c = self.scene_camera(camera)
        transform = c.camera_to_world
        if camera.turn:
            a = math.radians(camera.turn)
            turn = np.eye(4)
            turn[[0, 0, 2, 2], [0, 2, 0, 2]] = math.cos(a), math.sin(a), -math.sin(a), math.cos(a)
            to, back = np.eye(4), np.eye(4)
            to[:3, 3], back[:3, 3] = -self.centre, self.centre
            transform = back @ turn @ to @ transform
        view = np.linalg.inv(transform)
        radius = max(self.radius, 1e-9)
        d = float(np.linalg.norm(transform[:3, 3] - self.centre))
        # Near and far hug the bounding sphere (depth precision) inside the file's own planes.
        near = max(d - radius * 1.05, (d + radius) * 1e-3, c.znear if c.znear > 0 else 0.0)
        far = d + radius * 1.05 if c.zfar is None else min(d + radius * 1.05, c.zfar)
        far = max(far, near * (1.0 + 1e-6) + 1e-9)  # the scene may lie wholly beyond zfar: nothing shows
        if c.kind == "orthographic":
            ymag = c.ymag
            return view, scene.orthographic(-ymag * aspect, ymag * aspect, -ymag, ymag, near, far)
        return view, scene.perspective(c.yfov, aspect, near, far)

    def render(self, camera: Optional[Camera] = None, size: tuple[int, int] = (640, 480),
               framebuffer: Optional[Framebuffer] = None,
               outputs: Optional[Sequence[str]] = None) -> Framebuffer:
        """Draw every part into a new (or the given, cleared) framebuffer and return it.

        ``outputs`` names what the draws write (see ``pyraster.draw``): ``"color"``, built-ins such
        as ``"depth_linear"``, ``"triangle_id"`` or ``"normal"``, a ``Program``'s own outputs;
        None is colour alone. A new framebuffer gets an attachment per built-in; a given one must
        have them all. Part ``i`` is drawn with ``draw_id=i``.

        ``last_stats`` then holds one ``DrawStats`` per part, ``last_seconds`` the wall time and
        ``last_compiled`` whether a program variant was compiled for this frame.
        """
        if camera is not None and not isinstance(camera, (Camera, SceneCamera)):
            raise TypeError("camera must be a pyraster.view.Camera, a pyraster.view.SceneCamera or None, "
                            f"got {type(camera).__name__}")
        if framebuffer is None:
            if (not isinstance(size, (tuple, list)) or len(size) != 2):
                raise TypeError(f"size must be (width, height), got {size!r}")
            extra = [] if outputs is None else [o for o in outputs if o != "color"]
            # pbr shades in linear colour: an sRGB framebuffer encodes it for display
            framebuffer = Framebuffer(*size, attachments=extra, srgb=self.shader == "pbr")
        elif not isinstance(framebuffer, Framebuffer):
            raise TypeError(f"framebuffer must be a pyraster.Framebuffer, got {type(framebuffer).__name__}")
        bg = np.asarray(self.background)
        if framebuffer.srgb:  # the background is a display colour: cleared to what encodes as it
            bg = np.append(colorspace.srgb_to_linear(bg[:3]), bg[3])
        fb = framebuffer.clear(bg)
        view, proj = self.camera_matrices(camera, fb.width / fb.height)
        t0 = time.perf_counter()
        stats: dict[int, DrawStats] = {}
        for i in self._draw_order(view):
            p = self.parts[i]
            # built-in outputs such as depth_linear need the camera; draw_id tells the parts apart
            kw = {"cull": self._cull(p)} if outputs is None else {
                "cull": self._cull(p), "outputs": tuple(outputs), "projection": proj, "draw_id": i}
            if _alpha_mode(p) == "BLEND":
                # glTF BLEND: composited over what is behind, back to front, depth-tested without
                # depth writes (so that blended parts behind one another all show)
                kw.update(blend="alpha", depth_write=False, painter="sort")
            stats[i] = self._draw_part(fb, i, p, view, proj, kw)
        self.last_stats = [stats[i] for i in range(len(self.parts))]
        self.last_seconds = time.perf_counter() - t0
        self.last_compiled = any(s.compiled for s in self.last_stats)
        if isinstance(camera, SceneCamera) and not any(s.fragments for s in self.last_stats):
            warnings.warn(f"the scene camera {self.scene_camera(camera).name!r} sees none of the geometry "
                          f"(the scene's centre is {np.round(self.centre, 3).tolist()}, radius "
                          f"{self.radius:.3g})", stacklevel=2)
        return fb

    def _cull(self, part: Part) -> str:
        """A double-sided material shows both sides whatever ``cull`` says; others follow it."""
        m = part.mesh.material
        return "none" if part.gltf_material and m is not None and m.double_sided else self.cull

    def _draw_order(self, view: np.ndarray) -> list[int]:
        """Part indices: the opaque ones (OPAQUE, MASK, no material) in scene order, then the
        BLEND ones back to front by the eye depth of their bounding box's centre."""
        opaque = [i for i, p in enumerate(self.parts) if _alpha_mode(p) != "BLEND"]
        blended = [i for i, p in enumerate(self.parts) if _alpha_mode(p) == "BLEND"]
        depth = {i: float((view @ np.append(self._part_centres[i], 1.0))[2]) for i in blended}
        # eye space looks down -z: the farthest part has the most negative z
        return opaque + sorted(blended, key=lambda i: (depth[i], i))

    def _draw_part(self, fb: Framebuffer, index: int, part: Part, view, proj, kw: dict) -> DrawStats:
        from pyraster.shaders import depth, flat, gouraud, normals, phong, textured, wireframe

        m = part.mesh
        a = m.attributes
        model = part.model
        shader = self.shader
        texture = m.texture
        if shader == "textured" and texture is None:
            if self._checker is None:
                self._checker = _checker()
            texture = self._checker
        material = self.material or lighting.Material(
            color=tuple(float(c) for c in m.color[:3]), ka=0.15, kd=0.75, ks=0.35, shininess=40.0,
            alpha=float(m.color[3]))
        if isinstance(shader, Program):
            u = lighting.uniforms(model, view, proj, self.lights, material,
                                  lights_in=self.lights_in)
            u["depth_range"] = depth.uniforms(model, view, proj)["depth_range"]
            if texture is not None:
                u["texture"] = texture
            u.update(self.uniforms)
            return draw(fb, shader, a, m.faces, u, **kw)
        if shader == "pbr":
            return self._draw_pbr(fb, index, part, texture, view, proj, kw)
        if shader == "normals":
            return draw(fb, normals.program, {"position": a["position"], "normal": a["normal"]}, m.faces,
                        normals.uniforms(model, view, proj), **kw)
        if shader == "depth":
            return draw(fb, depth.program, {"position": a["position"]}, m.faces,
                        depth.uniforms(model, view, proj), **kw)
        if shader == "wireframe":
            lines = {k: v for k, v in self.uniforms.items() if k in ("line_width", "line_color")}
            u = wireframe.uniforms(model, view, proj, self.lights, material, lights_in=self.lights_in,
                                   **lines)
            return draw(fb, wireframe.program, {"position": a["position"], "normal": a["normal"]}, m.faces,
                        u, **kw)
        if part.gltf_material and m.material is not None and shader in ("phong", "textured"):
            return self._draw_gltf_phong(fb, part, texture, material, view, proj, kw)
        u = lighting.uniforms(model, view, proj, self.lights, material,
                                  lights_in=self.lights_in)
        has_tex = texture is not None and "uv" in a
        if has_tex:
            u["texture"] = texture
        if shader == "flat" and has_tex:  # the textured set's flat variant un-indexes the mesh
            attrs = self._flat_cache.get(index)
            if attrs is None:
                attrs = textured.flat_attributes(a["position"], m.faces, a["uv"])
                self._flat_cache[index] = attrs
            return draw(fb, textured.program_flat, attrs, None, u, **kw)
        if shader == "flat":  # pr.flat on the indexed mesh: the provoking vertex's colour
            attrs = {"position": a["position"], "normal": a["normal"]}
            if "color" in a:
                attrs["color"] = a["color"]
            program = flat.program_vertex_color if "color" in a else flat.program
            return draw(fb, program, attrs, m.faces, u, **kw)
        smooth = {"position": a["position"], "normal": a["normal"]}
        if has_tex:
            smooth["uv"] = a["uv"]
            program = textured.program_gouraud if shader == "gouraud" else textured.program_phong
        elif "color" in a:
            smooth["color"] = a["color"]
            program = gouraud.program_vertex_color if shader == "gouraud" else phong.program_vertex_color
        else:
            program = gouraud.program if shader == "gouraud" else phong.program
        return draw(fb, program, smooth, m.faces, u, **kw)

    def _draw_pbr(self, fb: Framebuffer, index: int, part: Part, texture, view, proj,
                  kw: dict) -> DrawStats:
        """``shaders/pbr.py``: a glTF part with its file's material (factors, the five textures,
        alpha mode); any other mesh with its colour (or texture, read as sRGB) as the base colour,
        a dielectric of roughness ``pbr.DEFAULT_ROUGHNESS``."""
        from pyraster.shaders import pbr

        m, model = part.mesh, part.model
        a = m.attributes
        if part.gltf_material and m.material is not None:
            mat = m.material
            opts = {"lights_in": self.lights_in, "environment": self.environment}
            # factors only: the file's textures need texture coordinates, and COLOR_0 (vertex
            # colours, a file's face colours) needs the full program's colour attribute
            if "uv" not in a and "color" not in a:
                u = pbr.uniforms(model, view, proj, self.lights, pbr.factors_of(mat), **opts)
                return draw(fb, pbr.program_untextured, {"position": a["position"], "normal": a["normal"]},
                            m.faces, u, **kw)
            textures = self._flat_cache.get(("pbr-textures", index))  # mipmaps are built once
            if textures is None:
                u = pbr.from_material(mat, model, view, proj, self.lights, **opts)
                self._flat_cache[("pbr-textures", index)] = {t: u[t] for t in pbr.TEXTURES}
            else:
                u = pbr.uniforms(model, view, proj, self.lights, pbr.factors_of(mat), textures, **opts)
            attrs = self._flat_cache.get(("pbr", index))  # tangents cost a pass over the faces
            if attrs is None:
                attrs = pbr.attributes(a["position"], a["normal"], m.faces, uvs=a.get("uv"),
                                       tangents_=a.get("tangent"), colors=a.get("color"))
                self._flat_cache[("pbr", index)] = attrs
            return draw(fb, pbr.program, attrs, m.faces, u, **kw)
        color = np.asarray(m.color, np.float64)
        base = tuple(float(c) for c in colorspace.srgb_to_linear(color[:3])) + (float(color[3]),)
        factors = pbr.Factors(base_color=base, metallic=0.0, roughness=pbr.DEFAULT_ROUGHNESS,
                              alpha_mode=pbr.BLEND if color[3] < 1.0 else pbr.OPAQUE)
        textured = texture is not None and "uv" in a
        if not textured and "color" not in a:
            u = pbr.uniforms(model, view, proj, self.lights, factors, environment=self.environment)
            return draw(fb, pbr.program_untextured, {"position": a["position"], "normal": a["normal"]},
                        m.faces, u, **kw)
        u = pbr.uniforms(model, view, proj, self.lights, factors,
                         {"base_color_texture": pbr.as_srgb(texture)} if textured else {},
                         environment=self.environment)
        attrs = self._flat_cache.get(("pbr", index))  # tangents cost a pass over the faces
        if attrs is None:
            colors = None
            if "color" in a:  # display colours, as the classic sets show them: decoded to linear
                colors = _rgba(a["color"]).copy()
                colors[:, :3] = colorspace.srgb_to_linear(colors[:, :3])
            attrs = pbr.attributes(a["position"], a["normal"], m.faces, uvs=a.get("uv"), colors=colors)
            self._flat_cache[("pbr", index)] = attrs
        return draw(fb, pbr.program, attrs, m.faces, u, **kw)

    def _draw_gltf_phong(self, fb: Framebuffer, part: Part, texture, material: lighting.Material,
                         view, proj, kw: dict) -> DrawStats:
        """A part with a file's material: its base colour, alpha mode and sidedness (gltf_phong)."""
        from pyraster.shaders import gltf_phong

        m, a = part.mesh, part.mesh.attributes
        textured = texture is not None and "uv" in a
        u = gltf_phong.uniforms(part.model, view, proj, self.lights, material, lights_in=self.lights_in,
                                base_color_factor=m.color, alpha_mode=m.material.alpha_mode,
                                alpha_cutoff=m.material.alpha_cutoff, texture=texture if textured else None)
        attrs = {"position": a["position"], "normal": a["normal"]}
        if textured:
            attrs["uv"] = a["uv"]
        if "color" in a:
            attrs["color"] = _rgba(a["color"])
        return draw(fb, gltf_phong.pick(textured, "color" in a), attrs, m.faces, u, **kw)

    def summary(self) -> str:
        """One line about the last frame: triangles, fragments, time, and compilation."""
        tris = sum(s.triangles for s in self.last_stats)
        frags = sum(s.fragments for s in self.last_stats)
        note = " (including compilation of a new program variant)" if self.last_compiled else ""
        return f"{tris} triangles, {frags} fragments, {self.last_seconds * 1000:.0f} ms{note}"


def show(mesh=None, shader: str | Program | None = None, *, size: tuple[int, int] = (480, 360),
         camera: Optional[Camera | SceneCamera] = None, quiet: bool = False, **options) -> Framebuffer:
    """Render ``mesh`` with ``shader`` and return the framebuffer (Jupyter displays it inline).

    ``mesh`` and ``shader`` as for ``Renderer`` (``options``: its keyword arguments); ``camera``
    None frames the whole scene, a ``SceneCamera`` looks through one of the file's. When the
    draw compiled a new program variant (a new or edited shader), the time it took is printed, so
    the cost of an edit is visible in the notebook.

    >>> fb = show(shader="depth", size=(32, 24), quiet=True)
    >>> fb.shape
    (24, 32)
    """
    r = Renderer(mesh, shader, **options)
    fb = r.render(camera, size)
    if r.last_compiled and not quiet:
        print(f"compiled a new program variant: this frame took {r.last_seconds:.2f} s "
              f"({sum(s.fragments for s in r.last_stats)} fragments)")
    return fb
