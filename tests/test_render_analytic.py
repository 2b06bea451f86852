"""Rendered images against closed-form images computed in numpy (glrender.reference).

Tolerances: sRGB 8-bit within 2/255, outside a one-pixel band around
silhouettes (where coverage differs between a tessellated mesh and the
analytic surface).
"""

import numpy as np

from glrender import reference as ref
from glrender.renderer import Renderer
from scenes import add_light, add_material, add_mesh, add_object, base, sphere_scene

SUN = {"type": "directional", "direction": [-0.4, -0.5, -0.75], "color": [1.0, 0.95, 0.9], "intensity": 1.1}


def render(scene, gl, **kw):
    with Renderer(scene, context=gl) as renderer:
        return renderer.render(**kw)


def analytic_sphere(scene, center=(0, 0, 0), radius=1.0):
    w, h = scene.settings.width, scene.settings.height
    origins, dirs = ref.camera_rays(scene.camera, w, h)
    t = ref.intersect_sphere(origins, dirs, center, radius)
    hit = np.isfinite(t)
    position = origins + dirs * np.where(hit, t, 0.0)[..., None]
    normal = (position - np.asarray(center)) / radius
    return hit, position, normal


def shade_lights(scene, material, position, normal, hit):
    V = ref._normalize(np.asarray(scene.camera.position) - position)
    color = np.asarray(scene.settings.ambient) * np.asarray(material.diffuse) + np.asarray(material.emissive)
    color = np.broadcast_to(color, position.shape).copy()
    for light in scene.lights:
        L, scale = ref.light_vectors(light, position, normal)
        color += np.asarray(light.color) * scale[..., None] * ref.brdf_term(material.model, normal, L, V, material)
    color[~hit] = scene.settings.background
    return color


def floor_scene(width, height, camera, size, gray):
    data = base(width=width, height=height, camera=camera)
    add_material(data, "floor", diffuse=[gray] * 3)
    add_mesh(data, "floor", primitive="plane", size=[size, size])
    add_object(data, "floor", "floor", "floor")
    return data


def analytic_floor(scene, size):
    """Ray-plane hits of the floor instance and their closed-form shading."""
    origins, dirs = ref.camera_rays(scene.camera, scene.settings.width, scene.settings.height)
    t = ref.intersect_plane(origins, dirs, None, None, world=scene.instances[0].world, size=[size, size])
    hit = np.isfinite(t)
    position = origins + dirs * np.where(hit, t, 0.0)[..., None]
    normal = np.broadcast_to([0.0, 1.0, 0.0], position.shape)
    return hit, position, shade_lights(scene, scene.materials["floor"], position, normal, hit)


def compare_srgb(image, expected_linear, hit, band=1):
    expected = ref.to_srgb8(expected_linear).astype(int)
    keep = ~ref.edge_band(hit, band)
    return np.abs(image.astype(int) - expected)[keep].max()


def test_lambert_sphere_under_directional_light(gl, make_scene):
    scene = make_scene(sphere_scene({"diffuse": [0.9, 0.6, 0.3]}, [SUN], ambient=(0.05, 0.05, 0.05)))
    frame = render(scene, gl)
    hit, position, normal = analytic_sphere(scene)
    expected = shade_lights(scene, scene.materials["m"], position, normal, hit)
    assert hit.sum() > 1000
    assert compare_srgb(frame.srgb, expected, hit) <= 2


def test_plane_under_point_light_with_attenuation(gl, make_scene):
    data = floor_scene(120, 90, {"position": [0, 3, 4], "target": [0, 0, 0], "fov_y": 60}, 6, 0.7)
    add_light(
        data, "lamp", (0.5, 1.5, -0.3), color=[1.0, 0.8, 0.6], intensity=3.0, radius=4.0, attenuation=[1.0, 0.3, 0.8]
    )
    scene = make_scene(data)
    frame = render(scene, gl)
    hit, position, expected = analytic_floor(scene, 6)
    # The light's radius window cuts the lit disc off inside the image: both sides are tested.
    L, scale = ref.light_vectors(scene.lights[0], position)
    assert (hit & (scale == 0)).any() and (hit & (scale > 0.5)).any()
    assert compare_srgb(frame.srgb, expected, hit) <= 2


def test_spot_light_cone_matches_smoothstep(gl_default, make_scene):
    data = floor_scene(100, 100, {"position": [0, 5, 0.01], "target": [0, 0, 0], "fov_y": 70}, 8, 0.8)
    add_light(
        data,
        "spot",
        (0, 2, 0),
        type="spot",
        direction=[0.3, -1, 0],
        inner_angle=20,
        outer_angle=35,
        intensity=4.0,
        radius=10,
        attenuation=[1, 0, 0.2],
    )
    scene = make_scene(data)
    frame = render(scene, gl_default)
    hit, _, expected = analytic_floor(scene, 8)
    assert compare_srgb(frame.srgb, expected, hit) <= 2
    assert (expected[hit].max(axis=-1) == 0).any()  # outside the cone is really dark


