"""pyraster.batch and ``pyraster batch``: many views on Dask workers.

On a LocalCluster of two worker processes (one for the module): the files are the bytes one
process writes; a worker killed by a signal in the middle of a job has the job run again elsewhere
and every file ends whole and right; a broken mesh fails its own manifest line only; a rerun
renders nothing new, and only what was lost after files are damaged; a Program defined in
``__main__`` from a notebook cell compiles and renders on the workers; a Program that cannot be
pickled is named. The command line runs the issue's spec as written (JSON, then TOML) and refuses
bad specs with a message. Tests that need no cluster run without Dask.
"""
from __future__ import annotations

import collections
import dataclasses
import json
import linecache
import os
import signal
import threading
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import trimesh

import pyraster as pr
from pyraster import batch, cli, scene, view

SIZE = (48, 40)
OUTPUTS = ("color", "depth_linear", "triangle_id")
TORUS = scene.torus(1.0, 0.4, 24, 12)
SPHERE = scene.uv_sphere(16, 8)


@pytest.fixture(scope="module")
def kernels(tmp_path_factory):
    """The program variant most tests draw with, compiled in this process (once for the session's
    kernel cache), so that worker processes load it from the disk cache."""
    warm = batch.Job(mesh=TORUS, output="warm", outputs=OUTPUTS, size=(8, 8))
    batch.render([warm], outdir=tmp_path_factory.mktemp("warm"), workers=0, progress=False)


