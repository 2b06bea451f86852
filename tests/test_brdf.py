"""Every lighting model of docs/lighting.md against the numpy reference, and its hard cases.

The references are glrender.reference.brdf_term / shade, written from the doc,
not from the GLSL. Tolerances:

- LDR: the sRGB 8-bit image of a 256-segment sphere within 2/255 of the
  closed-form sphere (exact normals), outside a one-pixel silhouette band;
- HDR: the float image within 1e-3 relative, ``|gpu - ref| <= 1e-3 max(ref, 0.01)``,
  of the reference evaluated on the same tessellated sphere (trimesh ray casts,
  barycentric normals), outside the silhouette band;
- stability: every hard case of the doc's "Guards" rendered into the float
  HDR target is finite, >= 0 and below the model's analytic maximum; a 1e-4 rad
  turn of the light changes the image by at most what the reference says
  (plus float noise).
"""

import copy
import math

import numpy as np
import pytest
from test_render_analytic import analytic_sphere, shade_lights

from glrender import reference as ref
from glrender.renderer import Renderer
from scenes import add_light, add_material, add_mesh, add_object, base, sphere_scene

SIZE = 96
SUBDIVISIONS = 6  # 256 segments x 128 rings
MODELS = {
    "lambert": {"model": "lambert", "diffuse": [0.9, 0.6, 0.3]},
    "phong": {"model": "phong", "diffuse": [0.5, 0.4, 0.3], "specular": [0.5, 0.5, 0.5], "shininess": 20},
    "blinn-phong": {"model": "blinn-phong", "diffuse": [0.5, 0.4, 0.3], "specular": [0.5, 0.5, 0.5], "shininess": 40},
    "blinn-phong-normalized": {
        "model": "blinn-phong-normalized",
        "diffuse": [0.5, 0.4, 0.3],
        "specular": [0.1, 0.1, 0.1],
        "shininess": 60,
    },
    "cook-torrance-ggx": {
        "model": "cook-torrance",
        "diffuse": [0.6, 0.3, 0.2],
        "specular": [0.5, 0.5, 0.5],
        "roughness": 0.35,
    },
    "cook-torrance-beckmann": {
        "model": "cook-torrance",
        "distribution": "beckmann",
        "diffuse": [0.6, 0.3, 0.2],
        "specular": [0.5, 0.5, 0.5],
        "roughness": 0.4,
    },
    "cook-torrance-metal": {"model": "cook-torrance", "diffuse": [0.9, 0.7, 0.3], "metallic": 1.0, "roughness": 0.3},
    "oren-nayar": {"model": "oren-nayar", "diffuse": [0.8, 0.8, 0.8], "roughness": 0.9},
    "minnaert": {"model": "minnaert", "diffuse": [0.8, 0.7, 0.6], "minnaert_k": 1.6},
    "minnaert-k<1": {"model": "minnaert", "diffuse": [0.8, 0.7, 0.6], "minnaert_k": 0.6},
}
LIGHTS = [
    {"type": "point", "translation": [2, 2, 3], "intensity": 2.5, "attenuation": [1, 0, 0.05]},
    {"type": "directional", "direction": [0.5, -0.3, -0.6], "intensity": 0.6, "color": [0.8, 0.9, 1.0]},
]
AMBIENT = (0.05, 0.05, 0.05)


def render(scene, gl):
    with Renderer(scene, context=gl) as renderer:
        return renderer.render()


def model_scene(make_scene, material, lights=LIGHTS, **kw):
    kw.setdefault("width", SIZE)
    kw.setdefault("height", SIZE)
    return make_scene(sphere_scene(material, lights, subdivisions=SUBDIVISIONS, ambient=AMBIENT, **kw))


_MESH_HIT = {}


def mesh_hit(scene):
    """Ray casts of the tessellated sphere (the same for every model: computed once)."""
    if "sphere" not in _MESH_HIT:
        _MESH_HIT["sphere"] = ref.raycast_instances(scene, SIZE, SIZE, cull_backfaces=True)
    return _MESH_HIT["sphere"]


@pytest.mark.parametrize("name", MODELS)
def test_model_matches_the_closed_form_sphere_ldr(name, gl, make_scene):
    scene = model_scene(make_scene, MODELS[name])
    frame = render(scene, gl)
    hit, position, normal = analytic_sphere(scene)
    expected = shade_lights(scene, scene.materials["m"], position, normal, hit)
    keep = hit & ~ref.edge_band(hit, 1) & (frame.depth < 1.0)
    assert keep.sum() > 2000
    error = np.abs(frame.srgb.astype(int) - ref.to_srgb8(expected).astype(int))[keep].max()
    assert error <= 2, f"{name}: max LDR error {error}/255"