def test_lights_are_additive_in_hdr(gl, make_scene):
    lights = [
        SUN,
        {
            "type": "point",
            "translation": [1.5, 1.0, 2.0],
            "color": [0.2, 0.5, 1.0],
            "intensity": 4.0,
            "attenuation": [1, 0, 1],
        },
    ]
    material = {"model": "blinn-phong", "diffuse": [0.6, 0.6, 0.6], "specular": [0.4, 0.4, 0.4], "shininess": 24}
    frames = {}
    for key, chosen in {"ab": lights, "a": lights[:1], "b": lights[1:], "none": []}.items():
        scene = make_scene(sphere_scene(material, chosen, subdivisions=4, ambient=(0.1, 0.1, 0.1)))
        frames[key] = render(scene, gl).hdr
    combined = frames["a"] + frames["b"] - frames["none"]
    assert frames["a"].max() > 0.3 and frames["b"].max() > 0.3
    np.testing.assert_allclose(frames["ab"], combined, rtol=1e-5, atol=1e-5)


def test_pixel_shading_beats_vertex_shading_on_a_coarse_sphere(gl_default, make_scene):
    light = {"type": "point", "translation": [2.0, 2.0, 3.0], "intensity": 2.0}
    errors = {}
    for shading in ("pixel", "vertex"):
        material = {
            "model": "blinn-phong",
            "shading": shading,
            "diffuse": [0.5, 0.5, 0.5],
            "specular": [0.8, 0.8, 0.8],
            "shininess": 40,
        }
        scene = make_scene(sphere_scene(material, [light], subdivisions=2, width=128, height=128))
        frame = render(scene, gl_default)
        hit, position, normal = analytic_sphere(scene)
        expected = shade_lights(scene, scene.materials["m"], position, normal, hit)
        covered = hit & (frame.depth < 1.0)
        keep = covered & ~ref.edge_band(covered, 2)
        errors[shading] = np.abs(frame.hdr - expected)[keep].mean()
    # A 16-segment sphere: per-pixel normals are interpolated across big facets but the
    # highlight is evaluated everywhere; Gouraud misses its peak between vertices.
    assert errors["pixel"] < 0.02
    assert errors["vertex"] > 3 * errors["pixel"]


def test_flat_shading_uses_the_face_normal(gl_default, make_scene):
    material = {"model": "lambert", "shading": "flat", "diffuse": [0.8, 0.8, 0.8]}
    scene = make_scene(sphere_scene(material, [SUN], subdivisions=2, width=128, height=128))
    frame = render(scene, gl_default)
    hit = ref.raycast_instances(scene, 128, 128)
    expected = ref.shade(scene, hit)
    covered = (hit["instance"] >= 0) & (frame.depth < 1)
    keep = covered & ~ref.edge_band(hit.get("face", covered), 1)
    assert np.abs(frame.srgb.astype(int) - ref.to_srgb8(expected).astype(int))[keep].max() <= 2


def test_huge_coordinate_offsets_render_like_the_origin(gl_default, make_scene):
    light = {"type": "point", "translation": [2.0, 2.0, 3.0], "intensity": 3.0, "attenuation": [1, 0, 0.1]}
    material = {"model": "blinn-phong", "diffuse": [0.7, 0.4, 0.2], "shininess": 50}
    near = sphere_scene(material, [light], subdivisions=4)
    far = sphere_scene(material, [dict(light, translation=[2.0 + 1e6, 2.0, 3.0 - 2e6])], subdivisions=4)
    far["nodes"][0]["translation"] = [1e6, 0.0, -2e6]
    far["camera"]["position"] = [1e6, 0.0, 4.0 - 2e6]
    far["camera"]["target"] = [1e6, 0.0, -2e6]
    a = render(make_scene(near), gl_default)
    b = render(make_scene(far), gl_default)
    assert np.isfinite(b.hdr).all()
    assert np.abs(a.srgb.astype(int) - b.srgb.astype(int)).max() <= 2


def test_msaa_smooths_edges_and_keeps_interiors(gl_default, make_scene):
    material = {"diffuse": [1.0, 1.0, 1.0]}
    one = render(make_scene(sphere_scene(material, [SUN], subdivisions=4)), gl_default)
    four = render(make_scene(sphere_scene(material, [SUN], subdivisions=4, samples=4)), gl_default)
    hit = one.depth < 1.0
    band = ref.edge_band(hit, 1)
    interior = hit & ~band
    # Inside, pixels split by an internal triangle edge average two shading points.
    difference = np.abs(one.hdr - four.hdr)[interior]
    assert difference.mean() < 2e-4 and difference.max() < 1e-2
    # Edge pixels of the 4x image take fractional coverage: values strictly between.
    gray = four.hdr[..., 0][band]
    partial = (gray > 0.02) & (gray < 0.98 * one.hdr[..., 0][band].max())
    assert partial.sum() > 0.3 * band.sum() * 0.5
