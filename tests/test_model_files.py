"""glTF 2.0 and OBJ/MTL files as scenes: materials, lights, cameras, against numpy references.

Every asset is built here (tests/model_assets.py). References are the CPU ray
cast and numpy BRDFs of glrender.reference, or glTF's own formulas written out
below; images are 48 x 48.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from model_assets import HEAD_ON, edit_glb, image, quad, write_gltf, write_quad_glb
from trimesh.visual.material import PBRMaterial

from glrender import reference
from glrender.errors import SceneError
from glrender.model_parts import crease_normals
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from glrender.textures import srgb_decode

# Float16 textures and float32 shading against float64 numpy: relative error well below 1e-3.
TOL = 2e-3


def render(scene, gl, options=None):
    with Renderer(scene, context=gl, options=options) as renderer:
        return renderer.render()


def reference_image(scene, **material_changes):
    """The ray-cast reference, every instance's material with `material_changes` applied."""
    scene = copy.copy(scene)
    scene.materials = {k: dataclasses.replace(m, **material_changes) for k, m in scene.materials.items()}
    hit = reference.raycast_instances(scene, scene.settings.width, scene.settings.height)
    return reference.shade(scene, hit)


QUADRANTS = np.array([[[230, 20, 20, 255], [20, 200, 40, 255]], [[30, 60, 220, 255], [240, 220, 30, 255]]])


