"""Planning deferred shading (no GL): the forward plan's passes, rewritten.

The forward plan is built first (frame_plan.py); `defer` then replaces its
prepass with a G-buffer pass and each lighting pass with a deferred one (one
full-screen triangle per BRDF slot among the pass's draws) plus, where some of
its draws cannot be deferred, a forward lighting pass with just those. The
stencil, shadow and scissor passes stay as they are.

`shading_choice` decides: RenderOptions.shading "forward" or "deferred", or
"auto", which defers when the target is single-sample and the cost estimate
below says the frame gets cheaper.
"""

from __future__ import annotations

from . import gbuffer_layout, shadow_masks, single_pass
from .batching import COST_PASS, COST_TRIANGLE, covered_pixels, instance_rects
from .plan import DeferredLightingPass, Draw, GBufferPass, LightingPass, PrepassPass, ResourceRef
from .scene import Scene
from .transforms import rect_area, union_rect
from .variants import VariantCache, deferred_light_variant, gbuffer_variant, used_maps
from .view import View

GBUFFER = ResourceRef("g-buffer")

# Cost, in the units of batching.py (tens of ns each on llvmpipe, 2 cores). First calibrated
# with per-pass wall times (render(timing=True)) on the TreeScene at 640x480, 1 and 5
# lights, forward and deferred in one process: a forward light pass costs its
# triangles (COST_TRIANGLE) and, per covered pixel, FORWARD_PIXEL for its first light
# and FORWARD_LIGHT for each further one (depth EQUAL over every layer it draws) and
# FORWARD_MAP per material map sampled there (the TreeScene's diffuse maps are filtered
# anisotropically: a bump or texture pass costs about twice a plain one); a deferred pass
# DEFERRED_PIXEL and DEFERRED_LIGHT per pixel of its scissor and slot; the G-buffer adds
# GBUFFER_WRITE per covered pixel of the prepass and FORWARD_MAP per map the prepass does
# not sample (PREPASS_MAPS). Recalibrated on frame times (paired, frames of the paths
# interleaved in one process, 3 blocks, load shared) after the one-light pass lost its
# loop (shaders/include/light_steps.glsl): deferred/forward frame 0.79-0.86 at 2 textured
# lights, 0.94-1.03 at 2 plain ones, 0.88-0.94 at 3; 0.88-1.00 at 2 bump volume lights,
# 0.96-1.07 plain; 1.02-1.07 at 2 plain map lights; 1.28 at 1 plain volume light.
FORWARD_PIXEL, FORWARD_LIGHT = 1.26, 0.29
DEFERRED_PIXEL, DEFERRED_LIGHT = 1.1, 0.13
GBUFFER_WRITE = 1.18
FORWARD_MAP = 1.2
PREPASS_MAPS = frozenset({"diffuse", "emission", "occlusion"})
# The masked path (shadow_masks.py), in the same units: a mask pass costs MASK_PIXEL per
# pixel of its scissor; the one pass for all its lights MASKED_PIXEL and MASKED_LIGHT per
# light, per pixel of the union of their scissors and slot (it reads the frame back and
# shades each light where it applies). Fitted to frame times, as above: without stencil
# lights (no masks) the one pass against their deferred passes was 0.93-1.08x at 2 plain
# lights, 0.92-0.96x at 3, 0.70-1.05x at 2 textured; with stencil lights 0.96-1.23x at 2-3,
# 0.97-1.02x at 5 and 0.93-1.31x at 8 (the texture barrier before the pass waits for every
# volume pass, which per-pass times do not show); after the masked frame's last pass became
# its resolve (direct_ldr.py) 0.92-1.11x at 5 (TreeScene) and 0.97-1.01x at 7 (peer scene):
# MASK_PIXEL carries that, so masks pay from 5 full-screen stencil lights on (a tie).
MASK_PIXEL = 0.45
MASKED_PIXEL, MASKED_LIGHT = 1.5, 0.3


def deferrable(scene: Scene, index: int) -> bool:
    """Whether the G-buffer describes the draw's lighting: per-pixel shading, or flat
    shading without parallax (Gouraud is lit per vertex)."""
    inst = scene.instances[index]
    material = scene.materials[inst.material]
    maps = used_maps(material, scene.settings.features, scene.meshes[inst.mesh].uvs is not None)
    shading = "pixel" if "normal" in maps else material.shading
    return shading == "pixel" or (shading == "flat" and "height" not in maps)


def slot_key(scene: Scene, index: int) -> tuple:
    """What a deferred light pass compiles per slot: the BRDF (and its distribution)."""
    material = scene.materials[scene.instances[index].material]
    return material.model, material.distribution if material.model == "cook-torrance" else ""


