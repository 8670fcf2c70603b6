"""pyraster: a software rasterizer whose shaders are Python functions compiled by Numba.

Start reading at ``pipeline.py`` (``draw``), which calls the stages in order; the README's code
map says which folder holds which layer. The public API is re-exported here; the public module
names (``pyraster.scene``, ``pyraster.meshes``, ``pyraster.bench``, ...) are listed in
``pyraster/modules.py`` and load on first use.
"""
from __future__ import annotations

import importlib

from . import modules as _modules

_modules.install()

from .frontend import glsl  # noqa: E402 - the finder above must be in place first
from .frontend.compiler import ShaderError, cache_dir, wait_compiles  # noqa: E402
from .frontend.glsl import *  # noqa: E402,F401,F403 - the shader helpers, as pr.dot, pr.normalize, ...
from .frontend.program import Program, as_attributes, as_uniforms, fragment, vertex  # noqa: E402
from .passes import fullscreen  # noqa: E402
from .pipeline import DrawStats, draw  # noqa: E402
from .resources.render_textures import RenderTexture  # noqa: E402
from .resources.textures import Texture  # noqa: E402
from .stages import painter  # noqa: E402
from .stages.inputs import per_instance  # noqa: E402
from .targets.blend import Blend  # noqa: E402
from .targets.framebuffer import BUILTIN_OUTPUTS, Attachment, Framebuffer, visualize  # noqa: E402
from .targets.stencil import Stencil, StencilFace  # noqa: E402

__version__ = "0.1.0"


# Names of tools offered at the top level too, (module, attribute): ``pr.show(mesh, "phong")`` is
# one line per picture in a notebook. Looked up by name, like the public modules, so the API does
# not depend on the tools built on it.
_TOOL_NAMES = {"show": ("view", "show")}


def __getattr__(name: str):
    # ``pr.scene``, ``pr.shaders.phong``, ``pr.show``: loaded when first used, not with pyraster.
    if name in _modules.PUBLIC or name == "shaders":
        return importlib.import_module("." + name, __name__)
    if name in _TOOL_NAMES:
        module, attr = _TOOL_NAMES[name]
        return getattr(importlib.import_module("." + module, __name__), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["Blend", "Stencil", "StencilFace", "Framebuffer", "Attachment", "visualize", "Program",
           "DrawStats", "draw", "vertex",
           "fragment", "ShaderError", "Texture", "RenderTexture",
           "fullscreen", "as_uniforms", "as_attributes", "cache_dir", "glsl",
           "painter", "per_instance", "wait_compiles",
           "BUILTIN_OUTPUTS"] + list(glsl.__all__)
