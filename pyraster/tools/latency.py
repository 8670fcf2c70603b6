"""The compile-latency benchmark: ``python -m pyraster.bench --compile`` (issue 15's table).

What an interactive session waits for, each step in a child interpreter of its own so that
nothing the benchmark itself loaded is counted:

- a new fragment shader with the vertex shader unchanged, in a warm process (one that has drawn
  already): the first draw of each edit, compile included (the shaders are written to files, as a
  notebook cell's are to its linecache, each edit with a new constant so it is a new program);
- a new vertex and fragment shader, in a warm process;
- the same shaders in a new process whose disk cache holds them: the first draw (the CLI's
  ``view.Renderer``, Phong, 800x600, into the CLI's MSAA 4x framebuffer) and the wall time of
  ``python -m pyraster render -o x.png``;
- ``import pyraster`` (and, to tell ours from the floor, ``import numpy`` and ``import numba``);
- the README's first command on a fresh install: ``python -m pyraster render -o x.png`` with an
  empty ``PYRASTER_CACHE_DIR``, an empty ``NUMBA_CACHE_DIR`` (the fixed stages' kernels, which
  Numba caches itself, compiled too), the dependencies' bytecode as pip installed it and
  pyraster's compiled from its sources (``compileall`` into an empty folder, timed and added).

Every child writes Python bytecode as a user's Python does (``PYTHONDONTWRITEBYTECODE`` is
dropped from its environment; the bytecode goes to a folder of its own): this machine's
environment sets it, and then an editable install compiles pyraster's sources at every import.

Scene of the edits: icosphere(4) at 512x512, a striped Lambert shader (the README's example with
a light). Medians over ``repeat`` runs; the machine's noise applies (2 cores shared here).
"""
from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Optional

__all__ = ["GOALS", "measure", "compile_table", "main"]

# (step, the "now", the goal in seconds: per-edit rows, draw, CLI wall)
GOALS = {
    "fragment": ("new fragment shader, same vertex shader, warm process", "2.0-2.4 s", 0.5),
    "vertex": ("new vertex and fragment shader, warm process", "~2.5 s", 1.0),
    "cached_draw": ("same shaders, new process, disk cache: first draw", "0.6 s", 0.2),
    "cached_cli": ("same shaders, new process, disk cache: CLI wall", "2.2 s", 1.0),
    "import": ("import pyraster", "0.43 s", 0.3),
    "cold_cli": ("README render command, fresh install, cold caches: wall", "10.9 s", 4.0),
}

_SHADERS = '''
import pyraster as pr


@pr.vertex
def vs(a, u):
    p = pr.mul(u.mvp, pr.vec4(a.position, 1.0))
    return p, (a.position, pr.mul(pr.mul(u.normal_matrix, a.normal), {vk!r}))


@pr.fragment
def fs(v, u):
    n = pr.normalize(v[1])
    d = max(pr.dot(n, u.light_dir), 0.0) * 0.9 + 0.1
    stripes = pr.step(0.5, pr.fract(v[0][1] * u.frequency + {fk!r}))
    c = pr.mix(u.color_a, u.color_b, stripes)
    return (c[0] * d, c[1] * d, c[2] * d, 1.0)
'''

# The child of the warm-process rows: argv[1] a folder for the shader files, argv[2] the edits.
_EDIT_SCRIPT = r'''
import importlib.util, json, sys, time
from pathlib import Path
import numpy as np
import pyraster as pr
from pyraster import scene

# argv[4]: added to the edits' constants, so that the warm-up's edits are not the measured ones
folder, repeat, template, salt = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
v, f = scene.icosphere(4)
view = scene.look_at((0.0, 0.5, 3.0), (0.0, 0.0, 0.0))
proj = scene.perspective(45.0, 1.0, 0.1, 10.0)
uni = {"mvp": proj @ view, "normal_matrix": scene.normal_matrix(view), "frequency": 4.0,
       "light_dir": (0.0, 0.0, 1.0), "color_a": (0.9, 0.3, 0.2), "color_b": (0.2, 0.3, 0.9)}
count = [0]

def shaders(vk, fk):
    count[0] += 1
    path = folder / f"edit{count[0]}.py"
    path.write_text(template.format(vk=vk, fk=fk))
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.vs, mod.fs

def first_draw(vs, fs):
    fb = pr.Framebuffer(512, 512)
    t, c = time.perf_counter(), time.process_time()
    s = pr.draw(fb, pr.Program(vs, fs), {"position": v, "normal": v}, f, uni, cull="back")
    return time.perf_counter() - t, s.compiled, time.process_time() - c

def frames(vs, fs, n=7):
    fb = pr.Framebuffer(512, 512)
    prog = pr.Program(vs, fs)
    ts = []
    for _ in range(n):
        fb.clear()  # else every frame after the first is rejected by the first's depth
        t = time.perf_counter()
        pr.draw(fb, prog, {"position": v, "normal": v}, f, uni, cull="back")
        ts.append(time.perf_counter() - t)
    return sorted(ts)[n // 2], fb.color.tobytes()

base_vs, base_fs = shaders(1.0, 0.0)
warm = first_draw(base_vs, base_fs)[0]
out = {"first": warm, "fragment": [], "vertex": []}
for i in range(repeat):
    out["fragment"].append(first_draw(base_vs, shaders(1.0, salt + 0.001 * (i + 1))[1]))
if repeat:  # the last edit's frames: by the quick tier, then by its full kernel (compiled now)
    edit_fs = shaders(1.0, salt + 0.001 * repeat)[1]
    out["quick_frame"], quick = frames(base_vs, edit_fs)
    pr.wait_compiles()
    out["full_frame"], full = frames(base_vs, edit_fs)
    out["tiers_same"] = quick == full
for i in range(repeat):
    out["vertex"].append(first_draw(*shaders(1.0 + salt + 0.001 * (i + 1), 0.5)))
print(json.dumps(out))
'''

