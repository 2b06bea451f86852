"""Culling and the frame plan (issue 6).

- culling never changes the image: on vs off on every example scene and on
  scenes built so objects sit exactly on frustum planes and light boundaries;
- the culling tests are conservative (checked against sampled points);
- plans hold only what a scene calls for (feature vs feature removed), and a
  feature nothing uses submits the same draws as the scene without it;
- batched lighting passes give the per-light image (HDR within 1e-5 relative);
- counters against hand-counted scenes; `glrender plan` and `render --stats`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from glrender import culling
from glrender.cli import main
from glrender.frame_plan import build_plan
from glrender.frame_stats import merge_light_stats
from glrender.light_scissor import light_rect
from glrender.options import RenderOptions
from glrender.plan import ShadowMapPass
from glrender.renderer import Renderer
from glrender.scene import Camera, Light
from glrender.scene_loader import load_scene
from glrender.view import View
from scenes import add_light, add_material, add_mesh, add_object, base

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "scenes").glob("*.json"))
SMALL = ["settings.width=160", "settings.height=120"]


def render_both(scene, gl, toggle, options=None, **kw):
    """Render, apply toggle(scene, flag) for True then False, on one renderer."""
    frames = []
    with Renderer(scene, context=gl, options=options) as renderer:
        for flag in (True, False):
            toggle(scene, flag)
            frames.append(renderer.render(**kw))
    return frames


def set_culling(scene, on):
    scene.settings.features.culling = on


def max_rel(a, b):
    return float((np.abs(a.astype(np.float64) - b) / np.maximum(np.abs(b), 1e-6)).max())


def signature(plan, scene):
    """What a plan submits: per pass, its kind and (instance, variant, lights) draws."""
    return [
        (
            p.kind,
            [
                (
                    scene.instances[d.instance].name,
                    d.variant.label,
                    tuple(scene.lights[i].name for i in (d.lights or p.lights)),
                )
                for d in p.draws
            ],
        )
        for p in plan.passes
    ]


# -- culling never changes the image -------------------------------------------------


def close_view(camera):
    """The scene's camera moved 60% of the way to its target: objects leave the view."""
    p, t = np.asarray(camera.position, dtype=float), np.asarray(camera.target, dtype=float)
    return Camera(tuple(p + 0.6 * (t - p)), camera.target, camera.up, camera.fov_y, camera.near, camera.far)


@pytest.mark.parametrize("view", ["scene", "close"])
@pytest.mark.parametrize("shadows", ["declared", "off"])
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_culling_on_and_off_give_the_same_pixels_on_example_scenes(path, shadows, view, gl_default):
    overrides = SMALL + ["settings.light_batch=1"] + (["settings.features.shadows=false"] if shadows == "off" else [])
    scene = load_scene(path, overrides=overrides)
    camera = scene.camera if view == "scene" else close_view(scene.camera)
    try:
        on, off = render_both(scene, gl_default, set_culling, camera=camera)
    except ModuleNotFoundError as exc:  # a shadow technique not written yet
        pytest.skip(str(exc))
    assert np.array_equal(on.srgb, off.srgb)
    assert np.array_equal(on.hdr, off.hdr)  # culled work only ever added exactly 0
    # With the default (batched) lighting the light sets per draw differ: rounding only.
    scene.settings.light_batch = 8
    on, off = render_both(scene, gl_default, set_culling, camera=camera)
    assert max_rel(on.hdr, off.hdr) <= 1e-5
    assert np.abs(on.srgb.astype(int) - off.srgb).max() <= 1


CAM = {"position": [0, 0, 0], "target": [0, 0, -1], "up": [0, 1, 0], "fov_y": 60, "near": 0.5, "far": 20}


