"""The peer scene, defined once, and its export for the peers (VTK, Panda3D).

The scene: a ground plane, four spheres, a torus and five boxes (11 meshes,
16,050 triangles exactly), 640x480, 1x MSAA, Blinn-Phong materials, seen from
one camera. `scene_data(config)` is the glrender scene (a glrender-scene/1
dict) with that configuration's lights and shadow methods; `export(dir)`
writes the same triangles in world space (`scene.npz`: pos<k>, nrm<k>, idx<k>
per mesh instance) and the camera, materials and every configuration's lights
(`scene.json`) for the peer scripts, which do not import glrender.

Triangle counts (glrender's primitives, geometry.py):
    plane 10x10 cells                 2 * 10 * 10          =    200
    sphere subdivisions 4 (64 x 32)   64 * 62 (poles fold) =  3,968  x 3 = 11,904
    sphere subdivisions 3 (32 x 16)   32 * 30              =    960
    torus 77 segments x 19 sides      2 * 77 * 19          =  2,926
    box                               12                   =     12  x 5 =     60
                                                                total     16,050

Run as a script to print the counts and write the export:
    .venv/bin/python bench/peers/scene.py [OUT_DIR]
"""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SCENE_PATH = HERE / "peer_scene.json"  # nominal: anchors the loader's messages; no files are referenced
TRIANGLES = 16050
SIZE = (640, 480)

CAMERA = {"position": [0.0, 5.5, 10.5], "target": [0.0, 0.7, 0.0], "up": [0, 1, 0], "fov_y": 45, "near": 0.1, "far": 60}
AMBIENT = [0.05, 0.05, 0.05]
BACKGROUND = [0.02, 0.02, 0.03]

MATERIALS = {
    "ground": {"model": "blinn-phong", "diffuse": [0.6, 0.6, 0.6], "specular": [0.1, 0.1, 0.1], "shininess": 16},
    "red": {"model": "blinn-phong", "diffuse": [0.75, 0.12, 0.1], "specular": [0.5, 0.5, 0.5], "shininess": 48},
    "green": {"model": "blinn-phong", "diffuse": [0.15, 0.6, 0.2], "specular": [0.5, 0.5, 0.5], "shininess": 48},
    "blue": {"model": "blinn-phong", "diffuse": [0.15, 0.25, 0.75], "specular": [0.5, 0.5, 0.5], "shininess": 48},
    "gold": {"model": "blinn-phong", "diffuse": [0.8, 0.6, 0.15], "specular": [0.6, 0.6, 0.5], "shininess": 64},
    "white": {"model": "blinn-phong", "diffuse": [0.8, 0.8, 0.8], "specular": [0.3, 0.3, 0.3], "shininess": 32},
}

MESHES = {
    "ground": {"primitive": "plane", "size": [14, 14], "subdivisions": 10},
    "sphere_hi": {"primitive": "sphere", "radius": 1.0, "subdivisions": 4},
    "sphere_lo": {"primitive": "sphere", "radius": 1.0, "subdivisions": 3},
    "torus": {"primitive": "torus", "major_radius": 1.0, "minor_radius": 0.3, "segments": 77, "sides": 19},
    "box": {"primitive": "box", "extents": [1, 1, 1]},
}

OBJECTS = [
    {"name": "ground", "mesh": "ground", "material": "ground"},
    {"name": "sphere_a", "mesh": "sphere_hi", "material": "red", "translation": [-2.6, 1.0, 0.2], "scale": [1, 1, 1]},
    {"name": "sphere_b", "mesh": "sphere_hi", "material": "green", "translation": [2.6, 0.8, -0.8], "scale": [0.8] * 3},
    {"name": "sphere_c", "mesh": "sphere_hi", "material": "blue", "translation": [0.4, 0.6, 2.4], "scale": [0.6] * 3},
    {
        "name": "sphere_d",
        "mesh": "sphere_lo",
        "material": "white",
        "translation": [-1.0, 0.5, -3.0],
        "scale": [0.5] * 3,
    },
    {"name": "torus", "mesh": "torus", "material": "gold", "translation": [0.0, 1.3, -1.2], "rotation": [90, 20, 0]},
    {
        "name": "box_a",
        "mesh": "box",
        "material": "white",
        "translation": [-3.8, 0.4, 2.8],
        "rotation": [0, 25, 0],
        "scale": [0.8] * 3,
    },
    {"name": "box_b", "mesh": "box", "material": "red", "translation": [3.6, 0.5, 2.2], "rotation": [0, -30, 0]},
    {
        "name": "box_c",
        "mesh": "box",
        "material": "blue",
        "translation": [-4.2, 0.75, -2.6],
        "rotation": [0, 10, 0],
        "scale": [0.6, 1.5, 0.6],
    },
    {
        "name": "box_d",
        "mesh": "box",
        "material": "green",
        "translation": [3.8, 0.3, -3.4],
        "rotation": [0, 45, 0],
        "scale": [1.2, 0.6, 1.2],
    },
    {
        "name": "box_e",
        "mesh": "box",
        "material": "gold",
        "translation": [1.6, 0.25, 0.9],
        "rotation": [0, 60, 0],
        "scale": [0.5] * 3,
    },
]

