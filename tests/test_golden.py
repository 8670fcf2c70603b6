"""Golden images of the built-in shading sets, through the image-regression fixture we ship
(pyraster.testing). Regenerate after an intended change, and review the PNGs by eye:

    python -m pytest tests/test_golden.py --pyraster-regen-goldens

The tolerance (2 of 255 per channel, 0.2% of the pixels) absorbs the last-bit differences of C
maths functions between CPUs (see the README's reproducible profile); coverage is exact. The
images are drawn into float framebuffers (and rounded to 8 bits for the PNG), the format
test_shading.py and test_textures.py draw these programs with, so no program compiles twice."""
import numpy as np
import pytest

import pyraster as pr
from pyraster import scene, view

SIZE = (96, 72)


def _fb():
    return pr.Framebuffer(*SIZE, color="rgba32f")


@pytest.fixture(scope="module")
def torus():
    return scene.torus(1.0, 0.4, 24, 12)  # coarse: flat, Gouraud and Phong look different


@pytest.mark.parametrize("shader", view.SHADERS)
def test_shading_set_golden(shader, torus, image_regression):
    r = view.Renderer(torus, shader)
    fb = r.render(view.Camera(azimuth=10.0, elevation=35.0), framebuffer=_fb())
    # Not blank, whatever the golden says: a torus covering part of the frame.
    assert 1500 < sum(s.fragments for s in r.last_stats) < SIZE[0] * SIZE[1] * 0.8
    image_regression.check(fb, f"torus_{shader}", tolerance=2, max_fraction=0.002)


def test_goldens_differ_between_sets(torus):
    # A regenerated golden could hide a set that silently draws like another one.
    camera = view.Camera(azimuth=10.0, elevation=35.0)
    imgs = {s: view.Renderer(torus, s).render(camera, framebuffer=_fb()).image()
            for s in ("flat", "gouraud", "phong")}
    for a, b in (("flat", "gouraud"), ("gouraud", "phong")):
        assert np.abs(imgs[a].astype(int) - imgs[b].astype(int)).max() > 20, (a, b)