def boundary_scene():
    """Spheres and boxes exactly on, touching and just outside every frustum plane,
    and on the boundaries of a point light's sphere and a spot light's cone."""
    data = base(width=96, height=72, camera=dict(CAM), ambient=(0.05, 0.05, 0.05))
    add_material(data, "m", model="blinn-phong", diffuse=[0.7, 0.6, 0.5], shininess=16)
    add_mesh(data, "ball", primitive="sphere", radius=0.5, subdivisions=3)
    add_mesh(data, "cube", primitive="box", extents=[1, 1, 1])
    add_mesh(data, "floor", primitive="plane", size=[60, 60])
    add_object(data, "floor", "floor", "m", translation=[0, -3.0, -10])
    camera = Camera(**{k: tuple(v) if isinstance(v, list) else v for k, v in CAM.items()})
    planes = View.of(camera, (96, 72)).planes
    r = 0.5
    offsets = {"on": 0.0, "touch_out": -r, "touch_in": r, "beyond": -r - 1e-3}
    for k, plane in enumerate(planes):
        if k == 4:  # the near plane: below
            continue
        n, d = plane[:3], plane[3]
        for j, (label, off) in enumerate(offsets.items()):
            q = np.array([0.0, 0.0, -3.0 - 2.5 * j]) if k < 4 else np.array([-4.5 + 3.0 * j, 0.0, -19.0])
            centre = q - (n @ q + d - off) * n  # n . centre + d == off
            add_object(data, f"ball_p{k}_{label}", "ball", "m", translation=centre.tolist())
        # A cube whose world box touches the plane from outside (the AABB test's edge).
        e = 0.5 * np.abs(n).sum()
        q = np.array([0.0, 0.0, -14.0]) if k < 4 else np.array([7.5, 0.0, -19.0])
        centre = q - (n @ q + d + e) * n
        add_object(data, f"cube_p{k}", "cube", "m", translation=centre.tolist())
    # The near plane (z = -0.5): small balls straddling it, touching it from either side.
    for j, z in enumerate((-0.5, -0.45, -0.55)):
        add_object(data, f"nearball_{j}", "ball", "m", translation=[-0.12 + 0.12 * j, -0.1, z], scale=[0.1, 0.1, 0.1])
    # A point light's sphere: balls tangent from outside and inside, centred on it, just beyond.
    light_pos, radius = np.array([0.0, 0.5, -8.0]), 3.0
    add_light(data, "lamp", light_pos.tolist(), radius=radius, intensity=3.0, attenuation=[1, 0, 0.2])
    for j, dist in enumerate((radius + r, radius - r, radius, radius + r + 1e-3)):
        direction = np.array([math.cos(0.7 + 0.8 * j), -0.25, math.sin(0.7 + 0.8 * j)])
        direction /= np.linalg.norm(direction)
        add_object(data, f"lampball_{j}", "ball", "m", translation=(light_pos + direction * dist).tolist())
    # A spot light's cone: balls tangent to it from outside, overlapping it, just beyond,
    # and one inside its sphere but beside the cone.
    spot_pos = np.array([3.0, 2.0, -10.0])
    add_light(
        data,
        "spot",
        spot_pos.tolist(),
        type="spot",
        direction=[0, -1, 0],
        radius=8.0,
        inner_angle=20,
        outer_angle=30,
        intensity=5.0,
    )
    light = Light(
        "spot",
        "spot",
        position=spot_pos,
        direction=np.array([0.0, -1.0, 0.0]),
        radius=8.0,
        inner_angle=20,
        outer_angle=30,
    )
    theta = culling.spot_half_angle(light)
    for j, (dist, extra) in enumerate(
        ((3.0, math.asin(r / 3.0)), (4.0, math.asin(r / 4.0) - 1e-2), (5.0, math.asin(r / 5.0) + 1e-3))
    ):
        phi, az = theta + extra, 2.0 * j
        direction = np.array([math.sin(phi) * math.cos(az), -math.cos(phi), math.sin(phi) * math.sin(az)])
        add_object(data, f"spotball_{j}", "ball", "m", translation=(spot_pos + direction * dist).tolist())
    add_object(data, "besidespot", "ball", "m", translation=(spot_pos + [2.5, 0.5, 0]).tolist())
    return data


def test_culling_on_and_off_give_the_same_pixels_on_boundary_scenes(gl, make_scene):
    scene = make_scene(boundary_scene(), overrides=["settings.light_batch=1"])
    plan = build_plan(scene)
    culled = plan.culled
    assert culled["frustum"] and culled["light"], culled  # culling is exercised
    assert {"besidespot@spot", "spotball_2@spot", "lampball_3@lamp"} <= set(culled["light"])
    assert {"ball_p0_beyond", "ball_p5_beyond", "ball_p2_beyond"} <= set(culled["frustum"])
    on, off = render_both(scene, gl, set_culling)
    assert np.array_equal(on.hdr, off.hdr)
    assert np.array_equal(on.depth, off.depth)
    assert on.stats["draw_calls"] < off.stats["draw_calls"]


