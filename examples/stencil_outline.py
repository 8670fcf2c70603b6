"""An outline around a selected mesh, with the stencil buffer (issue 16).

The classic two passes: draw the selected mesh, writing 1 into the stencil buffer wherever it
is drawn; then draw it again a little larger in a flat colour, only where the stencil is not 1.
What is left of the second pass is a ring around the mesh's silhouette, however the mesh is
shaped and whatever is in front of or behind it.

    python examples/stencil_outline.py outline.png
"""
from __future__ import annotations

import sys

import numpy as np

import pyraster as pr
from pyraster import scene


@pr.vertex
def lit_vs(a, u):
    p = pr.vec4(a.position * u.scale, 1.0)
    return u.mvp @ p, pr.varyings(n=u.normal_matrix @ a.position)


@pr.fragment
def lit_fs(v, u):
    light = pr.normalize(pr.vec3(0.4, 0.7, 0.6))
    k = 0.15 + 0.85 * max(pr.dot(pr.normalize(v.n), light), 0.0)
    return pr.vec4(u.color * k, 1.0)


@pr.fragment
def flat_fs(v, u):
    return pr.vec4(u.color, 1.0)


LIT = pr.Program(lit_vs, lit_fs)
FLAT = pr.Program(lit_vs, flat_fs)
MARK = pr.Stencil("always", ref=1, dppass="replace")  # 1 wherever the mesh is drawn
OUTSIDE = pr.Stencil("notequal", ref=1)  # only where it is not


def render(size: int = 256) -> tuple[pr.Framebuffer, np.ndarray]:
    """The outlined mesh (a sphere beside an unselected one); returns the framebuffer and the
    selected mesh's own pixels (where the stencil is 1)."""
    v, f = scene.icosphere(3)
    proj = scene.perspective(40.0, 1.0, 0.5, 20.0)
    view = scene.look_at((0.0, 0.8, 6.5), (0.0, 0.0, 0.0))
    fb = pr.Framebuffer(size, size, stencil=True).clear((0.08, 0.08, 0.1, 1.0), stencil=0)
    for x, color, selected in ((-0.9, (0.3, 0.6, 0.9), False), (0.8, (0.8, 0.8, 0.75), True)):
        model = np.eye(4)
        model[0, 3] = x
        mv = view @ model
        u = {"mvp": proj @ mv, "normal_matrix": scene.normal_matrix(mv), "scale": 1.0, "color": color}
        pr.draw(fb, LIT, {"position": v}, f, u, cull="back", stencil=MARK if selected else None)
    # the selected mesh again, 6% larger, orange, without depth test: only outside its mark
    model = np.eye(4)
    model[0, 3] = 0.8
    mv = view @ model
    u = {"mvp": proj @ mv, "normal_matrix": scene.normal_matrix(mv), "scale": 1.06, "color": (1.0, 0.55, 0.1)}
    pr.draw(fb, FLAT, {"position": v}, f, u, cull="back", depth_func=None, stencil=OUTSIDE)
    return fb, fb.stencil == 1


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "outline.png"
    fb, _ = render()
    fb.save(out)
    print(f"wrote {out}")
