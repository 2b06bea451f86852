"""The parts of a model file: meshes, materials and textures, and where the file places them. No GL."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Placement:
    name: str
    mesh: str
    material: str
    world: np.ndarray  # in the model's frame


@dataclass
class ModelParts:
    meshes: dict = field(default_factory=dict)  # name -> MeshData
    materials: dict = field(default_factory=dict)
    textures: dict = field(default_factory=dict)
    placements: list = field(default_factory=list)  # [Placement]
    cameras: list = field(default_factory=list)  # [Camera]
    light_nodes: list = field(default_factory=list)  # scene-file light nodes (dicts)


def crease_normals(positions: np.ndarray, indices: np.ndarray, crease_angle: float) -> tuple:
    """(vertex of each corner, its normal): per corner, the area-weighted sum of the normals of
    the faces around its position whose normal is within `crease_angle` degrees of its own face's
    (0: flat normals). Corners are the mesh's triangles' corners, in order."""
    tri = positions[indices]
    area_normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(area_normal, axis=1, keepdims=True)
    unit = np.where(length > 1e-20, area_normal / np.maximum(length, 1e-20), 0.0)
    corner = indices.reshape(-1).astype(np.int64)
    face = np.arange(len(corner)) // 3
    # Weld by position over the vertices, not the (about 6x more) corners: the labels of the
    # corners' positions keep their sorted order, so the grouping below is the same.
    _, vertex_label = np.unique(positions, axis=0, return_inverse=True)
    welded = vertex_label.reshape(-1)[corner]
    order = np.argsort(welded, kind="stable")
    sorted_ids = welded[order]
    starts = np.searchsorted(sorted_ids, sorted_ids, side="left")
    sizes = np.searchsorted(sorted_ids, sorted_ids, side="right") - starts
    a = np.repeat(np.arange(len(order)), sizes)  # every pair of corners at one position
    b = starts[a] + (np.arange(len(a)) - np.repeat(np.cumsum(sizes) - sizes, sizes))
    fa, fb = face[order[a]], face[order[b]]
    keep = np.einsum("ij,ij->i", unit[fa], unit[fb]) >= math.cos(math.radians(crease_angle)) - 1e-9
    summed = np.zeros((len(corner), 3))
    np.add.at(summed, order[a[keep]], area_normal[fb[keep]])
    summed = np.where(np.linalg.norm(summed, axis=1, keepdims=True) > 0, summed, unit[face])
    return corner, summed