def test_culling_false_turns_every_test_off(make_scene):
    scene = make_scene(boundary_scene(), overrides=["settings.features.culling=false", "settings.light_batch=1"])
    plan = build_plan(scene, options=RenderOptions(shading="forward"))
    assert all(not names for names in plan.culled.values())
    assert plan.skipped_lights == []
    assert len(plan.passes_of("prepass")[0].draws) == len(scene.instances)
    for p in plan.passes_of("lighting"):
        assert len(p.draws) == len(scene.instances) and p.scissor is None


# -- the tests are conservative (sampled) ---------------------------------------------


def frustum_points(camera, aspect, count, rng, far=None):
    """Uniform points of the view frustum (NDC cube unprojected)."""
    if far is not None:
        camera = Camera(camera.position, camera.target, camera.up, camera.fov_y, camera.near, far)
    inv = np.linalg.inv(camera.projection_matrix(aspect) @ camera.view_matrix())
    ndc = rng.uniform(-1, 1, size=(count, 3))
    ndc[:, 2] = rng.uniform(-1, 1, size=count)
    h = np.c_[ndc, np.ones(count)] @ inv.T
    return h[:, :3] / h[:, 3:]


def test_shadow_caster_test_keeps_every_caster_whose_shadow_reaches_the_view():
    rng = np.random.default_rng(3)
    camera = Camera((0, 1, 0), (0, 0.5, -5), (0, 1, 0), 60, 0.5, 12)
    planes = View.of(camera, (640, 480)).planes
    points = frustum_points(camera, 4 / 3, 6000, rng)
    dropped = kept_needed = 0
    for trial in range(60):
        if trial % 3 == 2:
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            light = Light("sun", "directional", direction=u)
        else:
            light = Light(
                "lamp",
                "point",
                position=rng.uniform([-12, -3, -16], [12, 8, 6]),
                radius=float(rng.uniform(4, 20)) if trial % 3 == 0 else math.inf,
            )
        centers = rng.uniform([-14, -4, -18], [14, 8, 8], size=(40, 3))
        radii = rng.uniform(0.2, 2.0, size=40)
        keep = culling.shadow_reaches_frustum(planes, light, centers, radii)
        for c, r, k in zip(centers, radii, keep):
            if light.type == "directional":
                # Q is shadowed if the ray from Q towards the light (-u) meets the sphere.
                v = c - points
                t = np.maximum(v @ -light.direction, 0.0)
                dist = np.linalg.norm(v - t[:, None] * -light.direction, axis=1)
                needed = bool(np.any(dist <= r))
            else:
                seg = points - light.position
                length = np.linalg.norm(seg, axis=1)
                t = np.clip(((c - light.position) @ seg.T) / np.maximum(length**2, 1e-12), 0, 1)
                closest = light.position + t[:, None] * seg
                shadowed = np.linalg.norm(closest - c, axis=1) <= r
                needed = bool(np.any(shadowed & (length <= light.radius)))
            kept_needed += needed
            if needed:
                assert k, (trial, light, c, r)
            dropped += not k
    assert dropped > 100 and kept_needed > 100  # the test both keeps and culls


