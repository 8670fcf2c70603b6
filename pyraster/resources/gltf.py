"""What trimesh does not read from a glTF 2.0 file: every camera and the KHR_lights_punctual lights,
each placed by its node's world transform (through every parent node).

Stage: none (inputs to a draw). trimesh loads a glTF's meshes, materials and node hierarchy, but
keeps only the first camera, placed by its own node's local matrix (a camera under a scaled or
moved parent ends up elsewhere), and no lights. This module reads the file's JSON (a ``.gltf``, or
the JSON chunk of a ``.glb``) and composes the node transforms of the default scene itself.

>>> doc = {"scenes": [{"nodes": [0]}], "nodes": [{"scale": [2, 2, 2], "children": [1]},
...        {"translation": [0, 0, 5], "camera": 0}], "cameras": [{"type": "perspective",
...        "perspective": {"yfov": 0.8, "znear": 0.1}}]}
>>> cam = cameras(doc)[0]
>>> cam.camera_to_world[:3, 3].tolist(), float(cam.camera_to_world[0, 0])
([0.0, 0.0, 10.0], 1.0)
"""
from __future__ import annotations

import dataclasses
import json
import math
import struct
from pathlib import Path
from typing import Optional

import numpy as np

__all__ = ["SceneCamera", "SceneLight", "read_json", "world_transforms", "cameras", "lights"]

GLB_MAGIC = 0x46546C67  # "glTF"
GLB_JSON = 0x4E4F534A  # "JSON"


@dataclasses.dataclass(frozen=True)
class SceneCamera:
    """A glTF camera placed in the scene.

    Parameters
    ----------
    name : str
        The camera's name, else its node's, else ``"camera<i>"``.
    camera_to_world : (4, 4) float64
        The node's world transform with its scale removed (a rigid motion): the camera looks down
        its -z axis with +y up, as OpenGL's eye space does; ``view = inv(camera_to_world)``.
    kind : {"perspective", "orthographic"}
    yfov : float
        Vertical field of view in degrees (perspective).
    xmag, ymag : float
        Half the width and height of the view in scene units (orthographic).
    znear : float
    zfar : float or None
        None: an infinite far plane (perspective).
    aspect : float or None
        The file's width/height, when given (the image's aspect is used to draw).
    """
    name: str
    camera_to_world: np.ndarray
    kind: str = "perspective"
    yfov: float = 50.0
    xmag: float = 1.0
    ymag: float = 1.0
    znear: float = 0.01
    zfar: Optional[float] = None
    aspect: Optional[float] = None


@dataclasses.dataclass(frozen=True)
class SceneLight:
    """A KHR_lights_punctual light placed in the scene (world space).

    ``kind`` is "directional", "point" or "spot"; ``color`` linear RGB; ``intensity`` in lux
    (directional) or candela (point, spot); ``position`` the node's world origin; ``direction``
    the way the light shines (the node's -z axis, unit); ``range`` None for no cut-off;
    ``inner_cone`` and ``outer_cone`` in radians (spot).
    """
    name: str
    kind: str
    color: tuple
    intensity: float
    position: tuple
    direction: tuple
    range: Optional[float] = None
    inner_cone: float = 0.0
    outer_cone: float = math.pi / 4.0


def read_json(path: str | Path) -> dict:
    """The JSON document of a ``.gltf`` file or of a ``.glb`` file's first chunk.

    Raises ``ValueError`` naming the problem for a file that is neither."""
    data = Path(path).read_bytes()
    if len(data) >= 12 and struct.unpack_from("<I", data, 0)[0] == GLB_MAGIC:
        if len(data) < 20:
            raise ValueError(f"{path}: a truncated .glb file")
        length, kind = struct.unpack_from("<II", data, 12)
        if kind != GLB_JSON or 20 + length > len(data):
            raise ValueError(f"{path}: the .glb file's first chunk is not its JSON")
        data = data[20:20 + length]
    try:
        doc = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not a glTF file ({e})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: not a glTF file (its JSON is not an object)")
    return doc


