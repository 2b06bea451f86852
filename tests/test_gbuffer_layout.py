"""The deferred G-buffer's layouts (gbuffer_layout.py, shaders/include/gbuffer.glsl).

"compact" stores 40 bytes a pixel instead of "full"'s 64 and moves the
material's constants into a uniform table, but every number a light pass reads
is the same 32-bit number: the images must be bit-identical to the full layout
(and, as tests/test_deferred.py checks for the default, to the forward path).
"""

import json
from pathlib import Path

import numpy as np
import pytest

from glrender import gbuffer_layout
from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from glrender.plan import DeferredLightingPass, GBufferPass
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import add_light, add_material, add_mesh, add_object, base

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "scenes").glob("*.json"))
SMALL = ["settings.width=96", "settings.height=72", "settings.samples=1"]


def gbuffer_pass(plan) -> GBufferPass:
    (gbuffer,) = [p for p in plan.passes if isinstance(p, GBufferPass)]
    return gbuffer


def render_layouts(scene, gl, layouts=("full", "compact")):
    frames = {}
    for layout in layouts:
        with Renderer(scene, context=gl, options=RenderOptions(shading="deferred", gbuffer=layout)) as renderer:
            frames[layout] = renderer.render()
            textures = renderer.targets.gbuffer(gbuffer_pass(frames[layout].plan).layout.layers).textures
            frames[layout].layer_components = {name: t.components for name, t in textures.items()}
    return frames


def assert_bit_identical(a, b):
    np.testing.assert_array_equal(a.hdr, b.hdr)
    np.testing.assert_array_equal(a.srgb, b.srgb)
    np.testing.assert_array_equal(a.depth, b.depth)


def all_lights(path: Path, method: str) -> list:
    data = json.loads(path.read_text())
    return [f'nodes[{i}].light.shadows="{method}"' for i, node in enumerate(data["nodes"]) if "light" in node]


@pytest.mark.parametrize("variant", ["as-is", "map"])
@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_compact_layout_renders_the_full_layouts_image_bit_for_bit(gl_default, path, variant):
    overrides = SMALL + (all_lights(path, "map") if variant == "map" else [])
    scene = load_scene(path, overrides=overrides)
    frames = render_layouts(scene, gl_default)
    full, compact = gbuffer_pass(frames["full"].plan), gbuffer_pass(frames["compact"].plan)
    assert full.layout.name == "full" and frames["full"].layer_components == {
        "position": 4,
        "normal": 4,
        "albedo": 4,
        "specular": 4,
        **({"face": 4} if full.face_normal else {}),
    }
    assert compact.layout.name == "compact" and compact.face_normal == full.face_normal
    assert full.face_normal or variant != "map" or path.stem != "treescene"  # maps looked up: the face layer
    # materials.json has a specular map: its specular is stored per pixel, in a layer of its own
    assert compact.layout.pixel_specular == (path.stem == "materials") and not compact.layout.pixel_scalars
    assert frames["compact"].layer_components == {
        "position": 4,
        "normal": 4,
        "albedo": 2,
        **({"specular": 4} if compact.layout.pixel_specular else {}),
        **({"face": 4} if compact.face_normal else {}),
    }
    assert_bit_identical(frames["full"], frames["compact"])


def two_brdf_scene(shadows="map", lower_receives=False):
    """Two BRDF slots, three materials; the lid shadows the lower box, which (unless
    `lower_receives`) does not receive shadows."""
    data = base(
        width=120,
        height=90,
        samples=1,
        ambient=[0.05, 0.05, 0.05],
        camera={"position": [0, 2.5, 6], "target": [0, 0.3, 0], "fov_y": 50},
    )
    add_material(data, "floor", model="blinn-phong", shininess=40, specular=[0.3, 0.5, 0.7])
    add_material(data, "shiny", model="blinn-phong", shininess=400, specular=[0.9, 0.9, 0.9])
    add_material(data, "metal", model="cook-torrance", roughness=0.35, metallic=0.7, diffuse=[0.9, 0.6, 0.2])
    add_mesh(data, "floor", primitive="plane", size=[8, 8])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_mesh(data, "box", primitive="box", extents=[0.8, 0.8, 0.8])
    add_object(data, "floor", "floor", "floor")
    add_object(data, "left", "ball", "shiny", translation=[-1.2, 0.6, 0])
    add_object(data, "right", "ball", "metal", translation=[1.2, 0.6, 0])
    add_object(data, "lid", "box", "floor", translation=[0, 1.9, 0.4])
    add_object(data, "lower", "box", "metal", translation=[0, 0.4, 0.5], receive_shadows=lower_receives)
    add_light(data, "key", (1.5, 3.0, 2.0), intensity=3.0, shadows=shadows)
    add_light(data, "fill", (-0.3, 4.0, 0.6), intensity=2.0, color=[0.6, 0.7, 1.0], shadows=shadows)
    return data