def test_light_volume_tests_are_conservative():
    rng = np.random.default_rng(5)
    camera = Camera((0, 1, 0), (0, 0.5, -5), (0, 1, 0), 50, 0.3, 15)
    planes = View.of(camera, (640, 480)).planes
    culled_lights = 0
    for trial in range(80):
        kind = "spot" if trial % 2 else "point"
        outer = float(rng.uniform(5, 89.9))
        axis = rng.normal(size=3)
        light = Light(
            "l",
            kind,
            position=rng.uniform([-15, -5, -25], [15, 10, 8]),
            radius=float(rng.uniform(1, 12)),
            direction=axis / np.linalg.norm(axis),
            inner_angle=outer * 0.5,
            outer_angle=outer,
        )
        # Points of the light's volume (ball, within the cone for a spot).
        samples = rng.normal(size=(20000, 3))
        samples /= np.linalg.norm(samples, axis=1, keepdims=True)
        samples *= light.radius * rng.uniform(0, 1, size=(20000, 1)) ** (1 / 3)
        if kind == "spot":
            cos = samples @ light.direction / np.maximum(np.linalg.norm(samples, axis=1), 1e-12)
            samples = samples[cos >= math.cos(math.radians(outer))]
        pts = samples + light.position
        inside = np.all(pts @ planes[:, :3].T + planes[:, 3] >= 0, axis=1)
        if inside.any():
            assert culling.light_in_frustum(planes, light), trial
            rect = light_rect(light, View.of(camera, (640, 480)))
            if rect is not None:
                clip = (
                    np.c_[pts[inside], np.ones(inside.sum())]
                    @ (camera.projection_matrix(4 / 3) @ camera.view_matrix()).T
                )
                win = (clip[:, :2] / clip[:, 3:] + 1) * 0.5 * [640, 480]
                assert np.all(win >= [rect[0], rect[1]]) and np.all(win <= [rect[0] + rect[2], rect[1] + rect[3]])
        else:
            culled_lights += not culling.light_in_frustum(planes, light)
        # Object spheres that hold a point of the volume are lit.
        centers = rng.uniform(-1, 1, size=(30, 3)) * light.radius * 1.5 + light.position
        radii = rng.uniform(0.1, 1.5, size=30)
        reach = culling.volume_reaches(culling.light_volume(light), centers, radii)
        for c, r, hit in zip(centers, radii, reach):
            if np.any(np.linalg.norm(pts - c, axis=1) <= r):
                assert hit
    assert culled_lights > 5


def test_spot_lights_are_bounded_by_their_cone():
    light = Light(
        "s",
        "spot",
        position=np.zeros(3),
        direction=np.array([0.0, -1.0, 0.0]),
        radius=10.0,
        inner_angle=20,
        outer_angle=30,
    )
    theta = culling.spot_half_angle(light)
    reaches = lambda c, r: culling.light_reaches(light, np.asarray(c, dtype=float), r)
    assert reaches([0, -5, 0], 0.5)  # on the axis
    assert not reaches([0, 5, 0], 1.0)  # behind: inside the sphere, not the cone
    assert not reaches([5, -1, 0], 1.0)  # beside the cone
    assert reaches([0, 0.3, 0], 0.5)  # round the apex
    for dist in (2.0, 6.0):  # tangent to the cone, from outside
        phi = theta + math.asin(0.5 / dist)
        c = [dist * math.sin(phi), -dist * math.cos(phi), 0]
        assert reaches(c, 0.5)
        phi += 1e-3
        assert not reaches([dist * math.sin(phi), -dist * math.cos(phi), 0], 0.5)
    assert not reaches([0, -10.6, 0], 0.5) and reaches([0, -10.4, 0], 0.5)  # the range


# -- plans: a feature's passes and variants, and without it ----------------------------


def shadow_scene(light_type="point", shadows="none", normal_map=False, **light):
    data = base(width=96, height=72, camera={"position": [0, 4, 6], "target": [0, 0, 0], "fov_y": 50})
    data["textures"]["h"] = {"procedural": "bricks-height", "size": 64}
    add_material(data, "m", model="blinn-phong", **({"height_map": "h"} if normal_map else {}))
    add_mesh(data, "floor", primitive="plane", size=[10, 10])
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_object(data, "floor", "floor", "m")
    add_object(data, "box", "box", "m", translation=[0, 0.5, 0])
    if light_type == "directional":
        add_light(data, "light", type="directional", direction=[-0.3, -1, -0.2], shadows=shadows, **light)
    elif light_type == "spot":
        add_light(data, "light", (0, 4, 0), type="spot", direction=[0, -1, 0], shadows=shadows, radius=12, **light)
    else:
        add_light(data, "light", (1, 3, 1), shadows=shadows, radius=12, **light)
    return data


def pass_kinds(plan):
    return [p.kind for p in plan.passes]


def defines(plan):
    return {name for v in plan.variants() for name, _ in v.defines}