def quadrant_texture(size=8, alpha=None):
    """Four flat quadrants (top-left red, top-right green, bottom-left blue, bottom-right yellow)."""
    pixels = np.repeat(np.repeat(QUADRANTS, size // 2, axis=0), size // 2, axis=1).astype(np.uint8)
    if alpha is not None:
        pixels[..., 3] = alpha
    return pixels


# Pixels (row, col) well inside each quadrant of the 48 x 48 image, and the quadrant they show.
PROBES = {(12, 12): (0, 0), (12, 36): (0, 1), (36, 12): (1, 0), (36, 36): (1, 1)}


def test_base_colour_texels_under_a_known_light(tmp_path, gl_default):
    material = PBRMaterial(baseColorTexture=image(quadrant_texture()), metallicFactor=0.0, roughnessFactor=0.7)
    scene = load_scene(write_quad_glb(tmp_path / "quad.glb", material), overrides=HEAD_ON)
    frame = render(scene, gl_default)
    for (row, col), (qr, qc) in PROBES.items():
        albedo = tuple(srgb_decode(QUADRANTS[qr, qc, :3] / 255.0))
        expected = reference_image(scene, diffuse=albedo, diffuse_map=None)[row, col]
        np.testing.assert_allclose(frame.hdr[row, col], expected, rtol=TOL, atol=1e-4)


def test_metallic_roughness_from_texture_equals_the_same_values_as_factors(tmp_path, gl_default):
    g, b = 77, 204  # roughness 0.302, metallic 0.8 from the texture's G and B channels
    texture = np.zeros((4, 4, 3), np.uint8)
    texture[..., 1], texture[..., 2] = g, b
    base = {"baseColorFactor": [0.8, 0.5, 0.3, 1.0]}
    textured = PBRMaterial(metallicRoughnessTexture=image(texture), metallicFactor=1.0, roughnessFactor=1.0, **base)
    factors = PBRMaterial(metallicFactor=b / 255.0, roughnessFactor=g / 255.0, **base)
    tilt = ["nodes[0].light.direction=[0.3, -0.2, -1]", "camera.position=[0.4, 0.3, 3]"]
    a = load_scene(write_quad_glb(tmp_path / "t.glb", textured), overrides=HEAD_ON + tilt)
    f = load_scene(write_quad_glb(tmp_path / "f.glb", factors), overrides=HEAD_ON + tilt)
    image_a, image_f = render(a, gl_default).hdr, render(f, gl_default).hdr
    np.testing.assert_allclose(image_a, image_f, rtol=TOL, atol=1e-4)
    expected = reference_image(f)
    np.testing.assert_allclose(image_f, expected, rtol=TOL, atol=1e-4)
    assert "HAS_METAL_ROUGH_MAP" in render(a, gl_default).plan.describe(a)


def test_occlusion_darkens_the_ambient_term_only(tmp_path, gl_default):
    ao = np.full((4, 4, 3), 64, np.uint8)  # R = 0.251; strength 0.8: ambient x (1 + 0.8 (0.251 - 1))
    with_ao = PBRMaterial(baseColorFactor=[0.6, 0.6, 0.6, 1.0], metallicFactor=0.0, occlusionTexture=image(ao))

    def strength(doc):
        doc["materials"][0]["occlusionTexture"]["strength"] = 0.8

    occluded = write_quad_glb(tmp_path / "ao.glb", with_ao, edit=strength)
    plain = write_quad_glb(
        tmp_path / "plain.glb", PBRMaterial(baseColorFactor=[0.6, 0.6, 0.6, 1.0], metallicFactor=0.0)
    )
    ambient = ["settings.ambient=[0.5, 0.5, 0.5]"]
    lit_ao, lit_plain = (render(load_scene(p, overrides=HEAD_ON + ambient), gl_default).hdr for p in (occluded, plain))
    factor = 1.0 + 0.8 * (64 / 255.0 - 1.0)
    np.testing.assert_allclose(lit_plain - lit_ao, 0.5 * 0.6 * (1.0 - factor), rtol=TOL, atol=2e-4)
    dark_ao, dark_plain = (render(load_scene(p, overrides=HEAD_ON), gl_default).hdr for p in (occluded, plain))
    np.testing.assert_allclose(dark_ao, dark_plain, rtol=TOL, atol=1e-5)  # the light is not occluded


def test_emissive_texture_with_the_lights_off(tmp_path, gl_default):
    emissive = PBRMaterial(
        baseColorFactor=[0.0, 0.0, 0.0, 1.0], emissiveFactor=[1.0, 0.5, 0.25], emissiveTexture=image(quadrant_texture())
    )

    def strength(doc):
        doc["materials"][0].setdefault("extensions", {})["KHR_materials_emissive_strength"] = {"emissiveStrength": 3.0}

    path = write_quad_glb(tmp_path / "e.glb", emissive, edit=strength)
    frame = render(load_scene(path, overrides=HEAD_ON + ["nodes[0].light.intensity=0"]), gl_default)
    for (row, col), (qr, qc) in PROBES.items():
        expected = 3.0 * np.array([1.0, 0.5, 0.25]) * srgb_decode(QUADRANTS[qr, qc, :3] / 255.0)
        np.testing.assert_allclose(frame.hdr[row, col], expected, rtol=TOL, atol=1e-4)


def test_masked_cut_out_silhouette_in_the_image_and_the_shadow_map(tmp_path, gl_default):
    alpha = np.zeros((8, 8), np.uint8)
    alpha[:, 4:] = 255  # the right half stays
    material = PBRMaterial(baseColorTexture=image(quadrant_texture(alpha=alpha)), alphaMode="MASK", alphaCutoff=0.5)
    material.doubleSided = True
    path = write_quad_glb(tmp_path / "mask.glb", material)
    frame = render(load_scene(path, overrides=HEAD_ON), gl_default)
    hit = np.abs(frame.depth - 1.0) > 1e-6
    cols = np.arange(48)
    np.testing.assert_array_equal(hit, np.broadcast_to(cols >= 24, (48, 48)))

    # The quad as a caster above a floor: its shadow has the cut-out's shape.
    write_gltf(
        tmp_path / "floor.gltf",
        [([[-4, -1, -4], [4, -1, -4], [4, -1, 4], [-4, -1, 4]], [[0, 1, 0]] * 4, [[0, 2, 1], [0, 3, 2]], 0)],
        [{"pbrMetallicRoughness": {"metallicFactor": 0.0}}],
    )
    data = {
        "format": "glrender-scene/1",
        "settings": {"width": 48, "height": 48, "ambient": [0, 0, 0]},
        "camera": {"position": [0, 5, 0.001], "target": [0, -1, 0], "fov_y": 70},
        "meshes": {"caster": {"file": "mask.glb"}, "floor": {"file": "floor.gltf"}},
        "nodes": [
            {"mesh": "caster", "rotation": [-90, 0, 0], "scale": [0.5, 0.5, 0.5]},
            {"mesh": "floor"},
            {"light": {"type": "directional", "direction": [1, -1, 0], "shadows": "map"}},
        ],
    }
    scene = load_scene(tmp_path / "s.json", data=data)
    lit = render(scene, gl_default).hdr[..., 0]
    unmasked = load_scene(tmp_path / "s.json", data=data)
    for m in unmasked.materials.values():
        m.alpha_mode = "opaque"
    solid = render(unmasked, gl_default).hdr[..., 0]
    # Seen from above with the light at 45 degrees: the shadow of the cut-out half (columns 27-28)
    # is lit through the mask and dark under the opaque quad; the kept half's (30-31) dark in both.
    assert np.all(lit[21:27, 27:29] > 0.6) and np.all(solid[21:27, 27:29] < 0.05)
    assert np.all(lit[21:27, 30:32] < 0.05) and np.all(solid[21:27, 30:32] < 0.05)


def test_double_sided_plane_seen_from_behind(tmp_path, gl_default):
    behind = ["camera.position=[0, 0, -3]", "nodes[0].light.direction=[0, 0, 1]"]
    colour = [0.2, 0.7, 0.4, 1.0]
    single = write_quad_glb(tmp_path / "one.glb", PBRMaterial(baseColorFactor=colour, metallicFactor=0.0))
    both = PBRMaterial(baseColorFactor=colour, metallicFactor=0.0)
    both.doubleSided = True
    double = write_quad_glb(tmp_path / "two.glb", both)
    one = render(load_scene(single, overrides=HEAD_ON + behind), gl_default)
    assert np.all(one.depth == 1.0)  # culled: the back face is not drawn
    scene = load_scene(double, overrides=HEAD_ON + behind)
    two = render(scene, gl_default)
    hit = reference.raycast_instances(scene, 48, 48)
    hit["normal"] = -hit["normal"]  # the back face is lit with its normal reversed
    np.testing.assert_allclose(two.hdr, reference.shade(scene, hit), rtol=TOL, atol=1e-4)


def test_vertex_colours_interpolate_across_the_quad(tmp_path, gl_default):
    red, blue = np.array([255, 0, 0, 255]), np.array([0, 0, 255, 255])
    colors = [red, blue, blue, red]  # left edge red, right edge blue
    scene = load_scene(write_quad_glb(tmp_path / "c.glb", colors=colors), overrides=HEAD_ON)
    frame = render(scene, gl_default)
    hit = reference.raycast_instances(scene, 48, 48)
    t = (hit["position"][..., 0] + 1.0) / 2.0  # 0 at the left edge, 1 at the right
    for row, col in ((10, 5), (24, 24), (40, 44)):
        albedo = tuple((1 - t[row, col]) * red[:3] / 255.0 + t[row, col] * blue[:3] / 255.0)
        expected = reference_image(scene, diffuse=albedo, vertex_colors=False)[row, col]
        np.testing.assert_allclose(frame.hdr[row, col], expected, rtol=TOL, atol=1e-4)


def test_one_material_per_primitive(tmp_path, gl_default):
    left = [[-1, -1, 0], [0, -1, 0], [0, 1, 0], [-1, 1, 0]]
    right = [[0, -1, 0], [1, -1, 0], [1, 1, 0], [0, 1, 0]]
    faces = [[0, 1, 2], [0, 2, 3]]
    materials = [
        {"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.1, 0.1, 1], "metallicFactor": 0.0}},
        {
            "pbrMetallicRoughness": {
                "baseColorFactor": [0.1, 0.8, 0.2, 1],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.4,
            }
        },
    ]
    normals = [[0, 0, 1]] * 4
    path = write_gltf(tmp_path / "two.gltf", [(left, normals, faces, 0), (right, normals, faces, 1)], materials)
    scene = load_scene(path, overrides=HEAD_ON)
    assert len(scene.instances) == 2
    frame = render(scene, gl_default)
    np.testing.assert_allclose(frame.hdr, reference_image(scene), rtol=TOL, atol=1e-4)
    assert abs(frame.hdr[24, 10, 0] - frame.hdr[24, 38, 0]) > 0.3  # the two halves differ


def test_a_file_without_normals_gets_flat_normals(tmp_path, gl_default):
    tent = [[-1, -1, -0.5], [0, -1, 0.5], [0, 1, 0.5], [-1, 1, -0.5], [1, -1, -0.5], [1, 1, -0.5]]
    faces = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
    path = write_gltf(tmp_path / "tent.gltf", [(tent, None, faces, None)], [])
    scene = load_scene(path, overrides=HEAD_ON)
    mesh = next(iter(scene.meshes.values()))
    expected = np.array([[-1, 0, 1], [1, 0, 1]]) / math.sqrt(2)  # the left slope, then the right
    np.testing.assert_allclose(mesh.normals[:6], np.repeat(expected[:1], 6, axis=0), atol=1e-6)
    np.testing.assert_allclose(mesh.normals[6:], np.repeat(expected[1:], 6, axis=0), atol=1e-6)


def test_crease_angle_keeps_edges_sharp_and_smooths_the_rest():
    # Two faces meeting at 30 degrees and two at 90 degrees, sharing one edge each.
    positions = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=np.float64)
    folded = positions.copy()
    folded[3] = [1, 1, math.tan(math.radians(30))]
    indices = np.array([[0, 1, 2], [1, 3, 2]])
    _, smooth = crease_normals(folded, indices, 40.0)
    _, sharp = crease_normals(folded, indices, 20.0)
    normal_a = np.array([0, 0, 1.0])
    # Shared corners (vertices 1 and 2) of the first face average both faces within 40 degrees...
    assert np.degrees(np.arccos(smooth[1] @ normal_a / np.linalg.norm(smooth[1]))) > 5
    # ...and keep their own face's normal when the crease is 20 degrees.
    np.testing.assert_allclose(sharp[1] / np.linalg.norm(sharp[1]), normal_a, atol=1e-12)


# --------------------------------------------------------------------------- lights, cameras


def gltf_brdf_radiance(base, metallic, roughness, N, L, V, irradiance):
    """glTF 2.0 Appendix B: (f_diffuse + f_specular) E cos: separable Smith, GGX, Schlick."""
    H = (L + V) / np.linalg.norm(L + V)
    nl, nv, nh, vh = (max(float(a @ b), 0.0) for a, b in ((N, L), (N, V), (N, H), (V, H)))
    a2 = roughness**4
    f0 = 0.04 * (1 - metallic) + np.asarray(base) * metallic
    F = f0 + (1 - f0) * (1 - vh) ** 5
    D = a2 / (math.pi * (nh * nh * (a2 - 1) + 1) ** 2)

    def g1(x):
        return 2 * x / (x + math.sqrt(a2 + (1 - a2) * x * x))

    diffuse = (1 - F) * (1 - metallic) * np.asarray(base) / math.pi
    specular = F * D * g1(nl) * g1(nv) / (4 * nl * nv)
    return (diffuse + specular) * irradiance * nl


def test_khr_point_light_at_one_metre_gives_the_promised_radiance(tmp_path, gl_default):
    lights = {"lights": [{"type": "point", "intensity": 5.0, "color": [1.0, 0.9, 0.8]}]}
    quad = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    material = {"pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.6, 0.5, 1], "metallicFactor": 0.0}}
    path = write_gltf(
        tmp_path / "lit.gltf",
        [(quad, [[0, 0, 1]] * 4, [[0, 1, 2], [0, 2, 3]], 0)],
        [material],
        nodes_extra=[{"name": "bulb", "translation": [0, 0, 1], "extensions": {"KHR_lights_punctual": {"light": 0}}}],
        extensions={"KHR_lights_punctual": lights},
    )
    scene = load_scene(path, overrides=[o for o in HEAD_ON if "light" not in o] + ["nodes[0].light.shadows=none"])
    (light,) = scene.lights
    assert light.intensity == pytest.approx(5.0 / math.pi) and light.attenuation == (0.0, 0.0, 1.0)
    frame = render(scene, gl_default)
    # The pixel at the image centre sees the point below the light at 1 m: E = 5 cd / (1 m)^2.
    P = reference.raycast_instances(scene, 48, 48)["position"][24, 24]
    L = np.array([0, 0, 1.0]) - P
    d = np.linalg.norm(L)
    V = np.asarray(scene.camera.position) - P
    N = np.array([0, 0, 1.0])
    irradiance = 5.0 * np.array([1.0, 0.9, 0.8]) / d**2
    expected = gltf_brdf_radiance([0.7, 0.6, 0.5], 0.0, 1.0, N, L / d, V / np.linalg.norm(V), irradiance)
    np.testing.assert_allclose(frame.hdr[24, 24], expected, rtol=TOL)


def test_file_camera_spot_light_and_range(tmp_path):
    lights = {
        "lights": [
            {"type": "spot", "intensity": 20.0, "range": 7.5, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}}
        ]
    }
    quad = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    spot_node = {"translation": [0, 0, 2], "extensions": {"KHR_lights_punctual": {"light": 0}}}
    camera_node = {"translation": [0, 1, 4], "camera": 0}
    cameras = [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.05}}]
    path = write_gltf(
        tmp_path / "c.gltf",
        [(quad, None, [[0, 1, 2], [0, 2, 3]], None)],
        [],
        nodes_extra=[spot_node, camera_node],
        extensions={"KHR_lights_punctual": lights},
        cameras=cameras,
    )
    scene = load_scene(path)
    (spot,) = scene.lights
    assert spot.type == "spot" and spot.radius == 7.5
    assert spot.inner_angle == pytest.approx(math.degrees(0.2)) and spot.outer_angle == pytest.approx(math.degrees(0.6))
    np.testing.assert_allclose(spot.direction, [0, 0, -1], atol=1e-12)
    assert scene.camera.fov_y == pytest.approx(math.degrees(0.8)) and math.isinf(scene.camera.far)
    np.testing.assert_allclose(scene.camera.position, [0, 1, 4])
    np.testing.assert_allclose(scene.camera.target, [0, 1, 3])


