"""The package's layers, checked on its source (README, "How to read this code").

    tools (pyraster/tools, pyraster/__main__.py) and the shader sets (shaders/)
        -> the public API only: ``pyraster``, the public module names of pyraster/modules.py
    api (pyraster/__init__.py, pipeline.py, modules.py)
    frontend (pyraster/frontend)      -> stages, targets, resources
    stages and targets                -> each other (no cycles), resources
    resources                         -> nothing of pyraster's

Every import counts, those inside functions too. No module imports another's private
(``_name``) names or reads them as ``module._name``.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from pyraster import modules

ROOT = Path(__file__).resolve().parents[1]
RANK = {"resources": 0, "targets": 1, "stages": 1, "frontend": 2, "api": 3, "tools": 4}


def _sources() -> dict[str, Path]:
    """Module name -> file, for the package and the built-in shader sets."""
    out = {}
    for path in sorted((ROOT / "pyraster").rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    for path in sorted((ROOT / "shaders").glob("*.py")):
        name = "pyraster.shaders" + ("" if path.stem == "__init__" else "." + path.stem)
        out[name] = path
    return out


SOURCES = _sources()


def layer(module: str) -> str:
    parts = module.split(".")
    if len(parts) > 1 and parts[1] in ("tools", "shaders", "__main__"):
        return "tools"
    if len(parts) > 1 and parts[1] in ("frontend", "stages", "targets", "resources"):
        return parts[1]
    return "api"


def _package(module: str) -> str:
    is_pkg = SOURCES[module].name == "__init__.py"
    return module if is_pkg else module.rpartition(".")[0]


def _real(name: str) -> str:
    """The module behind an imported name: public names resolved, ``from X import f`` to X."""
    name = modules.resolve(name) or name
    while name not in SOURCES and "." in name:
        name = name.rpartition(".")[0]
    return name


def imports(module: str) -> list[tuple[str, str, list[str], int]]:
    """(name as written, real module, names imported from it, line) of every import."""
    tree = ast.parse(SOURCES[module].read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "pyraster":
                    out.append((a.name, _real(a.name), [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package(module).split(".")
                base = base[:len(base) - (node.level - 1)]
                written = ".".join(base + ([node.module] if node.module else []))
            else:
                written = node.module or ""
            if written.split(".")[0] != "pyraster":
                continue
            for a in node.names:
                full = f"{written}.{a.name}"
                target = full if _real(full) == (modules.resolve(full) or full) else written
                out.append((target, _real(target), [a.name], node.lineno))
    return out


GRAPH = {m: {real for _, real, _, _ in imports(m) if real != m} for m in SOURCES}


def _strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's components, iteratively."""
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    comps.append(comp)
    return comps


def test_no_import_cycles():
    cycles = [sorted(c) for c in _strongly_connected(GRAPH) if len(c) > 1]
    assert cycles == [], f"import cycles among pyraster's modules: {cycles}"


def test_the_checker_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert [sorted(c) for c in _strongly_connected(graph) if len(c) > 1] == [["a", "b", "c"]]


def test_layers_import_downwards():
    bad = []
    for m in SOURCES:
        if layer(m) == "tools":
            continue
        for written, real, _, line in imports(m):
            if real != m and RANK[layer(real)] > RANK[layer(m)]:
                bad.append(f"{SOURCES[m].relative_to(ROOT)}:{line} ({layer(m)}) imports {written} "
                           f"({layer(real)})")
    assert bad == [], "\n".join(bad)


def _public(written: str) -> bool:
    parts = written.split(".")
    return (written == "pyraster" or parts[1] in ("shaders", "tools")
            or (parts[1] in modules.PUBLIC))


def test_tools_use_only_the_public_api():
    bad = []
    for m in SOURCES:
        if layer(m) != "tools":
            continue
        for written, _, _, line in imports(m):
            if not _public(written):
                bad.append(f"{SOURCES[m].relative_to(ROOT)}:{line} imports {written}")
    assert bad == [], "tools and shader sets must import pyraster's public names:\n" + "\n".join(bad)


def _private_reads(module: str) -> list[str]:
    tree = ast.parse(SOURCES[module].read_text())
    bound = set()  # local names bound to pyraster modules
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("pyraster")):
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    bad.append(f"line {node.lineno}: imports {a.name}")
                bound.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("pyraster"):
                    bound.add(a.asname or a.name.split(".")[0])
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            bad.append(f"line {node.lineno}: reads {node.value.id}.{node.attr}")
    return bad


@pytest.mark.parametrize("module", sorted(SOURCES))
def test_no_private_names_across_modules(module):
    assert _private_reads(module) == []


def test_public_names_are_the_real_modules():
    import pyraster.scene
    import pyraster.study.depth
    from pyraster import resources, tools

    assert pyraster.scene is resources.scene
    assert pyraster.study.depth is tools.study.depth
    for short, real in modules.PUBLIC.items():
        assert real in SOURCES, f"modules.PUBLIC[{short!r}] names {real}, which does not exist"


MAX_FUNCTION_LINES = 80  # a function's body, its docstring aside: one screen to read


def _body_lines(fn: ast.FunctionDef) -> int:
    body = fn.body
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]  # the docstring
    return body[-1].end_lineno - body[0].lineno + 1 if body else 0


def test_functions_fit_on_a_screen():
    long = []
    for path in SOURCES.values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _body_lines(node)
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert long == [], f"functions over {MAX_FUNCTION_LINES} lines:\n" + "\n".join(long)