def test_no_shadow_pass_without_shadows(make_scene):
    for light_type in ("point", "spot", "directional"):
        plan = build_plan(make_scene(shadow_scene(light_type)), options=RenderOptions(shading="forward"))
        assert pass_kinds(plan) == ["prepass", "lighting", "resolve"]
        assert not {d for d in defines(plan) if "SHADOW" in d}


def test_shadow_volumes_plan_a_stencil_pass_only_for_their_light(make_scene):
    data = shadow_scene("point", "volume")
    add_light(data, "fill", (-2, 3, 1), radius=12)
    plan = build_plan(make_scene(data))
    kinds = pass_kinds(plan)
    assert kinds.count("stencil_volumes") == 1 and "shadow_map" not in kinds
    volume_pass = plan.passes_of("stencil_volumes")[0]
    lighting = plan.passes[kinds.index("stencil_volumes") + 1]
    assert lighting.kind == "lighting" and lighting.lights == volume_pass.lights
    assert plan.lights["fill"].shadows == "none" and plan.lights["light"].shadows == "volume"
    plan = build_plan(make_scene(shadow_scene("point", "none")))
    assert "stencil_volumes" not in pass_kinds(plan)


@pytest.mark.parametrize(
    "light_type, kind, define",
    [("point", "cube", "SHADOW_CUBE"), ("spot", "spot", "SHADOW_SPOT"), ("directional", "cascades", "SHADOW_CASCADES")],
)
def test_shadow_maps_plan_their_map_only_where_asked(make_scene, light_type, kind, define):
    extra = {"shadow_map": {"cascades": 3}} if light_type == "directional" else {}
    plan = build_plan(make_scene(shadow_scene(light_type, "map", **extra)))
    maps = plan.passes_of("shadow_map")
    assert len(maps) == 1 and maps[0].views.kind == kind
    assert {define, "HAS_SHADOW_MAP"} <= defines(plan)
    other_kinds = {"cube", "spot", "cascades"} - {kind}
    assert not any(p.views.kind in other_kinds for p in plan.passes if isinstance(p, ShadowMapPass))
    plan = build_plan(make_scene(shadow_scene(light_type, "none")))
    assert "shadow_map" not in pass_kinds(plan)
    assert not {"HAS_SHADOW_MAP", "SHADOW_CUBE", "SHADOW_SPOT", "SHADOW_CASCADES"} & defines(plan)


def test_normal_map_variants_only_with_normal_maps(make_scene):
    with_map = defines(build_plan(make_scene(shadow_scene(normal_map=True))))
    assert "HAS_NORMAL_MAP" in with_map
    for data, overrides in (
        (shadow_scene(normal_map=False), []),
        (shadow_scene(normal_map=True), ["settings.features.texturing=texture"]),
    ):
        found = defines(build_plan(make_scene(data, overrides=overrides)))
        assert not {"HAS_NORMAL_MAP", "HAS_TANGENT", "HAS_UV"} & found


# -- a feature nothing uses submits the same draws as the scene without it -------------


def test_shadowed_light_that_reaches_no_object_changes_nothing(gl_default, make_scene):
    methods = ["volume", "map"]
    plain = make_scene(shadow_scene("point", "none"))
    for method in methods + ["none"]:
        data = shadow_scene("point", "none")
        # In view, but its sphere holds only a box outside the view.
        add_light(data, "far away", (12, 3, -20), radius=9, shadows=method)
        data["nodes"].append({"name": "far box", "mesh": "box", "material": "m", "translation": [20, 3, -20]})
        scene = make_scene(data)
        plan = build_plan(scene)
        assert "far away" in plan.skipped_lights
        assert signature(plan, scene) == signature(build_plan(plain), plain)
    with Renderer(scene, context=gl_default) as r:
        a = r.render()
    with Renderer(plain, context=gl_default) as r:
        b = r.render()
    assert (a.stats["draw_calls"], a.stats["triangles"]) == (b.stats["draw_calls"], b.stats["triangles"])
    assert np.array_equal(a.hdr, b.hdr)


