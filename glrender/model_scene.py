"""A model file (glTF 2.0, GLB, OBJ + MTL) as a scene: its meshes, materials, camera and lights.

`read_model` gives the file's parts (one mesh and material per primitive, placed
by the file's node tree); `scene_data` the scene-file JSON of what can be
overridden with ``--set`` (settings, camera, lights; docs/scene-format.md,
"A model file as a scene"); `attach` adds the parts to the loaded scene.

Defaults, for a file without them:

- camera: looks at the centre of the model's bounding sphere from the
  direction ``normalize(0, 0.5, 1)`` (in front, 26.6 degrees above), field of
  view 45 degrees, at the distance where the sphere just fills the smaller
  field of view (``r / sin(fov / 2)``); near ``distance / 100``, far
  ``distance + 4 r``.
- lights: one key directional light travelling along
  ``-normalize(-1, 2, 1.5)`` (from the upper left front), intensity 1.0,
  white, with a shadow map (pcf3); ambient 0.2 (``settings.ambient``).

A mesh without normals gets flat normals (glTF's rule), or normals smoothed
across edges whose faces meet at less than `crease_angle` degrees.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .geometry import MeshData
from .gltf_materials import MaterialImporter, camera_of, gltf_uvs, punctual_light, uv_set_and_transform
from .gltf_reader import GltfDocument, GltfError
from .mesh_files import MeshHeader
from .model_headers import obj_header_parts, primitive_header
from .model_parts import ModelParts, Placement, crease_normals
from .obj_materials import obj_parts
from .scene import Camera, Instance, Scene, world_bounding_sphere

MODEL_SUFFIXES = (".glb", ".gltf", ".obj")
FRAMING_FOV = 45.0
FRAMING_DIRECTION = (0.0, 0.5, 1.0)  # from the centre towards the camera
KEY_LIGHT_DIRECTION = (1.0, -2.0, -1.5)  # travel direction, normalised
DEFAULT_AMBIENT = 0.2
Z_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], dtype=np.float64)  # z -> y


def is_model_file(path) -> bool:
    return Path(path).suffix.lower() in MODEL_SUFFIXES


def read_model(
    path, prefix: str = "", up: str = "y", crease_angle: float | None = None, headers_only: bool = False
) -> ModelParts:
    """The parts of a model file; raises GltfError (or MeshLoadError for OBJ) with the place.
    `headers_only` (``glrender validate``): checked, counted and sized, nothing decoded (model_headers.py)."""
    path = Path(path)
    if path.suffix.lower() == ".obj":
        parts = (obj_header_parts if headers_only else obj_parts)(path, prefix, crease_angle)
    else:
        parts = gltf_parts(GltfDocument(path), prefix, crease_angle, headers_only)
    if not parts.placements:
        raise GltfError("the file places no triangles in its scene")
    if up == "z":
        for p in parts.placements:
            p.world = Z_UP @ p.world
        for camera in parts.cameras:
            camera.position, camera.target, camera.up = (
                tuple(Z_UP[:3, :3] @ np.asarray(v, dtype=np.float64))
                for v in (camera.position, camera.target, camera.up)
            )
        for node in parts.light_nodes:
            for key, where in (("translation", node), ("direction", node["light"])):
                if key in where:
                    where[key] = [float(x) for x in Z_UP[:3, :3] @ where[key]]
    return parts


# --------------------------------------------------------------------------- glTF


def gltf_parts(doc: GltfDocument, prefix: str, crease_angle: float | None, headers_only: bool = False) -> ModelParts:
    importer = MaterialImporter(doc, prefix, headers_only)
    parts = ModelParts(textures=importer.textures, materials=importer.materials)
    nodes = doc.json.get("nodes", [])
    for index, world in doc.node_worlds():
        node = nodes[index]
        label = node.get("name") or f"node{index}"
        if "camera" in node:
            camera = camera_of(doc, node, world)
            if camera is not None:
                parts.cameras.append(camera)
        light = node.get("extensions", {}).get("KHR_lights_punctual", {}).get("light")
        if light is not None:
            parts.light_nodes.append(punctual_light(doc, light, world, f"{prefix}{label} light"))
        if "mesh" not in node:
            continue
        mirrored = np.linalg.det(world[:3, :3]) < 0.0
        for k, _ in enumerate(doc.json["meshes"][node["mesh"]].get("primitives", [])):
            mesh_name = f"{prefix}mesh{node['mesh']}.{k}" + (" mirrored" if mirrored else "")
            if mesh_name not in parts.meshes and headers_only:
                parts.meshes[mesh_name] = primitive_header(doc, node["mesh"], k, mesh_name, crease_angle)
            elif mesh_name not in parts.meshes:
                prim = doc.primitive(node["mesh"], k)
                parts.meshes[mesh_name] = _primitive_mesh(doc, prim, mesh_name, mirrored, crease_angle)
            prim_spec = doc.json["meshes"][node["mesh"]]["primitives"][k]
            material = importer.material(prim_spec.get("material"), "COLOR_0" in prim_spec["attributes"])
            parts.placements.append(Placement(f"{prefix}{label}/{k}", mesh_name, material, world))
    return parts


def _primitive_mesh(doc, prim, name: str, mirrored: bool, crease_angle: float | None) -> MeshData:
    uv_set, transform = uv_set_and_transform(doc, prim.material)
    uv = prim.uvs.get(uv_set)
    uvs = None if uv is None else gltf_uvs(uv, transform)
    indices = prim.indices[:, ::-1] if mirrored else prim.indices  # glTF: det < 0 flips the winding
    positions, normals, colors, tangents = prim.positions, prim.normals, prim.colors, prim.tangents
    if normals is None or crease_angle is not None:
        corner, normals = crease_normals(positions, indices, 0.0 if crease_angle is None else crease_angle)
        positions = positions[corner]
        uvs, colors, tangents = (None if a is None else a[corner] for a in (uvs, colors, tangents))
        indices = np.arange(len(corner)).reshape(-1, 3)
    return MeshData(name, positions, normals, indices, uvs, colors=colors, tangents=tangents)


def oriented_mesh(mesh: MeshData, up: str, crease_angle: float | None) -> MeshData:
    """A scene file's mesh turned Z-up -> Y-up (`up` "z") and its normals remade at `crease_angle`."""
    if up == "y" and crease_angle is None:
        return mesh
    positions, normals, uvs, indices = mesh.positions, mesh.normals, mesh.uvs, mesh.indices
    if crease_angle is not None:
        corner, normals = crease_normals(positions.astype(np.float64), indices, crease_angle)
        positions, uvs = positions[corner], None if uvs is None else uvs[corner]
        indices = np.arange(len(corner)).reshape(-1, 3)
    if up == "z":
        positions, normals = positions @ Z_UP[:3, :3].T, normals @ Z_UP[:3, :3].T
    return MeshData(mesh.name, positions, normals, indices, uvs)


