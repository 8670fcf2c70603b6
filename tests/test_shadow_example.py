"""The shadow-mapping example (``pyraster.shaders.shadow``: a directional and a spot light, two
passes) against exact ray-cast shadows of the spheres and the box (``pyraster.truth``), and the
``shadows`` study's acne and peter-panning trends.

Compiled kernels: the depth pass (unlit, colour writes off) and the lit pass.
"""
from __future__ import annotations

import csv

import numpy as np
import pytest

from pyraster import truth
from pyraster.shaders import shadow
from pyraster.study import shadows as shadow_study


@pytest.fixture(scope="module")
def exact():
    return shadow.truth_visibility()


def test_shadow_maps_agree_with_ray_cast_shadows_at_2048(exact):
    vis, hit = exact
    fb, maps = shadow.render(map_size=2048)
    assert maps[0].depth.shape == (2048, 2048)
    a = shadow.agreement(fb, vis, hit)
    for light in ("directional", "spot"):
        assert a[light]["agree"] >= 0.99, (light, a[light])
    # the scene really has shadows of both lights, and the maps find them: of the pixels in
    # shadow (or turned away), nearly all are shadowed by the map, not only the lit majority
    both = hit & (fb.depth < 1.0)
    for k in range(2):
        dark = both & ~vis[..., k]
        assert dark.sum() > 1000, (k, dark.sum())
        assert (fb["shadow"][..., k][dark] < 0.5).mean() >= 0.99, k
    # the shadow maps are sampled in place: the lit pass read the maps' own depth arrays
    rt = maps[0].texture("depth", compare="lequal")
    assert np.shares_memory(rt.uniform[0], maps[0].depth)


def test_pcf_softens_edges(exact):
    vis, hit = exact
    hard, maps = shadow.render(map_size=512)
    soft, _ = shadow.render(map_size=512, pcf=2, maps=maps)
    h, s = hard["shadow"][..., 0], soft["shadow"][..., 0]
    assert set(np.unique(h)) <= {0.0, 1.0}
    partial = (s > 0.02) & (s < 0.98)
    assert partial.sum() > 100  # a penumbra band
    assert shadow.agreement(soft, vis, hit)["directional"]["agree"] >= 0.98


def test_occluded_rays():
    shapes = [truth.Sphere((0.0, 0.0, 0.0), 1.0), truth.Rectangle((0.0, 0.0, 5.0), (1.0, 0, 0), (0, 1.0, 0))]
    o = np.array([[0.0, 0.0, -3.0], [0.0, 2.0, -3.0], [0.0, 0.0, 3.0], [0.0, 0.0, 3.0]])
    d = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    assert truth.occluded(shapes, o, d).tolist() == [True, False, True, True]
    assert truth.occluded(shapes, o, d, max_distance=1.5).tolist() == [False, False, False, False]


def test_shadows_study(tmp_path):
    res = shadow_study.run(tmp_path, quick=True)
    assert (tmp_path / "shadows.png").is_file()
    with open(tmp_path / "shadows.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(res.rows) == 12
    err = {(r["light"], int(r["map"]), float(r["bias_scale"])): r for r in rows}
    for light in ("directional", "spot"):
        for size in (128, 256):
            none, good, big = (err[(light, size, s)] for s in (0.0, 1.0, 30.0))
            assert float(none["acne"]) > 0.1  # no bias: surfaces shadow themselves
            assert float(good["error"]) < 0.01
            assert float(big["peter_panning"]) > float(good["peter_panning"])