@pytest.fixture(scope="module")
def client(kernels):
    """Two worker processes, one thread each, as ``batch.render`` starts them."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as c:
        yield c


def _jobs(meshes: dict, cams: int, **kw) -> list[batch.Job]:
    kw = {"outputs": OUTPUTS, "size": SIZE, **kw}
    return [batch.Job(mesh=m, output=f"{name}/v{k}", camera=batch.Orbit(40.0 * k, 20.0, 3.0), **kw)
            for name, m in meshes.items() for k in range(cams)]


def _files(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` but the manifest, by relative path."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and p.name != batch.MANIFEST}


def _export(mesh: scene.Mesh, path: Path) -> Path:
    trimesh.Trimesh(mesh.positions, mesh.faces, process=False).export(path)
    return path


# ----------------------------------------------------------------------------------------------
# On the cluster


def test_two_workers_write_the_bytes_of_one_process(client, tmp_path):
    cube = str(_export(scene.cube(), tmp_path / "cube.obj"))  # a file, loaded on the workers
    jobs = _jobs({"torus": TORUS, "sphere": SPHERE, "cube": cube}, cams=3)
    one = batch.render(jobs, outdir=tmp_path / "one", workers=0, progress=False)
    two = batch.render(jobs, client, outdir=tmp_path / "two", chunk=2, progress=False)
    assert (one.rendered, one.failed, two.rendered, two.failed) == (9, 0, 9, 0), two.failures
    a, b = _files(tmp_path / "one"), _files(tmp_path / "two")
    assert len(a) == 27 and sorted(a) == sorted(b)
    assert [k for k in a if a[k] != b[k]] == []
    for e1, e2 in zip(one.entries, two.entries):
        for field in ("index", "key", "mesh", "camera", "outputs", "sha256", "stats", "view_matrix"):
            assert e1[field] == e2[field], field
    assert len({e["worker"] for e in two.entries}) == 2  # both workers drew
    # a mesh is loaded once per worker, not once per job
    loads = collections.Counter((e["worker"], e["mesh"]) for e in two.entries if e["loaded_mesh"])
    assert max(loads.values(), default=0) <= 1
    # the files hold what a Renderer draws, as rendered: RGBA8, float32 depth, int32 ids
    e = two.entries[1]
    r = view.Renderer(TORUS, "phong")
    fb = r.render(batch.Orbit(40.0, 20.0, 3.0).camera(r.radius),
                  framebuffer=pr.Framebuffer(*SIZE, attachments=OUTPUTS[1:]), outputs=OUTPUTS)
    out = tmp_path / "two"
    assert np.array_equal(iio.imread(out / e["outputs"]["color"]), fb.color)
    depth, ids = np.load(out / e["outputs"]["depth_linear"]), np.load(out / e["outputs"]["triangle_id"])
    assert depth.dtype == np.float32 and ids.dtype == np.int32 and depth.shape == ids.shape == (40, 48)
    assert np.array_equal(depth, fb["depth_linear"]) and np.array_equal(ids, fb["triangle_id"])
    assert ids.max() > 0 and e["stats"]["fragments"] >= int((ids >= 0).sum())  # overdraw counts too


def test_a_killed_worker_has_its_jobs_rerun_and_every_file_whole(client, tmp_path):
    marker = tmp_path / "loading"
    mesh = scene.uv_sphere(20, 10)

    def slow_mesh():  # made on the worker, slowly: the kill lands while its job runs
        with open(marker, "a") as f:
            f.write(f"{os.getpid()}\n")
        time.sleep(2.0)
        return mesh

    # torus jobs first: the warm-up draws the first job of the variant, which must not be slow
    jobs = _jobs({"torus": TORUS}, cams=4) + _jobs({"slow": slow_mesh}, cams=2)
    killed = []

    def kill_the_loading_worker():
        deadline = time.monotonic() + 60.0
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        killed.append(int(marker.read_text().split()[0]))
        os.kill(killed[0], signal.SIGKILL)

    killer = threading.Thread(target=kill_the_loading_worker)
    killer.start()
    got = batch.render(jobs, client, outdir=tmp_path / "run", chunk=2, progress=False)
    killer.join()
    pids = [int(x) for x in marker.read_text().split()]
    assert len(pids) == 2 and pids[0] == killed[0] and pids[1] != killed[0]  # loaded again elsewhere
    assert (got.rendered, got.failed) == (6, 0), got.failures
    assert {e["pid"] for e in got.entries[4:]} == {pids[1]}  # the slow jobs: drawn after the kill
    ref_jobs = [dataclasses.replace(j, mesh=mesh) if j.mesh is slow_mesh else j for j in jobs]
    ref = batch.render(ref_jobs, outdir=tmp_path / "ref", workers=0, progress=False)
    assert _files(tmp_path / "run") == _files(tmp_path / "ref")  # all 18 files, whole and right
    assert len(_files(tmp_path / "run")) == 18
    lines = (tmp_path / "run" / batch.MANIFEST).read_text().splitlines()
    assert sorted(json.loads(x)["index"] for x in lines) == list(range(6))  # once each
    assert ref.entries[5]["sha256"] == got.entries[5]["sha256"]


def test_a_broken_mesh_fails_its_line_and_the_others_are_written(client, tmp_path):
    good = _export(TORUS, tmp_path / "good.obj")
    broken = tmp_path / "broken.ply"
    broken.write_text("ply\nformat ascii 1.0\nelement vertex 3\nthis is not a mesh\n")
    jobs = (_jobs({"good": str(good)}, cams=2) + _jobs({"broken": str(broken)}, cams=1)
            + _jobs({"sphere": SPHERE}, cams=1))
    got = batch.render(jobs, client, outdir=tmp_path / "out", progress=False)
    assert (got.rendered, got.failed) == (3, 1)
    [bad] = got.failures
    assert bad["index"] == 2 and bad["mesh"] == str(broken) and "broken.ply" in bad["error"]
    assert bad["sha256"] == {} and not list((tmp_path / "out").glob("broken/*"))
    assert len(_files(tmp_path / "out")) == 9
    lines = [json.loads(x) for x in (tmp_path / "out" / batch.MANIFEST).read_text().splitlines()]
    assert [x["error"] is None for x in lines] == [True, True, False, True]
    assert len({tuple(sorted(x)) for x in lines}) == 1  # one schema: a failed line has nulls
    assert "1 failed" in got.summary() and "broken.ply" in got.summary()


def test_a_rerun_renders_nothing_new_and_repairs_what_was_lost(client, tmp_path):
    out = tmp_path / "out"
    jobs = _jobs({"torus": TORUS, "sphere": SPHERE}, cams=2)
    first = batch.render(jobs, client, outdir=out, progress=False)
    files = _files(out)
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*.*")}
    again = batch.render(jobs, client, outdir=out, progress=False)
    assert (again.rendered, again.skipped, again.failed) == (0, 4, 0)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*.*") if p.name != batch.MANIFEST} == \
        {p: t for p, t in stamps.items() if p.name != batch.MANIFEST}
    assert again.entries == first.entries
    # a file cut short, a file deleted, and a manifest line torn by a crash
    color = out / first.entries[0]["outputs"]["color"]
    color.write_bytes(color.read_bytes()[:100])
    (out / first.entries[3]["outputs"]["triangle_id"]).unlink()
    with open(out / batch.MANIFEST, "a") as f:
        f.write('{"index": 1, "key": "')
    log = []
    real_add = batch._ManifestLog.add

    def add_and_read(self, entry):  # the lines appended while it runs follow the torn one intact
        real_add(self, entry)
        log.append(len(batch.read_manifest(out / batch.MANIFEST)))

    with pytest.MonkeyPatch.context() as m:
        m.setattr(batch._ManifestLog, "add", add_and_read)
        third = batch.render(jobs, client, outdir=out, progress=False)
    assert (third.rendered, third.skipped, third.failed) == (2, 2, 0)
    assert log == [5, 6]  # the 4 lines of the last run, then each new one
    assert _files(out) == files
    assert len(batch.read_manifest(out / batch.MANIFEST)) == 4
    changed = dataclasses.replace(jobs[1], size=(32, 32))  # a job that changed is rendered again
    fourth = batch.render(jobs[:1] + [changed] + jobs[2:], client, outdir=out, progress=False)
    assert (fourth.rendered, fourth.skipped) == (1, 3)


# A notebook cell: its functions live in __main__ and its source only in this process's linecache.
CELL = '''
import pyraster as pr

TINT = (0.9, 0.5, 0.2)


def shade(n_z):
    return 0.25 + 0.75 * abs(n_z)


@pr.vertex
def vs(a, u):
    n_eye = pr.normalize(pr.mul(u.normal_matrix, a.normal))
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (n_eye,)


@pr.fragment(outputs=("color", "shade"))
def fs(v, u):
    k = shade(v[0][2])
    return (TINT[0] * k, TINT[1] * k, TINT[2] * k, 1.0), k


program = pr.Program(vs, fs)
'''


def test_a_program_defined_in_main_renders_on_the_workers(client, tmp_path):
    name = "<notebook-cell-batch-1>"
    linecache.cache[name] = (len(CELL), None, CELL.splitlines(True), name)  # as IPython does
    ns = {"__name__": "__main__"}
    exec(compile(CELL, name, "exec"), ns)  # noqa: S102 - the cell
    program = ns["program"]
    assert program.fragment_shader.__module__ == "__main__" and not os.path.exists(name)
    outputs = {"color": None, "shade": "r32f", "triangle_id": None}
    jobs = _jobs({"cell": TORUS}, cams=2, shading=program, outputs=outputs)
    there = batch.render(jobs, client, outdir=tmp_path / "workers", progress=False)
    assert (there.rendered, there.failed) == (2, 0), [e["error"] for e in there.failures]
    batch.render(jobs, outdir=tmp_path / "here", workers=0, progress=False)
    assert _files(tmp_path / "workers") == _files(tmp_path / "here")
    shade = np.load(tmp_path / "workers" / there.entries[0]["outputs"]["shade"])
    img = iio.imread(tmp_path / "workers" / there.entries[0]["outputs"]["color"])
    lit = shade > 0
    assert shade.dtype == np.float32 and lit.sum() > 100
    r, g, b = (img[..., c][lit].astype(int) for c in range(3))
    assert np.all(r >= g) and np.all(g >= b) and r.max() > 150  # the cell's tint, shaded


def test_a_program_that_cannot_be_sent_is_named(client, tmp_path):
    lock = threading.Lock()

    @pr.vertex
    def vs_plain(a, u):
        return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), ()

    @pr.fragment
    def fs_locked(v, u):
        return (1.0, 1.0, 1.0, 1.0) if lock else None

    job = batch.Job(mesh=TORUS, output="x", shading=pr.Program(vs_plain, fs_locked), size=SIZE)
    with pytest.raises(batch.BatchError, match=r"job 0: .*fragment shader 'fs_locked' "
                                               r"\(.*test_batch.py:\d+\) does not pickle.*_thread.lock"):
        batch.render([job], client, outdir=tmp_path, progress=False)
    assert not (tmp_path / batch.MANIFEST).exists()


# ----------------------------------------------------------------------------------------------
# The command line

SPEC = {"meshes": ["models/*.obj", "scan.ply"],
        "cameras": {"orbit": {"azimuths": 8, "elevations": [15, 45], "distance": 2.5}},
        "shading": "phong", "outputs": ["color", "depth_linear", "triangle_id"], "size": [256, 256]}
SPEC_TOML = """meshes = ["models/*.obj", "scan.ply"]
shading = "phong"
outputs = ["color", "depth_linear", "triangle_id"]
size = [256, 256]

