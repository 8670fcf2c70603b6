"""Study 1, shading: flat, Gouraud and Phong on spheres from 80 to ~500k triangles, scored
against the ray-cast true sphere, against milliseconds per frame; the Pareto frontier marked.

The true image (``truth.render``) is the exact sphere lit by the same formula per pixel, so each
rasterized image's error mixes what tessellation costs (silhouette, facets) and what the shading
rate costs (flat: per triangle, Gouraud: per vertex, Phong: per pixel). A point light with a
shininess of 400 makes a highlight a few pixels wide: Gouraud misses it (or smears it) until the
mesh has vertices that close together, which the "max interior error" column shows.

Errors are over the whole image (background included), RGB in rgba32f; ``mean``: mean absolute
error vs the pixel-centre truth; ``mean_ss``: vs a 4x4-supersampled truth (what an ideal
antialiased image would show); ``interior_max``: the largest error at pixels inside the sphere in
both images (the highlight); ``psnr``; ``wrong``: pixels off by more than 2/255.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

import pyraster as pr
from pyraster import lighting, scene, truth

from .common import (
    StudyResult,
    interleaved_ms,
    median_ms,
    metadata,
    pareto_front,
    pyplot,
    save_chart,
    write_table,
)

METHODS = ("flat", "gouraud", "phong")


def default_lights() -> list[lighting.Light]:
    """A soft key light and a point light whose highlight is small (in eye space)."""
    return [lighting.directional((-0.5, 0.7, 0.6), (0.55, 0.55, 0.5)),
            lighting.point((1.2, 1.0, 1.0), (1.0, 0.95, 0.9))]


@dataclass
class ShadingScene:
    """A sphere seen by a camera: what the shading study and ``recommend`` render and score.

    ``center`` and ``radius`` in world coordinates, ``view``/``projection`` as the rasterizer
    takes them, lights in eye space (as ``lighting.uniforms`` takes them by default)."""
    width: int = 256
    height: int = 256
    center: tuple = (0.0, 0.0, 0.0)
    radius: float = 1.0
    eye: tuple = (0.0, 0.4, 3.4)
    fovy: float = 40.0
    lights: Sequence[lighting.Light] = field(default_factory=default_lights)
    material: lighting.Material = field(default_factory=lambda: lighting.Material(
        color=(0.75, 0.45, 0.3), ka=0.1, kd=0.65, ks=0.6, shininess=400.0))

    def camera(self) -> tuple[np.ndarray, np.ndarray]:
        """(view, projection)."""
        view = scene.look_at(self.eye, self.center)
        dist = float(np.linalg.norm(np.subtract(self.eye, self.center)))
        near = max(dist - 2.0 * self.radius, 1e-3 * dist)
        return view, scene.perspective(self.fovy, self.width / self.height, near, dist + 2.0 * self.radius)

    def model(self) -> np.ndarray:
        """Object (unit sphere) -> world."""
        m = np.eye(4) * float(self.radius)
        m[3, 3] = 1.0
        m[:3, 3] = self.center
        return m

    def uniforms(self) -> dict:
        """The lit sets' uniforms (``lighting.uniforms``) for this scene."""
        view, proj = self.camera()
        return lighting.uniforms(self.model(), view, proj, self.lights, self.material)

    def truth(self, samples: int = 1) -> np.ndarray:
        """The true image, (H, W, 4) float64."""
        view, proj = self.camera()
        return truth.render([truth.Sphere(self.center, self.radius)], view, proj, self.width,
                            self.height, self.uniforms(), samples=samples)


