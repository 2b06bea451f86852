"""Final pass: linear HDR -> 8-bit sRGB (clamp, or Reinhard / ACES tone mapping).

The shader writes linear [0, 1] values into an sRGB8 target with
GL_FRAMEBUFFER_SRGB on, so the driver applies the sRGB transfer function, and
writes the rows top first, so the image is read back as it is stored in PNG.
"""

from __future__ import annotations

from .plan import ResolvePass
from .render_state import RESOLVE


class Resolve:
    def __init__(self, renderer):
        pass

    def run(self, frame, render_pass: ResolvePass):
        targets = frame.targets
        if targets.samples > 1:
            frame.state.blit(targets.scene.glo, targets.resolved.glo, targets.size, depth=True)
        frame.state.use(targets.ldr)
        frame.state.apply(RESOLVE)
        program = frame.program(render_pass.variant)
        targets.hdr.use(location=0)
        frame.set_uniform(program, "u_hdr", 0)
        frame.set_uniform(program, "u_exposure", frame.scene.settings.exposure)
        frame.set_uniform(program, "u_last_row", targets.size[1] - 1)
        frame.fullscreen(program)

    def release(self):
        pass
