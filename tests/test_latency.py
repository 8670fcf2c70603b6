"""Interactive latency (issue 15), as behaviour rather than timings: ``import pyraster`` and the
CLI's built-in scene load only what a draw needs (no trimesh, imageio, tools or Dask), and
``python -m pyraster.bench --compile`` has its table (its timings are measured by the command, not
by tests: a full run takes minutes)."""
from __future__ import annotations

import json
import subprocess
import sys

from pyraster import bench
from pyraster.tools import latency

HEAVY = ("trimesh", "imageio", "PIL", "pyraster.tools", "dask", "distributed", "matplotlib", "moderngl")


def _loaded_after(code: str, tmp_path) -> list[str]:
    tops = [h.split(".")[0] for h in HEAVY]
    script = code + ("\nimport json, sys\nprint(json.dumps(sorted(m for m in sys.modules if "
                     f"m.split('.')[0] in {tops!r} or m.startswith('pyraster.tools'))))\n")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600,
                       cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_import_pyraster_loads_no_optional_heavy_module(tmp_path):
    loaded = _loaded_after("import pyraster", tmp_path)
    assert [m for m in loaded if m.startswith(HEAVY)] == []


def test_cli_builtin_scene_does_not_import_trimesh(tmp_path):
    out = str(tmp_path / "x.png")
    argv = ["render", "-q", "-o", out, "--size", "64x48"]
    loaded = _loaded_after(f"from pyraster import cli\ncli.main({argv!r})", tmp_path)
    assert (tmp_path / "x.png").is_file()
    assert not [m for m in loaded if m.startswith(("trimesh", "dask", "distributed"))], loaded


def test_compile_table_has_the_issue_goals():
    res = {}
    for key, (_, _, goal) in latency.GOALS.items():
        res[key], res[key + "_cpu"] = [goal * 0.5, goal * 0.6, goal * 0.7], [goal] * 3
    res["fragment"] = [9.0, 9.5, 10.0]  # misses its goal
    for mod in ("numba", "numpy"):
        res[f"import_{mod}"] = res[f"import_{mod}_cpu"] = [0.1]
    text = latency.compile_table(res, markdown=True)
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[1:-1]]
            for line in text.splitlines()[2:]}
    for key, (step, now, goal) in latency.GOALS.items():
        assert rows[step][1] == now and rows[step][4] == f"<= {goal:g} s"
        assert rows[step][5] == ("no" if key == "fragment" else "yes")
    assert rows[latency.GOALS["fragment"][0]][2] == "9.50 (9.00-10.00)"


def test_bench_has_the_compile_flag():
    args = bench._parser().parse_args(["--compile", "--repeat", "2"])
    assert args.compile and args.repeat == 2
    assert not bench._parser().parse_args([]).compile
