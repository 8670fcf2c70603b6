"""glTF files through the physically based set, as ``pyraster render FILE.glb`` and ``view.Renderer``
show them by default: a base colour factor's colour, MASK and BLEND, and a tangent-space normal map.

The files are built here with trimesh (``test_gltf``'s helpers). The expected colours come from
``pbr.brdf`` run as plain Python (``test_pbr`` checks it against a float64 appendix B), encoded to
sRGB as the framebuffer does.
"""
from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
from test_gltf import FRONT, H, W, glb, gradient_texture, panel_columns, quad  # noqa: E402
from trimesh.visual.material import PBRMaterial  # noqa: E402

import pyraster as pr  # noqa: E402
from pyraster import colorspace, lighting, view  # noqa: E402
from pyraster.shaders import pbr  # noqa: E402
from pyraster.tools import cli  # noqa: E402

AMBIENT = 0.03  # pbr.factors_of's default ambient, which the viewer uses


def byte_colour(*rgb: int) -> tuple:
    """A factor trimesh keeps exactly: it stores colour factors as bytes."""
    return tuple(c / 255.0 for c in rgb)


def expected_srgb(n, l, base, metallic=0.0, roughness=1.0, light=1.0, v=(0.0, 0.0, 1.0)):
    """The sRGB bytes of pbr.shade for one directional light of colour ``light`` (numpy side)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    l = np.asarray(l, float) / np.linalg.norm(l)
    f = pbr.brdf(pr.vec3(*n), pr.vec3(*l), pr.vec3(*v), pr.vec3(*base), metallic, roughness)
    c = AMBIENT * np.asarray(base) + np.pi * np.array([f.x, f.y, f.z]) * light * max(n @ l, 0.0)
    return colorspace.linear_to_srgb(np.clip(c, 0.0, 1.0)) * 255.0


def centre(img: np.ndarray, r: int = 3) -> np.ndarray:
    h, w = img.shape[:2]
    return img[h // 2 - r:h // 2 + r, w // 2 - r:w // 2 + r, :3].reshape(-1, 3).astype(np.float64)


def test_cli_renders_a_glb_with_pbr_by_default(tmp_path):
    """``pyraster render FILE.glb``: no ``--shader`` gives pbr into an sRGB framebuffer; the face-on
    quad of a base colour factor (and no texture) shows that colour, lit as the BRDF says."""
    base = byte_colour(204, 77, 26)
    path = glb(tmp_path, "factor", {"q": quad(-1.0, 1.0, -1.0, 1.0, 0.0, PBRMaterial(
        baseColorFactor=list(base) + [1.0], metallicFactor=0.0, roughnessFactor=1.0), uv=False)})
    out = tmp_path / "out.png"
    args = ["render", path, "-o", str(out), "--size", "40x30", "--samples", "1", "--eye", "0,0,6",
            "--target", "0,0,0", "--fov", "20", "--light", "0,0,1", "-q"]
    assert cli.main(args) == 0
    from PIL import Image

    got = np.asarray(Image.open(out).convert("RGBA"))
    want = expected_srgb((0, 0, 1), (0, 0, 1), base)
    assert np.abs(centre(got) - want).max() <= 1.0, (centre(got)[0], want)
    # the same file through the classic set is another image: the default really is pbr
    assert cli.main(args[:-1] + ["--shader", "phong", "-o", str(tmp_path / "phong.png"), "-q"]) == 0
    phong = np.asarray(Image.open(tmp_path / "phong.png").convert("RGBA"))
    assert np.abs(centre(phong) - want).max() > 8.0


def test_renderer_on_a_glb_path_defaults_to_pbr(tmp_path):
    base = byte_colour(51, 153, 230)
    path = glb(tmp_path, "factor", {"q": quad(-1.0, 1.0, -1.0, 1.0, 0.0, PBRMaterial(
        baseColorFactor=list(base) + [1.0], metallicFactor=0.0, roughnessFactor=1.0), uv=False)})
    r = view.Renderer(path, lights=[lighting.directional((0.0, 0.0, 1.0))])
    assert r.shader == "pbr" and view.default_shader(path) == "pbr"
    assert view.default_shader("a.obj") == "phong" and view.Renderer().shader == "phong"
    fb = r.render(view.Camera(eye=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), fov=20.0), (40, 30))
    assert fb.srgb
    assert np.abs(centre(fb.image()) - expected_srgb((0, 0, 1), (0, 0, 1), base)).max() <= 1.0


PANELS = [("OPAQUE", None), ("MASK", 0.5), ("BLEND", None)]


def panels(tmp_path, name: str, modes, with_panels: bool = True) -> str:
    """A blue backdrop (factor only) behind textured panels 1..3 of test_gltf's layout, red with an
    alpha that rises from 0 to 1 across each."""
    geometry = {"back": quad(-5.2, 5.2, -1.4, 1.4, -1.0, PBRMaterial(
        baseColorFactor=[0.1, 0.2, 1.0, 1.0], metallicFactor=0.0), uv=False)}
    for k, (mode, cutoff) in enumerate(modes if with_panels else []):
        x0 = -5.0 + 2.0 * (k + 1)
        mat = PBRMaterial(baseColorTexture=gradient_texture(), alphaMode=mode, alphaCutoff=cutoff,
                          metallicFactor=0.0, roughnessFactor=1.0)
        geometry[f"panel{k}"] = quad(x0, x0 + 1.6, -1.0, 1.0, 0.0, mat)
    return glb(tmp_path, name, geometry)


def render_pbr(path: str) -> np.ndarray:
    """Linear RGB of the default (pbr) render: the sRGB bytes decoded."""
    fb = view.Renderer(path, lights=[lighting.directional((0.0, 0.0, 1.0))]).render(FRONT, (W, H))
    assert fb.srgb
    return colorspace.srgb_to_linear(fb.image()[..., :3].astype(np.float64) / 255.0)


@pytest.fixture(scope="module")
def pbr_panels(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pbr_panels")
    return (render_pbr(panels(tmp, "modes", PANELS)),
            render_pbr(panels(tmp, "opaque", [("OPAQUE", None)] * 3)),
            render_pbr(panels(tmp, "back", PANELS, with_panels=False)))


def test_pbr_opaque_mask_and_blend_panels(pbr_panels):
    got, opaque, back = pbr_panels
    rows = slice(H // 2 - 6, H // 2 + 6)
    cols, u = panel_columns(1)
    np.testing.assert_array_equal(got[rows, cols], opaque[rows, cols])  # OPAQUE ignores the alpha
    assert not np.allclose(opaque[rows, cols], back[rows, cols], atol=0.05)
    cols, u = panel_columns(2)  # MASK 0.5: the backdrop below the cutoff, the panel above it
    below, above = cols[u < 0.44], cols[u > 0.56]
    assert len(below) > 5 and len(above) > 5
    np.testing.assert_array_equal(got[rows, below], back[rows, below])
    np.testing.assert_array_equal(got[rows, above], opaque[rows, above])
    cols, u = panel_columns(3)  # BLEND: composited in linear (the sRGB framebuffer blends decoded)
    want = u[None, :, None] * opaque[rows, cols] + (1.0 - u[None, :, None]) * back[rows, cols]
    assert np.abs(got[rows, cols] - want).max() < 0.03
    assert np.abs(got[rows, cols] - opaque[rows, cols]).max() > 0.2  # not drawn opaque


def normal_map_image(tilt: np.ndarray):
    """An 8x8 tangent-space normal map of one texel: ``tilt`` (unit, +z out of the surface) as glTF
    stores it, ``(n + 1) / 2`` in bytes."""
    from PIL import Image

    texel = np.round((tilt + 1.0) / 2.0 * 255.0).astype(np.uint8)
    return Image.fromarray(np.tile(texel, (8, 8, 1)), "RGB"), texel


@pytest.mark.parametrize("tilt", [(0.5, 0.0, 0.8660254), (0.0, -0.6, 0.8)])
def test_normal_mapped_quad_through_the_loader(tmp_path, tilt):
    """A quad facing the camera (u along +x, v along +y) with a uniform normal map: the shading
    normal is the texel's direction in the tangent frame (t = +x, b = +y), so the light from
    the upper right sees the tilted normal and not the geometric one."""
    image, texel = normal_map_image(np.array(tilt))
    base = byte_colour(178, 178, 178)
    mat = PBRMaterial(baseColorFactor=list(base) + [1.0], metallicFactor=0.0, roughnessFactor=1.0,
                      normalTexture=image)
    path = glb(tmp_path, "normal_mapped", {"q": quad(-1.0, 1.0, -1.0, 1.0, 0.0, mat)})
    l = (0.6, 0.5, 0.62)
    fb = view.Renderer(path, lights=[lighting.directional(l)]).render(
        view.Camera(eye=(0.0, 0.0, 30.0), target=(0.0, 0.0, 0.0), fov=4.0), (32, 32))
    n = texel / 255.0 * 2.0 - 1.0  # the 8-bit texel, decoded as the shader does
    got = centre(fb.image(), 8)
    want = expected_srgb(n, l, base)
    assert np.abs(got - want).max() <= 1.5, (got[0], want)
    flat = expected_srgb((0, 0, 1), l, base)
    assert np.abs(want - flat).max() > 15.0  # the map matters: the flat normal is far off


def test_the_gallery_gltf_model(tmp_path):
    """The gallery's textured glTF model: its three textures load into the material, the viewer
    picks pbr for it, and the image shows the base-colour texture's gold and blue tiles."""
    from pyraster.tools import gallery

    path = gallery.write_textured_gltf(tmp_path / "tiles.glb")
    r = view.Renderer(str(path))
    (part,) = r.parts
    mat = part.mesh.material
    assert r.shader == "pbr" and part.gltf_material and "uv" in part.mesh.attributes
    assert all(t is not None for t in (mat.base_color_texture, mat.metallic_roughness_texture,
                                       mat.normal_texture))
    img = r.render(view.Camera(azimuth=30.0, elevation=20.0), (64, 48)).image()[..., :3].astype(int)
    r_, b_ = img[..., 0], img[..., 2]
    assert (r_ > b_ + 40).mean() > 0.05 and (b_ > r_ + 40).mean() > 0.05