@pytest.mark.parametrize("method", ["volume", "map"])
def test_shadowed_light_without_casters_plans_no_shadow_pass(make_scene, method):
    data = shadow_scene("point", method)
    for node in data["nodes"]:
        if "mesh" in node:
            node["cast_shadows"] = False
    scene = make_scene(data)
    plain = make_scene(shadow_scene("point", "none"))
    plan = build_plan(scene)
    assert plan.lights["light"].shadows == "none" and plan.lights["light"].declared_shadows == method
    assert signature(plan, scene) == signature(build_plan(plain), plain)


def test_normal_map_on_a_culled_object_changes_nothing(gl_default, make_scene):
    def scene_with(normal_map):
        data = shadow_scene("point", "none")
        add_mesh(data, "ball", primitive="sphere", radius=0.5, subdivisions=3)
        add_material(data, "bumpy", model="blinn-phong", **({"height_map": "h"} if normal_map else {}))
        add_object(data, "behind", "ball", "bumpy", translation=[0, 5, 12])  # behind the camera
        return make_scene(data)

    bumpy, plain = scene_with(True), scene_with(False)
    plan = build_plan(bumpy)
    assert plan.culled["frustum"] == ["behind"]
    assert signature(plan, bumpy) == signature(build_plan(plain), plain)
    assert "HAS_NORMAL_MAP" not in defines(plan)
    with Renderer(bumpy, context=gl_default) as r:
        a = r.render()
        assert "in_tangent" not in getattr(r.gpu_meshes["ball"], "_buffers", {})  # no tangents uploaded
    with Renderer(plain, context=gl_default) as r:
        b = r.render()
    assert (a.stats["draw_calls"], a.stats["triangles"]) == (b.stats["draw_calls"], b.stats["triangles"])
    assert np.array_equal(a.hdr, b.hdr)


# -- batched lighting == per-light ---------------------------------------------------


def many_lights_scene():
    data = base(
        width=96,
        height=72,
        camera={"position": [0, 3, 7], "target": [0, 0, 0], "fov_y": 55},
        ambient=(0.02, 0.02, 0.02),
    )
    data["textures"]["h"] = {"procedural": "bricks-height", "size": 64}
    data["textures"]["d"] = {"procedural": "checker", "size": 64}
    materials = {
        "lam": {"model": "lambert"},
        "bp": {"model": "blinn-phong", "shininess": 64},
        "ct": {"model": "cook-torrance", "roughness": 0.3},
        "tex": {"model": "phong", "diffuse_map": "d", "height_map": "h"},
        "gouraud": {"model": "phong", "shading": "vertex"},
        "flat": {"model": "blinn-phong", "shading": "flat"},
    }
    for name, values in materials.items():
        add_material(data, name, **values)
    add_mesh(data, "floor", primitive="plane", size=[12, 12], subdivisions=4)
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_object(data, "floor", "floor", "tex")
    for j, name in enumerate(materials):
        add_object(data, f"ball_{name}", "ball", name, translation=[-3.75 + 1.5 * j, 0.6, 0])
    add_light(data, "sun", type="directional", direction=[-0.3, -1, -0.4], intensity=0.4)
    add_light(
        data,
        "spot",
        (0, 4, 1),
        type="spot",
        direction=[0, -1, -0.2],
        radius=9,
        inner_angle=20,
        outer_angle=35,
        intensity=3,
    )
    add_light(data, "wide", (3, 3, 3), intensity=1.5)  # unbounded
    for j in range(5):
        add_light(
            data,
            f"lamp{j}",
            (-4 + 2 * j, 1.5, 1.2),
            radius=2.5 + 0.5 * j,
            intensity=2.0,
            color=[1.0, 0.5 + 0.1 * j, 0.3],
            attenuation=[1, 0.3, 0.5],
        )
    return data


@pytest.mark.parametrize("mode", ["always", "auto"])
def test_batched_lights_give_the_per_light_image(gl, make_scene, mode):
    scene = make_scene(many_lights_scene())

    def batching(scene, per_light):
        scene.settings.light_batch = 1 if per_light else 4

    per_light, batched = render_both(scene, gl, batching, options=RenderOptions(batching=mode, shading="forward"))
    lighting = lambda f: [p for p in f.plan.passes if p.kind == "lighting"]
    assert len(lighting(per_light)) == 8
    if mode == "always":
        assert len(lighting(batched)) == 2 and max(len(p.lights) for p in lighting(batched)) == 4
    assert max_rel(batched.hdr, per_light.hdr) <= 1e-5
    assert np.abs(batched.srgb.astype(int) - per_light.srgb).max() <= 1


