"""Per-light additive lighting (paper section 5).

The same geometry as the prepass with depth test EQUAL and no depth writes,
blended ONE, ONE: each visible pixel is lit at most once per light. Where a
shadow-volume pass ran before, only pixels with stencil == 0 are lit.
"""
from __future__ import annotations

import math

import moderngl
import numpy as np

from . import rawgl

NO_CONE = (-2.0, -1.0)  # smoothstep(-2, -1, x) == 1 for every x in [-1, 1]


def light_uniforms(lights, eye) -> dict:
    """Uniform arrays for `lights` in camera-relative world space (lights.glsl)."""
    color, position, falloff, axis, cone = [], [], [], [], []
    for light in lights:
        color.append(np.asarray(light.color) * light.intensity)
        if light.type == "directional":
            position.append([*(-light.direction), 0.0])
            falloff.append([1.0, 0.0, 0.0, 0.0])
        else:
            position.append([*(light.position - eye), 1.0])
            inv_radius = 0.0 if math.isinf(light.radius) else 1.0 / light.radius
            falloff.append([*light.attenuation, inv_radius])
        if light.type == "spot":
            cos_outer = math.cos(math.radians(light.outer_angle))
            cos_inner = math.cos(math.radians(light.inner_angle))
            # smoothstep needs edge0 < edge1: a hard-edged cone gets a 1e-5 ramp.
            cone.append((min(cos_outer, cos_inner - 1e-5), cos_inner))
            axis.append(light.direction)
        else:
            cone.append(NO_CONE)
            axis.append((0.0, 0.0, -1.0))
    return {"u_light_color": color, "u_light_position": position, "u_light_falloff": falloff,
            "u_light_axis": axis, "u_light_cone": cone}


def set_state(ctx, fbo, raw, stencil_equal_zero: bool):
    ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
    ctx.depth_func = "=="
    ctx.blend_func = moderngl.ONE, moderngl.ONE
    ctx.blend_equation = moderngl.FUNC_ADD
    ctx.cull_face = "back"
    ctx.front_face = "ccw"
    raw.write_masks(fbo, color=True, depth=False)
    if stencil_equal_zero:
        raw.stencil_test(rawgl.GL_EQUAL, 0)
    else:
        raw.stencil_off()


def restore_state(ctx, fbo, raw):
    ctx.disable(moderngl.BLEND)
    raw.write_masks(fbo, color=True, depth=True)
    raw.stencil_off()


def run(frame, render_pass):
    set_state(frame.ctx, frame.fbo, frame.raw, render_pass.options.get("stencil") == "equal0")
    frame.apply_scissor(render_pass.options.get("scissor"))
    by_lights = {}   # a batched pass (frame_plan): each draw evaluates the lights that reach it
    for draw in render_pass.draws:
        indices = tuple(getattr(draw, "lights", ()) or render_pass.lights)
        uniforms = by_lights.get(indices)
        if uniforms is None:
            uniforms = by_lights[indices] = light_uniforms([frame.scene.lights[i] for i in indices], frame.eye)
        program = frame.program(draw.variant)
        for name, value in uniforms.items():
            frame.set_uniform(program, name, value)
        frame.bind_pass_resources(program, render_pass)
        frame.draw(draw, program)
    frame.apply_scissor(None)
    restore_state(frame.ctx, frame.fbo, frame.raw)
