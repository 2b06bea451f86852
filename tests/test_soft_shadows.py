"""Soft shadows against the physical reference (glrender/soft_shadow_reference.py),
shadow-map bias edge shift, and the shadow terminator.

Profiles: a card 2 m above a floor, its straight edge along z under the light
(4 m up; the sun: tan(angular radius) = radius / 4 m). A low camera looks at the
floor under the card; pixels are binned by their world x on the floor and the
bins' mean visibility (shadows on / off) is the GPU profile. The reference
integrates the visible fraction of the light at the bin centres with the CPU
ray caster.
"""

import functools
import math

import numpy as np
import pytest

from glrender import geometry, shadow_map_views, terminator
from glrender import reference as ref
from glrender import soft_shadow_reference as ssr
from glrender.bench import study_penumbra, study_penumbra_report
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from scenes import add_light, add_material, add_mesh, add_object, base

LIGHT_HEIGHT, CARD_HEIGHT = 4.0, 2.0


def card_light(kind, radius, **shadow_map):
    """A light over the card's edge (x = 0) whose physical size is `radius` at 4 m."""
    if kind == "spot":
        light = {"type": "spot", "translation": [0, 4, 0], "direction": [0, -1, 0]}
        light.update(outer_angle=50, inner_angle=45)
    elif kind == "point":
        light = {"type": "point", "translation": [0, 4, 0]}
    else:
        light = {"type": "directional", "direction": [0, -1, 0]}
        radius = radius / LIGHT_HEIGHT
    return dict(light, shadows="map", shadow_map={"filter": "pcss", "light_size": radius, **shadow_map})


def card_scene(light, span, width=128, height=48, camera=None, at=0.0):
    """Floor, and a card over x < at / 2 at 2 m (its shadow's edge at x = at); the camera
    sees x in [at - span, at + span] on the floor."""
    fov = math.degrees(2 * math.atan(span / 5.0 * height / width))
    data = base(
        width=width,
        height=height,
        camera=camera or {"position": [at, 1.0, 5.0], "target": [at, 0, 0], "fov_y": fov, "near": 0.1, "far": 50},
    )
    add_material(data, "m")
    add_mesh(data, "floor", primitive="plane", size=[6 + 2 * abs(at), 6 + 2 * abs(at)])
    add_mesh(data, "card", primitive="plane", size=[3, 6])
    add_object(data, "floor", "floor", "m")
    add_object(data, "card", "card", "m", translation=[at / 2 - 1.5, CARD_HEIGHT, 0.0])
    light = dict(light)
    add_light(data, "light", light.pop("translation", (0, 0, 0)), **light)
    return data


def shadowed_and_plain(scene, gl, options=None):
    """The frame as the scene is, and the same with light 0's shadows off."""
    light = scene.lights[0]
    method = light.shadows
    with Renderer(scene, context=gl, options=options) as renderer:
        shadowed = renderer.render()
        light.shadows = "none"
        plain = renderer.render()
        light.shadows = method
    return shadowed, plain


def visibility(scene, gl, options=None):
    """GPU visibility of light 0 (H, W), NaN where it adds nothing, and the shadowed frame."""
    shadowed, plain = shadowed_and_plain(scene, gl, options)
    lit = plain.hdr.mean(axis=-1)
    return np.where(lit > 1e-7, shadowed.hdr.mean(axis=-1) / np.maximum(lit, 1e-30), np.nan), shadowed


def floor_points(scene):
    """World points of the floor (y = 0) at every pixel, and where the floor is seen."""
    origins, dirs = ref.camera_rays(scene.camera, scene.settings.width, scene.settings.height)
    t = ref.intersect_plane(origins, dirs, [0, 0, 0], [0, 1, 0])
    return origins + np.where(np.isfinite(t), t, 0.0)[..., None] * dirs, np.isfinite(t)


def gpu_profile(scene, gl, span, bins=64, at=0.0):
    """(bin centres in x, mean visibility, mean z of the pixels) over at +- span."""
    vis, _ = visibility(scene, gl)
    points, seen = floor_points(scene)
    keep = seen & np.isfinite(vis)
    edges = np.linspace(at - span, at + span, bins + 1)
    index = np.digitize(points[..., 0][keep], edges) - 1
    inside = (index >= 0) & (index < bins)
    total = np.bincount(index[inside], vis[keep][inside], bins)
    count = np.bincount(index[inside], None, bins)
    assert count.min() > 0
    return 0.5 * (edges[1:] + edges[:-1]), total / count, float(points[..., 2][keep].mean())


def span_of(kind, radius):
    return 2.5 * radius if kind != "directional" else 1.5 * radius


