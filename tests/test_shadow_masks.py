"""Light masks (shadow_masks.py): stencil shadows resolved into per-light bits, then one
deferred pass for the lights, against the per-light deferred passes and the paper's forward
path.

The masked pass adds each replaced pass's sum in the replaced passes' order, so where no
pass it leaves out (a shadow-mapped light) lies between two it takes, its HDR image is the
per-light deferred one and the forward one bit for bit (measured on llvmpipe, EGL and
OSMesa, and asserted); with a shadow-map pass between them a light's term is added in
another order: HDR within 1e-5 relative, 8-bit within 1 (measured: 2.3e-7 relative on 3,336
of 9,408 pixels, 8-bit identical). Each light's bit in the mask is also checked against a CPU ray cast of its
shadow (reference.shadow_mask), so two lights' masks swapped fail here even where their
images would happen to agree.
"""

import numpy as np
import pytest
from test_deferred import ROOT, assert_same_image
from test_gl_state import _CheckingRunner

from glrender.deferred_plan import masked_saving
from glrender.frame_plan import build_plan, plan_view
from glrender.instrument import GLWorkMeter
from glrender.options import RenderOptions
from glrender.plan import LightMaskPass, MaskedLightingPass
from glrender.reference import edge_band, raycast_instances, shadow_mask
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import add_light, add_material, add_mesh, add_object, base

LIGHTS = {
    "key": (1.8, 3.2, 1.5),
    "fill": (-2.2, 2.6, 1.2),
    "back": (0.4, 2.8, -2.5),
}


def shadow_scene(extra=(), light_batch=8, width=112, height=84):
    """A floor, a ball, a box that receives no shadow and a Gouraud ring (kept forward) under
    three volume-shadowed point lights whose shadows overlap on the floor, plus `extra` lights (name, position,
    light dict)."""
    data = base(
        width=width,
        height=height,
        ambient=[0.04, 0.04, 0.05],
        light_batch=light_batch,
        camera={"position": [0.5, 3.0, 6.0], "target": [0, 0.4, 0], "fov_y": 50},
    )
    add_material(data, "floor", model="blinn-phong", shininess=30, diffuse=[0.7, 0.7, 0.65])
    add_material(data, "metal", model="cook-torrance", roughness=0.35, diffuse=[0.5, 0.6, 0.8])
    add_material(data, "ring", model="phong", shading="vertex", diffuse=[0.8, 0.5, 0.3])
    add_mesh(data, "floor", primitive="plane", size=[9, 9])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_mesh(data, "box", primitive="box", extents=[0.8, 0.8, 0.8])
    add_mesh(data, "ring", primitive="torus", major_radius=0.45, minor_radius=0.12)
    add_object(data, "floor", "floor", "floor")
    add_object(data, "ball", "ball", "metal", translation=[-0.6, 0.6, 0.2])
    add_object(data, "box", "box", "floor", translation=[0.8, 0.4, -0.3], receive_shadows=False)
    add_object(data, "ring", "ring", "ring", translation=[1.6, 0.2, 1.2])
    for name, position in LIGHTS.items():
        add_light(data, name, position, intensity=2.0, shadows="volume")
    for name, position, light in extra:
        add_light(data, name, position, **light)
    return data


SCISSORED = ("small", (-1.2, 0.5, 1.0), {"intensity": 1.5, "radius": 1.6, "shadows": "volume"})
UNSHADOWED = ("plain", (0.0, 4.0, 3.0), {"intensity": 0.8, "color": [1.0, 0.9, 0.7]})
NEAR_UNSHADOWED = ("glow", (1.4, 0.6, 0.8), {"intensity": 0.6, "radius": 1.5})
MAPPED = ("mapped", (-0.5, 3.5, -1.0), {"intensity": 1.0, "shadows": "map"})
CASES = {
    "volumes": (),
    "scissored": (SCISSORED,),
    "unshadowed": (UNSHADOWED, NEAR_UNSHADOWED),
    "mixed": (UNSHADOWED, MAPPED, SCISSORED),
}


def render(scene, gl, shading):
    with Renderer(scene, context=gl, options=RenderOptions(shading=shading)) as renderer:
        return renderer.render()


