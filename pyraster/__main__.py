"""Command line: ``python -m pyraster render [MESH] -o out.png`` (also installed as ``pyraster``)."""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np


def _load_mesh(path: str):
    from pyraster import meshes

    m = meshes.load(path)
    return m.attributes["position"], m.faces, m.attributes["normal"]


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 800x600, got {text!r}") from None
    return w, h


def render(mesh: str | None, out: str, size: tuple[int, int], cull: str = "back") -> str:
    """Render ``mesh`` (or the built-in sphere) with the diffuse shader to ``out``; returns a summary."""
    import pyraster as pr
    from pyraster import scene
    from pyraster.shaders import diffuse

    if mesh is None:
        verts, faces = scene.icosphere(4)
        normals = verts.copy()
    else:
        verts, faces, normals = _load_mesh(mesh)
    w, h = size
    fb = pr.Framebuffer(w, h).clear((0.08, 0.08, 0.1, 1.0))
    view, proj = scene.fit_camera(verts, aspect=w / h)
    t0 = time.perf_counter()
    stats = pr.draw(fb, diffuse.program, {"position": verts, "normal": normals}, faces,
                    {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view),
                     "light_dir": tuple(np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])),
                     "color": (0.9, 0.75, 0.55), "ambient": 0.12}, cull=cull)
    dt = time.perf_counter() - t0
    fb.save(out)
    return (f"wrote {out}: {w}x{h}, {stats.triangles} triangles, {stats.fragments} fragments, "
            f"{dt * 1000:.0f} ms{' (including compilation)' if stats.compiled else ''}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pyraster", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a mesh (default: a built-in sphere) to an image")
    r.add_argument("mesh", nargs="?", help="any mesh file trimesh reads (OBJ, PLY, STL, OFF, GLB)")
    r.add_argument("-o", "--output", default="pyraster.png", help="output image (default pyraster.png)")
    r.add_argument("--size", type=_size, default=(800, 600), help="WxH (default 800x600)")
    r.add_argument("--cull", choices=("none", "back", "front"), default="back")
    args = parser.parse_args(argv)
    try:
        print(render(args.mesh, args.output, args.size, args.cull))
    except (OSError, ValueError) as e:
        print(f"pyraster: error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
