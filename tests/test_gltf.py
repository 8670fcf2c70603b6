"""glTF files as viewers show them: materials, alpha modes, sidedness, cameras and lights.

The files are built here with trimesh (and, for what trimesh cannot write, by editing the glTF
JSON of its export), so nothing is read from outside the repository.
"""
from __future__ import annotations

import numpy as np
import pytest

trimesh = pytest.importorskip("trimesh")
from trimesh.visual import TextureVisuals  # noqa: E402
from trimesh.visual.material import PBRMaterial, SimpleMaterial  # noqa: E402

import pyraster as pr  # noqa: E402
from pyraster import lighting, materials, meshes, view  # noqa: E402

W, H = 200, 48


def quad(x0: float, x1: float, y0: float, y1: float, z: float, material=None, uv: bool = True):
    """A quad facing +z (CCW seen from +z), u along +x and v along +y."""
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)
    m = trimesh.Trimesh(v, np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    uvs = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) if uv else None
    m.visual = TextureVisuals(uv=uvs, material=material)
    return m


def glb(tmp_path, name: str, geometry: dict) -> str:
    s = trimesh.Scene()
    for node, g in geometry.items():
        s.add_geometry(g, node_name=node, geom_name=node)
    path = tmp_path / f"{name}.glb"
    path.write_bytes(s.export(file_type="glb"))
    return str(path)


def gradient_texture():
    """Red, with alpha rising linearly from 0 (left column) to 1 (right column)."""
    from PIL import Image

    a = np.zeros((8, 64, 4), np.uint8)
    a[..., 0] = 255
    a[..., 3] = np.round(np.linspace(0, 255, 64))[None, :]
    return Image.fromarray(a, "RGBA")


PANELS = [("OPAQUE", None), ("MASK", 0.25), ("MASK", None), ("MASK", 0.75), ("BLEND", None)]


def panel_scene(tmp_path, name: str, modes, with_panels: bool = True) -> str:
    geometry = {"back": quad(-5.2, 5.2, -1.4, 1.4, -1.0,
                             PBRMaterial(baseColorFactor=[0.1, 0.2, 1.0, 1.0], metallicFactor=0.0), uv=False)}
    if with_panels:
        for k, (mode, cutoff) in enumerate(modes):
            x0 = -5.0 + 2.0 * k
            mat = PBRMaterial(baseColorTexture=gradient_texture(), alphaMode=mode, alphaCutoff=cutoff,
                              metallicFactor=0.0)
            geometry[f"panel{k}"] = quad(x0, x0 + 1.6, -1.0, 1.0, 0.0, mat)
    return glb(tmp_path, name, geometry)


def render(path: str, camera: view.Camera, size=(W, H), **kw) -> np.ndarray:
    r = view.Renderer(path, "phong", lights=[view.lighting.directional((0.0, 0.0, 1.0))], **kw)
    return r.render(camera, size).image().astype(np.float64)


FRONT = view.Camera(eye=(0.0, 0.0, 14.0), target=(0.0, 0.0, 0.0), fov=10.0)


def panel_columns(k: int) -> np.ndarray:
    """The image columns inside panel k with their texture u, from the camera's projection."""
    view_m, proj = FRONT.matrices((0, 0, 0), 5.5, W / H)
    x0 = -5.0 + 2.0 * k
    cols, us = [], []
    for c in range(W):
        # the pixel centre's ray meets z = 0 at x = ndc_x * 14 / proj[0, 0]
        x = ((c + 0.5) / W * 2.0 - 1.0) * 14.0 / proj[0, 0]
        u = (x - x0) / 1.6
        if 0.05 < u < 0.95:
            cols.append(c)
            us.append(u)
    return np.array(cols), np.array(us)


