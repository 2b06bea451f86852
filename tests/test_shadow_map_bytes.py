"""The shadow-map runner's bytes kept across frames (shadow_map_bytes.py): maps drawn every
frame by a long-lived renderer are bit for bit what a fresh renderer draws, whatever input
changed between frames (a caster, the light, the map's size or bias, the camera), and each
kept value is what computing it afresh gives."""

import copy

import numpy as np
import pytest
from test_shadow_maps import POINT, SPOT, SUN, shadow_scene

from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Camera
from glrender.shadow_map_bytes import MapBytes, origin_model, view_clip
from glrender.shadow_map_views import light_views, lookup_uniforms
from glrender.transforms import translation

EVERY_FRAME = RenderOptions(shadow_map_cache=False)
CAMERA_B = Camera(position=(1.5, 3.5, 5.5), target=(0.3, 0.2, 0.0), fov_y=55, near=0.1, far=100)


def fresh(scene, gl, camera, options):
    with Renderer(scene, context=gl, options=options) as renderer:
        return renderer.render(camera, read=("hdr",)).hdr


def move_light(light):
    if light.type == "directional":
        light.direction = light.direction + np.array([0.15, 0.0, -0.1])
        light.direction /= np.linalg.norm(light.direction)
    else:
        light.position = light.position + np.array([0.4, 0.2, -0.3])


CHANGES = {
    "caster": lambda scene: scene.move("box", translation((-0.6, 0.5, 0.3))),
    "light": lambda scene: move_light(scene.lights[0]),
    "map size": lambda scene: setattr(scene.lights[0].shadow_map, "size", 128),
    "filter": lambda scene: setattr(scene.lights[0].shadow_map, "filter", "pcf5"),
    "bias": lambda scene: setattr(scene.lights[0].shadow_map, "bias", 0.02),
}


@pytest.mark.parametrize("reuse_plan", [True, False], ids=["plan kept", "plan rebuilt"])
@pytest.mark.parametrize("light", [SPOT, POINT, SUN], ids=["spot", "point", "sun"])
def test_maps_drawn_every_frame_follow_every_change_as_a_fresh_renderer(gl_default, make_scene, light, reuse_plan):
    scene = make_scene(shadow_scene(light, {"cascades": 2} if light is SUN else {}, width=64, height=48))
    options = EVERY_FRAME.with_(reuse_plan=reuse_plan)
    with Renderer(scene, context=gl_default, options=options) as renderer:
        last = renderer.render(read=("hdr",)).hdr
        assert np.array_equal(renderer.render(read=("hdr",)).hdr, last)  # the kept bytes, unchanged
        for name, change in [*CHANGES.items(), ("camera", None)]:
            camera = CAMERA_B if name == "camera" else None
            if change is not None:
                change(scene)
            frame = renderer.render(camera, read=("hdr",)).hdr
            assert not np.array_equal(frame, last), name  # the change shows
            assert np.array_equal(frame, fresh(scene, gl_default, camera, options)), name
            last = frame


def test_kept_placements_and_clip_matrices_are_computed_afresh_when_an_input_differs():
    kept = MapBytes()
    world, origin = translation((1.0, 2.0, 3.0)), np.array([0.5, -1.0, 2.0])
    assert kept.model(0, 3, world, origin, origin.tobytes()) == origin_model(world, origin)
    moved = translation((1.0, 2.5, 3.0))
    assert kept.model(0, 3, moved, origin, origin.tobytes()) == origin_model(moved, origin)
    other = np.array([0.5, -1.0, 2.25])
    assert kept.model(0, 3, moved, other, other.tobytes()) == origin_model(moved, other)
    assert kept.model(1, 3, world, origin, origin.tobytes()) == origin_model(world, origin)  # another light

    class View:
        view, proj = translation((0.0, 0.0, -2.0)), np.diag([1.0, 1.0, -1.0, 1.0])

    view = View()
    assert kept.clip(0, 0, view, origin, origin.tobytes()) == view_clip(view, origin)
    view.proj = np.diag([0.5, 1.0, -1.0, 1.0])
    assert kept.clip(0, 0, view, origin, origin.tobytes()) == view_clip(view, origin)
    view.view = translation((0.0, 1.0, -2.0))
    assert kept.clip(0, 0, view, other, other.tobytes()) == view_clip(view, other)


LOOKUP_CHANGES = {
    "bias": lambda light, camera: setattr(light.shadow_map, "bias", light.shadow_map.bias + 0.01),
    "normal bias": lambda light, camera: setattr(light.shadow_map, "normal_bias", 0.2),
    "light size": lambda light, camera: setattr(light.shadow_map, "light_size", 0.3),
    "filter": lambda light, camera: setattr(light.shadow_map, "filter", "pcf5"),
    "light": lambda light, camera: move_light(light),
    "eye": lambda light, camera: setattr(camera, "position", (0.0, 4.5, 6.0)),
    "camera target": lambda light, camera: setattr(camera, "target", (0.5, 0.0, 0.0)),
}


@pytest.mark.parametrize("light", [SPOT, POINT, SUN], ids=["spot", "point", "sun"])
def test_kept_lookup_uniforms_are_those_of_the_current_inputs(make_scene, light):
    scene = make_scene(shadow_scene(light, {"cascades": 2} if light is SUN else {}, width=64, height=48))
    lamp, camera = scene.lights[0], copy.copy(scene.camera)
    casters = list(range(len(scene.instances)))
    kept = MapBytes()
    views = light_views(scene, camera, lamp, casters)
    mattered = 0
    for name, change in LOOKUP_CHANGES.items():
        before = lookup_uniforms(lamp, views, camera)
        assert kept.lookup(0, lamp, views, camera) == before
        change(lamp, camera)
        after = lookup_uniforms(lamp, views, camera)
        if after != before:  # what this kind of map reads changed
            assert kept.lookup(0, lamp, views, camera) == after, name
            mattered += 1
    assert mattered >= 5
    assert kept.lookup(0, lamp, views, camera) == lookup_uniforms(lamp, views, camera)
    replanned = light_views(scene, camera, lamp, casters)  # the views of the moved light and camera
    assert kept.lookup(0, lamp, replanned, camera) == lookup_uniforms(lamp, replanned, camera)
