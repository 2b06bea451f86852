"""Final pass: linear HDR -> 8-bit sRGB (clamp, or Reinhard / ACES tone mapping).

The shader writes linear [0, 1] values into an sRGB8 target with
GL_FRAMEBUFFER_SRGB on, so the driver applies the sRGB transfer function.
"""
from __future__ import annotations

import moderngl


def run(frame, render_pass):
    targets = frame.targets
    targets.resolve_msaa()
    ctx = frame.ctx
    targets.ldr.use()
    # The 8-bit target has no depth buffer, so moderngl's use() turned depth writes
    # off; the baseline every pass may assume is writes on.
    frame.raw.write_masks(targets.ldr, color=True, depth=True)
    ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE | moderngl.BLEND)
    frame.raw.stencil_off()
    program = frame.program(render_pass.options["variant"])
    targets.hdr.use(location=0)
    frame.set_uniform(program, "u_hdr", 0)
    frame.set_uniform(program, "u_exposure", frame.scene.settings.exposure)
    frame.raw.framebuffer_srgb(True)
    frame.fullscreen(program)
    frame.raw.framebuffer_srgb(False)
    frame.stats["draw_calls"] += 1
