"""What trimesh is given to parse a mesh file: bytes we read ourselves, and our own resolver.

trimesh is never handed a path. `mesh_source(path)` reads the file with
`safe_files.read_regular` (regular files only, size cap), inflates ``.gz`` and
``.bz2`` files and unpacks ``.zip`` archives with a cap, and returns the bytes,
their file type and a `SubAssets` resolver. Whatever the trimesh version,
every file a mesh refers to (an OBJ's ``mtllib``, a glTF's buffers) comes
through that resolver, which confines it to the scene's folder, opens only
regular files within the size cap, and refuses images (glrender does not use
a mesh file's textures, so they are never decoded; `without_images` strips a
glTF's or GLB's images, embedded ones included, before trimesh parses it).

`mesh_header(name, path)` is what ``glrender validate`` does instead of
parsing: the same reading and caps, then the triangle and vertex counts from
the header (PLY, OFF, binary STL, glTF accessors) or by counting lines (OBJ,
ASCII STL); a glTF's external buffers are checked (confined, regular files)
but not read.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .limits import MAX_INFLATED_BYTES, MAX_MESH_FILE_BYTES, MAX_MESH_TRIANGLES
from .safe_files import FileRefused, check_regular, confined, inflate, read_regular, unzip

MESH_TYPES = ("obj", "ply", "stl", "off", "glb", "gltf")
COMPRESSED = {".gz": "gzip", ".bz2": "bz2"}
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tga", ".gif", ".tif", ".tiff", ".webp", ".ktx2", ".dds")


class RefusedAsset(KeyError):
    """A sub-asset the resolver will not serve (trimesh treats a KeyError as "not found")."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "refused"


class SubAssets(Mapping):
    """The files a mesh refers to, by the name it uses (a trimesh resolver is any Mapping).

    `folder`: resolve names on disk relative to it, confined to `root` (the scene's
    folder) unless `allow_outside`; `members`: the files of an archive instead.
    """

    def __init__(
        self,
        folder: Path | None,
        root: Path | None = None,
        members: dict[str, bytes] | None = None,
        allow_outside: bool = False,
    ):
        self.folder, self.root, self.members, self.allow_outside = folder, root or folder, members, allow_outside
        self.read: list[str] = []  # names served, for tests and messages

    def __getitem__(self, name: str) -> bytes:
        name = str(name).strip()
        if name.lower().endswith(_IMAGE_SUFFIXES):
            raise RefusedAsset(f"{name}: images of mesh files are not used")
        if self.members is not None:
            if name not in self.members:
                raise KeyError(name)
            data = self.members[name]
        else:
            if self.folder is None or self.root is None:
                raise KeyError(name)
            try:
                target = confined(self.root, str(self.folder / name), self.allow_outside)
                data = read_regular(target, MAX_MESH_FILE_BYTES)
            except FileRefused as exc:
                raise RefusedAsset(f"{name}: {exc}") from None
        self.read.append(name)
        return data

    def check(self, name: str) -> None:
        """RefusedAsset unless `name` would be served (confined, a regular file); reads nothing."""
        if self.members is not None:
            if name not in self.members:
                raise RefusedAsset(f"{name}: not in the archive")
            return
        if self.folder is None or self.root is None:
            raise RefusedAsset(name)
        try:
            problem = check_regular(confined(self.root, str(self.folder / name), self.allow_outside))
        except FileRefused as exc:
            problem = str(exc)
        if problem is not None:
            raise RefusedAsset(f"{name}: {problem}")

    def get(self, name, default=None):  # trimesh calls get() and lets a KeyError through as "not found"
        return self[name]

    def __iter__(self):
        return iter(self.members or ())

    def __len__(self) -> int:
        return len(self.members or ())

    # trimesh's Resolver protocol beyond Mapping
    def namespaced(self, namespace: str) -> SubAssets:
        return self

    def write(self, name: str, data) -> None:
        raise KeyError("read-only")


def _file_type(name: str) -> str:
    suffix = Path(name).suffix.lower().lstrip(".")
    if suffix not in MESH_TYPES:
        raise FileRefused(f"unsupported mesh file type {suffix or name!r} (supported: {', '.join(MESH_TYPES)})")
    return suffix


def _drop_textures(value):
    """A glTF JSON value without texture references (every glTF texture-info key ends in "Texture")."""
    if isinstance(value, dict):
        return {k: _drop_textures(v) for k, v in value.items() if not k.endswith("Texture")}
    if isinstance(value, list):
        return [_drop_textures(v) for v in value]
    return value


def without_images(data: bytes, file_type: str) -> bytes:
    """A glTF or GLB file without its images, textures and samplers (trimesh would decode the images,
    an embedded one included, and glrender does not use them); other files unchanged."""
    if file_type not in ("gltf", "glb"):
        return data
    try:
        doc = _gltf_json(data, file_type)
    except (ValueError, UnicodeDecodeError, struct.error):
        return data  # trimesh reports the broken file
    if not isinstance(doc, dict):
        return data
    doc = _drop_textures({k: v for k, v in doc.items() if k not in ("images", "textures", "samplers")})
    text = json.dumps(doc).encode()
    if file_type == "gltf":
        return text
    length = struct.unpack("<I", data[12:16])[0]
    rest = data[20 + length :]  # the BIN chunk (and any other), unchanged
    text += b" " * (-len(text) % 4)
    body = struct.pack("<I", len(text)) + b"JSON" + text + rest
    return data[:4] + struct.pack("<II", struct.unpack("<I", data[4:8])[0], 12 + len(body)) + body