@pytest.mark.parametrize("case", sorted(CASES))
def test_masked_pass_renders_the_deferred_and_forward_image(gl, make_scene, case):
    scene = make_scene(shadow_scene(CASES[case]))
    masked = render(scene, gl, "masked")
    (combined,) = [p for p in masked.plan.passes if isinstance(p, MaskedLightingPass)]
    masks = [p for p in masked.plan.passes if isinstance(p, LightMaskPass)]
    assert [p.bit for p in masks] == list(range(len(masks))) and [p.clear for p in masks][:1] == [True]
    assert {p.channels for p in masks} == {1}  # up to 8 lights: an R8 target
    volume_lights = {i for i, light in enumerate(scene.lights) if light.shadows == "volume"}
    assert {p.light for p in masks} == volume_lights
    assert len(combined.screens) == 2  # Blinn-Phong and Cook-Torrance slots; the ring stays forward
    for shading in ("deferred", "forward"):
        other = render(scene, gl, shading)
        if case == "mixed":  # the map light's pass lies between lights the masked pass takes
            assert_same_image(other, masked)
        else:
            np.testing.assert_array_equal(other.hdr, masked.hdr)
            np.testing.assert_array_equal(other.srgb, masked.srgb)


def test_scissored_light_adds_nothing_outside_its_rectangle(gl_default, make_scene):
    scene = make_scene(shadow_scene(CASES["scissored"]))
    plan = build_plan(scene, options=RenderOptions(shading="masked"))
    (mask,) = [p for p in plan.passes if isinstance(p, LightMaskPass) and scene.lights[p.light].name == "small"]
    x, y, w, h = mask.scissor
    assert 0 < w * h < 0.5 * scene.settings.width * scene.settings.height
    without = make_scene(shadow_scene())
    a, b = render(scene, gl_default, "masked"), render(without, gl_default, "masked")
    outside = np.ones(a.hdr.shape[:2], dtype=bool)
    rows = slice(a.hdr.shape[0] - (y + h), a.hdr.shape[0] - y)  # GL rows count from the bottom
    outside[rows, x : x + w] = False
    np.testing.assert_array_equal(a.hdr[outside], b.hdr[outside])
    assert float(np.abs(a.hdr[~outside] - b.hdr[~outside]).max()) > 0.01


