"""GL state is explicit: after every pass, the state the next pass may assume.

Every pass sets what it needs at its start and leaves, at its end: colour and
depth writes on, no stencil test, no scissor, no depth clamp, no blending, a
zero polygon offset. The images must also not depend on pass order leftovers:
background pixels keep the background colour in every technique.
"""
import numpy as np
import pytest

from glrender.renderer import Renderer

from scenes import add_mesh, add_object, sphere_scene

BASELINE = {"color_mask": (True,) * 4, "depth_mask": True, "stencil_test": False, "scissor_test": False,
            "depth_clamp": False, "blend": False, "framebuffer_srgb": False}

LIGHTS = {
    "volume": {"type": "point", "translation": [1, 3, 1], "intensity": 3, "radius": 8, "shadows": "volume"},
    "map-spot": {"type": "spot", "translation": [1, 3, 1], "direction": [-0.3, -1, -0.3], "intensity": 5,
                 "radius": 8, "shadows": "map"},
    "map-point": {"type": "point", "translation": [1, 3, 1], "intensity": 3, "radius": 8, "shadows": "map"},
    "map-sun": {"type": "directional", "direction": [-0.3, -1, -0.2], "shadows": "map",
                "shadow_map": {"cascades": 3}},
    "none": {"type": "point", "translation": [1, 3, 1], "intensity": 3},
}


def scene_with(make_scene, kind, samples=1):
    data = sphere_scene({"model": "blinn-phong"}, [LIGHTS[kind]], subdivisions=3,
                        background=[0.2, 0.3, 0.4], ambient=[0.1, 0.1, 0.1], samples=samples,
                        camera={"position": [0, 1.5, 5], "target": [0, -0.5, 0], "fov_y": 50})
    add_mesh(data, "floor", primitive="plane", size=[5, 5])
    add_object(data, "floor", "floor", "m", translation=[0, -1.2, 0])
    return make_scene(data)


@pytest.mark.parametrize("kind", sorted(LIGHTS))
def test_every_pass_restores_the_baseline_state(gl_default, make_scene, kind):
    scene = scene_with(make_scene, kind)
    seen = []
    with Renderer(scene, context=gl_default) as renderer:
        run_pass = renderer.run_pass

        def checked(frame, render_pass):
            run_pass(frame, render_pass)
            state = renderer.raw.state()
            seen.append(render_pass.kind)
            wrong = {k: state[k] for k, v in BASELINE.items() if state[k] != v}
            if tuple(renderer.ctx.polygon_offset) != (0.0, 0.0):
                wrong["polygon_offset"] = renderer.ctx.polygon_offset
            assert not wrong, f"after pass {render_pass.name!r}: {wrong}"

        renderer.run_pass = checked
        frame = renderer.render()
    assert "lighting" in seen and "prepass" in seen
    if kind != "none":
        assert {"stencil_volumes", "shadow_map"} & set(seen)
    # No pass writes colour where there is no geometry.
    background = frame.depth == 1.0
    assert background.sum() > 100
    np.testing.assert_allclose(frame.hdr[background], np.broadcast_to([0.2, 0.3, 0.4], (background.sum(), 3)),
                               atol=1e-6)


@pytest.mark.parametrize("kind", ["volume", "map-spot"])
def test_shadow_passes_keep_ambient_and_depth(gl_default, make_scene, kind):
    """A shadow technique writes neither colour nor scene depth: with the light's
    intensity 0 the image equals the ambient-only prepass, and depth is unchanged."""
    shadowed = scene_with(make_scene, kind)
    shadowed.lights[0].intensity = 0.0
    plain = scene_with(make_scene, kind)
    plain.lights[0].intensity = 0.0
    plain.lights[0].shadows = "none"
    with Renderer(shadowed, context=gl_default) as a, Renderer(plain, context=gl_default) as b:
        fa, fb = a.render(), b.render()
    np.testing.assert_array_equal(fa.depth, fb.depth)
    np.testing.assert_array_equal(fa.hdr, fb.hdr)
