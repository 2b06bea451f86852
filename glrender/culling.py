"""Culling geometry (paper 4.2; world space, float64, no GL).

- frustum: instances' world bounding spheres against the view's planes, then
  (where the sphere passes) their world boxes (`RenderOptions.aabb_culling`);
- lights: a point light is bounded by its sphere, a spot light by its cone
  (the sector of its sphere inside the outer angle), `light_volume`;
- per light, the shadow casters it needs (paper 4.2.3): casters inside its
  volume that are in the frustum or whose shadow, swept away from the light,
  can reach it (`shadow_reaches_frustum`).

Every test is conservative: an object that touches a plane or a light's
boundary (up to `transforms.CULL_EPS`) is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import Light, Scene
from .transforms import CULL_EPS, boxes_inside, slack, sphere_inside, spheres_inside, spot_cone_edge


def instance_spheres(scene: Scene, indices=None) -> tuple:
    """World bounding spheres of instances: (N, 3) centres, (N,) radii."""
    insts = scene.instances if indices is None else [scene.instances[i] for i in indices]
    centers = np.array([inst.sphere_center for inst in insts], dtype=np.float64).reshape(-1, 3)
    radii = np.array([inst.sphere_radius for inst in insts], dtype=np.float64).reshape(-1)
    return centers, radii


def visible_instances(scene: Scene, planes: np.ndarray, aabb: bool = True) -> tuple:
    """Instances in the view: (indices, {"frustum": names, "aabb": names} culled)."""
    names = [inst.name for inst in scene.instances]
    culled: dict[str, list[str]] = {"frustum": [], "aabb": []}
    if not names:
        return [], culled
    centers, radii = instance_spheres(scene)
    visible = spheres_inside(planes, centers, radii)
    culled["frustum"] = [names[i] for i in np.flatnonzero(~visible)]
    if aabb and visible.any():
        passed = np.flatnonzero(visible)
        box_c, box_e = instance_boxes(scene, passed)
        for i in passed[~boxes_inside(planes, box_c, box_e)]:
            visible[i] = False
            culled["aabb"].append(names[i])
    return [int(i) for i in np.flatnonzero(visible)], culled


def _mesh_box(mesh):
    """Local-space box (centre, half extent) of a mesh, computed once per mesh."""
    box = mesh.__dict__.get("_glrender_box")
    if box is None:
        p = np.asarray(mesh.positions, dtype=np.float64)
        lo, hi = (p.min(axis=0), p.max(axis=0)) if len(p) else (np.zeros(3), np.zeros(3))
        box = ((lo + hi) / 2.0, (hi - lo) / 2.0)
        mesh.__dict__["_glrender_box"] = box
    return box


def instance_boxes(scene: Scene, indices) -> tuple:
    """World boxes (Arvo: |M| applied to the half extent) of the given instances."""
    insts = [scene.instances[i] for i in indices]
    if not insts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    worlds = np.array([inst.world for inst in insts], dtype=np.float64)  # (N, 4, 4)
    boxes = [_mesh_box(scene.meshes[inst.mesh]) for inst in insts]
    local_c = np.array([b[0] for b in boxes])
    local_e = np.array([b[1] for b in boxes])
    m = worlds[:, :3, :3]
    centers = np.einsum("nij,nj->ni", m, local_c) + worlds[:, :3, 3]
    extents = np.einsum("nij,nj->ni", np.abs(m), local_e)
    return centers, extents


@dataclass
class LightVolume:
    """The region a light can light: all space, a ball, or a ball's sector (spot cone)."""

    kind: str  # all | sphere | cone
    position: np.ndarray | None = None
    radius: float = math.inf
    axis: np.ndarray | None = None
    cos_angle: float = -1.0  # cone half angle (the effective outer angle)
    sin_angle: float = 0.0
    bound_center: np.ndarray | None = None  # bounding sphere of the volume
    bound_radius: float = math.inf


def spot_half_angle(light: Light) -> float:
    """The half angle (radians) beyond which a spot light adds exactly nothing.

    The smoothstep's lower edge (`transforms.spot_cone_edge`, as the lighting
    pass uses it), plus a small angular margin.
    """
    edge = spot_cone_edge(light.inner_angle, light.outer_angle)[0]
    return math.acos(max(-1.0, min(1.0, edge))) + 1e-6


def light_volume(light: Light) -> LightVolume:
    if light.type == "directional":
        return LightVolume("all")
    p = np.asarray(light.position, dtype=np.float64)
    r = float(light.radius)
    if light.type == "spot":
        theta = spot_half_angle(light)
        if theta < math.pi / 2:
            axis = np.asarray(light.direction, dtype=np.float64)
            axis = axis / np.linalg.norm(axis)
            c, s = math.cos(theta), math.sin(theta)
            if math.isinf(r):
                return LightVolume("cone", p, r, axis, c, s, p, math.inf)
            # Smallest sphere around the sector (its apex, rim and cap).
            if theta > math.pi / 4:
                center, bound = p + axis * r * c, r * s
            else:
                center, bound = p + axis * r / (2.0 * c), r / (2.0 * c)
            return LightVolume("cone", p, r, axis, c, s, center, bound)
    if math.isinf(r):
        return LightVolume("all", p)
    return LightVolume("sphere", p, r, bound_center=p, bound_radius=r)


