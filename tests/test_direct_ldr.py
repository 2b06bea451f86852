"""A one-pass frame straight into sRGB8 (issue 11, direct_ldr.py): no HDR target and no
resolve pass where the frame is one unblended pass and its HDR image is not read. The
8-bit image and the depth are those of the resolve path, byte for byte (measured
identical on the example scenes and the peer scene's configurations), and every frame
that does not qualify keeps its plan."""

from pathlib import Path

import numpy as np
import pytest
from test_shadow_masks import SCISSORED, UNSHADOWED, shadow_scene

from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from glrender.plan import LightingPass, MaskedLightingPass
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import add_light, add_material, add_mesh, add_object, base

ROOT = Path(__file__).resolve().parent.parent
SMALL = ["settings.width=160", "settings.height=120"]
SUN = {"type": "directional", "direction": [-0.4, -1, -0.3], "intensity": 2.0}
LIGHTS = {
    "sun": [SUN],
    "sun-map": [dict(SUN, shadows="map")],
    "bright": [dict(SUN, intensity=3.5)],  # saturates: the store's clamp is the tone map (LDR_STORE_CLAMPS)
    "three": [
        SUN,
        {"type": "spot", "translation": [1, 4, 2], "direction": [-0.2, -1, -0.4], "intensity": 6.0},
        {"translation": [-1.5, 3.0, 1.0], "intensity": 4.0, "color": [1.0, 0.7, 0.5]},
    ],
}


def scene_data(lights, samples=1, tonemap="clamp", exposure=1.0):
    """Gouraud draws of several lights are drawn once per light: the near ball is Gouraud
    only under one light."""
    data = base(
        width=120,
        height=90,
        samples=samples,
        tonemap=tonemap,
        exposure=exposure,
        ambient=[0.1, 0.08, 0.06],
        camera={"position": [0, 2.5, 6], "target": [0, 0.3, 0], "fov_y": 50},
    )
    data["settings"]["background"] = [0.03, 0.02, 0.4]  # 0.03: llvmpipe's clear encodes it 48, a fragment 49
    add_material(data, "pixel", model="blinn-phong", shininess=40, emissive=[0.05, 0.0, 0.0])
    add_material(data, "gouraud", model="phong", shading="vertex")
    add_mesh(data, "floor", primitive="plane", size=[8, 8])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_object(data, "floor", "floor", "pixel")
    add_object(data, "near_ball", "ball", "gouraud" if len(lights) == 1 else "pixel", translation=[0.5, 0.6, 1.5])
    add_object(data, "far_ball", "ball", "pixel", translation=[-1.0, 0.6, -1.5])
    for k, light in enumerate(lights):
        light = dict(light)
        add_light(data, f"light{k}", light.pop("translation", (0, 0, 0)), **light)
    return data


def frames(scene, gl, read=("srgb", "depth")):
    """The frame with the direct path allowed, and with it off (lights batched into one pass)."""
    out = []
    for direct in (True, False):
        options = RenderOptions(direct_ldr=direct, batching="always")
        with Renderer(scene, context=gl, options=options) as renderer:
            renderer.render(read=read)  # a second frame: the targets are reused
            out.append(renderer.render(read=read))
    return out


def only_pass_writes_ldr(plan) -> bool:
    lighting = [p for p in plan.passes if isinstance(p, LightingPass)]
    return len(lighting) == 1 and lighting[0].to_ldr and not plan.passes_of("resolve")


@pytest.mark.parametrize(
    "lights,tonemap,exposure",
    [("sun", "clamp", 1.0), ("bright", "clamp", 1.0), ("sun-map", "reinhard", 1.7), ("three", "aces", 2.5)],
)
def test_one_pass_into_srgb8_gives_the_resolved_bytes(gl_default, make_scene, lights, tonemap, exposure):
    scene = make_scene(scene_data(LIGHTS[lights], tonemap=tonemap, exposure=exposure))
    direct, resolved = frames(scene, gl_default)
    assert only_pass_writes_ldr(direct.plan) and resolved.plan.passes_of("resolve")
    assert len(np.unique(direct.srgb.reshape(-1, 3), axis=0)) > 100  # a lit image, background and all
    np.testing.assert_array_equal(direct.srgb, resolved.srgb)
    np.testing.assert_array_equal(direct.depth, resolved.depth)
    if lights == "bright":
        assert "LDR_STORE_CLAMPS" in " ".join(v.label for v in direct.plan.variants())
        assert (direct.srgb == 255).all(axis=-1).sum() > 500  # clipped white: the clamp is exercised


@pytest.mark.parametrize("name", ["materials.json", "simple.json"])
def test_example_scenes_in_one_pass_into_srgb8(gl_default, name):
    scene = load_scene(ROOT / "scenes" / name, overrides=SMALL)
    direct, resolved = frames(scene, gl_default, read=("srgb",))
    assert only_pass_writes_ldr(direct.plan)
    np.testing.assert_array_equal(direct.srgb, resolved.srgb)


