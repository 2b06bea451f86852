"""`glrender validate` of model files (.glb, .gltf, .obj as scenes, and scene files using a model's own
materials) is a safe pre-check: structure, caps, confinement and image sizes from their headers, then
the budget, with no image decoded (issue 14, "validate is a safe pre-check")."""

from __future__ import annotations

import io
import json
import struct
from pathlib import Path

import numpy as np
from hostile import assert_located_refusal, run_batch
from model_assets import image, write_quad_glb
from PIL import Image
from trimesh.visual.material import PBRMaterial

from glrender import cli
from glrender.budget import estimate
from glrender.gltf_materials import decoded_images
from glrender.scene_loader import load_scene

VALIDATE_PEAK = 400 << 20  # imports and the file; the 20000^2 image decoded would be 400 MB to 1.2 GB


def _png(width: int, height: int) -> bytes:
    """A 1-bit PNG of a few KB whose header claims width x height."""
    buffer = io.BytesIO()
    Image.new("1", (width, height)).save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def _embed_image(path: Path, png: bytes) -> None:
    """Put `png` in the GLB's binary chunk as images[0] (a new bufferView)."""
    blob = path.read_bytes()
    json_length = struct.unpack_from("<I", blob, 12)[0]
    doc = json.loads(blob[20 : 20 + json_length])
    bin_length = struct.unpack_from("<I", blob, 20 + json_length)[0]
    binary = bytearray(blob[28 + json_length : 28 + json_length + bin_length])
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(png)})
    binary += png + b"\0" * (-len(png) % 4)
    doc["buffers"][0]["byteLength"] = len(binary)
    doc["images"][0]["bufferView"] = len(doc["bufferViews"]) - 1
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + bytes(body))


def _textured_glb(path: Path, texels=(4, 8)) -> Path:
    h, w = texels
    pixels = np.arange(h * w * 3, dtype=np.uint8).reshape(h, w, 3)
    return write_quad_glb(path, PBRMaterial(baseColorTexture=image(pixels)))


def _scene_using_own_materials(folder: Path, model: str) -> Path:
    scene = folder / "scene.json"
    scene.write_text(
        json.dumps(
            {
                "format": "glrender-scene/1",
                "camera": {"position": [0, 0, 3], "target": [0, 0, 0]},
                "meshes": {"quad": {"file": model}},
                "nodes": [{"name": "q", "mesh": "quad"}, {"light": {"type": "directional", "direction": [0, 0, -1]}}],
            }
        )
    )
    return scene


def test_validate_refuses_an_embedded_image_bomb_from_its_header_quickly_and_in_little_memory(tmp_path):
    bomb = _textured_glb(tmp_path / "bomb.glb")
    _embed_image(bomb, _png(20000, 20000))  # 400 M texels in about 50 KB
    large = _textured_glb(tmp_path / "large.glb")
    _embed_image(large, _png(8000, 8000))  # under the texel cap, over the memory budget
    scene = _scene_using_own_materials(tmp_path, "bomb.glb")
    assert bomb.stat().st_size < 100_000
    (refused, over_budget, in_scene), peak = run_batch(
        [["validate", str(bomb)], ["validate", str(large)], ["validate", str(scene)]]
    )
    assert_located_refusal(refused, str(bomb), "images[0]", "too large")
    assert_located_refusal(over_budget, str(large), "--max-memory", "texture 'texture0:srgb'")
    assert_located_refusal(in_scene, str(scene), "nodes[0].mesh", "bomb.glb", "images[0]", "too large")
    assert max(o.seconds for o in (refused, over_budget, in_scene)) < 2.0
    assert peak < VALIDATE_PEAK, f"peak RSS {peak / 2**20:.0f} MiB"


def test_validate_of_a_good_glb_passes_decoding_no_image(tmp_path, capsys):
    glb = _textured_glb(tmp_path / "good.glb")
    before = decoded_images()
    assert cli.main(["validate", str(glb)]) == 0
    assert cli.main(["validate", str(_scene_using_own_materials(tmp_path, "good.glb"))]) == 0
    assert decoded_images() == before
    assert capsys.readouterr().out.splitlines() == [f"{glb}: ok", f"{tmp_path / 'scene.json'}: ok"]
    load_scene(glb)  # the renderer's load decodes the image: the counter counts
    assert decoded_images() == before + 1


def test_header_only_model_scene_costs_what_the_decoded_one_does(tmp_path):
    glb = _textured_glb(tmp_path / "good.glb", texels=(24, 40))
    checked, full = load_scene(glb, mesh_headers_only=True), load_scene(glb)
    assert estimate(checked).items == estimate(full).items
    assert checked.textures["texture0:srgb"].header_size == (40, 24) == full.textures["texture0:srgb"].data.shape[1::-1]
    assert checked.camera.near > 0 and checked.camera.far > checked.camera.near


def test_header_only_obj_counts_the_triangles_of_each_material(tmp_path):
    (tmp_path / "two.mtl").write_text("newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n")
    obj = tmp_path / "two.obj"
    corners = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
    obj.write_text(f"mtllib two.mtl\n{corners}usemtl red\nf 1 2 3 4\nusemtl blue\nf 2 5 6\nf 2 6 3\nf 1 2 3\n")
    checked, full = load_scene(obj, mesh_headers_only=True), load_scene(obj)
    by_material = lambda s: {s.materials[i.material].name: s.meshes[i.mesh].triangle_count for i in s.instances}
    assert by_material(checked) == by_material(full) == {"red": 2, "blue": 3}
    assert cli.main(["validate", str(obj)]) == 0