@pytest.mark.parametrize("name", MODELS)
def test_model_matches_the_reference_hdr(name, gl, make_scene):
    scene = model_scene(make_scene, MODELS[name])
    frame = render(scene, gl)
    hit = mesh_hit(scene)
    expected = ref.shade(scene, hit)
    covered = hit["instance"] >= 0
    keep = covered & ~ref.edge_band(covered, 1)
    relative = np.abs(frame.hdr - expected) / np.maximum(np.abs(expected), 1e-2)
    assert expected[keep].max() > 0.5  # lit, not a black image
    assert relative[keep].max() <= 1e-3, f"{name}: max HDR relative error {relative[keep].max():.2e}"


# ---------------------------------------------------------------- stability


def term_bound(material) -> float:
    """An upper bound of the doc's term(model) over all unit N, L, V (per colour channel max)."""
    kd, ks = max(material.diffuse), max(material.specular)
    model = material.model
    if model == "lambert":
        return kd
    if model in ("phong", "blinn-phong"):
        return kd + ks
    if model == "blinn-phong-normalized":
        return kd + ks * (material.shininess + 8.0) / 8.0
    if model == "cook-torrance":
        alpha = max(material.roughness, 0.02) ** 2
        d_max = 1.0 / (math.pi * alpha**2)  # D at N.H = 1 (GGX; Beckmann's peak too)
        # pi D F G1(NL) G1(NV) / (4 NV) with F <= 1, G1(NL) <= 1, G1(x)/x <= 2/alpha.
        return kd + math.pi * d_max * (2.0 / alpha) / 4.0
    if model == "oren-nayar":
        s2 = material.roughness**2
        return kd * (1.0 - 0.5 * s2 / (s2 + 0.33) + 0.45 * s2 / (s2 + 0.09))
    if model == "minnaert":
        return kd * max(1.0, 1e-4 ** (material.minnaert_k - 1.0))
    raise ValueError(model)


def radiance_bound(scene) -> float:
    bound = 0.0
    for light in scene.lights:
        floor = 1.0 if light.type == "directional" else max(light.attenuation[0], 1e-4)
        bound += max(light.color) * light.intensity / floor
    return bound


def assert_physical(scene, hdr, material_name="m"):
    material = scene.materials[material_name]
    assert np.isfinite(hdr).all(), "non-finite pixels"
    assert hdr.min() >= 0.0, f"negative radiance {hdr.min()}"
    limit = (
        max(scene.settings.ambient) * max(material.diffuse)
        + max(material.emissive)
        + radiance_bound(scene) * term_bound(material)
    )
    limit = max(limit, max(scene.settings.background))
    assert hdr.max() <= limit * (1 + 1e-5), f"{hdr.max()} above the physical bound {limit}"


def grazing_plane(material, normals=None, lights=None, size=64):
    """A plane seen at a grazing angle: N.V ~ 0.1 everywhere."""
    data = base(
        width=size, height=size, ambient=AMBIENT, camera={"position": [0, 0.3, 3], "target": [0, 0, 0], "fov_y": 40}
    )
    add_material(data, "m", **material)
    add_mesh(data, "plane", primitive="plane", size=[4, 4], subdivisions=4)
    add_object(data, "plane", "plane", "m")
    for i, light in enumerate(lights or [{"translation": [0, 2, -1], "intensity": 3.0}]):
        light = copy.deepcopy(light)
        add_light(data, f"l{i}", light.pop("translation", (0, 0, 0)), **light)
    return data


