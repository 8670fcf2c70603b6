"""Runtime-indexed tuples (arrays of struct uniforms, ``v[i]``) compiled as a range check and a
chain of selects (``vectors._getitem_select``): the same values and the same IndexError as Python's
and as Numba's own lowering, for every index, signed and unsigned, short and long tuples."""
import operator
from collections import namedtuple

import numpy as np
import pytest
from numba import njit
from numba.core.registry import cpu_target

import pyraster as pr  # noqa: F401 - installs the lowering

Light = namedtuple("Light", ["position", "color"])
LIGHTS = tuple(Light(pr.vec4(float(i), 1.0, 2.0, 0.0), pr.vec3(0.5 * i, 0.25, 1.0)) for i in range(4))


@njit
def _get(t, i):
    return t[i]


@njit
def _sum_colors(lights, n):
    c = pr.vec3(0.0)
    for i in range(n):
        c = c + lights[i].color * lights[i].position.x
    return c


def test_the_select_lowering_is_in_place():
    _get((1.0, 2.0), 0)
    versions = cpu_target.target_context._defns[operator.getitem].versions
    assert sum(getattr(v, "pyraster_select_getitem", False) for _, v in versions) == 4


@pytest.mark.parametrize("t", [LIGHTS, pr.vec3(1.0, 2.0, 3.0), (7.0,), tuple(float(k) for k in range(12))],
                         ids=["structs", "vec3", "one", "twelve"])
def test_every_index_as_python(t):
    n = len(t)
    for i in range(-n, n):
        assert _get(t, i) == t[i]
        if i >= 0:
            assert _get(t, np.uint64(i)) == t[i]
    for i in (n, n + 5, -n - 1):
        with pytest.raises(IndexError, match="tuple index out of range"):
            _get(t, i)
    with pytest.raises(IndexError):
        _get(t, np.uint64(n))


def test_a_loop_over_an_array_of_structs():
    want = sum((np.array(li.color) * li.position.x for li in LIGHTS), np.zeros(3))
    np.testing.assert_array_equal(_sum_colors(LIGHTS, 4), want)
    with pytest.raises(IndexError):
        _sum_colors(LIGHTS, 5)  # a loop bound past the array: an error, not a stray read
