"""Which faces of a point light's cube map a frame looks up (no GL).

The lookup (shadow_lookup.glsl) picks a receiver point's face by the major axis
of its direction from the light, and every tap stays in that face's tile, so a
face that no visible receiver point falls in is never read: its casters need
not be drawn (`RenderOptions.cube_face_culling`). A face is kept when both
conservative tests leave it:

- some receiver's world box (the light's lit instances that receive shadows,
  widened by the points' lift, below) meets the face's pyramid (its guard-banded
  side planes, the plane through the light across its axis, capped where the
  receivers end) and the view frustum: the box is outside none of their planes;
- the pyramid and the view frustum (capped at the receivers' greatest depth) are
  not separated by a plane of either (all corners of one outside a plane of the
  other).

The lookup lifts each point off its surface before it picks a face: along the
normal by the mesh's terminator height (terminator.py) and by `normal_bias`
texels; the margin covers both.
"""

from __future__ import annotations

import numpy as np

from .culling import instance_boxes
from .terminator import mesh_terminator_height
from .transforms import look_rotation, slack

SLACK = 1e-3  # of the light's reach: positions reconstructed from depth (deferred) and rounding


def face_frames(faces) -> np.ndarray:
    """(F, 3, 3) eye-from-world rotations of the faces ((forward, up) pairs): rows side, up, -forward."""
    return np.array([look_rotation(forward, up) for forward, up in faces])


def lift_margin(scene, light, receivers, reach: float, tan_half: float, size: int) -> float:
    """At least how far the lookup may move a receiver point from its surface (world units):
    the terminator height (the transform's scale bounded by its Frobenius norm)."""
    height = max(
        mesh_terminator_height(scene.meshes[scene.instances[i].mesh])
        * float(np.sqrt(np.sum(scene.instances[i].world[:3, :3] ** 2)))
        for i in receivers
    )
    texel = 2.0 * tan_half * reach / size
    return height + light.shadow_map.normal_bias * texel + SLACK * reach


def frustum_corners(view, depth: float) -> np.ndarray:
    """The 8 corners of the view frustum from the near plane to `depth` along the view axis."""
    near = view.near_corners
    scale = max(depth, view.camera.near) / view.camera.near
    far = view.eye + (near - view.eye) * scale
    return np.concatenate([near, far])


def pyramids(frames, position, tan_half: float, reach: float) -> tuple:
    """Per face, inward unit planes (F, 6, 4): four guard-banded sides, the cap at `reach` and
    the plane through the light across the axis; and corners (F, 5, 3): the light and the cap's."""
    side, up, axis = frames[:, 0], frames[:, 1], -frames[:, 2]
    normals = np.stack(
        [tan_half * axis - side, tan_half * axis + side, tan_half * axis - up, tan_half * axis + up, -axis, axis], 1
    )
    normals[:, :4] /= np.linalg.norm(normals[:, :4], axis=2, keepdims=True)
    offsets = -normals @ position
    offsets[:, 4] += reach
    tips = reach * axis[:, None] + tan_half * reach * (
        np.array([-1, 1, -1, 1])[None, :, None] * side[:, None] + np.array([-1, -1, 1, 1])[None, :, None] * up[:, None]
    )
    corners = position + np.concatenate([np.zeros((len(frames), 1, 3)), tips], 1)
    return np.concatenate([normals, offsets[..., None]], 2), corners


def faces_seen(scene, view, light, receivers, frames, tan_half: float, size: int) -> list:
    """Per cube face (`frames`: face_frames), whether a visible receiver point can look it up."""
    if not receivers:
        return [False] * len(frames)
    position = np.asarray(light.position, dtype=np.float64)
    centers, extents = instance_boxes(scene, receivers)
    reach = float(np.max(np.linalg.norm(np.abs(centers - position) + extents, axis=1)))
    margin = lift_margin(scene, light, receivers, reach, tan_half, size)
    extents = extents + margin
    depth = float(np.max((centers - view.eye) @ view.forward + extents @ np.abs(view.forward))) + margin
    planes, corners = pyramids(frames, position, tan_half, reach + margin)
    # Receiver boxes against each face's planes and the view's: (F, N) outside none of them.
    every = np.concatenate([planes, np.broadcast_to(view.planes, (len(frames), *view.planes.shape))], 1)
    d = np.einsum("nk,fpk->fnp", centers, every[..., :3]) + every[:, None, :, 3]
    r = np.einsum("nk,fpk->fnp", extents, np.abs(every[..., :3]))
    meets = np.all(d >= -r - slack(np.abs(d) + r), axis=2).any(axis=1)
    # Face pyramid and view frustum: not all corners of one outside a plane of the other.
    to_view = np.einsum("fck,pk->fcp", corners, view.planes[:, :3]) + view.planes[:, 3]
    apart = np.all(to_view < -margin, axis=1).any(axis=1)
    box = frustum_corners(view, depth)
    to_face = np.einsum("ck,fpk->fcp", box, planes[..., :3]) + planes[:, None, :, 3]
    apart |= np.all(to_face < -margin, axis=1).any(axis=1)
    return list(meets & ~apart)
