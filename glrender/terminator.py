"""The shadow terminator of smooth-shaded tessellated meshes (shadow maps).

Where a facet turns away from the light but its interpolated normal N still faces
it, the smooth surface is lit, yet the facet lies inside the mesh's own
silhouette as the light sees it, so the map shadows it: a stepped dark band
before the terminator. shadow_lookup.glsl lifts such a point along N out of that
silhouette by the mesh's terminator height h: the largest height of an edge's
far vertex over the tangent plane of its near one, |(b - a) . n_a|. A point s
along a facet that has turned eps past the terminator lies s sin(eps) below the
silhouette vertex; s is at most the facet's edge e and eps at most the angle
beta between the edge's far vertex normal and the facet, so s sin(eps) <=
e sin(beta) = h. Long thin facets along a cylinder give the short height of
their curved direction, not their length; flat-shaded meshes give 0. Points
whose facet faces the light are not touched: hard shadows stay as they were.

`terminator_height(scene, index)`: h of an instance in world units; the lighting
pass sets it as `u_terminator_height`, the G-buffer carries it for deferred lights.
"""

from __future__ import annotations

import numpy as np


def mesh_terminator_height(mesh) -> float:
    """Local-space terminator height of a mesh, once per mesh."""
    height = mesh.__dict__.get("_glrender_terminator_height")
    if height is None:
        tri = np.asarray(mesh.positions, dtype=np.float64)[mesh.indices]  # (T, 3 vertices, 3)
        nrm = np.asarray(mesh.normals, dtype=np.float64)[mesh.indices]
        edge = np.roll(tri, -1, axis=1) - tri  # a -> b for the three edges
        near = np.abs(np.einsum("tvi,tvi->tv", edge, nrm))
        far = np.abs(np.einsum("tvi,tvi->tv", edge, np.roll(nrm, -1, axis=1)))
        height = float(np.maximum(near, far).max()) if len(tri) else 0.0
        mesh.__dict__["_glrender_terminator_height"] = height
    return height


def terminator_height(scene, index: int) -> float:
    """The instance's terminator height in world units (its transform's largest scale
    times the mesh's)."""
    inst = scene.instances[index]
    scale = float(np.linalg.norm(np.asarray(inst.world, dtype=np.float64)[:3, :3], 2))
    return mesh_terminator_height(scene.meshes[inst.mesh]) * scale
