"""Shadow maps kept across frames (RenderOptions.shadow_map_cache, shadow_map_cache.py):
a frame that reuses a map is bit for bit the frame that draws it again, and anything the
map depends on (a caster, the light, the map's settings; for cascades the camera) makes
the next frame draw it again."""

import numpy as np
import pytest
from test_shadow_maps import POINT, SPOT, SUN, pole_field, shadow_scene

from glrender.cube_faces import faces_seen
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Camera
from glrender.shadow_map_views import CUBE_FRAMES
from glrender.transforms import translation

UNCACHED = RenderOptions(shadow_map_cache=False)
CAMERA_B = Camera(position=(1.5, 3.5, 5.5), target=(0.3, 0.2, 0.0), fov_y=55, near=0.1, far=100)


def cached(frame) -> bool:
    return frame.stats["lights"]["light"]["shadow_map_cached"]


def depth_draws(frame) -> int:
    return sum(p["draw_calls"] for p in frame.stats["pass_stats"] if p["kind"] == "shadow_map")


def uncached_frame(scene, gl, camera=None, options=UNCACHED):
    with Renderer(scene, context=gl, options=options.with_(shadow_map_cache=False)) as renderer:
        frame = renderer.render(camera, read=("hdr",))
    assert not cached(frame) and depth_draws(frame) > 0
    return frame.hdr


@pytest.mark.parametrize("shading", ["auto", "forward", "deferred"])
@pytest.mark.parametrize("light", [SPOT, POINT, SUN], ids=["spot", "point", "sun"])
def test_a_kept_map_renders_the_frame_bit_for_bit(gl_default, make_scene, light, shading):
    scene = make_scene(shadow_scene(light, {"cascades": 2} if light is SUN else {}, width=96, height=72))
    options = RenderOptions(shading=shading)
    with Renderer(scene, context=gl_default, options=options) as renderer:
        first = renderer.render(read=("hdr",))
        again = renderer.render(read=("hdr",))  # same camera: every kind of map is kept
        moved = renderer.render(CAMERA_B, read=("hdr",))  # spot and cube maps do not see the camera
    assert not cached(first) and cached(again) and depth_draws(again) == 0
    assert np.array_equal(again.hdr, first.hdr)
    assert cached(moved) == (light is not SUN)
    assert np.array_equal(moved.hdr, uncached_frame(scene, gl_default, CAMERA_B, options))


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


@pytest.mark.parametrize("shading", ["forward", "deferred"])
def test_cube_faces_no_receiver_looks_up_draw_nothing_and_change_nothing(gl_default, make_scene, shading):
    scene = make_scene(shadow_scene(POINT, width=96, height=72))  # the light above everything
    frames = {}
    for culling in (False, True):
        options = RenderOptions(cube_face_culling=culling, shading=shading)
        with Renderer(scene, context=gl_default, options=options) as renderer:
            frames[culling] = renderer.render(read=("hdr",))
    (full,), (culled,) = (f.plan.passes_of("shadow_map") for f in frames.values())
    up = 2  # +Y: the floor's bounding sphere reaches into it, no receiver point does
    floor = next(i for i, inst in enumerate(scene.instances) if inst.name == "floor")
    assert floor in full.views.views[up].casters and culled.views.views[up].casters == []
    assert [v.casters for k, v in enumerate(culled.views.views) if k != up] == [
        v.casters for k, v in enumerate(full.views.views) if k != up
    ]
    assert np.array_equal(frames[True].hdr, frames[False].hdr)


def faces_of_pixels(frame, view, light) -> set:
    """The cube faces that the frame's visible points lie in, by the major axis from the light."""
    h, w = frame.depth.shape
    ys, xs = np.mgrid[0:h, 0:w]
    ndc = np.stack([(xs + 0.5) / w * 2 - 1, 1 - (ys + 0.5) / h * 2, frame.depth * 2 - 1, np.ones((h, w))], -1)
    world = ndc[frame.depth < 1.0] @ np.linalg.inv(view.clip_from_world).T
    d = world[:, :3] / world[:, 3:] - light.position
    axis = np.argmax(np.abs(d), axis=1)
    return set((2 * axis + (d[np.arange(len(d)), axis] < 0)).tolist())


@pytest.mark.parametrize(
    "position, target",
    [([0, 2.5, 9], [0.5, 1, 0]), ([6, 3, -4], [0.5, 1, 0]), ([0.5, 2, 5], [0.5, 0, 12]), ([-4, 1, 2], [-9, 0.5, 4])],
)
def test_every_face_a_visible_point_lies_in_is_kept(gl_default, make_scene, position, target):
    light = {"type": "point", "translation": [0.5, 1.6, 3.0], "intensity": 3.0}
    camera = {"position": position, "target": target, "fov_y": 60, "near": 0.1, "far": 100}
    scene = make_scene(pole_field(light, width=64, height=48, camera=camera))
    with Renderer(scene, context=gl_default, options=RenderOptions(cube_face_culling=True)) as renderer:
        frame = renderer.render(read=("depth",))
        view = renderer.view()
    receivers = [i for i, inst in enumerate(scene.instances) if inst.receive_shadows]
    seen = faces_seen(scene, view, scene.lights[0], receivers, CUBE_FRAMES, 1.0, 1024)
    assert faces_of_pixels(frame, view, scene.lights[0]) <= {k for k, s in enumerate(seen) if s}