@functools.cache
def reference_width(kind, radius, z):
    """10-90% width of the reference profile (the geometry does not depend on the map)."""
    span = span_of(kind, radius)
    scene = load_scene(None, data=card_scene(card_light(kind, radius), span))
    x = np.linspace(-span, span, 64)
    points = np.stack([x, np.zeros_like(x), np.full_like(x, z)], -1)
    v = ssr.visible_fraction(scene, scene.lights[0], points, np.tile([0.0, 1.0, 0.0], (len(x), 1)))
    return ssr.penumbra_width(x, v)


# ---------------------------------------------------------------- the reference itself


@pytest.mark.parametrize("kind", ["spot", "point", "directional"])
def test_reference_matches_the_analytic_disc_edge(make_scene, kind):
    # A disc light parallel to the floor behind a straight edge: the visible fraction is the
    # disc's area beyond a chord (similar triangles); a sphere differs from it by its tilt.
    radius = 0.3
    scene = make_scene(card_scene(card_light(kind, radius), 1.0))
    full = 2.0 * radius * CARD_HEIGHT / (LIGHT_HEIGHT - CARD_HEIGHT)  # the penumbra's full width
    if kind == "directional":
        full = 2.0 * radius / LIGHT_HEIGHT * CARD_HEIGHT
    x = np.linspace(-0.8 * full, 0.8 * full, 81)
    points = np.stack([x, np.zeros_like(x), np.zeros_like(x)], -1)
    v = ssr.visible_fraction(scene, scene.lights[0], points, np.tile([0.0, 1.0, 0.0], (len(x), 1)))
    analytic = ssr.disc_edge_fraction(-2.0 * x / full)
    assert np.abs(v - analytic).max() < (0.03 if kind == "point" else 0.015)
    expected = ssr.card_penumbra_width(radius, LIGHT_HEIGHT, CARD_HEIGHT) / (2.0 if kind == "directional" else 1.0)
    assert abs(ssr.penumbra_width(x, v) / expected - 1.0) < 0.02
    assert abs(ssr.penumbra_width(x, analytic) / expected - 1.0) < 0.002


def test_reference_sees_no_light_behind_a_wall_and_all_of_it_in_the_open(make_scene):
    scene = make_scene(card_scene(card_light("point", 0.2), 1.0))
    points = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])  # under the card, in the open
    v = ssr.visible_fraction(scene, scene.lights[0], points, np.tile([0.0, 1.0, 0.0], (2, 1)))
    assert v[0] == 0.0 and v[1] == 1.0


# ---------------------------------------------------------------- PCSS against it


@pytest.mark.parametrize("size", [512, 1024, 2048])
@pytest.mark.parametrize("kind", ["spot", "point", "directional"])
def test_pcss_penumbra_width_matches_the_physical_light(gl_default, make_scene, kind, size):
    for radius in (0.05, 0.2, 0.5):
        span = span_of(kind, radius)
        scene = make_scene(card_scene(card_light(kind, radius, size=size), span))
        x, v, z = gpu_profile(scene, gl_default, span)
        expected = reference_width(kind, radius, round(z, 2))
        width = ssr.penumbra_width(x, v)
        assert abs(width / expected - 1.0) < 0.1, (radius, width, expected)
        assert v[:4].max() < 0.02 and v[-4:].min() > 0.98  # umbra and full light at the ends


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_pcss_penumbra_width_off_the_map_axis(gl_default, make_scene, kind):
    # 40 degrees off the cube face's (spot's) axis: a sphere light's disc is perpendicular to
    # the ray, so its penumbra stretches away from the face's centre; a spot's disc does not.
    radius, at, span = 0.3, 4.0 * math.tan(math.radians(40.0)), 1.05
    light = card_light(kind, radius, size=1024)
    if kind == "spot":
        light.update(outer_angle=60, inner_angle=55)
    scene = make_scene(card_scene(light, span, at=at))
    x, v, z = gpu_profile(scene, gl_default, span, at=at)
    xr = np.linspace(at - span, at + span, 64)
    points = np.stack([xr, np.zeros_like(xr), np.full_like(xr, z)], -1)
    vr = ssr.visible_fraction(scene, scene.lights[0], points, np.tile([0.0, 1.0, 0.0], (len(xr), 1)))
    assert abs(ssr.penumbra_width(x, v) / ssr.penumbra_width(xr, vr) - 1.0) < 0.05