@pytest.mark.parametrize("shadows", ["map", "volume", "none"])
def test_surface_codes_carry_slot_material_and_receive_flag(gl_default, make_scene, shadows):
    scene = make_scene(two_brdf_scene(shadows))
    frames = render_layouts(scene, gl_default)
    compact = gbuffer_pass(frames["compact"].plan)
    assert compact.layout.name == "compact" and len(compact.layout.surfaces) == 3
    by_name = {scene.instances[d.instance].name: code for d, code in zip(compact.draws, compact.codes)}
    slots = {scene.instances[d.instance].name: slot for d, slot in zip(compact.draws, compact.slots)}
    for name, code in by_name.items():
        assert code >> (gbuffer_layout.ID_BITS + 1) == slots[name]  # what gbuffer_load tests
        assert code & 1 == (name != "lower")
    assert len({(code >> 1) & 31 for code in by_name.values()}) == 3  # floor+lid, right+lower share
    assert_bit_identical(frames["full"], frames["compact"])
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="forward")) as renderer:
        np.testing.assert_array_equal(renderer.render().hdr, frames["compact"].hdr)
    if shadows != "none":  # the flag matters: the lid's shadow on the lower box, if it received
        receiving = render_layouts(make_scene(two_brdf_scene(shadows, lower_receives=True)), gl_default, ("compact",))
        changed = np.abs(receiving["compact"].hdr - frames["compact"].hdr).max(axis=2) > 1e-3
        assert changed.sum() > 50


def test_surface_table_rows_are_the_materials_uniforms(make_scene):
    scene = make_scene(two_brdf_scene())
    layout = gbuffer_pass(build_plan(scene, options=RenderOptions(shading="deferred"))).layout
    rows = np.array(gbuffer_layout.surface_table(layout, scene.materials), dtype=np.float32)
    assert rows.shape == (2 * layout.table_size, 4) and not rows[:2].any()
    for surface, (material_index, _) in enumerate(layout.surfaces, start=1):
        material = scene.materials[material_index]
        np.testing.assert_array_equal(rows[2 * surface, :3], np.float32(material.specular))
        assert rows[2 * surface, 3] == np.float32(gbuffer_layout.brdf_param(material))
        assert rows[2 * surface + 1, 0] == np.float32(material.metallic)


@pytest.mark.parametrize("maps", [("specular",), ("metal_rough",), ("specular", "metal_rough")])
def test_per_pixel_surfaces_are_stored_per_pixel(gl_default, make_scene, maps):
    data = two_brdf_scene("map")
    data["textures"] = {"c": {"procedural": "checker", "size": 16, "squares": 4, "srgb": False}}
    for name in maps:
        data["materials"]["metal" if name == "metal_rough" else "shiny"][f"{name}_map"] = "c"
    scene = make_scene(data)
    frames = render_layouts(scene, gl_default)
    layout = gbuffer_pass(frames["compact"].plan).layout
    assert (layout.name, layout.pixel_specular, layout.pixel_scalars) == (
        "compact",
        "specular" in maps,
        "metal_rough" in maps,
    )
    assert frames["compact"].layer_components["albedo"] == (4 if "metal_rough" in maps else 2)
    assert ("specular" in frames["compact"].layer_components) == ("specular" in maps)
    assert_bit_identical(frames["full"], frames["compact"])
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="forward")) as renderer:
        np.testing.assert_array_equal(renderer.render().hdr, frames["compact"].hdr)


def test_a_full_table_keeps_the_full_layout(make_scene):
    many = two_brdf_scene("none")
    for k in range(gbuffer_layout.MAX_SURFACES):
        add_material(many, f"m{k}", model="blinn-phong", shininess=10 + k)
        add_object(many, f"o{k}", "box", f"m{k}", translation=[k * 0.1 - 1.5, 0.4, -2.0])
    plan = build_plan(make_scene(many), options=RenderOptions(shading="deferred"))
    assert gbuffer_pass(plan).layout.name == "full"
    defines = {dict(v.defines).get("GBUFFER_COMPACT") for p in plan.passes for v in variants_of(p)}
    assert defines == {None}  # no compact variant anywhere: the plan of before


def variants_of(render_pass) -> list:
    if isinstance(render_pass, DeferredLightingPass):
        return [variant for _, variant in render_pass.screens]
    return [d.variant for d in render_pass.draws]


def test_gbuffer_option_is_checked():
    with pytest.raises(ValueError, match="RenderOptions.gbuffer"):
        RenderOptions(gbuffer="half")