class Deferrer:
    def __init__(
        self,
        scene: Scene,
        variants: VariantCache,
        receiver_defines: dict,
        forward_only=frozenset(),
        layout: str = "compact",
    ):
        self.scene, self.variants = scene, variants
        self.requested_layout = layout  # RenderOptions.gbuffer
        self.forward_only = forward_only  # instances kept in forward passes (a terminator band pass)
        self.receiver_defines = receiver_defines  # light index -> its shadow technique's receiver defines
        self.face_normal = any("HAS_SHADOW_MAP" in d for d in receiver_defines.values())
        self.layout = gbuffer_layout.GBufferLayout("full", self.face_normal)  # chosen by gbuffer_pass
        self.slots: dict = {}  # slot key -> slot number (1, 2, ...)
        self._slot_of: dict = {}  # instance -> its slot
        self.one_slot = False  # the G-buffer pass's draws are all of slot 1

    def slot(self, index: int) -> int:
        slot = self._slot_of.get(index)
        if slot is None:
            slot = self._slot_of[index] = (
                self.slots.setdefault(slot_key(self.scene, index), len(self.slots) + 1)
                if deferrable(self.scene, index) and index not in self.forward_only
                else 0
            )
        return slot

    def gbuffer_pass(self, prepass: PrepassPass) -> GBufferPass:
        slots = tuple(self.slot(d.instance) for d in prepass.draws)
        instances = self.scene.instances
        deferred = [
            (instances[d.instance].material, slot, self.gbuffer_variant(d.instance, slot).defines)
            for d, slot in zip(prepass.draws, slots)
            if slot
        ]
        self.layout = layout = gbuffer_layout.choose(self.requested_layout, deferred, self.face_normal)
        # every surface pixel of one slot: the light passes need not test it (GBUFFER_ONE_SLOT)
        self.one_slot = set(slots) == {1}
        draws = [Draw(d.instance, self.gbuffer_variant(d.instance, slot)) for d, slot in zip(prepass.draws, slots)]
        return GBufferPass(
            "g-buffer: depth + ambient + surface",
            draws,
            gbuffer=GBUFFER,
            slots=slots,
            layout=layout,
            codes=tuple(self.surface_code(d.instance) if slot else 0 for d, slot in zip(prepass.draws, slots)),
        )

    def surface_code(self, index: int) -> int:
        """A deferred draw's surface code in the compact layout (0 in the full one)."""
        if self.layout.name != "compact":
            return 0
        inst = self.scene.instances[index]
        return self.layout.surface_code(inst.material, self.slot(index), inst.receive_shadows)

    def gbuffer_variant(self, index: int, slot: int):
        inst = self.scene.instances[index]
        return gbuffer_variant(
            self.scene.materials[inst.material],
            self.scene.settings.features,
            self.scene.meshes[inst.mesh].uvs is not None,
            deferred=slot > 0,
            face_normal=self.face_normal,
            layout_defines=tuple(self.layout.defines.items()),
        )

    def lighting_passes(self, forward: LightingPass) -> list:
        """A forward lighting pass -> its deferred pass (and the forward draws left over)."""
        deferred_slots = sorted({self.slot(d.instance) for d in forward.draws} - {0})
        keys = {number: key for key, number in self.slots.items()}
        lights = tuple(self.scene.lights[i] for i in forward.light_indices)
        defines = self.receiver_defines.get(forward.light_indices[0], {}) if len(lights) == 1 else {}
        layout = tuple(self.layout.defines.items()) + ((("GBUFFER_ONE_SLOT", 1),) if self.one_slot else ())
        screens = tuple(
            (slot, deferred_light_variant(keys[slot], lights, defines, self.face_normal, layout))
            for slot in deferred_slots
        )
        out: list = []
        if screens:
            out.append(
                DeferredLightingPass(
                    forward.name.replace("lighting:", "deferred lighting:", 1),
                    [],
                    light_indices=forward.light_indices,
                    scissor=forward.scissor,
                    stencil_lit_only=forward.stencil_lit_only,
                    shadow_map=forward.shadow_map,
                    gbuffer=GBUFFER,
                    screens=screens,
                )
            )
        kept = [d for d in forward.draws if self.slot(d.instance) == 0]
        if kept:
            out.append(
                LightingPass(
                    forward.name,
                    kept,
                    light_indices=forward.light_indices,
                    scissor=forward.scissor,
                    stencil_lit_only=forward.stencil_lit_only,
                    shadow_map=forward.shadow_map,
                )
            )
        return out

    def defer(self, passes: list) -> list:
        out: list = []
        for p in passes:
            if isinstance(p, PrepassPass):
                out.append(self.gbuffer_pass(p))
            elif isinstance(p, LightingPass):
                out += self.lighting_passes(p)
            else:
                out.append(p)
        return out