@pytest.fixture(scope="module")
def panel_images(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("panels")
    got = render(panel_scene(tmp, "modes", PANELS), FRONT)
    opaque = render(panel_scene(tmp, "opaque", [("OPAQUE", None)] * 5), FRONT)
    back = render(panel_scene(tmp, "back", PANELS, with_panels=False), FRONT)
    return got, opaque, back


def test_base_color_factor_without_texture_is_the_colour(tmp_path):
    """A red and a blue quad with only baseColorFactor (the issue's light grey quads)."""
    path = glb(tmp_path, "rb", {
        "red": quad(-1.2, -0.1, -0.5, 0.5, 0.0, PBRMaterial(baseColorFactor=[1.0, 0.0, 0.0, 1.0]), uv=False),
        "blue": quad(0.1, 1.2, -0.5, 0.5, 0.0, PBRMaterial(baseColorFactor=[0.0, 0.0, 1.0, 1.0]), uv=False)})
    img = render(path, view.Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0)), size=(80, 40))
    left, right = img[20, 33], img[20, 47]
    # (the white specular highlight adds the same to every channel)
    assert left[0] - max(left[1], left[2]) > 120 and abs(left[1] - left[2]) <= 1, left
    assert right[2] - max(right[0], right[1]) > 120 and abs(right[0] - right[1]) <= 1, right


def test_material_fields_from_pbr_material():
    m = materials.from_trimesh(PBRMaterial(baseColorFactor=[0.5, 0.25, 1.0, 0.5], metallicFactor=0.2,
                                           roughnessFactor=0.7, alphaMode="MASK", alphaCutoff=0.3,
                                           doubleSided=True, emissiveFactor=[1.0, 0.5, 0.0]))
    assert m.alpha_mode == "MASK" and m.alpha_cutoff == pytest.approx(0.3) and m.double_sided
    assert m.metallic_factor == pytest.approx(0.2) and m.roughness_factor == pytest.approx(0.7)
    assert np.allclose(m.base_color_factor, (0.5, 0.25, 1.0, 0.5), atol=1 / 255)
    assert np.allclose(m.emissive_factor, (1.0, 0.5, 0.0), atol=1 / 255)
    d = materials.from_trimesh(None)
    assert (d.metallic_factor, d.roughness_factor, d.alpha_mode, d.alpha_cutoff, d.double_sided) == (
        1.0, 1.0, "OPAQUE", 0.5, False)
    s = materials.from_trimesh(SimpleMaterial(diffuse=[255, 128, 0, 255]))
    assert s.metallic_factor == 0.0
    assert np.allclose(materials.display_color(s)[:3], (1.0, 128 / 255, 0.0), atol=1e-9)
    with pytest.raises(ValueError, match="alpha_mode"):
        materials.Material(alpha_mode="opaque-ish")


