"""Shadow maps against the CPU ray-cast reference (reference.shadow_mask).

Visibility of a light on the GPU is the ratio of two renders of the same view,
with the light's shadows on ("map") and off, on receivers facing the light;
the reference casts a ray from each receiver point (ray-cast first hits) to
the light. Pixels next to an instance silhouette are left out (coverage of the
tessellated mesh differs there).
"""

import math

import numpy as np
import pytest
from scipy import ndimage

from glrender import reference as ref
from glrender import shadow_map_views
from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from glrender.plan import ShadowMapPass
from glrender.renderer import Renderer
from glrender.scene import Camera
from scenes import add_light, add_material, add_mesh, add_object, base

SPOT = {
    "type": "spot",
    "translation": [2.0, 4.0, 2.0],
    "direction": [-0.4, -0.8, -0.4],
    "outer_angle": 50,
    "inner_angle": 40,
    "intensity": 3.0,
}
POINT = {"type": "point", "translation": [1.0, 2.5, 1.5], "intensity": 3.0}
SUN = {"type": "directional", "direction": [-0.5, -1.0, -0.3], "intensity": 2.0}


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return list(v / np.linalg.norm(v))


def shadow_scene(light, shadow_map=None, width=160, height=120, camera=None, floor=10.0, objects="box ball"):
    """A floor with a box standing on it and a ball above it, lit by `light` with shadow maps."""
    data = base(
        width=width,
        height=height,
        camera=camera or {"position": [0, 4, 6], "target": [0, 0, 0], "fov_y": 50, "near": 0.1, "far": 100},
    )
    add_material(data, "m", diffuse=[0.8, 0.8, 0.8])
    add_mesh(data, "floor", primitive="plane", size=[floor, floor])
    add_object(data, "floor", "floor", "m")
    if "box" in objects:
        add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
        add_object(data, "box", "box", "m", translation=[0, 0.5, 0])
    if "ball" in objects:
        add_mesh(data, "ball", primitive="sphere", radius=0.5, subdivisions=4)
        add_object(data, "ball", "ball", "m", translation=[1.5, 1.0, 0.5])
    light = dict(light, shadows="map", shadow_map=dict(shadow_map or {}))
    add_light(data, "light", light.pop("translation", (0, 0, 0)), **light)
    return data


def pole_field(light, shadow_map=None, width=192, height=144, camera=None):
    """A long floor with rows of poles and balls, for cascades."""
    data = base(
        width=width,
        height=height,
        camera=camera or {"position": [0, 2.5, 9], "target": [0, 0.5, -6], "fov_y": 60, "near": 1.0, "far": 100},
    )
    add_material(data, "m", diffuse=[0.8, 0.8, 0.8])
    add_mesh(data, "floor", primitive="plane", size=[40, 40])
    add_mesh(data, "pole", primitive="box", extents=[0.3, 2.0, 0.3])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=4)
    add_object(data, "floor", "floor", "m")
    for i, z in enumerate(range(6, -16, -2)):
        add_object(data, f"pole{i}", "pole", "m", translation=[-2 + (i % 3), 1.0, z])
        add_object(data, f"ball{i}", "ball", "m", translation=[2.5, 0.6 + (i % 2), z + 1])
    light = dict(light, shadows="map", shadow_map=dict(shadow_map or {}))
    add_light(data, "light", light.pop("translation", (0, 0, 0)), **light)
    return data


def visibility(scene, gl, camera=None, options=None):
    """GPU visibility of light 0, (H, W) (NaN where the light adds nothing), and the shadowed frame."""
    light = scene.lights[0]
    with Renderer(scene, context=gl, options=options) as renderer:
        shadowed = renderer.render(camera)
        light.shadows = "none"
        plain = renderer.render(camera)
        light.shadows = "map"
    lit = plain.hdr.mean(axis=-1)
    vis = shadowed.hdr.mean(axis=-1) / np.maximum(lit, 1e-30)
    return np.where(lit > 1e-6, vis, np.nan), shadowed


