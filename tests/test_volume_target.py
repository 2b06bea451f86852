"""Stencil volumes of the masked path drawn into a framebuffer with no colour buffer
(RenderOptions.volumes_without_color, targets.RenderTargets.depth_stencil_only): the same
stencil after every volume pass, everywhere, and the same image, as with the scene's HDR
target bound and its colour writes masked off; forward frames (their light pass draws
into the scene's target right after) and MSAA frames keep the scene's target."""

import ctypes

import numpy as np
import pytest
from test_mask_reset import scene_data

from glrender.options import RenderOptions
from glrender.plan import StencilVolumesPass
from glrender.renderer import Renderer

GL_DRAW_FRAMEBUFFER_BINDING = 0x8CA6


class BindingRecorder:
    """Wraps the volume runner: the draw framebuffer it left bound and the stencil after it."""

    def __init__(self, runner, renderer, record):
        self.runner, self.renderer, self.record = runner, renderer, record

    def run(self, frame, render_pass):
        self.runner.run(frame, render_pass)
        bound = ctypes.c_int(0)
        self.renderer.raw.glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, ctypes.byref(bound))
        self.record.append((render_pass.without_color, bound.value, self.renderer.read_stencil()))

    def release(self):
        self.runner.release()


def rendered(scene, gl, without_color: bool, **options):
    record: list = []
    opts = RenderOptions(volumes_without_color=without_color, **options)
    with Renderer(scene, context=gl, options=opts) as renderer:
        renderer.runners[StencilVolumesPass] = BindingRecorder(renderer.runner(StencilVolumesPass), renderer, record)
        frame = renderer.render()
        targets = renderer.targets
        stencil_only = targets.depth_stencil_only
        scene_target = targets.scene.glo
        expected = scene_target if stencil_only is None or path_of(frame) != "masked" else stencil_only.glo
    assert record and all(chosen == (without_color and path_of(frame) == "masked") for chosen, _, _ in record)
    assert all(bound == (expected if chosen else scene_target) for chosen, bound, _ in record)
    return frame, [stencil for _, _, stencil in record]


def path_of(frame) -> str:
    return "masked" if frame.plan.passes_of("light_mask") else "other"


@pytest.mark.parametrize("shading", ["masked", "forward"])
def test_volumes_without_a_colour_buffer_leave_the_same_stencil_and_image(gl_default, make_scene, shading):
    scene = make_scene(scene_data("ring"))
    old_frame, old_stencils = rendered(scene, gl_default, False, shading=shading)
    frame, stencils = rendered(scene, gl_default, True, shading=shading)
    assert len(stencils) == len(old_stencils) == 4
    for stencil, old in zip(stencils, old_stencils):
        np.testing.assert_array_equal(stencil, old)
        assert stencil.any()
    np.testing.assert_array_equal(frame.hdr, old_frame.hdr)


def test_msaa_frames_keep_the_scene_target(gl_default, make_scene):
    data = scene_data("ring")
    data["settings"]["samples"] = 4
    scene = make_scene(data)
    old_frame, _ = rendered(scene, gl_default, False, shading="forward")
    frame, _ = rendered(scene, gl_default, True, shading="masked")  # falls back to forward: the MSAA target
    np.testing.assert_array_equal(frame.srgb, old_frame.srgb)