# Lights. Point/spot attenuation is 1 / (c + l d + q d^2) in all three renderers.
SUN = {
    "name": "sun",
    "type": "directional",
    "color": [1.0, 0.96, 0.9],
    "intensity": 1.0,
    "direction": [-0.45, -1.0, -0.35],
}
SPOT = {
    "name": "spot",
    "type": "spot",
    "color": [1.0, 0.95, 0.85],
    "intensity": 3.0,
    "position": [4.5, 6.5, 4.0],
    "direction": [-4.5, -6.5, -4.0],
    "inner_angle": 22,
    "outer_angle": 32,
    "attenuation": [1.0, 0.0, 0.02],
}
_POINT_COLORS = [[1.0, 0.55, 0.45], [0.5, 1.0, 0.55], [0.5, 0.6, 1.0], [1.0, 0.9, 0.5], [0.9, 0.55, 1.0]]
POINTS = [
    {
        "name": f"point{k}",
        "type": "point",
        "color": _POINT_COLORS[k],
        "intensity": 1.2,
        "position": [
            round(4.2 * math.cos(math.radians(90 + 72 * k)), 4),
            2.6,
            round(4.2 * math.sin(math.radians(90 + 72 * k)), 4),
        ],
        "attenuation": [1.0, 0.0, 0.12],
    }
    for k in range(5)
]
LIGHTS = {light["name"]: light for light in [SUN, SPOT, *POINTS]}
_P5 = [p["name"] for p in POINTS]

# The study's configurations (the table rows). `glrender`: the shadow method per light
# ("none", "map", "volume"); `peer_shadow`: the lights that cast shadows in the peers (always
# shadow maps there; Panda3D point lights use cube maps); `vtk`: whether VTK can draw it
# (vtkShadowMapBakerPass bakes maps for directional and spot lights only).
CONFIGS = [
    {
        "id": "dir",
        "label": "1 directional, no shadow",
        "lights": ["sun"],
        "glrender": {},
        "peer_shadow": [],
        "vtk": True,
    },
    {
        "id": "dir_map",
        "label": "1 directional, shadow map",
        "lights": ["sun"],
        "glrender": {"sun": "map"},
        "peer_shadow": ["sun"],
        "vtk": True,
    },
    {"id": "spot", "label": "1 spot, no shadow", "lights": ["spot"], "glrender": {}, "peer_shadow": [], "vtk": True},
    {
        "id": "spot_map",
        "label": "1 spot, shadow map",
        "lights": ["spot"],
        "glrender": {"spot": "map"},
        "peer_shadow": ["spot"],
        "vtk": True,
    },
    {
        "id": "point5",
        "label": "5 point lights, no shadow",
        "lights": _P5,
        "glrender": {},
        "peer_shadow": [],
        "vtk": True,
    },
    {
        "id": "point5_map",
        "label": "5 point lights, shadowed (glrender maps / Panda3D cube maps)",
        "lights": _P5,
        "glrender": dict.fromkeys(_P5, "map"),
        "peer_shadow": _P5,
        "vtk": False,
    },
    {
        "id": "point5_volume",
        "label": "5 point lights, glrender volumes vs Panda3D cube maps",
        "lights": _P5,
        "glrender": dict.fromkeys(_P5, "volume"),
        "peer_shadow": _P5,
        "vtk": False,
    },
    {
        "id": "all7",
        "label": "7 lights, no shadow",
        "lights": ["sun", "spot", *_P5],
        "glrender": {},
        "peer_shadow": [],
        "vtk": True,
    },
    {
        "id": "all7_maps",
        "label": "7 lights, directional + spot maps",
        "lights": ["sun", "spot", *_P5],
        "glrender": {"sun": "map", "spot": "map"},
        "peer_shadow": ["sun", "spot"],
        "vtk": True,
    },
    {
        "id": "all7_volumes",
        "label": "7 lights, all shadowed, glrender volumes vs Panda3D maps",
        "lights": ["sun", "spot", *_P5],
        "glrender": dict.fromkeys(["sun", "spot", *_P5], "volume"),
        "peer_shadow": ["sun", "spot", *_P5],
        "vtk": False,
    },
]
CONFIG_IDS = [c["id"] for c in CONFIGS]
SHADOW_MAP_SIZE = 1024  # all three renderers (Panda3D: per cube face; glrender: per view)
VTK_UNSUPPORTED = "VTK's vtkShadowMapBakerPass bakes shadow maps for directional and spot lights only, not point lights"


