"""Model files built by the tests: trimesh writes GLB/OBJ; small glTF documents are written by hand
where trimesh cannot say it (several primitives in one mesh, KHR_lights_punctual, cameras)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image
from trimesh.visual import ColorVisuals, TextureVisuals
from trimesh.visual.material import PBRMaterial

# A 2 x 2 quad in the XY plane facing +Z; trimesh's UVs are v up (its exporter flips them for glTF).
QUAD_POSITIONS = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], dtype=np.float64)
QUAD_FACES = np.array([[0, 1, 2], [0, 2, 3]])
QUAD_UV = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float64)

# Looking at the quad head on: every pixel sees it; one directional light along the view.
HEAD_ON = [
    "settings.width=48",
    "settings.height=48",
    "settings.ambient=[0, 0, 0]",
    "camera.position=[0, 0, 3]",
    "camera.target=[0, 0, 0]",
    "camera.fov_y=30",
    "nodes[0].light.direction=[0, 0, -1]",
    "nodes[0].light.shadows=none",
]


def image(pixels) -> Image.Image:
    pixels = np.asarray(pixels, dtype=np.uint8)
    return Image.fromarray(pixels, "RGBA" if pixels.shape[-1] == 4 else "RGB")


def quad(material=None, colors=None) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(QUAD_POSITIONS, QUAD_FACES, vertex_normals=np.tile([0, 0, 1.0], (4, 1)), process=False)
    if colors is not None:
        mesh.visual = ColorVisuals(mesh, vertex_colors=np.asarray(colors, dtype=np.uint8))
    else:
        mesh.visual = TextureVisuals(uv=QUAD_UV, material=material or PBRMaterial())
    return mesh


def write_quad_glb(path: Path, material=None, colors=None, edit=None) -> Path:
    """A GLB of the quad; `edit(document)` changes its JSON before it is written."""
    scene = trimesh.Scene()
    scene.add_geometry(quad(material, colors), node_name="quad")
    Path(path).write_bytes(scene.export(file_type="glb"))
    if edit is not None:
        edit_glb(path, edit)
    return Path(path)


def edit_glb(path: Path, edit) -> None:
    blob = Path(path).read_bytes()
    json_length = struct.unpack_from("<I", blob, 12)[0]
    document = json.loads(blob[20 : 20 + json_length])
    rest = blob[20 + json_length :]
    edit(document)
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    Path(path).write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)


def write_gltf(
    path: Path, primitives: list, materials: list, nodes_extra=(), extensions=None, cameras=None, images=()
) -> Path:
    """A .gltf with one mesh of `primitives` [(positions, normals or None, indices, material[, attributes])],
    its buffer in a .bin beside it; `nodes_extra` are more nodes for the scene."""
    blob = bytearray()
    views, accessors, prims = [], [], []

    def add(array, component, kind, target=None):
        data = np.ascontiguousarray(array).tobytes()
        views.append(
            {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), **({"target": target} if target else {})}
        )
        blob.extend(data + b"\0" * (-len(data) % 4))
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": len(array), "type": kind}
        if kind == "VEC3" and component == 5126:
            acc.update(min=np.min(array, 0).tolist(), max=np.max(array, 0).tolist())
        accessors.append(acc)
        return len(accessors) - 1

    for positions, normals, indices, material, *more in primitives:
        attributes = {"POSITION": add(np.asarray(positions, np.float32), 5126, "VEC3", 34962)}
        if normals is not None:
            attributes["NORMAL"] = add(np.asarray(normals, np.float32), 5126, "VEC3", 34962)
        for name, values in (more[0] if more else {}).items():  # e.g. TEXCOORD_0, TANGENT
            values = np.asarray(values, np.float32)
            attributes[name] = add(values, 5126, f"VEC{values.shape[1]}", 34962)
        prim = {"attributes": attributes, "indices": add(np.asarray(indices, np.uint32).ravel(), 5125, "SCALAR")}
        if material is not None:
            prim["material"] = material
        prims.append(prim)
    image_items = []
    for png in images:  # PNG bytes, in the buffer; texture k samples image k
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(png)})
        blob.extend(png + b"\0" * (-len(png) % 4))
        image_items.append({"bufferView": len(views) - 1, "mimeType": "image/png"})
    path = Path(path)
    path.with_suffix(".bin").write_bytes(bytes(blob))
    nodes = [{"name": "model", "mesh": 0}, *nodes_extra]
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": [{"primitives": prims}],
        "materials": materials,
        "buffers": [{"uri": path.with_suffix(".bin").name, "byteLength": len(blob)}],
        "bufferViews": views,
        "accessors": accessors,
    }
    if extensions:
        document["extensions"] = extensions
        document["extensionsUsed"] = list(extensions)
    if cameras:
        document["cameras"] = cameras
    if image_items:
        document["images"] = image_items
        document["textures"] = [{"source": k} for k in range(len(image_items))]
    path.write_text(json.dumps(document))
    return path