def hard_case(case, material, make_scene):
    """The scene of one hard case of docs/lighting.md's guards (and what it sets up)."""
    if case == "N.L<=0":
        # Lit from behind the sphere: most visible pixels have N.L <= 0.
        scene = make_scene(
            sphere_scene(
                material,
                [{"type": "directional", "direction": [0.2, 0.1, 1.0], "intensity": 2.0}],
                subdivisions=4,
                width=64,
                height=64,
                ambient=AMBIENT,
            )
        )
    elif case == "N.V<=0":
        # Vertex normals tilted away from the eye, the light above them on the eye's side
        # (L and V project onto the same side of the tangent plane): N.V < 0 < N.L.
        scene = make_scene(grazing_plane(material, lights=[{"translation": [0, 3, 1], "intensity": 3.0}]))
        mesh = scene.meshes["plane"]
        tilted = np.tile(np.array([0.0, 0.3, -1.0]) / np.linalg.norm([0.0, 0.3, -1.0]), (len(mesh.normals), 1))
        mesh.normals = tilted.astype(np.float32)
    elif case == "d=0":
        # A point light lying on the plane (kc = 0: only the 1e-4 floor keeps it finite).
        data = grazing_plane(material, lights=[{"translation": [0, 0, 0], "intensity": 1.0, "attenuation": [0, 0, 1]}])
        data["camera"] = {"position": [0, 3, 0.01], "target": [0, 0, 0], "fov_y": 40}
        scene = make_scene(data)
    elif case == "d=0-sphere":
        # A point light on the sphere's surface, at the vertex facing the eye.
        scene = make_scene(
            sphere_scene(
                material,
                [{"translation": [0, 0, 1], "intensity": 1.0, "attenuation": [0, 0, 1]}],
                subdivisions=4,
                width=64,
                height=64,
                ambient=AMBIENT,
            )
        )
    elif case == "opposite-normals":
        # Opposite vertex normals: the interpolated normal passes through zero on every triangle.
        scene = make_scene(grazing_plane(material))
        mesh = scene.meshes["plane"]
        flip = np.where(np.arange(len(mesh.normals)) % 2 == 0, 1.0, -1.0)[:, None]
        mesh.normals = (mesh.normals * flip).astype(np.float32)
    elif case == "zero-normal":
        # Zero vertex normals: the interpolated normal is exactly zero at every pixel.
        scene = make_scene(grazing_plane(material))
        scene.meshes["plane"].normals = np.zeros_like(scene.meshes["plane"].normals)
    else:
        raise ValueError(case)
    return scene


CASES = ["N.L<=0", "N.V<=0", "d=0", "d=0-sphere", "opposite-normals", "zero-normal"]


@pytest.mark.parametrize("name", MODELS)
@pytest.mark.parametrize("case", CASES)
def test_hard_cases_stay_finite_and_physical(case, name, gl, make_scene):
    scene = hard_case(case, MODELS[name], make_scene)
    frame = render(scene, gl)
    assert (frame.depth < 1).sum() > 200
    assert_physical(scene, frame.hdr)
    if case in ("N.V<=0", "N.L<=0"):
        # The guards agree with the reference's (docs/lighting.md) pixel by pixel.
        hit = ref.raycast_instances(scene, 64, 64, cull_backfaces=True)
        expected = ref.shade(scene, hit)
        covered = hit["instance"] >= 0
        keep = covered & ~ref.edge_band(covered, 1)
        relative = np.abs(frame.hdr - expected) / np.maximum(np.abs(expected), 1e-2)
        assert relative[keep].max() <= 1e-3
    if case == "zero-normal":
        # The guard's fallback is the face normal: the image is the flat-shaded one.
        scene.materials["m"].shading = "flat"
        np.testing.assert_allclose(frame.hdr, render(scene, gl).hdr, rtol=1e-5, atol=1e-6)


PARAMETER_CASES = {
    "ggx-roughness-0": {"model": "cook-torrance", "roughness": 0.0, "specular": [1, 1, 1]},
    "ggx-roughness-1e-4": {"model": "cook-torrance", "roughness": 1e-4, "specular": [1, 1, 1]},
    "beckmann-roughness-0": {"model": "cook-torrance", "distribution": "beckmann", "roughness": 0.0},
    "beckmann-roughness-1e-4": {"model": "cook-torrance", "distribution": "beckmann", "roughness": 1e-4},
    "metal-roughness-0": {"model": "cook-torrance", "metallic": 1.0, "roughness": 0.0},
    "oren-nayar-roughness-0": {"model": "oren-nayar", "roughness": 0.0},
    "oren-nayar-roughness-1": {"model": "oren-nayar", "roughness": 1.0},
    "phong-shininess-0": {"model": "phong", "shininess": 0},
    "phong-shininess-10000": {"model": "phong", "shininess": 10000},
    "blinn-phong-shininess-0": {"model": "blinn-phong", "shininess": 0},
    "blinn-phong-shininess-10000": {"model": "blinn-phong", "shininess": 10000},
    "normalized-shininess-0": {"model": "blinn-phong-normalized", "shininess": 0},
    "normalized-shininess-10000": {"model": "blinn-phong-normalized", "shininess": 10000},
}
# A light that puts the mirror direction inside the sphere's image, so the peaks are hit.
HIGHLIGHT = [{"type": "point", "translation": [0.5, 0.4, 6.0], "intensity": 2.0}]