def test_batched_draws_evaluate_only_the_lights_that_reach_them(make_scene):
    scene = make_scene(many_lights_scene(), overrides=["settings.light_batch=8"])
    plan = build_plan(scene, options=RenderOptions(batching="always"))
    (batch,) = plan.passes_of("lighting")
    assert len(batch.lights) == 8
    for draw in batch.draws:
        inst = scene.instances[draw.instance]
        reaching = [
            i for i in batch.lights if culling.light_reaches(scene.lights[i], inst.sphere_center, inst.sphere_radius)
        ]
        if ("SHADING_VERTEX", 1) in draw.variant.defines:  # Gouraud: one draw per light
            assert len(draw.lights) == 1 and draw.lights[0] in reaching
        else:
            assert list(draw.lights) == reaching
            assert dict(draw.variant.defines)["LIGHT_COUNT"] == len(reaching)


def test_auto_batching_keeps_small_far_apart_lights_in_their_own_passes(make_scene):
    data = base(width=160, height=120, camera={"position": [0, 14, 9], "target": [0, 0, 0], "fov_y": 60})
    add_material(data, "m")
    add_mesh(data, "floor", primitive="plane", size=[30, 30])
    add_object(data, "floor", "floor", "m")
    # Two small lamps in opposite corners of the view (their union: the whole view), two wide lights.
    add_light(data, "lamp0", (-6, 1.0, -4), radius=2.0)
    add_light(data, "lamp1", (6, 1.0, 4), radius=2.0)
    add_light(data, "sky", (0, 20, 0))
    add_light(data, "sky2", (5, 20, 0))
    plan = build_plan(make_scene(data))
    passes = {p.name: p for p in plan.passes_of("lighting")}
    assert "lighting: sky + sky2" in passes, list(passes)
    for j in range(2):
        assert f"lighting: lamp{j}" in passes and passes[f"lighting: lamp{j}"].scissor is not None


# -- counters against hand-counted scenes --------------------------------------------


def counted_scene():
    data = base(width=96, height=72, camera={"position": [0, 0, 6], "target": [0, 0, 0], "fov_y": 50})
    add_material(data, "m")
    add_mesh(data, "cube", primitive="box", extents=[1, 1, 1])  # 12 triangles
    add_mesh(data, "card", primitive="plane", size=[1, 1])  # 2 triangles
    add_object(data, "a", "cube", "m", translation=[-1.5, 0, 0])  # visible, near the lamp
    add_object(data, "b", "cube", "m", translation=[0, 0, 10])  # behind the camera
    add_object(data, "c", "card", "m", translation=[1.5, 0, 0], rotation=[90, 0, 0])  # visible, away from the lamp
    add_object(data, "d", "cube", "m", translation=[30, 0, 0])  # far off to the side
    # A thin wide plate above the view: its sphere meets the frustum, its box does not.
    add_mesh(data, "plate", primitive="box", extents=[8, 0.02, 8])
    add_object(data, "plate", "plate", "m", translation=[0, 7.0, -2])
    add_light(data, "lamp", (-1.5, 1.5, 1), radius=1.5)  # reaches a only
    add_light(data, "sun", type="directional", direction=[0, -0.5, -1])
    add_light(data, "gone", (0, 0, 30), radius=3.0)  # behind the camera
    return data


