"""Plan reuse (issue 11, plan_cache.py): a frame whose scene, camera, options and reads
are those of the last frame draws the last frame's plan again; any change to what the
plan is built from (scene.move, a light, material or setting changed in place, another
camera, the HDR read) builds a new one, and the image is that of a fresh renderer."""

import dataclasses

import numpy as np
import pytest

from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.transforms import look_at
from scenes import add_light, add_material, add_mesh, add_object, base


def scene_data():
    data = base(width=96, height=72, ambient=[0.1, 0.1, 0.1], camera={"position": [0, 2, 5], "target": [0, 0.4, 0]})
    add_material(data, "m", model="blinn-phong", shininess=30)
    add_mesh(data, "floor", primitive="plane", size=[6, 6])
    add_mesh(data, "ball", primitive="sphere", radius=0.5, subdivisions=3)
    add_object(data, "floor", "floor", "m")
    add_object(data, "ball", "ball", "m", translation=[0, 0.5, 0])
    add_light(data, "lamp", translation=[1.5, 3, 1], intensity=6.0, shadows="map")
    return data


def fresh_image(scene, gl):
    with Renderer(scene, context=gl, options=RenderOptions(reuse_plan=False)) as renderer:
        return renderer.render(read=("srgb",)).srgb


def moved(scene):
    world = scene.instances[1].world.copy()
    world[:3, 3] += (0.8, 0.0, -0.3)
    scene.move("ball", world)


def light_moved(scene):
    scene.lights[0].position[0] -= 1.0  # in place


def material_changed(scene):
    scene.materials["m"].diffuse = (0.9, 0.2, 0.1)


def exposure_changed(scene):
    scene.settings.exposure = 1.6


def shadows_off(scene):
    scene.settings.features.shadows = False


def camera_moved(scene):
    scene.camera = dataclasses.replace(scene.camera, position=(1.0, 2.5, 4.5))


@pytest.mark.parametrize("change", [moved, light_moved, material_changed, exposure_changed, shadows_off, camera_moved])
def test_a_change_builds_a_new_plan_and_the_fresh_image(gl_default, make_scene, change):
    scene = make_scene(scene_data())
    with Renderer(scene, context=gl_default) as renderer:
        first = renderer.render(read=("srgb",))
        again = renderer.render(read=("srgb",))
        assert again.stats["plan_reused"] and again.plan is first.plan
        np.testing.assert_array_equal(again.srgb, first.srgb)
        change(scene)
        after = renderer.render(read=("srgb",))
        assert not after.stats["plan_reused"] and after.plan is not first.plan
        assert np.count_nonzero(np.any(after.srgb != first.srgb, axis=2)) > 20
        np.testing.assert_array_equal(after.srgb, fresh_image(scene, gl_default))
        assert renderer.render(read=("srgb",)).plan is after.plan


def test_another_camera_or_read_is_another_plan(gl_default, make_scene):
    scene = make_scene(scene_data())
    other = dataclasses.replace(scene.camera, position=(-1.0, 3.0, 4.0))
    with Renderer(scene, context=gl_default) as renderer:
        a = renderer.render(read=("srgb",))
        b = renderer.render(other, read=("srgb",))
        c = renderer.render(other, read=("srgb",))
        d = renderer.render(other, read=("hdr", "srgb"))
    assert not b.stats["plan_reused"] and c.stats["plan_reused"] and not d.stats["plan_reused"]
    assert not np.array_equal(a.srgb, b.srgb)
    np.testing.assert_array_equal(b.srgb, d.srgb)
    eye = np.asarray(other.position, dtype=float)
    assert np.allclose(b.plan.view.eye_from_world, look_at(eye, other.target, other.up))


def test_reuse_off_builds_every_frame(gl_default, make_scene):
    scene = make_scene(scene_data())
    with Renderer(scene, context=gl_default, options=RenderOptions(reuse_plan=False)) as renderer:
        frames = [renderer.render(read=("srgb",)) for _ in range(2)]
    assert not any(f.stats["plan_reused"] for f in frames) and frames[0].plan is not frames[1].plan
