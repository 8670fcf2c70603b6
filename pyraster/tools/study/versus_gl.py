"""Study 6: pyraster against Mesa llvmpipe on the benchmark scenes, in one run.

The scenes, frames and measurements are ``pyraster.bench``'s (clear + draw + colour in numpy,
frames of the two renderers alternated so both see the same machine noise, medians); this study
only charts them: the time ratio pyraster / llvmpipe (below 1: pyraster faster) and the pixel
agreement (coverage, and colour channels within 2/255). Without moderngl or an EGL context the
llvmpipe columns stay empty and the notes say why.
"""
from __future__ import annotations

from pathlib import Path

from pyraster import bench

from .common import StudyResult, metadata, pyplot, save_chart, write_table


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """The three benchmark scenes, both renderers alternating in this process."""
    size = 128 if quick else 1024
    repeat = 3 if quick else 15
    res = StudyResult("versus_gl")
    reason = bench.gl_unavailable_reason()
    gl = bench.GLBench(size) if reason is None else None
    if gl is None:
        res.notes.append(f"llvmpipe unavailable: {reason}")
    else:
        res.notes.append(f"GL: {gl.name}; {gl.version}")
    specs = [bench.small_tris(size, 5_000 if quick else 100_000), bench.fill_8x(),
             bench.mesh_scene(size, 3 if quick else 6)]
    try:
        for spec in specs:
            r = bench.bench_scene(spec, size, repeat, gl)
            res.rows.append({"scene": r.name, "triangles": r.triangles, "pyraster_ms": r.pr_ms,
                             "llvmpipe_ms": r.gl_ms,
                             "ratio": (r.pr_ms / r.gl_ms) if r.pr_ms and r.gl_ms else None,
                             "coverage_agree": r.coverage, "channels_agree": r.channels,
                             "error": r.error or ""})
    finally:
        if gl is not None:
            gl.release()
    res.notes.append(f"{size}x{size}, median of {repeat} alternating frames (pyraster.bench)")
    res.files += write_table(out_dir, "versus_gl", res.rows, "Study 6: pyraster vs Mesa llvmpipe",
                             metadata(quick), res.notes)
    plt = pyplot()
    rows = [r for r in res.rows if r["pyraster_ms"] is not None]
    if plt is not None and rows:
        import numpy as np

        fig, ax = plt.subplots(figsize=(8, 3.6))
        y = np.arange(len(rows))
        ax.barh(y - 0.2, [r["pyraster_ms"] for r in rows], 0.4, color="C0", label="pyraster")
        ax.barh(y + 0.2, [r["llvmpipe_ms"] or 0.0 for r in rows], 0.4, color="C1",
                label="llvmpipe" if gl is not None else "llvmpipe (unavailable)")
        for i, r in enumerate(rows):
            text = (f"  ratio {r['ratio']:.2f}, {100 * r['coverage_agree']:.3f}% px agree"
                    if r["ratio"] is not None else "  no llvmpipe")
            ax.text(max(r["pyraster_ms"], r["llvmpipe_ms"] or 0.0), i, text, va="center", fontsize=8)
        ax.set_yticks(y, [f"{r['scene']} ({r['triangles']:,} tris)" for r in rows])
        ax.set_xlabel("ms per frame (median; ratio = pyraster / llvmpipe, < 1: pyraster faster)")
        ax.set_xlim(0, max(max(r["pyraster_ms"], r["llvmpipe_ms"] or 0.0) for r in rows) * 1.9)
        ax.legend(fontsize=8, loc="lower right")
        ax.set_title(f"pyraster vs Mesa llvmpipe, {size}x{size}")
        res.files.append(save_chart(fig, out_dir, "versus_gl"))
    return res
