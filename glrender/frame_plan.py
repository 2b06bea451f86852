"""The frame plan: which passes run, in which order, with which draws and variants.

Derived from the scene and the camera alone (no GL), so it can be printed
(`glrender plan`) and asserted in tests. A pass, shader variant, attribute or
texture that nothing in the scene needs never appears in a plan.

Culling (paper 4.2), all of it switched off by `settings.features.culling = false`:

- frustum: every instance's world bounding sphere against the view frustum's
  planes, then (where the sphere passes) its world-space box;
- lights: a point light is bounded by its sphere, a spot light by its cone
  (the sector of its sphere inside the outer angle); a light whose volume
  misses the frustum, or that reaches no visible object, is skipped whole;
- per light, the visible objects it lights (its volume against their bounds)
  and the shadow casters it needs (paper 4.2.3): casters inside its volume that
  are in the frustum or whose shadow, swept away from the light, can reach it;
- per light, a scissor rectangle: the screen bound of its volume.

Lights that need no stencil (unshadowed) share lighting passes of up to
`settings.light_batch` lights: one draw per object evaluates every light of
the pass that reaches it (`Draw.lights`), instead of one pass per light.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field

import numpy as np

from . import variants
from .scene import Camera, Light, Scene

# Relative slack of every culling comparison: an object that touches a plane or
# a light's boundary (up to rounding) is kept.
CULL_EPS = 1e-6


@dataclass
class Draw:
    instance: int            # index into scene.instances
    variant: variants.Variant
    lights: tuple = ()       # lighting passes: the lights this draw evaluates; () = all of the pass's


@dataclass
class Pass:
    kind: str                # prepass | stencil_volumes | shadow_map | lighting | resolve
    name: str
    draws: list = field(default_factory=list)
    lights: tuple = ()       # indices into scene.lights
    options: dict = field(default_factory=dict)   # per-kind settings (stencil test, scissor, ...)


@dataclass
class FramePlan:
    passes: list
    culled: dict = field(default_factory=dict)     # reason -> [instance names]
    skipped_lights: list = field(default_factory=list)
    lights: dict = field(default_factory=dict)     # light name -> what the plan decided for it
    size: tuple = (0, 0)
    culling: bool = True
    light_batch: int = 1

    def passes_of(self, kind: str) -> list:
        return [p for p in self.passes if p.kind == kind]

    def variants(self) -> set:
        return {d.variant for p in self.passes for d in p.draws} | {
            p.options["variant"] for p in self.passes if "variant" in p.options}

    def draw_count(self) -> int:
        return sum(len(p.draws) for p in self.passes)

    def triangles(self, scene: Scene, render_pass: Pass | None = None) -> int:
        """Mesh triangles the draws of one pass (or of the prepass and lighting passes) submit."""
        passes = [render_pass] if render_pass else [p for p in self.passes if p.kind in ("prepass", "lighting")]
        return sum(scene.meshes[scene.instances[d.instance].mesh].triangle_count
                   for p in passes for d in p.draws)

    def to_dict(self, scene: Scene) -> dict:
        return {
            "size": list(self.size),
            "culling": self.culling,
            "light_batch": self.light_batch,
            "passes": [{
                "kind": p.kind, "name": p.name,
                "lights": [scene.lights[i].name for i in p.lights],
                "draws": [{"instance": scene.instances[d.instance].name, "variant": d.variant.label,
                           **({"lights": [scene.lights[i].name for i in d.lights]} if d.lights else {})}
                          for d in p.draws],
                "options": {k: _jsonable(v) for k, v in p.options.items()},
            } for p in self.passes],
            "lights": {name: _jsonable({k: ([scene.instances[i].name for i in v] if k in ("lit", "casters") else v)
                                        for k, v in info.items()})
                       for name, info in self.lights.items()},
            "culled": self.culled,
            "skipped_lights": self.skipped_lights,
            "variants": sorted(v.label for v in self.variants()),
            "totals": {"passes": len(self.passes), "draws": self.draw_count(),
                       "triangles": self.triangles(scene)},
        }

    def describe(self, scene: Scene) -> str:
        w, h = self.size
        title = f"frame plan: {scene.path.name}" if scene.path else "frame plan"
        lines = [f"{title}  {w}x{h}  culling {'on' if self.culling else 'off'}, "
                 f"light batch {self.light_batch}",
                 f"{len(self.passes)} passes, {self.draw_count()} draws, "
                 f"{self.triangles(scene):,} mesh triangles (prepass + lighting)"]
        if self.lights:
            lines.append("")
            lines.append("lights:")
            width = max(len(n) for n in self.lights)
            for name, info in self.lights.items():
                lines.append(f"  {name:<{width}}  {_light_summary(info, w * h)}")
        lines.append("")
        lines.append("passes:")
        for n, p in enumerate(self.passes, 1):
            extra = ", ".join(f"{k}={_short(v)}" for k, v in p.options.items())
            count = f"{len(p.draws)} draw{'s' if len(p.draws) != 1 else ''}" if p.draws else ""
            head = f"{n:>3}. {p.kind:<16} {p.name}"
            lines.append(head + (f"  [{count}]" if count else "") + (f"  ({extra})" if extra else ""))
            for d in p.draws:
                lit = (" <- " + ", ".join(scene.lights[i].name for i in d.lights)
                       if d.lights and len(p.lights) > 1 else "")
                lines.append(f"         {scene.instances[d.instance].name:<20} {d.variant.label}{lit}")
        culled = [(reason, names) for reason, names in self.culled.items() if names]
        if culled:
            lines.append("")
        for reason, names in culled:
            lines.append(f"culled ({reason}, {len(names)}): {', '.join(names)}")
        if self.skipped_lights:
            lines.append("lights skipped: " + ", ".join(
                f"{n} ({self.lights.get(n, {}).get('skipped', '?')})" for n in self.skipped_lights))
        return "\n".join(lines)


def _light_summary(info: dict, full: int) -> str:
    parts = [f"{info['type']:<11}"]
    if info.get("skipped"):
        return parts[0] + f" skipped: {info['skipped']}"
    shadows = info["shadows"]
    if info.get("declared_shadows", shadows) != shadows:
        shadows += f" (declared {info['declared_shadows']}: {info.get('shadows_note', '')})"
    parts.append(f"shadows {shadows}")
    parts.append(f"lit {len(info['lit'])}")
    if info["shadows"] != "none" or info.get("declared_shadows", "none") != "none":
        parts.append(f"casters {len(info.get('casters', ()))}")
    rect = info.get("scissor")
    if rect is not None:
        parts.append(f"scissor {rect[2]}x{rect[3]} at ({rect[0]},{rect[1]}) "
                     f"= {100.0 * rect[2] * rect[3] / max(full, 1):.0f}%")
    parts.append(f"-> {info.get('pass', '?')}")
    return "  ".join(parts)


def _short(value) -> str:
    if isinstance(value, variants.Variant):
        return value.label
    text = str(_jsonable(value))
    return text if len(text) <= 60 else text[:57] + "..."


def _jsonable(value):
    if isinstance(value, variants.Variant):
        return value.label
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


# -- culling geometry (world space, float64) ---------------------------------

def frustum_planes(camera: Camera, aspect: float) -> np.ndarray:
    """Inward planes (a, b, c, d), normalised, of the view frustum (Gribb-Hartmann).

    With an infinite far plane the far row degenerates; it is dropped.
    """
    m = camera.projection_matrix(aspect) @ camera.view_matrix()
    rows = [m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2]]
    if not math.isinf(camera.far):
        rows.append(m[3] - m[2])
    planes = np.array(rows)
    return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)


def _slack(scale) -> np.ndarray:
    return CULL_EPS * (1.0 + np.abs(scale))


def sphere_in_frustum(planes: np.ndarray, center, radius: float) -> bool:
    d = planes[:, :3] @ np.asarray(center, dtype=np.float64) + planes[:, 3]
    return bool(np.all(d >= -radius - _slack(np.abs(d) + radius)))


def spheres_in_frustum(planes: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Vectorised sphere test: (N, 3) centres, (N,) radii -> (N,) bool."""
    d = centers @ planes[:, :3].T + planes[:, 3]                 # (N, P)
    r = radii[:, None]
    return np.all(d >= -r - _slack(np.abs(d) + r), axis=1)