def reference_mask(scene):
    """(reference lit mask, valid receivers, hit dict) of light 0 at every pixel."""
    w, h = scene.settings.width, scene.settings.height
    hit = ref.raycast_instances(scene, w, h)
    receivers = hit["instance"] >= 0
    light = scene.lights[0]
    L, _ = ref.light_vectors(light, np.where(receivers[..., None], hit["position"], 0.0))
    facing = np.einsum("...i,...i->...", np.nan_to_num(hit["geometric_normal"]), L) > 0.05
    valid = receivers & facing & ~ref.edge_band(hit["instance"], 1)
    return ref.shadow_mask(scene, light, hit["position"], hit["geometric_normal"], receivers), valid, hit


def errors(vis, mask, valid):
    """(mean |vis - reference|, fraction of gross mismatches away from reference shadow edges)."""
    keep = valid & np.isfinite(vis)
    diff = np.abs(np.clip(np.nan_to_num(vis), 0.0, 1.0) - mask)
    away = keep & ~ref.edge_band(mask, 2)
    return float(diff[keep].mean()), float((diff[away] > 0.5).mean())


# ---------------------------------------------------------------- each light type


@pytest.mark.parametrize(
    "light, shadow_map",
    [(SPOT, {}), (POINT, {}), (SUN, {"cascades": 1}), (SUN, {"cascades": 3})],
    ids=["spot", "point", "sun-1-cascade", "sun-3-cascades"],
)
def test_each_light_type_matches_the_reference(gl, make_scene, light, shadow_map):
    scene = make_scene(shadow_scene(light, shadow_map))
    vis, frame = visibility(scene, gl)
    mask, valid, _ = reference_mask(scene)
    mean, gross = errors(vis, mask, valid)
    assert (~mask & valid).sum() > 200 and (mask & valid).sum() > 5000  # shadow and light in view
    assert mean < 0.003 and gross < 0.0005, (mean, gross)
    stats = frame.stats["lights"]["light"]
    assert stats["shadow_map"] == {"spot": "spot", "point": "cube", "directional": "cascades"}[light["type"]]
    assert stats["shadow_map_casters"] >= 2


def test_plan_has_a_depth_pass_per_light_and_receiver_defines(make_scene):
    data = shadow_scene(SUN, {"cascades": 3, "filter": "poisson"})
    data["nodes"][1]["receive_shadows"] = False  # the box receives no shadow
    scene = make_scene(data)
    plan = build_plan(scene, options=RenderOptions(shading="forward"))
    (depth,) = plan.passes_of("shadow_map")
    assert depth.views.kind == "cascades" and len(depth.views.splits) == 3
    (lighting,) = plan.passes_of("lighting")
    assert lighting.shadow_map == depth.atlas and depth.light == 0
    defines = {scene.instances[d.instance].name: dict(d.variant.defines) for d in lighting.draws}
    assert defines["floor"]["SHADOW_CASCADES"] == 3 and defines["floor"]["SHADOW_FILTER_POISSON"] == 1
    assert "HAS_SHADOW_MAP" not in defines["box"]
    floor = next(d for d in lighting.draws if scene.instances[d.instance].name == "floor")
    assert "include/shadow_lookup.glsl" in floor.variant.includes


def drawn_casters(scene):
    views = shadow_map_views.light_views(scene, scene.camera, scene.lights[0], list(range(len(scene.instances))))
    return {scene.instances[i].name for i in views.casters}


def test_only_casters_the_light_reaches_are_drawn(make_scene):
    data = shadow_scene(dict(SPOT, outer_angle=20, inner_angle=15))
    add_object(data, "far box", "box", "m", translation=[-4.0, 0.5, 4.0])  # outside the spot's cone
    names = drawn_casters(make_scene(data))
    assert "far box" not in names and {"floor", "box"} <= names
    # Directional: casters whose bounds, extruded along the light, reach the cascades.
    data = shadow_scene(SUN, {"cascades": 2})
    add_object(data, "high box", "box", "m", translation=[3.0, 8.0, 2.0])  # out of view, shadow in it
    add_object(data, "behind", "box", "m", translation=[0.0, 0.5, 14.0])  # shadow behind the camera
    names = drawn_casters(make_scene(data))
    assert "high box" in names and "behind" not in names


