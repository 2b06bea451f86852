"""A glTF 2.0 file (.gltf with its buffers, or .glb) -> its JSON, accessors and images. No GL.

Only what glrender draws is read: triangle primitives (mode 4, indexed or
not), their POSITION, NORMAL, TANGENT, TEXCOORD_n and COLOR_0 attributes
(float or normalized integer components), the node tree, images (embedded in
the GLB's binary chunk, a data URI or a file next to the .gltf) and the
document's JSON for materials, samplers, cameras and KHR_lights_punctual.
Sparse accessors are not supported. Errors raise :class:`GltfError` naming
the place in the document ("meshes[0].primitives[1].attributes.POSITION").
"""

from __future__ import annotations

import base64
import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .limits import MAX_ASSET_FILE_BYTES, MAX_MESH_FILE_BYTES
from .safe_files import FileRefused, confined, read_regular

_COMPONENTS: dict[Any, Any] = {
    5120: np.int8,
    5121: np.uint8,
    5122: np.int16,
    5123: np.uint16,
    5125: np.uint32,
    5126: np.float32,
}
_COUNTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = 0x46546C67, 0x4E4F534A, 0x004E4942


class GltfError(Exception):
    """A glTF document that glrender cannot read; the message names the place."""


@dataclass
class GltfPrimitive:
    positions: np.ndarray  # (N, 3) float
    indices: np.ndarray  # (M, 3) uint32
    normals: np.ndarray | None
    tangents: np.ndarray | None  # (N, 4): xyz, w handedness
    uvs: dict  # set index -> (N, 2) in glTF's convention (v down the image)
    colors: np.ndarray | None  # (N, 4) linear RGBA
    material: int | None
    path: str