def boxes_in_frustum(planes: np.ndarray, centers: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """World-space boxes (centre, half extent) against the planes: (N,) bool."""
    d = centers @ planes[:, :3].T + planes[:, 3]                 # (N, P)
    r = extents @ np.abs(planes[:, :3]).T                        # projected half extent
    return np.all(d >= -r - _slack(np.abs(d) + r), axis=1)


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
    worlds = np.array([inst.world for inst in insts], dtype=np.float64)       # (N, 4, 4)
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
    kind: str                      # all | sphere | cone
    position: np.ndarray | None = None
    radius: float = math.inf
    axis: np.ndarray | None = None
    cos_angle: float = -1.0        # cone half angle (the effective outer angle)
    sin_angle: float = 0.0
    bound_center: np.ndarray | None = None   # bounding sphere of the volume
    bound_radius: float = math.inf


def spot_half_angle(light: Light) -> float:
    """The half angle (radians) beyond which a spot light adds exactly nothing.

    Matches lighting.light_uniforms: the smoothstep's lower edge is
    min(cos(outer), cos(inner) - 1e-5); a small angular margin is added.
    """
    cos_outer = math.cos(math.radians(light.outer_angle))
    cos_inner = math.cos(math.radians(light.inner_angle))
    edge = min(cos_outer, cos_inner - 1e-5)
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
    v = centers - volume.position
    dist = np.linalg.norm(v, axis=1)
    slack = _slack(dist + radii)
    hit = dist <= volume.radius + radii + slack
    if volume.kind == "cone":
        a = v @ volume.axis                                   # along the axis
        y = np.sqrt(np.maximum(dist * dist - a * a, 0.0))     # off the axis
        c, s = volume.cos_angle, volume.sin_angle
        behind = a * c + y * s < 0.0                          # nearest cone point is the apex
        lateral = y * c - a * s                               # distance to the cone's surface
        hit &= np.where(behind, dist <= radii + slack, lateral <= radii + slack)
    return hit


def light_reaches(light: Light, center, radius: float) -> bool:
    """Whether an object's bounding sphere meets the light's volume (sphere, or cone for spots)."""
    return bool(volume_reaches(light_volume(light), np.asarray(center, dtype=np.float64)[None],
                               np.array([float(radius)]))[0])


def light_in_frustum(planes: np.ndarray, light: Light) -> bool:
    """Whether a light's volume can meet the view frustum (conservative, per plane)."""
    volume = light_volume(light)
    if volume.kind == "all":
        return True
    if math.isinf(volume.radius):
        return True
    n, d = planes[:, :3], planes[:, 3]
    if volume.kind == "sphere":
        return sphere_in_frustum(planes, volume.position, volume.radius)
    # Sector against each plane: its farthest point along n is the apex plus
    # R * max(0, cos(max(0, phi - theta))), phi the angle between n and the axis.
    phi = np.arccos(np.clip(n @ volume.axis, -1.0, 1.0))
    theta = math.atan2(volume.sin_angle, volume.cos_angle)
    reach = volume.radius * np.maximum(0.0, np.cos(np.maximum(0.0, phi - theta)))
    apex = n @ volume.position + d
    sector = apex + reach >= -_slack(np.abs(apex) + volume.radius)
    return bool(np.all(sector)) and sphere_in_frustum(planes, volume.bound_center, volume.bound_radius)


def shadow_reaches_frustum(planes: np.ndarray, light: Light, centers: np.ndarray,
                           radii: np.ndarray) -> np.ndarray:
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
        start = centers @ n.T + d + radii[:, None]             # (N, P)
        outside = (start < -_slack(np.abs(start))) & ((n @ u) <= 0.0)[None, :]
        return ~np.any(outside, axis=1)
    p = np.asarray(light.position, dtype=np.float64)
    v = centers - p
    dist = np.linalg.norm(v, axis=1)
    keep = dist <= radii * (1.0 + CULL_EPS)                   # the light is inside the caster's bounds
    safe = np.where(keep, 1.0, dist)
    u = v / safe[:, None]
    sin_a = np.clip(radii / safe, 0.0, 1.0)
    cos_a = np.sqrt(np.maximum(1.0 - sin_a * sin_a, 1e-300))
    slope = u @ n.T + sin_a[:, None]                           # d(distance)/ds, (N, P)
    base = (p @ n.T + d)[None, :]                              # (1, P)
    f_start = base + dist[:, None] * slope
    tol = _slack(np.abs(f_start))
    if math.isinf(light.radius):
        outside = (f_start < -tol) & (slope <= 0.0)
    else:
        far = np.maximum(float(light.radius) / cos_a, dist)
        f_end = base + far[:, None] * slope
        outside = (f_start < -tol) & (f_end < -_slack(np.abs(f_end)))
    return keep | ~np.any(outside, axis=1)


def light_scissor(light: Light, camera: Camera, width: int, height: int):
    """Pixel rectangle (x, y, w, h), GL window coordinates, bounding the light's
    volume on screen; None for the whole view (see `light_scissor.light_rect`)."""
    from .light_scissor import light_rect     # (that module builds on light_volume here)
    return light_rect(light, camera, width / height, (width, height))


def union_rect(rects):
    """Smallest rectangle holding all `rects` (None = the whole view)."""
    if not rects or any(r is None for r in rects):
        return None
    x0 = min(r[0] for r in rects)
    y0 = min(r[1] for r in rects)
    x1 = max(r[0] + r[2] for r in rects)
    y1 = max(r[1] + r[3] for r in rects)
    return (x0, y0, x1 - x0, y1 - y0)


def shadows_of(light: Light, scene: Scene) -> str:
    return light.shadows if scene.settings.features.shadows else "none"


def shadow_casters(scene: Scene, light: Light, camera: Camera | None = None) -> list:
    """Instances that may cast a shadow of `light` into the view (paper 4.2.3).

    Casters inside the light's volume (its sphere or cone); with a camera,
    only those in the frustum or whose shadow can reach it (a caster outside
    the frustum can still throw a shadow into it). Every caster when culling
    is off.
    """
    candidates = [i for i, inst in enumerate(scene.instances) if inst.cast_shadows]
    if not scene.settings.features.culling or not candidates:
        return candidates
    centers = np.array([scene.instances[i].sphere_center for i in candidates], dtype=np.float64)
    radii = np.array([scene.instances[i].sphere_radius for i in candidates], dtype=np.float64)
    keep = volume_reaches(light_volume(light), centers, radii)
    if camera is not None:
        planes = frustum_planes(camera, scene.aspect)
        keep &= spheres_in_frustum(planes, centers, radii) | shadow_reaches_frustum(planes, light, centers, radii)
    return [i for i, k in zip(candidates, keep) if k]


SHADOW_MODULES = {"volume": "shadow_volumes", "map": "shadow_maps"}


def plan_shadows(method, scene, camera, light_index, casters, lit):
    """Ask the shadow technique for its passes: (passes before the lighting pass,
    options of the lighting pass, defines of the receivers' lighting variants)."""
    module = importlib.import_module(f"glrender.{SHADOW_MODULES[method]}")
    return module.plan_light(scene, camera, light_index, casters, lit)


def light_batch(scene: Scene) -> int:
    return max(1, int(getattr(scene.settings, "light_batch", 1)))


# Whether the AABB test runs after the sphere test, and whether unbounded-by-
# shadow lighting passes get their light's scissor rectangle (bench/culling.py).
USE_AABB = True
USE_LIGHT_SCISSOR = True


# -- batching lights into shared lighting passes -------------------------------

# "auto": lights share a pass where the cost estimate below says it is cheaper;
# "always": consecutive unshadowed lights fill passes of up to light_batch.
BATCHING = "auto"

# Cost estimate, in units of one pixel shaded by one light; calibrated on
# llvmpipe (bench/batching.py): a triangle through a lighting pass's vertex
# stage costs about 8 pixel-lights, a pass about 5000, and a pixel's base cost
# (depth test, texture fetches, blending) about one light's BRDF. A draw's pixels
# are estimated as half its bounding sphere's screen rectangle (clipped to the
# pass's scissor).
COST_TRIANGLE = 8.0
COST_PASS = 5000.0
COST_PIXEL_BASE = 1.0
COST_PIXEL_LIGHT = 1.0
PIXEL_FILL = 0.5


class _VariantCache:
    """variants.prepass_variant / lighting_variant, memoised for one plan: the
    result depends only on the material, whether the mesh has UVs, the
    features, what light_defines() reads of the lights, and the extra defines."""

    def __init__(self, scene: Scene):
        self.scene, self.features = scene, scene.settings.features
        self._cache: dict = {}

    def _base(self, index):
        inst = self.scene.instances[index]
        return inst.material, self.scene.meshes[inst.mesh].uvs is not None

    def prepass(self, index):
        material, uvs = self._base(index)
        key = ("prepass", material, uvs)
        v = self._cache.get(key)
        if v is None:
            v = self._cache[key] = variants.prepass_variant(self.scene.materials[material], self.features, uvs)
        return v

    def lighting(self, index, lights, extra=None):
        material, uvs = self._base(index)
        try:
            extra_key = tuple(sorted(extra.items())) if extra else ()
            key = ("lighting", material, uvs, tuple(id(l) for l in lights), extra_key)
            hash(key)
        except TypeError:
            key = None
        v = self._cache.get(key) if key is not None else None
        if v is None:
            v = variants.lighting_variant(self.scene.materials[material], self.features, uvs, list(lights), extra)
            if key is not None:
                self._cache[key] = v
        return v


@dataclass
class _Slot:
    light: int        # where an unshadowed light's pass goes, once lights are grouped


def sphere_rects(view, proj, near: float, centers, radii, width, height) -> np.ndarray:
    """Screen rectangles (x0, y0, x1, y1) bounding spheres, (N, 4); the whole
    view for a sphere that reaches the near plane."""
    c = centers @ view[:3, :3].T + view[:3, 3]
    r = np.asarray(radii, dtype=np.float64)
    out = np.tile(np.array([0.0, 0.0, width, height]), (len(r), 1))
    front = c[:, 2] + r < -near
    if front.any():
        cf, rf = c[front], r[front]
        a = cf[:, 2] ** 2 - rf ** 2
        for axis, scale, size in ((0, proj[0, 0], width), (1, proj[1, 1], height)):
            cx, cz = cf[:, axis], cf[:, 2]
            root = rf * np.sqrt(np.maximum(cx * cx + cz * cz - rf * rf, 0.0))
            k0, k1 = (-cx * cz - root) / a, (-cx * cz + root) / a
            lo = np.clip((scale * np.minimum(k0, k1) + 1.0) * 0.5 * size, 0, size)
            hi = np.clip((scale * np.maximum(k0, k1) + 1.0) * 0.5 * size, 0, size)
            out[front, axis], out[front, axis + 2] = lo, hi
    return out


def _group_lights(scene, camera, batchable, batch_size, visible, centers, radii, view, proj, width, height):
    """Unshadowed lights -> groups (tuples of light indices); a group of one is a per-light pass."""
    order = sorted(batchable)
    if batch_size <= 1 or len(order) <= 1:
        return [(li,) for li in order]
    rects = {li: batchable[li][1] for li in order}
    if BATCHING == "always" or all(r is None for r in rects.values()):
        # No scissor to lose: sharing a pass only saves work.
        return [tuple(order[i:i + batch_size]) for i in range(0, len(order), batch_size)]
    position = {index: n for n, index in enumerate(visible)}
    obj = sphere_rects(view, proj, camera.near, centers[visible], radii[visible], width, height)
    tris = np.array([scene.meshes[scene.instances[i].mesh].triangle_count for i in visible], dtype=np.float64)
    masks = {}
    for li in order:
        m = np.zeros(len(visible))
        m[[position[i] for i in batchable[li][0]]] = 1.0
        masks[li] = m
    full = (0, 0, width, height)
    x0, y0, x1, y1 = (np.ascontiguousarray(obj[:, k]) for k in range(4))
    vertex = COST_TRIANGLE * tris

    def cost(members, counts=None):
        if counts is None:
            counts = sum(masks[li] for li in members)
        rect = union_rect([rects[li] for li in members]) or full
        w = np.minimum(x1, rect[0] + rect[2]) - np.maximum(x0, rect[0])
        h = np.minimum(y1, rect[1] + rect[3]) - np.maximum(y0, rect[1])
        pixels = np.maximum(w, 0.0) * np.maximum(h, 0.0) * PIXEL_FILL
        used = np.minimum(counts, 1.0)
        return COST_PASS + float(used @ (vertex + COST_PIXEL_BASE * pixels)
                                 + COST_PIXEL_LIGHT * (counts @ pixels))

    def area(li):
        r = rects[li] or full
        return r[2] * r[3]

    groups = []   # [members, cost, counts]
    for li in sorted(order, key=lambda l: (-area(l), l)):
        single = cost([li], masks[li])
        best, best_gain = None, 0.0
        for group in groups:
            if len(group[0]) >= batch_size:
                continue
            counts = group[2] + masks[li]
            merged = cost(group[0] + [li], counts)
            gain = group[1] + single - merged
            if gain > best_gain:
                best, best_gain, best_cost, best_counts = group, gain, merged, counts
        if best is None:
            groups.append([[li], single, masks[li]])
        else:
            best[0].append(li)
            best[1], best[2] = best_cost, best_counts
    return sorted((tuple(sorted(g[0])) for g in groups), key=lambda g: g[0])


def _batched_pass(scene, members, batchable, var) -> Pass:
    """One lighting pass for several unshadowed lights; each draw evaluates those that reach it."""
    lit_of = {li: set(batchable[li][0]) for li in members}
    draws = []
    for i in sorted(set().union(*lit_of.values())):
        reaching = tuple(li for li in members if i in lit_of[li])
        variant = var.lighting(i, tuple(scene.lights[li] for li in reaching))
        if len(reaching) > 1 and ("SHADING_VERTEX", 1) in variant.defines:
            # Gouraud: llvmpipe interpolates from plane equations at the window
            # origin, so an interpolated sum of lights differs from the sum of the
            # interpolated lights by up to ~2e-5 relative along thin triangles.
            # One draw per light keeps the image that of per-light passes.
            draws += [Draw(i, var.lighting(i, (scene.lights[li],)), (li,)) for li in reaching]
        else:
            draws.append(Draw(i, variant, reaching))
    # Grouped by variant (fewer program changes); each pixel gets one draw per
    # pass (depth EQUAL), so the order does not change the sums.
    first = {}
    for d in draws:
        first.setdefault(d.variant, len(first))
    draws.sort(key=lambda d: (first[d.variant], d.lights))
    rect = union_rect([batchable[li][1] for li in members])
    return Pass("lighting", "lighting: " + " + ".join(scene.lights[li].name for li in members),
                draws, tuple(members), {"scissor": rect} if rect is not None else {})


# -- the plan ----------------------------------------------------------------

def build_plan(scene: Scene, camera: Camera | None = None) -> FramePlan:
    camera = camera or scene.camera
    features = scene.settings.features
    culling = features.culling
    width, height = scene.settings.width, scene.settings.height
    planes = frustum_planes(camera, scene.aspect)
    view, proj = camera.view_matrix(), camera.projection_matrix(scene.aspect)
    instances = scene.instances
    names = [inst.name for inst in instances]
    culled = {"frustum": [], "aabb": [], "light": [], "shadow_caster": []}

    count = len(instances)
    centers = np.array([inst.sphere_center for inst in instances], dtype=np.float64).reshape(-1, 3)
    radii = np.array([inst.sphere_radius for inst in instances], dtype=np.float64).reshape(-1)
    visible_mask = np.ones(count, dtype=bool)
    if culling and count:
        visible_mask = spheres_in_frustum(planes, centers, radii)
        culled["frustum"] = [names[i] for i in np.flatnonzero(~visible_mask)]
        if USE_AABB and visible_mask.any():
            passed = np.flatnonzero(visible_mask)
            box_c, box_e = instance_boxes(scene, passed)
            box_ok = boxes_in_frustum(planes, box_c, box_e)
            for i in passed[~box_ok]:
                visible_mask[i] = False
                culled["aabb"].append(names[i])
    visible = [int(i) for i in np.flatnonzero(visible_mask)]

    var = _VariantCache(scene)
    passes = [Pass("prepass", "depth + ambient", [Draw(i, var.prepass(i)) for i in visible])]

    batch_size = light_batch(scene)
    lights_info: dict = {}
    skipped = []
    batchable = {}        # light index -> (lit, scissor): unshadowed lights, placed by _group_lights
    for li, light in enumerate(scene.lights):
        info = lights_info[light.name] = {"index": li, "type": light.type}
        declared = shadows_of(light, scene)
        info["shadows"] = info["declared_shadows"] = declared
        lit = visible
        if culling:
            if not light_in_frustum(planes, light):
                info["skipped"] = "outside the view frustum"
                skipped.append(light.name)
                continue
            if visible:
                reach = volume_reaches(light_volume(light), centers[visible], radii[visible])
                lit = [i for i, r in zip(visible, reach) if r]
                culled["light"] += [f"{names[i]}@{light.name}" for i, r in zip(visible, reach) if not r]
        if not lit:
            info["skipped"] = "lights no visible object"
            skipped.append(light.name)
            continue
        info["lit"] = lit
        scissor = light_scissor(light, camera, width, height) if culling and USE_LIGHT_SCISSOR else None

        method = declared
        casters = []
        if method != "none":
            casters = shadow_casters(scene, light, camera if culling else None)
            info["casters"] = casters
            if culling:
                kept = set(casters)
                culled["shadow_caster"] += [f"{inst.name}@{light.name}" for i, inst in enumerate(instances)
                                            if inst.cast_shadows and i not in kept]
            if not casters:
                method = "none"
                info["shadows"] = "none"
                info["shadows_note"] = "no caster can shadow the view"

        options, extra_defines, shadow_passes = {}, {}, []
        if method != "none":
            shadow_passes, options, extra_defines = plan_shadows(method, scene, camera, li, casters, lit)
            options = dict(options or {})
            if not shadow_passes and not extra_defines and not (set(options) - {"scissor"}):
                method = "none"          # the technique found nothing to do: an unshadowed light
                info["shadows"] = "none"
                info["shadows_note"] = "the shadow technique planned no pass"
        if method == "none":
            batchable[li] = (lit, scissor)
            info["scissor"] = scissor
            passes.append(_Slot(li))
            continue
        passes += shadow_passes
        if "scissor" not in options and scissor is not None:
            options["scissor"] = scissor
        info["scissor"] = options.get("scissor")
        name = f"lighting: {light.name}"
        info["pass"] = name
        passes.append(Pass("lighting", name, [
            Draw(i, var.lighting(i, (light,), extra_defines if instances[i].receive_shadows else None))
            for i in lit], (li,), options))

    groups = _group_lights(scene, camera, batchable, batch_size, visible, centers, radii, view, proj, width, height)
    group_pass = {}
    for members in groups:
        if len(members) == 1:
            li = members[0]
            lit, scissor = batchable[li]
            render_pass = Pass("lighting", f"lighting: {scene.lights[li].name}", [
                Draw(i, var.lighting(i, (scene.lights[li],))) for i in lit], (li,), {"scissor": scissor} if scissor is not None else {})
        else:
            render_pass = _batched_pass(scene, members, batchable, var)
        group_pass[members[0]] = render_pass
        for li in members:
            lights_info[scene.lights[li].name]["pass"] = render_pass.name
    passes = [group_pass.get(p.light) if isinstance(p, _Slot) else p for p in passes]
    passes = [p for p in passes if p is not None]

    passes.append(Pass("resolve", "resolve", [],
                       options={"variant": variants.resolve_variant(scene.settings.tonemap)}))
    return FramePlan(passes, culled, skipped, lights_info, (width, height), culling, batch_size)
