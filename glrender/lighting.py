"""Per-light additive lighting (paper section 5).

The same geometry as the prepass with depth test EQUAL and no depth writes,
blended ONE, ONE: each visible pixel is lit at most once per light. Where a
shadow-volume pass ran before, only pixels with stencil == 0 are lit; where a
shadow map was drawn, the pass reads it as the resource its record names.
"""

from __future__ import annotations

import math

import numpy as np

from .plan import LightingPass
from .render_state import LIGHTING, LIGHTING_LIT_ONLY, PREPASS, PREPASS_SRGB
from .specialize import ambient_term
from .transforms import spot_cone_edge

NO_CONE = (-2.0, -1.0)  # smoothstep(-2, -1, x) == 1 for every x in [-1, 1]


def light_uniforms(lights, eye) -> dict:
    """Uniform arrays for `lights` in render space (lights.glsl)."""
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
            cone.append(spot_cone_edge(light.inner_angle, light.outer_angle))
            axis.append(light.direction)
        else:
            cone.append(NO_CONE)
            axis.append((0.0, 0.0, -1.0))
    return {
        "u_light_color": color,
        "u_light_position_render": position,
        "u_light_falloff": falloff,
        "u_light_axis": axis,
        "u_light_cone": cone,
    }


class LightUniforms:
    """`light_uniforms` of one set of lights as float32 bytes, made once per pass and cut per
    program to the length it keeps: where lights.glsl's per-light masks fold (specialize.py),
    no code reads the cone of the lights after the last spot, and the compiler drops that
    tail of the array. (The bytes are those `set_uniform` would make of the lists.)"""

    def __init__(self, lights, eye):
        self.count = len(lights)
        self.arrays = {
            name: np.asarray(value, dtype=np.float32).reshape(self.count, -1)
            for name, value in light_uniforms(lights, eye).items()
        }
        self._bytes: dict = {}  # (name, length) -> bytes

    def set(self, frame, program) -> None:
        for name, array in self.arrays.items():
            uniform = program.get(name, None)
            if uniform is None:
                continue
            length = min(uniform.array_length, self.count)
            data = self._bytes.get((name, length))
            if data is None:
                data = self._bytes[(name, length)] = array[:length].tobytes()
            frame.set_uniform(program, name, data)


class Lighting:
    def __init__(self, renderer):
        pass

    def run(self, frame, render_pass: LightingPass):
        state = LIGHTING_LIT_ONLY if render_pass.stencil_lit_only else LIGHTING
        if render_pass.with_ambient:
            state = PREPASS  # the only pass: it writes depth, and its colour is the whole pixel
        if render_pass.to_ldr:
            state = PREPASS_SRGB  # ... tone mapped into the sRGB8 target (direct_ldr.py)
        frame.state.apply(state.with_(scissor=frame.scissor(render_pass.scissor)))
        ambient = frame.scene.settings.ambient
        inputs = [frame.resources[ref] for ref in render_pass.inputs]
        by_lights: dict = {}  # a batched pass: each draw evaluates the lights that reach it
        terms: dict = {}  # material -> its ambient term (specialize.AMBIENT_TERM)
        for draw in render_pass.draws:
            indices = draw.lights or render_pass.light_indices
            uniforms = by_lights.get(indices)
            if uniforms is None:
                uniforms = by_lights[indices] = LightUniforms([frame.scene.lights[i] for i in indices], frame.view.eye)
            program = frame.program(draw.variant)
            uniforms.set(frame, program)
            frame.set_uniform(program, "u_ambient", ambient)
            frame.set_uniform(program, "u_exposure", frame.scene.settings.exposure)
            if render_pass.with_ambient:
                material = frame.scene.instances[draw.instance].material
                if material not in terms:
                    terms[material] = ambient_term(ambient, frame.scene.materials[material])
                frame.set_uniform(program, "u_ambient_term", terms[material])
            for resource in inputs:
                resource.bind(frame, program)
            frame.draw(draw, program)

    def release(self):
        pass
