"""Built-in shader sets, each a plain Python file with its vertex and fragment shader side by side.

Import them as ``pyraster.shaders.<name>``; each module exposes ``vs``, ``fs`` and ``program``, a
ready ``pyraster.Program``. They are also the examples to copy when writing your own.

- ``unlit``: per-vertex colour. ``diffuse``: Lambert, one directional light.
- ``flat``, ``gouraud``, ``phong``: the classic three, one lighting model (``blinn_phong.shade``,
  ambient + diffuse + Blinn-Phong or Phong specular, up to 4 directional or point lights) evaluated
  per vertex and held flat over each triangle (``pr.flat``), per vertex and interpolated, or per
  fragment; each has ``uniforms(model, view, projection, lights,
  material)`` (see ``pyraster.lighting``) and a ``program_vertex_color`` taking the base colour per
  vertex.
- ``normals``: eye-space normals as colour. ``depth``: linear eye depth as grey.
- ``wireframe``: the triangles' edges, a constant width in pixels and anti-aliased, over a
  Phong-lit surface, from the rasterizer's barycentrics (hidden edges hidden by the surface).
- ``textured``: a texture (``pyraster.Texture``) as the base colour, unlit (``program``) or with
  Phong lighting (``program_phong``); trilinear mipmapping from the exact uv derivatives.
- ``gltf_phong``: a glTF material (base colour factor x texture x vertex colour, alpha modes,
  double-sided lighting) through the Phong set's lighting; what ``pyraster.view`` draws scene
  files with under the "phong" and "textured" sets.
"""
from __future__ import annotations

from . import (
               blinn_phong,
               depth,
               diffuse,
               flat,
               gltf_phong,
               gouraud,
               normals,
               phong,
               textured,
               unlit,
               wireframe,
)

__all__ = ["blinn_phong", "depth", "diffuse", "flat", "gltf_phong", "gouraud", "normals", "phong", "textured",
           "unlit", "wireframe"]
