"""The frame plan builder: which passes run, in which order, with which draws and variants.

Derived from the scene, the view and the render options alone (no GL), so it
can be printed (`glrender plan`) and asserted in tests; the renderer runs it
as written. A pass, shader variant, attribute or texture that nothing in the
scene needs never appears in a plan.

Per frame: the visible instances (culling.py, paper 4.2), the prepass; per
light, what it lights, its scissor (light_scissor.py), its shadow casters and
its shadow technique's passes (techniques.SHADOW_TECHNIQUES, `plan_light`),
then its lighting pass; unshadowed lights share lighting passes where the cost
model says so (batching.py); the resolve pass last. `settings.features.culling
= false` turns every culling step off; the image is the same either way.
"""

from __future__ import annotations

from . import direct_ldr, shadow_masks, single_pass, specialize, terminator_volumes
from .batching import batched_pass, group_lights
from .culling import (
    instance_spheres,
    light_in_frustum,
    light_volume,
    shadow_casters,
    shadows_of,
    visible_instances,
    volume_reaches,
)
from .deferred_plan import Deferrer, shading_choice
from .light_scissor import light_rect
from .options import DEFAULT_OPTIONS, RenderOptions
from .plan import (
    DeferredLightingPass,
    Draw,
    FramePlan,
    LightingPass,
    LightPlan,
    PrepassPass,
    ResolvePass,
    ShadowPlan,
    ShadowRequest,
)
from .scene import Camera, Scene
from .techniques import SHADOW_TECHNIQUES
from .transparency import is_transparent, transparent_pass
from .variants import VariantCache, resolve_variant
from .view import View

CULL_REASONS = ("frustum", "aabb", "light", "shadow_caster")


def light_batch(scene: Scene) -> int:
    return max(1, int(getattr(scene.settings, "light_batch", 1)))


def plan_view(scene: Scene, camera: Camera | None = None) -> View:
    """The view plans are made for: the camera at the scene's settings size."""
    return View.of(camera or scene.camera, (scene.settings.width, scene.settings.height))


