"""A module global named like an attribute or a uniform a shader reads is not taken for a global
the shader uses (``a.uv`` and ``u.tex`` are attributes; only bare names are globals)."""
import numpy as np

import pyraster as pr

uv = np.zeros(3)  # would be refused as an array global if ``a.uv`` were mistaken for it
tex = np.zeros((3, 3))
GAIN = 0.5  # a real global constant: copied into the compiled program


@pr.vertex
def vs(a, u):
    return (a.position[0], a.position[1], 0.0, 1.0), (a.uv,)


@pr.fragment
def fs(v, u):
    return (v[0][0] * u.tex * GAIN * 2.0, 0.0, 0.0, 1.0)


def test_attribute_and_uniform_names_do_not_clash_with_globals():
    fb = pr.Framebuffer(4, 4)
    stats = pr.draw(fb, pr.Program(vs, fs), {"position": np.array([[-1.0, -1.0], [3, -1], [-1, 3]]),
                                             "uv": np.ones((3, 2))}, None, {"tex": 0.5})
    assert stats.fragments == 16
    assert (fb.color[..., 0] == 128).all()