def test_huge_coordinate_offsets_shadow_like_the_origin(gl_default, make_scene):
    # Light matrices are built in float64 for camera-relative positions. (Cascades are not
    # snapped here: the snapping grid is fixed in the world, a different phase at 1e6.)
    options = RenderOptions(snap_cascade_texels=False)
    for light, shadow_map in ((SPOT, {}), (POINT, {}), (SUN, {"cascades": 3})):
        near = shadow_scene(light, shadow_map)
        far = shadow_scene(light, shadow_map)
        offset = np.array([1e6, 0.0, -2e6])
        for node in far["nodes"]:
            node["translation"] = list(np.asarray(node.get("translation", (0, 0, 0))) + offset)
        far["camera"]["position"] = list(np.asarray(far["camera"]["position"]) + offset)
        far["camera"]["target"] = list(np.asarray(far["camera"]["target"]) + offset)
        with Renderer(make_scene(near), context=gl_default, options=options) as renderer:
            a = renderer.render()
        with Renderer(make_scene(far), context=gl_default, options=options) as renderer:
            b = renderer.render()
        differ = np.abs(a.srgb.astype(int) - b.srgb.astype(int)).max(axis=-1) > 2
        assert differ.mean() < 0.002, (light["type"], differ.mean())


def test_depth_pass_leaves_gl_state_for_the_next_pass(gl_default, make_scene):
    with Renderer(make_scene(shadow_scene(POINT, {})), context=gl_default) as renderer:
        renderer.render()
        atlas = renderer.runner(ShadowMapPass).atlases[0]
        renderer.render()
        assert renderer.runner(ShadowMapPass).atlases[0] is atlas  # resources reused
        state = renderer.raw.state()
        assert state["polygon_offset"] == (0.0, 0.0) and not state["polygon_offset_fill"]


# ---------------------------------------------------------------- resolution, acne, peter-panning


def test_error_falls_with_map_size(gl_default, make_scene):
    means, reference = [], None
    for size in (256, 512, 1024, 2048):
        scene = make_scene(shadow_scene(SPOT, {"size": size, "filter": "hw"}, width=200, height=150))
        vis, _ = visibility(scene, gl_default)
        mask, valid, _ = reference = reference or reference_mask(scene)  # the same geometry
        means.append(errors(vis, mask, valid)[0])
    assert all(a > b for a, b in zip(means, means[1:])), means
    assert means[-1] < 0.0005, means


@pytest.mark.parametrize("angle", [80, 85, 89])
@pytest.mark.parametrize("kind", ["directional", "spot"])
def test_no_acne_under_grazing_light(gl_default, make_scene, angle, kind):
    # A lone plane, lit `angle` degrees from its normal: nothing can shadow it.
    grazing = [math.sin(math.radians(angle)), -math.cos(math.radians(angle)), 0.0]
    if kind == "directional":
        light = {"type": "directional", "direction": grazing, "intensity": 2.0}
    else:
        light = {
            "type": "spot",
            "translation": list(-6.0 * np.array(grazing)),
            "direction": grazing,
            "outer_angle": 30,
            "inner_angle": 25,
            "intensity": 2.0,
        }
    for filter_name in ("none", "hw", "pcf2", "pcf3", "pcf5", "poisson", "pcss"):
        scene = make_scene(shadow_scene(light, {"filter": filter_name}, objects=""))
        vis, _ = visibility(scene, gl_default)
        lit = np.isfinite(vis)
        assert lit.sum() > 1000
        wrong = (vis[lit] < 0.9).mean()
        assert wrong < 0.001, (filter_name, wrong)


