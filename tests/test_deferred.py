"""Deferred shading against the paper's forward multipass (issue 11).

The deferred path computes what the forward path computes from the same
32-bit numbers, so the images must agree to float rounding: HDR within 1e-5
relative (measured: bit-identical on llvmpipe), on every example scene with its
shadow techniques (volumes, all three shadow-map layouts), batched and per-light
passes, every BRDF, Gouraud draws left forward; and the plan must hold what
the path needs and nothing else.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from glrender.plan import DeferredLightingPass, GBufferPass, LightingPass, PrepassPass
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import add_light, add_material, add_mesh, add_object, base

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "scenes").glob("*.json"))
SMALL = ["settings.width=160", "settings.height=120", "settings.samples=1"]


def shadows_override(path: Path, method: str) -> list:
    data = json.loads(path.read_text())
    return [f'nodes[{i}].light.shadows="{method}"' for i, node in enumerate(data["nodes"]) if "light" in node]


def render_both(scene, gl):
    frames = {}
    for shading in ("forward", "deferred"):
        with Renderer(scene, context=gl, options=RenderOptions(shading=shading)) as renderer:
            frames[shading] = renderer.render()
    return frames["forward"], frames["deferred"]


def assert_same_image(forward, deferred):
    scale = np.maximum(np.abs(forward.hdr), 1e-2)
    assert float(np.max(np.abs(forward.hdr - deferred.hdr) / scale)) <= 1e-5
    assert int(np.abs(forward.srgb.astype(int) - deferred.srgb).max()) <= 1
    np.testing.assert_array_equal(forward.depth, deferred.depth)


@pytest.mark.parametrize("variant", ["as-is", "map", "batch1"])
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_deferred_renders_the_forward_image(gl, path, variant):
    overrides = list(SMALL)
    if variant == "map":
        overrides += shadows_override(path, "map")
    elif variant == "batch1":
        overrides.append("settings.light_batch=1")
    scene = load_scene(path, overrides=overrides)
    forward, deferred = render_both(scene, gl)
    kinds = {p.kind for p in deferred.plan.passes}
    assert {"gbuffer", "deferred_lighting"} <= kinds and "prepass" not in kinds
    assert {p.kind for p in forward.plan.passes} & {"gbuffer", "deferred_lighting"} == set()
    assert_same_image(forward, deferred)


def mixed_scene(samples=1, shadows="volume"):
    """Per-pixel Blinn-Phong, flat Cook-Torrance and a Gouraud ball under two lights."""
    data = base(
        width=120,
        height=90,
        samples=samples,
        ambient=[0.05, 0.05, 0.05],
        camera={"position": [0, 2.5, 6], "target": [0, 0.3, 0], "fov_y": 50},
    )
    add_material(data, "pixel", model="blinn-phong", shininess=40)
    add_material(data, "flat", model="cook-torrance", shading="flat", roughness=0.4)
    add_material(data, "gouraud", model="phong", shading="vertex")
    add_mesh(data, "floor", primitive="plane", size=[8, 8])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_object(data, "floor", "floor", "pixel")
    add_object(data, "flat_ball", "ball", "flat", translation=[-1.2, 0.6, 0])
    add_object(data, "gouraud_ball", "ball", "gouraud", translation=[1.2, 0.6, 0])
    add_light(data, "key", (1.5, 3.0, 2.0), intensity=3.0, shadows=shadows)
    add_light(data, "fill", (-2.0, 2.5, 1.0), intensity=1.5, color=[0.6, 0.7, 1.0], shadows=shadows)
    return data


def test_gouraud_draws_keep_forward_passes_and_slots_follow_the_brdfs(make_scene):
    scene = make_scene(mixed_scene())
    plan = build_plan(scene, options=RenderOptions(shading="deferred"))
    (gbuffer,) = [p for p in plan.passes if isinstance(p, GBufferPass)]
    slots = dict(zip((scene.instances[d.instance].name for d in gbuffer.draws), gbuffer.slots))
    assert slots["gouraud_ball"] == 0 and {slots["floor"], slots["flat_ball"]} == {1, 2}
    assert not gbuffer.face_normal  # no shadow map is looked up
    deferred = [p for p in plan.passes if isinstance(p, DeferredLightingPass)]
    forward = [p for p in plan.passes if isinstance(p, LightingPass)]
    assert len(deferred) == 2 and all(len(p.screens) == 2 and p.stencil_lit_only for p in deferred)
    assert len(forward) == 2 and all(
        [scene.instances[d.instance].name for d in p.draws] == ["gouraud_ball"] for p in forward
    )
    assert plan.lights["key"].pass_name == "deferred lighting: key"


@pytest.mark.parametrize("shadows", ["volume", "map", "none"])
def test_mixed_materials_match_forward(gl, make_scene, shadows):
    forward, deferred = render_both(make_scene(mixed_scene(shadows=shadows)), gl)
    if shadows == "map":
        (gbuffer,) = [p for p in deferred.plan.passes if isinstance(p, GBufferPass)]
        assert gbuffer.face_normal  # the lookup's geometric normal is stored
    assert_same_image(forward, deferred)


def test_multisampled_targets_stay_forward(make_scene):
    plan = build_plan(make_scene(mixed_scene(samples=4)), options=RenderOptions(shading="deferred"))
    assert any(isinstance(p, PrepassPass) for p in plan.passes)
    assert not any(isinstance(p, (GBufferPass, DeferredLightingPass)) for p in plan.passes)


def test_auto_defers_many_light_passes_and_keeps_one_light_forward():
    many = load_scene(ROOT / "scenes" / "treescene.json")  # 5 lights, each its own stencil pass
    assert any(isinstance(p, GBufferPass) for p in build_plan(many).passes)
    one = load_scene(ROOT / "scenes" / "simple.json")  # one light: one forward pass
    assert not any(isinstance(p, (GBufferPass, DeferredLightingPass)) for p in build_plan(one).passes)


def test_background_is_untouched_and_stats_count_screen_draws(gl_default, make_scene):
    data = mixed_scene(shadows="none")
    data["settings"]["background"] = [0.2, 0.3, 0.4]
    data["nodes"] = [n for n in data["nodes"] if n.get("name") != "floor"]
    scene = make_scene(data)
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="deferred")) as renderer:
        frame = renderer.render()
    background = frame.depth == 1.0
    assert background.sum() > 1000
    np.testing.assert_allclose(
        frame.hdr[background], np.broadcast_to([0.2, 0.3, 0.4], (background.sum(), 3)), atol=1e-6
    )
    by_name = {p["name"]: p for p in frame.stats["pass_stats"]}
    screens = sum(len(p.screens) for p in frame.plan.passes if isinstance(p, DeferredLightingPass))
    deferred_calls = sum(p["draw_calls"] for name, p in by_name.items() if name.startswith("deferred lighting"))
    assert deferred_calls == screens > 0
