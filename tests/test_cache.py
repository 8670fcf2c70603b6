"""The disk cache of compiled variants (``pyraster/frontend/cache.py``), safe for many processes:
atomic writes raced by several processes on an empty cache, a private folder, every cached module
checked against its stamp before it runs (a truncated, corrupted or misnamed one is rebuilt with a
``CacheWarning``, never executed), a module that fails to run rebuilt; the vertex kernel keyed
apart from the fragment shader; the version in the key; ``pyraster cache`` and ``pyraster info``.
"""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import pyraster as pr
from pyraster import cache, cli, scene
from pyraster.frontend import compiler

# A scene drawn in child processes: prints the image's checksum and whether it compiled.
CHILD = textwrap.dedent('''
    import hashlib, json, sys, warnings
    import pyraster as pr
    from pyraster import scene
    warnings.simplefilter("always")

    @pr.vertex
    def vs(a, u):
        return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.position, a.normal)

    @pr.fragment
    def fs(v, u):
        d = max(pr.dot(pr.normalize(v[1]), (0.0, 0.0, 1.0)), 0.0)
        return (d * {k}, d, v[0][1] * 0.5 + 0.5, 1.0)

    v, f = scene.icosphere(2)
    view = scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
    fb = pr.Framebuffer(64, 64)
    with warnings.catch_warnings(record=True) as w:
        s = pr.draw(fb, pr.Program(vs, fs), {{"position": v, "normal": v}}, f,
                    {{"mvp": scene.perspective(45.0, 1.0, 0.1, 10.0) @ view}})
    print(json.dumps({{"sha": hashlib.sha256(fb.color.tobytes()).hexdigest(), "compiled": s.compiled,
                      "warnings": [str(x.message) for x in w if "cache" in str(x.message)]}}))
''')


def _env(tmp_path, name="kcache"):
    return dict(os.environ, PYRASTER_CACHE_DIR=str(tmp_path / name), NUMBA_CACHE_DIR=str(tmp_path / "numba"))


def _script(tmp_path, k):
    """The child's script as a file (shaders need a file for their source)."""
    path = tmp_path / f"child_{str(k).replace('.', '_')}.py"
    path.write_text(CHILD.format(k=k))
    return str(path)


