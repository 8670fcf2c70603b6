"""Deferred shading (``pyraster.shaders.deferred``): a G-buffer pass (albedo, eye-space normal,
depth) and a full-screen lighting pass of 32 point lights equal the forward Phong pass that
evaluates the same lighting per fragment, within 1/255.

Compiled kernels: the G-buffer and forward programs and the full-screen lighting pass.
"""
from __future__ import annotations

import numpy as np

from pyraster.shaders import deferred, shadow


def test_deferred_equals_forward():
    w, h = 160, 120
    view, proj = shadow.camera(w, h)
    objects = shadow.default_scene()
    gb = deferred.gbuffer(w, h, objects, view, proj)
    out = deferred.lighting(gb, view, proj, n_lights=32)
    fwd = deferred.forward(w, h, objects, view, proj, n_lights=32)
    drawn = gb.depth < 1.0
    assert 0.3 < drawn.mean() < 0.95
    diff = np.abs(out.color.astype(int) - fwd.color.astype(int)).max(axis=-1)
    assert diff.max() <= 1, (diff.max(), (diff > 1).sum())
    # the G-buffer holds what the lighting read: unit normals, the objects' colours
    n = gb["n_eye"][drawn]
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
    colours = {tuple(np.round(c.astype(float), 4).tolist()) for c in gb["albedo"][drawn][:, :3]}
    assert colours == {tuple(np.round(c, 4).tolist()) for _, _, c, _ in objects}
    # many lights: fewer lights give a different (darker) image
    few = deferred.lighting(gb, view, proj, n_lights=4)
    assert few.color[drawn].mean() < out.color[drawn].mean() - 5
