"""Shadow maps kept across frames (RenderOptions.shadow_map_cache, shadow_map_cache.py):
a frame that reuses a map is bit for bit the frame that draws it again, and anything the
map depends on (a caster, the light, the map's settings; for cascades the camera) makes
the next frame draw it again."""

import numpy as np
import pytest
from test_shadow_maps import POINT, SPOT, SUN, shadow_scene

from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Camera
from glrender.transforms import translation

UNCACHED = RenderOptions(shadow_map_cache=False)
CAMERA_B = Camera(position=(1.5, 3.5, 5.5), target=(0.3, 0.2, 0.0), fov_y=55, near=0.1, far=100)


def cached(frame) -> bool:
    return frame.stats["lights"]["light"]["shadow_map_cached"]


def depth_draws(frame) -> int:
    return sum(p["draw_calls"] for p in frame.stats["pass_stats"] if p["kind"] == "shadow_map")


def uncached_frame(scene, gl, camera=None):
    with Renderer(scene, context=gl, options=UNCACHED) as renderer:
        frame = renderer.render(camera, read=("hdr",))
    assert not cached(frame) and depth_draws(frame) > 0
    return frame.hdr


@pytest.mark.parametrize("light", [SPOT, POINT, SUN], ids=["spot", "point", "sun"])
def test_a_kept_map_renders_the_frame_bit_for_bit(gl_default, make_scene, light):
    scene = make_scene(shadow_scene(light, {"cascades": 2} if light is SUN else {}, width=96, height=72))
    with Renderer(scene, context=gl_default) as renderer:
        first = renderer.render(read=("hdr",))
        again = renderer.render(read=("hdr",))  # same camera: every kind of map is kept
        moved = renderer.render(CAMERA_B, read=("hdr",))  # spot and cube maps do not see the camera
    assert not cached(first) and cached(again) and depth_draws(again) == 0
    assert np.array_equal(again.hdr, first.hdr)
    assert cached(moved) == (light is not SUN)
    assert np.array_equal(moved.hdr, uncached_frame(scene, gl_default, CAMERA_B))


@pytest.mark.parametrize("light", [SPOT, POINT, SUN], ids=["spot", "point", "sun"])
def test_moving_a_caster_or_the_light_draws_the_map_again(gl_default, make_scene, light):
    scene = make_scene(shadow_scene(light, width=96, height=72))
    box = next(i for i in scene.instances if i.name == "box")
    with Renderer(scene, context=gl_default) as renderer:
        before = renderer.render(read=("hdr",))
        scene.move("box", translation((-0.6, 0.5, 0.3)) @ np.diag([1.0, 1.3, 1.0, 1.0]))
        after_caster = renderer.render(read=("hdr",))
        assert not cached(after_caster) and not np.array_equal(after_caster.hdr, before.hdr)
        assert np.array_equal(after_caster.hdr, uncached_frame(scene, gl_default))
        lamp = scene.lights[0]
        if lamp.type == "directional":
            lamp.direction = lamp.direction + np.array([0.15, 0.0, -0.1])
            lamp.direction /= np.linalg.norm(lamp.direction)
        else:
            lamp.position = lamp.position + np.array([0.4, 0.2, -0.3])
        after_light = renderer.render(read=("hdr",))
        assert not cached(after_light) and not np.array_equal(after_light.hdr, after_caster.hdr)
        assert np.array_equal(after_light.hdr, uncached_frame(scene, gl_default))
        lamp.shadow_map.slope_bias = 4.0  # a setting of the depth pass
        assert not cached(renderer.render(read=()))
        assert cached(renderer.render(read=()))
    assert box.world[0, 3] == -0.6


def test_off_or_streamed_vertices_draw_every_frame(gl_default, make_scene):
    scene = make_scene(shadow_scene(POINT, width=64, height=48))
    with Renderer(scene, context=gl_default, options=UNCACHED) as renderer:
        frames = [renderer.render(read=()) for _ in range(2)]
    assert not any(cached(f) for f in frames) and depth_draws(frames[0]) == depth_draws(frames[1]) > 0
    data = shadow_scene(POINT, width=64, height=48)
    data["settings"]["features"] = {"vertex_data": "stream"}
    with Renderer(make_scene(data), context=gl_default) as renderer:
        assert not any(cached(renderer.render(read=())) for _ in range(2))
