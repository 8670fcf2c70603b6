"""The shader contract: ``@vertex``, ``@fragment`` and ``Program``, the pair a draw runs.

Stage: none (frontend). Marks user functions with their role and output names and checks, from
their source alone, that they take the parameters their stage passes; what they read (attributes,
uniforms) is found here too, so a draw can name what is missing before anything compiles. The
compilation itself is ``compiler.py``'s (reading the source: ``analysis.py``).
"""
from __future__ import annotations

import collections
from typing import Any, Callable, Mapping, Optional, Sequence

from ..stages import inputs
from . import analysis
from .analysis import ShaderError
from .shader_types import as_uniform
from .vectors import VECTORS

__all__ = ["Program", "vertex", "fragment", "PRECISIONS", "as_uniforms", "as_attributes"]

PRECISIONS = ("float32", "float64")  # of per-pixel interpolation and depth (``Program``)


def vertex(fn: Callable) -> Callable:
    """Mark ``fn(attributes, uniforms) -> (position_clip, varyings)`` as a vertex shader.

    ``varyings`` is ``pr.varyings(name=value, ...)`` (or, the older style, a tuple). After
    ``(attributes, uniforms)`` it may take ``gl_VertexID``, the index of the vertex.

    The function is returned unchanged (it stays callable from Python, for testing); the mark only
    documents intent and lets ``Program`` check that the stages are not swapped.

    >>> @vertex
    ... def vs(a, u):
    ...     return (a.position[0], a.position[1], 0.0, 1.0), (a.color,)
    """
    fn.__pyraster_stage__ = "vertex"
    return fn


def fragment(fn: Optional[Callable] = None, *, outputs: Sequence[str] = ("color",)) -> Callable:
    """Mark ``fn(varyings, uniforms[, frag_coord[, derivatives]]) -> (r, g, b, a)`` as a fragment
    shader.

    With ``outputs`` naming several outputs (GLSL's ``layout(location = N) out``), ``fn`` returns a
    tuple of that many values in that order, each written to the framebuffer attachment of that
    name (``"color"`` is the colour attachment); each value is a number or a tuple of numbers
    matching its attachment's format (ints for ``r32i``). The name of a built-in output (see
    ``draw``) may be used, and the shader's value then replaces the built-in.

    Returning ``None`` discards the fragment. After ``(varyings, uniforms)`` a fragment shader
    may take GLSL's built-in inputs by name, in any order, each generated only when taken:
    ``gl_FragCoord`` (a vec4: x + 0.5, y + 0.5 with y counted from the top row, window depth,
    1/w), ``gl_FrontFacing`` (a bool, for two-sided lighting), ``gl_PrimitiveID`` (the input
    triangle's index), ``gl_BaryCoord`` and ``gl_BaryCoordNoPersp`` (vec3s: the barycentrics of the
    input triangle's vertices, perspective-correct and screen-linear, as
    GL_EXT_fragment_shader_barycentric's), ``dBaryCoord`` and ``dBaryCoordNoPersp`` (their exact
    derivatives, as ``dv``; see docs/shading-language.md) and ``dv``, the derivatives: ``dv.dx``
    and ``dv.dy`` shaped like the varyings (``dv.dx.uv``), their exact screen-space rates of
    change per pixel (GLSL's
    ``dFdx``/``dFdy``, e.g. for a texture's level of detail). A third and fourth parameter of
    other names keep their older meaning: gl_FragCoord, then the derivatives (``dv[0]`` is
    ``dv.dx``).

    >>> @fragment
    ... def fs(v, u):
    ...     return (v[0][0], v[0][1], v[0][2], 1.0)
    >>> @fragment(outputs=("color", "normal_smooth"))
    ... def fs2(v, u):
    ...     return (v[0][0], v[0][1], v[0][2], 1.0), v[1]   # colour, then an rgb32f attachment
    """
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        outputs = tuple(outputs)
    except TypeError:
        raise TypeError(f"outputs must be a sequence of names, got {type(outputs).__name__}") from None
    if not outputs or len(set(outputs)) != len(outputs):
        raise ValueError(f"outputs must be distinct names, at least one; got {outputs!r}")
    for name in outputs:
        if not isinstance(name, str) or not name.isidentifier() or name in ("depth", "knn"):
            raise ValueError(f"fragment output name {name!r} must be an identifier other than 'depth' "
                             "and 'knn'")
    if fn is None:
        return lambda f: fragment(f, outputs=outputs)
    fn.__pyraster_stage__ = "fragment"
    analysis.pyfunc(fn).__pyraster_outputs__ = outputs
    return fn


def as_uniforms(uniforms: Mapping[str, Any]) -> tuple:
    """The uniforms as the shaders see them, for calling a shader from Python to debug it:
    ``fs(v, pr.as_uniforms(u))``. A named tuple: (4, 4), (3, 3), (2, 2) arrays as mat4, mat3,
    mat2; 2 to 4 numbers as vectors; dataclass or NamedTuple instances as structs.

    >>> import numpy as np
    >>> u = as_uniforms({"mvp": np.eye(4), "color": (1.0, 0.5, 0.0)})
    >>> u.color.bgr
    vec3(0.0, 0.5, 1.0)
    """
    cls = collections.namedtuple("uniforms", sorted(uniforms))
    return cls(**{k: as_uniform(k, v, inputs.as_uniform) for k, v in uniforms.items()})


