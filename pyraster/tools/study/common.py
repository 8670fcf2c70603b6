"""What every study shares: timing (medians), tables (CSV + markdown), charts, the run's metadata.

Each study is a function ``run(out_dir, quick) -> StudyResult``: it writes ``NAME.csv``,
``NAME.md`` (the table, with the date, machine and command that made it) and ``NAME.png`` (the
chart, when matplotlib is installed) into ``out_dir``, and returns the rows.
"""
from __future__ import annotations

import csv
import datetime
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

__all__ = ["StudyResult", "median_ms", "interleaved_ms", "write_table", "metadata", "pyplot", "pareto_front",
           "COMMAND"]

COMMAND = "python -m pyraster.study"


@dataclass
class StudyResult:
    """The rows of one study (a list of dicts, one per measurement), its files and notes."""
    name: str
    rows: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    skipped: Optional[str] = None


def median_ms(fn: Callable[[], Any], repeat: int, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` in milliseconds over ``repeat`` calls after ``warmup`` calls.

    Medians, because these machines are shared: a single slow run says nothing about the code.
    """
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times) * 1e3


def interleaved_ms(frames: Sequence[Callable[[], Any]], repeat: int) -> list[float]:
    """Median ms of each frame function, timed in ``repeat`` rounds that call every function once
    in a rotating order (``bench.time_frames``): a burst of load from other processes then slows
    all candidates of a round alike instead of whichever one was being timed, so the ratios
    between candidates hold up on a shared machine. Call each function once before (warm-up)."""
    from pyraster.bench import time_frames

    return [statistics.median(t) * 1e3 for t in time_frames(list(frames), max(1, repeat))]


def _load() -> str:
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # not available on this platform
        return "unknown"


def metadata(quick: bool) -> dict[str, str]:
    """Date (UTC), machine, thread count and the command, for the header of every table."""
    import numba

    from pyraster.bench import cpu_model

    cmd = COMMAND + (" --quick" if quick else "")
    return {"date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": f"{cpu_model()}, {os.cpu_count()} CPUs, {platform.system()} {platform.release()}",
            "threads": str(numba.config.NUMBA_NUM_THREADS),
            # how busy the machine was: timings scale with it, ratios much less
            "load average at start (1, 5, 15 min)": _load(),
            "python": f"{sys.version.split()[0]}, numba {numba.__version__}",
            "command": cmd}


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v or v in (float("inf"), float("-inf")):
            return str(v)
        if v == 0 or 1e-3 <= abs(v) < 1e5:
            return f"{v:.4g}"
        return f"{v:.3e}"
    return str(v)


def write_table(out_dir: Path, name: str, rows: Sequence[dict[str, Any]], title: str,
                meta: dict[str, str], notes: Sequence[str] = ()) -> list[Path]:
    """``NAME.csv`` (all columns, full precision) and ``NAME.md`` (title, metadata, notes, table)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    csv_path = out_dir / f"{name}.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    md = [f"# {title}", ""]
    md += [f"- {k}: {v}" for k, v in meta.items()]
    md += [f"- {n}" for n in notes]
    md += ["", "| " + " | ".join(cols) + " |", "|" + " --- |" * len(cols)]
    md += ["| " + " | ".join(_fmt(r.get(c, "")) for c in cols) + " |" for r in rows]
    md_path = out_dir / f"{name}.md"
    md_path.write_text("\n".join(md) + "\n")
    return [csv_path, md_path]


def pyplot() -> Any:
    """matplotlib.pyplot with the Agg backend (no display), or None when matplotlib is missing."""
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_chart(fig: Any, out_dir: Path, name: str) -> Path:
    """Lay out ``fig``, write it as ``out_dir/NAME.png`` and close it; returns the path."""
    fig.tight_layout()
    png = out_dir / f"{name}.png"
    fig.savefig(png, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return png


def pareto_front(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points (cost, error) that no other point beats in both (lower is better),
    sorted by cost."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    front, best = [], float("inf")
    for i in order:
        if points[i][1] < best:
            front.append(i)
            best = points[i][1]
    return front