def test_poisson_footprint_is_its_documented_radius(gl_default, make_scene):
    # POISSON_RADIUS 2 texels of unit-disc taps, each a bilinear tap (a 1-texel ramp at an
    # edge): the profile of a hard edge is the disc's chord fraction convolved with the ramp.
    light = dict(card_light("directional", 0.0001, filter="poisson", size=512))
    scene = make_scene(card_scene(light, 0.15))  # 8 texels each side
    x, v, _ = gpu_profile(scene, gl_default, 0.15, bins=96)
    _, frame = visibility(scene, gl_default)
    texel = frame.stats["lights"]["light"]["cascade_texel"][0]
    u = np.linspace(-6.0, 6.0, 1201)  # texels
    ramp = np.linspace(-0.5, 0.5, 101)
    model = ssr.disc_edge_fraction(-(u[:, None] + ramp[None, :]) / 2.0).mean(axis=1)
    expected = ssr.penumbra_width(u, model) * texel
    assert abs(ssr.penumbra_width(x, v) / expected - 1.0) < 0.1, (ssr.penumbra_width(x, v) / texel, expected / texel)
    centre = ssr.crossing(x, v, 0.5)
    assert v[x < centre - 3.2 * texel].max() < 0.01 and v[x > centre + 3.2 * texel].min() > 0.99  # 3-texel footprint


# ---------------------------------------------------------------- bias: edges stay put


def edge_scene(kind, filter_name, angle=45.0):
    """The card's edge lit `angle` degrees off the floor's normal (the map's axis oblique to
    the floor); the shadow edge falls at x = 2. A zoomed camera: 1.85 mm pixels."""
    a = math.radians(angle)
    camera = {"position": [2.0, 1.0, 5.0], "target": [2.0, 0, 0], "fov_y": 1.0, "near": 0.1, "far": 50}
    if kind == "directional":
        light = {"type": "directional", "direction": [math.sin(a), -math.cos(a), 0.0]}
    else:
        position = [2.0 - LIGHT_HEIGHT * math.tan(a), LIGHT_HEIGHT, 0.0]
        light = {"type": kind, "translation": position}
        if kind == "spot":
            light.update(direction=[2.0 - position[0], -LIGHT_HEIGHT, 0.0], outer_angle=30, inner_angle=25)
    light.update(shadows="map", shadow_map={"filter": filter_name, "light_size": 0.001})
    data = card_scene(light, 1.0, width=160, height=48, camera=camera)
    data["nodes"][0]["translation"] = [1.0, 0.0, 0.0]
    return data


def floor_texel(scene, angle):
    """World size on the floor of one texel of the map's view there (x = 2)."""
    light = scene.lights[0]
    views = shadow_map_views.light_views(scene, scene.camera, light, list(range(len(scene.instances))))
    if views.kind == "cascades":
        texel = views.views[0].texel
    else:
        depth = np.linalg.norm(np.array([2.0, 0.0, 0.0]) - light.position)  # about the axis' depth
        texel = 2.0 * views.tan_half / views.size * depth
    return texel / math.cos(math.radians(angle))


@pytest.mark.parametrize("kind", ["directional", "spot", "point"])
def test_bias_does_not_move_shadow_edges(gl_default, make_scene, kind):
    for filter_name in ("none", "hw", "pcf2", "pcf3", "pcf5", "poisson", "pcss"):
        scene = make_scene(edge_scene(kind, filter_name))
        vis, _ = visibility(scene, gl_default)
        points, _ = floor_points(scene)
        edge = ssr.crossing(points[8:40, :, 0].mean(axis=0), vis[8:40].mean(axis=0), 0.5)
        pixel = np.abs(np.diff(points[24, :, 0])).mean()
        shift = edge - 2.0
        # What is left is the depth map's own rasterisation: the edge lands on its texel grid.
        assert abs(shift) <= max(0.55 * floor_texel(scene, 45.0), pixel), (filter_name, shift, pixel)


@pytest.mark.parametrize("angle", [80, 89])
def test_no_acne_under_grazing_point_light(gl_default, make_scene, angle):
    # A lone floor, a point light whose ray to the view's centre is `angle` degrees off its normal.
    a = math.radians(angle)
    data = card_scene({"type": "point", "translation": [-6 * math.sin(a), 6 * math.cos(a), 0.0]}, 1.0)
    data["nodes"] = [n for n in data["nodes"] if n.get("name") != "card"]
    for filter_name in ("none", "pcf3", "poisson", "pcss"):
        data["nodes"][-1]["light"].update(shadows="map", shadow_map={"filter": filter_name})
        vis, _ = visibility(make_scene(data), gl_default)
        lit = np.isfinite(vis)
        assert lit.sum() > 1000 and (vis[lit] < 0.9).mean() < 0.001, filter_name


# ---------------------------------------------------------------- the shadow terminator