def sphere_mesh(triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """A unit sphere of about ``triangles`` triangles: the icosphere of 20 * 4^k nearest below
    or at it, or a uv sphere for counts between (vertices, faces)."""
    k = int(np.floor(np.log(max(triangles, 20) / 20) / np.log(4) + 1e-9))
    if 20 * 4 ** k == triangles:
        return scene.icosphere(k)
    # 2 * segments * (rings - 1) triangles with segments = 2 * rings: as square as a uv grid gets
    rings = max(3, int(round(0.5 + np.sqrt(triangles / 4.0))))
    m = scene.uv_sphere(2 * rings, rings)
    return m.positions, m.faces


def tessellations(quick: bool) -> list[int]:
    """Triangle counts swept: icosphere levels 1-6 (80 to 81,920) and a ~500k uv sphere."""
    if quick:
        return [80, 320, 1280]
    return [80, 320, 1280, 5120, 20480, 81920, 327680, 500000]


def _draw_args(method: str, v: np.ndarray, f: np.ndarray):
    from pyraster.shaders import flat, gouraud, phong

    if method == "flat":
        return flat.program_faces, flat.attributes(v, f), None  # the face normal: the study's flat
    prog = gouraud.program if method == "gouraud" else phong.program
    return prog, {"position": v, "normal": v}, f  # unit sphere: the normal is the position


def measure(sc: ShadingScene, method: str, triangles: int, repeat: int = 5,
            refs: Optional[tuple[np.ndarray, np.ndarray]] = None) -> dict[str, Any]:
    """Render ``sc`` with one method and tessellation; its errors (see the module) and median
    ms per frame (clear + draw; ``repeat`` = 0 skips timing). ``refs``: (truth, supersampled
    truth), to reuse them across calls."""
    row, frame = _measure(sc, method, triangles, refs)
    if repeat:
        row["ms"] = median_ms(frame, repeat)
    return row


def _measure(sc: ShadingScene, method: str, triangles: int,
             refs: Optional[tuple[np.ndarray, np.ndarray]]) -> tuple[dict[str, Any], Callable]:
    """(row of errors, the frame function) of one candidate; the frame has run once."""
    v, f = sphere_mesh(triangles)
    prog, attrs, idx = _draw_args(method, v, f)
    u = sc.uniforms()
    fb = pr.Framebuffer(sc.width, sc.height, color="rgba32f")

    def frame():
        fb.clear((0.0, 0.0, 0.0, 0.0))
        return pr.draw(fb, prog, attrs, idx, u, cull="back")

    stats = frame()
    ref, ref_ss = refs if refs is not None else (sc.truth(), sc.truth(samples=4))
    img = fb.color.astype(np.float64)
    rgb = img[..., :3] * (img[..., 3:] > 0)  # alpha is the material's: coverage is alpha > 0
    e = truth.errors(rgb, ref[..., :3])
    e_ss = truth.errors(rgb, ref_ss[..., :3])
    inner = (ref[..., 3] == 1.0) & (img[..., 3] > 0)
    e_in = truth.errors(rgb, ref[..., :3], inner)
    row = {"method": method, "triangles": int(len(f)), "vertices": int(len(v)),
           "mean": e.mean, "mean_ss": e_ss.mean, "interior_max": e_in.max, "psnr": float(e.psnr),
           "wrong": e.wrong, "fragments": stats.fragments}
    return row, frame


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Every method at every tessellation; chart error against time with the Pareto frontier."""
    sc = ShadingScene(96, 96) if quick else ShadingScene(384, 384)
    repeat = 2 if quick else 11
    refs = (sc.truth(), sc.truth(samples=4))
    res = StudyResult("shading")
    frames = []
    for tris in tessellations(quick):
        for m in METHODS:
            row, frame = _measure(sc, m, tris, refs)
            res.rows.append(row)
            frames.append(frame)
    for row, ms in zip(res.rows, interleaved_ms(frames, repeat)):
        row["ms"] = ms
    front = pareto_front([(r["ms"], r["mean"]) for r in res.rows])
    for i, r in enumerate(res.rows):
        r["pareto"] = i in front
    notes = [f"{sc.width}x{sc.height} pixels, rgba32f, back faces culled; material shininess "
             f"{sc.material.shininess:g} (a highlight a few pixels wide) and a soft key light",
             "ms: median of the frames (clear + draw), every candidate once per round in a rotating "
             "order, in this process; pareto: no other row is "
             "both faster and more accurate (mean error)"]
    res.files += write_table(out_dir, "shading", res.rows, "Study 1: shading error vs time",
                             metadata(quick), notes)
    plt = pyplot()
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
        for k, m in enumerate(METHODS):
            rows = [r for r in res.rows if r["method"] == m]
            axes[0].plot([r["ms"] for r in rows], [r["mean"] for r in rows], "o-", color=f"C{k}",
                         label=m)
            for r in rows:
                axes[0].annotate(f"{r['triangles']:,}", (r["ms"], r["mean"]), fontsize=6,
                                 xytext=(3, 3), textcoords="offset points", color=f"C{k}")
            axes[1].plot([r["triangles"] for r in rows], [r["interior_max"] for r in rows], "o-",
                         color=f"C{k}", label=m)
        fr = [res.rows[i] for i in front]
        axes[0].step([r["ms"] for r in fr], [r["mean"] for r in fr], "k--", where="post",
                     alpha=0.6, label="Pareto frontier")
        axes[0].plot([r["ms"] for r in fr], [r["mean"] for r in fr], "ko", mfc="none", ms=11)
        axes[0].set_xscale("log")
        axes[0].set_yscale("log")
        axes[0].set_xlabel("ms per frame (median)")
        axes[0].set_ylabel("mean |error| vs the ray-cast sphere")
        axes[1].set_xscale("log")
        axes[1].set_yscale("log")
        axes[1].set_xlabel("triangles")
        axes[1].set_ylabel("max |error| inside the sphere (the highlight)")
        for ax in axes:
            ax.grid(True, alpha=0.3, which="both")
            ax.legend(fontsize=8)
        fig.suptitle(f"Shading: error against time, {sc.width}x{sc.height}")
        res.files.append(save_chart(fig, out_dir, "shading"))
    return res
