"""Light masks that reset the stencil (RenderOptions.mask_resets_stencil, shadow_masks.py):
each mask pass takes its light's bit out of a target cleared to ones where the stencil is not
0, inside the rectangle its volumes were drawn in, and zeroes the stencil there where no
later pass reads it; the volume passes that then find the stencil 0 skip their clear.

Against the same frame with the option off: the same stencil after every light's volumes
(inside the light's rectangle, where the lit test reads it), the same mask bit wherever the
masked pass reads it (a surface pixel in the light's rectangle), and bit-identical HDR; after
a zeroing mask pass the stencil is 0 in its rectangle, and everywhere where it was before its
light's volumes (so the next light's volumes count from 0).
"""

import numpy as np
import pytest
from test_shadow_masks import CASES, SCISSORED, shadow_scene

from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from glrender.plan import LightMaskPass, StencilVolumesPass
from glrender.renderer import Renderer

WIDTH, HEIGHT = 96, 72


def scene_data(case: str):
    """`shadow_scene` with the `case`'s extra lights; "no ring" drops the Gouraud ring,
    whose forward light passes read each light's stencil after its mask pass."""
    extra = {"no ring": (SCISSORED,), "ring": CASES["mixed"]}[case]
    data = shadow_scene(extra, width=WIDTH, height=HEIGHT)
    if case == "no ring":
        data["nodes"] = [n for n in data["nodes"] if n.get("name") != "ring"]
    return data


class StencilRecorder:
    """Wraps a pass runner: the stencil (top row first) after each of its passes."""

    def __init__(self, runner, renderer, record):
        self.runner, self.renderer, self.record = runner, renderer, record

    def run(self, frame, render_pass):
        self.runner.run(frame, render_pass)
        self.record.append((render_pass, self.renderer.read_stencil()))

    def release(self):
        self.runner.release()


def rendered(scene, gl, reset: bool, options=None):
    """The frame, the stencil after each volume and mask pass, and the mask target."""
    options = (options or RenderOptions()).with_(shading="masked", mask_resets_stencil=reset)
    record: list = []
    with Renderer(scene, context=gl, options=options) as renderer:
        for kind in (StencilVolumesPass, LightMaskPass):
            renderer.runners[kind] = StencilRecorder(renderer.runner(kind), renderer, record)
        frame = renderer.render()
        channels = frame.plan.passes_of("light_mask")[0].channels
        texture = renderer.runners[LightMaskPass].runner.targets[channels][0]
        mask = np.frombuffer(texture.read(), dtype=np.uint8).reshape(HEIGHT, WIDTH, channels)[::-1]
    return frame, record, mask


def inside(rect) -> np.ndarray:
    """Pixels (top row first) inside a plan rectangle (None: all)."""
    keep = np.zeros((HEIGHT, WIDTH), dtype=bool)
    x, y, w, h = rect if rect is not None else (0, 0, WIDTH, HEIGHT)
    keep[HEIGHT - (y + h) : HEIGHT - y, x : x + w] = True
    return keep


@pytest.mark.parametrize("case", ["no ring", "ring"])
def test_reset_masks_keep_the_stencil_the_bits_and_the_image(gl_default, make_scene, case):
    scene = make_scene(scene_data(case))
    old_frame, old_record, old_mask = rendered(scene, gl_default, reset=False)
    frame, record, mask = rendered(scene, gl_default, reset=True)
    np.testing.assert_array_equal(frame.hdr, old_frame.hdr)
    old_volumes = [(p, s) for p, s in old_record if isinstance(p, StencilVolumesPass)]
    volumes = [(p, s) for p, s in record if isinstance(p, StencilVolumesPass)]
    assert [p.light for p, _ in volumes] == [p.light for p, _ in old_volumes] and len(volumes) == 4
    for (p, stencil), (_, old_stencil) in zip(volumes, old_volumes):
        keep = inside(p.scissor)
        np.testing.assert_array_equal(stencil[keep], old_stencil[keep])
        assert stencil[keep].any()  # each light shadows something
    surface = frame.depth < 1.0
    for p in frame.plan.passes_of("light_mask"):
        light_rect = next(v.scissor for v, _ in volumes if v.light == p.light)
        keep = surface & inside(light_rect)
        bit = lambda m, b=p.bit: (m[..., b // 8] >> (b % 8)) & 1
        np.testing.assert_array_equal(bit(mask)[keep], bit(old_mask)[keep])
        assert 0 < bit(mask)[keep].sum() < keep.sum()  # lit and shadowed pixels both
    zeroing = [(p, s) for p, s in record if isinstance(p, LightMaskPass) and p.zero_stencil]
    for p, stencil in zeroing:
        assert not stencil[inside(p.scissor)].any()
        if not next(v for v, _ in volumes if v.light == p.light).clear_stencil:
            assert not stencil.any()  # 0 before the light's volumes, 0 after its mask
    skipped = [p for p, _ in volumes if not p.clear_stencil]
    if case == "no ring":  # every mask pass zeroes: no volume pass clears
        assert len(zeroing) == 4 and len(skipped) == 4
    else:  # the ring's forward passes read the stencil: only the last light's mask zeroes,
        assert len(zeroing) == 1 and len(skipped) == 1  # and only the frame's first clear goes


def test_a_pass_writing_the_stencil_between_lights_brings_the_clear_back(make_scene):
    """Terminator bands count in the stencil after their light's pass: the volume pass after
    one clears again; a frame with the option off plans as before (every pass clears)."""
    scene = make_scene(scene_data("no ring"))
    banded = build_plan(scene, options=RenderOptions(shading="masked", volume_terminator="band"))
    kinds = [p.kind for p in banded.passes]
    assert "terminator_band" in kinds
    for k, p in enumerate(banded.passes):
        if isinstance(p, StencilVolumesPass):
            assert p.clear_stencil == ("terminator_band" in kinds[:k])
    old = build_plan(scene, options=RenderOptions(shading="masked", mask_resets_stencil=False))
    assert all(p.clear_stencil for p in old.passes_of("stencil_volumes"))
    assert not any(p.reset or p.zero_stencil for p in old.passes_of("light_mask"))
    new = build_plan(scene, options=RenderOptions(shading="masked"))
    assert [p.name for p in new.passes] == [p.name for p in old.passes]
    pairs = list(zip(new.passes_of("light_mask"), old.passes_of("light_mask")))
    for p, q in pairs:  # the rectangle of the light's casters, inside the light's
        assert p.scissor is not None and inside(p.scissor).sum() == (inside(p.scissor) & inside(q.scissor)).sum()
    assert sum(inside(p.scissor).sum() < inside(q.scissor).sum() for p, q in pairs) >= 2