def test_each_light_mask_is_its_ray_cast_shadow(gl_default, make_scene):
    """The mask target's bit k against light k's shadow cast on the CPU (away from shadow
    and silhouette edges): a mask of the wrong light, or of a light's stencil before its
    volumes, fails."""
    scene = make_scene(shadow_scene(width=96, height=72))
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="masked")) as renderer:
        frame = renderer.render()
        channels = frame.plan.passes_of("light_mask")[0].channels
        texture = renderer.runners[LightMaskPass].targets[channels][0]
        mask = np.frombuffer(texture.read(), dtype=np.uint8).reshape(72, 96, channels)[::-1]
    hit = raycast_instances(scene, 96, 72, cull_backfaces=True)
    valid = hit["instance"] >= 0
    edges = edge_band(hit["instance"], 1)
    bits = {scene.lights[p.light].name: p.bit for p in frame.plan.passes if isinstance(p, LightMaskPass)}
    lit_of = {}
    for name, bit in bits.items():
        light = next(light for light in scene.lights if light.name == name)
        lit = shadow_mask(scene, light, hit["position"], hit["geometric_normal"], valid)
        faces_light = np.einsum("hwc,hwc->hw", hit["geometric_normal"], light.position - hit["position"]) > 0
        unshadowed = hit["instance"] == [inst.name for inst in scene.instances].index("box")
        lit_of[name] = (lit & faces_light) | unshadowed  # volumes shadow a caster's own back faces too
        keep = valid & ~edges & ~edge_band(lit_of[name], 1)
        got = (mask[..., bit // 8] >> (bit % 8)) & 1 == 1
        assert keep.sum() > 2000
        assert float(np.mean(got[keep] != lit_of[name][keep])) < 0.005, name
    assert np.mean(lit_of["key"] != lit_of["fill"]) > 0.05  # the lights' shadows differ


class SwappedMasks(Renderer):
    """A renderer whose masked pass reads two lights' bits the wrong way round."""

    def plan(self, camera=None, read=("hdr", "srgb", "depth")):
        plan = super().plan(camera, read)
        for p in plan.passes:
            if isinstance(p, MaskedLightingPass):
                groups = list(p.groups)
                a, b = [k for k, g in enumerate(groups) if g[1] >= 0][:2]
                (lights_a, bit_a, *rest_a), (lights_b, bit_b, *rest_b) = groups[a], groups[b]
                groups[a], groups[b] = (lights_a, bit_b, *rest_a), (lights_b, bit_a, *rest_b)
                p.groups = tuple(groups)
        return plan


def test_swapped_masks_fail_the_image_comparison(gl_default, make_scene):
    scene = make_scene(shadow_scene())
    right = render(scene, gl_default, "deferred")
    with SwappedMasks(scene, context=gl_default, options=RenderOptions(shading="masked")) as renderer:
        wrong = renderer.render()
    with pytest.raises(AssertionError):
        assert_same_image(right, wrong)  # what the image tests above would say
    changed = np.abs(right.srgb.astype(int) - wrong.srgb).max(axis=-1) > 8
    assert changed.sum() > 100  # the two lights' shadows, where they differ


def test_plans_choose_masks_by_cost_and_keep_the_other_paths(make_scene):
    tree = load_scene(ROOT / "scenes" / "treescene.json")  # 5 full-screen stencil lights
    auto = build_plan(tree)  # measured: masks and one pass 0.92-1.11x the deferred passes' frame
    assert len(auto.passes_of("light_mask")) == 5 and not auto.passes_of("deferred_lighting")
    masked = build_plan(tree, options=RenderOptions(shading="masked"))
    assert len(masked.passes_of("light_mask")) == 5 and len(masked.passes_of("masked_lighting")) == 1
    assert not masked.passes_of("deferred_lighting")
    forward = build_plan(tree, options=RenderOptions(shading="forward"))
    assert not forward.passes_of("light_mask") and len(forward.passes_of("lighting")) == 5
    text = masked.describe(tree)
    assert (
        "light_mask       light mask: light_key  (bit=0, mask=light masks (R8)" in text
        and "masked_lighting  masked lighting:" in text
    )
    data = shadow_scene(width=640, height=480)
    data["nodes"] = [n for n in data["nodes"] if n.get("name") not in ("ball", "box", "ring")]  # full screen
    for k in range(5):
        add_light(data, f"extra{k}", (3.0 * np.cos(k), 3.0, 3.0 * np.sin(k)), intensity=0.1, shadows="volume")
    floor = [node for node in data["nodes"] if "light" not in node]
    lights = [node for node in data["nodes"] if "light" in node]
    saving = {}
    for n in (5, 4, 2):
        scene = make_scene({**data, "nodes": floor + lights[:n]})
        forward = build_plan(scene, options=RenderOptions(shading="forward"))
        saving[n] = masked_saving(scene, plan_view(scene), forward.passes)
    assert saving[5] > 0 > saving[4] > saving[2]  # the masks pay from 5 full-screen stencil lights on


def test_scenes_without_stencil_lights_light_their_passes_in_one(gl_default, make_scene):
    """No stencil light: the masked pass is the unshadowed lights' deferred passes in one, no
    mask and no mask pass, the deferred (and forward) image bit for bit; by the cost model it
    saves where it replaces 3 full-screen passes (measured 0.92-0.96x their frame), next to
    nothing for 2 (0.93-1.08x)."""
    overrides = ["settings.features.shadows=false", "settings.light_batch=1"]  # a pass per light
    tree = load_scene(ROOT / "scenes" / "treescene.json", overrides=overrides)
    for shading in ("auto", "masked"):
        plan = build_plan(tree, options=RenderOptions(shading=shading))
        (combined,) = plan.passes_of("masked_lighting")
        assert combined.mask is None and not plan.passes_of("light_mask") and not plan.passes_of("deferred_lighting")
        assert ("NO_LIGHT_MASK", 1) in combined.screens[0][1].defines and len(combined.light_indices) == 5
    data = shadow_scene((UNSHADOWED, NEAR_UNSHADOWED), light_batch=1, width=96, height=72)
    for node in data["nodes"]:
        if "light" in node:
            node["light"]["shadows"] = "none"
    scene = make_scene(data)
    masked = render(scene, gl_default, "masked")
    (combined,) = masked.plan.passes_of("masked_lighting")
    assert combined.mask is None and len(combined.light_indices) == 5 and len(combined.screens) == 2
    for shading in ("deferred", "forward"):
        other = render(scene, gl_default, shading)
        np.testing.assert_array_equal(other.hdr, masked.hdr)
        np.testing.assert_array_equal(other.srgb, masked.srgb)
    data = shadow_scene(light_batch=1, width=640, height=480)
    data["nodes"] = [n for n in data["nodes"] if n.get("name") not in ("ball", "box", "ring")]  # full screen
    for node in data["nodes"]:
        if "light" in node:
            node["light"]["shadows"] = "none"
    saving = {}
    for n in (3, 2):
        scene = make_scene(data)
        saving[n] = masked_saving(
            scene, plan_view(scene), build_plan(scene, options=RenderOptions(shading="forward")).passes
        )
        data["nodes"] = [node for node in data["nodes"] if node.get("name") != "back"]
    assert saving[3] > 4 * saving[2] > 0  # 2 plain lights: about a tie


@pytest.mark.parametrize("extra, channels", [(10, 2), (31, 4)])
def test_masks_take_channels_of_8_bits_up_to_32(gl_default, make_scene, extra, channels):
    """13 stencil lights: an RG8 mask; 34: RGBA8 for the first 32, the last two keep their
    deferred passes. The image is the deferred one."""
    data = shadow_scene(width=64, height=48)
    for k in range(extra):
        add_light(data, f"extra{k}", (3.0 * np.cos(k), 3.0, 3.0 * np.sin(k)), intensity=0.1, shadows="volume")
    scene = make_scene(data)
    masked = render(scene, gl_default, "masked")
    plan = masked.plan
    masks = plan.passes_of("light_mask")
    count = min(3 + extra, 32)
    assert [p.bit for p in masks] == list(range(count)) and {p.channels for p in masks} == {channels}
    (combined,) = plan.passes_of("masked_lighting")
    assert len(combined.light_indices) == count and len(plan.passes_of("deferred_lighting")) == 3 + extra - count
    assert ("LIGHT_COUNT", count) in combined.screens[0][1].defines
    np.testing.assert_array_equal(render(scene, gl_default, "deferred").hdr, masked.hdr)


def test_masked_frames_keep_the_tracked_state_the_background_and_the_next_frame(gl_default, make_scene):
    """After every pass GL holds what the tracker believes; the background is untouched; a
    second frame (its masks cleared again, not added to the first's) is the first."""
    data = shadow_scene()
    data["settings"]["background"] = [0.2, 0.3, 0.4]
    scene = make_scene(data)
    seen: list = []
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="masked")) as renderer:
        for pass_type in {type(p) for p in renderer.plan().passes}:
            renderer.runners[pass_type] = _CheckingRunner(renderer.runner(pass_type), renderer, seen)
        first, second = renderer.render(), renderer.render()
    assert {"light_mask", "masked_lighting"} <= set(seen)
    background = first.depth == 1.0
    assert background.sum() > 100
    np.testing.assert_array_equal(
        first.hdr[background], np.broadcast_to(np.float32([0.2, 0.3, 0.4]), (background.sum(), 3))
    )
    np.testing.assert_array_equal(first.hdr, second.hdr)


class RecordingMeter(GLWorkMeter):
    """A GL work meter that also keeps the names of the calls it timed."""

    def __init__(self):
        super().__init__()
        self.names: list[str] = []

    def measure(self, fn, *args, **kwargs):
        self.names.append(getattr(fn, "__name__", ""))
        return super().measure(fn, *args, **kwargs)


def test_the_texture_barrier_counts_as_gl_work(gl_default, make_scene):
    # llvmpipe's glTextureBarrier waits for every draw before it to be rasterised: the
    # bench's Python share (frame time less the metered GL calls) must not count that wait.
    scene = make_scene(shadow_scene())
    meter = RecordingMeter()
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="masked"), gl_meter=meter) as renderer:
        frame = renderer.render(read=("srgb",))
    assert any(isinstance(p, MaskedLightingPass) for p in frame.plan.passes)
    assert meter.names.count("texture_barrier") == 1
