"""A model file's parts from headers only (``glrender validate``): the structure checked, nothing decoded. No GL.

`read_model(path, headers_only=True)` (model_scene.py) builds the same parts
as a full read, with these in place of decoded data:

- a glTF primitive is a `MeshHeader` (`primitive_header`): its JSON, its
  accessors' extents within their buffer views and its indices' range are
  checked as a full read checks them, the counts taken from the accessors and
  the bounding sphere from the positions' extent, without converting any array;
- a glTF image is a `TextureHeader` (`image_header_size`): its width and height
  from the image's header (Pillow reads only the header until ``load()``),
  refused beyond MAX_IMAGE_FILE_TEXELS like a decoded one; an image file next
  to a .gltf is confined and checked to be a regular file, never read whole;
- an OBJ is one `MeshHeader` per ``usemtl`` group (`obj_header_parts`): faces
  counted from its lines (a polygon of n corners: n - 2 triangles), its MTL
  files parsed (their textures are files, sized from their headers by the
  budget); its extent is not read: a unit sphere at the origin stands in for
  the framing camera (a valid camera, not the one a render would frame with).

Such parts are for checking (the budget, the bounds), not for rendering.
"""

from __future__ import annotations

import base64
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .geometry import MeshLoadError
from .gltf_reader import GltfDocument, GltfError
from .limits import MAX_ASSET_FILE_BYTES, MAX_IMAGE_FILE_TEXELS, format_bytes
from .mesh_files import MeshHeader, mesh_source
from .model_parts import ModelParts, Placement
from .obj_materials import obj_libraries
from .safe_files import FileRefused, check_regular
from .scene import Material, TextureSpec

_DRAWN_ATTRIBUTES = ("POSITION", "NORMAL", "TANGENT", "COLOR_0")


@dataclass
class TextureHeader(TextureSpec):
    """A model's texture known by its size only (`header_size`: width, height)."""

    header_size: tuple = (0, 0)


def _image_source(doc: GltfDocument, index: int, where: str):
    """What Pillow opens for images[index]: the bytes of an embedded or data-URI image, or the path
    of an image file (confined, regular, within the size cap; not read here)."""
    images = doc.json.get("images", [])
    image = images[index] if isinstance(index, int) and 0 <= index < len(images) else None
    if not isinstance(image, dict):
        raise GltfError(f"{where}: no images[{index}]")
    if "bufferView" in image:
        return io.BytesIO(doc.buffer_view(image["bufferView"], where)[0])
    uri = image.get("uri")
    if not isinstance(uri, str):
        raise GltfError(f"{where}: neither bufferView nor uri")
    if uri.startswith("data:"):
        try:
            return io.BytesIO(base64.b64decode(uri.split(",", 1)[1]))
        except (IndexError, ValueError):
            raise GltfError(f"{where}.uri: bad data URI") from None
    path = doc.uri_path(uri, where)
    problem = check_regular(path)
    if problem is None and path.stat().st_size > MAX_ASSET_FILE_BYTES:
        problem = f"file too large (the limit is {format_bytes(MAX_ASSET_FILE_BYTES)})"
    if problem is not None:
        raise GltfError(f"{where}.uri: {problem}")
    return path


def image_header_size(doc: GltfDocument, index: int, where: str) -> tuple[int, int]:
    """(width, height) of images[index] from its header; GltfError for an unreadable or oversized one."""
    from PIL import Image

    source = _image_source(doc, index, where)
    try:
        with Image.open(source) as opened:  # the header only: nothing decoded before load()
            width, height = opened.size
    except Image.DecompressionBombError as exc:  # Pillow's own bound, far above ours
        limit = f"the limit is {MAX_IMAGE_FILE_TEXELS} texels"
        raise GltfError(f"{where}: the image is too large ({limit}): {exc}") from None
    except Exception as exc:  # noqa: BLE001 -- Pillow raises many types for bad data
        raise GltfError(f"{where}: cannot read image header: {exc}") from None
    if width * height > MAX_IMAGE_FILE_TEXELS:
        raise GltfError(f"{where}: a {width}x{height} image is too large (the limit is {MAX_IMAGE_FILE_TEXELS} texels)")
    return width, height


def primitive_header(doc: GltfDocument, mesh: int, k: int, name: str, crease_angle: float | None) -> MeshHeader:
    """A glTF primitive's counts and bounding sphere, checked as `GltfDocument.primitive` checks it."""
    prim, where = doc.primitive_spec(mesh, k)
    attrs = prim["attributes"]
    names = [n for n in attrs if n in _DRAWN_ATTRIBUTES or n.startswith("TEXCOORD_")]
    views = {n: doc.accessor_view(attrs[n], f"{where}.attributes.{n}") for n in names}
    acc, positions = views["POSITION"]
    count = int(acc["count"])
    if "indices" in prim:
        index_acc, index_view = doc.accessor_view(prim["indices"], f"{where}.indices")
        corners = index_view.size if index_view is not None else int(index_acc["count"])
        lowest, highest = (0, 0) if index_view is None or not corners else (index_view.min(), index_view.max())
    else:
        corners, lowest, highest = count, 0, max(count - 1, 0)
    if corners % 3 or (corners and (lowest < 0 or highest >= count)):
        raise GltfError(f"{where}.indices: not a triangle list within the {count} vertices")
    triangles = corners // 3
    remade = "NORMAL" not in attrs or crease_angle is not None  # a vertex per corner (model_scene)
    center, radius = np.zeros(3), 0.0
    if positions is not None and count and positions.dtype.kind == "f":
        lo, hi = positions.min(axis=0).astype(np.float64), positions.max(axis=0).astype(np.float64)
        center, radius = (lo + hi) / 2.0, float(np.linalg.norm(hi - lo)) / 2.0
    return MeshHeader(name, triangles, 3 * triangles if remade else count, center, radius)


def _obj_groups(data: bytes) -> tuple[dict, int]:
    """(``usemtl`` name or None -> triangles, vertices) from an OBJ's lines."""
    groups: dict = {}
    current, vertices = None, 0
    for line in data.splitlines():
        if line.startswith(b"v "):
            vertices += 1
        elif line.startswith(b"f "):
            groups[current] = groups.get(current, 0) + max(len(line.split()) - 3, 0)
        elif line.startswith(b"usemtl"):
            words = line.split(None, 1)
            current = words[1].strip().decode("utf-8", errors="replace") if len(words) > 1 else None
    return groups, vertices


def obj_header_parts(path: Path, prefix: str, crease_angle: float | None) -> ModelParts:
    """An OBJ's parts by ``usemtl`` group, counted from its lines (see the module doc)."""
    parts = ModelParts()
    try:
        data, _file_type, _resolver = mesh_source(path)
    except (FileRefused, OSError) as exc:
        raise MeshLoadError(f"cannot read mesh file: {getattr(exc, 'strerror', None) or exc}") from None
    mtl = obj_libraries(path, data, prefix, parts.textures)
    groups, vertices = _obj_groups(data)
    for group, triangles in groups.items():
        if not triangles:
            continue
        material = mtl.get(group) if group else None
        if material is None:
            material = Material(f"{prefix}obj default")
        parts.materials[material.name] = material
        name = f"{prefix}{group or 'mesh'}"
        corners = 3 * triangles
        count = corners if crease_angle is not None else min(vertices, corners)
        parts.meshes[name] = MeshHeader(name, triangles, count, np.zeros(3), 1.0)
        parts.placements.append(Placement(name, name, material.name, np.identity(4)))
    return parts
