"""Mesh helpers on the Python side: loading through trimesh, face normals, averaged vertex normals,
un-indexing for flat shading.

Stage: none (inputs to a draw). Meshes are ``positions`` (n, 3) float and ``faces`` (m, 3) int,
counter-clockwise seen from outside (OpenGL's front faces), as ``pyraster.scene`` builds them and
trimesh loads them. Everything here is plain numpy, float64.

Vertex normals, when a mesh has none, are averages of the normals of the faces around each vertex.
Three weightings are offered, as in the literature (Jin, Lewis and West, "A comparison of algorithms
for vertex normal computation", 2005):

- ``"uniform"`` (default): the normalized sum of the adjacent faces' *unit* normals (Gouraud's
  original average). Each triangle counts once, so the result depends on how a surface is
  triangulated: at a corner of a cube split into triangles, a face cut into two triangles there
  counts twice.
- ``"area"``: the normalized sum of the faces' *unnormalized* normals (cross products, whose length
  is twice the area). Big triangles count more; still depends on the triangulation (two halves of
  a square count as much as the square, but a corner touched by one half sees only half).
- ``"angle"``: unit normals weighted by the triangle's angle at the vertex (Thürmer and Wüthrich,
  1998). Independent of the triangulation: a cube corner gets exactly (1, 1, 1)/sqrt(3) whichever
  way its faces are split, as the three faces each span 90 degrees there.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["face_normals", "vertex_normals", "unindex", "edges", "flat_attributes", "MeshData",
           "from_trimesh", "load"]

WEIGHTINGS = ("uniform", "area", "angle")


def _mesh(positions, faces) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(positions, dtype=np.float64)
    f = np.asarray(faces)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must be (n, 3), got {p.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or f.dtype.kind not in "iu":
        raise ValueError(f"faces must be an (m, 3) integer array, got {f.dtype} {f.shape}")
    if f.size and (f.min() < 0 or f.max() >= len(p)):
        raise ValueError(f"faces index vertices outside 0..{len(p) - 1}")
    return p, f.astype(np.int64)


def _normalized(v: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; zero rows (degenerate triangles) stay zero."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def face_normals(positions, faces, normalize: bool = True) -> np.ndarray:
    """Each triangle's normal, ``(p1 - p0) x (p2 - p0)``: (m, 3), pointing out of counter-clockwise
    faces. Unit length (zero for degenerate triangles), or, with ``normalize=False``, twice the
    triangle's area long."""
    p, f = _mesh(positions, faces)
    n = np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])
    return _normalized(n) if normalize else n