def _child(tmp_path, k=0.5, env=None):
    p = subprocess.run([sys.executable, _script(tmp_path, k)], env=env or _env(tmp_path),
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def _modules(folder, prefix="pyraster_"):
    return sorted(folder.glob(prefix + "*.py"))


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty cache folder for this process (variants already in memory stay there)."""
    folder = tmp_path / "fresh" / "cache"
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(folder))
    return folder


# ----------------------------------------------------------------------------------------------
# The stamp: what is executed is what was checked


def test_written_module_is_private_and_reads_back(fresh_cache):
    path = fresh_cache / "pyraster_kabc.py"
    cache.write_module(path, "X = 1\n", "abc")
    assert stat.S_IMODE(fresh_cache.stat().st_mode) == 0o700
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert cache.read_module(path, "abc") == "X = 1\n"
    assert path.read_text().startswith("# pyraster-cache key=abc fingerprint=" + cache.FINGERPRINT)
    assert not list(fresh_cache.glob("*.tmp"))


@pytest.mark.parametrize("damage", ["truncated", "corrupted", "unstamped", "other key", "other fingerprint",
                                    "binary"])
def test_a_damaged_module_is_ignored_with_a_warning_and_removed(fresh_cache, damage):
    path = fresh_cache / "pyraster_kabc.py"
    src = "X = 1\n" + "Y = 2\n" * 100
    cache.write_module(path, src, "abc")
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "corrupted":
        path.write_bytes(data.replace(b"Y = 2", b"Y = 3", 1))
    elif damage == "unstamped":
        path.write_text(src)
    elif damage == "other key":  # a whole module of another key under this name
        cache.write_module(fresh_cache / "pyraster_kdef.py", src, "def")
        os.replace(fresh_cache / "pyraster_kdef.py", path)
    elif damage == "other fingerprint":
        path.write_bytes(data.replace(cache.FINGERPRINT.encode(), b"0" * 16, 1))
    else:
        path.write_bytes(b"\xff\xfe" + data)
    with pytest.warns(cache.CacheWarning, match="ignoring the cached module"):
        assert cache.read_module(path, "abc") is None
    assert not path.exists(), "a damaged module must be removed so that it is rebuilt"


def test_a_folder_others_may_write_is_warned_about(tmp_path, monkeypatch):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    monkeypatch.setenv("PYRASTER_CACHE_DIR", str(folder))
    with pytest.warns(cache.CacheWarning, match="not private"):
        cache.write_module(folder / "pyraster_kabc.py", "X = 1\n", "abc")
    assert cache.read_module(folder / "pyraster_kabc.py", "abc") == "X = 1\n"


def test_missing_module_is_none_without_warning(fresh_cache):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cache.read_module(fresh_cache / "pyraster_knone.py", "none") is None


def test_version_is_in_the_fingerprint():
    assert cache.VERSION == pr.__version__


# ----------------------------------------------------------------------------------------------
# Draws over a damaged cache: a recompile, not a crash


def test_truncated_cached_module_costs_a_recompile(tmp_path):
    first = _child(tmp_path)
    assert first["compiled"] and not first["warnings"]
    mods = _modules(tmp_path / "kcache", "pyraster_k")
    assert len(mods) == 1
    data = mods[0].read_bytes()
    mods[0].write_bytes(data[: len(data) // 3])  # a writer killed half-way, or a full disk
    again = _child(tmp_path)
    assert again["sha"] == first["sha"] and again["compiled"]
    assert any("truncated" in w for w in again["warnings"]), again
    assert _child(tmp_path) == dict(first, compiled=False)  # rebuilt whole: loads silently


def test_a_deleted_vertex_module_is_made_again(tmp_path):
    first = _child(tmp_path)
    (vmod,) = _modules(tmp_path / "kcache", "pyraster_v")
    vmod.unlink()  # the tile kernel's module stays: the shaders are typed again for the vertex one
    again = _child(tmp_path)
    assert again["sha"] == first["sha"] and again["compiled"] and not again["warnings"]
    assert vmod.is_file()


def test_corrupted_numba_cache_files_cost_a_recompile(tmp_path):
    first = _child(tmp_path)
    files = [p for p in (tmp_path / "numba").rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert files, "no Numba cache files were written"
    for p in files:
        p.write_bytes(p.read_bytes()[:7])
    again = _child(tmp_path)
    assert again["sha"] == first["sha"]


def test_stamped_module_that_fails_to_run_is_rebuilt(fresh_cache):
    @pr.vertex
    def vs(a, u):
        return (a.position[0], a.position[1], 0.0, 1.0)

    @pr.fragment
    def fs(v, u):
        return (0.2468, 0.5, 0.75, 1.0)

    pos = np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]])
    fb = pr.Framebuffer(8, 8, depth=None)
    assert pr.draw(fb, pr.Program(vs, fs), {"position": pos}, depth_func=None).compiled
    (path,) = _modules(fresh_cache, "pyraster_k")
    key = path.stem[len("pyraster_k"):]
    # a well-stamped module that raises: forget the variant in memory so the draw reads the disk
    cache.write_module(path, "raise RuntimeError('planted')\n", key)
    var = compiler.forget_variant(key)
    try:
        fb2 = pr.Framebuffer(8, 8, depth=None)
        with pytest.warns(cache.CacheWarning, match="planted"):
            s2 = pr.draw(fb2, pr.Program(vs, fs), {"position": pos}, depth_func=None)
        assert s2.compiled
        np.testing.assert_array_equal(fb2.color, fb.color)
        assert "planted" not in path.read_text()
    finally:
        compiler._loaded.setdefault(key, var)


# ----------------------------------------------------------------------------------------------
# Many processes on one empty cache


def test_processes_racing_on_an_empty_cache(tmp_path):
    env = _env(tmp_path)
    n = 4
    script = _script(tmp_path, 0.25)
    procs = [subprocess.Popen([sys.executable, script], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(n)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-3000:]
        outs.append(json.loads(out.strip().splitlines()[-1]))
    assert len({o["sha"] for o in outs}) == 1
    assert not any(o["warnings"] for o in outs), "a process saw a half-written module"
    folder = tmp_path / "kcache"
    assert not list(folder.glob("*.tmp"))
    for m in _modules(folder):
        key = m.stem[len("pyraster_k"):]
        assert cache.read_module(m, key) is not None
    assert _child(tmp_path, k=0.25)["compiled"] is False


# ----------------------------------------------------------------------------------------------
# The vertex kernel keyed apart from the fragment shader


_EDIT = '''
import pyraster as pr

@pr.vertex
def vs(a, u):
    return pr.mul(u.mvp, pr.vec4(a.position, 1.0)), (a.position, a.normal)

@pr.fragment
def fs(v, u):
    return ({expr}, 0.5, 0.25, 1.0)
'''


def _edit(tmp_path, name, expr):
    import importlib.util

    path = tmp_path / f"{name}.py"
    path.write_text(_EDIT.format(expr=expr))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_fragment_edit_reuses_the_vertex_kernel(tmp_path, fresh_cache):
    v, f = scene.icosphere(1)
    uni = {"mvp": scene.perspective(45.0, 1.0, 0.1, 10.0) @ scene.look_at((0, 0, 3), (0, 0, 0))}
    first = _edit(tmp_path, "edit_a", "v[1][0] * 0.5 + 0.5 + 1e-9")
    images = []
    for i, expr in enumerate(["v[1][0] * 0.5 + 0.5", "v[1][1] * 0.5 + 0.5", "v[1][2] * 0.25 + 0.5"]):
        mod = _edit(tmp_path, f"edit_{i}", expr)
        fb = pr.Framebuffer(32, 32)
        s = pr.draw(fb, pr.Program(first.vs, mod.fs), {"position": v, "normal": v}, f, uni)
        assert s.compiled
        images.append(fb.color.copy())
    # three tile kernels, one vertex kernel: every edit reads v[1] only
    assert len(_modules(fresh_cache, "pyraster_k")) == 3
    assert len(_modules(fresh_cache, "pyraster_v")) == 1
    # the edits drew what they compute: the red channel follows x, y, z of the normal
    assert not np.array_equal(images[0], images[1])
    reads_both = _edit(tmp_path, "edit_both", "v[0][0] + v[1][0]")
    pr.draw(pr.Framebuffer(32, 32), pr.Program(first.vs, reads_both.fs), {"position": v, "normal": v}, f, uni)
    assert len(_modules(fresh_cache, "pyraster_v")) == 2  # v[0] stored too: another vertex kernel


def test_fragment_edit_image_matches_a_fresh_process(tmp_path):
    # the shared vertex kernel gives the image a process compiling everything anew gives
    a = _child(tmp_path, k=0.5)
    b = _child(tmp_path, k=0.75)  # a fragment edit: this process loads the vertex kernel
    fresh = _child(tmp_path, k=0.75, env=_env(tmp_path, "other"))
    assert b["sha"] == fresh["sha"] != a["sha"]
    assert len(_modules(tmp_path / "kcache", "pyraster_v")) == 1


# A draw with struct uniforms (a dataclass holding a list of NamedTuples, as pyraster.lighting's):
# prints how many kernel signatures Numba compiled rather than loaded from its cache.
STRUCT_CHILD = textwrap.dedent('''
    import dataclasses, hashlib, json, typing
    import pyraster as pr
    from pyraster import scene
    from pyraster.frontend import compiler

    class Lamp(typing.NamedTuple):
        dir: tuple
        rgb: tuple

    @dataclasses.dataclass
    class Rig:
        lamps: list
        gain: float

    @pr.vertex
    def vs(a, u):
        return u.mvp @ pr.vec4(a.position, 1.0), pr.varyings(n=a.position * u.rig.gain)

    @pr.fragment
    def fs(v, u):
        c = pr.vec3(0.0)
        for i in range(2):
            c = c + max(pr.dot(pr.normalize(v.n), u.rig.lamps[i].dir), 0.0) * u.rig.lamps[i].rgb
        return pr.vec4(c, 1.0)

    v, f = scene.icosphere(1)
    fb = pr.Framebuffer(32, 32)
    rig = Rig([Lamp(pr.vec3(0.0, 0.0, 1.0), pr.vec3(1.0, 0.5, 0.2)),
               Lamp(pr.vec3(0.0, 1.0, 0.0), pr.vec3(0.2, 0.5, 1.0))], 1.0)
    mvp = scene.perspective(45.0, 1.0, 0.1, 10.0) @ scene.look_at((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
    pr.draw(fb, pr.Program(vs, fs), {"position": v}, f, {"mvp": mvp, "rig": rig})
    (var,) = compiler._loaded.values()
    kernels = (var.module._pr_raster, var.vertex_module._pr_vertex)
    print(json.dumps({"sha": hashlib.sha256(fb.color.tobytes()).hexdigest(),
                      "misses": sum(sum(k.stats.cache_misses.values()) for k in kernels),
                      "hits": sum(sum(k.stats.cache_hits.values()) for k in kernels)}))
''')


def test_kernels_taking_struct_uniforms_load_from_the_cache(tmp_path):
    # Numba's cache index pickles the kernels' signatures, and a struct uniform's namedtuple class
    # is in them: unless pickle finds that class by name, each process unpickles a class of its
    # own, the signature never matches, and every run compiles the kernels again (the README's
    # default scene took ~9 s warm instead of ~1.7).
    script = tmp_path / "struct_child.py"
    script.write_text(STRUCT_CHILD)

    def child():
        p = subprocess.run([sys.executable, str(script)], env=_env(tmp_path), capture_output=True,
                           text=True, timeout=600)
        assert p.returncode == 0, p.stderr[-3000:]
        return json.loads(p.stdout.strip().splitlines()[-1])

    first, second = child(), child()
    assert first["misses"] == 2 and first["hits"] == 0, first
    assert second == dict(first, misses=0, hits=2)


def test_struct_uniform_classes_pickle_by_name():
    import pickle

    from numba.core.serialize import dumps

    from pyraster import lighting
    from pyraster.frontend import shader_types
    u = shader_types.as_uniform("lighting", lighting.uniforms(np.eye(4), np.eye(4), np.eye(4))["lighting"],
                                lambda name, value: value)
    cls = type(u)
    assert cls.__name__ == "Lighting"  # Numba's type names (and the variant keys) are unchanged
    assert pickle.loads(pickle.dumps(cls)) is cls and pickle.loads(dumps(cls)) is cls
    assert getattr(shader_types, cls.__qualname__) is cls


# ----------------------------------------------------------------------------------------------
# pyraster cache, pyraster info


def test_cache_command_info_prune_clear(fresh_cache, capsys):
    cache.write_module(fresh_cache / "pyraster_kaaa.py", "X = 1\n", "aaa")
    cache.write_module(fresh_cache / "pyraster_vbbb.py", "X = 2\n", "bbb")
    stale = fresh_cache / "pyraster_kccc.py"
    stale.write_text("# pyraster-cache key=ccc fingerprint=0000000000000000 sha256=" + "0" * 64 + "\nX=3\n")
    numba_file = fresh_cache / "__pycache__" / "pyraster_kccc._pr_raster-200.py311.nbi"
    numba_file.parent.mkdir()
    numba_file.write_bytes(b"x" * 100)
    unrelated = fresh_cache / "notes.txt"
    unrelated.write_text("mine")
    st = cache.stats()
    assert (st.modules, st.stale) == (2, 1) and st.bytes > 100
    assert cli.main(["cache"]) == 0
    assert "2 compiled modules, 1 stale" in capsys.readouterr().out
    assert "compiled modules" in cli.info()
    assert cli.main(["cache", "prune"]) == 0
    assert not stale.exists() and not numba_file.exists()
    assert cache.stats()[1:3] == (2, 0)
    assert cli.main(["cache", "clear"]) == 0
    assert "removed" in capsys.readouterr().out
    assert _modules(fresh_cache) == [] and unrelated.exists()