def _local(node: dict) -> np.ndarray:
    """A node's local matrix: ``matrix`` (column-major), else T * R * S."""
    if "matrix" in node:
        m = np.asarray(node["matrix"], dtype=np.float64)
        if m.shape != (16,):
            raise ValueError(f"a node's matrix must have 16 numbers, got {m.shape}")
        return m.reshape(4, 4).T
    t = np.asarray(node.get("translation", (0.0, 0.0, 0.0)), dtype=np.float64)
    x, y, z, w = (float(c) for c in node.get("rotation", (0.0, 0.0, 0.0, 1.0)))
    s = np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * s[None, :]
    m[:3, 3] = t
    return m


def world_transforms(doc: dict) -> dict[int, np.ndarray]:
    """Node index -> world matrix (4, 4) for every node of the default scene (``scene``, else the
    first; every root node when the file has no scenes)."""
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes", [])
    if scenes:
        roots = scenes[int(doc.get("scene", 0))].get("nodes", [])
    else:
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    out: dict[int, np.ndarray] = {}
    stack = [(int(i), np.eye(4)) for i in roots]
    while stack:
        i, parent = stack.pop()
        if i in out or not 0 <= i < len(nodes):
            continue  # a malformed file's cycle or bad index: each node is placed once
        out[i] = parent @ _local(nodes[i])
        stack.extend((int(c), out[i]) for c in nodes[i].get("children", []))
    return out


def _rigid(m: np.ndarray) -> np.ndarray:
    """The matrix with the scale taken out of its axes: the rotation and translation."""
    r = m.copy()
    for k in range(3):
        length = np.linalg.norm(r[:3, k])
        if length > 0:
            r[:3, k] /= length
    return r


def cameras(doc: dict) -> list[SceneCamera]:
    """Every camera node of the default scene, in node order."""
    defs = doc.get("cameras", [])
    out = []
    for i, world in sorted(world_transforms(doc).items()):
        node = doc["nodes"][i]
        if "camera" not in node or not 0 <= int(node["camera"]) < len(defs):
            continue
        c = defs[int(node["camera"])]
        name = c.get("name") or node.get("name") or f"camera{len(out)}"
        if c.get("type") == "orthographic":
            o = c.get("orthographic", {})
            out.append(SceneCamera(name, _rigid(world), "orthographic", xmag=abs(float(o.get("xmag", 1.0))),
                                   ymag=abs(float(o.get("ymag", 1.0))), znear=float(o.get("znear", 0.0)),
                                   zfar=float(o.get("zfar", 100.0))))
        else:
            p = c.get("perspective", {})
            zfar = p.get("zfar")
            out.append(SceneCamera(name, _rigid(world), "perspective",
                                   yfov=math.degrees(float(p.get("yfov", math.radians(50.0)))),
                                   znear=float(p.get("znear", 0.01)),
                                   zfar=None if zfar is None else float(zfar),
                                   aspect=p.get("aspectRatio")))
    return out


def lights(doc: dict) -> list[SceneLight]:
    """Every KHR_lights_punctual light of the default scene, in node order."""
    defs = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    out = []
    for i, world in sorted(world_transforms(doc).items()):
        ext = doc["nodes"][i].get("extensions", {}).get("KHR_lights_punctual", {})
        if "light" not in ext or not 0 <= int(ext["light"]) < len(defs):
            continue
        d = defs[int(ext["light"])]
        kind = d.get("type", "point")
        if kind not in ("directional", "point", "spot"):
            continue
        rigid = _rigid(world)
        spot = d.get("spot", {})
        out.append(SceneLight(
            name=d.get("name") or doc["nodes"][i].get("name") or f"light{len(out)}", kind=kind,
            color=tuple(float(c) for c in d.get("color", (1.0, 1.0, 1.0))),
            intensity=float(d.get("intensity", 1.0)), position=tuple(float(x) for x in rigid[:3, 3]),
            direction=tuple(float(x) for x in -rigid[:3, 2]),
            range=None if d.get("range") is None else float(d["range"]),
            inner_cone=float(spot.get("innerConeAngle", 0.0)),
            outer_cone=float(spot.get("outerConeAngle", math.pi / 4.0))))
    return out
