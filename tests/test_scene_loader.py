"""Scene loading and validation (no GL): located error lines, transforms, lights, schema."""

import copy
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from glrender.assets import AssetCache
from glrender.errors import SceneError
from glrender.scene import Camera, Features, Settings
from glrender.scene_loader import _build_schema, load_scene, schema_path, validate_file

ROOT = Path(__file__).resolve().parents[1]
CUBE_OBJ = """v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8
"""

BASE = {
    "format": "glrender-scene/1",
    "settings": {
        "width": 64,
        "height": 48,
        "samples": 1,
        "background": [0, 0, 0],
        "ambient": [0.05, 0.05, 0.05],
        "features": {"texturing": "bump", "shadows": True, "culling": True, "vertex_data": "static"},
    },
    "camera": {"position": [0, 2, 8], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y": 60, "near": 0.1, "far": 100},
    "textures": {
        "bricks": {"file": "textures/bricks.png", "srgb": True},
        "bricks_h": {"procedural": "bricks-height", "size": 64, "rows": 4},
    },
    "materials": {
        "red": {
            "model": "blinn-phong",
            "shading": "pixel",
            "diffuse": [0.8, 0.1, 0.1],
            "diffuse_map": "bricks",
            "normal_map": None,
            "height_map": "bricks_h",
        },
        "floor": {"model": "lambert"},
    },
    "meshes": {
        "ball": {"primitive": "sphere", "radius": 1.0, "subdivisions": 2},
        "floor": {"primitive": "plane", "size": [20, 20]},
        "box": {"primitive": "box", "extents": [1, 1, 1]},
        "tree": {"file": "models/tree.obj"},
    },
    "nodes": [
        {"name": "floor", "mesh": "floor", "material": "floor", "cast_shadows": False},
        {
            "name": "ball",
            "mesh": "ball",
            "material": "red",
            "translation": [0, 1, 0],
            "rotation": [0, 45, 0],
            "scale": [1, 1, 1],
            "children": [{"name": "tree", "mesh": "tree", "material": "red", "translation": [2, 0, 0]}],
        },
        {
            "name": "lamp",
            "translation": [2, 4, 1],
            "light": {
                "type": "point",
                "intensity": 10.0,
                "radius": 12.0,
                "attenuation": [1, 0, 1],
                "shadows": "volume",
            },
        },
        {
            "name": "sun",
            "light": {
                "type": "directional",
                "direction": [0, -1, 0],
                "shadows": "map",
                "shadow_map": {"size": 1024, "filter": "pcf5", "cascades": 2},
            },
        },
        {
            "name": "spot",
            "translation": [0, 3, 0],
            "light": {"type": "spot", "inner_angle": 20, "outer_angle": 30, "radius": 10},
        },
    ],
}


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A scene folder (the cwd) holding the files BASE refers to."""
    (tmp_path / "textures").mkdir()
    (tmp_path / "models").mkdir()
    Image.new("RGB", (4, 4), (200, 50, 50)).save(tmp_path / "textures" / "bricks.png")
    (tmp_path / "models" / "tree.obj").write_text(CUBE_OBJ)
    (tmp_path / "textures" / "bad.png").write_bytes(b"not a png at all")
    (tmp_path / "models" / "bad.obj").write_text("garbage\nnot an obj\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def base():
    return copy.deepcopy(BASE)


def problems(data=None, text=None, **kwargs):
    """Write the scene as scene.json and return the problem lines without the file name."""
    Path("scene.json").write_text(text if text is not None else json.dumps(data))
    with pytest.raises(SceneError) as info:
        load_scene("scene.json", **kwargs)
    assert all(p.startswith("scene.json: ") for p in info.value.problems)
    return [p[len("scene.json: ") :] for p in info.value.problems]


def edit(fn):
    data = base()
    result = fn(data)
    return data if result is None else result


def set_(path, value):
    """An edit: set a value at a path of keys/indices."""

    def fn(d):
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value

    return fn


def del_(*path):
    def fn(d):
        for key in path[:-1]:
            d = d[key]
        del d[path[-1]]

    return fn


def deep_nodes(d):
    node = d["nodes"][0]
    for _ in range(65):
        node["children"] = [{}]
        node = node["children"][0]


def no_textures(d):
    del d["textures"]
    d["materials"]["red"].update(diffuse_map=None, height_map="h")


DEEP_PATH = "nodes[0]" + ".children[0]" * 64

MODELS = "blinn-phong, blinn-phong-normalized, cook-torrance, lambert, minnaert, oren-nayar, phong"
PROCEDURALS = (
    "bark, bark-height, bricks, bricks-height, checker, flat-normal, ground, ground-height, "
    "leaves, noise, noise-height, ramp-height, tiles, tiles-height"
)

# (id, edit, expected lines, schema also rejects it)
CASES = [
    ("top-array", lambda d: [d], ["top level: expected an object, got array"], True),
    ("format-missing", del_("format"), ['format: required (must be "glrender-scene/1")'], True),
    (
        "format-wrong",
        set_(["format"], "glrender-scene/2"),
        ['format: must be "glrender-scene/1", got "glrender-scene/2"'],
        True,
    ),
    ("camera-missing", del_("camera"), ["camera: required"], True),
    (
        "top-unknown-key",
        set_(["scenes"], 1),
        [
            'scenes: unknown key "scenes" (allowed: $schema, camera, format, materials, meshes, nodes, settings, '
            "textures)"
        ],
        True,
    ),
    ("nan", set_(["camera", "fov_y"], float("nan")), ["camera.fov_y: must be finite, got NaN"], False),
    (
        "inf",
        set_(["materials", "red", "diffuse", 1], float("inf")),
        ["materials.red.diffuse[1]: must be finite, got Infinity"],
        False,
    ),
    (
        "settings-unknown-key",
        set_(["settings", "foo"], 1),
        [
            'settings.foo: unknown key "foo" (allowed: ambient, anisotropy, background, exposure, features, height, '
            "light_batch, light_units, samples, tonemap, width)"
        ],
        True,
    ),
    ("wrong-type", set_(["camera", "fov_y"], "60"), ["camera.fov_y: expected a number, got string"], True),
    ("bool-not-number", set_(["settings", "width"], True), ["settings.width: expected an integer, got boolean"], True),
    ("width-zero", set_(["settings", "width"], 0), ["settings.width: must be an integer in [1, 16384], got 0"], True),
    ("width-fraction", set_(["settings", "width"], 1.5), ["settings.width: expected an integer, got 1.5"], True),
    ("samples", set_(["settings", "samples"], 3), ["settings.samples: must be 1, 2, 4, 8 or 16, got 3"], True),
    ("exposure", set_(["settings", "exposure"], 0), ["settings.exposure: must be > 0, got 0"], True),
    (
        "negative-colour",
        set_(["settings", "background", 2], -0.5),
        ["settings.background[2]: must be >= 0, got -0.5"],
        True,
    ),
    ("fov-range", set_(["camera", "fov_y"], 180), ["camera.fov_y: must be in [0.001, 180), got 180"], True),
    ("far-near", set_(["camera", "far"], 0.05), ["camera.far: must be > near (0.1), got 0.05"], False),
    ("far-string", set_(["camera", "far"], "inf"), ['camera.far: expected a number or "infinite", got "inf"'], True),
    (
        "camera-target",
        set_(["camera", "target"], [0, 2, 8]),
        ["camera.target: must differ from camera.position"],
        False,
    ),
    (
        "vector-length",
        set_(["camera", "up"], [0, 1]),
        ["camera.up: expected an array of 3 numbers, got an array of 2"],
        True,
    ),
    ("negative-size", set_(["meshes", "ball", "radius"], -1), ["meshes.ball.radius: must be > 0, got -1"], True),
    ("plane-size", set_(["meshes", "floor", "size", 0], 0), ["meshes.floor.size[0]: must be > 0, got 0"], True),
    (
        "sphere-subdivisions",
        set_(["meshes", "ball", "subdivisions"], 8),
        ["meshes.ball.subdivisions: must be an integer in [0, 7], got 8"],
        True,
    ),
    (
        "primitive-param",
        set_(["meshes", "ball", "size"], [1, 1]),
        ['meshes.ball.size: unknown key "size" (allowed: primitive, radius, subdivisions)'],
        True,
    ),
    (
        "primitive-kind",
        set_(["meshes", "box", "primitive"], "pyramid"),
        ['meshes.box.primitive: unknown value "pyramid" (allowed: box, cone, cylinder, plane, sphere, torus)'],
        True,
    ),
    (
        "mesh-both",
        set_(["meshes", "box", "file"], "models/tree.obj"),
        ['meshes.box: needs exactly one of "file" or "primitive", got both'],
        True,
    ),
    ("mesh-neither", set_(["meshes", "box"], {}), ['meshes.box: needs exactly one of "file" or "primitive"'], True),
    (
        "unknown-material",
        set_(["nodes", 0, "material"], "brick"),
        ['nodes[0].material: unknown material "brick" (known: "floor", "red")'],
        False,
    ),
    (
        "unknown-mesh",
        set_(["nodes", 1, "children", 0, "mesh"], "bush"),
        ['nodes[1].children[0].mesh: unknown mesh "bush" (known: "ball", "box", "floor", "tree")'],
        False,
    ),
    (
        "unknown-texture",
        set_(["materials", "red", "normal_map"], "bricks_n"),
        ['materials.red.normal_map: unknown texture "bricks_n" (known: "bricks", "bricks_h")'],
        False,
    ),
    ("no-textures", no_textures, ['materials.red.height_map: unknown texture "h" (known: none)'], False),
    # Not for the schema: a node whose mesh is a .glb/.gltf/.obj file may leave "material" out.
    ("material-required", del_("nodes", 0, "material"), ['nodes[0].material: required when "mesh" is given'], False),
    (
        "texture-missing-file",
        set_(["textures", "bricks", "file"], "textures/nope.png"),
        ['textures.bricks.file: file not found: "textures/nope.png"'],
        False,
    ),
    (
        "texture-bad-image",
        set_(["textures", "bricks", "file"], "textures/bad.png"),
        ["textures.bricks.file: cannot read image: cannot identify image file '{folder}/textures/bad.png'"],
        False,
    ),
    (
        "mesh-bad-file",
        set_(["meshes", "tree", "file"], "models/bad.obj"),
        ["meshes.tree.file: cannot read mesh file: file holds no triangles"],
        False,
    ),
    (
        "outside-path",
        set_(["meshes", "tree", "file"], "../x.obj"),
        ['meshes.tree.file: path "../x.obj" is outside the scene\'s folder (pass --allow-outside-paths to allow)'],
        False,
    ),
    (
        "texture-both",
        set_(["textures", "bricks_h", "file"], "textures/bricks.png"),
        ['textures.bricks_h: needs exactly one of "file" or "procedural", got both'],
        True,
    ),
    (
        "texture-size",
        set_(["textures", "bricks_h", "size"], 100),
        ["textures.bricks_h.size: must be a power of two in [4, 4096], got 100"],
        True,
    ),
    (
        "texture-file-key",
        set_(["textures", "bricks", "size"], 64),
        ['textures.bricks.size: unknown key "size" (allowed: file, srgb)'],
        True,
    ),
    (
        "srgb-type",
        set_(["textures", "bricks", "srgb"], "yes"),
        ["textures.bricks.srgb: expected a boolean, got string"],
        True,
    ),
    (
        "matrix-and-trs",
        set_(["nodes", 1, "matrix"], [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]),
        ['nodes[1].matrix: cannot be combined with "translation", "rotation", "scale"'],
        True,
    ),
    (
        "matrix-projective",
        set_(["nodes", 0, "matrix"], [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 1]),
        ["nodes[0].matrix: must be an affine transform (last row 0, 0, 0, 1)"],
        True,
    ),
    (
        "matrix-singular",
        set_(["nodes", 0, "matrix"], [1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]),
        ['nodes[0]: world matrix is singular (a zero scale or a singular "matrix")'],
        False,
    ),
    ("scale-zero", set_(["nodes", 1, "scale", 1], 0), ["nodes[1].scale[1]: must be non-zero, got 0"], True),
    (
        "duplicate-name",
        set_(["nodes", 2, "name"], "floor"),
        ['nodes[2].name: duplicate node name "floor" (first at nodes[0])'],
        False,
    ),
    (
        "duplicate-name-nested",
        set_(["nodes", 4, "name"], "tree"),
        ['nodes[4].name: duplicate node name "tree" (first at nodes[1].children[0])'],
        False,
    ),
    ("children-type", set_(["nodes", 1, "children"], {}), ["nodes[1].children: expected an array, got object"], True),
    ("too-deep", deep_nodes, [f"{DEEP_PATH}: nesting deeper than 64 levels (possible cycle)"], False),
    (
        "node-unknown-key",
        set_(["nodes", 0, "position"], [0, 0, 0]),
        [
            'nodes[0].position: unknown key "position" (allowed: cast_shadows, children, light, material, matrix, '
            "mesh, name, receive_shadows, rotation, scale, translation)"
        ],
        True,
    ),
    (
        "enum-model",
        set_(["materials", "red", "model"], "phongg"),
        [f'materials.red.model: unknown value "phongg" (allowed: {MODELS})'],
        True,
    ),
    (
        "enum-shading",
        set_(["materials", "red", "shading"], "smooth"),
        ['materials.red.shading: unknown value "smooth" (allowed: flat, pixel, vertex)'],
        True,
    ),
    (
        "enum-distribution",
        set_(["materials", "red", "distribution"], "phong"),
        ['materials.red.distribution: unknown value "phong" (allowed: beckmann, ggx)'],
        True,
    ),
    (
        "enum-texturing",
        set_(["settings", "features", "texturing"], "all"),
        ['settings.features.texturing: unknown value "all" (allowed: bump, none, texture)'],
        True,
    ),
    (
        "enum-vertex-data",
        set_(["settings", "features", "vertex_data"], "dynamic"),
        ['settings.features.vertex_data: unknown value "dynamic" (allowed: static, stream)'],
        True,
    ),
    (
        "enum-tonemap",
        set_(["settings", "tonemap"], "filmic"),
        ['settings.tonemap: unknown value "filmic" (allowed: aces, clamp, reinhard)'],
        True,
    ),
    (
        "enum-procedural",
        set_(["textures", "bricks_h", "procedural"], "marble"),
        [f'textures.bricks_h.procedural: unknown value "marble" (allowed: {PROCEDURALS})'],
        True,
    ),
    (
        "enum-light-type",
        set_(["nodes", 2, "light", "type"], "area"),
        ['nodes[2].light.type: unknown value "area" (allowed: directional, point, spot)'],
        True,
    ),
    (
        "enum-shadows",
        set_(["nodes", 2, "light", "shadows"], "stencil"),
        ['nodes[2].light.shadows: unknown value "stencil" (allowed: map, none, volume)'],
        True,
    ),
    (
        "enum-filter",
        set_(["nodes", 3, "light", "shadow_map", "filter"], "pcf7"),
        ['nodes[3].light.shadow_map.filter: unknown value "pcf7" (allowed: hw, none, pcf2, pcf3, pcf5, pcss, poisson)'],
        True,
    ),
    (
        "roughness",
        set_(["materials", "red", "roughness"], 2),
        ["materials.red.roughness: must be in [0, 1], got 2"],
        True,
    ),
    ("shininess", set_(["materials", "red", "shininess"], -1), ["materials.red.shininess: must be >= 0, got -1"], True),
    (
        "uv-scale",
        set_(["materials", "red", "uv_scale"], [1, 0]),
        ["materials.red.uv_scale[1]: must be > 0, got 0"],
        True,
    ),
    ("light-type-missing", del_("nodes", 2, "light", "type"), ["nodes[2].light.type: required"], True),
    (
        "directional-radius",
        set_(["nodes", 3, "light", "radius"], 5),
        ["nodes[3].light.radius: directional lights have no radius"],
        True,
    ),
    (
        "point-direction",
        set_(["nodes", 2, "light", "direction"], [0, -1, 0]),
        ["nodes[2].light.direction: point lights have no direction"],
        True,
    ),
    ("light-radius", set_(["nodes", 2, "light", "radius"], 0), ["nodes[2].light.radius: must be > 0, got 0"], True),
    (
        "attenuation-zero",
        set_(["nodes", 2, "light", "attenuation"], [0, 0, 0]),
        ["nodes[2].light.attenuation: must not be all zero"],
        True,
    ),
    (
        "intensity",
        set_(["nodes", 2, "light", "intensity"], -2),
        ["nodes[2].light.intensity: must be >= 0, got -2"],
        True,
    ),
    (
        "inner-outer",
        set_(["nodes", 4, "light", "inner_angle"], 40),
        ["nodes[4].light.inner_angle: must be <= outer_angle (30), got 40"],
        False,
    ),
    (
        "outer-range",
        set_(["nodes", 4, "light", "outer_angle"], 95),
        ["nodes[4].light.outer_angle: must be in (0, 90], got 95"],
        True,
    ),
    (
        "inner-range",
        set_(["nodes", 4, "light", "inner_angle"], 90),
        ["nodes[4].light.inner_angle: must be in [0, 90), got 90"],
        True,
    ),
    (
        "zero-direction",
        set_(["nodes", 3, "light", "direction"], [0, 0, 0]),
        ["nodes[3].light.direction: must not be zero-length"],
        True,
    ),
    (
        "shadow-map-size",
        set_(["nodes", 3, "light", "shadow_map", "size"], 100),
        ["nodes[3].light.shadow_map.size: must be a power of two in [16, 8192], got 100"],
        True,
    ),
    (
        "cascades",
        set_(["nodes", 3, "light", "shadow_map", "cascades"], 5),
        ["nodes[3].light.shadow_map.cascades: must be an integer in [1, 4], got 5"],
        True,
    ),
    (
        "cascades-point",
        set_(["nodes", 2, "light", "shadow_map"], {"cascades": 2}),
        ["nodes[2].light.shadow_map.cascades: cascades are for directional lights only, got 2"],
        True,
    ),
]


@pytest.mark.parametrize("edit_fn, expected", [c[1:3] for c in CASES], ids=[c[0] for c in CASES])
def test_broken_scene(folder, edit_fn, expected):
    assert problems(edit(edit_fn)) == [e.format(folder=folder.resolve()) for e in expected]


def test_base_scene_is_valid(folder):
    Path("scene.json").write_text(json.dumps(BASE))
    assert validate_file("scene.json") == []


@pytest.mark.parametrize(
    "text, expected",
    [
        (
            '{\n  "format": "glrender-scene/1",\n  "camera": {,\n}',
            "line 3 column 14: invalid JSON: Expecting property name enclosed in double quotes",
        ),
        ('{"format": "glrender-scene/1", "camera": {}, "camera": {"fov_y": 50}}', 'camera: duplicate key "camera"'),
        ("", "line 1 column 1: invalid JSON: Expecting value"),
    ],
)
def test_bad_json_text(folder, text, expected):
    assert problems(text=text) == [expected]


def test_missing_scene_file(folder):
    assert validate_file("nope.json") == ["nope.json: file not found"]


def test_unreadable_ply_mesh(folder):
    (folder / "models" / "bad.ply").write_bytes(b"this is not a ply file\x00\x01 garbage")
    found = problems(edit(set_(["meshes", "tree", "file"], "models/bad.ply")))
    assert len(found) == 1 and found[0].startswith("meshes.tree.file: cannot read mesh file: ")


def test_unused_bad_mesh_is_still_an_error(folder):
    data = base()
    data["meshes"]["spare"] = {"file": "models/bad.obj"}
    assert problems(data) == ["meshes.spare.file: cannot read mesh file: file holds no triangles"]


def test_outside_paths(folder):
    inside = folder / "scene"
    inside.mkdir()
    (inside / "link.obj").symlink_to(folder / "models" / "tree.obj")  # a symlink that leaves the folder
    data = base()
    for name in ("textures", "materials"):
        data.pop(name)
    data["nodes"] = []
    data["meshes"] = {"tree": {"file": "../models/tree.obj"}, "link": {"file": "link.obj"}}
    (inside / "scene.json").write_text(json.dumps(data))
    msg = "is outside the scene's folder (pass --allow-outside-paths to allow)"
    assert validate_file("scene/scene.json") == [
        f'scene/scene.json: meshes.tree.file: path "../models/tree.obj" {msg}',
        f'scene/scene.json: meshes.link.file: path "link.obj" {msg}',
    ]
    scene = load_scene("scene/scene.json", allow_outside_paths=True)
    assert set(scene.meshes) == {"tree", "link"}


def test_many_problems_are_all_reported(folder):
    data = base()
    data["settings"]["width"] = -3
    data["settings"]["foo"] = 1
    data["camera"]["fov_y"] = "wide"
    data["materials"]["red"]["model"] = "phongg"
    data["meshes"]["ball"]["radius"] = 0
    data["nodes"][0]["material"] = "brick"
    data["nodes"][2]["name"] = "ball"
    data["nodes"][3]["light"]["radius"] = 1
    assert problems(data) == [
        'settings.foo: unknown key "foo" (allowed: ambient, anisotropy, background, exposure, features, height, '
        "light_batch, light_units, samples, tonemap, width)",
        "settings.width: must be an integer in [1, 16384], got -3",
        "camera.fov_y: expected a number, got string",
        f'materials.red.model: unknown value "phongg" (allowed: {MODELS})',
        "meshes.ball.radius: must be > 0, got 0",
        'nodes[0].material: unknown material "brick" (known: "floor", "red")',
        'nodes[2].name: duplicate node name "ball" (first at nodes[1])',
        "nodes[3].light.radius: directional lights have no radius",
    ]


def test_cycle_in_passed_data(folder):
    data = base()
    node = data["nodes"][1]
    node["children"] = [node]
    with pytest.raises(SceneError) as info:
        load_scene("scene.json", data=data)
    assert info.value.problems == ["scene.json: nodes[1].children[0]: cycle: node refers to an ancestor"]


def test_defaults(folder):
    scene = load_scene(
        "scene.json", data={"$schema": "scene-v1.schema.json", "format": "glrender-scene/1", "camera": {}}
    )
    assert scene.settings == Settings() and scene.settings.features == Features()
    assert scene.camera == Camera()
    assert (scene.textures, scene.materials, scene.meshes, scene.instances, scene.lights) == ({}, {}, {}, [], [])


def test_resolved_model(folder):
    scene = load_scene("scene.json", data=base())
    assert scene.path == folder / "scene.json"
    assert scene.textures["bricks"].file == (folder / "textures" / "bricks.png").resolve()
    assert scene.textures["bricks_h"].params == {"rows": 4} and scene.textures["bricks_h"].size == 64
    assert scene.textures["bricks_h"].srgb is False  # height maps are linear by default
    assert scene.materials["red"].height_map == "bricks_h" and scene.materials["floor"].model == "lambert"
    assert set(scene.meshes) == {"ball", "floor", "box", "tree"}
    assert [(i.name, i.path, i.material) for i in scene.instances] == [
        ("floor", "nodes[0]", "floor"),
        ("ball", "nodes[1]", "red"),
        ("tree", "nodes[1].children[0]", "red"),
    ]
    assert scene.instances[0].cast_shadows is False and scene.instances[0].receive_shadows is True
    point, sun, spot = scene.lights
    assert point.path == "nodes[2].light" and point.name == "lamp"
    np.testing.assert_allclose(point.position, [2, 4, 1])
    assert point.direction is None and point.radius == 12.0 and point.attenuation == (1.0, 0.0, 1.0)
    assert sun.position is None and sun.shadow_map.cascades == 2 and sun.shadow_map.filter == "pcf5"
    assert spot.radius == 10 and (spot.inner_angle, spot.outer_angle) == (20, 30)


def test_child_world_matrix_composed_by_hand(folder):
    data = base()
    data["nodes"] = [
        {
            "translation": [1, 2, 3],
            "rotation": [0, 90, 0],
            "scale": [2, 2, 2],
            "children": [{"mesh": "box", "material": "red", "translation": [0, 0, -1], "rotation": [90, 0, 0]}],
        }
    ]
    scene = load_scene("scene.json", data=data)
    parent = np.array([[0, 0, 2, 1], [0, 2, 0, 2], [-2, 0, 0, 3], [0, 0, 0, 1]], float)  # T @ Ry(90) @ S(2)
    child = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, -1], [0, 0, 0, 1]], float)  # T @ Rx(90)
    (inst,) = scene.instances
    assert inst.name == "nodes[0].children[0]" and inst.path == "nodes[0].children[0]"
    np.testing.assert_allclose(inst.world, parent @ child, atol=1e-12)
    np.testing.assert_allclose(inst.world @ [0, 0, 0, 1], [-1, 2, 3, 1], atol=1e-12)  # child origin in world


def test_rotation_order_is_x_then_y_then_z(folder):
    data = base()
    data["nodes"] = [
        {"mesh": "box", "material": "red", "rotation": [90, 90, 0]},
        {"mesh": "box", "material": "red", "rotation": [30, 40, 50]},
    ]
    first, second = load_scene("scene.json", data=data).instances
    np.testing.assert_allclose(first.world[:3, :3], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(first.world[:3, :3] @ [0, 1, 0], [1, 0, 0], atol=1e-12)  # +Y -X90-> +Z -Y90-> +X
    a, b, c = np.radians([30, 40, 50])
    rx = [[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]
    ry = [[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]]
    rz = [[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]]
    np.testing.assert_allclose(second.world[:3, :3], np.array(rz) @ ry @ rx, atol=1e-12)


def test_column_major_matrix(folder):
    data = base()
    data["nodes"] = [{"mesh": "box", "material": "red", "matrix": [2, 0, 0, 0, 0, 3, 0, 0, 0, 0, 4, 0, 5, 6, 7, 1]}]
    (inst,) = load_scene("scene.json", data=data).instances
    np.testing.assert_allclose(inst.world, [[2, 0, 0, 5], [0, 3, 0, 6], [0, 0, 4, 7], [0, 0, 0, 1]])


def test_light_position_and_direction_from_node(folder):
    data = base()
    data["nodes"] = [
        {
            "translation": [0, 5, 0],
            "rotation": [0, 90, 0],
            "children": [
                {"translation": [0, 0, 2], "light": {"type": "spot"}},
                {"light": {"type": "directional", "direction": [0, -2, 0]}},
                {"name": "bulb", "light": {"type": "point"}},
            ],
        }
    ]
    spot, sun, bulb = load_scene("scene.json", data=data).lights
    np.testing.assert_allclose(spot.position, [2, 5, 0], atol=1e-12)  # Ry(90) maps +Z to +X
    np.testing.assert_allclose(spot.direction, [-1, 0, 0], atol=1e-12)  # the node's world -Z axis
    assert spot.path == "nodes[0].children[0].light" and spot.name == "nodes[0].children[0]"
    assert (spot.inner_angle, spot.outer_angle, spot.intensity, spot.color) == (30, 45, 1, (1, 1, 1))
    assert sun.position is None
    np.testing.assert_allclose(sun.direction, [0, -1, 0])  # given in world space, normalised
    assert bulb.name == "bulb" and bulb.radius == math.inf and bulb.shadows == "none"
    np.testing.assert_allclose(bulb.position, [0, 5, 0])


def test_bounding_sphere_of_scaled_sphere(folder):
    data = base()
    data["nodes"] = [{"mesh": "ball", "material": "red", "translation": [5, 0, 0], "scale": [1, 3, 2]}]
    (inst,) = load_scene("scene.json", data=data).instances
    np.testing.assert_allclose(inst.sphere_center, [5, 0, 0], atol=1e-6)
    assert inst.sphere_radius == pytest.approx(3.0, rel=1e-6)


def test_overrides(folder):
    Path("scene.json").write_text(json.dumps(BASE))
    scene = load_scene(
        "scene.json",
        overrides=[
            "settings.features.shadows=false",
            "settings.width=320",
            "camera.position=[0,1,5]",
            "nodes[2].light.intensity=3",
            "camera.far=infinite",
            "materials.red.model=phong",
            "settings.tonemap=aces",
        ],
    )
    assert scene.settings.features.shadows is False and scene.settings.width == 320
    assert scene.camera.position == (0, 1, 5) and scene.camera.far == math.inf
    assert scene.lights[0].intensity == 3 and scene.materials["red"].model == "phong"
    assert scene.settings.tonemap == "aces"


def test_overrides_on_passed_data_do_not_touch_it(folder):
    data = base()
    load_scene("scene.json", data=data, overrides=["settings.width=32"])
    assert data == BASE


def test_bad_overrides(folder):
    Path("scene.json").write_text(json.dumps(BASE))
    with pytest.raises(SceneError) as info:
        load_scene(
            "scene.json", overrides=["nodes[9].light.intensity=3", "settings.width.x=1", "width", "settings.width=0"]
        )
    assert info.value.problems == [
        'scene.json: override "nodes[9].light.intensity=3": nodes[9] does not exist (nodes has 5 elements)',
        'scene.json: override "settings.width.x=1": settings.width is not an object',
        'scene.json: override "width": expected "path=value" with a path such as settings.width or '
        "nodes[2].light.intensity",
        "scene.json: settings.width: must be an integer in [1, 16384], got 0",
    ]


# --------------------------------------------------------------------------- the asset cache


def test_asset_cache_parses_each_mesh_file_once(folder):
    Path("scene.json").write_text(json.dumps(BASE))
    files = [name for name, mesh in BASE["meshes"].items() if "file" in mesh]  # primitives are not cached
    cache = AssetCache()
    first = load_scene("scene.json", assets=cache)
    assert (cache.misses, cache.hits) == (len(files), 0)
    second = load_scene("scene.json", assets=cache)
    assert (cache.misses, cache.hits) == (len(files), len(files))
    assert first.meshes.keys() == second.meshes.keys()
    for name in files:
        a, b = first.meshes[name], second.meshes[name]
        for attr in ("positions", "normals", "indices", "uvs"):
            x, y = getattr(a, attr), getattr(b, attr)
            assert (x is None) == (y is None)
            if x is not None:
                assert np.array_equal(x, y) and x is not y
        a.positions[0] += 1.0  # each scene owns its meshes
        assert not np.array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(b.positions, load_scene("scene.json").meshes[name].positions)
    mtime = os.path.getmtime("models/tree.obj")
    os.utime("models/tree.obj", (mtime + 10, mtime + 10))  # a changed file is parsed again
    load_scene("scene.json", assets=cache)
    assert cache.misses == len(files) + 1


# --------------------------------------------------------------------------- the JSON Schema


@pytest.fixture(scope="module")
def validator():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(schema_path().read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_schema_file_is_generated_from_the_loader_tables():
    assert json.loads(schema_path().read_text()) == _build_schema(), (
        "regenerate: python -c 'import json, glrender.scene_loader as m; "
        'm.schema_path().write_text(json.dumps(m._build_schema(), indent=2) + "\\n")\''
    )


def test_schema_accepts_valid_scenes(validator, folder):
    assert list(validator.iter_errors(BASE)) == []
    assert (
        list(validator.iter_errors({"$schema": "x", "format": "glrender-scene/1", "camera": {"far": "infinite"}})) == []
    )
    for path in sorted((ROOT / "scenes").glob("*.json")):
        errors = [e.message for e in validator.iter_errors(json.loads(path.read_text()))]
        assert errors == [], f"{path.name}: {errors}"


@pytest.mark.parametrize("edit_fn", [c[1] for c in CASES if c[3]], ids=[c[0] for c in CASES if c[3]])
def test_schema_rejects_what_the_loader_rejects(validator, edit_fn):
    assert not validator.is_valid(edit(edit_fn))


def test_package_does_not_import_jsonschema():
    for source in (ROOT / "glrender").rglob("*.py"):
        assert "import jsonschema" not in source.read_text(), source