[cameras.orbit]
azimuths = 8
elevations = [15, 45]
distance = 2.5
"""


def _models(folder: Path) -> None:
    (folder / "models").mkdir(parents=True)
    _export(TORUS, folder / "models" / "ring.obj")
    _export(scene.cube(1.5), folder / "models" / "box.obj")
    _export(SPHERE, folder / "scan.ply")


def test_the_issue_spec_on_the_cluster_then_as_toml_in_one_process(client, tmp_path, capsys):
    _models(tmp_path)
    (tmp_path / "spec.json").write_text(json.dumps(SPEC))
    out = tmp_path / "out"
    address = client.scheduler.address
    assert cli.main(["batch", str(tmp_path / "spec.json"), "-o", str(out), "--scheduler", address, "-q"]) == 0
    lines = [json.loads(x) for x in (out / batch.MANIFEST).read_text().splitlines()]
    assert len(lines) == 3 * 8 * 2
    assert {x["mesh"] for x in lines} == {"models/box.obj", "models/ring.obj", "scan.ply"}
    assert {(x["camera"]["azimuth"], x["camera"]["elevation"]) for x in lines} == \
        {(45.0 * k, e) for k in range(8) for e in (15, 45)}
    for x in lines:
        assert x["error"] is None and sorted(x["outputs"]) == sorted(SPEC["outputs"])
        assert all((out / path).is_file() for path in x["outputs"].values())
        assert x["camera"]["distance"] == 2.5 and x["camera"]["distance_units"] == "bounding radius"
    # the eye is 2.5 bounding radii from the mesh's centre
    for x in lines[::16]:
        r = view.Renderer(str(tmp_path / x["mesh"]))
        v = np.array(x["view_matrix"])
        eye = -v[:3, :3].T @ v[:3, 3]
        assert np.linalg.norm(eye - r.centre) == pytest.approx(2.5 * r.radius)
    (tmp_path / "spec.toml").write_text(SPEC_TOML)
    assert cli.main(["batch", str(tmp_path / "spec.toml"), "-o", str(tmp_path / "toml"), "--workers", "0",
                     "-q"]) == 0
    assert _files(out) == _files(tmp_path / "toml")
    assert cli.main(["batch", str(tmp_path / "spec.json"), "-o", str(out), "--workers", "0"]) == 0
    assert "0 rendered, 48 skipped" in capsys.readouterr().out


def test_the_readme_example_starts_its_own_cluster(kernels, tmp_path):
    """The README's Python example as pasted, as a script: ``render(..., workers=2)`` starts a
    LocalCluster (whose workers import the script: hence its __main__ guard) and stops it."""
    pytest.importorskip("distributed")
    import re
    import subprocess
    import sys

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    [block] = [b for b in re.findall(r"```python\n(.*?)```", readme, re.S) if "batch.render(" in b]
    (tmp_path / "example.py").write_text(block)
    out = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "12 views on 2 workers: 12 rendered" in out.stdout
    lines = batch.read_manifest(tmp_path / "renders" / batch.MANIFEST)
    assert len(lines) == 12 and len({x["pid"] for x in lines}) == 2
    ids = np.load(tmp_path / "renders" / lines[0]["outputs"]["triangle_id"])
    depth = np.load(tmp_path / "renders" / lines[0]["outputs"]["depth_linear"])
    assert ids.dtype == np.int32 and depth.dtype == np.float32 and ids.shape == depth.shape == (128, 128)
    assert (ids >= 0).sum() > 1000 and np.array_equal(ids >= 0, np.isfinite(depth))


@pytest.mark.parametrize("change, message", [
    ({"cameras": None}, "missing key 'cameras'"),
    ({"shading": "toon"}, "unknown shading 'toon'"),
    ({"meshes": ["nothing/*.obj"]}, "the pattern 'nothing/*.obj' matches no file"),
    ({"size": [256]}, "size must be two positive integers"),
    ({"size": [0, 64]}, "size must be two positive integers"),
    ({"size": [64.5, 64]}, "size must be two positive integers"),
    ({"sizes": [64, 64]}, "unknown key(s) 'sizes'"),
    ({"outputs": ["colour"]}, "output 'colour' is neither 'color', a built-in output"),
    ({"outputs": ["color", "depth"]}, "write 'depth_linear'"),
    ({"cameras": {"orbit": {"elevations": [10]}}}, "cameras.orbit must be an object with 'azimuths'"),
    ({"cameras": {"orbit": {"azimuths": 4, "elevations": [90]}}}, "elevation must be in (-90, 90)"),
    ({"cameras": {"orbit": {"azimuths": 4, "distance": 0}}}, "distance must be a positive number"),
    ({"cameras": {"orbit": {"azimuths": 4, "elevation": 3}}}, "unknown key(s) in cameras.orbit: 'elevation'"),
    ({"cameras": {"eye": [[0, 0, 3], [0, 0, 4]], "target": [[0, 0, 0]] * 3}}, "3 points for 2 eyes"),
    ({"cameras": []}, "'cameras' must be"),
])
def test_a_bad_spec_is_a_usage_error_naming_the_problem(tmp_path, capsys, change, message):
    _export(TORUS, tmp_path / "a.obj")
    spec = {"meshes": ["a.obj"], "cameras": {"orbit": {"azimuths": 2}}, **change}
    spec = {k: v for k, v in spec.items() if v is not None}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    assert cli.main(["batch", str(tmp_path / "spec.json"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("pyraster: error: ") and message in err, err
    assert not (tmp_path / "out").exists()


def test_unreadable_spec_unwritable_outdir_and_bad_options(tmp_path, capsys):
    (tmp_path / "spec.json").write_text('{"meshes": ["a.obj"],')
    assert cli.main(["batch", str(tmp_path / "spec.json"), "-o", str(tmp_path / "out")]) == 2
    assert "not valid JSON (line 1" in capsys.readouterr().err
    assert cli.main(["batch", str(tmp_path / "none.json"), "-o", str(tmp_path / "out")]) == 2
    assert "none.json: cannot read it" in capsys.readouterr().err
    _export(TORUS, tmp_path / "a.obj")
    spec = {"meshes": ["a.obj"], "cameras": {"orbit": {"azimuths": 1}}}
    (tmp_path / "spec.json").write_text(json.dumps(spec))
    (tmp_path / "file").write_text("")
    assert cli.main(["batch", str(tmp_path / "spec.json"), "-o", str(tmp_path / "file")]) == 4
    assert "cannot write there" in capsys.readouterr().err
    for args in (["--workers", "-1"], ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]):
        with pytest.raises(SystemExit) as e:
            cli.main(["batch", str(tmp_path / "spec.json"), "-o", str(tmp_path / "out"), *args])
        assert e.value.code == 2


# ----------------------------------------------------------------------------------------------
# Jobs and files, without a cluster


def test_job_checks_name_the_problem(tmp_path):
    for kw, message in (({"size": (0, 5)}, "size must be two positive integers"),
                        ({"size": (True, 5)}, "size must be two positive integers"),
                        ({"outputs": ("colour",)}, "output 'colour' is neither"),
                        ({"outputs": ()}, "outputs must be distinct names, at least one"),
                        ({"shading": "toon"}, "Job shading must be one of"),
                        ({"uniforms": {"k": 1.0}}, "uniforms are for a Program of your own"),
                        ({"camera": (0, 0)}, "Job camera must be a batch.Orbit"),
                        ({"background": (1, 1)}, "background must be 3 or 4 numbers"),
                        ({"samples": 2}, "samples must be one of"),
                        ({"meta": {"x": object()}}, "meta must be JSON data")):
        with pytest.raises((ValueError, TypeError), match=message.replace("(", r"\(")):
            batch.Job(mesh=TORUS, output="x", **kw)
    with pytest.raises(ValueError, match="distance must be a positive number"):
        batch.Orbit(distance=-1.0)
    jobs = [batch.Job(mesh=TORUS, output="same"), batch.Job(mesh=SPHERE, output="same")]
    with pytest.raises(batch.BatchError, match=r"jobs 0 and 1 both write .*same_color.png"):
        batch.render(jobs, workers=0, outdir=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # refused before anything was written


BAD_CELL = """
import pyraster as pr


