"""Full-screen passes: a fragment shader run once on every pixel of a framebuffer.

Stage: orchestration, on top of ``draw`` (``pipeline.py``). ``fullscreen`` draws one triangle
that covers the whole viewport, (-1, -1), (3, -1), (-1, 3) in clip coordinates: its two short
edges lie on the framebuffer's left and bottom borders, its long edge outside, so every pixel
centre (and every MSAA sample) is inside it exactly once and no diagonal seam runs through the
image (two triangles would share an edge, decided by the top-left rule). This is how
post-processing passes are drawn on GPUs: tone mapping, blurs, edge detection, SSAO, the lighting
pass of deferred shading, each reading the previous pass's attachments as render textures
(``Framebuffer.texture``).
"""
from __future__ import annotations

from typing import Any, Callable, Mapping, Optional

import numpy as np

from .frontend import glsl  # (named glsl, not pr: a user shader's "pr" may mean pyraster)
from .frontend.program import Program, vertex
from .pipeline import DrawStats, draw

__all__ = ["fullscreen", "FULLSCREEN_POSITIONS"]

# clip-space x, y of the covering triangle (z = 0, w = 1)
FULLSCREEN_POSITIONS = np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]])


@vertex
def fullscreen_vs(a, u):
    p = a.position  # in clip coordinates, w = 1
    uv = glsl.vec2(0.5 * (p[0] + 1.0), 0.5 * (p[1] + 1.0))  # 0..1 across the viewport, t = 0 at the bottom
    return glsl.vec4(p[0], p[1], 0.0, 1.0), glsl.varyings(uv=uv)


_programs: dict = {}


def fullscreen(framebuffer, fragment_shader: Callable, uniforms: Optional[Mapping[str, Any]] = None,
               **draw_args: Any) -> DrawStats:
    """Run ``fragment_shader`` once on every pixel of ``framebuffer`` (GL's full-screen triangle).

    Parameters
    ----------
    framebuffer : Framebuffer
    fragment_shader : function
        A ``@pr.fragment`` shader; ``v.uv`` is the pixel centre's position in [0, 1]^2 across the
        viewport (t = 0 at the bottom row, as texture coordinates: sampling a render texture of
        the same size at ``v.uv`` reads the texel under the pixel), and it may take
        ``gl_FragCoord`` and the other built-in inputs.
    uniforms : mapping, optional
        Its uniforms, render textures among them.
    **draw_args
        Passed to ``draw`` (``blend``, ``outputs``, ``viewport``, ``scissor``, ``color_mask``,
        ...); the depth test is off unless ``depth_func`` is given (the triangle is at depth 0.5).

    Returns
    -------
    DrawStats

    Examples
    --------
    >>> import pyraster as pr
    >>> from pyraster.shaders import unlit
    >>> fb = pr.Framebuffer(5, 3, color="rgba32f")
    >>> st = fullscreen(fb, unlit.fs_uniform_color, {"color": (1.0, 0.5, 0.0, 1.0)})
    >>> st.fragments
    15
    """
    program = _programs.get(fragment_shader)
    if program is None:
        program = _programs[fragment_shader] = Program(fullscreen_vs, fragment_shader)
    draw_args.setdefault("depth_func", None)
    return draw(framebuffer, program, {"position": FULLSCREEN_POSITIONS}, np.array([[0, 1, 2]]),
                uniforms, **draw_args)
