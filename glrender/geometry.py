"""Mesh data: primitives generated in numpy and files loaded with trimesh. No GL.

Every mesh is an indexed triangle list with per-vertex positions, normals and
(optionally) UVs, counter-clockwise front faces, right-handed, +Y up.
"""

from __future__ import annotations

import io
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .limits import MAX_MESH_TRIANGLES
from .mesh_files import mesh_source, without_images

PRIMITIVES: dict[str, dict[str, Any]] = {
    # name: {parameter: default}
    "plane": {"size": [1.0, 1.0], "subdivisions": 1},
    "box": {"extents": [1.0, 1.0, 1.0]},
    "sphere": {"radius": 1.0, "subdivisions": 3},
    "torus": {"major_radius": 1.0, "minor_radius": 0.25, "segments": 32, "sides": 16},
    "cylinder": {"radius": 0.5, "height": 1.0, "segments": 32},
    "cone": {"radius": 0.5, "height": 1.0, "segments": 32},
}


class MeshLoadError(Exception):
    pass


@dataclass
class MeshData:
    name: str
    positions: np.ndarray  # (N, 3) float32
    normals: np.ndarray  # (N, 3) float32, unit
    indices: np.ndarray  # (M, 3) uint32
    uvs: Optional[np.ndarray] = None  # (N, 2) float32
    colors: Optional[np.ndarray] = None  # (N, 4) float32 linear RGBA (glTF COLOR_0)
    tangents: Optional[np.ndarray] = None  # (N, 4) float32: xyz, w handedness (glTF TANGENT)
    sphere_center: np.ndarray = field(default_factory=lambda: np.zeros(3))
    sphere_radius: float = 0.0

    def __post_init__(self) -> None:
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float32)
        self.normals = np.ascontiguousarray(_unit_rows(self.normals), dtype=np.float32)
        self.indices = np.ascontiguousarray(self.indices, dtype=np.uint32).reshape(-1, 3)
        if self.uvs is not None:
            self.uvs = np.ascontiguousarray(self.uvs, dtype=np.float32)
        for extra in ("colors", "tangents"):
            if getattr(self, extra) is not None:
                setattr(self, extra, np.ascontiguousarray(getattr(self, extra), dtype=np.float32))
        lo, hi = self.positions.min(axis=0), self.positions.max(axis=0)
        self.sphere_center = ((lo + hi) / 2.0).astype(np.float64)
        offsets = self.positions.astype(np.float64) - self.sphere_center
        self.sphere_radius = float(np.sqrt((offsets**2).sum(axis=1).max())) if len(offsets) else 0.0

    @property
    def triangle_count(self) -> int:
        return len(self.indices)


def _unit_rows(v):
    v = np.asarray(v, dtype=np.float64)
    length = np.linalg.norm(v, axis=1, keepdims=True)
    fallback = np.zeros_like(v)
    fallback[:, 1] = 1.0
    return np.where(length > 1e-12, v / np.maximum(length, 1e-12), fallback)


