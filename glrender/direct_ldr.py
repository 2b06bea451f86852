"""A one-pass frame straight into the 8-bit sRGB target: no HDR target, no resolve pass.

The resolve pass reads the RGBA32F HDR target, applies exposure and the tone map
and writes sRGB8 (GL encodes). When the frame's colour is written by one pass that
does not blend (the `single` shading path: ambient and the lights in one draw per
instance, depth LESS), that pass can do the resolve's maths itself (lighting.frag's
LDR_OUTPUT, the same `tone_map` as resolve.frag) and write the sRGB8 target with the
depth-stencil buffer attached: the HDR float store and the full-screen resolve pass
are gone. The HDR value is exact in float32 either way, so the 8-bit image is the
same; the background is the clear colour, tone mapped and encoded once by a 1x1 draw
(`clear_color`) and cleared as the bytes it gave.

The pass draws with the usual projection, so the image is stored bottom row first
and is flipped once when read (0.05 ms at 640x480), instead of resolve.frag's
top-first writes. A frame whose HDR image is read (`read=("hdr", ...)`), a
multisampled target (the resolve averages samples in linear HDR) or a transparent
pass (blends over HDR) keeps the resolve pass; so does `RenderOptions.direct_ldr=False`.

A deferred frame whose last pass is the masked lighting pass (shadow_masks.py) folds
the resolve into it the same way (`MaskedLightingPass.resolves`). That pass reads the
HDR frame so far at its pixel and writes it back (unblended) with its lights added;
instead it tone maps the sum and writes the sRGB8 target. It must draw every pixel
with a surface: one screen per BRDF slot the G-buffer holds (depth test GREATER at
the far plane), unscissored. The background is the cleared bytes, as above. (The same
fold into the last blended per-light deferred pass, reading the frame so far instead
of blending, was 1.03-1.06x slower on the TreeScene: that pass could no longer share
llvmpipe's scene with the light passes before it.)
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .plan import Draw, GBufferPass, LightingPass, MaskedLightingPass
from .rawgl import GL_SRGB8_ALPHA8
from .render_state import RESOLVE
from .scene import Scene
from .variants import Variant, resolve_variant

FRAME_UNIT = 14  # texture unit of the HDR frame so far, for a pass that reads it (deferred.py has 6-10)
SHADOW_PASS_KINDS = ("shadow_map",)  # passes that write their own targets before the light's


def eligible(scene: Scene, passes: list, hdr_output: bool) -> bool:
    """One unblended lighting pass (ambient included) and nothing else but shadow maps."""
    if hdr_output or scene.settings.samples > 1:
        return False
    lighting = [p for p in passes if isinstance(p, LightingPass)]
    others = [p for p in passes if not isinstance(p, LightingPass)]
    return len(lighting) == 1 and lighting[0].with_ambient and all(p.kind in SHADOW_PASS_KINDS for p in others)


def ldr_variant(variant: Variant, tonemap: str, exposure: float = 1.0) -> Variant:
    defines = dict(variant.defines)
    defines["LDR_OUTPUT"] = 1
    if tonemap != "clamp":
        defines[f"TONEMAP_{tonemap.upper()}"] = 1
    elif exposure == 1.0:
        # The tone map is clamp(c, 0, 1) of c * 1: what GL's store into the fixed-point target
        # does itself (lighting.frag leaves both out).
        defines["LDR_STORE_CLAMPS"] = 1
    return Variant(variant.vertex, variant.fragment, tuple(sorted(defines.items())), variant.includes)


def rewrite(scene: Scene, passes: list) -> list:
    """The passes with the lighting pass writing the sRGB8 target itself."""
    tonemap, exposure = scene.settings.tonemap, scene.settings.exposure
    out = []
    for p in passes:
        if isinstance(p, LightingPass):
            draws = [Draw(d.instance, ldr_variant(d.variant, tonemap, exposure), d.lights) for d in p.draws]
            p = dataclasses.replace(p, draws=draws, with_ambient=True, to_ldr=True)
        out.append(p)
    return out


def writes_ldr(plan) -> bool:
    return any(getattr(p, "to_ldr", False) for p in plan.passes)


def fold_resolve(scene: Scene, passes: list, hdr_output: bool) -> list | None:
    """The passes with the last one, a masked lighting pass, writing the sRGB8 target
    itself (no resolve pass), or None where it cannot: the HDR image is read, the target
    is multisampled, or that pass leaves some pixel with a surface undrawn (a slot it has
    no screen for: slot 0 is lit by forward passes)."""
    if hdr_output or scene.settings.samples > 1 or not passes or not isinstance(passes[-1], MaskedLightingPass):
        return None
    last = passes[-1]
    drawn = {slot for p in passes if isinstance(p, GBufferPass) for slot in p.slots}
    if not drawn <= {slot for slot, _ in last.screens}:
        return None
    tonemap, exposure = scene.settings.tonemap, scene.settings.exposure
    screens = tuple((slot, ldr_variant(variant, tonemap, exposure)) for slot, variant in last.screens)
    # its scissor only bounds its lights' rectangles (u_light_rect): unscissored, it writes every pixel
    return [*passes[:-1], dataclasses.replace(last, screens=screens, scissor=None, resolves=True)]


def begin_resolving_pass(frame, state):
    """Bind the sRGB8 target, with the scene's depth-stencil, for the frame's last pass in
    `state` (GL encodes), its background cleared as the bytes the resolve would store. The
    HDR target is only read (`bind_frame_so_far`): no feedback loop, no texture barrier."""
    background = clear_color(frame.renderer)  # (the first time: a draw of its own)
    frame.state.apply(state)  # GL_FRAMEBUFFER_SRGB off: the clear stores the bytes given
    frame.state.use(frame.targets.ldr_scene)
    frame.state.clear(color=background)
    frame.state.apply(state.with_(srgb_write=True))


def bind_frame_so_far(frame, program):
    frame.targets.hdr.use(FRAME_UNIT)
    frame.set_uniform(program, "u_frame_so_far", FRAME_UNIT)
    frame.set_uniform(program, "u_exposure", frame.scene.settings.exposure)


def stored_bottom_first(plan) -> bool:
    """The sRGB8 image is the one a pass of the frame wrote itself (bottom row first)."""
    return writes_ldr(plan) or any(getattr(p, "resolves", False) for p in plan.passes)


def clear_color(renderer) -> tuple:
    """The background as the 8-bit value the resolve pass would store, as a clear colour for
    the sRGB8 target with GL_FRAMEBUFFER_SRGB off (stored as given). Computed once per
    background, exposure and tone map by drawing it into a 1x1 sRGB8 target: llvmpipe's
    full-target clear encodes sRGB differently from its fragment writes (0.03 -> 48, not 49),
    so neither GL's encoded clear nor a CPU formula gives the resolve's bytes."""
    settings = renderer.scene.settings
    key = (tuple(settings.background), settings.exposure, settings.tonemap)
    cached = renderer.ldr_clear_colors.get(key)
    if cached is None:
        rgb = _draw_background(renderer, settings)
        cached = renderer.ldr_clear_colors[key] = (*(int(v) / 255.0 for v in rgb), 1.0)
    return cached


def _draw_background(renderer, settings) -> np.ndarray:
    ctx, state = renderer.ctx, renderer.state
    texture = ctx.texture((1, 1), 4, dtype="f1", internal_format=GL_SRGB8_ALPHA8)
    fbo = ctx.framebuffer(color_attachments=[texture])
    try:
        variant = resolve_variant(settings.tonemap)
        program = renderer.shaders.program("fullscreen.vert", "ldr_background.frag", dict(variant.defines))
        state.use(fbo)
        state.apply(RESOLVE)
        renderer.set_uniform(program, "u_background", tuple(settings.background))
        renderer.set_uniform(program, "u_exposure", settings.exposure)
        renderer.fullscreen_vao(program).render(vertices=3)
        return np.frombuffer(fbo.read(components=3, alignment=1), dtype=np.uint8)
    finally:
        fbo.release()
        texture.release()