def as_attributes(attributes: Mapping[str, Any], i: int = 0, instance: int = 0) -> tuple:
    """Vertex ``i``'s attributes as the vertex shader sees them, for calling it from Python:
    ``vs(pr.as_attributes(attrs, 5), pr.as_uniforms(u))``; rows of (n, 2..4) arrays as vectors.
    A per-instance attribute (``pr.per_instance``) gives the row of instance ``instance``.

    >>> import numpy as np
    >>> as_attributes({"position": np.zeros((3, 3))}, 1).position
    vec3(0.0, 0.0, 0.0)
    """
    out = {}
    for k, v in attributes.items():
        per = isinstance(v, inputs.PerInstance)
        a = inputs.as_attribute(k, v.array if per else v)
        row = a[instance // v.divisor] if per else a[i]
        out[k] = float(row) if a.ndim == 1 else (VECTORS[len(row)](*row) if len(row) in VECTORS
                                                  else tuple(float(x) for x in row))
    return collections.namedtuple("attributes", sorted(out))(**out)


class Program:
    """A vertex and a fragment shader, compiled on first draw for each input layout and state.

    Parameters
    ----------
    vertex_shader, fragment_shader : callable
        Plain Python functions (see ``vertex`` and ``fragment``) or Numba dispatchers.
    interpolation : {"perspective", "affine"}
        How varyings are interpolated: perspective-correct (as OpenGL's ``smooth``) or linearly
        in screen space (``noperspective``), for comparison.
    precision : {"float32", "float64"}
        The arithmetic of interpolation and depth per pixel. "float32" (the default) rounds the
        per-triangle setup once and interpolates the screen barycentrics, depth, 1/w and the
        varyings in float32, as GPUs and llvmpipe do (colour within 1/255 of the float64 image
        and of llvmpipe, depth within 2 float32 ulps of float64's), and converts colour and unorm
        depth to the buffers' formats in float32: unlit fill, overdraw and large triangles
        1.3-1.8x faster than in float64, the other bench rows within a few percent to 9%
        (README, "Precision"). "float64" keeps the exactness the accuracy studies measure
        (perspective error 2e-8 at grazing angles), also for huge coordinate ranges and scenes
        far from the origin. Coverage is exact integer arithmetic in both, and a shader's own
        arithmetic is float64 in both (``pr``'s vectors, Python floats and uniforms).

    Examples
    --------
    >>> from pyraster.shaders import unlit
    >>> Program(unlit.vs, unlit.fs)
    Program(vs, fs, interpolation='perspective', precision='float32')
    >>> Program(unlit.vs, unlit.fs, precision="float64").precision
    'float64'
    """

    def __init__(self, vertex_shader: Callable, fragment_shader: Callable,
                 interpolation: str = "perspective", precision: str = "float32") -> None:
        for fn, want in ((vertex_shader, "vertex"), (fragment_shader, "fragment")):
            if not callable(fn):
                raise TypeError(f"{want} shader must be a function, got {type(fn).__name__}")
            got = getattr(analysis.pyfunc(fn), "__pyraster_stage__", want)
            if got != want:
                raise ShaderError(f"{fn.__name__!r} is marked as a {got} shader but was given as the "
                                  f"{want} shader")
        if interpolation not in ("perspective", "affine"):
            raise ValueError(f"interpolation must be 'perspective' or 'affine', got {interpolation!r}")
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        self.vertex_shader = vertex_shader
        self.fragment_shader = fragment_shader
        self.interpolation = interpolation
        self.precision = precision
        # the fragment shader's outputs, in the order it returns them (see ``fragment``)
        self.outputs: tuple[str, ...] = getattr(analysis.pyfunc(fragment_shader), "__pyraster_outputs__",
                                                ("color",))
        vdef = analysis.function_ast(vertex_shader)
        fdef = analysis.function_ast(fragment_shader)
        vp = analysis.params(vdef)
        fp = analysis.params(fdef)
        if len(vp) < 2:
            raise ShaderError(f"vertex shader {vdef.name!r} ({analysis.where(vertex_shader)}) must "
                              f"take (attributes, uniforms[, gl_VertexID]); it takes {tuple(vp)}")
        if len(fp) < 2:
            raise ShaderError(f"fragment shader {fdef.name!r} ({analysis.where(fragment_shader)}) must "
                              f"take (varyings, uniforms[, frag_coord[, derivatives]]); it takes {tuple(fp)}")
        # The built-in inputs each takes (``analysis.FS_INPUTS``, ``VS_INPUTS``), in order.
        self.vertex_inputs = analysis.shader_inputs(vdef, "vs", analysis.where(vertex_shader))
        self.fragment_inputs = analysis.shader_inputs(fdef, "fs", analysis.where(fragment_shader))
        # What the shaders read, from their source: ``a.NAME`` attributes and ``u.NAME`` uniforms,
        # and whether they also use ``a`` or ``u`` whole (then every one given is passed).
        self.attributes_read, self.reads_all_attributes = analysis.attribute_uses(vdef, vp[0])
        vu, vu_all = analysis.attribute_uses(vdef, vp[1])
        fu, fu_all = analysis.attribute_uses(fdef, fp[1])
        self.uniforms_read = vu | fu
        self.reads_all_uniforms = vu_all or fu_all

    def with_precision(self, precision: str) -> "Program":
        """This program's twin in ``precision`` ("float32" or "float64"): the same shaders and
        interpolation (compiled for it on its first draw; ``self`` when it already is).

        >>> from pyraster.shaders import unlit
        >>> unlit.program.with_precision("float64")
        Program(vs, fs, interpolation='perspective', precision='float64')
        """
        if precision == self.precision:
            return self
        return Program(self.vertex_shader, self.fragment_shader, self.interpolation, precision=precision)

    def __repr__(self) -> str:
        return (f"Program({self.vertex_shader.__name__}, {self.fragment_shader.__name__}, "
                f"interpolation={self.interpolation!r}, precision={self.precision!r})")

