"""The shader frontend: what turns the user's Python shaders into compiled kernels.

``program.py`` (``Program``, ``@vertex``, ``@fragment``: the shader contract), ``compiler.py``
(the glue of shader compilation: the variant key ``State``, ``compile_variant``, ``Variant``) and
its steps, one module each: ``analysis.py`` (what shaders read, their source copied with what it
uses; ``ShaderError``), ``shader_types.py`` (Numba typing), ``codegen.py`` (the generated module
and its two kernels that call user code), ``cache.py`` (the disk cache); ``glsl.py`` (the
GLSL-like library shaders call). Nothing here runs per pixel; the kernels it generates do.
Imports: stages, targets and resources, never tools.
"""
