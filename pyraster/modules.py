"""The public module names (``pyraster.scene``, ``pyraster.bench``, ...) and where they live.

The package's folders show its layers (``frontend/``, ``stages/``, ``targets/``, ``resources/``,
``tools/``: see the README's code map), while users import the modules they need by short, stable
names: ``from pyraster import scene``, ``import pyraster.meshes``, ``python -m pyraster.bench``.
``PUBLIC`` maps each short name to its module; ``Finder`` (installed by ``pyraster/__init__.py``)
makes the short name import that very module object, so ``pyraster.scene is
pyraster.resources.scene`` (monkeypatching one patches the other), submodules follow
(``pyraster.study.depth``), and ``python -m pyraster.bench`` runs the real file. Modules are
loaded on first use, so ``import pyraster`` pays only for what a draw needs.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from typing import Optional

__all__ = ["PUBLIC", "Finder", "install", "resolve"]

PUBLIC = {
    # resources: what a draw reads
    "scene": "pyraster.resources.scene",
    "meshes": "pyraster.resources.meshes",
    "materials": "pyraster.resources.materials",
    "gltf": "pyraster.resources.gltf",
    "textures": "pyraster.resources.textures",
    "lighting": "pyraster.resources.lighting",
    "images": "pyraster.resources.images",
    "colorspace": "pyraster.resources.colorspace",
    "environment": "pyraster.resources.environment",
    # frontend: the shading language, and the compiled-kernel cache (``pyraster cache``)
    "glsl": "pyraster.frontend.glsl",
    "cache": "pyraster.frontend.cache",
    # a stage with public entry points of its own (``painter.order``, ``painter.CycleError``)
    "painter": "pyraster.stages.painter",
    # tools, built on the public API
    "view": "pyraster.tools.view",
    "notebook": "pyraster.tools.notebook",
    "testing": "pyraster.tools.testing",
    "bench": "pyraster.tools.bench",
    "bench_multipass": "pyraster.tools.bench_multipass",
    "study": "pyraster.tools.study",
    "gallery": "pyraster.tools.gallery",
    "truth": "pyraster.tools.truth",
    "gl_reference": "pyraster.tools.gl_reference",
    "cli": "pyraster.tools.cli",
    "batch": "pyraster.tools.batch",
}


def resolve(fullname: str) -> Optional[str]:
    """The real name behind a public one (``pyraster.study.depth`` -> ``pyraster.tools.study.depth``),
    or None for a name that is not public."""
    parts = fullname.split(".")
    if len(parts) < 2 or parts[0] != "pyraster" or parts[1] not in PUBLIC:
        return None
    return ".".join([PUBLIC[parts[1]]] + parts[2:])


class Finder(importlib.abc.MetaPathFinder, importlib.abc.InspectLoader):
    """Finds ``pyraster.<public name>[.<submodule>]`` and loads it as the real module object.

    Also an ``InspectLoader`` (``get_code``, ``is_package``), which is what ``runpy`` needs for
    ``python -m pyraster.bench``: the real file runs as ``__main__``.
    """

    def find_spec(self, fullname, path=None, target=None):
        real = resolve(fullname)
        if real is None:
            return None
        spec = importlib.util.find_spec(real)
        if spec is None:
            return None
        alias = importlib.machinery.ModuleSpec(fullname, self, origin=spec.origin,
                                               is_package=spec.submodule_search_locations is not None)
        if spec.submodule_search_locations is not None:
            alias.submodule_search_locations = list(spec.submodule_search_locations)
        return alias

    def create_module(self, spec):
        # The real module itself, so both names are one object; importlib keeps its attributes.
        return importlib.import_module(resolve(spec.name))

    def exec_module(self, module) -> None:
        pass  # already executed under its real name

    def get_code(self, fullname):
        real = resolve(fullname)
        return importlib.util.find_spec(real).loader.get_code(real)

    def get_source(self, fullname):
        real = resolve(fullname)
        return importlib.util.find_spec(real).loader.get_source(real)

    def is_package(self, fullname) -> bool:
        return importlib.util.find_spec(resolve(fullname)).submodule_search_locations is not None


def install() -> None:
    """Put ``Finder`` on ``sys.meta_path`` once."""
    if not any(isinstance(f, Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, Finder())
