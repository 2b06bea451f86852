"""Pass 1: depth + ambient (paper section 5).

Every visible object writes depth (LESS) and `ambient * diffuse + emissive`
into the HDR target, so that every later pass shades each pixel at most once
per light, whatever the overdraw.
"""
from __future__ import annotations

import moderngl


def set_state(ctx, fbo, raw):
    ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
    ctx.disable(moderngl.BLEND)
    ctx.depth_func = "<"
    ctx.cull_face = "back"
    ctx.front_face = "ccw"
    raw.write_masks(fbo, color=True, depth=True)
    raw.stencil_off()


def run(frame, render_pass):
    set_state(frame.ctx, frame.fbo, frame.raw)
    ambient = frame.scene.settings.ambient
    for draw in render_pass.draws:
        program = frame.program(draw.variant)
        frame.set_uniform(program, "u_ambient", ambient)
        frame.draw(draw, program)
