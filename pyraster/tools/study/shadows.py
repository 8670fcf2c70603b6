"""Study 8, shadow maps: the error of shadow mapping against exact ray-cast shadows, as the
shadow map's size and the depth bias vary.

The scene is ``pyraster.shaders.shadow``'s: two spheres and a box on a floor, a directional light
(orthographic map) and a spot light (perspective map). Truth: for each pixel's ray-cast surface
point, a shadow ray towards each light (``truth.occluded``). A pixel agrees when pyraster's
visibility (nearest comparison lookup, >= 0.5 as lit) equals the truth's. Errors split into
**acne** (lit in truth, shadowed by the map: the surface shadows itself, too little bias) and
**peter-panning** (shadowed in truth, lit by the map: the shadow detaches from its caster, too
much bias). The bias is ``scale * (0.5 + 1.0 * tan(theta))`` texels (``shadow.DEFAULT_BIAS``
times the scale in the chart).
"""
from __future__ import annotations

from pathlib import Path

from pyraster.shaders import shadow

from .common import StudyResult, metadata, pyplot, save_chart, write_table

SIZES = (256, 512, 1024, 2048)
SCALES = (0.0, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Every map size and bias scale: agreement, acne and peter-panning of both lights."""
    w, h = (96, 72) if quick else (320, 240)
    sizes = (128, 256) if quick else SIZES
    scales = (0.0, 1.0, 30.0) if quick else SCALES
    vis, hit = shadow.truth_visibility(w, h)
    res = StudyResult("shadows")
    for size in sizes:
        maps = None
        for scale in scales:
            bias = (shadow.DEFAULT_BIAS[0] * scale, shadow.DEFAULT_BIAS[1] * scale)
            fb, maps = shadow.render(w, h, size, bias=bias, maps=maps)
            for light, a in shadow.agreement(fb, vis, hit).items():
                res.rows.append({"light": light, "map": size, "bias_scale": scale, "error": 1.0 - a["agree"],
                                 "acne": a["acne"], "peter_panning": a["peter_panning"]})
    notes = [f"{w}x{h} pixels; shadow maps square, float32 depth, nearest comparison (no PCF)",
             f"bias = scale * ({shadow.DEFAULT_BIAS[0]} + {shadow.DEFAULT_BIAS[1]} tan(theta)) texels, "
             "the point moved towards the light before the lookup",
             "error = 1 - agreement over pixels both renders see; acne + peter_panning = error"]
    res.files += write_table(out_dir, "shadows", res.rows, "Study 8: shadow maps against ray-cast shadows",
                             metadata(quick), notes)
    plt = pyplot()
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
        for ax, light in zip(axes, ("directional", "spot")):
            for k, size in enumerate(sizes):
                rows = [r for r in res.rows if r["light"] == light and r["map"] == size]
                x = [max(r["bias_scale"], 0.03) for r in rows]  # scale 0 drawn at the left edge
                ax.plot(x, [r["acne"] for r in rows], "o--", color=f"C{k}", label=f"{size}² acne")
                ax.plot(x, [r["peter_panning"] for r in rows], "^-", color=f"C{k}",
                        label=f"{size}² peter-panning")
            ax.set_xscale("log")
            ax.set_yscale("symlog", linthresh=1e-4)
            ax.set_xlabel("bias scale (0 drawn at 0.03)")
            ax.set_title(f"{light} light")
            ax.grid(True, alpha=0.3)
        axes[0].set_ylabel("fraction of pixels wrong")
        axes[1].legend(fontsize=7, ncol=2)
        fig.suptitle("Shadow maps: acne (too little bias) and peter-panning (too much) vs map size")
        res.files.append(save_chart(fig, out_dir, "shadows"))
    return res