def test_default_camera_frames_the_model_and_the_default_rig(tmp_path, gl_default):
    path = write_quad_glb(tmp_path / "q.glb", PBRMaterial(baseColorFactor=[0.5, 0.5, 0.5, 1.0]))
    scene = load_scene(path, overrides=["settings.width=48", "settings.height=48"])
    (key,) = scene.lights
    assert key.type == "directional" and key.shadows == "map" and scene.settings.ambient == (0.2, 0.2, 0.2)
    # The quad's bounding sphere (radius sqrt 2) just fills the 45-degree view: its corners project
    # inside the image, at most one pixel from the edge for the nearest one.
    corners = np.array([[x, y, 0.0] for x in (-1, 1) for y in (-1, 1)])
    window = reference.project_to_window(scene.camera, 48, 48, corners)
    assert np.all((window[0] > 0) & (window[0] < 48) & (window[1] > 0) & (window[1] < 48))
    assert scene.camera.fov_y == 45.0
    frame = render(scene, gl_default)
    assert (frame.depth < 1.0).mean() > 0.2


# --------------------------------------------------------------------------- OBJ, scene files


def write_obj(folder, texture=True):
    from PIL import Image

    Image.fromarray(quadrant_texture()[..., :3]).save(folder / "q.png")
    (folder / "m.mtl").write_text(
        "newmtl textured\nKd 1 1 1\nKs 0.2 0.2 0.2\nNs 20\nmap_Kd q.png\nnewmtl glass\nKd 0.2 0.3 0.9\nd 0.4\n"
    )
    lines = ["mtllib m.mtl"]
    lines += [f"v {x} {y} {z}" for x, y, z in [[-1, -1, 0], [0, -1, 0], [0, 1, 0], [-1, 1, 0]]]
    lines += [f"v {x} {y} {z}" for x, y, z in [[0, -1, 0], [1, -1, 0], [1, 1, 0], [0, 1, 0]]]
    lines += ["vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "vn 0 0 1"]
    lines += [
        "usemtl textured",
        "f 1/1/1 2/2/1 3/3/1",
        "f 1/1/1 3/3/1 4/4/1",
        "usemtl glass",
        "f 5//1 6//1 7//1",
        "f 5//1 7//1 8//1",
    ]
    (folder / "m.obj").write_text("\n".join(lines) + "\n")
    return folder / "m.obj"


def test_obj_with_mtl_materials(tmp_path, gl_default):
    scene = load_scene(write_obj(tmp_path), overrides=HEAD_ON)
    by_name = {m.name: m for m in scene.materials.values()}
    textured, glass = by_name["textured"], by_name["glass"]
    assert textured.model == "blinn-phong" and textured.shininess == 20 and textured.specular == (0.2, 0.2, 0.2)
    assert glass.opacity == pytest.approx(0.4) and glass.alpha_mode == "blend"
    frame = render(scene, gl_default)
    # The textured left half: its top-left texel is red (the texture's top row is at v = 1).
    expected = reference_image(scene, diffuse=tuple(srgb_decode(QUADRANTS[0, 0, :3] / 255.0)), diffuse_map=None)
    np.testing.assert_allclose(frame.hdr[6, 6], expected[6, 6], rtol=TOL, atol=1e-4)


def test_scene_file_node_uses_the_files_own_materials(tmp_path, gl_default):
    material = PBRMaterial(baseColorTexture=image(quadrant_texture()), metallicFactor=0.0, roughnessFactor=0.7)
    write_quad_glb(tmp_path / "quad.glb", material)
    direct = load_scene(tmp_path / "quad.glb", overrides=HEAD_ON)
    data = {
        "format": "glrender-scene/1",
        "settings": {"width": 48, "height": 48, "ambient": [0, 0, 0]},
        "camera": {"position": [0, 0, 3], "target": [0, 0, 0], "fov_y": 30},
        "meshes": {"quad": {"file": "quad.glb"}},
        "nodes": [{"name": "q", "mesh": "quad"}, {"light": {"type": "directional", "direction": [0, 0, -1]}}],
    }
    scene = load_scene(tmp_path / "scene.json", data=data)
    assert [i.name for i in scene.instances] == ["q/quad/quad/0"]
    np.testing.assert_array_equal(render(scene, gl_default).hdr, render(direct, gl_default).hdr)


def test_up_z_turns_a_z_up_file(tmp_path):
    write_quad_glb(tmp_path / "q.glb", PBRMaterial())
    data = {
        "format": "glrender-scene/1",
        "camera": {"position": [0, 0, 3]},
        "meshes": {"q": {"file": "q.glb", "up": "z"}},
        "materials": {"m": {}},
        "nodes": [{"mesh": "q", "material": "m"}, {"mesh": "q"}],
    }
    scene = load_scene(tmp_path / "s.json", data=data)
    merged = scene.meshes["q"]
    np.testing.assert_allclose(merged.positions[:, 1], 0.0, atol=1e-7)  # the quad's z = 0 is now y = 0
    np.testing.assert_allclose(merged.normals, np.tile([0, 1, 0], (len(merged.normals), 1)), atol=1e-6)
    own = scene.instances[1]
    np.testing.assert_allclose(own.world[:3, :3] @ [0, 0, 1], [0, 1, 0], atol=1e-12)


def test_a_broken_model_file_is_a_located_scene_error(tmp_path):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF" + b"\x02\x00\x00\x00" + b"\x00" * 4)
    with pytest.raises(SceneError) as info:
        load_scene(bad)
    assert str(bad) in str(info.value) and "GLB" in str(info.value)
    out = tmp_path / "out.png"
    cli = [sys.executable, "-m", "glrender.cli", "render", str(bad), "-o", str(out)]
    result = subprocess.run(cli, capture_output=True, text=True)
    assert result.returncode == 2 and "bad.glb" in result.stderr and not out.exists()


def test_render_a_glb_from_the_command_line(tmp_path, gl_default):
    path = write_quad_glb(tmp_path / "q.glb", PBRMaterial(baseColorTexture=image(quadrant_texture())))
    out = tmp_path / "out.png"
    cli = [sys.executable, "-m", "glrender.cli", "render", str(path), "-o", str(out), "--size", "48x48"]
    cli += [arg for o in HEAD_ON[2:] for arg in ("--set", o)]
    result = subprocess.run(cli, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    from PIL import Image

    expected = render(load_scene(path, overrides=HEAD_ON), gl_default).srgb
    np.testing.assert_array_equal(np.asarray(Image.open(out))[..., :3], expected)


@pytest.mark.parametrize("wrap, column", [(10497, 0), (33071, 1)])
def test_sampler_wrap_beyond_the_texture(tmp_path, gl_default, wrap, column):
    def sampler(doc):
        doc["samplers"] = [{"wrapS": wrap, "wrapT": 10497, "minFilter": 9728, "magFilter": 9728}]
        doc["textures"][0]["sampler"] = 0
        info = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
        info["extensions"] = {"KHR_texture_transform": {"scale": [2.0, 1.0]}}

    material = PBRMaterial(baseColorTexture=image(quadrant_texture()), metallicFactor=0.0)
    scene = load_scene(write_quad_glb(tmp_path / "w.glb", material, edit=sampler), overrides=HEAD_ON)
    (spec,) = scene.textures.values()
    assert spec.filter == "nearest" and spec.wrap == (("repeat", "repeat") if wrap == 10497 else ("clamp", "repeat"))
    frame = render(scene, gl_default)
    # Column 30: u = 0.63, u' = 1.25: repeat reads u = 0.25 (the left quadrants), clamp the right edge.
    for row, qr in ((12, 0), (36, 1)):
        albedo = tuple(srgb_decode(QUADRANTS[qr, column, :3] / 255.0))
        expected = reference_image(scene, diffuse=albedo, diffuse_map=None)[row, 30]
        np.testing.assert_allclose(frame.hdr[row, 30], expected, rtol=TOL, atol=1e-4)


def test_texture_transform_offset_and_scale(tmp_path, gl_default):
    def transform(doc):
        info = doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"]
        info["extensions"] = {"KHR_texture_transform": {"offset": [0.5, 0.0], "scale": [0.5, 1.0]}}

    material = PBRMaterial(baseColorTexture=image(quadrant_texture()), metallicFactor=0.0)
    scene = load_scene(write_quad_glb(tmp_path / "t.glb", material, edit=transform), overrides=HEAD_ON)
    frame = render(scene, gl_default)
    # u' = 0.5 + 0.5 u: the whole quad shows the texture's right half (green over yellow).
    for (row, col), (qr, _) in PROBES.items():
        albedo = tuple(srgb_decode(QUADRANTS[qr, 1, :3] / 255.0))
        expected = reference_image(scene, diffuse=albedo, diffuse_map=None)[row, col]
        np.testing.assert_allclose(frame.hdr[row, col], expected, rtol=5e-3, atol=1e-3)


def test_scenes_without_model_materials_keep_their_variants(make_scene):
    from conftest import SCENES

    from glrender.frame_plan import build_plan

    for name in ("showcase.json", "materials.json"):
        scene = load_scene(SCENES / name)
        text = build_plan(scene).describe(scene)
        for define in ("HAS_VERTEX_COLOR", "ALPHA_MASK", "HAS_OCCLUSION_MAP", "HAS_METAL_ROUGH_MAP", "DOUBLE_SIDED"):
            assert define not in text


def test_edit_glb_round_trip(tmp_path):
    path = write_quad_glb(tmp_path / "q.glb", PBRMaterial())
    edit_glb(path, lambda doc: doc["materials"][0].update(doubleSided=True))
    scene = load_scene(path)
    assert all(m.double_sided for m in scene.materials.values())


def test_blended_layers_composite_far_to_near_over_the_opaque_frame(tmp_path, gl_default):
    def square(z, half):
        return [[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]]

    faces, normals = [[0, 1, 2], [0, 2, 3]], [[0, 0, 1]] * 4
    materials = [
        {"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.3, 0.9, 1.0], "metallicFactor": 0}},
        {"pbrMetallicRoughness": {"baseColorFactor": [0.9, 0.1, 0.1, 0.5], "metallicFactor": 0}, "alphaMode": "BLEND"},
        {"pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.9, 0.2, 0.3], "metallicFactor": 0}, "alphaMode": "BLEND"},
    ]
    # Written front first, so that only sorting puts them in order.
    prims = [
        (square(0.6, 0.4), normals, faces, 2),
        (square(0.3, 0.6), normals, faces, 1),
        (square(0, 1), normals, faces, 0),
    ]
    path = write_gltf(tmp_path / "layers.gltf", prims, materials)
    overrides = HEAD_ON + ["settings.ambient=[0.2, 0.2, 0.2]", "nodes[0].light.direction=[0.2, -0.3, -1]"]
    scene = load_scene(path, overrides=overrides)
    plan_text = render(scene, gl_default).plan.describe(scene)
    assert "transparent" in plan_text and "ALPHA_BLEND" in plan_text
    blended = render(scene, gl_default).hdr[24, 24]

    def alone(*kept):  # the opaque image of the kept primitives (by material index)
        solo = copy.deepcopy(scene)
        solo.instances = [i for i in solo.instances if i.material.endswith(tuple(str(k) for k in kept))]
        for m in solo.materials.values():
            m.alpha_mode = "opaque"
        return render(solo, gl_default).hdr[24, 24]

    back, middle, front = alone(0), alone(1), alone(2)
    expected = 0.3 * front + 0.7 * (0.5 * middle + 0.5 * back)
    np.testing.assert_allclose(blended, expected, rtol=1e-4, atol=1e-5)
    for shading in ("forward", "deferred"):  # every shading path puts them over the same frame
        other = render(scene, gl_default, RenderOptions(shading=shading)).hdr[24, 24]
        np.testing.assert_allclose(other, blended, rtol=1e-5, atol=1e-6)


# --------------------------------------------------------------------------- the Python API


def test_scene_from_trimesh_moves_between_frames_like_a_fresh_scene(gl_default):
    import trimesh

    import glrender
    from glrender.scene import Light

    box = trimesh.creation.box((1.0, 1.0, 1.0))
    box.visual = trimesh.visual.TextureVisuals(material=PBRMaterial(baseColorFactor=[0.8, 0.4, 0.2, 1.0]))
    floor = trimesh.creation.box((6.0, 0.1, 6.0))
    scene_tm = trimesh.Scene()
    scene_tm.add_geometry(floor, node_name="floor", transform=trimesh.transformations.translation_matrix([0, -0.55, 0]))
    scene_tm.add_geometry(box, node_name="box")
    sun = Light(
        "sun", "directional", intensity=1.2, direction=np.array([0.3, -1.0, -0.4]) / np.linalg.norm([0.3, -1, -0.4])
    )
    sun.shadows = "map"
    scene = glrender.scene_from_trimesh(scene_tm, lights=[sun], width=48, height=48)
    assert [i.name for i in scene.instances] == ["floor/0", "box/0"]
    moved = trimesh.transformations.translation_matrix([0.8, 0.0, -0.5])
    with Renderer(scene, context=gl_default) as renderer:
        renderer.render()
        scene.move("box/0", moved)
        scene.lights[0].intensity = 0.7
        second = renderer.render().hdr
    fresh_tm = scene_tm.copy()
    fresh_tm.graph.update("box", matrix=moved)
    fresh = glrender.scene_from_trimesh(fresh_tm, lights=[dataclasses.replace(sun, intensity=0.7)], width=48, height=48)
    fresh.camera = scene.camera  # framing follows the bounds, which moved
    np.testing.assert_array_equal(second, render(fresh, gl_default).hdr)


def test_numpy_array_as_a_texture(gl_default):
    import glrender
    from glrender.scene import TextureSpec

    scene = glrender.scene_from_trimesh(quad(PBRMaterial(metallicFactor=0.0)), width=48, height=48, overrides=HEAD_ON)
    linear = quadrant_texture()[..., :3] / 255.0  # linear values, not sRGB
    scene.textures["paint"] = TextureSpec("paint", data=linear, srgb=False)
    scene.materials[scene.instances[0].material].diffuse_map = "paint"
    frame = render(scene, gl_default)
    for (row, col), (qr, qc) in PROBES.items():
        expected = reference_image(scene, diffuse=tuple(QUADRANTS[qr, qc, :3] / 255.0), diffuse_map=None)[row, col]
        np.testing.assert_allclose(frame.hdr[row, col], expected, rtol=TOL, atol=1e-4)


def test_physical_light_units_in_a_scene_file(make_scene, gl_default):
    def data(units, light):
        return {
            "format": "glrender-scene/1",
            "settings": {"width": 32, "height": 32, "light_units": units},
            "camera": {"position": [0, 3, 3], "target": [0, 0, 0]},
            "meshes": {"floor": {"primitive": "plane", "size": [4, 4]}},
            "materials": {"m": {"model": "cook-torrance", "roughness": 0.6}},
            "nodes": [{"mesh": "floor", "material": "m"}, {"translation": [0, 1, 0], "light": light}],
        }

    physical = make_scene(data("physical", {"type": "point", "intensity": 5.0}))
    assert physical.lights[0].intensity == pytest.approx(5.0 / math.pi)
    same = make_scene(data("glrender", {"type": "point", "intensity": 5.0 / math.pi, "attenuation": [0, 0, 1]}))
    np.testing.assert_array_equal(render(physical, gl_default).hdr, render(same, gl_default).hdr)
    with pytest.raises(SceneError, match=r"nodes\[1\].light.attenuation: physical light units"):
        make_scene(data("physical", {"type": "point", "attenuation": [1, 1, 0]}))


def png_bytes(pixels) -> bytes:
    import io

    out = io.BytesIO()
    image(pixels).save(out, format="PNG")
    return out.getvalue()


def test_normal_texture_scale_and_the_files_tangents(tmp_path, gl_default):
    n = np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    texel = np.round(255 * (n * 0.5 + 0.5)).astype(np.uint8)
    decoded = 2.0 * texel / 255.0 - 1.0
    scaled = decoded * [2.0, 2.0, 1.0]  # normalTexture.scale 2
    scaled /= np.linalg.norm(scaled)
    quad_xy = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
    uv = [[(x + 1) / 2, (1 - y) / 2] for x, y, _ in quad_xy]  # glTF: v down the image
    material = {"pbrMetallicRoughness": {"metallicFactor": 0.0}, "normalTexture": {"index": 0, "scale": 2.0}}
    overrides = HEAD_ON + ["nodes[0].light.direction=[-0.6, -0.4, -1]"]
    frames = {}
    for name, tangent in (("generated", None), ("file", [0, 1, 0, 1])):
        attributes = {"TEXCOORD_0": uv, **({"TANGENT": [tangent] * 4} if tangent else {})}
        prim = (quad_xy, [[0, 0, 1]] * 4, [[0, 1, 2], [0, 2, 3]], 0, attributes)
        path = write_gltf(tmp_path / f"{name}.gltf", [prim], [material], images=[png_bytes(np.tile(texel, (4, 4, 1)))])
        scene = load_scene(path, overrides=overrides)
        frames[name] = (scene, render(scene, gl_default).hdr)
    # Generated frame: T = +u = +x, B = +v = +y. The file's: T = +y, B = N x T = -x.
    for name, frame_normal in (("generated", scaled), ("file", [0.0, scaled[0], scaled[2]])):
        scene, hdr = frames[name]
        hit = reference.raycast_instances(scene, 48, 48)
        hit["normal"] = np.broadcast_to(frame_normal, hit["normal"].shape)
        np.testing.assert_allclose(hdr, reference.shade(scene, hit), rtol=5e-3, atol=5e-4)


@pytest.mark.parametrize("method", ["volume", "map"])
def test_open_double_sided_caster_seen_from_behind_shadows_the_floor(tmp_path, gl_default, method):
    both = PBRMaterial(baseColorFactor=[0.9, 0.9, 0.9, 1.0], metallicFactor=0.0)
    both.doubleSided = True
    write_quad_glb(tmp_path / "card.glb", both)
    data = {
        "format": "glrender-scene/1",
        "settings": {"width": 48, "height": 48, "ambient": [0, 0, 0]},
        "camera": {"position": [0.5, 5, 2], "target": [0, -1, 0], "fov_y": 60},
        "meshes": {"card": {"file": "card.glb"}, "floor": {"primitive": "plane", "size": [8, 8]}},
        "materials": {"floor": {"model": "lambert", "diffuse": [0.5, 0.5, 0.5]}},
        "nodes": [
            # Rotated to face down: the camera above sees its back face.
            {"name": "card", "mesh": "card", "rotation": [90, 0, 0], "scale": [0.6, 0.6, 0.6]},
            {"name": "floor", "mesh": "floor", "material": "floor", "translation": [0, -1, 0]},
            {"light": {"type": "directional", "direction": [0.4, -1, 0.3], "shadows": method}},
        ],
    }
    scene = load_scene(tmp_path / "s.json", data=data)
    hdr = render(scene, gl_default).hdr
    hit = reference.raycast_instances(scene, 48, 48)
    floor = hit["instance"] == [i.name for i in scene.instances].index("floor")
    lit = reference.shadow_mask(scene, scene.lights[0], hit["position"], hit["geometric_normal"], floor)
    inside = floor & ~reference.edge_band(lit, 1) & ~reference.edge_band(floor, 1)
    assert (floor & ~lit).sum() > 40  # the card's shadow is on the floor
    rendered_lit = hdr[..., 0] > 0.05
    np.testing.assert_array_equal(rendered_lit[inside], lit[inside])
    card = hit["instance"] == 0
    assert np.all(hdr[card & ~reference.edge_band(card, 1)][..., 0] > 0.3)  # its back face is lit


def test_gltf_image_uri_outside_the_models_folder_is_refused(tmp_path):
    path = write_quad_glb(tmp_path / "q.glb", PBRMaterial(baseColorTexture=image(quadrant_texture())))
    edit_glb(path, lambda doc: doc["images"][0].update(uri="../../secret.png") or doc["images"][0].pop("bufferView"))
    with pytest.raises(SceneError, match=r"images\[0\]\.uri: '\.\./\.\./secret\.png' is outside the model's folder"):
        load_scene(path)


def test_crease_angle_on_a_merged_stl_box(tmp_path):
    import trimesh

    trimesh.creation.box((1.0, 2.0, 3.0)).export(tmp_path / "box.stl")
    data = {
        "format": "glrender-scene/1",
        "camera": {},
        "materials": {"m": {}},
        "meshes": {"smooth": {"file": "box.stl"}, "sharp": {"file": "box.stl", "crease_angle": 30}},
    }
    scene = load_scene(tmp_path / "s.json", data=data)
    smooth, sharp = scene.meshes["smooth"], scene.meshes["sharp"]
    assert np.abs(smooth.normals).max(axis=1).min() < 0.9  # merged corners: averaged normals
    np.testing.assert_allclose(np.abs(sharp.normals).max(axis=1), 1.0, atol=1e-6)  # one face's axis each
    tri = sharp.positions[sharp.indices]
    face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    np.testing.assert_allclose(sharp.normals[sharp.indices[:, 0]], face, atol=1e-6)


def test_model_materials_give_the_same_image_on_every_shading_path(tmp_path, gl_default):
    import trimesh
    from model_assets import quad as make_quad

    alpha = np.full((8, 8), 255, np.uint8)
    alpha[:3, :3] = 0
    ao, mr = np.full((4, 4, 3), 90, np.uint8), np.full((4, 4, 3), 150, np.uint8)
    textured = PBRMaterial(
        baseColorTexture=image(quadrant_texture(alpha=alpha)),
        metallicRoughnessTexture=image(mr),
        occlusionTexture=image(ao),
        alphaMode="MASK",
    )
    textured.doubleSided = True
    scene_tm = trimesh.Scene()
    scene_tm.add_geometry(make_quad(textured), node_name="textured")
    coloured = make_quad(colors=[[255, 0, 0, 255], [0, 0, 255, 255], [0, 255, 0, 255], [255, 255, 0, 255]])
    scene_tm.add_geometry(
        coloured, node_name="coloured", transform=trimesh.transformations.translation_matrix([0, 0, -1])
    )
    path = tmp_path / "mix.glb"
    path.write_bytes(scene_tm.export(file_type="glb"))
    scene = load_scene(
        path, overrides=HEAD_ON[:6] + ["settings.ambient=[0.3, 0.3, 0.3]", "camera.position=[0.5, 0.4, 3]"]
    )
    images = {s: render(scene, gl_default, RenderOptions(shading=s)) for s in ("forward", "single", "deferred")}
    assert {"gbuffer", "deferred_lighting"} <= {p.kind for p in images["deferred"].plan.passes}
    assert "with_ambient=True" in images["single"].plan.describe(scene)
    for shading in ("single", "deferred"):
        np.testing.assert_allclose(images[shading].hdr, images["forward"].hdr, rtol=1e-5, atol=1e-6)