def mesh_source(path: Path, root: Path | None = None, allow_outside: bool = False) -> tuple[bytes, str, SubAssets]:
    """(the mesh file's bytes, its type, the resolver of what it refers to); FileRefused or OSError.

    `root`: the folder sub-assets must stay in (default: the mesh file's)."""
    path = Path(path)
    root = path.parent if root is None else root
    data = read_regular(path, MAX_MESH_FILE_BYTES)
    suffix = path.suffix.lower()
    if suffix in COMPRESSED:
        data = inflate(data, COMPRESSED[suffix], MAX_INFLATED_BYTES, f"{path.name}")
        return data, _file_type(path.stem), SubAssets(path.parent, root, allow_outside=allow_outside)
    if suffix == ".zip":
        members = unzip(data, MAX_INFLATED_BYTES, path.name)
        meshes = sorted(n for n in members if Path(n).suffix.lower().lstrip(".") in MESH_TYPES)
        if len(meshes) != 1:
            found = ", ".join(repr(n) for n in meshes) or "none"
            raise FileRefused(f"a zip archive must hold exactly one mesh file (found: {found})")
        folder = str(Path(meshes[0]).parent)
        prefix = "" if folder == "." else folder + "/"
        local = {n[len(prefix) :]: v for n, v in members.items() if n.startswith(prefix)}
        return members[meshes[0]], _file_type(meshes[0]), SubAssets(None, members=local)
    return data, _file_type(path.name), SubAssets(path.parent, root, allow_outside=allow_outside)


# --------------------------------------------------------------------------- headers only (validate)


@dataclass
class MeshHeader:
    """What ``glrender validate`` knows of a mesh file without parsing it: counts from its header
    (or, for text formats, from counting its lines), used by the budget and the bounds; the
    bounding sphere is unknown (a point at the origin)."""

    name: str
    triangle_count: int
    vertex_count: int
    sphere_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sphere_radius: float = 0.0


def _counts_obj(data: bytes) -> tuple[int, int]:
    text = b"\n" + data
    return text.count(b"\nf "), text.count(b"\nv ")


def _counts_stl(data: bytes) -> tuple[int, int]:
    if data[:5].lower() == b"solid" and b"facet" in data[:1000]:
        faces = data.count(b"facet normal")
    elif len(data) >= 84:
        faces = struct.unpack("<I", data[80:84])[0]
        if len(data) < 84 + 50 * faces:
            raise FileRefused(f"binary STL claims {faces} triangles but holds fewer")
    else:
        raise FileRefused("not an STL file")
    return faces, 3 * faces


def _element(header: bytes, name: bytes) -> int:
    for line in header.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == b"element" and parts[1] == name:
            return int(parts[2])
    return 0


def _counts_ply(data: bytes) -> tuple[int, int]:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise FileRefused("not a PLY file")
    header = data[:end]
    return _element(header, b"face"), _element(header, b"vertex")


def _counts_off(data: bytes) -> tuple[int, int]:
    lines = [line.split() for line in data.splitlines()[:4] if line.strip() and not line.startswith(b"#")]
    first = lines[0] if lines else []
    counts = first[1:] if first and first[0].endswith(b"OFF") else (lines[1] if len(lines) > 1 else [])
    if len(counts) < 2:
        raise FileRefused("not an OFF file")
    return int(counts[1]), int(counts[0])


def _gltf_json(data: bytes, file_type: str) -> dict:
    if file_type == "glb":
        if len(data) < 20 or data[:4] != b"glTF":
            raise FileRefused("not a GLB file")
        length = struct.unpack("<I", data[12:16])[0]
        data = data[20 : 20 + length]
    return json.loads(data)


def _counts_gltf(data: bytes, file_type: str, assets: SubAssets) -> tuple[int, int]:
    doc = _gltf_json(data, file_type)
    accessors = doc.get("accessors", [])
    for buffer in doc.get("buffers", []):
        uri = buffer.get("uri")
        if isinstance(uri, str) and not uri.startswith("data:"):
            assets.check(uri)
    triangles = vertices = 0
    for mesh in doc.get("meshes", []):
        for primitive in mesh.get("primitives", []):
            position = accessors[primitive["attributes"]["POSITION"]]["count"]
            index = primitive.get("indices")
            triangles += (accessors[index]["count"] if index is not None else position) // 3
            vertices += position
    return triangles, vertices


def mesh_header(name: str, path: Path, root: Path | None = None, allow_outside: bool = False) -> MeshHeader:
    """The counts of a mesh file from its header: read (and inflated) with the caps, not parsed.

    FileRefused, OSError or ValueError for a file glrender would not load."""
    data, file_type, assets = mesh_source(path, root, allow_outside)
    if file_type in ("glb", "gltf"):
        triangles, vertices = _counts_gltf(data, file_type, assets)
    else:
        triangles, vertices = {"obj": _counts_obj, "stl": _counts_stl, "ply": _counts_ply, "off": _counts_off}[
            file_type
        ](data)
    if triangles > MAX_MESH_TRIANGLES:
        raise FileRefused(f"file holds {triangles} triangles (the limit is {MAX_MESH_TRIANGLES})")
    if triangles <= 0 or vertices <= 0:
        raise FileRefused("file holds no triangles")
    return MeshHeader(name, triangles, vertices)
