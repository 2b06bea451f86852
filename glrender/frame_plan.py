"""The frame plan: which passes run, in which order, with which draws and variants.

Derived from the scene and the camera alone (no GL), so it can be printed
(`glrender plan`) and asserted in tests. A pass, shader variant, attribute or
texture that nothing in the scene needs never appears in a plan.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, field

import numpy as np

from . import variants
from .scene import Camera, Light, Scene


@dataclass
class Draw:
    instance: int            # index into scene.instances
    variant: variants.Variant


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

    def passes_of(self, kind: str) -> list:
        return [p for p in self.passes if p.kind == kind]

    def variants(self) -> set:
        return {d.variant for p in self.passes for d in p.draws} | {
            p.options["variant"] for p in self.passes if "variant" in p.options}

    def to_dict(self, scene: Scene) -> dict:
        return {
            "passes": [{
                "kind": p.kind, "name": p.name,
                "lights": [scene.lights[i].name for i in p.lights],
                "draws": [{"instance": scene.instances[d.instance].name, "variant": d.variant.label}
                          for d in p.draws],
                "options": {k: (v.label if isinstance(v, variants.Variant) else v)
                            for k, v in p.options.items()},
            } for p in self.passes],
            "culled": self.culled,
            "skipped_lights": self.skipped_lights,
            "variants": sorted(v.label for v in self.variants()),
        }

    def describe(self, scene: Scene) -> str:
        lines = []
        for n, p in enumerate(self.passes, 1):
            extra = ", ".join(f"{k}={v.label if isinstance(v, variants.Variant) else v}"
                              for k, v in p.options.items())
            lines.append(f"{n}. {p.name}" + (f"  ({extra})" if extra else ""))
            for d in p.draws:
                lines.append(f"     {scene.instances[d.instance].name:<20} {d.variant.label}")
        for reason, names in self.culled.items():
            if names:
                lines.append(f"culled ({reason}): {', '.join(names)}")
        if self.skipped_lights:
            lines.append(f"lights skipped: {', '.join(self.skipped_lights)}")
        return "\n".join(lines)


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


def sphere_in_frustum(planes: np.ndarray, center, radius: float) -> bool:
    return bool(np.all(planes[:, :3] @ center + planes[:, 3] >= -radius))


def light_reaches(light: Light, center, radius: float) -> bool:
    """Whether an object's bounding sphere meets the light's sphere of influence."""
    if light.type == "directional" or math.isinf(light.radius):
        return True
    return float(np.linalg.norm(center - light.position)) <= light.radius + radius


def shadows_of(light: Light, scene: Scene) -> str:
    return light.shadows if scene.settings.features.shadows else "none"


def shadow_casters(scene: Scene, light: Light) -> list:
    """Instances that may cast a shadow of `light` into the view: casters inside
    its sphere, visible or not (paper 4.2.3: a caster outside the frustum can
    still throw a shadow into it)."""
    return [i for i, inst in enumerate(scene.instances)
            if inst.cast_shadows and (not scene.settings.features.culling or
                                      light_reaches(light, inst.sphere_center, inst.sphere_radius))]


SHADOW_MODULES = {"volume": "shadow_volumes", "map": "shadow_maps"}


def plan_shadows(method, scene, camera, light_index, casters, lit):
    """Ask the shadow technique for its passes: (passes before the lighting pass,
    options of the lighting pass, defines of the receivers' lighting variants)."""
    module = importlib.import_module(f"glrender.{SHADOW_MODULES[method]}")
    return module.plan_light(scene, camera, light_index, casters, lit)


# -- the plan ----------------------------------------------------------------

def build_plan(scene: Scene, camera: Camera | None = None) -> FramePlan:
    camera = camera or scene.camera
    features = scene.settings.features
    planes = frustum_planes(camera, scene.aspect)
    culled = {"frustum": []}
    visible = []
    for index, inst in enumerate(scene.instances):
        if features.culling and not sphere_in_frustum(planes, inst.sphere_center, inst.sphere_radius):
            culled["frustum"].append(inst.name)
        else:
            visible.append(index)

    def has_uvs(index):
        return scene.meshes[scene.instances[index].mesh].uvs is not None

    def material(index):
        return scene.materials[scene.instances[index].material]

    passes = [Pass("prepass", "depth + ambient", [
        Draw(i, variants.prepass_variant(material(i), features, has_uvs(i))) for i in visible])]

    skipped, culled["light"] = [], []
    for li, light in enumerate(scene.lights):
        lit = visible
        if features.culling:
            if light.type != "directional" and not math.isinf(light.radius) and \
                    not sphere_in_frustum(planes, light.position, light.radius):
                skipped.append(light.name)
                continue
            lit = [i for i in visible if light_reaches(light, scene.instances[i].sphere_center,
                                                       scene.instances[i].sphere_radius)]
            culled["light"] += [f"{scene.instances[i].name}@{light.name}" for i in visible if i not in lit]
        if not lit:
            skipped.append(light.name)
            continue
        method = shadows_of(light, scene)
        options, extra_defines = {}, {}
        if method != "none":
            casters = shadow_casters(scene, light)
            shadow_passes, options, extra_defines = plan_shadows(method, scene, camera, li, casters, lit)
            passes += shadow_passes
        passes.append(Pass("lighting", f"lighting: {light.name}", [
            Draw(i, variants.lighting_variant(material(i), features, has_uvs(i), [light],
                                              extra_defines if scene.instances[i].receive_shadows else None))
            for i in lit], (li,), options))

    passes.append(Pass("resolve", "resolve", [],
                       options={"variant": variants.resolve_variant(scene.settings.tonemap)}))
    return FramePlan(passes, culled, skipped)