def primitive_triangles(kind: str, params: dict) -> int:
    """How many triangles `build_primitive` makes (at most), from the parameters alone."""
    p = {**PRIMITIVES[kind], **params}
    if kind == "plane":
        return 2 * int(p["subdivisions"]) ** 2
    if kind == "box":
        return 12
    if kind == "sphere":
        segments = 4 * 2 ** int(p["subdivisions"])
        return 2 * segments * max(segments // 2, 2)
    if kind == "torus":
        return 2 * int(p["segments"]) * int(p["sides"])
    return 4 * int(p["segments"])  # cylinder, cone: sides and caps


def build_primitive(name: str, kind: str, params: dict) -> MeshData:
    full = dict(PRIMITIVES[kind])
    full.update(params)
    return _BUILDERS[kind](name, full)


def load_mesh_file(name: str, path: Path, root: Path | None = None, allow_outside: bool = False) -> MeshData:
    """Load OBJ/PLY/STL/OFF/GLB/glTF (also .gz, .bz2, .zip) through trimesh; raises MeshLoadError.

    trimesh parses bytes read by `mesh_files.mesh_source` (regular files, size and
    inflation caps) and reaches what the file refers to only through its resolver,
    confined to `root` (default: the file's folder)."""
    import trimesh

    try:
        data, file_type, resolver = mesh_source(path, root, allow_outside)
    except (OSError, ValueError) as exc:
        raise MeshLoadError(f"cannot read mesh file: {getattr(exc, 'strerror', None) or exc}") from None

    # Without scipy, trimesh logs a traceback per mesh and computes vertex normals in
    # numpy instead: the result is the same, the traceback is noise for the user.
    trimesh_log = logging.getLogger("trimesh")
    level = trimesh_log.level
    trimesh_log.setLevel(logging.ERROR)
    try:
        data = without_images(data, file_type)
        loaded = trimesh.load(io.BytesIO(data), file_type=file_type, resolver=resolver, force="mesh")
        normals = np.asarray(loaded.vertex_normals) if isinstance(loaded, trimesh.Trimesh) else None
    except Exception as exc:  # trimesh raises many types for bad files
        raise MeshLoadError(f"cannot read mesh file: {exc}") from None
    finally:
        trimesh_log.setLevel(level)
    if normals is None or not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MeshLoadError("file holds no triangles")
    if len(loaded.faces) > MAX_MESH_TRIANGLES:
        raise MeshLoadError(f"file holds {len(loaded.faces)} triangles (the limit is {MAX_MESH_TRIANGLES})")
    if not np.all(np.isfinite(loaded.vertices)):
        raise MeshLoadError("file has non-finite vertex coordinates")
    uvs = None
    visual = getattr(loaded, "visual", None)
    if visual is not None and getattr(visual, "uv", None) is not None and len(visual.uv) == len(loaded.vertices):
        uvs = np.asarray(visual.uv, dtype=np.float32)
    return MeshData(name, np.asarray(loaded.vertices), normals, np.asarray(loaded.faces), uvs)


def _grid_indices(rows: int, cols: int) -> np.ndarray:
    """Two CCW triangles per cell of a (rows+1) x (cols+1) vertex grid, row-major."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    a = (r * (cols + 1) + c).ravel()
    b = a + 1
    d = a + cols + 1
    e = d + 1
    return np.concatenate([np.stack([a, d, b], 1), np.stack([b, d, e], 1)])


def _plane(name, p):
    w, d = (float(x) for x in p["size"])
    n = int(p["subdivisions"])
    u = np.linspace(0.0, 1.0, n + 1)
    uu, vv = np.meshgrid(u, u, indexing="ij")  # rows along -Z .. +Z
    x = (uu - 0.5) * w
    z = (vv - 0.5) * d
    pos = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], 1)
    nrm = np.tile([0.0, 1.0, 0.0], (len(pos), 1))
    uv = np.stack([uu.ravel(), 1.0 - vv.ravel()], 1)
    idx = _grid_indices(n, n)
    # Grid (i along x, j along z): the winding must face +Y.
    idx = idx[:, [0, 2, 1]]
    return MeshData(name, pos, nrm, idx, uv)


def _box(name, p):
    ex = np.asarray(p["extents"], dtype=np.float64) / 2.0
    faces = []
    # (normal axis, sign): build each face from two tangent axes, CCW seen from outside.
    for axis in range(3):
        for sign in (1.0, -1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            t_axis, b_axis = [(1, 2), (2, 0), (0, 1)][axis]
            tangent = np.zeros(3)
            tangent[t_axis] = 1.0
            bitangent = np.cross(normal, tangent)
            corners = []
            for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                corners.append(normal * ex + cu * tangent * ex + cv * bitangent * ex)
            faces.append((np.array(corners), normal))
    pos = np.concatenate([c for c, _ in faces])
    nrm = np.repeat(np.array([n for _, n in faces]), 4, axis=0)
    uv = np.tile([[0, 0], [1, 0], [1, 1], [0, 1]], (6, 1)).astype(np.float64)
    base = np.arange(6)[:, None] * 4
    idx = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]])
    return MeshData(name, pos, nrm, idx, uv)


def _sphere(name, p):
    """Latitude-longitude sphere; `subdivisions` s gives 4*2^s segments, half as many rings."""
    radius = float(p["radius"])
    segments = 4 * 2 ** int(p["subdivisions"])
    rings = max(segments // 2, 2)
    theta = np.linspace(0.0, math.pi, rings + 1)  # from +Y down
    phi = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    tt, pp = np.meshgrid(theta, phi, indexing="ij")
    nrm = np.stack([np.sin(tt) * np.sin(pp), np.cos(tt), np.sin(tt) * np.cos(pp)], -1).reshape(-1, 3)
    uv = np.stack([pp / (2 * math.pi), 1.0 - tt / math.pi], -1).reshape(-1, 2)
    idx = _grid_indices(rings, segments)
    return MeshData(name, nrm * radius, nrm, _drop_degenerate(idx, nrm * radius), uv)


def _torus(name, p):
    big, small = float(p["major_radius"]), float(p["minor_radius"])
    seg, sides = int(p["segments"]), int(p["sides"])
    u = np.linspace(0.0, 2 * math.pi, seg + 1)
    v = np.linspace(0.0, 2 * math.pi, sides + 1)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    center = np.stack([np.cos(uu), np.zeros_like(uu), -np.sin(uu)], -1) * big
    nrm = np.stack([np.cos(vv) * np.cos(uu), np.sin(vv), -np.cos(vv) * np.sin(uu)], -1)
    pos = center + nrm * small
    uv = np.stack([uu / (2 * math.pi), vv / (2 * math.pi)], -1)
    idx = _grid_indices(seg, sides)
    return MeshData(name, pos.reshape(-1, 3), nrm.reshape(-1, 3), idx, uv.reshape(-1, 2))


def _lathe(name, radius_top, radius_bottom, height, seg):
    """Cylinder/cone side with smooth normals plus flat caps (a cone has no top cap)."""
    h = height / 2.0
    a = np.linspace(0.0, 2 * math.pi, seg + 1)
    ca, sa = np.cos(a), np.sin(a)
    slope = (radius_bottom - radius_top) / height
    side_n = np.stack([sa, np.full_like(a, slope), ca], -1)
    top = np.stack([radius_top * sa, np.full_like(a, h), radius_top * ca], -1)
    bottom = np.stack([radius_bottom * sa, np.full_like(a, -h), radius_bottom * ca], -1)
    pos = [top, bottom]
    nrm = [side_n, side_n]
    uv = [np.stack([a / (2 * math.pi), np.ones_like(a)], -1), np.stack([a / (2 * math.pi), np.zeros_like(a)], -1)]
    i = np.arange(seg)
    t0, b0 = i, i + seg + 1
    tris = [np.stack([t0, b0, b0 + 1], 1), np.stack([t0, b0 + 1, t0 + 1], 1)]
    if radius_top == 0.0:
        tris = [tris[0]]
    count = 2 * (seg + 1)
    for y, r, sign in ((h, radius_top, 1.0), (-h, radius_bottom, -1.0)):
        if r == 0.0:
            continue
        ring = np.stack([r * sa[:-1], np.full(seg, y), r * ca[:-1]], -1)
        pos += [np.array([[0.0, y, 0.0]]), ring]
        nrm += [np.tile([0.0, sign, 0.0], (seg + 1, 1))]
        uv += [np.array([[0.5, 0.5]]), np.stack([0.5 + 0.5 * sa[:-1], 0.5 + 0.5 * ca[:-1]], -1)]
        c, r0 = count, count + 1 + i
        r1 = count + 1 + (i + 1) % seg
        tris.append(np.stack([c + 0 * i, r0, r1], 1) if sign > 0 else np.stack([c + 0 * i, r1, r0], 1))
        count += seg + 1
    return MeshData(name, np.concatenate(pos), np.concatenate(nrm), np.concatenate(tris), np.concatenate(uv))


def _cylinder(name, p):
    r = float(p["radius"])
    return _lathe(name, r, r, float(p["height"]), int(p["segments"]))


def _cone(name, p):
    return _lathe(name, 0.0, float(p["radius"]), float(p["height"]), int(p["segments"]))


def _drop_degenerate(idx, pos):
    """Remove zero-area triangles (the collapsed ones at a sphere's poles)."""
    a, b, c = pos[idx[:, 0]], pos[idx[:, 1]], pos[idx[:, 2]]
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    scale = float(np.abs(pos).max()) if len(pos) else 0.0
    return idx[area > 1e-12 * scale * scale]


_BUILDERS = {"plane": _plane, "box": _box, "sphere": _sphere, "torus": _torus, "cylinder": _cylinder, "cone": _cone}
