"""Built-in shader sets, each a plain Python file with its vertex and fragment shader side by side.

Import them as ``pyraster.shaders.<name>``; each module exposes ``vs``, ``fs`` and ``program``, a
ready ``pyraster.Program``. They are also the examples to copy when writing your own.
"""
from __future__ import annotations

from . import diffuse, unlit

__all__ = ["diffuse", "unlit"]