@pytest.mark.parametrize("name", PARAMETER_CASES)
def test_extreme_parameters_stay_finite_and_physical(name, gl, make_scene):
    material = dict({"diffuse": [0.5, 0.5, 0.5], "specular": [0.5, 0.5, 0.5]}, **PARAMETER_CASES[name])
    scene = make_scene(
        sphere_scene(material, HIGHLIGHT + LIGHTS[1:], subdivisions=5, width=64, height=64, ambient=AMBIENT)
    )
    frame = render(scene, gl)
    assert_physical(scene, frame.hdr)
    hit, position, normal = analytic_sphere(scene)
    expected = shade_lights(scene, scene.materials["m"], position, normal, hit)
    keep = hit & ~ref.edge_band(hit, 1) & (frame.depth < 1)
    if name.endswith("shininess-0") or "oren-nayar" in name:
        # Smooth cases: they also match the reference.
        assert np.abs(frame.srgb.astype(int) - ref.to_srgb8(expected).astype(int))[keep].max() <= 2


def test_shininess_zero_gives_a_constant_specular(gl_default, make_scene):
    material = {"model": "blinn-phong", "diffuse": [0.0, 0.0, 0.0], "specular": [0.3, 0.3, 0.3], "shininess": 0}
    scene = make_scene(
        sphere_scene(material, [{"type": "directional", "direction": [0, 0, -1]}], subdivisions=4, width=48, height=48)
    )
    frame = render(scene, gl_default)
    hit = frame.depth < 1
    lit = hit & ~ref.edge_band(hit, 1)
    # pow(0, 0) = 1 by the doc's guard: every lit pixel is exactly the specular colour.
    np.testing.assert_allclose(frame.hdr[lit], 0.3, rtol=1e-6)


# ---------------------------------------------------------------- small perturbations


def turned(direction, angle):
    """`direction` turned by `angle` radians about an axis orthogonal to it."""
    d = np.asarray(direction, dtype=np.float64)
    d /= np.linalg.norm(d)
    axis = np.cross(d, [0.3, 1.0, 0.2])
    axis /= np.linalg.norm(axis)
    return d * math.cos(angle) + np.cross(axis, d) * math.sin(angle)


PERTURBED = dict(
    MODELS,
    **{
        k: PARAMETER_CASES[k]
        for k in (
            "ggx-roughness-1e-4",
            "beckmann-roughness-1e-4",
            "blinn-phong-shininess-10000",
            "phong-shininess-10000",
            "normalized-shininess-10000",
        )
    },
)


def perturbation_plane(material, direction):
    """A plane under a directional light whose mirror highlight is in view (the worst case)."""
    data = base(
        width=64, height=64, ambient=AMBIENT, camera={"position": [0, 1.5, 2.5], "target": [0, 0, 0], "fov_y": 50}
    )
    add_material(data, "m", **dict({"diffuse": [0.5, 0.5, 0.5], "specular": [0.5, 0.5, 0.5]}, **material))
    add_mesh(data, "plane", primitive="plane", size=[4, 4])
    add_object(data, "plane", "plane", "m")
    add_light(data, "sun", type="directional", direction=list(direction), intensity=1.5)
    return data


@pytest.mark.parametrize("name", PERTURBED)
def test_turning_the_light_by_1e4_rad_changes_little(name, gl, make_scene):
    # The mirror direction of the eye at the plane's centre: the highlight is in the image.
    view = np.array([0, 1.5, 2.5]) / np.linalg.norm([0, 1.5, 2.5])
    mirror = 2.0 * view[1] * np.array([0, 1.0, 0]) - view
    direction = -turned(mirror, 0.05)
    frames, references = [], []
    for angle in (0.0, 1e-4):
        scene = make_scene(perturbation_plane(PERTURBED[name], turned(direction, angle)))
        frames.append(render(scene, gl).hdr.astype(np.float64))
        hit = ref.raycast_instances(scene, 64, 64)
        references.append(ref.shade(scene, hit))
    covered = ~np.isnan(hit["position"][..., 0])
    change = np.abs(frames[1] - frames[0])[covered]
    expected = np.abs(references[1] - references[0])[covered]
    peak = max(references[0][covered].max(), 1e-3)
    assert np.isfinite(frames[1]).all()
    # No more change than the formulas imply (a near-mirror highlight moves), plus float noise.
    assert (change <= expected * 1.02 + 2e-3 * peak).all(), (change.max(), expected.max(), peak)
    if not ("1e-4" in name or "10000" in name):
        # Smooth models: a 1e-4 rad turn moves every pixel by well under 1e-3 of the peak.
        assert change.max() <= 1e-3 * peak
