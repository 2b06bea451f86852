"""The runner of a TerminatorBandPass (terminator_volumes.py has the maths).

Per band caster: the band faces' prisms leave the stencil's count, but only their
first `depth` along the light (the slab between the band faces B and their copy
B' moved away from the light by `depth`, drawn as the sweep of B minus the sweep
of B'): a band pixel's own and its neighbours' prisms hold it for less than that
(the light ray runs under the facets for at most about one edge), while the mesh's
far parts shadow it from farther. Then the band is lit where the count is 0 and
marked, the slab goes back, and the marked pixels are cleared to 0.
"""

from __future__ import annotations

import numpy as np

from . import terminator_volumes
from .lighting import light_uniforms
from .plan import TerminatorBandPass
from .render_state import BAND_LIGHTING, BAND_UNMARK, band_volumes
from .shadow_volumes import (
    MASK_VARIANT,
    StencilVolumes,
    VolumeBuffers,
    camera_relative_light,
    facing,
    volume_variant,
)


class TerminatorBand:
    def __init__(self, renderer):
        self.renderer = renderer
        self.volumes = StencilVolumes(renderer)  # the band casters' shadow geometry
        self.moved: dict = {}  # (instance, light name) -> (key, VolumeBuffers of B' moved away)

    def run(self, frame, render_pass: TerminatorBandPass):
        light = frame.scene.lights[render_pass.light]
        scissor = frame.scissor(render_pass.scissor)
        uniforms = light_uniforms([light], frame.view.eye)
        method = render_pass.method
        for draw in render_pass.draws:
            frame.stats["triangles"] += self.slab(frame, draw.instance, light, method, scissor, undo=False)
            frame.state.apply(BAND_LIGHTING.with_(scissor=scissor))
            program = frame.program(draw.variant)
            for name, value in uniforms.items():
                frame.set_uniform(program, name, value)
            frame.set_uniform(program, "u_ambient", frame.scene.settings.ambient)
            frame.draw(draw, program)
            frame.stats["triangles"] += self.slab(frame, draw.instance, light, method, scissor, undo=True)
        frame.state.apply(BAND_UNMARK.with_(scissor=scissor))
        program = frame.program(MASK_VARIANT)
        for draw in render_pass.draws:
            program["u_render_from_object"].write(frame.model_uniforms(draw.instance)[0])
            frame.draw_mesh(draw.instance, program)

    def slab(self, frame, index, light, method, scissor, undo) -> int:
        """The count of B's slab out (`undo`: back in); returns the triangles sent."""
        inst = frame.scene.instances[index]
        mesh = frame.scene.meshes[inst.mesh]
        volume = self.volumes.volume(inst.mesh, "exact")
        if volume is None:
            return 0
        geometry = volume.geometry
        program = frame.program(volume_variant("cpu"))
        program["u_render_from_object"].write(frame.model_uniforms(index)[0])
        frame.set_uniform(program, "u_light_render", camera_relative_light(light, frame.view.eye))
        light_object, eps = self.volumes.light_in_object(light, inst, mesh)
        sign = 1.0 if np.linalg.det(inst.world[:3, :3]) > 0 else -1.0  # vertex normals ignore mirroring
        positions = np.asarray(mesh.positions, dtype=np.float64)

        def make():
            lit = facing(geometry, light_object, eps)
            height = terminator_volumes.mesh_terminator_height(mesh)
            normals = np.asarray(mesh.normals, dtype=np.float64)
            band = terminator_volumes.band_faces(geometry, normals, positions, sign * light_object, lit, height, eps)
            return terminator_volumes.sweep_triangles(geometry, lit, band, method == "zfail")

        key = (light_object.tobytes(), eps)
        moved = self.moved_volume(frame, index, light, geometry, positions, sign * light_object, key)
        slot = ("terminator band", index, light.name, method)
        sent = 0
        for buffers, sign_undo in ((volume, undo), (moved, not undo)):
            states = tuple(
                band_volumes(method, clamp, sign_undo).with_(scissor=scissor) for clamp in (False, method == "zfail")
            )
            frame.stats["draw_calls"] += 1 + (method == "zfail")
            sent += buffers.draw_cached(frame, program, slot, key, make, states)
        return sent

    def moved_volume(self, frame, index, light, geometry, positions, light_object, key) -> VolumeBuffers:
        """The caster's shadow geometry with every vertex moved `band_depth` away from the light."""
        slot = (index, light.name)
        entry = self.moved.get(slot)
        if entry is None or entry[0] != key:
            if entry is not None:
                entry[1].release()
            mesh = frame.scene.meshes[frame.scene.instances[index].mesh]
            moved = terminator_volumes.moved_away(positions, light_object, terminator_volumes.band_depth(mesh))
            entry = self.moved[slot] = (key, VolumeBuffers(self.renderer.ctx, geometry, moved))
        return entry[1]

    def release(self):
        self.volumes.release()
        for _, buffers in self.moved.values():
            buffers.release()
        self.moved.clear()
