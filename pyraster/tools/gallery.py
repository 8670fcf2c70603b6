"""The README gallery: one scene through each shading set, rendered by pyraster itself.

Run ``python -m pyraster.gallery [OUTPUT_DIR]`` (default ``docs/gallery``): writes flat.png,
gouraud.png, phong.png, normals.png, depth.png, wireframe.png and textured.png, 320x240 each, and
aux_color.png, aux_depth.png, aux_ids.png, aux_normal.png (one MSAA draw writing four attachments),
pbr_grid.png (``shaders/pbr.py``: a metallic x roughness grid of spheres, into an sRGB framebuffer),
and shadow.png, ssao.png and deferred.png (multi-pass: ``render_multipass``), of a coarse torus
lit by a directional and a point light (textured: a procedural checkerboard, trilinear mipmapped,
on the torus and on a floor receding to the horizon). The torus is coarse on purpose, so that flat
shading shows its facets and Gouraud smears the highlight that Phong keeps.

``python -m pyraster.gallery --notebooks [NOTEBOOK ...]`` (default every ``notebooks/*.ipynb``)
runs each notebook top to bottom in a fresh Jupyter kernel (nbclient and ipykernel, from the
``test`` extra) and writes it back with its outputs, so a reader browsing the repository sees the
images; the tests execute the same notebooks the same way (``execute_notebook``).
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Optional

import numpy as np

W, H = 320, 240
NOTEBOOK_CELL_TIMEOUT = 300  # seconds; a cold cell compiles one or two programs


def render_all(out_dir: str | Path) -> list[Path]:
    """Render every image of the gallery into ``out_dir``; returns the files written."""
    import pyraster as pr
    from pyraster import lighting, scene
    from pyraster.shaders import depth, flat, gouraud, normals, phong, textured, wireframe

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mesh = scene.torus(1.0, 0.4, 24, 12)
    model = np.eye(4)
    view = scene.look_at((0.0, 2.4, 3.3), (0.0, -0.1, 0.0))
    proj = scene.perspective(40.0, W / H, 0.5, 10.0)
    lights = [lighting.directional((0.3, 0.6, 1.0), (0.8, 0.8, 0.8)),
              lighting.point((1.5, 1.0, 1.0), (0.6, 0.5, 0.3))]
    material = lighting.Material(color=(0.85, 0.35, 0.25), ka=0.15, kd=0.7, ks=0.6, shininess=48.0)
    lit = lighting.uniforms(model, view, proj, lights, material)
    smooth = {"position": mesh.positions, "normal": mesh.normals}
    jobs = {
        "flat": (flat.program, smooth, mesh.faces, lit),  # pr.flat on the indexed mesh
        "gouraud": (gouraud.program, smooth, mesh.faces, lit),
        "phong": (phong.program, smooth, mesh.faces, lit),
        "normals": (normals.program, smooth, mesh.faces, normals.uniforms(model, view, proj)),
        "depth": (depth.program, {"position": mesh.positions}, mesh.faces,
                  depth.uniforms(model, view, proj)),
        "wireframe": (wireframe.program, smooth, mesh.faces,
                      wireframe.uniforms(model, view, proj, lights, material, line_width=1.5)),
    }
    written = []
    for name, (program, attributes, faces, uniforms) in jobs.items():
        fb = pr.Framebuffer(W, H).clear((0.1, 0.1, 0.12, 1.0))
        pr.draw(fb, program, attributes, faces, uniforms, cull="back")
        path = out / f"{name}.png"
        fb.save(str(path))
        written.append(path)

    # Textured: a checkerboard on the torus (lit) and on a floor that recedes to the horizon,
    # where trilinear mipmapping turns the far checks grey instead of letting them shimmer.
    cells = (np.add.outer(np.arange(64) // 8, np.arange(64) // 8) % 2).astype(np.float64)
    rgb = np.stack([0.9 - 0.6 * cells, 0.85 - 0.5 * cells, 0.7 - 0.2 * cells], -1)
    checker = pr.Texture(rgb, mipmap=True, filter="linear", wrap="repeat")
    fb = pr.Framebuffer(W, H).clear((0.55, 0.7, 0.9, 1.0))
    floor = scene.plane(40.0, 1)
    floor_model = np.eye(4)
    floor_model[1, 3] = -0.45
    far = scene.perspective(40.0, W / H, 0.5, 60.0)  # the floor reaches far beyond the torus
    fu = {"mvp": far @ view @ floor_model, "texture": checker}
    pr.draw(fb, textured.program, {"position": floor.positions, "uv": floor.uvs * 20.0}, floor.faces, fu)
    tu = textured.uniforms(model, view, far, checker, lights, material)
    pr.draw(fb, textured.program_phong, {"position": mesh.positions, "normal": mesh.normals,
                                         "uv": mesh.uvs * (4.0, 2.0)}, mesh.faces, tu, cull="back")
    path = out / "textured.png"
    fb.save(str(path))
    written.append(path)

    # Auxiliary buffers of one draw: the Phong torus on a floor with MSAA 4x, writing colour,
    # eye-space depth, triangle ids and face normals at once (ids and depth resolve by the
    # nearest sample, colour by averaging).
    fb = pr.Framebuffer(W, H, samples=4, attachments=("triangle_id", "depth_linear", "normal"))
    fb.clear((0.1, 0.1, 0.12, 1.0))
    aux = ("color", "triangle_id", "depth_linear", "normal")
    floor = scene.plane(6.0, 4)
    pr.draw(fb, phong.program, {"position": floor.positions + (0.0, -0.45, 0.0),
                                "normal": floor.normals}, floor.faces,
            lighting.uniforms(model, view, proj, lights, lighting.Material(color=(0.6, 0.65, 0.7))),
            outputs=aux, projection=proj, cull="back")
    pr.draw(fb, phong.program, smooth, mesh.faces, lit, outputs=aux, projection=proj, cull="back")
    for name, file in (("color", "aux_color.png"), ("depth_linear", "aux_depth.png"),
                       ("triangle_id", "aux_ids.png"), ("normal", "aux_normal.png")):
        path = out / file
        fb.save(str(path), name)
        written.append(path)
    written.append(_pbr_grid(out / "pbr_grid.png"))
    written.append(gltf_model(out / "gltf_model.png"))
    return written + render_multipass(out)


def render_multipass(out_dir: str | Path) -> list[Path]:
    """The multi-pass images: shadow.png (``shaders.shadow``: two shadow maps of 2048^2, then the
    lit pass sampling them, 3x3 PCF), ssao.png (``shaders.post.ssao`` of its scene's depth
    and normals, a full-screen pass) and deferred.png (``shaders.deferred``: a G-buffer, then 32
    point lights in a full-screen pass)."""
    import pyraster as pr
    from pyraster.shaders import deferred, post, shadow, unlit

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fb, _ = shadow.render(W, H, 2048, pcf=1)
    written = [out / "shadow.png"]
    fb.save(str(written[0]))
    view, proj = shadow.camera(W, H)
    gb = pr.Framebuffer(W, H, attachments=("depth_linear", "normal"))
    for mesh, model, color, _ in shadow.default_scene():
        pr.draw(gb, unlit.program_uniform_color, {"position": mesh.positions}, mesh.faces,
                {"mvp": proj @ view @ model, "color": (*color, 1.0)}, outputs=("depth_linear", "normal"),
                projection=proj, cull="back")
    ao = post.ssao(gb, proj, radius=1.0)
    written.append(out / "ssao.png")
    ao.save(str(written[-1]))
    _, lit = deferred.render(W, H, n_lights=32)
    written.append(out / "deferred.png")
    lit.save(str(written[-1]))
    return written


def _pbr_grid(path: Path) -> Path:
    """glTF's metallic-roughness BRDF on a 5 x 5 grid of spheres: metallic 0 (top row) to 1
    (bottom), roughness 0.05 (left) to 1 (right); two lights and the built-in studio
    environment (image-based light: smooth metals mirror it); shaded in linear, encoded by an
    sRGB framebuffer, MSAA 4x."""
    import pyraster as pr
    from pyraster import environment, lighting, scene
    from pyraster.shaders import pbr

    sphere = scene.uv_sphere(48, 24, radius=0.42)
    view = scene.look_at((0.0, 0.0, 12.0), (0.0, 0.0, 0.0))
    proj = scene.perspective(24.0, W / H, 1.0, 30.0)
    lights = [lighting.directional((-0.4, 0.6, 1.0), (1.0, 0.95, 0.9)),
              lighting.point((4.0, 3.0, 6.0), (0.5, 0.55, 0.7))]
    fb = pr.Framebuffer(W, H, samples=4, srgb=True).clear((0.02, 0.02, 0.025, 1.0))
    attrs = {"position": sphere.positions, "normal": sphere.normals}
    studio = environment.Environment.studio()
    for i, metallic in enumerate(np.linspace(0.0, 1.0, 5)):
        for j, rough in enumerate((0.05, 0.25, 0.5, 0.75, 1.0)):
            model = np.eye(4)
            model[:3, 3] = ((j - 2) * 1.15, (2 - i) * 0.92, 0.0)
            factors = pbr.Factors(base_color=(0.9, 0.35, 0.15, 1.0), metallic=float(metallic),
                                  roughness=rough)
            pr.draw(fb, pbr.program_untextured, attrs, sphere.faces,
                    pbr.uniforms(model, view, proj, lights, factors, environment=studio), cull="back")
    fb.save(str(path))
    return path


def write_textured_gltf(path: str | Path) -> Path:
    """Write a textured glTF 2.0 model (``.glb``, built with trimesh): a sphere with a base-colour
    texture (sRGB tiles with dark grout), a metallic-roughness texture (the tiles are polished
    metal, the grout rough dielectric) and a tangent-space normal map that bevels each tile's
    edges. ``tests/test_gltf_pbr.py`` builds and checks the same file."""
    import trimesh
    from PIL import Image
    from trimesh.visual import TextureVisuals
    from trimesh.visual.material import PBRMaterial

    from pyraster import scene

    n = 128
    s, t = np.meshgrid((np.arange(n) + 0.5) / n * 8.0 % 1.0, (np.arange(n) + 0.5) / n * 4.0 % 1.0)
    grout = (np.minimum(s, 1.0 - s) < 0.08) | (np.minimum(t, 1.0 - t) < 0.08)
    base = np.where(grout[..., None], [40, 36, 32], np.where(((np.arange(n) * 8 // n)[None, :] + (
        np.arange(n) * 4 // n)[:, None])[..., None] % 2 == 0, [230, 170, 60], [70, 120, 200]))
    mr = np.zeros((n, n, 3), np.uint8)
    mr[..., 1] = np.where(grout, 230, 60)  # G: roughness
    mr[..., 2] = np.where(grout, 0, 255)  # B: metallic
    # bevels: the normal leans out of each tile near its edges (x along u, y along v)
    tilt_x = np.clip((0.2 - s) / 0.12, 0, 1) - np.clip((s - 0.8) / 0.12, 0, 1)
    tilt_y = np.clip((0.2 - t) / 0.12, 0, 1) - np.clip((t - 0.8) / 0.12, 0, 1)
    nrm = np.stack([-0.6 * tilt_x, 0.6 * tilt_y, np.ones_like(s)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    material = PBRMaterial(baseColorTexture=Image.fromarray(base.astype(np.uint8), "RGB"),
                           metallicRoughnessTexture=Image.fromarray(mr, "RGB"),
                           normalTexture=Image.fromarray(np.round((nrm + 1) * 127.5).astype(np.uint8), "RGB"),
                           metallicFactor=1.0, roughnessFactor=1.0)
    sphere = scene.uv_sphere(64, 32, radius=1.0)
    mesh = trimesh.Trimesh(sphere.positions, sphere.faces, vertex_normals=sphere.normals, process=False)
    mesh.visual = TextureVisuals(uv=sphere.uvs, material=material)
    path = Path(path)
    path.write_bytes(trimesh.Scene(mesh).export(file_type="glb"))
    return path


def gltf_model(path: Path) -> Path:
    """``write_textured_gltf``'s model as ``pyraster render model.glb`` shows it: the pbr set by
    default (its five textures, an sRGB framebuffer, MSAA 4x), framed, three-point lights."""
    from pyraster import Framebuffer, view

    with tempfile.TemporaryDirectory() as tmp:
        model = write_textured_gltf(Path(tmp) / "tiles.glb")
        r = view.Renderer(str(model))
        fb = r.render(view.Camera(azimuth=30.0, elevation=20.0),
                      framebuffer=Framebuffer(W, H, samples=4, srgb=True))
    fb.save(str(path))
    return path


def execute_notebook(path: str | Path, cwd: Optional[str | Path] = None,
                     timeout: int = NOTEBOOK_CELL_TIMEOUT) -> Any:
    """Run a notebook top to bottom in a fresh ``python3`` kernel; returns the executed
    ``nbformat`` notebook. Raises ``nbclient.exceptions.CellExecutionError`` (with the failing
    cell's source and traceback) when a cell fails. The kernel inherits this process's
    environment (``PYRASTER_CACHE_DIR`` among it) and runs in ``cwd`` (default: a scratch folder,
    so files a notebook writes land nowhere near the repository)."""
    import nbclient
    import nbformat

    nb = nbformat.read(str(path), as_version=4)
    with tempfile.TemporaryDirectory(prefix="pyraster-notebook-") as scratch:
        client = nbclient.NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                                         resources={"metadata": {"path": str(cwd or scratch)}})
        client.execute(env=dict(os.environ))
    return nb


def write_notebooks(paths: list[Path]) -> None:
    """Execute each notebook and write it back in place, outputs included (atomically)."""
    import nbformat

    for path in paths:
        nb = execute_notebook(path)
        tmp = path.with_name(path.name + ".tmp")
        nbformat.write(nb, str(tmp))
        os.replace(tmp, path)
        print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "--notebooks":
        paths = [Path(p) for p in args[1:]] or sorted(Path("notebooks").glob("*.ipynb"))
        write_notebooks(paths)
        return 0
    for path in render_all(args[0] if args else "docs/gallery"):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
