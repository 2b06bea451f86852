"""Deferred light passes: a one-light pass and the masked pass without masks evaluate their
lights by constant index (shaders/include/light_steps.glsl: a statement per light up to 16, a
loop from 16 on), a pass of several lights by lighting.frag's loop (its sums round as the
forward pass's). Every light of a pass counts once, in order, against the paper's forward passes
and the per-light deferred passes."""

import numpy as np
import pytest
from test_deferred import assert_same_image

from glrender.options import RenderOptions
from glrender.renderer import Renderer
from scenes import add_light, add_material, add_mesh, add_object, base


def ring_of_lights(count: int, light_batch: int, skip=None) -> dict:
    """A floor and a ball under `count` point lights on a circle, each its own colour, so
    that a light left out or counted twice changes the image (`skip`: leave that one out)."""
    data = base(
        width=64,
        height=48,
        ambient=[0.02, 0.02, 0.02],
        light_batch=light_batch,
        camera={"position": [0.0, 3.5, 5.0], "target": [0, 0.3, 0], "fov_y": 50},
    )
    add_material(data, "floor", model="blinn-phong", shininess=24, diffuse=[0.7, 0.7, 0.7])
    add_material(data, "ball", model="cook-torrance", roughness=0.4, diffuse=[0.6, 0.5, 0.4])
    add_mesh(data, "floor", primitive="plane", size=[8, 8])
    add_mesh(data, "ball", primitive="sphere", radius=0.7, subdivisions=3)
    add_object(data, "floor", "floor", "floor")
    add_object(data, "ball", "ball", "ball", translation=[0.0, 0.7, 0.0])
    for k in range(count):
        if k == skip:
            continue
        a = 2 * np.pi * k / count
        color = [0.5 + 0.5 * np.cos(a), 0.5 + 0.5 * np.cos(a + 2.1), 0.5 + 0.5 * np.cos(a + 4.2)]
        add_light(data, f"l{k}", (2.2 * np.cos(a), 1.5 + 0.1 * k, 2.2 * np.sin(a)), intensity=0.3, color=color)
    return data


def render(scene, gl, shading):
    with Renderer(scene, context=gl, options=RenderOptions(shading=shading)) as renderer:
        return renderer.render()


def test_a_deferred_pass_of_16_lights_is_the_forward_pass_bit_for_bit(gl_default, make_scene):
    scene = make_scene(ring_of_lights(16, light_batch=16))
    deferred = render(scene, gl_default, "deferred")
    (one,) = deferred.plan.passes_of("deferred_lighting")
    assert len(one.light_indices) == 16 and ("LIGHT_COUNT", 16) in one.screens[0][1].defines
    forward = render(scene, gl_default, "forward")
    np.testing.assert_array_equal(forward.hdr, deferred.hdr)
    without_one = render(make_scene(ring_of_lights(16, light_batch=16, skip=12)), gl_default, "deferred")
    assert int(np.abs(without_one.srgb.astype(int) - deferred.srgb).max()) > 8  # each light shows


def test_one_pass_for_18_lights_is_their_18_deferred_passes_bit_for_bit(gl_default, make_scene):
    """The unshadowed lights' passes in one masked pass (no mask): lights 16 and 17 by the
    loop, every light added in the passes' order."""
    scene = make_scene(ring_of_lights(18, light_batch=1))
    masked = render(scene, gl_default, "masked")
    (one,) = masked.plan.passes_of("masked_lighting")
    assert len(one.light_indices) == 18 and one.mask is None
    deferred = render(scene, gl_default, "deferred")
    assert len(deferred.plan.passes_of("deferred_lighting")) == 18
    np.testing.assert_array_equal(deferred.hdr, masked.hdr)
    assert_same_image(render(scene, gl_default, "forward"), masked)


@pytest.mark.parametrize("skip", [0, 15, 17])
def test_every_light_of_the_one_pass_counts(gl_default, make_scene, skip):
    """A light left out of the scene changes the one pass's image where it shines: the
    first, the last of the unrolled steps and the last of the loop."""
    full = render(make_scene(ring_of_lights(18, light_batch=1)), gl_default, "masked")
    less = render(make_scene(ring_of_lights(18, light_batch=1, skip=skip)), gl_default, "masked")
    assert less.plan.passes_of("masked_lighting")
    assert int(np.abs(less.srgb.astype(int) - full.srgb).max()) > 8


def test_the_one_pass_takes_only_lights_no_other_light_pass_comes_between(gl_default, make_scene):
    """A point light, a directional one (its own kind, kept in its pass), then two point
    lights: the one pass takes the last two, so every sum is the deferred passes' in their
    order, bit for bit."""
    data = ring_of_lights(3, light_batch=1)
    sun = {"type": "directional", "direction": [0.3, -1.0, 0.2], "intensity": 0.4}
    data["nodes"].insert(3, {"name": "sun", "light": sun})
    scene = make_scene(data)
    assert [light.type for light in scene.lights] == ["point", "directional", "point", "point"]
    masked = render(scene, gl_default, "masked")
    (one,) = masked.plan.passes_of("masked_lighting")
    assert one.light_indices == (2, 3) and len(masked.plan.passes_of("deferred_lighting")) == 2
    np.testing.assert_array_equal(render(scene, gl_default, "deferred").hdr, masked.hdr)


def test_light_passes_skip_the_slot_test_only_where_every_surface_is_of_one_slot(gl_default, make_scene):
    """GBUFFER_ONE_SLOT where the G-buffer holds one BRDF slot and no forward-lit draw; a
    second BRDF, or a Gouraud draw (lit by forward passes, slot 0), keeps the test; each
    deferred image is the forward one."""
    data = ring_of_lights(2, light_batch=1)
    data["materials"]["ball"] = {"model": "blinn-phong", "diffuse": [0.6, 0.5, 0.4], "shininess": 60}
    one = make_scene(data)
    two = make_scene(ring_of_lights(2, light_batch=1))  # the ball is Cook-Torrance
    data["materials"]["ball"]["shading"] = "vertex"
    gouraud = make_scene(data)
    for scene, expected in ((one, True), (two, False), (gouraud, False)):
        deferred = render(scene, gl_default, "deferred")
        screens = [v for p in deferred.plan.passes_of("deferred_lighting") for _, v in p.screens]
        assert screens and {("GBUFFER_ONE_SLOT", 1) in v.defines for v in screens} == {expected}
        assert_same_image(render(scene, gl_default, "forward"), deferred)
