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
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from pyraster import DrawStats, Framebuffer, Program, draw, lighting, meshes, scene

__all__ = ["SHADERS", "Camera", "Part", "Renderer", "load", "show", "default_lights"]

SHADERS = ("flat", "gouraud", "phong", "textured", "normals", "depth", "wireframe")
BACKGROUND = (0.08, 0.08, 0.1, 1.0)
FIT_MARGIN = 1.08  # a fitted camera backs off this much further, so the mesh never touches the border


def default_lights() -> list[lighting.Light]:
    """A key light above and right of the camera and a dim fill light from the left (eye space)."""
    return [lighting.directional((0.3, 0.6, 1.0), (0.85, 0.85, 0.85)),
            lighting.directional((-0.7, 0.1, 0.5), (0.25, 0.25, 0.3))]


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


def _rotate_y(v: np.ndarray, degrees: float) -> np.ndarray:
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]])


# ----------------------------------------------------------------------------------------------
# Geometry


@dataclasses.dataclass
class Part:
    """One mesh of a scene: its data (``meshes.MeshData``) and its model matrix (4, 4)."""
    mesh: meshes.MeshData
    model: np.ndarray
    name: str = ""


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


def _parts(source) -> tuple[list[Part], Any]:
    """Parts of anything ``Renderer`` takes, and the scene's camera as (camera -> world (4, 4),
    vertical field of view in degrees), for a trimesh.Scene that has one, else None."""
    if source is None:
        return _default_scene(), None
    if isinstance(source, (str, os.PathLike)):
        source = load(source)
    if isinstance(source, meshes.MeshData):
        return [Part(source, np.eye(4))], None
    if isinstance(source, scene.Mesh):
        data = meshes.MeshData({"position": source.positions, "normal": source.normals, "uv": source.uvs},
                               source.faces, None, (0.8, 0.8, 0.8, 1.0))
        return [Part(data, np.eye(4))], None
    import trimesh  # only here: ~1 s of import that the built-in scene and pyraster's meshes do without

    if isinstance(source, trimesh.Trimesh):
        return [Part(meshes.from_trimesh(source), np.eye(4))], None
    if isinstance(source, trimesh.Scene):
        parts = []
        for node in source.graph.nodes_geometry:
            transform, geom_name = source.graph[node]
            geom = source.geometry.get(geom_name)
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue  # points and paths have no triangles to draw
            parts.append(Part(meshes.from_trimesh(geom), np.asarray(transform, np.float64), str(node)))
        if not parts:
            raise ValueError("the trimesh.Scene has no triangle meshes")
        cam = None
        if source.has_camera:
            # trimesh's camera looks down its own -z with +y up, as OpenGL's eye space does.
            cam = (np.asarray(source.camera_transform, np.float64), float(np.asarray(source.camera.fov)[1]))
        return parts, cam
    raise TypeError("mesh must be None, a file path, a trimesh.Trimesh or trimesh.Scene, a "
                    f"pyraster.scene.Mesh or a pyraster.meshes.MeshData; got {type(source).__name__}")


