"""The shadow terminator of smooth-shaded tessellated meshes (shadow maps).

Where a facet turns away from the light but its interpolated normal N still faces
it, the smooth surface is lit, yet the facet lies inside the mesh's own
silhouette as the light sees it, so the map shadows it: a stepped dark band
before the terminator. shadow_lookup.glsl lifts such a point along N out of that
silhouette, by at most the facet's depth below its silhouette neighbour: a point
s along a facet that has turned eps past the terminator is s sin(eps) below the
silhouette vertex, s is at most the longest edge and eps at most the angle
between N and the facet's normal, so the lift is `edge x |N x n_g|`. Points
whose facet faces the light are not touched: hard shadows stay as they were.

`terminator_edge(scene, index)`: that longest edge (world units) of an
instance's smooth-shaded triangles (0 for flat-shaded meshes); the lighting
pass sets it as `u_terminator_edge`, the G-buffer carries it for deferred lights.
"""

from __future__ import annotations

import numpy as np

_FLAT = 1e-6  # 1 - cos: a vertex normal this close to its face's normal is flat shading


def mesh_terminator_edge(mesh) -> float:
    """Local-space longest edge of the mesh's smooth-shaded triangles, once per mesh."""
    edge = mesh.__dict__.get("_glrender_terminator_edge")
    if edge is None:
        tri = np.asarray(mesh.positions, dtype=np.float64)[mesh.indices]
        nrm = np.asarray(mesh.normals, dtype=np.float64)[mesh.indices]
        face = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        face /= np.maximum(np.linalg.norm(face, axis=1, keepdims=True), 1e-30)
        smooth = (np.abs(np.einsum("tvi,ti->tv", nrm, face)) < 1.0 - _FLAT).any(axis=1)
        lengths = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
        edge = float(lengths[smooth].max()) if smooth.any() else 0.0
        mesh.__dict__["_glrender_terminator_edge"] = edge
    return edge


def terminator_edge(scene, index: int) -> float:
    """The instance's longest smooth-shaded edge in world units (the largest scale of its
    transform times the mesh's)."""
    inst = scene.instances[index]
    scale = float(np.linalg.norm(np.asarray(inst.world, dtype=np.float64)[:3, :3], 2))
    return mesh_terminator_edge(scene.meshes[inst.mesh]) * scale
