"""Stencil shadows resolved into light masks, then one deferred pass for the lights.

Under deferred shading each stencil-shadowed light costs a full-screen light pass
that re-reads the G-buffer. `RenderOptions.shading = "masked"` (or "auto", where
the plan's cost estimate says so, deferred_plan.py) replaces those passes:

- after light k's stencil volumes, a `LightMaskPass` draws one full-screen
  triangle with the test its light pass had (stencil == 0, a surface, its
  scissor) and adds bit k into an 8-bit mask target (R8 for up to 8 lights, RG8,
  RGBA8 for up to 32; blended ONE + ONE on 8-bit integers, so the bits add exactly,
  and an R8 blend costs less than an RGBA8 one: 2% of the TreeScene frame); the first
  mask pass of the frame clears it, the next volume pass clears the stencil (or, by
  default, RenderOptions.mask_resets_stencil: the mask cleared to ones, the bit taken out
  where the stencil is not 0, which the mask pass zeroes, and no clear: `skip_known_clears`);
- one `MaskedLightingPass` then evaluates every masked light, and the unshadowed
  lights' deferred passes with them, per BRDF slot: it reads the frame so far at
  its own pixel (after a texture barrier) and adds the lights' terms group by
  group in the order of the passes it replaces, a masked light only where its bit
  is set, each light only inside its pass's scissor and on the slots its pass
  drew: the sums, as 32-bit adds, are those the blending of the replaced passes
  made, so the image is theirs bit for bit. Passes it cannot take (shadow maps,
  lights of the other positional kind) stay as they were; where one of those lies
  between two lights it takes, that light's term is added in another order (a
  float rounding difference, tests/test_shadow_masks.py).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from . import direct_ldr
from .lighting import light_uniforms
from .plan import DeferredLightingPass, LightMaskPass, MaskedLightingPass, ResourceRef, StencilVolumesPass
from .render_state import LIGHT_MASK, LIGHT_MASK_SUBTRACT, LIGHT_MASK_ZEROING, MASKED_LIGHTS
from .transforms import union_rect
from .variants import Variant, light_defines

MASKS = ResourceRef("light masks")
MAX_MASKED = 32  # bits of an RGBA8 mask target
MAX_LIGHTS = 32  # lights one masked pass evaluates (its uniform arrays)
MASK_INCLUDE = "include/light_masks.glsl"
MASK_VARIANT = Variant("fullscreen.vert", "light_mask.frag", (("AT_FAR_PLANE", 1),))
MASK_UNIT = 11  # texture unit (deferred.py has 6-10, shadow maps 12-13, direct_ldr.FRAME_UNIT 14)
NOT_MASKED, NOT_ON_SLOT = -1.0, -2.0  # u_light_mask_bit of a light that has no bit, or skips the slot
EVERYWHERE = (-1e9, -1e9, 1e9, 1e9)

# -- planning (no GL) ----------------------------------------------------------------


def _positional(scene, render_pass) -> bool:
    return bool(light_defines([scene.lights[i] for i in render_pass.light_indices])["HAS_POSITIONAL"])


def select(scene, passes: list, kind: Any = DeferredLightingPass) -> list:
    """Indices into `passes` of the light passes of type `kind` one masked pass replaces:
    those without a shadow map, of one positional kind (a directional light's L is not
    renormalised in a directional-only variant: the stencil-tested passes' kind, or with
    none the kind of most passes), at most MAX_MASKED stencil-tested ones and MAX_LIGHTS
    lights; [] unless there are two of them. With no stencil-tested pass the masked pass
    is the unshadowed lights' passes in one, the G-buffer read once, no mask: the first run
    of them that no other light pass interrupts (the same sums in the same order)."""
    candidates = [
        k
        for k, p in enumerate(passes)
        if type(p) is kind and p.shadow_map is None and not getattr(p, "with_ambient", False)
    ]
    votes = [_positional(scene, passes[k]) for k in candidates if passes[k].stencil_lit_only]
    votes = votes or [_positional(scene, passes[k]) for k in candidates]
    if not votes:
        return []
    positional = votes.count(True) >= votes.count(False)
    chosen: list = []
    masked = lights = 0
    for k in candidates:
        p = passes[k]
        if _positional(scene, p) != positional or lights + len(p.light_indices) > MAX_LIGHTS:
            continue
        if p.stencil_lit_only:
            if masked == MAX_MASKED:
                continue
            masked += 1
        lights += len(p.light_indices)
        chosen.append(k)
    if not masked:
        chosen = _first_run(chosen, [k for k, p in enumerate(passes) if type(p) is kind])
    return chosen if len(chosen) >= 2 else []


def _first_run(chosen: list, light_passes: list) -> list:
    """The first run of `chosen` that is consecutive in `light_passes` and at least 2 long."""
    run: list = []
    for k in light_passes:
        if k in chosen:
            run.append(k)
        elif len(run) >= 2:
            break
        else:
            run = []
    return run


def mask_lights(scene, passes: list, options=None) -> list:
    """A deferred plan's passes with its chosen light passes (`select`) replaced by mask
    passes and one masked lighting pass, placed where the last of them was. With
    `options.mask_resets_stencil`, where every mask pass directly follows its light's
    volumes: mask passes cleared to ones that zero the stencil behind them
    (`skip_known_clears`); with `options.volumes_without_color`, those volume passes draw
    into the depth-stencil buffer alone (the mask pass after them binds another
    framebuffer anyway)."""
    chosen = select(scene, passes)
    if not chosen:
        return passes
    follows = all(volumes_before(passes, k) is not None for k in chosen if passes[k].stencil_lit_only)
    reset = follows and options is not None and options.mask_resets_stencil
    if options is not None and options.volumes_without_color:
        passes = list(passes)
        for k in chosen:
            volumes = volumes_before(passes, k) if passes[k].stencil_lit_only else None
            if volumes is not None:
                passes[k - 1] = replace(volumes, without_color=True)
    masked = sum(1 for k in chosen if passes[k].stencil_lit_only)
    channels = 1 if masked <= 8 else 2 if masked <= 16 else 4
    groups: list = []
    out: list = []
    for k, p in enumerate(passes):
        if k not in chosen:
            out.append(p)
            continue
        bit = -1
        if p.stencil_lit_only:
            bit = sum(1 for g in groups if g[1] >= 0)
            (light,) = p.light_indices
            name = f"light mask: {scene.lights[light].name}"
            scissor = drawn_rect(volumes_before(passes, k)) if reset else p.scissor
            out.append(
                LightMaskPass(
                    name,
                    light=light,
                    bit=bit,
                    scissor=scissor,
                    clear=bit == 0,
                    mask=MASKS,
                    channels=channels,
                    reset=reset,
                )
            )
        groups.append((tuple(p.light_indices), bit, p.scissor, tuple(slot for slot, _ in p.screens)))
        if k == chosen[-1]:
            out.append(masked_pass(scene, [passes[j] for j in chosen], groups))
    return skip_known_clears(out) if reset else out


def masked_pass(scene, replaced: list, groups: list) -> MaskedLightingPass:
    masked = any(group[1] >= 0 for group in groups)
    lights = tuple(i for group in groups for i in group[0])
    variant_of: dict = {}  # slot -> its screen in a replaced pass (the BRDF and its defines)
    for p in replaced:
        for slot, variant in p.screens:
            variant_of.setdefault(slot, variant)
    light_list = [scene.lights[i] for i in lights]
    return MaskedLightingPass(
        "masked lighting: " + " + ".join(scene.lights[i].name for i in lights),
        [],
        light_indices=lights,
        scissor=union_rect([group[2] for group in groups]),
        gbuffer=replaced[0].gbuffer,
        screens=tuple((slot, masked_variant(variant_of[slot], light_list, masked)) for slot in sorted(variant_of)),
        groups=tuple(groups),
        mask=MASKS if masked else None,
    )


def masked_variant(screen: Variant, lights: list, masked: bool = True) -> Variant:
    """A replaced pass's screen for one slot, for all `lights`, with the mask lookup
    (without it where no light is `masked`)."""
    dropped = ("LIGHT_COUNT", "HAS_POSITIONAL", "HAS_SPOT", "GBUFFER_FACE_NORMAL")
    defines = {k: v for k, v in screen.defines if k not in dropped}
    defines.update((k, 1 if v is True else v) for k, v in light_defines(lights).items() if v)
    defines["LIGHT_MASKS"] = 1
    if not masked:
        defines["NO_LIGHT_MASK"] = 1
    return Variant(screen.vertex, screen.fragment, tuple(sorted(defines.items())), screen.includes + (MASK_INCLUDE,))


def mask_value(bit: int) -> tuple:
    """What the mask pass of `bit` adds: 2^(bit % 8) / 255 in channel bit // 8."""
    value = [0.0, 0.0, 0.0, 0.0]
    value[bit // 8] = float(1 << (bit % 8)) / 255.0
    return tuple(value)


def light_layout(groups: tuple, slot: int, scissor) -> tuple:
    """Per light of a masked pass, for the screen of `slot`: its mask bit (or NOT_MASKED,
    NOT_ON_SLOT), its rectangle (x0, y0, x1, y1 in target pixels) and whether it ends its
    group. `scissor` maps a plan rectangle to the target's (FrameState.scissor)."""
    bits, rects, ends = [], [], []
    for lights, bit, rect, slots in groups:
        target = scissor(rect)
        box = EVERYWHERE if target is None else (target[0], target[1], target[0] + target[2], target[1] + target[3])
        for n, _ in enumerate(lights):
            bits.append(float(bit) if slot in slots and bit >= 0 else NOT_MASKED if slot in slots else NOT_ON_SLOT)
            rects.append(tuple(float(v) for v in box))
            ends.append(1.0 if n == len(lights) - 1 else 0.0)
    return bits, rects, ends


# Stencil reset (RenderOptions.mask_resets_stencil). A light's bit, cleared to 1, is taken
# out where the stencil is not 0 inside the rectangle its volumes were drawn in (`drawn_rect`;
# outside it they wrote nothing, so stencil 0 is there already): the same bit as "added
# where stencil == 0" wherever the masked pass reads it (a surface pixel in the light's
# rectangle). Where no later pass reads the light's stencil (a forward rest of its light
# pass, a terminator band), the pass also zeroes it there, so after it the stencil is 0
# everywhere if it was before the light's volumes: the next volume pass needs no clear.
KEEPS_STENCIL = ("prepass", "gbuffer", "shadow_map", "lighting", "deferred_lighting", "light_mask", "masked_lighting")
IGNORES_STENCIL = ("shadow_map", "light_mask", "masked_lighting", "transparent", "resolve")


def volumes_before(passes: list, k: int):
    """The stencil volumes of light pass k's light when they are the pass just before it."""
    before = passes[k - 1] if k > 0 else None
    lit = passes[k].light_indices
    return before if isinstance(before, StencilVolumesPass) and (before.light,) == tuple(lit) else None


def drawn_rect(volumes: StencilVolumesPass):
    """The smallest rectangle holding every caster rectangle the volume pass draws in."""
    rects = volumes.caster_scissors or (volumes.scissor,) * len(volumes.draws)
    drawn = [r for r in rects if r is None or r[2] * r[3] > 0]
    return union_rect(drawn) if drawn else (0, 0, 0, 0)


def stencil_unread_after(passes: list, k: int) -> bool:
    """No pass after pass k reads the stencil before the next volume pass clears or counts it."""
    for p in passes[k + 1 :]:
        if isinstance(p, StencilVolumesPass):
            return True
        unread = p.kind in IGNORES_STENCIL or (p.kind in ("lighting", "deferred_lighting") and not p.stencil_lit_only)
        if not unread:
            return False
    return True


def skip_known_clears(passes: list) -> list:
    """Mask passes that zero the stencil where nothing reads it after them, and the volume
    passes that then find it 0 everywhere (the frame starts with it cleared, Renderer.render)
    told not to clear it."""
    passes = [
        replace(p, zero_stencil=True) if isinstance(p, LightMaskPass) and stencil_unread_after(passes, k) else p
        for k, p in enumerate(passes)
    ]
    zero, out = True, []
    for k, p in enumerate(passes):
        if isinstance(p, StencilVolumesPass):
            after = passes[k + 1] if k + 1 < len(passes) else None
            zeroes = isinstance(after, LightMaskPass) and after.zero_stencil and after.light == p.light
            p, zero = (replace(p, clear_stencil=False) if zero else p), zero and zeroes
        elif p.kind not in KEEPS_STENCIL:
            zero = False
        out.append(p)
    return out


# -- GL ---------------------------------------------------------------------------


@dataclass
class LightMask:
    """The frame resource the masked lighting pass reads: the mask texture."""

    texture: object

    def bind(self, frame, program):
        if "u_light_mask" in frame.renderer.shaders.names(program):
            self.texture.use(MASK_UNIT)
            frame.set_uniform(program, "u_light_mask", MASK_UNIT)


class LightMasks:
    """Runs LightMaskPass; owns the mask targets (8-bit, 1, 2 or 4 channels: the fewer, the
    cheaper the blend; each with the scene's depth-stencil)."""

    def __init__(self, renderer):
        self.renderer = renderer
        self.targets: dict = {}  # channels -> (texture, framebuffer)

    def target(self, targets, channels: int) -> tuple:
        if channels not in self.targets:
            texture = self.renderer.ctx.texture(targets.size, channels, dtype="f1")
            texture.filter = (0x2600, 0x2600)  # GL_NEAREST: texel-fetched
            self.targets[channels] = (texture, targets.framebuffer_sharing_depth([texture]))
        return self.targets[channels]

    def run(self, frame, render_pass: LightMaskPass):
        texture, fbo = self.target(frame.targets, render_pass.channels)
        state = LIGHT_MASK_ZEROING if render_pass.zero_stencil else LIGHT_MASK_SUBTRACT
        state = state if render_pass.reset else LIGHT_MASK
        frame.state.apply(state.with_(scissor=frame.scissor(render_pass.scissor)))
        frame.state.use(fbo)
        if render_pass.clear:  # reset: every bit set, each light's taken out where it is shadowed
            frame.state.clear(color=(1.0,) * 4 if render_pass.reset else (0.0,) * 4)
        program = frame.program(MASK_VARIANT)
        frame.set_uniform(program, "u_mask_bit", mask_value(render_pass.bit))
        frame.fullscreen(program)
        frame.resources[render_pass.mask] = LightMask(texture)

    def release(self):
        for texture, fbo in self.targets.values():
            fbo.release()
            texture.release()
        self.targets.clear()


class MaskedLighting:
    """Runs MaskedLightingPass into the HDR target, which it also reads (direct_ldr.FRAME_UNIT),
    or, as the frame's last pass, into the sRGB8 target (`resolves`)."""

    def __init__(self, renderer):
        pass

    def run(self, frame, render_pass: MaskedLightingPass):
        if render_pass.resolves:
            direct_ldr.begin_resolving_pass(frame, MASKED_LIGHTS)
        else:
            frame.state.apply(MASKED_LIGHTS.with_(scissor=frame.scissor(render_pass.scissor)))
            # the passes before are what this one reads; on llvmpipe the barrier waits for their
            # rasterisation, so it is GL work for the meter (frame.submit), not Python time
            frame.submit(frame.state.texture_barrier)
        uniforms = light_uniforms([frame.scene.lights[i] for i in render_pass.light_indices], frame.view.eye)
        inputs = [frame.resources[ref] for ref in render_pass.inputs]
        for slot, variant in render_pass.screens:
            program = frame.program(variant)
            frame.set_uniform(program, "u_gbuffer_slot", float(slot))
            bits, rects, ends = light_layout(render_pass.groups, slot, frame.scissor)
            layout = {"u_light_mask_bit": bits, "u_light_rect": rects, "u_light_group_end": ends}
            for name, value in {**uniforms, **layout}.items():
                frame.set_uniform(program, name, value)
            for resource in inputs:
                resource.bind(frame, program)
            direct_ldr.bind_frame_so_far(frame, program)
            frame.fullscreen(program)

    def release(self):
        pass
