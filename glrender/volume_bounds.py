"""Finite shadow volumes: each caster's volume stops at a plane behind every receiver
(no GL; RenderOptions.volume_extent="receivers").

A volume counts at a pixel only through the surface seen there. z-pass counts
the volume's faces between the eye and that surface, z-fail the winding of the
volume around it. Take a half space H = {p : n . p <= k} holding every
receiver the light can reach (their world boxes, cut to the light's ball) and,
for z-pass, the eye. Cut the volume by H's plane: z-fail's closed volume then
winds around each point of H as before (the cap at infinity becomes the unlit
faces projected onto the plane), and z-pass loses only faces outside H, which
lie on no segment from the eye to a point of H (H is convex). So the stencil is
the same wherever a receiver is lit, while the sides end where the receivers
end instead of running to the vanishing point across the screen: llvmpipe's
cost for these long thin triangles is per screen tile and block they cross.

The plane is chosen per caster among the world axes and the axis from a point
light to the caster's box: a plane every light ray through the caster's box
corners crosses forwards (n . ray > 0), with the box on H's side; of those, the
one with the shortest extrusion of the box corners. A caster for which none
qualifies (a light inside its box or among the receivers) keeps the infinite
volume. The extruded corner is the point of its light ray on the plane
(`shadow_volume.vert`, FINITE_EXTRUSION).
"""

from __future__ import annotations

import math

import numpy as np

from .culling import instance_boxes, light_volume
from .plan import ShadowRequest
from .transforms import ndc_to_pixels
from .view import View