# --------------------------------------------------------------------------- the scene around it


def model_bounds(parts: ModelParts) -> tuple[np.ndarray, float]:
    """The centre and radius of a sphere around every placed mesh (world corners)."""
    corners = []
    for p in parts.placements:
        mesh = parts.meshes[p.mesh]
        if isinstance(mesh, MeshHeader):  # headers only: the bounding sphere's box
            lo, hi = mesh.sphere_center - mesh.sphere_radius, mesh.sphere_center + mesh.sphere_radius
        else:
            lo, hi = mesh.positions.min(axis=0), mesh.positions.max(axis=0)
        box = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        corners.append((box @ p.world.T)[:, :3])
    points = np.concatenate(corners)
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = (lo + hi) / 2.0
    return center, max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-6)


def framing_camera(center: np.ndarray, radius: float, aspect: float = 4.0 / 3.0) -> dict:
    """The documented default camera (module docstring) as scene-file JSON."""
    half = math.radians(FRAMING_FOV) / 2.0
    half_min = min(half, math.atan(math.tan(half) * aspect))
    distance = radius / math.sin(half_min)
    direction = np.asarray(FRAMING_DIRECTION) / np.linalg.norm(FRAMING_DIRECTION)
    return {
        "position": [float(x) for x in center + direction * distance],
        "target": [float(x) for x in center],
        "up": [0.0, 1.0, 0.0],
        "fov_y": FRAMING_FOV,
        "near": distance / 100.0,
        "far": distance + 4.0 * radius,
    }


def default_rig() -> list[dict]:
    """The documented default lights (module docstring) as scene-file light nodes."""
    direction = np.asarray(KEY_LIGHT_DIRECTION) / np.linalg.norm(KEY_LIGHT_DIRECTION)
    return [
        {
            "name": "key light",
            "light": {
                "type": "directional",
                "direction": [float(x) for x in direction],
                "intensity": 1.0,
                "shadows": "map",
            },
        }
    ]


def camera_json(camera: Camera) -> dict:
    return {
        "position": list(map(float, camera.position)),
        "target": list(map(float, camera.target)),
        "up": list(map(float, camera.up)),
        "fov_y": float(camera.fov_y),
        "near": float(camera.near),
        "far": "infinite" if math.isinf(camera.far) else float(camera.far),
    }


def scene_data(parts: ModelParts, width: int = 640, height: int = 480) -> dict[str, Any]:
    """The scene-file JSON of a model's settings, camera and lights (overridable with --set)."""
    center, radius = model_bounds(parts)
    camera = camera_json(parts.cameras[0]) if parts.cameras else framing_camera(center, radius, width / height)
    settings: dict[str, Any] = {"width": width, "height": height, "ambient": [DEFAULT_AMBIENT] * 3}
    if parts.light_nodes:  # KHR_lights_punctual: candela and lux
        settings.update(ambient=[0.05] * 3, light_units="physical")
    return {
        "format": "glrender-scene/1",
        "settings": settings,
        "camera": camera,
        "nodes": parts.light_nodes or default_rig(),
    }


def instances(parts: ModelParts, parent: np.ndarray, path: str = "", **flags) -> list[Instance]:
    """The model's placements under `parent` as scene instances."""
    out = []
    for p in parts.placements:
        world = parent @ p.world
        center, radius = world_bounding_sphere(parts.meshes[p.mesh], world)
        out.append(
            Instance(p.name, p.mesh, p.material, world, path=path, sphere_center=center, sphere_radius=radius, **flags)
        )
    return out


def attach(scene: Scene, parts: ModelParts) -> Scene:
    """Add a model's meshes, materials, textures and instances to `scene` (in place)."""
    scene.meshes.update(parts.meshes)
    scene.materials.update(parts.materials)
    scene.textures.update(parts.textures)
    scene.instances.extend(instances(parts, np.identity(4)))
    return scene