class _Builder:
    def __init__(self, scene: Scene, view: View, options: RenderOptions, hdr_output: bool = True):
        self.scene, self.view, self.options = scene, view, options
        self.hdr_output = hdr_output  # the caller reads the HDR image: the frame keeps its resolve
        self.culling = scene.settings.features.culling
        self.variants = VariantCache(scene, options.specialize)
        self.culled: dict = {reason: [] for reason in CULL_REASONS}
        self.lights: dict = {}
        self.skipped: list = []
        self.receiver_defines: dict = {}  # shadowed light index -> its receivers' defines
        self.forward_only: set = set()  # lit by forward passes under deferred shading (terminator bands)

    def visible(self) -> list:
        if not self.culling:
            return list(range(len(self.scene.instances)))
        visible, culled = visible_instances(self.scene, self.view.planes, self.options.aabb_culling)
        self.culled.update(culled)
        return visible

    def lit_by(self, light, visible: list) -> list:
        """The visible instances the light reaches (culled by its volume)."""
        if not self.culling or not visible:
            return visible
        centers, radii = instance_spheres(self.scene, visible)
        reach = volume_reaches(light_volume(light), centers, radii)
        names = [self.scene.instances[i].name for i in visible]
        self.culled["light"] += [f"{n}@{light.name}" for n, r in zip(names, reach) if not r]
        return [i for i, r in zip(visible, reach) if r]

    def casters_of(self, light) -> list:
        casters = shadow_casters(self.scene, light, self.view.planes if self.culling else None)
        casters = [i for i in casters if not is_transparent(self.scene, i)]
        if self.culling:
            kept = set(casters)
            self.culled["shadow_caster"] += [
                f"{inst.name}@{light.name}"
                for i, inst in enumerate(self.scene.instances)
                if inst.cast_shadows and i not in kept and not is_transparent(self.scene, i)
            ]
        return casters

    def skip(self, entry: LightPlan, reason: str):
        entry.skipped = reason
        self.skipped.append(entry.name)

    def shadow_plan(self, entry: LightPlan, light, lit: list, scissor) -> ShadowPlan:
        """The light's shadow technique's passes, or an empty plan (unshadowed)."""
        if entry.declared_shadows == "none":
            return ShadowPlan()
        entry.casters = tuple(self.casters_of(light))
        if not entry.casters:
            entry.shadows, entry.shadows_note = "none", "no caster can shadow the view"
            return ShadowPlan()
        request = ShadowRequest(self.scene, self.view, self.options, entry.index, entry.casters, tuple(lit), scissor)
        shadow = SHADOW_TECHNIQUES[entry.declared_shadows].plan_light(request)
        if shadow.empty:
            entry.shadows, entry.shadows_note = "none", "the shadow technique planned no pass"
        return shadow

    def lighting_pass(self, light_index: int, lit: list, scissor, shadow: ShadowPlan) -> LightingPass:
        light = self.scene.lights[light_index]
        instances = self.scene.instances
        draws = [
            Draw(
                i,
                self.variants.lighting(
                    i,
                    (light,),
                    {**shadow.receiver_defines, terminator_volumes.BAND_DEFINE: 1}
                    if i in shadow.terminator_band
                    else shadow.receiver_defines
                    if instances[i].receive_shadows and shadow.receiver_defines
                    else None,
                ),
            )
            for i in lit
        ]
        return LightingPass(
            f"lighting: {light.name}",
            draws,
            light_indices=(light_index,),
            scissor=scissor,
            stencil_lit_only=shadow.stencil_lit_only,
            shadow_map=shadow.shadow_map,
        )

    def build(self) -> FramePlan:
        scene = self.scene
        visible = self.visible()
        transparent = [i for i in visible if is_transparent(scene, i)]
        if transparent:  # drawn after the opaque frame (transparency.py)
            visible = [i for i in visible if not is_transparent(scene, i)]
        passes: list = [PrepassPass("depth + ambient", [Draw(i, self.variants.prepass(i)) for i in visible])]
        batchable: dict = {}  # unshadowed light index -> (lit, scissor), placed by group_lights
        slots: dict = {}  # unshadowed light index -> where its pass goes
        for li, light in enumerate(scene.lights):
            declared = shadows_of(light, scene)
            entry = self.lights[light.name] = LightPlan(li, light.name, light.type, declared, declared)
            if self.culling and not light_in_frustum(self.view.planes, light):
                self.skip(entry, "outside the view frustum")
                continue
            lit = self.lit_by(light, visible)
            if not lit:
                self.skip(entry, "lights no visible object")
                continue
            entry.lit = tuple(lit)
            entry.scissor = light_rect(light, self.view) if self.culling and self.options.light_scissor else None
            shadow = self.shadow_plan(entry, light, lit, entry.scissor)
            if shadow.empty:
                batchable[li] = (lit, entry.scissor)
                slots[li] = len(passes)
                passes.append(None)
                continue
            passes += shadow.passes
            passes.append(self.lighting_pass(li, lit, entry.scissor, shadow))
            if shadow.terminator_band:
                passes.append(terminator_volumes.band_pass(scene, self.variants, shadow, passes[-1]))
                self.forward_only.update(shadow.terminator_band)
            self.receiver_defines[li] = shadow.receiver_defines
        for li, render_pass in self.unshadowed_passes(visible, batchable).items():
            passes[slots[li]] = render_pass
        passes = [p for p in passes if p is not None]
        shading = shading_choice(scene, self.view, passes, self.options.shading)
        if shading in ("deferred", "masked"):
            deferrer = Deferrer(scene, self.variants, self.receiver_defines, self.forward_only, self.options.gbuffer)
            passes = deferrer.defer(passes)
            if shading == "masked":
                passes = shadow_masks.mask_lights(scene, passes, self.options)
        elif shading == "single":
            passes = single_pass.merge(scene, self.view, passes)
            if self.options.specialize:
                passes = specialize.with_ambient_terms(scene, passes)
        for render_pass in reversed(passes):  # a deferred pass names the light before its forward rest
            if isinstance(render_pass, (LightingPass, DeferredLightingPass)):
                for li in render_pass.light_indices:
                    self.lights[scene.lights[li].name].pass_name = render_pass.name
        if transparent:
            passes.append(transparent_pass(scene, self.view.eye, transparent, self.variants))
        folded = direct_ldr.fold_resolve(scene, passes, self.hdr_output) if self.options.direct_ldr else None
        if self.options.direct_ldr and direct_ldr.eligible(scene, passes, self.hdr_output):
            passes = direct_ldr.rewrite(scene, passes)
        elif folded is not None:
            passes = folded
        else:
            passes.append(ResolvePass("resolve", variant=resolve_variant(scene.settings.tonemap)))
        return FramePlan(
            passes, self.view, self.options, self.lights, self.culled, self.skipped, self.culling, light_batch(scene)
        )

    def unshadowed_passes(self, visible: list, batchable: dict) -> dict:
        """First light of each group -> the group's lighting pass."""
        groups = group_lights(self.scene, self.view, batchable, light_batch(self.scene), visible, self.options.batching)
        out = {}
        for members in groups:
            if len(members) == 1:
                lit, scissor = batchable[members[0]]
                out[members[0]] = self.lighting_pass(members[0], lit, scissor, ShadowPlan())
            else:
                out[members[0]] = batched_pass(self.scene, members, batchable, self.variants)
        return out


def build_plan(
    scene: Scene,
    camera: Camera | None = None,
    options: RenderOptions | None = None,
    view: View | None = None,
    hdr_output: bool = True,
) -> FramePlan:
    """The plan of one frame of `scene` seen by `camera` (default: the scene's), or by `view`;
    `hdr_output=False`: the HDR image is not read (a one-pass frame may skip it, direct_ldr.py)."""
    view = view or plan_view(scene, camera)
    return _Builder(scene, view, options or DEFAULT_OPTIONS, hdr_output).build()