def test_counters_match_a_hand_counted_scene(gl_default, make_scene):
    scene = make_scene(counted_scene(), overrides=["settings.light_batch=1"])
    plan = build_plan(scene, options=RenderOptions(aabb_culling=True, shading="forward"))
    assert plan.culled["frustum"] == ["b", "d"] and plan.culled["aabb"] == ["plate"]
    assert plan.culled["light"] == ["c@lamp"] and plan.skipped_lights == ["gone"]
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="forward")) as r:
        stats = r.render(timing=True).stats
    # prepass a, c; lamp: a; sun: a, c; resolve: 1 (fullscreen triangle)
    assert stats["passes"] == ["depth + ambient", "lighting: lamp", "lighting: sun", "resolve"]
    assert stats["passes_run"] == 4
    assert stats["draw_calls"] == 2 + 1 + 2 + 1
    assert stats["triangles"] == (12 + 2) + 12 + (12 + 2)
    assert stats["culled"] == {"frustum": 2, "aabb": 1, "light": 1, "shadow_caster": 0}
    assert stats["lights_skipped"] == ["gone"]
    assert stats["lights"]["gone"]["skipped"] == "outside the view frustum"
    lamp = stats["lights"]["lamp"]
    assert lamp["shadows"] == "none" and lamp["lit_objects"] == 1
    assert 0 < lamp["scissor_px"] < 96 * 72 * 0.6 and stats["lights"]["sun"]["scissor_px"] == 96 * 72
    per_pass = stats["pass_stats"]
    assert [p["draw_calls"] for p in per_pass] == [2, 1, 2, 1]
    assert [p["triangles"] for p in per_pass] == [14, 12, 14, 0]
    assert all(p["wall_ms"] >= p["cpu_ms"] >= 0 and p["gpu_ms"] >= 0 for p in per_pass)
    assert stats["cpu_ms"] >= stats["wall_ms"] > 0

    scene.settings.light_batch = 8
    with Renderer(scene, context=gl_default, options=RenderOptions(batching="always", shading="forward")) as r:
        stats = r.render().stats
    # prepass a, c; one pass for lamp + sun: a (both lights), c (sun); resolve
    assert stats["passes"] == ["depth + ambient", "lighting: lamp + sun", "resolve"]
    assert stats["draw_calls"] == 2 + 2 + 1 and stats["triangles"] == 14 + 14
    assert "wall_ms" not in stats and "gpu_ms" not in stats["pass_stats"][0]


def test_module_light_stats_are_merged_not_overwritten():
    stats = {"lights": {"lamp": {"method": "z-fail", "scissor_area": 10}}}
    merge_light_stats(stats, {"lamp": {"shadows": "volume", "scissor_px": 10}, "sun": {"shadows": "none"}})
    assert stats["lights"] == {
        "lamp": {"method": "z-fail", "scissor_area": 10, "shadows": "volume", "scissor_px": 10},
        "sun": {"shadows": "none"},
    }


def test_shadow_technique_stats_sit_beside_the_plans(gl_default, make_scene):
    scene = make_scene(shadow_scene("point", "volume"))
    with Renderer(scene, context=gl_default) as r:
        entry = r.render().stats["lights"]["light"]
    assert entry["shadows"] == "volume" and "scissor_px" in entry and "lit_objects" in entry
    assert len(entry) > 7  # the shadow module's own entries are there too


# -- the CLI ------------------------------------------------------------------------


def test_plan_cli_prints_the_plan(tmp_path, capsys):
    path = tmp_path / "counted.json"
    path.write_text(json.dumps(counted_scene()))
    assert main(["plan", str(path), "--set", "settings.light_batch=1", "--shading", "forward"]) == 0
    out = capsys.readouterr().out
    for text in (
        "frame plan: counted.json",
        "4 passes",
        "lighting: lamp",
        "lighting: sun",
        "prepass",
        "culled (frustum, 2): b, d",
        "lights skipped: gone (outside the view frustum)",
        "scissor",
    ):
        assert text in out, text
    assert main(["plan", str(path), "--json", "--shading", "forward"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["culled"]["frustum"] == ["b", "d"] and data["skipped_lights"] == ["gone"]
    assert data["lights"]["lamp"]["lit"] == ["a"] and data["totals"]["draws"] == len(
        [d for p in data["passes"] for d in p["draws"]]
    )
    assert [p["kind"] for p in data["passes"]][0] == "prepass"


def test_render_stats_cli_prints_the_counters(tmp_path, capsys):
    path = tmp_path / "counted.json"
    path.write_text(json.dumps(counted_scene()))
    assert (
        main(["render", str(path), "-o", str(tmp_path / "out.png"), "--stats", "--set", "settings.light_batch=1"]) == 0
    )
    out = capsys.readouterr().out
    for text in (
        "passes run 4",
        "draw calls 6",
        "triangles 40",
        "frustum 2",
        "lights skipped: gone",
        "light lamp: point, shadows none",
        "wall ms",
        "lighting: sun",
    ):
        assert text in out, text
