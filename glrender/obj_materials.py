"""OBJ files with their MTL materials -> model parts (one mesh per material). No GL.

Geometry comes through trimesh (one geometry per ``usemtl``); the MTL file is
read here. An MTL material becomes a ``blinn-phong`` material:

=============  ===========================================================
MTL            glrender
=============  ===========================================================
``Kd``         ``diffuse`` (default 0.8 grey)
``Ks``         ``specular`` (default 0)
``Ns``         ``shininess`` (default 32)
``map_Kd``     ``diffuse_map`` (a file texture, sRGB)
``map_Bump``,  ``normal_map`` (linear; a grey image is a height map through
``bump``       the paper's Equation 1 with ``-bm`` as ``bump_scale``)
``d`` / ``Tr`` ``opacity`` (``Tr`` = 1 - d); below 1 the material is
               ``alpha_mode: "blend"``
=============  ===========================================================
"""

from __future__ import annotations

import io
import logging
import shlex
from pathlib import Path

import numpy as np

from .geometry import MeshData, MeshLoadError
from .limits import MAX_MESH_FILE_BYTES
from .mesh_files import mesh_source
from .model_parts import ModelParts, Placement, crease_normals
from .safe_files import FileRefused, confined, read_regular
from .scene import Material, TextureSpec


def _text(path: Path) -> str:
    """A regular file of at most the mesh cap, as text (MeshLoadError otherwise)."""
    try:
        return read_regular(path, MAX_MESH_FILE_BYTES).decode("utf-8", errors="replace")
    except (FileRefused, OSError) as exc:
        raise MeshLoadError(f"{path.name}: {getattr(exc, 'strerror', None) or exc}") from None


def _inside(folder: Path, name: str) -> Path:
    """`name` in `folder` (the OBJ's), never outside it (MeshLoadError)."""
    try:
        return confined(folder, name)
    except FileRefused as exc:
        raise MeshLoadError(str(exc)) from None


def parse_mtl(path: Path, prefix: str, textures: dict) -> dict[str, Material]:
    """The materials of an MTL file by their MTL name; texture files join `textures`."""
    materials: dict[str, Material] = {}
    current: Material | None = None
    for number, line in enumerate(_text(path).splitlines(), 1):
        words = line.split("#", 1)[0].split()
        if not words:
            continue
        key, args = words[0], words[1:]
        try:
            if key == "newmtl":
                name = " ".join(args)
                current = materials[name] = Material(f"{prefix}{name}", specular=(0.0, 0.0, 0.0))
            elif current is None:
                continue
            elif key in ("Kd", "Ks"):
                rgb = tuple(float(x) for x in (args * 3)[:3])
                setattr(current, "diffuse" if key == "Kd" else "specular", rgb)
            elif key == "Ns":
                current.shininess = float(args[0])
            elif key in ("d", "Tr"):
                value = float(args[-1])
                current.opacity = value if key == "d" else 1.0 - value
                current.alpha_mode = "blend" if current.opacity < 1.0 else "opaque"
            elif key.lower() in ("map_kd", "map_bump", "bump"):
                _texture(current, key.lower(), args, path.parent, prefix, textures)
        except (ValueError, IndexError):
            raise MeshLoadError(f"{path.name} line {number}: cannot read {key!r} ({line.strip()!r})") from None
    return materials


def _texture(material: Material, key: str, args: list, folder: Path, prefix: str, textures: dict) -> None:
    words = shlex.split(" ".join(args))
    scale = 1.0
    if "-bm" in words:
        at = words.index("-bm")
        scale = float(words[at + 1])
        del words[at : at + 2]
    file = _inside(folder, words[-1])
    if not file.is_file():
        raise MeshLoadError(f"texture file {file} not found")
    colour = key == "map_kd"
    name = f"{prefix}{file.name}:{'srgb' if colour else 'linear'}"
    textures.setdefault(name, TextureSpec(name, file=file, srgb=colour))
    if colour:
        material.diffuse_map = name
    else:
        material.normal_map, material.bump_scale = name, scale


def obj_libraries(path: Path, data: bytes, prefix: str, textures: dict) -> dict[str, Material]:
    """The materials of an OBJ's ``mtllib`` files (confined to its folder); their textures join `textures`."""
    mtl: dict[str, Material] = {}
    for line in data.decode("utf-8", errors="replace").splitlines():
        if line.startswith("mtllib"):
            lib = _inside(path.parent, line.split(None, 1)[1].strip())
            if lib.exists():  # a missing library is common and harmless; a FIFO or folder is refused
                mtl.update(parse_mtl(lib, prefix, textures))
    return mtl


def obj_parts(path: Path, prefix: str, crease_angle: float | None) -> ModelParts:
    import trimesh

    parts = ModelParts()
    try:  # the bytes trimesh parses, and a resolver that keeps the MTL in the OBJ's folder
        data, file_type, resolver = mesh_source(path)
    except (FileRefused, OSError) as exc:
        raise MeshLoadError(f"cannot read mesh file: {getattr(exc, 'strerror', None) or exc}") from None
    mtl = obj_libraries(path, data, prefix, parts.textures)
    log = logging.getLogger("trimesh")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        loaded = trimesh.load(io.BytesIO(data), file_type=file_type, resolver=resolver, process=False)
    except Exception as exc:  # noqa: BLE001 -- trimesh raises many types for bad files
        raise MeshLoadError(f"cannot read mesh file: {exc}") from None
    finally:
        log.setLevel(level)
    geometries = loaded.geometry if isinstance(loaded, trimesh.Scene) else {"mesh": loaded}
    for key, geometry in geometries.items():
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        material_name = getattr(getattr(geometry.visual, "material", None), "name", None)
        material = mtl.get(material_name) if material_name else None
        if material is None:
            material = Material(f"{prefix}obj default")
        parts.materials[material.name] = material
        uv = getattr(geometry.visual, "uv", None)
        uvs = np.asarray(uv) if uv is not None and len(uv) == len(geometry.vertices) else None
        positions, indices = np.asarray(geometry.vertices), np.asarray(geometry.faces)
        normals = np.asarray(geometry.vertex_normals)
        if crease_angle is not None:
            corner, normals = crease_normals(positions, indices, crease_angle)
            positions, uvs = positions[corner], None if uvs is None else uvs[corner]
            indices = np.arange(len(corner)).reshape(-1, 3)
        name = f"{prefix}{key}"
        parts.meshes[name] = MeshData(name, positions, normals, indices, uvs)
        parts.placements.append(Placement(name, name, material.name, np.identity(4)))
    return parts