def test_opaque_panel_ignores_alpha(panel_images):
    got, opaque, _ = panel_images
    cols, _ = panel_columns(0)
    assert np.array_equal(got[H // 2, cols], opaque[H // 2, cols])
    assert (got[H // 2, cols, 0] - got[H // 2, cols, 2] > 120).all()


@pytest.mark.parametrize("k,cutoff", [(1, 0.25), (2, 0.5), (3, 0.75)])
def test_mask_panel_discards_below_its_cutoff(panel_images, k, cutoff):
    got, opaque, back = panel_images
    cols, us = panel_columns(k)
    row = H // 2
    below, above = cols[us < cutoff - 0.06], cols[us > cutoff + 0.06]
    assert len(below) >= 3 and len(above) >= 3
    assert np.array_equal(got[row, below], back[row, below])  # discarded: the quad behind shows
    assert np.array_equal(got[row, above], opaque[row, above])  # kept: drawn opaque


def test_blend_panel_composites_over_what_is_behind(panel_images):
    got, opaque, back = panel_images
    cols, us = panel_columns(4)
    row = H // 2
    # "over": got = a * panel + (1 - a) * behind, with a the texture's alpha (= u)
    want = us[:, None] * opaque[row, cols, :3] + (1.0 - us[:, None]) * back[row, cols, :3]
    assert np.abs(got[row, cols, :3] - want).max() < 0.04 * 255
    assert not np.array_equal(got[row, cols], opaque[row, cols])


def test_blend_parts_are_drawn_back_to_front_without_depth_writes(tmp_path):
    """Two half-transparent panels, the nearer one first in the file: both show, the nearer on top."""
    def two(mode):
        red = PBRMaterial(baseColorFactor=[1.0, 0.0, 0.0, 0.5], alphaMode=mode, metallicFactor=0.0)
        green = PBRMaterial(baseColorFactor=[0.0, 1.0, 0.0, 0.5], alphaMode=mode, metallicFactor=0.0)
        return {"near": quad(-1, 1, -1, 1, 0.5, red, uv=False),
                "far": quad(-1, 1, -1, 1, -0.5, green, uv=False)}

    cam = view.Camera(eye=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0))
    black = (0.0, 0.0, 0.0, 1.0)
    got = render(glb(tmp_path, "blend", two("BLEND")), cam, size=(40, 40), background=black)[20, 20, :3]
    geometry = two("OPAQUE")
    near = render(glb(tmp_path, "near", {"near": geometry["near"]}), cam, (40, 40), background=black)
    far = render(glb(tmp_path, "far", {"far": geometry["far"]}), cam, (40, 40), background=black)
    near, far = near[20, 20, :3], far[20, 20, :3]
    # over black: far first (0.5 far), then near over it (0.5 near + 0.25 far)
    assert np.abs(got - (0.5 * near + 0.25 * far)).max() <= 2.0, (got, near, far)
    assert np.abs(got - (0.5 * far + 0.25 * near)).max() > 10.0


def test_double_sided_plane_seen_from_behind(tmp_path):
    light = [view.lighting.directional((0.0, 0.0, 1.0))]  # from the camera
    behind = view.Camera(eye=(0.0, 0.0, -5.0), target=(0.0, 0.0, 0.0))
    front = view.Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0))
    images = {}
    for sided in (True, False):
        mat = PBRMaterial(baseColorFactor=[0.8, 0.8, 0.8, 1.0], doubleSided=sided, metallicFactor=0.0)
        path = glb(tmp_path, f"plane{sided}", {"plane": quad(-1, 1, -1, 1, 0.0, mat, uv=False)})
        r = view.Renderer(path, "phong", lights=light)
        images[sided, "behind"] = r.render(behind, (40, 40)).image().astype(np.float64)
        images[sided, "front"] = r.render(front, (40, 40)).image().astype(np.float64)
    bg = np.round(np.array(view.BACKGROUND) * 255)
    # single-sided: the back face is culled
    assert np.array_equal(images[False, "behind"][20, 20], bg)
    # double-sided: drawn, and lit as its front (the normal flipped towards the viewer)
    b, f = images[True, "behind"][20, 20], images[True, "front"][20, 20]
    assert not np.array_equal(b, bg)
    assert np.abs(b - f).max() <= 1.0, (b, f)
    assert np.array_equal(images[False, "front"][20, 20], f)


def test_mesh_data_keeps_the_material(tmp_path):
    path = glb(tmp_path, "m", {"q": quad(0, 1, 0, 1, 0, PBRMaterial(baseColorFactor=[0.5, 0.5, 0.5, 1.0],
                                                                     alphaMode="BLEND"), uv=False)})
    data = meshes.from_trimesh(list(view.load(path).geometry.values())[0])
    assert data.material.alpha_mode == "BLEND"
    # the linear factor 0.5 is shown as its sRGB encoding (188/255), as a texel of that colour is
    assert data.color[0] == pytest.approx(float(materials.srgb_encode(128 / 255)), abs=1e-6)


# ----------------------------------------------------------------------------------------------
# Cameras and lights: what trimesh does not place, written into the JSON of trimesh's export


def edit_glb(path: str, edit) -> None:
    """Rewrite a .glb file's JSON chunk with ``edit(doc)`` (the binary chunk kept as it is)."""
    import json
    import struct

    data = open(path, "rb").read()
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    rest = data[20 + length:]
    edit(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    out = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + len(rest))
    out += struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    open(path, "wb").write(out)


def box_file(tmp_path, name="box") -> str:
    box = trimesh.creation.box((1.6, 1.6, 1.6))
    orange = PBRMaterial(baseColorFactor=[0.9, 0.6, 0.2, 1.0], metallicFactor=0.0)
    box.visual = TextureVisuals(material=orange)
    return glb(tmp_path, name, {"box": box})


def add_cameras(doc, cams) -> None:
    """cams: (name, parent node dict or None, camera node dict); parents hang off the scene root."""
    doc.setdefault("cameras", [])
    for name, parent, node in cams:
        doc["cameras"].append({"name": name, "type": "perspective",
                               "perspective": {"yfov": 0.7, "znear": 0.05}})
        node = dict(node, camera=len(doc["cameras"]) - 1)
        doc["nodes"].append(node)
        index = len(doc["nodes"]) - 1
        if parent is not None:
            doc["nodes"].append(dict(parent, children=[index]))
            index = len(doc["nodes"]) - 1
        doc["scenes"][doc.get("scene", 0)]["nodes"].append(index)


def test_camera_under_a_scaled_parent_sees_the_model(tmp_path):
    """The issue's file: the camera node 400 units out under a parent scaled by 0.01 (4 units
    away in the world); trimesh alone places it 400 units away (one fragment)."""
    path = box_file(tmp_path)
    edit_glb(path, lambda doc: add_cameras(doc, [
        ("far", {"scale": [0.01, 0.01, 0.01]}, {"translation": [0.0, 0.0, 400.0]})]))
    r = view.Renderer(path, "phong")
    assert [c.name for c in r.scene_cameras] == ["far"]
    assert np.allclose(r.scene_cameras[0].camera_to_world[:3, 3], (0.0, 0.0, 4.0))
    assert np.allclose(r.scene_cameras[0].camera_to_world[:3, :3], np.eye(3))  # scale taken out
    fb = r.render(view.SceneCamera(), (64, 64))
    assert sum(s.fragments for s in r.last_stats) > 0.3 * 64 * 64
    img = fb.image()
    assert img[32, 32, 0] > 100  # the box (orange), centred: the camera looks down -z at it


def test_named_scene_camera_and_parent_rotation(tmp_path):
    path = box_file(tmp_path)
    # "side" sits at +x, looking down its -z: its parent turns it 90 degrees about +y (w, xyz)
    s = np.sqrt(0.5)
    edit_glb(path, lambda doc: add_cameras(doc, [
        ("front", None, {"translation": [0.0, 0.0, 5.0]}),
        ("side", {"rotation": [0.0, s, 0.0, s]}, {"translation": [0.0, 0.0, 5.0]})]))
    r = view.Renderer(path, "phong")
    assert [c.name for c in r.scene_cameras] == ["front", "side"]
    side = r.scene_camera(view.SceneCamera("side"))
    assert np.allclose(side.camera_to_world[:3, 3], (5.0, 0.0, 0.0), atol=1e-12)
    assert np.allclose(side.camera_to_world[:3, 2], (1.0, 0.0, 0.0), atol=1e-12)  # looks down -x
    for name in ("front", "side"):
        r.render(view.SceneCamera(name), (32, 32))
        assert sum(s.fragments for s in r.last_stats) > 100
    with pytest.raises(ValueError, match="'front', 'side'"):
        r.render(view.SceneCamera("top"), (8, 8))


def test_a_scene_camera_that_sees_nothing_warns(tmp_path):
    path = box_file(tmp_path)
    # at +z looking along +z (turned 180 degrees about y): away from the model
    edit_glb(path, lambda doc: add_cameras(doc, [
        ("away", None, {"translation": [0.0, 0.0, 5.0], "rotation": [0.0, 1.0, 0.0, 0.0]})]))
    r = view.Renderer(path, "phong")
    with pytest.warns(UserWarning, match="'away' sees none of the geometry"):
        r.render(view.SceneCamera("away"), (32, 32))


def test_default_view_frames_the_whole_scene_even_with_a_file_camera(tmp_path):
    path = box_file(tmp_path)
    edit_glb(path, lambda doc: add_cameras(doc, [
        ("far", {"scale": [0.01, 0.01, 0.01]}, {"translation": [0.0, 0.0, 400.0]})]))
    r = view.Renderer(path, "phong")
    r.render(None, (48, 48))
    frags = sum(s.fragments for s in r.last_stats)
    assert 0.1 * 48 * 48 < frags < 0.9 * 48 * 48  # all of it in view, not touching the borders


def test_world_transforms_agree_with_trimesh_for_meshes_under_parents(tmp_path):
    from pyraster import gltf

    s = trimesh.Scene()
    box = trimesh.creation.box((1.0, 1.0, 1.0))
    parent = trimesh.transformations.compose_matrix(scale=(2.0, 2.0, 2.0), angles=(0.3, 0.2, 0.1),
                                                    translate=(1.0, 2.0, 3.0))
    s.graph.update(frame_to="parent", frame_from=s.graph.base_frame, matrix=parent)
    s.add_geometry(box, node_name="child", geom_name="box", parent_node_name="parent",
                   transform=trimesh.transformations.translation_matrix((0.5, 0.0, 0.0)))
    path = tmp_path / "nested.glb"
    path.write_bytes(s.export(file_type="glb"))
    doc = gltf.read_json(path)
    world = gltf.world_transforms(doc)
    loaded = trimesh.load(str(path), process=False)
    child = next(i for i, n in enumerate(doc["nodes"]) if n.get("name") == "child")
    node = next(n for n in loaded.graph.nodes_geometry)
    assert np.allclose(world[child], loaded.graph[node][0], atol=1e-6)


def test_khr_lights_punctual_are_read_and_used(tmp_path):
    from pyraster import gltf

    path = box_file(tmp_path)

    def add_lights(doc):
        doc.setdefault("extensionsUsed", []).append("KHR_lights_punctual")
        doc.setdefault("extensions", {})["KHR_lights_punctual"] = {"lights": [
            {"name": "sun", "type": "directional", "color": [1.0, 0.9, 0.8], "intensity": 3.0},
            {"name": "bulb", "type": "point", "intensity": 20.0},
            {"name": "lamp", "type": "spot", "intensity": 9.0,
             "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.5}}]}
        # the sun under a parent turned -90 degrees about x: it shines straight down (-y)
        s = np.sqrt(0.5)
        doc["nodes"] += [{"extensions": {"KHR_lights_punctual": {"light": 0}}},
                         {"rotation": [-s, 0.0, 0.0, s], "children": [len(doc["nodes"])]},
                         {"translation": [0.0, 0.0, 2.0],
                          "extensions": {"KHR_lights_punctual": {"light": 1}}},
                         {"translation": [0.0, 3.0, 0.0], "rotation": [-s, 0.0, 0.0, s],  # shines down
                          "extensions": {"KHR_lights_punctual": {"light": 2}}}]
        doc["scenes"][0]["nodes"] += [len(doc["nodes"]) - 3, len(doc["nodes"]) - 2, len(doc["nodes"]) - 1]

    edit_glb(path, add_lights)
    got = {li.name: li for li in gltf.lights(gltf.read_json(path))}
    assert np.allclose(got["sun"].direction, (0.0, -1.0, 0.0), atol=1e-12)
    assert got["sun"].intensity == 3.0 and got["sun"].color == (1.0, 0.9, 0.8)
    assert got["bulb"].kind == "point" and np.allclose(got["bulb"].position, (0.0, 0.0, 2.0))
    assert got["lamp"].kind == "spot" and np.allclose(got["lamp"].direction, (0.0, -1.0, 0.0), atol=1e-12)
    r = view.Renderer(path, "phong")
    assert r.lights_in == "world" and len(r.lights) == 3
    # the bulb: 20 cd at 2 units is 5 lux, brighter than the 3-lux sun: exposure makes it 1
    assert r.lights[0].position == (0.0, 0.0, 2.0, 1.0) and max(r.lights[0].color) == pytest.approx(1.0)
    assert r.lights[1].position[:3] == pytest.approx((0.0, 1.0, 0.0))  # towards the sun
    assert max(r.lights[1].color) == pytest.approx(3.0 / 5.0)
    # the lamp: 9 cd at 3 units is 1 lux; a spot keeps its cone, as cosines (outer, inner)
    lamp = r.lights[2]
    assert lamp.position == pytest.approx((0.0, 3.0, 0.0, 1.0)) and max(lamp.color) == pytest.approx(0.2)
    assert lamp.spot_direction == pytest.approx((0.0, -1.0, 0.0))
    assert lamp.spot_cone == pytest.approx((np.cos(0.5), np.cos(0.2)))
    assert r.lights[0].spot_cone == lighting.NO_CONE  # the others have none
    top = r.render(view.Camera(azimuth=0.0, elevation=60.0), (48, 48)).image()
    assert top[24, 24, 0] > 60
    # without lights in the file: the three-point rig
    assert view.Renderer(box_file(tmp_path, "plain"), "phong").lights == view.three_point_lights()


@pr.vertex
def _vs_rgba(a, u):
    return pr.vec4(a.position, 1.0), pr.varyings(color=a.color)


@pr.fragment
def _fs_rgba(v, u):
    return v.color


def test_painter_sort_works_with_msaa_as_an_order_only():
    """BLEND parts are painter-sorted under the command line's default MSAA: "sort" must give the
    bytes of the same triangles submitted far to near, at every sample, with their own ids."""
    # two overlapping translucent triangles, the near one (z = 0) first in the indices
    pos = np.array([[-0.8, -0.8, 0.0], [0.8, -0.6, 0.0], [0.0, 0.9, 0.0],
                    [-0.6, 0.7, 0.5], [0.9, 0.8, 0.5], [0.1, -0.9, 0.5]], float)
    color = np.array([[1, 0, 0, 0.5]] * 3 + [[0, 1, 0, 0.5]] * 3, float)
    program = pr.Program(_vs_rgba, _fs_rgba)

    def image(order, **extra):
        fb = pr.Framebuffer(32, 32, attachments=("triangle_id",), samples=4).clear((0, 0, 0, 1))
        idx = np.array([[0, 1, 2], [3, 4, 5]])[order]
        pr.draw(fb, program, {"position": pos, "color": color}, idx, blend="alpha", depth_write=False,
                outputs=("color", "triangle_id"), **extra)
        return fb.color.copy(), fb["triangle_id"].copy()

    by_hand, by_hand_ids = image([1, 0])  # far first
    colour, ids = image([0, 1], painter="sort")
    assert np.array_equal(colour, by_hand)
    # the ids stay the user's: triangle 0 of [1, 0] is triangle 1 of [0, 1]
    assert np.array_equal(ids, np.where(by_hand_ids >= 0, 1 - by_hand_ids, -1))
    assert set(np.unique(ids)) == {-1, 0, 1}
    near_first, _ = image([0, 1])
    assert not np.array_equal(colour, near_first)


def test_orthographic_camera_and_bad_files(tmp_path):
    from pyraster import gltf

    doc = {"scenes": [{"nodes": [0]}], "nodes": [{"translation": [0, 0, 3], "camera": 0}],
           "cameras": [{"type": "orthographic", "name": "plan",
                        "orthographic": {"xmag": 2.0, "ymag": 1.5, "znear": 0.1, "zfar": 10.0}}]}
    (cam,) = gltf.cameras(doc)
    assert (cam.kind, cam.name, cam.ymag, cam.znear, cam.zfar) == ("orthographic", "plan", 1.5, 0.1, 10.0)
    r = view.Renderer(meshes.MeshData({"position": np.zeros((3, 3)) + [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                                       "normal": np.tile([0.0, 0.0, 1.0], (3, 1))},
                                      np.array([[0, 1, 2]]), None, (1, 1, 1, 1)))
    r.scene_cameras = [cam]
    v, p = r.camera_matrices(view.SceneCamera("plan"), 2.0)
    assert np.allclose(v[:3, 3], (0, 0, -3)) and p[3, 3] == 1.0  # orthographic: no divide by w
    assert p[1, 1] == pytest.approx(1 / 1.5) and p[0, 0] == pytest.approx(1 / 3.0)  # ymag x aspect
    bad = tmp_path / "bad.gltf"
    bad.write_text("not json")
    with pytest.raises(ValueError, match="not a glTF file"):
        gltf.read_json(bad)
    short = tmp_path / "short.glb"
    short.write_bytes(b"glTF" + b"\x02\x00\x00\x00" + b"\x10\x00\x00\x00")
    with pytest.raises(ValueError, match="truncated"):
        gltf.read_json(short)
