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
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .plan import Draw, LightingPass
from .rawgl import GL_SRGB8_ALPHA8
from .render_state import RESOLVE
from .scene import Scene
from .variants import Variant, resolve_variant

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