def test_frames_that_do_not_qualify_keep_their_plan(make_scene):
    def plans(data, hdr_output=False):
        scene = make_scene(data)
        return [
            build_plan(scene, options=RenderOptions(direct_ldr=d), hdr_output=hdr_output).describe(scene)
            for d in (True, False)
        ]

    for data, hdr in [
        (scene_data(LIGHTS["sun"]), True),  # the HDR image is read
        (scene_data(LIGHTS["sun"], samples=4), False),  # the resolve averages samples in HDR
        (scene_data([dict(SUN, shadows="volume")]), False),  # a prepass and blended light passes
        (scene_data(LIGHTS["sun"] + [dict(SUN, shadows="map")]), False),  # two lighting passes
    ]:
        direct, resolved = plans(data, hdr)
        assert direct == resolved and "resolve" in direct


def test_reading_hdr_takes_the_resolve_and_the_same_bytes(gl_default, make_scene):
    scene = make_scene(scene_data(LIGHTS["sun"]))
    with Renderer(scene, context=gl_default) as renderer:
        direct = renderer.render(read=("srgb",))
        with_hdr = renderer.render(read=("hdr", "srgb"))
    assert only_pass_writes_ldr(direct.plan) and with_hdr.plan.passes_of("resolve")
    assert with_hdr.hdr is not None and direct.hdr is None
    np.testing.assert_array_equal(direct.srgb, with_hdr.srgb)


# -- the masked lighting pass as the frame's resolve ------------------------------------


def masked_data(tonemap="clamp", exposure=1.0, ring=False, extra=()):
    """test_shadow_masks' three volume lights (plus `extra`), seen with the background in view;
    `ring`: keep its Gouraud ring, which forward passes light (G-buffer slot 0)."""
    data = shadow_scene(extra)
    if not ring:
        data["nodes"] = [n for n in data["nodes"] if n.get("name") != "ring"]
    data["settings"].update(tonemap=tonemap, exposure=exposure, background=[0.03, 0.02, 0.4])
    data["camera"]["position"] = [0.5, 1.2, 6.0]  # the floor's far edge and the sky above it
    return data


def masked_frames(scene, gl, read=("srgb", "depth")):
    """The masked frame with the resolve folded into its last pass, and with a resolve pass."""
    out = []
    for direct in (True, False):
        with Renderer(scene, context=gl, options=RenderOptions(shading="masked", direct_ldr=direct)) as renderer:
            renderer.render(read=read)
            out.append(renderer.render(read=read))
    return out


@pytest.mark.parametrize(
    "tonemap,exposure,extra", [("clamp", 1.0, ()), ("reinhard", 1.7, (UNSHADOWED,)), ("aces", 2.5, (SCISSORED,))]
)
def test_masked_pass_as_the_resolve_gives_the_resolved_bytes(gl_default, make_scene, tonemap, exposure, extra):
    scene = make_scene(masked_data(tonemap, exposure, extra=extra))
    folded, resolved = masked_frames(scene, gl_default)
    (last,) = folded.plan.passes[-1:]
    assert isinstance(last, MaskedLightingPass) and last.resolves and last.scissor is None
    assert not folded.plan.passes_of("resolve") and resolved.plan.passes_of("resolve")
    background = (folded.depth >= 1.0).mean()
    assert 0.05 < background < 0.6  # the cleared background and the lit surfaces both checked
    np.testing.assert_array_equal(folded.srgb, resolved.srgb)
    np.testing.assert_array_equal(folded.depth, resolved.depth)


def test_masked_resolve_matches_the_hdr_tone_mapped_in_numpy(gl_default, make_scene):
    """Independent of the resolve pass: the folded frame's bytes are the HDR frame's, clamped
    and sRGB encoded (IEC 61966-2-1) in numpy, within GL's rounding of the encode (1/255)."""
    scene = make_scene(masked_data("clamp", 1.3))
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="masked")) as renderer:
        hdr = renderer.render(read=("hdr",)).hdr
        folded = renderer.render(read=("srgb",))
    assert folded.plan.passes[-1].resolves
    c = np.clip(hdr * 1.3, 0.0, 1.0)
    encoded = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    expected = np.round(encoded * 255.0)
    assert np.abs(folded.srgb.astype(float) - expected).max() <= 1.0


def test_masked_frames_that_cannot_resolve_in_their_last_pass_keep_the_resolve(make_scene):
    def last_two(data, hdr_output=False, **options):
        scene = make_scene(data)
        plan = build_plan(scene, options=RenderOptions(shading="masked", **options), hdr_output=hdr_output)
        return [p.kind for p in plan.passes[-2:]], plan.passes_of("masked_lighting")

    assert last_two(masked_data())[0] == ["light_mask", "masked_lighting"]  # the folded plan
    for data, hdr, options in [
        (masked_data(), True, {}),  # the HDR image is read
        (masked_data(), False, {"direct_ldr": False}),
        (masked_data(ring=True), False, {}),  # the ring's pixels are lit by forward passes
    ]:
        kinds, (masked,) = last_two(data, hdr, **options)
        assert kinds[-1] == "resolve" and not masked.resolves
    data = masked_data()
    data["settings"]["samples"] = 4
    kinds, masked = last_two(data)  # multisampled: forward shading, no masks at all
    assert kinds[-1] == "resolve" and not masked
