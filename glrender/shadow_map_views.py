"""Shadow-map views (no GL): what each light's depth atlas holds, and how a
receiver looks it up. `light_views` plans the views once per frame plan; the
GL side (shadow_maps.py) draws them as they are planned.

- spot: one perspective view over the outer cone;
- point: the six faces of a cube (3 x 2 tiles), each with a guard band (a
  frustum slightly wider than 90 degrees), so a filter near a face edge reads
  the neighbouring geometry in the same tile and no seam shows;
- directional: 1 to 4 cascades (Engel 2006; Dimitrov 2007). Split distances
  follow the practical split scheme (Zhang et al. 2006: a `split_lambda` blend
  of logarithmic and uniform splits); each slice of the view frustum is bounded
  by a sphere, so a cascade's size does not change as the camera turns, and its
  origin is snapped to whole texels (`RenderOptions.snap_cascade_texels`), so
  shadows do not shimmer as it moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .cube_faces import face_frames, faces_seen
from .culling import instance_boxes, instance_spheres
from .transforms import (
    clip_planes,
    gl_matrix,
    look_from,
    look_rotation,
    perspective,
    slack,
    spheres_inside,
    translation,
)
from .variants import Variant

DEPTH_VARIANT = Variant("shadow_depth.vert", "shadow_depth.frag")
SHADOW_UNIT, DEPTH_UNIT = 12, 13  # texture units reserved for the shadow map of a pass
MAX_ATLAS = 16384  # GL 4.5's minimum GL_MAX_TEXTURE_SIZE
NEAR_RATIO = 1e-3  # perspective maps: near plane at least far * this
# Half-width (texels) of each filter's footprint: PCF taps plus the 2x2 bilinear tap
# (shadow_lookup.glsl: POISSON_RADIUS 2); PCSS is bounded by PCSS_MAX_FRACTION below.
FILTER_RADIUS = {"none": 0.5, "hw": 1.0, "pcf2": 1.5, "pcf3": 2.0, "pcf5": 3.0, "poisson": 3.0, "pcss": 3.0}
GUARD_TEXELS = {k: r + 2.0 for k, r in FILTER_RADIUS.items()}
# PCSS search and filter radii are bounded by this fraction of a tile's side (the same
# world size at every resolution). A cube face's guard band holds that bound, so wide
# penumbrae read the neighbouring face's geometry; spot and cascade taps stay in the tile.
PCSS_MAX_FRACTION = {"spot": 0.25, "cascades": 0.25, "cube": 0.1}
DEBUG_COLORS = ((1.0, 0.25, 0.25), (0.25, 1.0, 0.25), (0.3, 0.45, 1.0), (1.0, 1.0, 0.25))  # CASCADE_COLORS

# Cube faces (+X, -X, +Y, -Y, +Z, -Z): view direction and up.
CUBE_FACES = (
    ((1, 0, 0), (0, -1, 0)),
    ((-1, 0, 0), (0, -1, 0)),
    ((0, 1, 0), (0, 0, 1)),
    ((0, -1, 0), (0, 0, -1)),
    ((0, 0, 1), (0, -1, 0)),
    ((0, 0, -1), (0, -1, 0)),
)
CUBE_FRAMES = face_frames(CUBE_FACES)


@dataclass
class ShadowView:
    """One rendered view of a map (a spot map, a cube face, a cascade): one atlas tile."""

    view: np.ndarray  # world -> light eye (4x4 float64)
    proj: np.ndarray  # light eye -> clip
    casters: list  # instance indices drawn into it
    texel: float = 0.0  # cascades: world size of one texel
    depth_range: float = 0.0  # cascades: world depth the map spans
    search_near: float = 0.0  # PCSS: the least depth of its casters' boxes (linear, as looked up)


@dataclass
class ShadowViews:
    kind: str  # spot | cube | cascades
    size: int  # texels per side of one tile
    views: list
    near: float = 0.0  # spot/cube: planes of the perspective projection
    far: float = 0.0
    tan_half: float = 1.0  # spot/cube: tan of half the field of view
    splits: list = field(default_factory=list)  # cascades: view depth where each ends
    bands: list = field(default_factory=list)  # cascades: blend band before each end

    @property
    def casters(self) -> list:
        return sorted({i for v in self.views for i in v.casters})

    @property
    def grid(self) -> tuple:
        return atlas_grid(6 if self.kind == "cube" else max(len(self.views), 1), self.size)

    def tile(self, k: int) -> tuple:
        cols, rows = self.grid
        return k % cols, k // cols


def atlas_grid(tiles: int, size: int) -> tuple:
    """(columns, rows) of an atlas: one row where it fits MAX_ATLAS, else a near-square grid."""
    cols = tiles if tiles * size <= MAX_ATLAS else math.ceil(math.sqrt(tiles))
    return cols, math.ceil(tiles / cols)


def tile_size(size: int, tiles: int) -> int:
    """The requested size, halved until the atlas fits MAX_ATLAS."""
    while max(atlas_grid(tiles, size)) * size > MAX_ATLAS:
        size //= 2
    return size


# -- geometry (float64, world space) ---------------------------------------------


def far_plane(position, centers, radii, limit: float) -> float:
    """Far plane of a perspective map from a light at `position` holding the caster spheres
    (their greatest distance: no point is deeper along a view's axis than it is far)."""
    dist = np.linalg.norm(centers - np.asarray(position, dtype=np.float64), axis=1)
    return min(float(np.max(dist + radii)) * 1.001, limit)


def depth_planes(position, centers, radii, limit: float, least_depth: float):
    """Near/far of a perspective map; `least_depth`: a lower bound of the casters' depth
    along the view axes (`least_view_depth`), which the near plane must not clip."""
    far = far_plane(position, centers, radii, limit)
    near = max(least_depth * 0.999, far * NEAR_RATIO)
    return near, max(far, near * 1.01)


def least_view_depth(view, tan_half: float, centers, radii) -> np.ndarray:
    """Per sphere, a lower bound of the depth along the view's axis of its part inside the
    view's pyramid (|x|, |y| <= tan_half * depth): what the near plane must not clip.

    Off the axis a caster's depth is less than its distance from the light (down to
    distance / sqrt(1 + 2 tan_half^2) in a corner). The least depth of the ball in the
    pyramid is its lowest point when that is inside, else on a side plane: at least the
    least depth over the ball's disc on that plane. Either way at least the ball's
    nearest distance / sqrt(1 + 2 tan_half^2). (`inf` for a ball that meets no side plane
    and whose lowest point is outside: a ball outside the pyramid.)
    """
    e = np.asarray(centers, dtype=np.float64) @ view[:3, :3].T + view[:3, 3]
    r = np.asarray(radii, dtype=np.float64)
    depth = -e[:, 2]
    k = math.sqrt(1.0 + tan_half * tan_half)
    sides = np.array([[-1.0, 0.0, -tan_half], [1.0, 0.0, -tan_half], [0.0, -1.0, -tan_half], [0.0, 1.0, -tan_half]])
    sides /= k  # inward unit normals of the side planes (through the light)
    lowest = e + r[:, None] * np.array([0.0, 0.0, 1.0])
    tol = slack(np.abs(depth) + r)
    inside = np.all(lowest @ sides.T >= -tol[:, None], axis=1)
    s = e @ sides.T  # (N, 4) signed distances to the side planes
    disc_r = np.sqrt(np.maximum(r[:, None] ** 2 - s * s, 0.0))
    disc_depth = depth[:, None] + s * sides[:, 2] - disc_r / k  # centre's depth minus radius x sin
    disc_depth = np.where(np.abs(s) <= r[:, None] + tol[:, None], disc_depth, np.inf)
    bound = np.where(inside, depth - r, disc_depth.min(axis=1))
    dist = np.linalg.norm(e, axis=1)
    return np.maximum(bound, (dist - r) / math.sqrt(1.0 + 2.0 * tan_half * tan_half))


def guard_texels(settings, size: int, kind: str) -> float:
    """Texels of a tile's guard band: the filter's footprint (PCSS: its bound) and 2."""
    if settings.filter == "pcss":
        return PCSS_MAX_FRACTION[kind] * size + 2.0
    return GUARD_TEXELS[settings.filter]


def guarded(tan_half: float, settings, size: int) -> float:
    """tan of the half angle that adds the filter's guard band around `tan_half` (cube faces)."""
    return tan_half / (1.0 - 2.0 * guard_texels(settings, size, "cube") / size)


# -- spot and point lights ---------------------------------------------------------


def spot_views(scene, light, casters) -> ShadowViews:
    settings = light.shadow_map
    size = tile_size(settings.size, 1)
    half = math.radians(min(max(light.outer_angle, light.inner_angle), 85.0))
    tan_half = math.tan(half) / (1.0 - 2.0 * GUARD_TEXELS[settings.filter] / size)
    axis = np.asarray(light.direction, dtype=np.float64)
    view = look_from(light.position, look_rotation(axis))
    centers, radii = instance_spheres(scene, casters)
    inside = spheres_inside(
        clip_planes(perspective(tan_half, 1.0, 1.0, 2.0) @ view, near=False, far=False), centers, radii
    )
    inside &= (centers - light.position) @ axis / np.linalg.norm(axis) > -radii  # not behind the light
    kept = [c for c, k in zip(casters, inside) if k]
    if not kept:
        return ShadowViews("spot", size, [])
    least = least_view_depth(view, tan_half, centers[inside], radii[inside]).min()
    near, far = depth_planes(light.position, centers[inside], radii[inside], light.radius, least)
    proj = perspective(tan_half, 1.0, near, far)
    return ShadowViews("spot", size, [ShadowView(view, proj, kept)], near, far, tan_half)


def cube_views(scene, light, casters, seen=None) -> ShadowViews:
    """Six faces; with `seen` = (view, receivers), a face no visible receiver point can look
    up (cube_faces.py) draws no caster (its planes stay those of all six faces)."""
    settings = light.shadow_map
    size = tile_size(settings.size, 6)
    if not casters:
        return ShadowViews("cube", size, [])
    centers, radii = instance_spheres(scene, casters)
    tan_half = guarded(1.0, settings, size)
    # Which casters each face holds, by its side and far planes (not the near plane: it
    # follows from them), then the near plane below the least depth of any face's casters.
    far = far_plane(light.position, centers, radii, light.radius)
    bounds = perspective(tan_half, 1.0, 0.5 * far, far)
    faces, least = [], math.inf
    for forward, up in CUBE_FACES:
        view = look_from(light.position, look_rotation(forward, up))
        inside = spheres_inside(clip_planes(bounds @ view, near=False), centers, radii)
        if inside.any():
            least = min(least, float(least_view_depth(view, tan_half, centers[inside], radii[inside]).min()))
        faces.append((view, [c for c, k in zip(casters, inside) if k]))
    near, far = depth_planes(light.position, centers, radii, light.radius, least)
    proj = perspective(tan_half, 1.0, near, far)
    if seen is not None:
        looked_up = faces_seen(scene, seen[0], light, seen[1], CUBE_FRAMES, tan_half, size)
        faces = [(view, kept if k else []) for (view, kept), k in zip(faces, looked_up)]
    views = [ShadowView(view, proj, kept) for view, kept in faces]
    return ShadowViews("cube", size, views, near, far, tan_half)


# -- directional lights: cascades ---------------------------------------------------


def practical_splits(near: float, far: float, count: int, lam: float) -> np.ndarray:
    """Far ends of `count` slices of [near, far] (Zhang et al. 2006, practical split scheme):
    lam * near (far / near)^(i/N) + (1 - lam) (near + (far - near) i / N)."""
    i = np.arange(1, count + 1) / count
    return lam * near * (far / near) ** i + (1.0 - lam) * (near + (far - near) * i)


def slice_sphere(tan_x: float, tan_y: float, near: float, far: float):
    """(distance along the view axis, radius) of a sphere around the frustum slice [near, far].

    The centre is equidistant from the near and far corners, clamped into the
    slice: it depends on the slice and the field of view only, not on the
    camera's orientation.
    """
    a2 = tan_x * tan_x + tan_y * tan_y
    z = min(max(0.5 * (far + near) * (1.0 + a2), near), far)
    radius = max(math.hypot(z - near, math.sqrt(a2) * near), math.hypot(far - z, math.sqrt(a2) * far))
    return z, radius


def shadow_distance(scene, camera) -> float:
    """Far end of the shadowed view range: the farthest receiver's bounding sphere (a
    distance from the eye, so it does not change as the camera turns), rounded up to a
    power of 2^(1/4) (small moves keep the splits), at most camera.far."""
    eye = np.asarray(camera.position, dtype=np.float64)
    reach = max(
        (
            np.linalg.norm(inst.sphere_center - eye) + inst.sphere_radius
            for inst in scene.instances
            if inst.receive_shadows
        ),
        default=0.0,
    )
    if reach <= camera.near:
        return min(camera.far, camera.near * 2.0)
    return min(camera.far, 2.0 ** (math.ceil(4.0 * math.log2(reach)) / 4.0))


def cascade_view(rotation, center, radius, size, centers, radii, light_centers, snap: bool = True) -> ShadowView:
    """An orthographic view around a world-space sphere: snapped to texels, deep enough
    towards the light for every caster whose extruded bounds reach the sphere's box."""
    texel = 2.0 * radius / size
    c = rotation @ center
    if snap:
        c[:2] = np.round(c[:2] / texel) * texel
    depth = -c[2]  # distance along the light direction
    reach = np.all(np.abs(light_centers[:, :2] - c[:2]) <= radius + radii[:, None], axis=1) & (
        -light_centers[:, 2] - radii <= depth + radius
    )
    t_near = min([depth - radius] + list(-light_centers[reach, 2] - radii[reach]))
    t_near = math.floor(t_near / radius) * radius  # a stable depth range (and bias)
    t_far = math.ceil((depth + radius) / radius) * radius
    view = look_from((0.0, 0.0, 0.0), rotation)
    view[:2, 3] = -c[:2]
    proj = np.identity(4)
    proj[0, 0] = proj[1, 1] = 1.0 / radius
    proj[2, 2] = -2.0 / (t_far - t_near)  # t = -z_eye in [t_near, t_far] -> [-1, 1]
    proj[2, 3] = -2.0 * t_near / (t_far - t_near) - 1.0
    return ShadowView(view, proj, list(np.flatnonzero(reach)), texel, t_far - t_near)


def cascade_views(scene, camera, light, casters, snap: bool = True) -> ShadowViews:
    settings = light.shadow_map
    count = settings.cascades
    size = tile_size(settings.size, count)
    far = shadow_distance(scene, camera)
    splits = practical_splits(camera.near, far, count, settings.split_lambda)
    starts = np.concatenate([[camera.near], splits[:-1]])
    bands = settings.blend * (splits - starts)
    bands[-1] = 0.0
    tan_y = math.tan(math.radians(camera.fov_y) / 2.0)
    rotation = look_rotation(light.direction)
    eye = np.asarray(camera.position, dtype=np.float64)
    forward = -camera.view_matrix()[2, :3]
    centers, radii = instance_spheres(scene, casters)
    guard = 1.0 - 2.0 * GUARD_TEXELS[settings.filter] / size  # PCSS taps stay in the tile
    views = []
    for k in range(count):
        start = starts[k] - (bands[k - 1] if k else 0.0)  # the previous band blends into this cascade
        z, radius = slice_sphere(tan_y * scene.aspect, tan_y, start, splits[k])
        view = cascade_view(
            rotation, eye + forward * z, radius / guard, size, centers, radii, centers @ rotation.T, snap
        )
        view.casters = [casters[i] for i in view.casters]
        views.append(view)
    if not any(v.casters for v in views):
        views = []
    return ShadowViews("cascades", size, views, splits=list(splits), bands=list(bands))


def light_views(scene, camera, light, casters, snap: bool = True, seen=None) -> ShadowViews:
    """The views of `light`'s shadow map and the casters each one draws (`snap`:
    cascade origins on whole texels; `seen`: (view, receivers) to leave out cube faces
    that no visible receiver looks up)."""
    if light.type == "spot":
        views = spot_views(scene, light, casters)
    elif light.type == "point":
        views = cube_views(scene, light, casters, seen)
    else:
        views = cascade_views(scene, camera, light, casters, snap)
    if light.shadow_map.filter == "pcss":
        for view in views.views:
            view.search_near = blocker_near(scene, views, view)
    return views


def blocker_near(scene, views: ShadowViews, view: ShadowView) -> float:
    """The least linear depth (as the lookup measures it) of the view's casters' world
    boxes: no blocker is nearer the light, so the PCSS search need not reach wider than
    the light's cone at that depth. Depth is linear in the point: the least is a corner's."""
    centers, extents = instance_boxes(scene, view.casters)
    if not len(centers):
        return views.near
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    corners = (centers[:, None, :] + signs[None] * extents[:, None, :]).reshape(-1, 3)
    eye_z = corners @ view.view[2, :3] + view.view[2, 3]
    if views.kind != "cascades":
        return max(float(-eye_z.max()), views.near)
    window = 0.5 * (view.proj[2, 2] * eye_z + view.proj[2, 3] + 1.0)  # orthographic: linear
    return max(float(window.min()) * view.depth_range, 0.0)


def receiver_defines(light, views: ShadowViews) -> dict:
    """The defines of the light's receivers' lighting variant: the lookup's layout and filter."""
    settings = light.shadow_map
    defines: dict[str, object] = {"HAS_SHADOW_MAP": 1, f"SHADOW_FILTER_{settings.filter.upper()}": 1}
    if settings.filter == "pcss":
        defines["PCSS_MAX_FRACTION"] = PCSS_MAX_FRACTION[views.kind]
    if views.kind == "cube":
        defines["SHADOW_CUBE"] = 1
    elif views.kind == "cascades":
        defines["SHADOW_CASCADES"] = len(views.views)
        if getattr(settings, "debug_cascades", False):
            defines["SHADOW_DEBUG_CASCADES"] = 1
    else:
        defines["SHADOW_SPOT"] = 1
    return defines


# -- lookup uniforms --------------------------------------------------------------------

WINDOW = np.array([[0.5, 0, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])


def _pad4(values, fill) -> tuple:
    return tuple(list(values) + [fill] * (4 - len(values)))


def lookup_uniforms(light, views: ShadowViews, camera) -> dict:
    """Uniforms of shadow_lookup.glsl; matrices take camera-relative world positions."""
    settings = light.shadow_map
    eye = np.asarray(camera.position, dtype=np.float64)
    cols, rows = views.grid
    matrices, rects = [], []
    for k, view in enumerate(views.views):
        col, row = views.tile(k)
        tile = np.diag([1.0 / cols, 1.0 / rows, 1.0, 1.0])
        tile[:2, 3] = col / cols, row / rows  # (u, v) -> the tile (times w: perspective too)
        matrices.append(gl_matrix(tile @ WINDOW @ view.proj @ view.view @ translation(eye)))
        rects.append((col / cols, row / rows, (col + 1) / cols, (row + 1) / rows))
    uniforms: dict[str, object] = {
        "u_shadow_bias": (settings.bias, settings.normal_bias, FILTER_RADIUS[settings.filter], settings.light_size),
        "u_shadow_search_near": np.asarray([v.search_near for v in views.views], dtype=np.float32).tobytes(),
        "u_shadow_from_render": b"".join(matrices),
        "u_shadow_rect": np.asarray(rects, dtype=np.float32).tobytes(),
    }
    if views.kind == "cascades":
        uniforms.update(
            u_cascade_far=_pad4(views.splits, 1e30),
            u_cascade_band=_pad4(views.bands, 0.0),
            u_cascade_texel=_pad4([v.texel for v in views.views], 1.0),
            u_cascade_range=_pad4([v.depth_range for v in views.views], 1.0),
            u_camera_forward=tuple(float(x) for x in -camera.view_matrix()[2, :3]),
        )
    else:
        uniforms.update(u_shadow_range=(views.near, views.far), u_shadow_texel_scale=2.0 * views.tan_half / views.size)
        if views.kind == "cube":
            offset = np.asarray(light.position, dtype=np.float64) - eye
            uniforms["u_shadow_light_render"] = tuple(float(x) for x in offset)
    return uniforms