def map_counts(scene: Scene, instances, besides=frozenset()) -> dict:
    """Instance -> how many material maps its lighting samples (texture fetches per pixel),
    not counting those in `besides`."""
    features = scene.settings.features
    counts = {}
    for i in instances:
        inst = scene.instances[i]
        maps = used_maps(scene.materials[inst.material], features, scene.meshes[inst.mesh].uvs is not None)
        counts[i] = len(set(maps) - besides)
    return counts


def sampled_pixels(rects, view: View, counts: dict, instances, rect=None) -> float:
    """Covered pixels times the maps sampled there (`counts`: map_counts), of `instances`
    clipped to `rect`."""
    by_count: dict = {}
    for i in instances:
        by_count.setdefault(counts[i], []).append(i)
    return sum(n * covered_pixels(rects, view, group, rect) for n, group in by_count.items() if n)


def forward_cost(scene: Scene, view: View, passes: list, rects) -> float:
    """The forward lighting passes' estimated cost: each re-draws its instances."""
    total = 0.0
    counts = map_counts(scene, {d.instance for p in passes if isinstance(p, LightingPass) for d in p.draws})
    for p in passes:
        if isinstance(p, LightingPass):
            instances = [d.instance for d in p.draws]
            triangles = sum(scene.meshes[scene.instances[i].mesh].triangle_count for i in instances)
            per_pixel = FORWARD_PIXEL + FORWARD_LIGHT * (len(p.light_indices) - 1)
            pixels = covered_pixels(rects, view, instances, p.scissor)
            maps = FORWARD_MAP * sampled_pixels(rects, view, counts, instances, p.scissor)
            total += COST_PASS + COST_TRIANGLE * triangles + per_pixel * pixels + maps
    return total


def deferred_cost(scene: Scene, view: View, passes: list, rects) -> float:
    """The same frame deferred: the G-buffer's writes (and the maps the prepass does not
    sample), then a screen pass per light pass and slot."""
    prepass = [d.instance for p in passes if isinstance(p, PrepassPass) for d in p.draws]
    counts = map_counts(scene, prepass, besides=PREPASS_MAPS)
    total = GBUFFER_WRITE * covered_pixels(rects, view, prepass)
    total += FORWARD_MAP * sampled_pixels(rects, view, counts, prepass)
    slots = {slot_key(scene, i) for i in prepass if deferrable(scene, i)}
    full = view.size[0] * view.size[1]
    for p in passes:
        if isinstance(p, LightingPass):
            area = full if p.scissor is None else p.scissor[2] * p.scissor[3]
            per_pixel = DEFERRED_PIXEL + DEFERRED_LIGHT * (len(p.light_indices) - 1)
            total += COST_PASS + per_pixel * len(slots) * area
    return total


def masked_saving(scene: Scene, view: View, passes: list) -> float:
    """What the masked path saves on the deferred one: the light passes it replaces, less
    their mask passes and the one pass that lights them all."""
    chosen = [passes[k] for k in shadow_masks.select(scene, passes, LightingPass)]
    prepass = [d.instance for p in passes if isinstance(p, PrepassPass) for d in p.draws]
    slots = len({slot_key(scene, i) for i in prepass if deferrable(scene, i)})
    saved = masks = 0.0
    for p in chosen:
        area = rect_area(p.scissor, view.size)
        saved += COST_PASS + (DEFERRED_PIXEL + DEFERRED_LIGHT * (len(p.light_indices) - 1)) * slots * area
        masks += (COST_PASS + MASK_PIXEL * area) if p.stencil_lit_only else 0.0
    lights = sum(len(p.light_indices) for p in chosen)
    area = rect_area(union_rect([p.scissor for p in chosen]), view.size)
    return saved - masks - (COST_PASS + (MASKED_PIXEL + MASKED_LIGHT * lights) * slots * area)


def shading_choice(scene: Scene, view: View, passes: list, mode: str) -> str:
    """The frame's shading path, given RenderOptions.shading `mode` and the forward plan's
    `passes`: "forward", "single" (one forward pass, no prepass), "deferred" or "masked"
    (deferred, the stencil lights' passes as masks and one pass, shadow_masks.py). A path
    the frame cannot take (single with stencil volumes, deferred with MSAA) falls back to
    forward, masked with nothing to mask to deferred."""
    single = single_pass.eligible(scene, passes)
    if mode == "single" or (mode == "auto" and single):
        return "single" if single else "forward"
    if mode == "forward" or scene.settings.samples > 1:
        return "forward"  # the G-buffer is single-sample
    maskable = bool(shadow_masks.select(scene, passes, LightingPass))
    if mode in ("deferred", "masked"):
        return "masked" if mode == "masked" and maskable else "deferred"
    rects = instance_rects(scene, view)
    deferred, forward = deferred_cost(scene, view, passes, rects), forward_cost(scene, view, passes, rects)
    if deferred >= forward:
        return "forward"
    return "masked" if maskable and masked_saving(scene, view, passes) > 0 else "deferred"