def volume_reaches(volume: LightVolume, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Which spheres (N, 3), (N,) meet the light volume: (N,) bool (conservative)."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    if volume.kind == "all":
        return np.ones(len(radii), dtype=bool)
    assert volume.position is not None  # light_volume sets it for every kind but "all"
    v = centers - volume.position
    dist = np.linalg.norm(v, axis=1)
    margin = slack(dist + radii)
    hit = dist <= volume.radius + radii + margin
    if volume.kind == "cone":
        a = v @ volume.axis  # along the axis
        y = np.sqrt(np.maximum(dist * dist - a * a, 0.0))  # off the axis
        c, s = volume.cos_angle, volume.sin_angle
        behind = a * c + y * s < 0.0  # nearest cone point is the apex
        lateral = y * c - a * s  # distance to the cone's surface
        hit &= np.where(behind, dist <= radii + margin, lateral <= radii + margin)
    return hit


def light_reaches(light: Light, center, radius: float) -> bool:
    """Whether an object's bounding sphere meets the light's volume (sphere, or cone for spots)."""
    return bool(
        volume_reaches(light_volume(light), np.asarray(center, dtype=np.float64)[None], np.array([float(radius)]))[0]
    )


def light_in_frustum(planes: np.ndarray, light: Light) -> bool:
    """Whether a light's volume can meet the view frustum (conservative, per plane)."""
    volume = light_volume(light)
    if volume.kind == "all":
        return True
    if math.isinf(volume.radius):
        return True
    n, d = planes[:, :3], planes[:, 3]
    if volume.kind == "sphere":
        return sphere_inside(planes, volume.position, volume.radius)
    # Sector against each plane: its farthest point along n is the apex plus
    # R * max(0, cos(max(0, phi - theta))), phi the angle between n and the axis.
    phi = np.arccos(np.clip(n @ volume.axis, -1.0, 1.0))
    theta = math.atan2(volume.sin_angle, volume.cos_angle)
    reach = volume.radius * np.maximum(0.0, np.cos(np.maximum(0.0, phi - theta)))
    apex = n @ volume.position + d
    sector = apex + reach >= -slack(np.abs(apex) + volume.radius)
    return bool(np.all(sector)) and sphere_inside(planes, volume.bound_center, volume.bound_radius)


def shadow_reaches_frustum(planes: np.ndarray, light: Light, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether the shadow of each caster sphere can fall inside the frustum: (N,) bool.

    Point/spot light at P with range R: the shadow of a sphere (C, r) lies in
    the cone from P tangent to it (half angle a, sin a = r / |C - P|); the part
    that matters (within R of P, where the light reaches) is inside the union of
    the spheres centred P + s u of radius s sin a for s in [|C - P|, R / cos a]
    (u the unit vector towards C): the caster's sphere swept away from the light,
    growing. Per plane, that union's signed distance is linear in s, so testing
    both ends is exact. Directional light: the sphere swept along the direction
    to infinity. A caster is dropped when the swept volume is outside one plane.
    """
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    n, d = planes[:, :3], planes[:, 3]
    if light.type == "directional":
        u = np.asarray(light.direction, dtype=np.float64)
        u = u / np.linalg.norm(u)
        start = centers @ n.T + d + radii[:, None]  # (N, P)
        outside = (start < -slack(np.abs(start))) & ((n @ u) <= 0.0)[None, :]
        return ~np.any(outside, axis=1)
    p = np.asarray(light.position, dtype=np.float64)
    v = centers - p
    dist = np.linalg.norm(v, axis=1)
    keep = dist <= radii * (1.0 + CULL_EPS)  # the light is inside the caster's bounds
    safe = np.where(keep, 1.0, dist)
    u = v / safe[:, None]
    sin_a = np.clip(radii / safe, 0.0, 1.0)
    cos_a = np.sqrt(np.maximum(1.0 - sin_a * sin_a, 1e-300))
    slope = u @ n.T + sin_a[:, None]  # d(distance)/ds, (N, P)
    base = (p @ n.T + d)[None, :]  # (1, P)
    f_start = base + dist[:, None] * slope
    tol = slack(np.abs(f_start))
    if math.isinf(light.radius):
        outside = (f_start < -tol) & (slope <= 0.0)
    else:
        far = np.maximum(float(light.radius) / cos_a, dist)
        f_end = base + far[:, None] * slope
        outside = (f_start < -tol) & (f_end < -slack(np.abs(f_end)))
    return keep | ~np.any(outside, axis=1)


def shadows_of(light: Light, scene: Scene) -> str:
    return light.shadows if scene.settings.features.shadows else "none"


def shadow_casters(scene: Scene, light: Light, planes: np.ndarray | None = None) -> list:
    """Instances that may cast a shadow of `light` into the view (paper 4.2.3).

    Casters inside the light's volume (its sphere or cone); with the view's
    frustum `planes`, only those in the frustum or whose shadow can reach it (a
    caster outside the frustum can still throw a shadow into it). Every caster
    when culling is off.
    """
    candidates = [i for i, inst in enumerate(scene.instances) if inst.cast_shadows]
    if not scene.settings.features.culling or not candidates:
        return candidates
    centers, radii = instance_spheres(scene, candidates)
    keep = volume_reaches(light_volume(light), centers, radii)
    if planes is not None:
        keep &= spheres_inside(planes, centers, radii) | shadow_reaches_frustum(planes, light, centers, radii)
    return [i for i, k in zip(candidates, keep) if k]
