"""What trimesh is given to parse a mesh file: bytes we read ourselves, and our own resolver.

trimesh is never handed a path. `mesh_source(path)` reads the file with
`safe_files.read_regular` (regular files only, size cap), inflates ``.gz`` and
``.bz2`` files and unpacks ``.zip`` archives with a cap, and returns the bytes,
their file type and a `SubAssets` resolver. Whatever the trimesh version,
every file a mesh refers to (an OBJ's ``mtllib``, a glTF's buffers) comes
through that resolver, which confines it to the scene's folder, opens only
regular files within the size cap, and refuses images (glrender does not use
a mesh file's textures, so they are never decoded).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from .limits import MAX_ASSET_FILE_BYTES, MAX_INFLATED_BYTES
from .safe_files import FileRefused, confined, inflate, read_regular, unzip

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
                data = read_regular(target, MAX_ASSET_FILE_BYTES)
            except FileRefused as exc:
                raise RefusedAsset(f"{name}: {exc}") from None
        self.read.append(name)
        return data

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


def mesh_source(path: Path, root: Path | None = None, allow_outside: bool = False) -> tuple[bytes, str, SubAssets]:
    """(the mesh file's bytes, its type, the resolver of what it refers to); FileRefused or OSError.

    `root`: the folder sub-assets must stay in (default: the mesh file's)."""
    path = Path(path)
    root = path.parent if root is None else root
    data = read_regular(path, MAX_ASSET_FILE_BYTES)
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
