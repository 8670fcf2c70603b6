"""The shader frontend: what turns the user's Python shaders into compiled kernels.

``program.py`` (``Program``, ``@vertex``, ``@fragment``: the shader contract), ``compiler.py``
(analysis, Numba typing and ``ShaderError``, the disk cache, code generation of the two kernels
that call user code) and ``glsl.py`` (the GLSL-like library shaders call). Nothing here runs per
pixel; the kernels it generates do. Imports: stages, targets and resources, never tools.
"""