def config(config_id: str) -> dict:
    for c in CONFIGS:
        if c["id"] == config_id:
            return c
    raise KeyError(f"unknown configuration {config_id!r} (known: {', '.join(CONFIG_IDS)})")


def _glrender_light(light: dict, shadows: str) -> dict:
    out = {"type": light["type"], "color": light["color"], "intensity": light["intensity"], "shadows": shadows}
    if light["type"] in ("spot", "directional"):
        out["direction"] = light["direction"]
    if light["type"] in ("spot", "point"):
        out["attenuation"] = light["attenuation"]
    if light["type"] == "spot":
        out["inner_angle"], out["outer_angle"] = light["inner_angle"], light["outer_angle"]
    if shadows == "map":
        out["shadow_map"] = {"size": SHADOW_MAP_SIZE}
    return out


def scene_data(config_id: str | None = None) -> dict:
    """The glrender scene (glrender-scene/1) with configuration `config_id`'s lights (none if None)."""
    cfg = config(config_id) if config_id else {"lights": [], "glrender": {}}
    nodes = [copy.deepcopy(o) for o in OBJECTS]
    for name in cfg["lights"]:
        light = LIGHTS[name]
        node = {"name": name, "light": _glrender_light(light, cfg["glrender"].get(name, "none"))}
        if "position" in light:
            node["translation"] = light["position"]
        nodes.append(node)
    return {
        "format": "glrender-scene/1",
        "settings": {"width": SIZE[0], "height": SIZE[1], "samples": 1, "background": BACKGROUND, "ambient": AMBIENT},
        "camera": dict(CAMERA),
        "materials": copy.deepcopy(MATERIALS),
        "meshes": copy.deepcopy(MESHES),
        "nodes": nodes,
    }


def load(config_id: str | None = None):
    """The glrender Scene of a configuration (needs glrender importable)."""
    from glrender.scene_loader import load_scene

    return load_scene(SCENE_PATH, data=scene_data(config_id))


def export(out_dir: Path) -> dict:
    """Write scene.npz (world-space triangles) and scene.json (camera, materials, lights, configs)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    scene = load(None)
    arrays, meshes = {}, []
    for k, inst in enumerate(scene.instances):
        m = scene.meshes[inst.mesh]
        w = np.asarray(inst.world, dtype=np.float64)
        arrays[f"pos{k}"] = (m.positions.astype(np.float64) @ w[:3, :3].T + w[:3, 3]).astype(np.float32)
        n = m.normals.astype(np.float64) @ np.asarray(inst.normal_matrix, dtype=np.float64).T
        arrays[f"nrm{k}"] = (n / np.linalg.norm(n, axis=1, keepdims=True)).astype(np.float32)
        arrays[f"idx{k}"] = m.indices.astype(np.uint32)
        mat = scene.materials[inst.material]
        meshes.append(
            {
                "name": inst.name,
                "material": inst.material,
                "triangles": int(m.triangle_count),
                "diffuse": [float(x) for x in mat.diffuse],
                "specular": [float(x) for x in mat.specular],
                "shininess": float(mat.shininess),
            }
        )
    np.savez(out_dir / "scene.npz", **arrays)
    triangles = sum(m["triangles"] for m in meshes)
    meta = {
        "size": list(SIZE),
        "samples": 1,
        "camera": CAMERA,
        "ambient": AMBIENT,
        "background": BACKGROUND,
        "meshes": meshes,
        "triangles": triangles,
        "lights": LIGHTS,
        "configs": CONFIGS,
        "shadow_map_size": SHADOW_MAP_SIZE,
        "vtk_unsupported_reason": VTK_UNSUPPORTED,
        # World bounds (for fitting directional shadow frusta in the peers).
        "bounds": [
            np.min([a.min(axis=0) for key, a in arrays.items() if key.startswith("pos")], axis=0).tolist(),
            np.max([a.max(axis=0) for key, a in arrays.items() if key.startswith("pos")], axis=0).tolist(),
        ],
    }
    (out_dir / "scene.json").write_text(json.dumps(meta, indent=1))
    return meta


def main(argv: list[str]) -> int:
    out = Path(argv[1]) if len(argv) > 1 else HERE / "out" / "export"
    meta = export(out)
    for m in meta["meshes"]:
        print(f"{m['name']:10s} {m['triangles']:6d}")
    print(f"{len(meta['meshes'])} meshes, {meta['triangles']} triangles -> {out}")
    return 0 if meta["triangles"] == TRIANGLES else 1


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parent.parent))
    sys.exit(main(sys.argv))
