"""Per-vertex tangent frames for normal mapping (vectorised numpy, no GL).

``tangent_frames(positions, normals, uvs, indices) -> (N, 4) float32``: xyz is
the unit tangent along +u (dP/du), orthogonal to the vertex normal, and w is
the handedness (+1 or -1) such that the bitangent along +v is
``B = w * cross(N, T)`` (the MikkTSpace convention; the shaders rebuild B
that way per pixel, ``shaders/include/normals.glsl``).

The method (Lengyel 2001, with MikkTSpace's weighting):

1. per triangle, solve ``[e1 e2] = [T B] [[du1 du2], [dv1 dv2]]`` for the
   tangent T = dP/du and bitangent B = dP/dv, normalised;
2. accumulate both at each corner, weighted by the triangle's angle at that
   corner (so a vertex's frame does not depend on how its fan is split);
3. Gram-Schmidt: ``T = normalize(T - N (N.T))``;
4. handedness ``w = sign(dot(cross(N, T), B))`` (mirrored UVs give -1).

Fallbacks, so that the result is never NaN and never a zero vector:
triangles with degenerate UVs (zero UV area, non-finite UVs) or zero
geometric area contribute nothing; a vertex that receives no usable
contribution (only degenerate triangles, no UVs at all, or a tangent parallel
to its normal) gets a branchless orthonormal tangent around N (Duff et al.
2017, "Building an Orthonormal Basis, Revisited") and w = +1. A zero or
non-finite normal is replaced by +Y first.

Vertices shared across a UV mirror seam (the same vertex on faces of both
handednesses) average opposite tangents; their frame is still valid (never
NaN) but is only right when the mesh splits its seam vertices, as MikkTSpace
does. The primitives in ``geometry.py`` have no mirrored UVs.
"""

from __future__ import annotations

import numpy as np

# A triangle's UV parallelogram area must exceed this fraction of the squared
# UV edge lengths to count (a scale-free test for collinear UVs).
_UV_DEGENERATE = 1e-10


def any_tangent(normals: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to each unit normal (..., 3) (Duff et al. 2017)."""
    n = np.asarray(normals, dtype=np.float64)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    s = np.where(z >= 0.0, 1.0, -1.0)
    a = -1.0 / (s + z)
    b = x * y * a
    return np.stack([1.0 + s * x * x * a, s * b, -s * x], axis=-1)


def _unit(v, fallback):
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = np.isfinite(length) & (length > 1e-12)
    return np.where(ok, v / np.where(ok, length, 1.0), fallback), ok[..., 0]


def _accumulate(index, weight, vectors, count):
    """Sum of weight * vector per vertex index: (count, 3)."""
    return np.stack([np.bincount(index, weights=weight * vectors[:, k], minlength=count) for k in range(3)], axis=-1)


def tangent_frames(positions, normals, uvs, indices) -> np.ndarray:
    """Per-vertex tangents (N, 4) float32: unit xyz orthogonal to N, w = +-1 (module doc)."""
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    count = len(pos)
    up = np.broadcast_to([0.0, 1.0, 0.0], (count, 3))
    nrm, _ = _unit(
        np.nan_to_num(np.asarray(normals, dtype=np.float64).reshape(-1, 3), nan=0.0, posinf=0.0, neginf=0.0), up
    )
    fallback = any_tangent(nrm)
    out = np.empty((count, 4), dtype=np.float64)
    out[:, :3], out[:, 3] = fallback, 1.0
    fallback = out[:, :3]  # the same values, not a second array
    faces = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
    if uvs is None or len(faces) == 0 or count == 0:
        return out.astype(np.float32)

    uv = np.asarray(uvs, dtype=np.float64).reshape(-1, 2)
    p0, p1, p2 = pos[faces[:, 0]], pos[faces[:, 1]], pos[faces[:, 2]]
    t0, t1, t2 = uv[faces[:, 0]], uv[faces[:, 1]], uv[faces[:, 2]]
    del pos, uv  # the per-vertex float64 copies; the corners' values are what follows needs
    e1, e2 = p1 - p0, p2 - p0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        d1, d2 = t1 - t0, t2 - t0
        det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
        scale = np.maximum((d1 * d1).sum(-1), (d2 * d2).sum(-1))
        good = np.isfinite(det) & (np.abs(det) > _UV_DEGENERATE * scale) & (scale > 0.0)
        inv = np.where(good, 1.0 / np.where(good, det, 1.0), 0.0)[:, None]
        face_t = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv  # dP/du
        face_b = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv  # dP/dv
    del e1, e2, t0, t1, t2, d1, d2, inv
    zero = np.zeros(3)
    face_t, ok_t = _unit(np.nan_to_num(face_t), zero)
    face_b, ok_b = _unit(np.nan_to_num(face_b), zero)
    good &= ok_t & ok_b

    # Corner angles (MikkTSpace weights): the angle of each triangle at each corner.
    corners = ((p0, p1, p2), (p1, p2, p0), (p2, p0, p1))
    sum_t = np.zeros((count, 3))
    sum_b = np.zeros((count, 3))
    for k, (a, b, c) in enumerate(corners):
        u, v = b - a, c - a
        angle = np.arctan2(np.linalg.norm(np.cross(u, v), axis=-1), (u * v).sum(-1))
        weight = np.where(good, np.nan_to_num(angle), 0.0)
        sum_t += _accumulate(faces[:, k], weight, face_t, count)
        sum_b += _accumulate(faces[:, k], weight, face_b, count)
    del corners, p0, p1, p2, a, b, c, u, v, face_t, face_b  # before the per-vertex steps below

    # Gram-Schmidt against the vertex normal; no usable direction -> the fallback.
    ortho = sum_t - nrm * (sum_t * nrm).sum(-1, keepdims=True)
    tangent, ok = _unit(ortho, fallback)
    # A tangent that is only numerical residue (parallel to N) is no direction.
    ok &= np.linalg.norm(ortho, axis=-1) > 1e-6 * np.maximum(np.linalg.norm(sum_t, axis=-1), 1e-300)
    del ortho, sum_t
    out[:, :3] = np.where(ok[:, None], tangent, fallback)
    del tangent
    handed = (np.cross(nrm, out[:, :3]) * sum_b).sum(-1)
    out[:, 3] = np.where(ok & (handed < 0.0), -1.0, 1.0)
    return out.astype(np.float32)


def mesh_tangents(mesh) -> np.ndarray:
    """`tangent_frames` of a `geometry.MeshData` (the `in_tangent` vertex attribute)."""
    return tangent_frames(mesh.positions, mesh.normals, mesh.uvs, mesh.indices)