class GltfDocument:
    """A parsed glTF file: `json`, `primitive(mesh, k)`, `image_bytes(i)`, `node_worlds()`."""

    def __init__(self, path: Path):
        self.path = Path(path)
        try:
            blob = read_regular(self.path, MAX_MESH_FILE_BYTES)  # regular files only, size cap
        except FileRefused as exc:
            raise GltfError(str(exc)) from None
        self.binary: bytes | None = None
        if blob[:4] == b"glTF":
            self.json = self._parse_glb(blob)
        else:
            try:
                self.json = json.loads(blob.decode("utf-8-sig"))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise GltfError(f"not a glTF file (invalid JSON: {exc})") from None
        if not isinstance(self.json, dict) or not str(self.json.get("asset", {}).get("version", "")).startswith("2"):
            raise GltfError("asset.version: only glTF 2.0 is supported")
        self._buffers: dict[int, bytes] = {}

    def _parse_glb(self, blob: bytes) -> Any:
        if len(blob) < 20:
            raise GltfError("truncated GLB header")
        magic, version, length = struct.unpack_from("<III", blob, 0)
        if magic != _GLB_MAGIC or version != 2:
            raise GltfError(f"GLB version {version}: only version 2 is supported")
        pos, document = 12, None
        while pos + 8 <= min(length, len(blob)):
            size, kind = struct.unpack_from("<II", blob, pos)
            chunk = blob[pos + 8 : pos + 8 + size]
            if kind == _JSON_CHUNK:
                document = json.loads(chunk.decode("utf-8"))
            elif kind == _BIN_CHUNK and self.binary is None:
                self.binary = chunk
            pos += 8 + size
        if document is None:
            raise GltfError("GLB has no JSON chunk")
        return document

    # -- buffers and accessors -----------------------------------------------------------
    def _uri_bytes(self, uri: str, where: str) -> bytes:
        if uri.startswith("data:"):
            try:
                return base64.b64decode(uri.split(",", 1)[1])
            except (IndexError, ValueError):
                raise GltfError(f"{where}.uri: bad data URI") from None
        target = self.uri_path(uri, where)
        try:
            return read_regular(target, MAX_ASSET_FILE_BYTES)
        except FileRefused as exc:
            raise GltfError(f"{where}.uri: {exc}") from None
        except OSError as exc:
            raise GltfError(f"{where}.uri: cannot read {target}: {exc.strerror or exc}") from None

    def uri_path(self, uri: str, where: str) -> Path:
        """The file a (non-data) URI names, confined to the model's folder (GltfError otherwise)."""
        from urllib.parse import unquote

        folder = self.path.parent.resolve()
        try:
            target = confined(folder, unquote(uri), allow_outside=True)
        except FileRefused as exc:
            raise GltfError(f"{where}.uri: {exc}") from None
        if not target.is_relative_to(folder):
            raise GltfError(f"{where}.uri: {uri!r} is outside the model's folder")
        return target

    def buffer(self, index: int) -> bytes:
        data = self._buffers.get(index)
        if data is None:
            spec = self._item("buffers", index, "buffer")
            if "uri" in spec:
                data = self._uri_bytes(spec["uri"], f"buffers[{index}]")
            elif self.binary is not None:
                data = self.binary
            else:
                raise GltfError(f"buffers[{index}]: no uri and no GLB binary chunk")
            self._buffers[index] = data
        return data

    def _item(self, section: str, index: Any, where: str) -> dict:
        items = self.json.get(section, [])
        if not isinstance(index, int) or not 0 <= index < len(items):
            raise GltfError(f"{where}: no {section}[{index}]")
        return items[index]

    def buffer_view(self, index: int, where: str) -> tuple[bytes, int, int | None]:
        """(bytes of the view, its length, byteStride or None)."""
        view = self._item("bufferViews", index, where)
        data = self.buffer(view.get("buffer", 0))
        start = view.get("byteOffset", 0)
        length = view["byteLength"]
        if start + length > len(data):
            raise GltfError(f"bufferViews[{index}]: runs past the end of its buffer")
        return data[start : start + length], length, view.get("byteStride")

    def accessor_view(self, index: int, where: str) -> tuple[dict, np.ndarray | None]:
        """(the accessor's JSON, its elements as a view of the buffer's bytes, nothing copied or
        converted; None without a bufferView: all zeros), its extent checked."""
        acc = self._item("accessors", index, where)
        if "sparse" in acc:
            raise GltfError(f"accessors[{index}]: sparse accessors are not supported")
        dtype: np.dtype[Any] = np.dtype(_COMPONENTS.get(acc.get("componentType"), np.float32)).newbyteorder("<")
        comps = _COUNTS.get(str(acc.get("type")), 1)
        count = int(acc["count"])
        if "bufferView" not in acc:
            return acc, None
        data, _length, stride = self.buffer_view(acc["bufferView"], f"accessors[{index}]")
        offset = acc.get("byteOffset", 0)
        item = dtype.itemsize * comps
        stride = stride or item
        if count and offset + stride * (count - 1) + item > len(data):
            raise GltfError(f"accessors[{index}]: runs past the end of its bufferView")
        view = np.ndarray((count, comps), dtype=dtype, buffer=data, offset=offset, strides=(stride, dtype.itemsize))
        return acc, view

    def accessor(self, index: int, where: str) -> np.ndarray:
        """An accessor as a float64 (or integer, for indices) array (count, components)."""
        acc, raw = self.accessor_view(index, where)
        if raw is None:
            return np.zeros((int(acc["count"]), _COUNTS.get(str(acc.get("type")), 1)))
        dtype = raw.dtype
        if acc.get("normalized") and dtype.kind in "iu":
            peak = float(np.iinfo(dtype).max)
            return np.maximum(raw.astype(np.float64) / peak, -1.0)
        return raw.astype(np.float64) if dtype.kind == "f" else raw.copy()

    # -- meshes ---------------------------------------------------------------------------
    def primitive_spec(self, mesh: int, k: int) -> tuple[dict, str]:
        """(a primitive's JSON, its place), checked to be one glrender draws."""
        where = f"meshes[{mesh}].primitives[{k}]"
        prim = self._item("meshes", mesh, where)["primitives"][k]
        if prim.get("mode", 4) != 4:
            raise GltfError(f"{where}.mode: only triangles (4) are drawn, got {prim['mode']}")
        if "extensions" in prim and "KHR_draco_mesh_compression" in prim["extensions"]:
            raise GltfError(f"{where}: Draco-compressed meshes are not supported")
        if "POSITION" not in prim.get("attributes", {}):
            raise GltfError(f"{where}.attributes: no POSITION")
        return prim, where

    def primitive(self, mesh: int, k: int) -> GltfPrimitive:
        prim, where = self.primitive_spec(mesh, k)
        attrs = prim["attributes"]

        def attribute(name):
            return self.accessor(attrs[name], f"{where}.attributes.{name}") if name in attrs else None

        positions = attribute("POSITION")
        count = len(positions)
        if "indices" in prim:
            flat = self.accessor(prim["indices"], f"{where}.indices").reshape(-1).astype(np.int64)
        else:
            flat = np.arange(count, dtype=np.int64)
        if len(flat) % 3 or (len(flat) and (flat.min() < 0 or flat.max() >= count)):
            raise GltfError(f"{where}.indices: not a triangle list within the {count} vertices")
        colors = attribute("COLOR_0")
        if colors is not None and colors.shape[1] == 3:
            colors = np.concatenate([colors, np.ones((count, 1))], axis=1)
        uvs = {int(n.split("_")[1]): attribute(n) for n in attrs if n.startswith("TEXCOORD_")}
        return GltfPrimitive(
            positions,
            flat.reshape(-1, 3).astype(np.uint32),
            attribute("NORMAL"),
            attribute("TANGENT"),
            uvs,
            colors,
            prim.get("material"),
            where,
        )

    def image_bytes(self, index: int) -> bytes:
        image = self._item("images", index, "image")
        if "bufferView" in image:
            return self.buffer_view(image["bufferView"], f"images[{index}]")[0]
        if "uri" in image:
            return self._uri_bytes(image["uri"], f"images[{index}]")
        raise GltfError(f"images[{index}]: neither bufferView nor uri")

    # -- the node tree --------------------------------------------------------------------
    def node_worlds(self) -> list[tuple[int, np.ndarray]]:
        """(node index, world matrix) of every node of the default scene, parents first."""
        scenes = self.json.get("scenes", [])
        if scenes:
            roots = scenes[self.json.get("scene", 0)].get("nodes", [])
        else:  # no scene: every node that is nobody's child
            children = {c for n in self.json.get("nodes", []) for c in n.get("children", [])}
            roots = [i for i in range(len(self.json.get("nodes", []))) if i not in children]
        out: list[tuple[int, np.ndarray]] = []
        stack = [(r, np.identity(4), 0) for r in reversed(roots)]
        while stack:
            index, parent, depth = stack.pop()
            if depth > 64:
                raise GltfError(f"nodes[{index}]: nested deeper than 64 levels (a cycle?)")
            node = self._item("nodes", index, f"nodes[{index}]")
            world = parent @ node_matrix(node)
            out.append((index, world))
            stack.extend((c, world, depth + 1) for c in reversed(node.get("children", [])))
        return out


def node_matrix(node: dict) -> np.ndarray:
    """A glTF node's local matrix: `matrix` (column-major) or T @ R @ S (R a unit quaternion xyzw)."""
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    x, y, z, w = node.get("rotation", (0.0, 0.0, 0.0, 1.0))
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = np.identity(4)
    m[:3, :3] = r * np.asarray(node.get("scale", (1.0, 1.0, 1.0)), dtype=np.float64)
    m[:3, 3] = node.get("translation", (0.0, 0.0, 0.0))
    return m
