"""The committed TreeScene (scenes/treescene.json) and its generator."""

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from glrender.geometry import load_mesh_file
from glrender.procedural import PROCEDURAL_TEXTURES

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"
SCENE = SCENES / "treescene.json"
TARGET = 16280


def _generator():
    from glrender import treescene

    return treescene


@pytest.fixture(scope="module")
def scene():
    return json.loads(SCENE.read_text())


@pytest.fixture(scope="module")
def meshes(scene):
    return {name: load_mesh_file(name, SCENE.parent / entry["file"]) for name, entry in scene["meshes"].items()}


def _mesh_nodes(scene):
    return [n for n in scene["nodes"] if "mesh" in n]


def test_format_and_settings(scene):
    assert scene["format"] == "glrender-scene/1"
    s = scene["settings"]
    assert (s["width"], s["height"]) == (640, 480)
    assert s["ambient"] == [0.05, 0.05, 0.05]


def test_meshes_load_with_uvs_and_normals(scene, meshes):
    for name, entry in scene["meshes"].items():
        assert entry["file"] == f"treescene/{name}.obj"
        m = meshes[name]
        assert m.uvs is not None and len(m.uvs) == len(m.positions), name
        assert np.all(np.isfinite(m.normals)) and np.allclose(np.linalg.norm(m.normals, axis=1), 1, atol=1e-3)
        text = (SCENE.parent / entry["file"]).read_text()
        assert "\nvt " in text and "\nvn " in text


def test_triangle_count(scene, meshes):
    total = sum(meshes[n["mesh"]].triangle_count for n in _mesh_nodes(scene))
    assert abs(total - TARGET) <= 0.01 * TARGET, total


def test_casters_are_closed(scene, meshes):
    casters = [n for n in _mesh_nodes(scene) if n.get("cast_shadows", True)]
    assert len(casters) >= 8
    for node in casters:
        m = meshes[node["mesh"]]
        welded = trimesh.Trimesh(m.positions.astype(np.float64), m.indices, process=False)
        welded.merge_vertices()
        assert welded.is_watertight, node["name"]
        assert welded.is_winding_consistent, node["name"]
        for body in welded.split(only_watertight=False):
            assert body.volume > 0, f"{node['name']}: a body winds inwards"


def test_only_the_ground_is_open_and_does_not_cast(scene, meshes):
    ground = [n for n in _mesh_nodes(scene) if n["name"] == "ground"]
    assert len(ground) == 1 and ground[0]["cast_shadows"] is False
    assert all(n.get("cast_shadows", True) for n in _mesh_nodes(scene) if n["name"] != "ground")


def test_textures_materials_lights(scene):
    # Exactly the paper's 4 textures (Appendix A): bark colour + height, leaves, ground.
    assert sorted(scene["textures"]) == ["bark", "bark_h", "ground", "leaves"]
    procedural = {t["procedural"] for t in scene["textures"].values()}
    assert procedural == {"bark", "bark-height", "leaves", "ground"}
    assert procedural <= set(PROCEDURAL_TEXTURES)
    for t in scene["textures"].values():
        assert isinstance(t["size"], int)
    mats = scene["materials"]
    assert mats["bark"]["diffuse_map"] == "bark" and mats["bark"]["height_map"] == "bark_h"
    assert mats["bark"]["bump_scale"] == pytest.approx(2.0)
    assert "height_map" not in mats["ground"] and mats["rock"]["height_map"] == "bark_h"
    for name, m in mats.items():
        assert m["model"] == "blinn-phong" and m["shading"] == "pixel", name
        for key in ("diffuse_map", "height_map", "normal_map"):
            if m.get(key):
                assert m[key] in scene["textures"]
    for node in _mesh_nodes(scene):
        assert node["mesh"] in scene["meshes"] and node["material"] in mats
    lights = [n for n in scene["nodes"] if "light" in n]
    assert len(lights) == 5
    for n in lights:
        light = n["light"]
        assert light["type"] == "point" and light["shadows"] == "volume"
        assert light["radius"] > 10
    assert len({tuple(n["light"]["color"]) for n in lights}) == 5


def test_lights_outside_casters(scene, meshes):
    for light in (n for n in scene["nodes"] if "light" in n):
        p = np.asarray(light["translation"])
        for node in _mesh_nodes(scene):
            if not node.get("cast_shadows", True):
                continue
            m = meshes[node["mesh"]]
            inside = np.all(p > m.positions.min(axis=0)) and np.all(p < m.positions.max(axis=0))
            assert not inside, (light["name"], node["name"])


def test_camera_sees_every_object(scene, meshes):
    from glrender.scene import Camera

    c = scene["camera"]
    cam = Camera(tuple(c["position"]), tuple(c["target"]), tuple(c["up"]), c["fov_y"], c["near"], c["far"])
    s = scene["settings"]
    mvp = cam.projection_matrix(s["width"] / s["height"]) @ cam.view_matrix()
    for node in _mesh_nodes(scene):
        if node["name"] == "ground":
            continue
        p = np.c_[meshes[node["mesh"]].positions, np.ones(len(meshes[node["mesh"]].positions))] @ mvp.T
        assert np.all(p[:, 3] > 0)
        ndc = p[:, :2] / p[:, 3:4]
        assert np.abs(ndc).max() < 1.0, node["name"]


def test_generator_is_deterministic_and_matches_committed(tmp_path):
    gen = _generator()
    stats = gen.generate(tmp_path)
    assert stats["total"] == sum(stats["meshes"].values())
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    committed_json = json.loads(SCENE.read_text())
    expected = sorted([Path("treescene.json")] + [Path(e["file"]) for e in committed_json["meshes"].values()])
    assert written == expected
    for rel in written:
        assert (tmp_path / rel).read_bytes() == (SCENES / rel).read_bytes(), str(rel)
