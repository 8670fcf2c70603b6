"""The shader frontend: what turns the user's Python shaders into compiled kernels.

``program.py`` (``Program``, ``@vertex``, ``@fragment``: the shader contract), ``analysis.py``
(what shaders read, their source copied with what it uses, ``ShaderError``), ``shader_types.py``
(Numba typing of the shaders), ``codegen.py`` (the vertex kernel and the tile kernel, one
generator per fixed-function sub-stage), ``cache.py`` (the disk cache of generated modules),
``compiler.py`` (the glue: the variant key ``State``, ``compile_variant``), ``vectors.py`` (the
shading language's types: ``vec2..4``, ``mat2..4``, their operators and swizzles, named varyings
and their qualifiers) and ``glsl.py`` (the GLSL-like library shaders call). Nothing here runs per
pixel; the kernels it generates do.
Imports: stages, targets and resources, never tools.
"""
