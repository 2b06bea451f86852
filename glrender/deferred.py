"""Deferred shading, as a plan choice beside the paper's forward passes.

The G-buffer pass replaces the prepass: every visible draw writes depth and
ambient + emissive into the HDR target as the prepass does, and, into float
targets laid out as gbuffer_layout.py chooses, what a light needs of the
surface (render-space position, shading normal, albedo, the material's
specular and scalars, BRDF slot, receive flag; and the geometric normal when
a shadow map is looked up). Each light (or batch of unshadowed lights) is then
one full-screen triangle per BRDF slot, with the light's scissor and stencil
test, so the scene's triangles are transformed once, not once per light. The
light passes compute what lighting.frag computes from the same 32-bit numbers.

Draws the G-buffer cannot describe (Gouraud shading: lit per vertex) get slot
0 and keep forward lighting passes; multisampled targets keep forward shading.
"""

from __future__ import annotations

from dataclasses import dataclass

from .gbuffer_layout import brdf_param, surface_table
from .lighting import light_uniforms
from .plan import DeferredLightingPass, GBufferPass
from .render_state import DEFERRED_LIGHT, DEFERRED_LIGHT_LIT_ONLY, PREPASS

GBUFFER_UNITS = {"position": 6, "normal": 7, "albedo": 8, "specular": 9, "face": 10}


@dataclass
class GBuffer:
    """The frame resource a deferred light pass reads: the G-buffer's textures by name
    and, in the compact layout, its surface table (uniform rows)."""

    textures: dict
    table: list

    def bind(self, frame, program):
        names = frame.renderer.shaders.names(program)
        for name, texture in self.textures.items():
            uniform = f"u_gbuffer_{name}"
            if uniform in names:
                texture.use(GBUFFER_UNITS[name])
                frame.set_uniform(program, uniform, GBUFFER_UNITS[name])
        if self.table:
            frame.set_uniform(program, "u_gbuffer_surfaces", self.table)


class GBufferRunner:
    def __init__(self, renderer):
        self.renderer = renderer

    def run(self, frame, render_pass: GBufferPass):
        layout = render_pass.layout
        targets = frame.targets.gbuffer(layout.layers)
        frame.state.apply(PREPASS)
        frame.state.use(targets.fbo)
        ambient = frame.scene.settings.ambient
        codes = render_pass.codes or (0,) * len(render_pass.draws)
        for draw, slot, code in zip(render_pass.draws, render_pass.slots, codes):
            program = frame.program(draw.variant)
            inst = frame.scene.instances[draw.instance]
            material = frame.scene.materials[inst.material]
            frame.set_uniform(program, "u_ambient", ambient)
            frame.set_uniform(program, "u_gbuffer_slot", float(slot))
            frame.set_uniform(program, "u_gbuffer_code", float(code))
            frame.set_uniform(program, "u_brdf_param", float(brdf_param(material)))
            frame.set_uniform(program, "u_receive_shadows", 1.0 if inst.receive_shadows else 0.0)
            frame.draw(draw, program)
        table = surface_table(layout, frame.scene.materials) if layout.table_size else []
        frame.resources[render_pass.gbuffer] = GBuffer(dict(targets.textures), table)

    def release(self):
        pass


class DeferredLighting:
    def __init__(self, renderer):
        pass

    def run(self, frame, render_pass: DeferredLightingPass):
        state = DEFERRED_LIGHT_LIT_ONLY if render_pass.stencil_lit_only else DEFERRED_LIGHT
        frame.state.apply(state.with_(scissor=frame.scissor(render_pass.scissor)))
        inputs = [frame.resources[ref] for ref in render_pass.inputs]
        uniforms = light_uniforms([frame.scene.lights[i] for i in render_pass.light_indices], frame.view.eye)
        for slot, variant in render_pass.screens:
            program = frame.program(variant)
            frame.set_uniform(program, "u_gbuffer_slot", float(slot))
            for name, value in uniforms.items():
                frame.set_uniform(program, name, value)
            for resource in inputs:
                resource.bind(frame, program)
            frame.fullscreen(program)

    def release(self):
        pass
