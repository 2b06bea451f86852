"""Long runs must not grow: frames reuse resources, closed renderers release theirs."""

import numpy as np

from glrender.renderer import Renderer
from scenes import sphere_scene

LIGHTS = [
    {"type": "point", "translation": [2, 2, 2], "intensity": 3},
    {"type": "spot", "translation": [0, 3, 1], "direction": [0, -1, -0.3], "intensity": 5},
]


def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_many_frames_do_not_grow_memory(gl_default, make_scene):
    scene = make_scene(sphere_scene({"model": "blinn-phong"}, LIGHTS, subdivisions=3))
    with Renderer(scene, context=gl_default) as renderer:
        for _ in range(30):
            renderer.render()
        before = rss_mb()
        compiled = renderer.shaders.compiled_count
        for _ in range(400):
            frame = renderer.render()
        growth = rss_mb() - before
        assert renderer.shaders.compiled_count == compiled  # variants compiled once
    assert np.isfinite(frame.hdr).all()
    assert growth < 8.0, f"resident memory grew by {growth:.1f} MB over 400 frames"


def test_closed_renderers_release_gl_objects(gl_default, make_scene):
    scene = make_scene(sphere_scene({"model": "blinn-phong"}, LIGHTS, subdivisions=3, samples=4))
    for _ in range(5):
        with Renderer(scene, context=gl_default) as renderer:
            renderer.render()
    before = rss_mb()
    for _ in range(40):
        with Renderer(scene, context=gl_default) as renderer:
            renderer.render()
    growth = rss_mb() - before
    assert growth < 12.0, f"resident memory grew by {growth:.1f} MB over 40 renderers"


def test_a_renderer_renders_the_same_frame_twice(gl_default, make_scene):
    scene = make_scene(sphere_scene({"model": "phong"}, LIGHTS, subdivisions=3))
    with Renderer(scene, context=gl_default) as renderer:
        first = renderer.render()
        second = renderer.render()
    np.testing.assert_array_equal(first.hdr, second.hdr)