@pr.vertex
def vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), ()


@pr.fragment
def fs_untyped(v, u):
    return "red"


program = pr.Program(vs, fs_untyped)
"""


def test_a_shader_that_does_not_compile_fails_its_jobs_once(tmp_path, monkeypatch):
    name = "<notebook-cell-batch-bad>"
    linecache.cache[name] = (len(BAD_CELL), None, BAD_CELL.splitlines(True), name)
    ns = {"__name__": "__main__"}
    exec(compile(BAD_CELL, name, "exec"), ns)  # noqa: S102 - the cell
    jobs = _jobs({"torus": TORUS}, cams=3, shading=ns["program"], outputs=("color",))
    draws = []
    real = view.Renderer.render
    monkeypatch.setattr(view.Renderer, "render", lambda self, *a, **k: draws.append(1) or real(self, *a, **k))
    got = batch.render(jobs, outdir=tmp_path, workers=0, progress=False)
    assert (got.rendered, got.failed) == (0, 3)
    assert len({e["error"] for e in got.entries}) == 1 and "fs_untyped" in got.entries[0]["error"]
    assert got.entries[0]["error"].startswith("ShaderError: ") and len(draws) == 1  # typed once
    assert _files(tmp_path) == {}


def test_an_interrupted_run_keeps_what_finished_and_the_rerun_does_the_rest(kernels, tmp_path):
    calls = []

    def ctrl_c_once():  # Ctrl-C while the third job loads its mesh
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return SPHERE

    jobs = _jobs({"a": TORUS}, cams=2) + _jobs({"b": ctrl_c_once}, cams=1) + _jobs({"c": SPHERE}, cams=1)
    with pytest.raises(KeyboardInterrupt):
        batch.render(jobs, outdir=tmp_path, workers=0, progress=False)
    assert [e["index"] for e in batch.read_manifest(tmp_path / batch.MANIFEST)] == [0, 1]
    assert sorted(_files(tmp_path)) == sorted(f"a/v{k}_{o}{'.png' if o == 'color' else '.npy'}"
                                              for k in range(2) for o in OUTPUTS)
    again = batch.render(jobs, outdir=tmp_path, workers=0, progress=False)
    assert (again.rendered, again.skipped, again.failed) == (2, 2, 0)
    assert [e["index"] for e in batch.read_manifest(tmp_path / batch.MANIFEST)] == [0, 1, 2, 3]


def test_without_dask_the_error_says_what_to_install(tmp_path, monkeypatch):
    import sys

    for name in ("distributed", "cloudpickle"):
        monkeypatch.setitem(sys.modules, name, None)  # as if not installed
    with pytest.raises(batch.BatchError, match=r"pip install 'pyraster\[batch\]'; or render in this process"):
        batch.render(_jobs({"torus": TORUS}, cams=1), outdir=tmp_path, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_write_atomic_leaves_the_file_whole_or_as_it_was(tmp_path, monkeypatch):
    path = tmp_path / "sub" / "x.npy"
    batch.write_atomic(path, b"old")
    assert path.read_bytes() == b"old"

    def failing(*args):
        raise OSError(28, "No space left on device")

    for name in ("fsync", "replace"):  # dying before or at the rename
        with monkeypatch.context() as m:
            m.setattr(os, name, failing)
            with pytest.raises(OSError):
                batch.write_atomic(path, b"new" * 1000)
        assert path.read_bytes() == b"old" and [p.name for p in path.parent.iterdir()] == ["x.npy"]
    batch.write_atomic(path, b"new")
    assert path.read_bytes() == b"new"