SLACK = 1e-4  # the plane's distance beyond the receivers, relative to their extent
_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
_DIRECTIONS = np.array([[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if x or y or z], float)
_NORMALS = _DIRECTIONS / np.linalg.norm(_DIRECTIONS, axis=1, keepdims=True)  # 26 candidate plane normals


def box_corners(centres: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """(N, 3) boxes -> (N, 8, 3) corners."""
    return centres[:, None, :] + extents[:, None, :] * _SIGNS


def receiver_points(scene, light, receivers, eye) -> np.ndarray:
    """Corners of the receivers' world boxes, cut to a positional light's ball, and the
    eye (None for z-fail): the points H must hold."""
    centres, extents = instance_boxes(scene, receivers)
    lo, hi = centres - extents, centres + extents
    volume = light_volume(light)
    if volume.position is not None and not math.isinf(volume.radius):
        lo = np.maximum(lo, volume.position - volume.radius)
        hi = np.minimum(hi, volume.position + volume.radius)
        keep = np.all(lo <= hi, axis=1)
        lo, hi = lo[keep], hi[keep]
    points = box_corners((lo + hi) / 2, (hi - lo) / 2).reshape(-1, 3)
    return points if eye is None else np.vstack([points, eye])


def extrusion_planes(scene, light, casters, points: np.ndarray, view: View) -> tuple:
    """Per caster: its plane (nx, ny, nz, k) in world space, or None (infinite volume)."""
    if not len(casters) or not len(points):
        return tuple(None for _ in casters)
    centres, extents = instance_boxes(scene, casters)
    corners = box_corners(centres, extents)  # (N, 8, 3)
    count = len(casters)
    candidates = np.broadcast_to(_NORMALS, (count, *_NORMALS.shape))
    if light.type == "directional":
        rays = np.broadcast_to(np.asarray(light.direction, dtype=np.float64), corners.shape)
    else:
        position = np.asarray(light.position, dtype=np.float64)
        rays = corners - position
        axis = centres - position
        length = np.linalg.norm(axis, axis=1, keepdims=True)
        axis = np.where(length > 0, axis / np.where(length > 0, length, 1), 0.0)
        candidates = np.concatenate([candidates, axis[:, None, :]], axis=1)
    margin = SLACK * (1.0 + float(np.ptp(points, axis=0).max())) + 1e-6 * float(np.abs(points).max())
    k = (candidates @ points.T).max(axis=2) + margin  # (N, M)
    along = candidates @ rays.transpose(0, 2, 1)  # (N, M, 8)
    corner_at = candidates @ corners.transpose(0, 2, 1)
    ray_length = np.linalg.norm(rays, axis=2)[:, None, :]
    valid = np.all(along > 1e-3 * ray_length, axis=2) & np.all(corner_at <= k[..., None], axis=2)
    n, m = np.nonzero(valid)
    planes: list = [None] * count
    if not len(n):
        return tuple(planes)
    s = (k[n, m][:, None] - corner_at[n, m]) / along[n, m]  # (V, 8): corner + s * ray is on the plane
    ends = corners[n] + s[..., None] * rays[n]
    cost = np.full(valid.shape, np.inf)
    cost[n, m] = screen_length(corners[n], ends, view)
    best = cost.argmin(axis=1)
    for caster in np.flatnonzero(valid.any(axis=1)).tolist():
        choice = best[caster]
        planes[caster] = (*candidates[caster, choice].tolist(), float(k[caster, choice]))
    return tuple(planes)


def screen_length(a: np.ndarray, b: np.ndarray, view: View) -> np.ndarray:
    """Sum over the last but one axis of the screen lengths (NDC, clamped near the screen)
    of the segments a -> b (..., 3), cut to the near plane: the plane choice's cost."""
    m = view.clip_from_world
    ca = a @ m[:, :3].T + m[:, 3]
    cb = b @ m[:, :3].T + m[:, 3]
    da, db = ca[..., 2] + ca[..., 3], cb[..., 2] + cb[..., 3]
    t = np.clip(da / np.where(da != db, da - db, 1.0), 0.0, 1.0)[..., None]
    ca = np.where((da < 0)[..., None], ca + t * (cb - ca), ca)
    cb = np.where((db < 0)[..., None], ca + t * (cb - ca), cb)
    w = lambda c: np.maximum(c[..., 3:], 1e-9)
    ndc_a, ndc_b = np.clip(ca[..., :2] / w(ca), -2, 2), np.clip(cb[..., :2] / w(cb), -2, 2)
    length = np.linalg.norm(ndc_b - ndc_a, axis=-1)
    return np.where((da < 0) & (db < 0), 0.0, length).sum(axis=-1)


def caster_rects(scene, light, casters, planes, view: View) -> tuple:
    """Per caster, a pixel rectangle (x, y, w, h) outside which its volume holds no receiver
    point, or None (unbounded): the screen bounds of its box swept along the light rays
    up to its plane (`extrusion_planes` for the receivers alone).

    The stencil a volume leaves at a pixel is its winding number around the surface point
    seen there (z-fail), or that less its winding around the eye (z-pass, 0 where z-pass
    is chosen): nonzero only where that point lies inside the volume. A receiver point
    inside the volume lies inside the swept box on H's side of the plane, which is the
    convex hull of the box corners and their extrusions (central projection keeps
    convexity where every ray crosses the plane forwards). So a scissor to that hull's
    screen bounds leaves every receiver pixel's stencil as it was, bit for bit: the
    triangles are the same, only the fragments outside the rectangle go."""
    rects: list = [None] * len(casters)
    chosen = [i for i, plane in enumerate(planes) if plane is not None]
    if not chosen:
        return tuple(rects)
    centres, extents = instance_boxes(scene, tuple(casters[i] for i in chosen))
    corners = box_corners(centres, extents)  # (N, 8, 3)
    if light.type == "directional":
        rays = np.broadcast_to(np.asarray(light.direction, dtype=np.float64), corners.shape)
    else:
        rays = corners - np.asarray(light.position, dtype=np.float64)
    plane = np.array([planes[i] for i in chosen], dtype=np.float64)  # (N, 4)
    n, k = plane[:, None, :3], plane[:, None, 3]
    s = (k - np.sum(n * corners, axis=2)) / np.sum(n * rays, axis=2)  # (N, 8)
    hull = np.concatenate([corners, corners + s[..., None] * rays], axis=1)  # (N, 16, 3)
    for i, rect in zip(chosen, hull_rects(hull, view)):
        rects[i] = rect
    return tuple(rects)


_PAIRS = np.array([(a, b) for a in range(16) for b in range(a + 1, 16)])


def hull_rects(points: np.ndarray, view: View) -> list:
    """Pixel rectangles (GL window coordinates) holding the screen image of the convex hull
    of each (16, 3) point set, cut to the near plane (its bounds lie at the points in front
    and where the segments between them cross the plane); a pixel of slack each side."""
    m = view.clip_from_world
    clip = points @ m[:, :3].T + m[:, 3]  # (N, 16, 4)
    a, b = clip[:, _PAIRS[:, 0]], clip[:, _PAIRS[:, 1]]
    da, db = a[..., 2] + a[..., 3], b[..., 2] + b[..., 3]  # >= 0 in front of the near plane
    t = (da / np.where(da != db, da - db, 1.0))[..., None]
    crossing = np.where(((da < 0) != (db < 0))[..., None], a + t * (b - a), np.nan)
    front = np.where((clip[..., 2] + clip[..., 3] >= 0)[..., None], clip, np.nan)
    ends = np.concatenate([front, crossing], axis=1)
    w = np.maximum(ends[..., 3], 1e-30)
    x, y = ends[..., 0] / w, ends[..., 1] / w
    width, height = view.size
    rects = []
    for xs, ys in zip(x, y):
        if np.all(np.isnan(xs)):
            rects.append((0, 0, 0, 0))  # wholly behind the near plane
            continue
        xr = ndc_to_pixels(np.nanmin(xs), np.nanmax(xs), width)
        yr = ndc_to_pixels(np.nanmin(ys), np.nanmax(ys), height)
        x0, y0 = max(int(xr[0]) - 1, 0), max(int(yr[0]) - 1, 0)
        x1, y1 = min(int(xr[1]) + 1, int(width)), min(int(yr[1]) + 1, int(height))
        rects.append((x0, y0, max(x1 - x0, 0), max(y1 - y0, 0)))
    return rects


def intersect_rects(a: tuple, b) -> tuple:
    """Two pixel rectangles (x, y, w, h); b None is the whole screen."""
    if b is None:
        return a
    x0, y0 = max(a[0], b[0]), max(a[1], b[1])
    x1, y1 = min(a[0] + a[2], b[0] + b[2]), min(a[1] + a[3], b[1] + b[3])
    return (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))


def render_plane(plane, eye) -> tuple:
    """A world plane (n, k) in render space (world less the eye), float64."""
    n = np.asarray(plane[:3], dtype=np.float64)
    return (*plane[:3], float(plane[3] - n @ np.asarray(eye, dtype=np.float64)))


# -- per light, in the plan -------------------------------------------------------


def finite_volumes(request: ShadowRequest, method: str) -> tuple:
    """Per caster, the plane its volume stops at (volume_bounds.py), None: infinite."""
    scene = request.scene
    if request.options.volume_extent != "receivers" or not request.casters:
        return tuple(None for _ in request.casters)
    light = scene.lights[request.light]
    make = lambda points: extrusion_planes(scene, light, request.casters, points, request.view)
    return _light_bounds(request, method == "zpass", "finite", make)


def caster_scissors(request: ShadowRequest) -> tuple:
    """Per caster, its scissor rectangle (volume_bounds.caster_rects) within the light's;
    () when every one is the light's."""
    scene, view = request.scene, request.view
    if not request.options.caster_scissors or not request.casters:
        return ()
    light = scene.lights[request.light]

    def make(points):
        planes = extrusion_planes(scene, light, request.casters, points, view)
        return caster_rects(scene, light, request.casters, planes, view)

    light_rect = request.scissor
    rects = tuple(
        light_rect if r is None else intersect_rects(r, light_rect)
        for r in _light_bounds(request, False, "rects", make)
    )
    return () if all(r == light_rect for r in rects) else rects


def _light_bounds(request: ShadowRequest, zpass: bool, kind: str, make):
    """`make(receiver_points)` (with the eye for z-pass), kept while the light, casters,
    receivers and view hold: static scenes compute it once, not per frame."""
    scene = request.scene
    receivers = tuple(i for i in request.lit if scene.instances[i].receive_shadows)
    light = scene.lights[request.light]
    eye = request.view.eye if zpass else None
    instances = sorted({*receivers, *request.casters})
    key = (
        kind,
        request.light,
        request.casters,
        receivers,
        eye is None,
        np.array([inst.world for inst in (scene.instances[i] for i in instances)]).tobytes(),
        request.view.clip_from_world.tobytes(),
        light.type,
        float(light.radius),
        *(np.asarray(v, dtype=np.float64).tobytes() for v in (light.position, light.direction) if v is not None),
    )
    cache = scene.__dict__.setdefault("_glrender_volume_planes", {})  # static scenes: once, not per frame
    if key not in cache:
        if len(cache) > 64:
            cache.clear()
        cache[key] = make(receiver_points(scene, light, receivers, eye))
    return cache[key]
