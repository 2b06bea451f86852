"""One forward pass without a prepass (issue 11): where a frame needs no stencil and has
one lighting pass, drawing ambient and lights at once gives the forward image (HDR
within 1e-5 relative; measured bit-identical), and the plan says so."""

from pathlib import Path

import numpy as np
import pytest

from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from glrender.plan import LightingPass, PrepassPass
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import add_light, add_material, add_mesh, add_object, base

ROOT = Path(__file__).resolve().parent.parent
SMALL = ["settings.width=160", "settings.height=120"]


def scene_data(light, samples=1, emissive=(0.0, 0.0, 0.0)):
    data = base(
        width=120,
        height=90,
        samples=samples,
        ambient=[0.1, 0.08, 0.06],
        camera={"position": [0, 2.5, 6], "target": [0, 0.3, 0], "fov_y": 50},
    )
    add_material(data, "pixel", model="blinn-phong", shininess=40, emissive=list(emissive))
    add_material(data, "gouraud", model="phong", shading="vertex")
    add_mesh(data, "floor", primitive="plane", size=[8, 8])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_object(data, "floor", "floor", "pixel")
    add_object(data, "near_ball", "ball", "gouraud", translation=[0.5, 0.6, 1.5])
    add_object(data, "far_ball", "ball", "pixel", translation=[-1.0, 0.6, -1.5])
    add_light(data, "key", **light)
    return data


LIGHTS = {
    "sun": {"type": "directional", "direction": [-0.4, -1, -0.3], "intensity": 2.0},
    "sun-map": {"type": "directional", "direction": [-0.4, -1, -0.3], "intensity": 2.0, "shadows": "map"},
    "spot-map": {
        "type": "spot",
        "translation": [1, 4, 2],
        "direction": [-0.2, -1, -0.4],
        "intensity": 6.0,
        "outer_angle": 40,
        "inner_angle": 30,
        "shadows": "map",
    },
}


def render(scene, gl, shading):
    with Renderer(scene, context=gl, options=RenderOptions(shading=shading)) as renderer:
        return renderer.render()


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("light", sorted(LIGHTS))
def test_one_pass_renders_the_forward_image(gl, make_scene, light, samples):
    scene = make_scene(scene_data(LIGHTS[light], samples=samples, emissive=(0.05, 0.0, 0.0)))
    forward, single = render(scene, gl, "forward"), render(scene, gl, "single")
    (lighting,) = [p for p in single.plan.passes if isinstance(p, LightingPass)]
    assert lighting.with_ambient and not any(isinstance(p, PrepassPass) for p in single.plan.passes)
    names = [scene.instances[d.instance].name for d in lighting.draws]
    assert names.index("near_ball") < names.index("far_ball")  # front to back
    assert names[-1] == "floor"  # by the far side of the spheres: the floor under both balls last
    scale = np.maximum(np.abs(forward.hdr), 1e-2)
    assert float(np.max(np.abs(forward.hdr - single.hdr) / scale)) <= 1e-5
    np.testing.assert_array_equal(forward.depth, single.depth)


def test_auto_takes_one_pass_where_it_applies_and_not_with_volumes(make_scene):
    one = build_plan(make_scene(scene_data(LIGHTS["sun"])))
    assert [p.kind for p in one.passes] == ["lighting", "resolve"]
    volumes = scene_data(dict(LIGHTS["sun"], shadows="volume"))
    plan = build_plan(make_scene(volumes), options=RenderOptions(shading="single"))
    assert any(isinstance(p, PrepassPass) for p in plan.passes)  # falls back to forward
    two = scene_data(LIGHTS["sun-map"])
    add_light(two, "fill", (2, 3, 2), intensity=1.0)  # a second lighting pass
    passes = build_plan(make_scene(two)).passes
    assert not any(isinstance(p, LightingPass) and p.with_ambient for p in passes)


def test_example_scene_in_one_pass(gl):
    scene = load_scene(ROOT / "scenes" / "simple.json", overrides=SMALL)
    forward, single = render(scene, gl, "forward"), render(scene, gl, "auto")
    assert [p.kind for p in single.plan.passes] == ["lighting", "resolve"]
    np.testing.assert_allclose(single.hdr, forward.hdr, rtol=1e-5, atol=1e-7)