@pytest.mark.parametrize(
    "light",
    [
        {"type": "directional", "direction": unit([1.0, -1.0, 0.8]), "intensity": 2.0},
        {"type": "directional", "direction": unit([1.0, -0.45, 0.8]), "intensity": 2.0},
        {
            "type": "spot",
            "translation": [-2.5, 3.0, -2.0],
            "direction": unit([1.0, -1.2, 0.8]),
            "outer_angle": 40,
            "inner_angle": 30,
            "intensity": 3.0,
        },
    ],
    ids=["sun-45", "sun-72", "spot"],
)
def test_shadow_starts_at_the_contact_line(gl_default, make_scene, light):
    camera = {"position": [3.0, 2.5, 3.5], "target": [0.0, 0.3, 0.0], "fov_y": 40}
    scene = make_scene(shadow_scene(light, {}, width=200, height=150, camera=camera, objects="box"))
    vis, _ = visibility(scene, gl_default)
    mask, valid, hit = reference_mask(scene)
    floor = (hit["instance"] == 0) & valid & np.isfinite(vis)
    box = hit["instance"] == 1
    from_box = ndimage.distance_transform_edt(~box)  # pixels to the box's image
    from_light = ndimage.distance_transform_edt(~(floor & mask))  # pixels to lit floor
    # The reference shadow away from its lit outline (the filter's penumbra is not peter-panning).
    shadowed = floor & ~mask & (from_light > 2.0)
    assert (shadowed & (from_box <= 3.0)).sum() > 50  # the contact line is in view
    leak = shadowed & (vis > 0.5)  # the map says lit
    gap = from_box[leak].max() if leak.any() else 0.0
    assert gap <= 2.0, gap


# ---------------------------------------------------------------- filters


def test_filters_soften_monotonically_and_keep_lit_regions_lit(gl_default, make_scene):
    widths, reference = {}, None
    for filter_name in ("none", "hw", "pcf2", "pcf3", "pcf5", "poisson", "pcss"):
        scene = make_scene(
            shadow_scene(SPOT, {"filter": filter_name, "size": 256, "light_size": 0.1}, width=200, height=150)
        )
        vis, _ = visibility(scene, gl_default)
        mask, valid, _ = reference = reference or reference_mask(scene)  # the same geometry
        keep = valid & np.isfinite(vis)
        widths[filter_name] = int((keep & (vis > 0.02) & (vis < 0.98)).sum())
        far_from_shadow = keep & mask & (ndimage.distance_transform_edt(mask) > 6)
        assert vis[far_from_shadow].min() > 0.999, filter_name  # never darkens what is lit
        deep_shadow = keep & ~mask & (ndimage.distance_transform_edt(~mask) > 6)
        assert vis[deep_shadow].max() < 0.02, filter_name
    assert widths["none"] <= widths["hw"] < widths["pcf2"] < widths["pcf3"] < widths["pcf5"], widths
    assert widths["hw"] < widths["poisson"] and widths["hw"] < widths["pcss"], widths


# ---------------------------------------------------------------- point light: cube faces


def test_point_light_cube_has_no_seams_at_face_edges(gl_default, make_scene):
    camera = {"position": [0.0, 7.0, 5.0], "target": [0.0, 0.0, 0.0], "fov_y": 60}
    data = pole_field(
        {"type": "point", "translation": [0.5, 1.6, 3.0], "intensity": 3.0},
        {"filter": "pcf3"},
        width=200,
        height=150,
        camera=camera,
    )
    scene = make_scene(data)
    vis, _ = visibility(scene, gl_default)
    mask, valid, hit = reference_mask(scene)
    v = np.abs(hit["position"] - scene.lights[0].position)
    top2 = np.sort(np.nan_to_num(v), axis=-1)[..., 1:]
    near_edge = valid & np.isfinite(vis) & (top2[..., 0] > 0.95 * top2[..., 1])  # two major axes tie
    assert near_edge.sum() > 400 and (near_edge & ~mask).sum() > 20
    diff = np.abs(np.clip(vis, 0, 1) - mask)
    away = near_edge & ~ref.edge_band(mask, 2)
    elsewhere = valid & np.isfinite(vis) & ~near_edge
    assert diff[near_edge].mean() < 1.5 * diff[elsewhere].mean() + 0.005, (
        diff[near_edge].mean(),
        diff[elsewhere].mean(),
    )
    assert (diff[away] > 0.5).sum() == 0


