"""Study 4, hidden surfaces: the z-buffer against the painter's algorithm (a plain depth sort, and
the exact variant that splits what a sort cannot order) as the triangle count grows: time, and
error on scenes with cyclic overlaps and intersections.

The painter's algorithm is ``pr.draw(..., painter="sort"|"exact", painter_key="far"|"centroid",
on_cycle="split"|"zbuffer"|"error")``.

Scenes (clip space, w = 1, one flat colour per triangle so every pixel names its triangle):
    random N    N small triangles at random depths (no cycles, few intersections)
    cycle       three long triangles, each above the next and below the previous one
    pierce      two triangles that intersect (each is in front over part of the other)
Error: the fraction of covered pixels whose colour differs from the z-buffer's image (the
z-buffer, float32 depth, is exact here: the depths are far apart compared with its precision).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import pyraster as pr

from .common import StudyResult, median_ms, metadata, pyplot, save_chart, write_table

METHODS = (("z-buffer", None), ("painter sort", "sort"), ("painter exact", "exact"))


def random_scene(n: int, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(positions (3n, 3) in NDC, colours (3n, 3)) of n random triangles, unindexed, each about
    1/n of the screen (at most 0.3 NDC across): the depth complexity stays near 4 as n grows, as
    when a finer mesh of the same objects is drawn. (Fixed-size triangles would make the number
    of overlapping pairs grow as n squared: a test of density, not of scale.)"""
    rng = np.random.default_rng(seed)
    c = rng.uniform(-0.9, 0.9, (n, 1, 2))
    half = min(0.15, 1.5 / np.sqrt(n))
    xy = c + rng.uniform(-half, half, (n, 3, 2))
    z = rng.uniform(-0.9, 0.9, (n, 1, 1)) + rng.uniform(-0.02, 0.02, (n, 3, 1))
    col = np.repeat(_ids(n)[:, None, :], 3, axis=1)
    return np.concatenate([xy, z], 2).reshape(-1, 3), col.reshape(-1, 3)


def cycle_scene() -> tuple[np.ndarray, np.ndarray]:
    """Three bars along the sides of a triangle, each rising towards the viewer from its start
    to its end, so that at every corner the bar that starts there lies over the one that ends
    there: a cyclic overlap no order of whole bars draws right (6 triangles, 2 per bar)."""
    corners = [0.75 * np.array([np.cos(a), np.sin(a)]) for a in np.pi / 2 + 2 * np.pi * np.arange(3) / 3]
    tris, cols = [], []
    ids = _ids(3)
    for k in range(3):
        a, b = corners[k], corners[(k + 1) % 3]
        d = (b - a) / np.linalg.norm(b - a)
        p = np.array([-d[1], d[0]]) * 0.12
        s, e = a - 0.2 * d, b + 0.2 * d  # past the corners, so neighbouring bars overlap there
        q = [(*(s + p), -0.6), (*(s - p), -0.6), (*(e - p), 0.6), (*(e + p), 0.6)]  # near at start
        tris += [q[0], q[1], q[2], q[0], q[2], q[3]]
        cols += [ids[k]] * 6
    return np.array(tris, dtype=np.float64), np.array(cols)


def pierce_scene() -> tuple[np.ndarray, np.ndarray]:
    """Two triangles crossing each other along a line."""
    pos = np.array([[(-0.8, -0.6, -0.5), (0.8, -0.6, -0.5), (0.0, 0.8, 0.5)],
                    [(-0.8, 0.6, -0.5), (0.0, -0.8, 0.5), (0.8, 0.6, -0.5)]], dtype=np.float64)
    col = np.repeat(_ids(2)[:, None, :], 3, axis=1)
    return pos.reshape(-1, 3), col.reshape(-1, 3)


def _ids(n: int) -> np.ndarray:
    """Distinct 8-bit colours for n triangles (id + 1 in base 256 over R, G, B)."""
    i = np.arange(1, n + 1)
    return np.stack([i % 256, (i // 256) % 256, (i // 65536) % 256], 1) / 255.0


def measure(name: str, pos: np.ndarray, col: np.ndarray, size: int, repeat: int) -> list[dict[str, Any]]:
    """Every method on one scene: ms and the fraction of pixels that differ from the z-buffer."""
    from pyraster.shaders import unlit

    u = {"mvp": np.eye(4)}
    attrs = {"position": pos, "color": col}
    out, ref = [], None
    for label, painter in METHODS:
        fb = pr.Framebuffer(size, size)
        opts: dict[str, Any] = {"depth_func": "less"}
        if painter is not None:
            opts = {"depth_func": None, "painter": painter, "painter_key": "far"}
            if painter == "exact":
                opts["on_cycle"] = "split"

        def frame(fb=fb, opts=opts):  # bound now: the loop rebinds both
            fb.clear((0.0, 0.0, 0.0, 0.0))
            return pr.draw(fb, unlit.program, attrs, None, u, **opts)

        row: dict[str, Any] = {"scene": name, "triangles": len(pos) // 3, "method": label}
        try:
            stats = frame()
        except Exception as e:  # noqa: BLE001 - record it: the study goes on with other rows
            row["error"] = f"{type(e).__name__}: {e}"
            out.append(row)
            continue
        img = fb.color[..., :3].copy()
        if ref is None:
            ref = img
        covered = (ref.max(-1) > 0) | (img.max(-1) > 0)
        row["wrong"] = float(np.mean(np.any(img != ref, -1)[covered])) if covered.any() else 0.0
        row["cycles"] = getattr(stats, "cycles", None)
        row["splits"] = getattr(stats, "splits", None)
        row["ms"] = median_ms(frame, repeat)
        out.append(row)
    return out


def run(out_dir: Path, quick: bool = False) -> StudyResult:
    """Every method on the random scenes (growing counts), the cycle and the piercing pair."""
    res = StudyResult("hidden")
    size = 96 if quick else 512
    repeat = 2 if quick else 7
    counts = (10, 100, 1000) if quick else (10, 100, 1000, 10_000, 50_000)
    for n in counts:
        res.rows += measure(f"random {n}", *random_scene(n), size, repeat)
    res.rows += measure("cycle", *cycle_scene(), size, repeat)
    res.rows += measure("pierce", *pierce_scene(), size, repeat)
    res.files += write_table(out_dir, "hidden", res.rows, "Study 4: z-buffer vs painter",
                             metadata(quick), [f"{size}x{size}, rgba8; wrong: fraction of covered "
                                               "pixels that differ from the z-buffer image"])
    plt = pyplot()
    if plt is not None:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for k, (label, _) in enumerate(METHODS):
            rows = [r for r in res.rows if r["method"] == label and r["scene"].startswith("random")
                    and "ms" in r]
            axes[0].plot([r["triangles"] for r in rows], [r["ms"] for r in rows], "o-",
                         color=f"C{k}", label=label)
            special = [r for r in res.rows if r["method"] == label and "wrong" in r]
            axes[1].bar(np.arange(len(special)) + 0.27 * k, [r["wrong"] for r in special], 0.27,
                        color=f"C{k}", label=label)
            axes[1].set_xticks(np.arange(len(special)) + 0.27,
                               [r["scene"] for r in special], rotation=30, fontsize=7)
        axes[0].set_xscale("log")
        axes[0].set_yscale("log")
        axes[0].set_xlabel("triangles")
        axes[0].set_ylabel("ms per frame (median)")
        axes[1].set_ylabel("fraction of pixels unlike the z-buffer")
        for ax in axes:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
        res.files.append(save_chart(fig, out_dir, "hidden"))
    return res

