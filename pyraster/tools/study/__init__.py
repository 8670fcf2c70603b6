"""Speed against accuracy: the studies, their charts and tables, and ``recommend``.

``python -m pyraster.study [--quick] [--out DIR] [--only NAME ...]`` runs the studies and writes,
for each, ``NAME.png`` (chart), ``NAME.csv`` and ``NAME.md`` (the table behind it, with the date,
machine and command) into ``DIR`` (default ``docs/study``), plus ``index.md`` listing them:

    shading        flat, Gouraud, Phong, 80 to ~500k triangles: error vs ms, Pareto frontier
    depth          z-fighting vs near/far for float32, 24-bit, 16-bit and reversed-Z float32
    interpolation  affine vs perspective-correct texture coordinates vs grazing angle
    hidden         z-buffer vs painter's algorithm (runs where ``draw`` has ``painter=``)
    filtering      nearest, bilinear, mipmapped filters on a receding checkerboard
    versus_gl      pyraster vs Mesa llvmpipe on the benchmark scenes
    precision      float32 vs float64 interpolation: grazing plane, scene far from the origin
    shadows        shadow maps vs ray-cast shadows: acne and peter-panning vs map size and bias

The truth every study scores against is ``pyraster.truth`` (float64 ray casting). ``--quick``
uses small sizes (a smoke test for CI, about a minute). ``recommend`` picks the cheapest shading
method, tessellation and depth format that meet a tolerance on a given scene.
"""
from __future__ import annotations

import os
from typing import Any, Callable, Optional, Sequence

from .recommender import CostModel, Recommendation, recommend, recommend_depth, z_fighting_risk
from .shading import ShadingScene

__all__ = ["STUDIES", "run", "recommend", "recommend_depth", "z_fighting_risk", "CostModel",
           "Recommendation", "ShadingScene"]

STUDIES = ("shading", "depth", "interpolation", "hidden", "filtering", "versus_gl", "precision",
           "shadows")


def run(out_dir: "str | os.PathLike", quick: bool = False,
        only: "Optional[Sequence[str]]" = None, log: Callable[..., Any] = print) -> dict:
    """Run the studies (all, or those named in ``only``) into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Folder for the charts, tables and ``index.md`` (created).
    quick : bool
        Small sizes and few repeats (CI's smoke test).
    only : sequence of str, optional
        Names from ``STUDIES``.
    log : callable
        Receives one line per study (and a traceback for a study that failed).

    Returns
    -------
    dict of str to StudyResult
        A study that fails is reported in its notes ("failed: ...") and the others still run.
    """
    import importlib
    import time
    import traceback
    from pathlib import Path

    from .common import StudyResult, metadata

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    for name in only or STUDIES:
        if name not in STUDIES:
            raise ValueError(f"unknown study {name!r}; choose from {STUDIES}")
        t = time.perf_counter()
        try:
            mod = importlib.import_module(f".{name}", __name__)
            res = mod.run(out, quick=quick)
        except Exception as e:  # noqa: BLE001 - one failing study must not hide the others
            res = StudyResult(name, notes=[f"failed: {type(e).__name__}: {e}"])
            log(traceback.format_exc())
        res.notes.append(f"took {time.perf_counter() - t:.1f} s")
        results[name] = res
        log(f"{name}: {res.skipped or ', '.join(p.name for p in res.files) or 'no files'} "
            f"({res.notes[-1]})")
    meta = metadata(quick)
    lines = ["# Speed against accuracy: study results", ""] + [f"- {k}: {v}" for k, v in meta.items()]
    lines += ["- timings come from a shared 2-core machine: medians of repeated frames in one "
              "process; compare ratios within a table, not absolute numbers across runs", ""]
    for name in STUDIES:  # studies not run now keep the files of an earlier run, if any
        res = results.get(name)
        if res is None:
            files = [out / f"{name}.{ext}" for ext in ("png", "md") if (out / f"{name}.{ext}").is_file()]
            if not files:
                continue
            notes = ["from an earlier run (see its table for when)"]
            skipped = None
        else:
            files, notes, skipped = res.files, res.notes, res.skipped
        lines.append(f"## {name}")
        lines.append("")
        if skipped:
            lines.append(skipped)
        for p in files:
            if p.suffix == ".png":
                lines.append(f"![{name}]({p.name})")
            elif p.suffix == ".md":
                lines.append(f"Table: [{p.name}]({p.name})")
        lines += [f"- {n}" for n in notes] + [""]
    (out / "index.md").write_text("\n".join(lines) + "\n")
    return results