# The child of the cached-draw row: the CLI's renderer and framebuffer (MSAA 4x, the CLI's
# default), its first render from the disk cache.
_CACHED_SCRIPT = r'''
import json, time
t0 = time.perf_counter()
from pyraster import Framebuffer, cli, view
r = view.Renderer(None, "phong")
fb = Framebuffer(800, 600, samples=cli.DEFAULT_SAMPLES)
t1, c1 = time.perf_counter(), time.process_time()
r.render(None, (800, 600), framebuffer=fb)
t2, c2 = time.perf_counter(), time.process_time()
print(json.dumps({"setup": t1 - t0, "draw": t2 - t1, "draw_cpu": c2 - c1, "compiled": r.last_compiled}))
'''

_IMPORT_SCRIPT = ("import time; t, c = time.perf_counter(), time.process_time(); import {mod}; "
                  "print(time.perf_counter() - t, time.process_time() - c)")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _child(args: list[str], env: dict, timeout: float = 900) -> tuple[float, str, float]:
    """Run ``python ARGS`` in ``env``; (wall seconds, stdout, CPU seconds); raises on failure."""
    t, c = time.perf_counter(), _children_cpu()
    p = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - t
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(args[:3])}: exit {p.returncode}: {(p.stderr or p.stdout)[-2000:]}")
    return wall, p.stdout, _children_cpu() - c


def _env(folder: str, threads: Optional[int]) -> dict:
    """A child's environment with caches of its own under ``folder``: pyraster's, Numba's, and
    Python's bytecode (written as a user's Python writes it: without it, an editable install
    compiles pyraster's sources again at every import, ~0.2 s here)."""
    env = dict(os.environ, PYRASTER_CACHE_DIR=os.path.join(folder, "pyraster"),
               NUMBA_CACHE_DIR=os.path.join(folder, "numba"), PYTHONPYCACHEPREFIX=os.path.join(folder, "pyc"))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    return env


def _our_sources() -> list[str]:
    """The folders of pyraster's Python sources: the package and its shader sets."""
    import pyraster
    import pyraster.shaders

    return sorted({os.path.dirname(pyraster.__file__), os.path.dirname(pyraster.shaders.__file__)})


def _cli_rows(tmp: str, env_of, repeat: int) -> dict:
    """The cold CLI wall (new caches each time) and, on the last one's caches, the warm CLI wall
    and the first draw from the disk cache."""
    res: dict = {k: [] for k in ("cold_cli", "cold_cli_cpu", "cached_cli", "cached_cli_cpu", "cached_draw",
                                 "cached_draw_cpu")}
    out_png = os.path.join(tmp, "x.png")
    cli = ["-m", "pyraster", "render", "-o", out_png, "-q"]
    compiled = []
    for i in range(max(1, min(repeat, 2))):  # each cold run is ~20 s: two at most
        env = env_of(f"cold{i}")
        # Bytecode as on a fresh install: the dependencies' as pip wrote it at install time (an
        # empty PYTHONPYCACHEPREFIX would compile numpy's, scipy's and Numba's sources too, ~10 s
        # no newcomer pays), pyraster's own compiled from its sources (an editable install has
        # none), timed apart into a fresh folder and added.
        pyc = _child(["-m", "compileall", "-q", "-f", *_our_sources()], env)
        env.pop("PYTHONPYCACHEPREFIX")
        wall, _, cpu = _child(cli, env)
        res["cold_cli"].append(wall + pyc[0])
        res["cold_cli_cpu"].append(cpu + pyc[2])
    for _ in range(repeat):
        wall, _, cpu = _child(cli, env)
        res["cached_cli"].append(wall)
        res["cached_cli_cpu"].append(cpu)
        got = json.loads(_child(["-c", _CACHED_SCRIPT], env)[1].splitlines()[-1])
        res["cached_draw"].append(got["draw"])
        res["cached_draw_cpu"].append(got["draw_cpu"])
        compiled.append(got["compiled"])
    res["cached_compiled"] = any(compiled)
    return res


