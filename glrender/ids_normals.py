"""The extra pass of the `normal` and `segmentation` outputs, run only when one is asked for.

After a frame, every instance is drawn once more into a float RGBA target of
its own (depth LESS, the prepass's state): rgb the interpolated unit normal in
eye space (OpenGL camera axes), alpha the instance's index in
`scene.instances` (exact in float32 up to 2^24). Background: normal 0, index -1.
"""

from __future__ import annotations

import numpy as np

from .render_state import PREPASS
from .transforms import gl_matrix


def _mat3(matrix) -> bytes:
    return np.ascontiguousarray(np.asarray(matrix)[:3, :3].T, dtype=np.float32).tobytes()


class IdsNormalsPass:
    """A float target and the program; kept per renderer (see `render_ids_normals`)."""

    def __init__(self, renderer):
        ctx = renderer.ctx
        self.size = renderer.size
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.depth = ctx.depth_renderbuffer(self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self.color], depth_attachment=self.depth)
        self.program = renderer.shaders.program("ids_normals.vert", "ids_normals.frag")

    def run(self, renderer, view) -> tuple:
        """(normals (H, W, 3) float32, instance indices (H, W) int32), top row first."""
        state, program = renderer.state, self.program
        state.use(self.fbo)
        state.apply(PREPASS)
        state.clear(color=(0.0, 0.0, 0.0, -1.0), depth=1.0)
        renderer.set_uniform(program, "u_clip_from_render", gl_matrix(view.clip_from_render))
        renderer.set_uniform(program, "u_eye_from_render", _mat3(view.eye_from_world))
        for index, inst in enumerate(renderer.scene.instances):
            render_from_object = inst.world.copy()
            render_from_object[:3, 3] -= view.eye
            renderer.set_uniform(program, "u_render_from_object", gl_matrix(render_from_object))
            renderer.set_uniform(program, "u_normal_from_object", _mat3(inst.normal_matrix))
            renderer.set_uniform(program, "u_instance", float(index))
            renderer.gpu_meshes[inst.mesh].draw(program)
        data = np.frombuffer(self.fbo.read(components=4, dtype="f4"), dtype=np.float32)
        pixels = data.reshape(self.size[1], self.size[0], 4)[::-1]
        return np.ascontiguousarray(pixels[..., :3]), pixels[..., 3].astype(np.int32)

    def release(self):
        for item in (self.fbo, self.color, self.depth):
            item.release()
