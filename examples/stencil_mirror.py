"""A mirror masked by the stencil buffer (issue 16).

Three passes, as in GL: draw the mirror's quad, writing 1 into the stencil buffer where it
covers (depth writes off); draw the scene reflected in the mirror's plane, tinted, only where
the stencil is 1 (the reflection flips the winding, so front faces are clockwise there); then
draw the scene itself. The reflection never leaks past the mirror's edges, whatever the camera.

    python examples/stencil_mirror.py mirror.png
"""
from __future__ import annotations

import sys

import numpy as np

import pyraster as pr
from pyraster import scene


@pr.vertex
def lit_vs(a, u):
    p = u.model @ pr.vec4(a.position, 1.0)
    return u.view_proj @ p, pr.varyings(n=pr.mat3(u.model) @ a.position)


@pr.fragment
def lit_fs(v, u):
    light = pr.normalize(pr.vec3(0.3, 0.8, 0.5))
    k = 0.2 + 0.8 * max(pr.dot(pr.normalize(v.n), light), 0.0)
    return pr.vec4(u.color * k, 1.0)


PROG = pr.Program(lit_vs, lit_fs)
MIRROR = np.array([[-1.6, 0.0, -1.6], [1.6, 0.0, -1.6], [1.6, 0.0, 1.6], [-1.6, 0.0, 1.6]])
MIRROR_FACES = np.array([[0, 2, 1], [0, 3, 2]])  # counter-clockwise seen from above


def render(size: int = 256) -> tuple[pr.Framebuffer, np.ndarray]:
    """A sphere above a square floor mirror; returns the framebuffer and the mirror's pixels
    (where the stencil is 1)."""
    v, f = scene.icosphere(3)
    view_proj = scene.perspective(45.0, 1.0, 0.5, 20.0) @ scene.look_at((0.0, 2.2, 4.2), (0.0, 0.3, 0.0))
    lift = np.diag([0.7, 0.7, 0.7, 1.0])
    lift[1, 3] = 1.0  # the sphere floats 1 above the mirror
    fb = pr.Framebuffer(size, size, stencil=True).clear((0.1, 0.1, 0.1, 1.0), stencil=0)
    # 1. the mirror's glass, marking its shape in the stencil buffer (no depth: the reflection
    # lies behind it)
    pr.draw(fb, PROG, {"position": MIRROR}, MIRROR_FACES,
            {"model": np.eye(4), "view_proj": view_proj, "color": (0.25, 0.25, 0.27)},
            depth_write=False, stencil=pr.Stencil("always", ref=1, dppass="replace"))
    # 2. the reflected sphere (y -> -y), blue-tinted, only inside the mirror
    reflect = np.diag([1.0, -1.0, 1.0, 1.0]) @ lift
    u = {"model": reflect, "view_proj": view_proj, "color": (0.35, 0.5, 1.0)}
    pr.draw(fb, PROG, {"position": v}, f, u, cull="back", front_face="cw", stencil=pr.Stencil("equal", ref=1))
    # 3. the sphere itself, everywhere
    pr.draw(fb, PROG, {"position": v}, f, {"model": lift, "view_proj": view_proj, "color": (1.0, 0.55, 0.35)},
            cull="back")
    return fb, fb.stencil == 1


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "mirror.png"
    fb, _ = render()
    fb.save(out)
    print(f"wrote {out}")