def measure(repeat: int = 3, threads: Optional[int] = None) -> dict:
    """Every row's times in seconds (lists, one per run; ``*_cpu`` the CPU seconds of the same
    runs), each step in child interpreters."""
    with tempfile.TemporaryDirectory(prefix="pyraster-latency-") as tmp:
        def env_of(name: str) -> dict:
            return _env(os.path.join(tmp, name), threads)

        res: dict = {}
        for mod in ("numpy", "numba", "pyraster"):
            _child(["-c", _IMPORT_SCRIPT.format(mod=mod)], env_of("imp"))  # writes the bytecode
            runs = [_child(["-c", _IMPORT_SCRIPT.format(mod=mod)], env_of("imp"))[1].split()
                    for _ in range(max(repeat, 5))]
            res[f"import_{mod}"] = [float(w) for w, _ in runs]
            res[f"import_{mod}_cpu"] = [float(c) for _, c in runs]
        res["import"], res["import_cpu"] = res["import_pyraster"], res["import_pyraster_cpu"]
        shader_dir = os.path.join(tmp, "shaders")
        os.makedirs(shader_dir)
        env = env_of("edits")
        # the fixed stages into this cache, and the quick tier's kernel (one edit): both compiled
        # once per machine and pipeline state, then loaded from the disk cache by every edit
        _child(["-c", _EDIT_SCRIPT, shader_dir, "1", _SHADERS, "0.5"], env)
        edits = json.loads(_child(["-c", _EDIT_SCRIPT, shader_dir, str(repeat), _SHADERS, "0"], env)[1]
                           .splitlines()[-1])
        for kind in ("fragment", "vertex"):
            res[kind] = [t for t, _, _ in edits[kind]]
            res[kind + "_cpu"] = [c for _, _, c in edits[kind]]
        res["edits_compiled"] = all(c for _, c, _ in edits["fragment"] + edits["vertex"])
        for k in ("quick_frame", "full_frame", "tiers_same"):
            res[k] = edits[k]
        res.update(_cli_rows(tmp, env_of, repeat))
    return res


def _fmt(xs: list[float]) -> str:
    med = statistics.median(xs)
    return f"{med:.2f}" + (f" ({min(xs):.2f}-{max(xs):.2f})" if len(xs) > 1 else "")


def compile_table(res: dict, markdown: bool = True) -> str:
    """The issue's table: step, the issue's "now", this run's wall and CPU seconds (median and
    range), the goal, and whether the wall median meets it."""
    rows = []
    for key, (step, now, goal) in GOALS.items():
        med = statistics.median(res[key])
        rows.append([step, now, _fmt(res[key]), _fmt(res[key + "_cpu"]), f"<= {goal:g} s",
                     "yes" if med <= goal else "no"])
    floors = (("numba", "import numba (numpy, scipy included): the floor"), ("numpy", "import numpy"))
    for mod, what in floors:
        rows.append([what, "-", _fmt(res[f"import_{mod}"]), _fmt(res[f"import_{mod}_cpu"]), "-", "-"])
    header = ["compile latency step", "issue's now", "wall s, median (range)", "CPU s, median (range)",
              "goal", "met (wall)"]
    if not markdown:
        widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
        return "\n".join("  ".join(str(c).ljust(w) for c, w in zip(r, widths)) for r in [header] + rows)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def main(repeat: Optional[int], threads: Optional[int], markdown: bool, json_path: Optional[str]) -> int:
    """Measure, print the table (and write the raw times as JSON); 1 when a check failed."""
    repeat = repeat or 3
    load = os.getloadavg()[0]
    res = measure(repeat, threads)
    print(f"# compile latency: python -m pyraster.bench --compile (repeat {repeat}, "
          f"{os.cpu_count()} CPUs, threads {threads or 'default'}); medians of child processes; load "
          f"average {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the end (wall seconds grow with "
          "it, CPU seconds less so)")
    print(compile_table(res, markdown))
    ok = res["edits_compiled"] and not res["cached_compiled"] and res["tiers_same"]
    print(f"# every edit compiled a new variant: {res['edits_compiled']}; the cached runs loaded "
          f"without compiling: {not res['cached_compiled']}")
    print(f"# the last fragment edit's frame (median of 7): quick tier {res['quick_frame'] * 1e3:.1f} ms, "
          f"full tier {res['full_frame'] * 1e3:.1f} ms (compiled in the background); the same bytes: "
          f"{res['tiers_same']}")
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(res, fh, indent=1)
    return 0 if ok else 1