def _checker(n: int = 8, size: int = 256) -> Any:
    from pyraster.textures import Texture

    cells = (np.add.outer(np.arange(size) * n // size, np.arange(size) * n // size) % 2).astype(np.float64)
    rgb = np.stack([0.9 - 0.55 * cells, 0.88 - 0.5 * cells, 0.8 - 0.35 * cells], -1)
    return Texture(rgb, mipmap=True, filter="linear", wrap="repeat")


# ----------------------------------------------------------------------------------------------
# Rendering


class Renderer:
    """Geometry prepared once, drawn from any camera at any size with one shading set.

    Parameters
    ----------
    mesh : None, path, trimesh.Trimesh, trimesh.Scene, pyraster.scene.Mesh or meshes.MeshData
        What to draw; None is the built-in default scene (a sphere). A ``trimesh.Scene`` is drawn
        as a whole: each node's geometry with its transform, material, texture and colours, seen
        by the scene's camera when it has one (``Renderer.scene_camera``).
    shader : {"flat", "gouraud", "phong", "textured", "normals", "depth", "wireframe"} or Program
        A built-in set. flat, Gouraud and Phong are lit by ``lights`` (their base colour is the
        mesh's texture, else its vertex or face colours, else its material colour); "wireframe"
        is the triangles' edges over a Phong-lit surface of the material colour (``uniforms`` may
        set ``line_width`` in pixels and ``line_color``, see ``pyraster.shaders.wireframe``); "textured" is
        Phong with the texture, or a checkerboard on meshes that have texture coordinates but no
        image. A ``Program`` of your own gets the attributes ``position``, ``normal`` (and ``uv``,
        ``color`` when the mesh has them) and the uniforms of ``lighting.uniforms`` plus
        ``depth_range``, ``texture`` when there is one, and ``uniforms``.
    lights : list of lighting.Light, optional
        In eye space (they move with the camera); default ``default_lights()``.
    background : 4 floats
        Clear colour, RGBA in [0, 1].
    cull : {"back", "none", "front"}
    uniforms : mapping, optional
        Extra uniforms for a ``Program`` of your own, or the wireframe set's line options.
    material : lighting.Material, optional
        The material of every part (lit sets and a ``Program``'s lighting uniforms); by default
        each part's base colour with ka 0.15, kd 0.75, ks 0.35 and shininess 40.
    """

    def __init__(self, mesh=None, shader: str | Program = "phong", *,
                 lights: Optional[Sequence[lighting.Light]] = None,
                 background: Sequence[float] = BACKGROUND, cull: str = "back",
                 uniforms: Optional[dict] = None, material: Optional[lighting.Material] = None) -> None:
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
        self.lights = list(default_lights() if lights is None else lights)
        if len(self.lights) > lighting.MAX_LIGHTS:
            raise ValueError(f"at most {lighting.MAX_LIGHTS} lights, got {len(self.lights)}")
        got = _parts(mesh)
        self.parts, self.scene_camera = got[0], got[1]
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
        allw = np.concatenate(world)
        self.bounds = np.stack([allw.min(0), allw.max(0)])  # (2, 3) world-space box
        self.centre = (self.bounds[0] + self.bounds[1]) / 2.0
        # The sphere about the box centre through the farthest vertex: tighter than the box's.
        self.radius = float(np.sqrt(((allw - self.centre) ** 2).sum(1).max()))
        self._flat_cache: dict[int, dict] = {}
        self._checker = None
        self.last_stats: list[DrawStats] = []
        self.last_seconds = 0.0
        self.last_compiled = False

    def camera_matrices(self, camera: Optional[Camera], aspect: float) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection): ``camera``'s, else the scene's own camera, else the default orbit."""
        if camera is None and self.scene_camera is not None:
            return self._scene_camera_matrices(aspect)
        return (camera or Camera()).matrices(self.centre, self.radius, aspect)

    def _scene_camera_matrices(self, aspect: float) -> tuple[np.ndarray, np.ndarray]:
        transform, fovy = self.scene_camera
        view = np.linalg.inv(transform)  # camera -> world, inverted
        eye = transform[:3, 3]
        radius = max(self.radius, 1e-9)
        d = float(np.linalg.norm(eye - self.centre))
        near = max(d - radius * 1.05, (d + radius) * 1e-3)
        return view, scene.perspective(fovy, aspect, near, d + radius * 1.05)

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
        if camera is not None and not isinstance(camera, Camera):
            raise TypeError(f"camera must be a pyraster.view.Camera or None, got {type(camera).__name__}")
        if framebuffer is None:
            if (not isinstance(size, (tuple, list)) or len(size) != 2):
                raise TypeError(f"size must be (width, height), got {size!r}")
            extra = [] if outputs is None else [o for o in outputs if o != "color"]
            framebuffer = Framebuffer(*size, attachments=extra)
        elif not isinstance(framebuffer, Framebuffer):
            raise TypeError(f"framebuffer must be a pyraster.Framebuffer, got {type(framebuffer).__name__}")
        fb = framebuffer.clear(self.background)
        view, proj = self.camera_matrices(camera, fb.width / fb.height)
        t0 = time.perf_counter()
        self.last_stats = []
        for i, p in enumerate(self.parts):
            # built-in outputs such as depth_linear need the camera; draw_id tells the parts apart
            kw = {"cull": self.cull} if outputs is None else {
                "cull": self.cull, "outputs": tuple(outputs), "projection": proj, "draw_id": i}
            self.last_stats.append(self._draw_part(fb, i, p, view, proj, kw))
        self.last_seconds = time.perf_counter() - t0
        self.last_compiled = any(s.compiled for s in self.last_stats)
        return fb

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
            u = lighting.uniforms(model, view, proj, self.lights, material)
            u["depth_range"] = depth.uniforms(model, view, proj)["depth_range"]
            if texture is not None:
                u["texture"] = texture
            u.update(self.uniforms)
            return draw(fb, shader, a, m.faces, u, **kw)
        if shader == "normals":
            return draw(fb, normals.program, {"position": a["position"], "normal": a["normal"]}, m.faces,
                        normals.uniforms(model, view, proj), **kw)
        if shader == "depth":
            return draw(fb, depth.program, {"position": a["position"]}, m.faces,
                        depth.uniforms(model, view, proj), **kw)
        if shader == "wireframe":
            lines = {k: v for k, v in self.uniforms.items() if k in ("line_width", "line_color")}
            u = wireframe.uniforms(model, view, proj, self.lights, material, **lines)
            return draw(fb, wireframe.program, {"position": a["position"], "normal": a["normal"]}, m.faces,
                        u, **kw)
        u = lighting.uniforms(model, view, proj, self.lights, material)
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

    def summary(self) -> str:
        """One line about the last frame: triangles, fragments, time, and compilation."""
        tris = sum(s.triangles for s in self.last_stats)
        frags = sum(s.fragments for s in self.last_stats)
        note = " (including compilation of a new program variant)" if self.last_compiled else ""
        return f"{tris} triangles, {frags} fragments, {self.last_seconds * 1000:.0f} ms{note}"


def show(mesh=None, shader: str | Program = "phong", *, size: tuple[int, int] = (480, 360),
         camera: Optional[Camera] = None, quiet: bool = False, **options) -> Framebuffer:
    """Render ``mesh`` with ``shader`` and return the framebuffer (Jupyter displays it inline).

    ``mesh`` and ``shader`` as for ``Renderer`` (``options``: its keyword arguments). When the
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