def lone_sphere(kind, segments_power, size=1024, filter_name="pcf3"):
    data = base(
        width=128, height=128, camera={"position": [0, 0, 4], "target": [0, 0, 0], "fov_y": 32, "near": 0.1, "far": 50}
    )
    add_material(data, "m")
    add_mesh(data, "ball", primitive="sphere", radius=1.0, subdivisions=segments_power)
    add_object(data, "ball", "ball", "m")
    if kind == "directional":  # from the right and a little behind: the terminator faces the camera
        light = {"type": "directional", "direction": [-1.0, -0.2, 0.3]}
    else:
        light = {"type": kind, "translation": [6.0, 1.2, -1.8]}
        if kind == "spot":
            light.update(direction=[-6.0, -1.2, 1.8], outer_angle=20, inner_angle=15)
    light.update(shadows="map", shadow_map={"filter": filter_name, "size": size})
    add_light(data, "light", light.pop("translation", (0, 0, 0)), **light)
    return data


def terminator_band(scene, gl, shading="forward"):
    """The largest N.L of the analytic sphere among pixels the map shadows (< 0.5 visible)."""
    vis, _ = visibility(scene, gl, RenderOptions(shading=shading))
    origins, dirs = ref.camera_rays(scene.camera, scene.settings.width, scene.settings.height)
    t = ref.intersect_sphere(origins, dirs, [0, 0, 0], 1.0)
    points = origins + np.where(np.isfinite(t), t, 0.0)[..., None] * dirs
    L, _ = ref.light_vectors(scene.lights[0], points)
    nl = np.einsum("...i,...i->...", points, L)
    shadowed = np.isfinite(t) & np.isfinite(vis) & (vis < 0.5)
    assert (np.isfinite(t) & np.isfinite(vis) & (nl < 0.05)).sum() > 50  # the terminator is in view
    return float(nl[shadowed].max()) if shadowed.any() else 0.0


@pytest.mark.parametrize(
    "kind, size, shading",
    [("directional", 1024, "forward"), ("point", 1024, "deferred"), ("spot", 4096, "forward")],
)
def test_terminator_band_of_a_16_segment_sphere_is_gone(gl_default, make_scene, kind, size, shading):
    scene = make_scene(lone_sphere(kind, 2, size))
    assert terminator_band(scene, gl_default, shading) < 0.01


# ---------------------------------------------------------------- the benchmark's study


def test_penumbra_study_scores_pcss_against_the_reference_and_reports_it(gl_default):
    cache: dict = {}
    pcss = study_penumbra.measure_case(gl_default, "spot", "pcss", 512, 0.2, cache, rounds=1)
    pcf = study_penumbra.measure_case(gl_default, "spot", "pcf3", 512, 0.2, cache, rounds=1)
    assert abs(pcss["width_error_pct"]) < 10.0 and pcf["width_error_pct"] < -50.0  # pcf3 ignores the light's size
    assert pcss["reference_width_m"] == pcf["reference_width_m"] and len(cache) == 1
    results = {"studies": {"penumbra": {"size": [256, 96], "reference": "r", "rows": [dict(pcss, status="ok")]}}}
    lines: list = []
    study_penumbra_report.render_markdown(lines, results)
    assert f"### {study_penumbra_report.TITLE}" in lines and any("| spot | pcss | 512 | 0.2 |" in x for x in lines)


def test_terminator_height_is_the_tessellation_sagitta(make_scene):
    # On a sphere of radius r, |(b - a) . n_a| = |b - a|^2 / (2 r); on a cylinder the side's
    # long edges add nothing (their normals are parallel): c^2 / (2 r) for a chord c.
    sphere = geometry.build_primitive("s", "sphere", {"radius": 2.0, "subdivisions": 2})
    tri = sphere.positions.astype(np.float64)[sphere.indices]
    longest = np.linalg.norm(np.roll(tri, -1, axis=1) - tri, axis=2).max()
    assert terminator.mesh_terminator_height(sphere) == pytest.approx(longest**2 / 4.0, rel=1e-5)
    cylinder = geometry.build_primitive("c", "cylinder", {"radius": 0.5, "height": 10.0, "segments": 16})
    chord = 2 * 0.5 * math.sin(math.pi / 16)
    assert terminator.mesh_terminator_height(cylinder) == pytest.approx(chord**2 / 1.0, rel=1e-5)
    assert terminator.mesh_terminator_height(geometry.build_primitive("b", "box", {"extents": [1, 2, 3]})) == 0.0
    data = lone_sphere("point", 2)
    data["nodes"][0]["scale"] = [3.0, 3.0, 3.0]
    scene = make_scene(data)
    ball = terminator.mesh_terminator_height(scene.meshes["ball"])
    assert terminator.terminator_height(scene, 0) == pytest.approx(3.0 * ball, rel=1e-6)  # world units