def _corner_angles(p: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(m, 3) interior angles of each triangle at its three corners, in radians."""
    out = np.empty(f.shape, dtype=np.float64)
    for k in range(3):
        a = p[f[:, (k + 1) % 3]] - p[f[:, k]]
        b = p[f[:, (k + 2) % 3]] - p[f[:, k]]
        # atan2(|a x b|, a . b) is accurate for angles near 0 and 180 degrees, where acos is not.
        out[:, k] = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    return out


def vertex_normals(positions, faces, weighting: str = "uniform") -> np.ndarray:
    """Vertex normals from the adjacent faces: (n, 3) unit vectors (zero for unused vertices).

    ``weighting`` is ``"uniform"`` (normalized sum of unit face normals), ``"area"`` (of the
    unnormalized cross products) or ``"angle"`` (unit normals times the corner angle); see the
    module docstring for how they differ. Vertices are shared only through ``faces``: a mesh split
    at its seams (duplicated positions) gets a crease there.
    """
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
    p, f = _mesh(positions, faces)
    raw = face_normals(p, f, normalize=False)
    if weighting == "area":
        w = np.repeat(raw[:, None, :], 3, axis=1)
    else:
        unit = _normalized(raw)
        if weighting == "uniform":
            w = np.repeat(unit[:, None, :], 3, axis=1)
        else:
            w = unit[:, None, :] * _corner_angles(p, f)[:, :, None]
    acc = np.zeros_like(p)
    np.add.at(acc, f.reshape(-1), w.reshape(-1, 3))
    return _normalized(acc)


def unindex(faces, **attributes) -> dict[str, np.ndarray]:
    """Per-corner copies of per-vertex arrays: ``out[name][3 * t + k] = attributes[name][faces[t, k]]``,
    so that the mesh draws with ``indices=None`` and every triangle owns its three vertices."""
    f = np.asarray(faces).reshape(-1, 3).astype(np.int64)
    return {name: np.asarray(a)[f.reshape(-1)] for name, a in attributes.items()}


def edges(faces, boundary: bool = False) -> np.ndarray:
    """The mesh's unique edges as (k, 2) int64 vertex indices, each once whichever triangles share
    it, smaller index first, sorted: ``draw(..., edges(faces), primitive="lines")`` draws its
    wireframe.

    Parameters
    ----------
    faces : (m, 3) int array
    boundary : bool
        Only the edges used by a single triangle (the borders of an open mesh).
    """
    f = np.asarray(faces)
    if f.dtype.kind not in "iu" or f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must be an (m, 3) integer array, got {f.dtype} {f.shape}")
    e = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).astype(np.int64), axis=1)
    e = e[e[:, 0] != e[:, 1]]  # a degenerate triangle's zero-length edge
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return uniq[counts == 1] if boundary else uniq


def flat_attributes(positions, faces, colors=None) -> dict[str, np.ndarray]:
    """Attributes for flat shading (``pyraster.shaders.flat``), drawn with ``indices=None``.

    The pipeline has no flat (non-interpolated) varyings, so the mesh is un-indexed instead: each
    triangle's three vertices get their own copies carrying the same per-triangle values, and any
    varying computed from those is constant across the triangle.

    - ``position`` (3m, 3): the corners, in triangle order.
    - ``normal`` (3m, 3): the triangle's unit face normal (from its positions), on all three corners.
    - ``centroid`` (3m, 3): the triangle's centroid, on all three corners (point lights are
      evaluated there).
    - ``color`` (3m, c), when ``colors`` (n, c) per-vertex colours are given: the mean of the
      triangle's three vertex colours, on all three corners.
    """
    p, f = _mesh(positions, faces)
    corners = p[f]  # (m, 3, 3)
    fn = face_normals(p, f)
    out = {
        "position": corners.reshape(-1, 3),
        "normal": np.repeat(fn, 3, axis=0),
        "centroid": np.repeat(corners.mean(axis=1), 3, axis=0),
    }
    if colors is not None:
        c = np.asarray(colors, dtype=np.float64)
        if c.ndim != 2 or len(c) != len(p):
            raise ValueError(f"colors must be (n, c) with n = {len(p)}, got {c.shape}")
        out["color"] = np.repeat(c[f].mean(axis=1), 3, axis=0)
    return out


class MeshData(NamedTuple):
    """A mesh ready to draw: ``pr.draw(fb, program, m.attributes, m.faces, {..., "texture": m.texture})``.

    attributes : dict of (n, c) float64 arrays: ``position`` and ``normal`` always, ``uv`` (s, t)
        when the mesh has texture coordinates, ``color`` (r, g, b, a in [0, 1]) when it has vertex
        or face colours (face colours un-index the mesh: three vertices per triangle).
    faces : (m, 3) int64
    texture : the material's image as a ``pyraster.Texture`` (mipmapped, trilinear, repeat), or None
    color : the material's base colour (r, g, b, a) as displayed (sRGB-encoded, as texels are:
        ``materials.display_color``), white when it has none
    material : the file's material as a ``pyraster.materials.Material`` (glTF metallic-roughness;
        its alpha mode and sidedness), or None when the mesh has none
    """
    attributes: dict
    faces: np.ndarray
    texture: object
    color: tuple
    material: object = None


def from_trimesh(mesh) -> MeshData:
    """Attributes, faces, texture, base colour and material of a ``trimesh.Trimesh``, wired as
    pyraster's shaders expect them (vertex normals from the file, else trimesh's average of face
    normals). The base colour is the material's (glTF ``baseColorFactor``, an MTL ``Kd``), also
    when it has no texture or the mesh no texture coordinates."""
    from .materials import display_color
    from .materials import from_trimesh as material_from_trimesh
    from .textures import Texture

    if not hasattr(mesh, "vertices") or not hasattr(mesh, "faces"):
        raise TypeError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise ValueError("the mesh has no triangles")
    attributes = {"position": np.asarray(mesh.vertices, np.float64),
                  "normal": np.asarray(mesh.vertex_normals, np.float64)}
    faces = np.asarray(mesh.faces, np.int64)
    texture, color, material = None, (1.0, 1.0, 1.0, 1.0), None
    visual = getattr(mesh, "visual", None)
    kind = getattr(visual, "kind", None)
    if kind == "vertex":
        attributes["color"] = np.asarray(visual.vertex_colors, np.float64) / 255.0
    elif kind == "face":
        # A colour per triangle: un-index, so that each triangle's corners carry its own colour
        # (shared vertices would blend the colours of the faces around them).
        fc = np.asarray(visual.face_colors, np.float64) / 255.0
        attributes = unindex(faces, **attributes)
        attributes["color"] = np.repeat(fc, 3, axis=0)
        faces = np.arange(3 * len(faces), dtype=np.int64).reshape(-1, 3)
    if getattr(visual, "material", None) is not None:
        # A glTF material without a texture (or a mesh without uvs) still has its base colour:
        # trimesh reports such meshes as kind "texture" or None, never with a colour of its own.
        material = material_from_trimesh(visual.material)
        color = display_color(material)
        has_uv = getattr(visual, "uv", None) is not None and len(visual.uv) == len(mesh.vertices)
        if has_uv:
            attributes["uv"] = np.asarray(visual.uv, np.float64)
            if material.base_color_texture is not None:
                texture = Texture(material.base_color_texture, mipmap=True, filter="linear", wrap="repeat")
    return MeshData(attributes, faces, texture, color, material)


def load(path: str) -> MeshData:
    """Load any mesh file trimesh reads (OBJ with its MTL and texture, PLY, STL, OFF, GLB, ...)
    as a single mesh; see ``from_trimesh``."""
    import os

    import trimesh

    if not os.path.isfile(path):
        raise ValueError(f"{path}: no such file")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # noqa: BLE001 - trimesh raises many kinds for unreadable files
        raise ValueError(f"{path}: cannot read it as a mesh ({e})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path}: no triangles found")
    return from_trimesh(mesh)