# ---------------------------------------------------------------- cascades


def top_down(x):
    return {"position": [x, 6.0, 0.0], "target": [x, 0.0, 0.0], "up": [0, 0, -1], "fov_y": 50, "near": 0.1, "far": 100}


@pytest.mark.parametrize("snap", [True, False])
def test_cascades_do_not_shimmer_when_the_camera_moves(gl_default, make_scene, snap):
    # Looking straight down at the floor, a move of the camera by exactly one pixel's
    # footprint shifts the floor's image by one pixel: the same floor points are compared.
    options = RenderOptions(snap_cascade_texels=snap)
    width, height = 320, 240
    footprint = 2.0 * 6.0 * math.tan(math.radians(25.0)) / height
    images = {}
    for move in (0, 1, 2):
        data = pole_field(SUN, {"cascades": 3, "size": 256, "filter": "hw"}, width, height, top_down(move * footprint))
        vis, frame = visibility(make_scene(data), gl_default, options=options)
        floor = np.abs(frame.depth - frame.depth[height // 2, width // 2]) < 1e-6  # depth 6: the floor
        images[move] = np.where(floor, vis, np.nan)
    stats = frame.stats["lights"]["light"]
    holding = int(np.searchsorted(stats["cascade_splits"], 6.0))  # the cascade holding the floor
    assert 2 * footprint < stats["cascade_texel"][holding]  # both moves are under a texel
    changed = []
    for move in (1, 2):
        diff = np.abs(images[move][:, :-move] - images[0][:, move:])
        both = np.isfinite(diff)
        assert both.mean() > 0.5
        changed.append(float((diff[both] > 0.05).mean()))
    if snap:
        assert max(changed) < 0.001, changed
    else:
        assert max(changed) > 0.003, changed  # without snapping, the same test sees the shimmer


def test_cascade_texel_size_is_constant_as_the_camera_turns(make_scene):
    scene = make_scene(pole_field(SUN, {"cascades": 4}))
    texels = []
    for yaw in (0.0, 30.0, 77.0, 200.0):
        a = math.radians(yaw)
        camera = Camera(
            position=(0.0, 2.5, 9.0), target=(math.sin(a), 2.0, 9.0 - math.cos(a)), fov_y=60, near=0.1, far=100
        )
        views = shadow_map_views.light_views(scene, camera, scene.lights[0], list(range(len(scene.instances))))
        texels.append([v.texel for v in views.views])
    np.testing.assert_allclose(texels, [texels[0]] * len(texels), rtol=1e-12)


def test_practical_splits_blend_log_and_uniform():
    near, far = 0.1, 100.0
    np.testing.assert_allclose(shadow_map_views.practical_splits(near, far, 4, 0.0), [25.075, 50.05, 75.025, 100.0])
    np.testing.assert_allclose(
        shadow_map_views.practical_splits(near, far, 4, 1.0),
        [near * 1000**0.25, near * 1000**0.5, near * 1000**0.75, 100.0],
    )


def softness_step_at_first_split(make_scene, gl, blend):
    """A wall's straight shadow edge crosses the first cascade split. s(depth), the mean
    shadow in a strip of fixed world width just outside the edge, grows with the
    cascade's texel size: return |s just after the split - s just before| / (s after the
    band - s before it): about 1 for a hard switch, small for a blend across the band."""
    data = base(
        width=256,
        height=192,
        camera={"position": [3.0, 2.0, 10.0], "target": [2.5, 0.0, -10.0], "fov_y": 60, "near": 1.0, "far": 100},
    )
    add_material(data, "m", diffuse=[0.8, 0.8, 0.8])
    add_mesh(data, "floor", primitive="plane", size=[60, 60])
    add_mesh(data, "wall", primitive="box", extents=[0.2, 3.0, 60.0])
    add_object(data, "floor", "floor", "m")
    add_object(data, "wall", "wall", "m", translation=[0.0, 1.5, -10.0])
    add_light(
        data,
        "light",
        type="directional",
        direction=unit([0.6, -1.0, 0.0]),
        intensity=2.0,
        shadows="map",
        shadow_map={"cascades": 3, "blend": blend, "size": 512, "filter": "pcf5"},
    )
    scene = make_scene(data)
    vis, frame = visibility(scene, gl)
    hit = ref.raycast_instances(scene, 256, 192)
    stats = frame.stats["lights"]["light"]
    split, band = stats["cascade_splits"][0], 0.3 * (stats["cascade_splits"][0] - 1.0)
    forward = np.asarray(scene.camera.target, float) - np.asarray(scene.camera.position, float)
    depth = (hit["position"] - np.asarray(scene.camera.position)) @ (forward / np.linalg.norm(forward))
    outside = hit["position"][..., 0] - 1.9  # the edge: x = 0.1 + 3 * 0.6
    strip = np.isfinite(vis) & (hit["instance"] == 0) & (outside > 0) & (outside < 6 * stats["cascade_texel"][1])

    def s(lo, hi):
        return (1.0 - np.clip(vis[strip & (depth > split + lo * band) & (depth <= split + hi * band)], 0, 1)).mean()

    total = s(0.2, 0.6) - s(-1.5, -1.0)
    assert total > 0.03  # the cascades' softness differs
    return abs(s(0.0, 0.2) - s(-0.2, 0.0)) / total


def test_cascade_boundaries_blend_without_seams(gl_default, make_scene):
    assert softness_step_at_first_split(make_scene, gl_default, 0.3) < 0.4
    assert softness_step_at_first_split(make_scene, gl_default, 0.0) > 0.7  # the seam it removes


def test_cascade_bands_have_no_dark_lines_and_the_debug_view_colours_cascades(gl_default, make_scene):
    data = pole_field(SUN, {"cascades": 3, "blend": 0.2, "size": 512})
    scene = make_scene(data)
    vis, frame = visibility(scene, gl_default)
    mask, valid, hit = reference_mask(scene)
    splits = frame.stats["lights"]["light"]["cascade_splits"]
    forward = np.asarray(scene.camera.target, float) - np.asarray(scene.camera.position, float)
    depth = (hit["position"] - np.asarray(scene.camera.position)) @ (forward / np.linalg.norm(forward))
    keep = valid & np.isfinite(vis)
    in_band = np.zeros_like(keep)
    starts = [scene.camera.near] + splits[:-1]
    for k in range(len(splits) - 1):
        band = 0.2 * (splits[k] - starts[k])
        in_band |= (depth > splits[k] - band) & (depth <= splits[k])
    in_band &= keep
    assert in_band.sum() > 1000 and (in_band & ~mask).sum() > 50
    diff = np.abs(np.clip(vis, 0, 1) - mask)
    assert (diff[in_band & ~ref.edge_band(mask, 2)] > 0.1).mean() < 0.001  # no dark line, no light leak

    # The debug view: each cascade its colour (shadow_lookup.glsl CASCADE_COLORS).
    data["nodes"][-1]["light"]["shadow_map"]["debug_cascades"] = True
    with Renderer(make_scene(data), context=gl_default) as renderer:
        tinted = renderer.render().hdr
    lit = keep & mask & ~in_band
    ratio = tinted[lit] / np.maximum(tinted[lit].max(axis=-1, keepdims=True), 1e-9)
    colors = np.array(shadow_map_views.DEBUG_COLORS)
    nearest = np.argmin(np.linalg.norm(ratio[:, None, :] - colors[None, :3], axis=-1), axis=1)
    order = np.argsort(depth[lit])  # near to far: cascades 0, 1, 2
    assert list(np.unique(nearest)) == [0, 1, 2]
    assert nearest[order[:50]].max() == 0 and nearest[order[-50:]].min() == 2
