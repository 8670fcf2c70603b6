"""pyraster: a software rasterizer whose shaders are Python functions compiled by Numba.

Start reading at ``pipeline.py`` (``draw``), which calls the stages in order. The public API is
re-exported here; the modules themselves are the implementation.
"""
from __future__ import annotations

from . import glsl, painter
from .blend import Blend
from .compiler import ShaderError, cache_dir
from .framebuffer import Attachment, Framebuffer, visualize
from .glsl import *  # noqa: F401,F403 - the shader helpers, as pr.dot, pr.normalize, ...
from .pipeline import DrawStats, Program, draw, fragment, vertex
from .textures import Texture

__version__ = "0.1.0"


def __getattr__(name: str):
    # ``pr.shaders.phong`` without importing every shader set with pyraster itself.
    if name in ("shaders", "view", "notebook", "testing"):
        import importlib

        return importlib.import_module("." + name, __name__)
    if name == "show":  # pr.show(mesh, "phong"): one line per picture in a notebook
        from .view import show

        return show
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["Blend", "Framebuffer", "Attachment", "visualize", "Program", "DrawStats", "draw", "vertex",
           "fragment", "ShaderError", "Texture", "cache_dir", "glsl", "painter"] + list(glsl.__all__)
