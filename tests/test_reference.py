"""The CPU reference (glrender/reference.py) must itself be trustworthy."""

import math

import numpy as np
import pytest

from glrender import reference as R
from glrender.geometry import build_primitive
from glrender.scene import LIGHTING_MODELS, Camera, Instance, Light, Material, Scene, Settings


def translate(x, y, z):
    m = np.identity(4)
    m[:3, 3] = (x, y, z)
    return m


def make_scene(meshes, instances, lights=(), camera=None, materials=None):
    materials = materials or {"m": Material("m", model="lambert")}
    return Scene(None, Settings(), camera or Camera(), {}, materials, meshes, list(instances), list(lights))


def unit(*v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def in_plane(deg):
    """Unit vector at `deg` degrees from +Z towards +X."""
    a = math.radians(deg)
    return np.array([math.sin(a), 0.0, math.cos(a)])


N0 = np.array([0.0, 0.0, 1.0])


# ---------------------------------------------------------------- camera


def test_centre_ray_points_at_target():
    cam = Camera(position=(1.0, 2.0, 5.0), target=(-0.5, 0.3, 0.2), fov_y=50.0)
    origins, dirs = R.camera_rays(cam, 31, 21)
    assert np.allclose(origins, cam.position)
    assert np.allclose(np.linalg.norm(dirs, axis=-1), 1.0)
    assert np.allclose(dirs[10, 15], unit(*np.subtract(cam.target, cam.position)), atol=1e-12)


@pytest.mark.parametrize("far", [50.0, math.inf])
def test_points_on_rays_project_to_their_pixel_centres(far):
    cam = Camera(position=(3.0, 1.0, 4.0), target=(0.0, 0.5, 0.0), fov_y=70.0, near=0.5, far=far)
    w, h = 40, 24
    origins, dirs = R.camera_rays(cam, w, h)
    points = origins + 7.0 * dirs
    clip = np.concatenate([points, np.ones((h, w, 1))], -1) @ (cam.projection_matrix(w / h) @ cam.view_matrix()).T
    ndc = clip[..., :2] / clip[..., 3:]
    cols = (ndc[..., 0] + 1) / 2 * w - 0.5
    rows = (1 - ndc[..., 1]) / 2 * h - 0.5
    jj, ii = np.meshgrid(np.arange(w), np.arange(h))
    assert np.allclose(cols, jj, atol=1e-9) and np.allclose(rows, ii, atol=1e-9)
    # depth_to_world inverts the projection of the window depth
    depth = R.project_to_window(cam, w, h, points)[2]
    assert np.allclose(R.depth_to_world(depth, cam, w, h), points, atol=1e-6)


# ---------------------------------------------------------------- analytic vs trimesh


def test_sphere_mesh_matches_analytic_sphere():
    mesh = build_primitive("s", "sphere", {"radius": 1, "subdivisions": 5})
    scene = make_scene(
        {"s": mesh},
        [Instance("s", "s", "m", translate(0.2, -0.1, 0.0))],
        camera=Camera(position=(0.0, 0.0, 4.0), target=(0.0, 0.0, 0.0), fov_y=40.0),
    )
    w, h = 48, 40
    hit = R.raycast_instances(scene, w, h)
    origins, dirs = R.camera_rays(scene.camera, w, h)
    t = R.intersect_sphere(origins, dirs, (0.2, -0.1, 0.0), 1.0)
    analytic, meshed = np.isfinite(t), hit["instance"] == 0
    assert analytic.sum() > 300
    assert np.array_equal(analytic & ~R.edge_band(analytic), meshed & ~R.edge_band(analytic))
    both = analytic & meshed
    n_true = (origins + t[..., None] * dirs - (0.2, -0.1, 0.0))[both]
    facing = np.einsum("ni,ni->n", n_true, -dirs[both]) > 0.3
    # 128 x 64 lat-long facets: radial error <= ~1e-3; along the ray / cos(angle)
    assert np.abs(hit["t"][both] - t[both])[facing].max() < 4e-3
    assert np.abs(hit["normal"][both] - n_true)[facing].max() < 2e-3
    assert np.all(np.einsum("ni,ni->n", hit["geometric_normal"][both], n_true) > 0.999)
    assert np.allclose(hit["position"][both], origins[both] + hit["t"][both][:, None] * dirs[both])
    assert np.all(hit["depth"][~meshed] == 1.0) and np.all(hit["depth"][meshed] < 1.0)


def test_plane_rectangle_from_world_matrix():
    world = translate(0.0, 1.0, 0.0) @ np.diag([2.0, 1.0, 0.5, 1.0])  # 4 x 1 on XZ at y = 1
    origins = np.array([[1.9, 5.0, 0.0], [2.1, 5.0, 0.0], [0.0, 5.0, 0.49], [0.0, 5.0, 0.51], [0.0, 0.0, 0.0]])
    dirs = np.tile([0.0, -1.0, 0.0], (5, 1))
    t = R.intersect_plane(origins, dirs, None, None, world=world, size=[2.0, 2.0])
    assert np.allclose(t[[0, 2]], 4.0) and np.all(np.isinf(t[[1, 3, 4]]))
    infinite = R.intersect_plane(origins, dirs, (0, 1, 0), (0, 1, 0))
    assert np.allclose(infinite[:4], 4.0) and np.isinf(infinite[4])


def test_backface_culling_option():
    plane = build_primitive("p", "plane", {"size": [4, 4]})  # faces +Y
    scene = make_scene(
        {"p": plane},
        [Instance("p", "p", "m", np.identity(4))],
        camera=Camera(position=(0, -3, 0.01), target=(0, 0, 0), fov_y=40),
    )
    assert (R.raycast_instances(scene, 8, 6)["instance"] == 0).all()  # two-sided by default
    assert (R.raycast_instances(scene, 8, 6, cull_backfaces=True)["instance"] == -1).all()
    scene.camera = Camera(position=(0, 3, 0.01), target=(0, 0, 0), fov_y=40)
    assert (R.raycast_instances(scene, 8, 6, cull_backfaces=True)["instance"] == 0).all()


# ---------------------------------------------------------------- BRDFs


def random_dirs(n, seed):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_models_reduce_to_lambert():
    N, L, V = random_dirs(500, 1), random_dirs(500, 2), random_dirs(500, 3)
    m = Material("m", diffuse=(0.7, 0.5, 0.2), specular=(0.0, 0.0, 0.0), roughness=0.0, minnaert_k=1.0)
    lambert = R.brdf_term("lambert", N, L, V, m)
    assert np.allclose(lambert, (0.7, 0.5, 0.2) * np.maximum(np.sum(N * L, 1), 0)[:, None])
    for model in ("blinn-phong", "phong", "oren-nayar", "minnaert"):
        assert np.allclose(R.brdf_term(model, N, L, V, m), lambert, atol=1e-12), model


@pytest.mark.parametrize("distribution", ["ggx", "beckmann"])
@pytest.mark.parametrize("roughness", [0.3, 0.7])
def test_distribution_is_normalised(distribution, roughness):
    # integral over the hemisphere of D(N.H) N.H d(omega) = 2 pi int_0^1 D(mu) mu d(mu) = 1
    mu = np.linspace(0.0, 1.0, 400001)
    integrand = R.distribution_term(mu, roughness, distribution) * mu
    integral = 2.0 * math.pi * np.sum((integrand[1:] + integrand[:-1]) / 2 * np.diff(mu))
    assert abs(integral - 1.0) < 0.01


def test_specular_peak_at_half_vector_equal_normal():
    for dist in ("ggx", "beckmann"):
        nh = np.linspace(0.0, 1.0, 1001)
        d = R.distribution_term(nh, 0.4, dist)
        assert np.argmax(d) == 1000 and np.all(np.diff(d) >= 0)
        assert math.isclose(d[-1], 1.0 / (math.pi * 0.4**4))
    V = in_plane(-35.0)
    angles = np.linspace(-89.5, 89.5, 1791)  # L in the plane of incidence, 0.1 degree
    L = np.stack([in_plane(a) for a in angles])
    for model, extra in (("blinn-phong", {}), ("phong", {}), ("cook-torrance", {"roughness": 0.05})):
        m = Material("m", diffuse=(0, 0, 0), specular=(1, 1, 1), shininess=200.0, **extra)
        term = R.brdf_term(model, N0, L, V, m)[:, 0]
        assert abs(angles[np.argmax(term)] - 35.0) < 0.15, model  # H == N


def test_phong_and_blinn_phong_hand_values():
    # N = +Z, L at 45 degrees, V = N: N.L = R.V = 0.70710678; N.H = cos(22.5 deg) = 0.92387953
    L = np.array([0.70710678118654752, 0.0, 0.70710678118654752])
    m = Material("m", diffuse=(0.5, 0.5, 0.5), specular=(1.0, 1.0, 1.0), shininess=2.0)
    # 0.5 * 0.70710678 + 1 * 0.70710678^2 = 0.35355339 + 0.5
    assert np.allclose(R.brdf_term("phong", N0, L, N0, m), 0.85355339, atol=1e-8)
    # 0.35355339 + 0.92387953^2 = 0.35355339 + 0.85355339
    assert np.allclose(R.brdf_term("blinn-phong", N0, L, N0, m), 1.20710678, atol=1e-8)
    # 0.35355339 + (2 + 8) / 8 * 0.85355339 * 0.70710678
    assert np.allclose(R.brdf_term("blinn-phong-normalized", N0, L, N0, m), 1.10799513, atol=1e-8)


def test_cook_torrance_and_oren_nayar_hand_values():
    # N = L = V: N.H = V.H = 1, F = F0 = 0.08 * 0.5 = 0.04, D = 1 / (pi a^2), G = 1, a = 0.5^2
    # term = (1 - 0.04) * 0.8 + pi * 0.04 / (pi a^2) / 4 = 0.768 + 0.04 / (4 * 0.0625) = 0.928
    for dist in ("ggx", "beckmann"):
        m = Material("m", diffuse=(0.8, 0.8, 0.8), specular=(0.5, 0.5, 0.5), roughness=0.5, distribution=dist)
        assert np.allclose(R.brdf_term("cook-torrance", N0, N0, N0, m), 0.928)
    metal = Material("m", diffuse=(0.9, 0.6, 0.3), roughness=0.5, metallic=1.0)  # F0 = diffuse, no diffuse lobe
    assert np.allclose(R.brdf_term("cook-torrance", N0, N0, N0, metal), np.array([0.9, 0.6, 0.3]) / 0.25)
    # sigma 0.5: A = 1 - 0.125 / 0.58, B = 0.1125 / 0.34; L at 60, V at 30 degrees, same azimuth:
    # NL (A + B sin 60 tan 30) = 0.5 * (0.78448276 + 0.33088235 * 0.5) = 0.47496196
    m = Material("m", diffuse=(1, 1, 1), roughness=0.5)
    assert np.allclose(R.brdf_term("oren-nayar", N0, in_plane(60), in_plane(30), m), 0.47496196, atol=1e-7)
    # opposite azimuths: max(0, cos(pi)) = 0 -> A NL
    assert np.allclose(R.brdf_term("oren-nayar", N0, in_plane(60), in_plane(-30), m), 0.39224138, atol=1e-7)
    # minnaert k = 2: NL^2 NV = 0.25 * 0.8660254
    m = Material("m", diffuse=(1, 1, 1), minnaert_k=2.0)
    assert np.allclose(R.brdf_term("minnaert", N0, in_plane(60), in_plane(30), m), 0.21650635)


@pytest.mark.parametrize("model", LIGHTING_MODELS)
def test_every_model_finite_at_edge_cases(model):
    grazing = np.array([1.0, 0.0, 0.0])  # N.L = 0 or N.V = 0 exactly
    cases = [
        (grazing, in_plane(10)),
        (in_plane(10), grazing),
        (grazing, grazing),
        (N0, N0),
        (in_plane(30), -in_plane(30)),
        (in_plane(40), in_plane(-40)),
        (in_plane(20), -N0),
    ]
    L = np.stack([c[0] for c in cases])
    V = np.stack([c[1] for c in cases])
    for extra in (
        {"roughness": 0.0},
        {"roughness": 1.0},
        {"shininess": 0.0},
        {"shininess": 10000.0},
        {"minnaert_k": 0.5},
        {"minnaert_k": 3.0},
        {"metallic": 1.0},
        {"distribution": "beckmann", "roughness": 0.0},
    ):
        term = R.brdf_term(model, N0, L, V, Material("m", **extra))
        assert np.all(np.isfinite(term)) and np.all(term >= 0), (model, extra)
        assert np.all(term[[0, 2]] == 0.0), (model, extra)  # N.L <= 0 -> 0
    spec0 = R.brdf_term(model, N0, in_plane(30), in_plane(70), Material("m", shininess=0.0))
    if model in ("phong", "blinn-phong"):
        assert np.allclose(spec0, 0.8 * in_plane(30)[2] + 0.5)  # pow(x, 0) = 1


# ---------------------------------------------------------------- lights


def test_point_light_attenuation_and_window():
    light = Light("p", "point", position=np.array([0.0, 0.0, 0.0]), attenuation=(0.0, 0.0, 1.0), radius=4.0)
    normals = np.tile([0.0, 1.0, 0.0], (5, 1))
    pts = np.array([[0, 0, 0], [2, 0, 0], [4, 0, 0], [5, 0, 0], [1, 0, 0]], dtype=float)
    L, scale = R.light_vectors(light, pts, normals)
    assert np.all(np.isfinite(scale)) and np.allclose(L[0], normals[0])  # d = 0: finite, L = N
    assert math.isclose(scale[0], 1e4)  # 1 / max(0, 1e-4)
    assert math.isclose(scale[1], (1 - (2 / 4) ** 4) ** 2 / 4)
    assert scale[2] == 0.0 and scale[3] == 0.0  # zero at and past radius
    assert np.allclose(L[1], (-1, 0, 0))
    inf = Light("p", "point", position=np.zeros(3), intensity=3.0, attenuation=(1.0, 0.5, 0.25))
    assert np.allclose(R.light_vectors(inf, pts[1:2])[1], 3.0 / (1 + 1 + 1))
    sun = Light("d", "directional", direction=unit(0, -1, -1), intensity=2.0)
    L, scale = R.light_vectors(sun, pts)
    assert np.allclose(L, unit(0, 1, 1)) and np.allclose(scale, 2.0)


def test_spot_cone_smoothstep():
    inner, outer = 20.0, 40.0
    light = Light(
        "s", "spot", position=np.zeros(3), direction=np.array([0.0, 0.0, 1.0]), inner_angle=inner, outer_angle=outer
    )
    mid = math.degrees(math.acos((math.cos(math.radians(inner)) + math.cos(math.radians(outer))) / 2))
    angles = [0.0, 10.0, 19.9, mid, 40.1, 50.0, 120.0]
    pts = np.stack([3.0 * in_plane(a) for a in angles])
    spot = R.light_vectors(light, pts)[1]
    assert np.allclose(spot[:3], 1.0) and np.allclose(spot[4:], 0.0)
    assert math.isclose(spot[3], 0.5, abs_tol=1e-12)  # smoothstep(0.5) = 0.5
    assert 0.0 < R.light_vectors(light, 3.0 * in_plane(30.0)[None])[1][0] < 1.0


# ---------------------------------------------------------------- shading, shadows, output


def test_shade_lambert_sphere_matches_formula():
    mesh = build_primitive("s", "sphere", {"radius": 1, "subdivisions": 4})
    sun = Light("d", "directional", direction=unit(-1, -1, -1), color=(1.0, 0.5, 0.25), intensity=2.0)
    mats = {"m": Material("m", model="lambert", diffuse=(0.6, 0.6, 0.6), emissive=(0.1, 0.0, 0.0))}
    scene = make_scene(
        {"s": mesh},
        [Instance("s", "s", "m", np.identity(4))],
        [sun],
        camera=Camera(position=(0, 0, 4), target=(0, 0, 0), fov_y=40),
        materials=mats,
    )
    scene.settings.background = (0.2, 0.3, 0.4)
    hit = R.raycast_instances(scene, 32, 24)
    img = R.shade(scene, hit)
    on = hit["instance"] == 0
    nl = np.maximum(hit["normal"][on] @ unit(1, 1, 1), 0)[:, None]
    expect = 0.05 * 0.6 + np.array([0.1, 0, 0]) + np.array([1.0, 0.5, 0.25]) * 2.0 * 0.6 * nl
    assert np.allclose(img[on], expect) and np.allclose(img[~on], (0.2, 0.3, 0.4))
    # one light alone, and a shadow mask of zeros removing it
    assert np.allclose(R.shade(scene, hit, light_index=0, ambient=False)[on], expect - 0.03 - [0.1, 0, 0])
    assert np.allclose(R.shade(scene, hit, shadow=[np.zeros(on.shape)])[on], 0.03 + np.array([0.1, 0, 0]))


def test_vertex_and_flat_shading():
    meshes = {
        "s": build_primitive("s", "sphere", {"radius": 1, "subdivisions": 4}),
        "p": build_primitive("p", "plane", {"size": [6, 6], "subdivisions": 2}),
    }
    sun = Light("d", "directional", direction=unit(-1, -2, -1))
    mats = {m: Material(m, model="blinn-phong", shading=m) for m in ("pixel", "vertex", "flat")}
    scene = make_scene(
        meshes,
        [Instance("s", "s", "pixel", translate(0, 1, 0)), Instance("p", "p", "pixel", np.identity(4))],
        [sun],
        camera=Camera(position=(0, 3, 5), target=(0, 0.5, 0), fov_y=50),
        materials=mats,
    )
    hit = R.raycast_instances(scene, 40, 30)
    images = {}
    for m in mats:
        for inst in scene.instances:
            inst.material = m
        images[m] = R.shade(scene, hit)
    ground, ball = hit["instance"] == 1, hit["instance"] == 0
    # a plane has one normal: flat == pixel; a directional light and blinn-phong vary only with V there
    assert np.allclose(images["flat"][ground], images["pixel"][ground])
    assert np.abs(images["vertex"][ground] - images["pixel"][ground]).max() < 0.05
    inner = ball & ~R.edge_band(ball, 2)
    assert np.abs(images["vertex"][inner] - images["pixel"][inner]).max() < 0.1
    assert 0 < np.abs(images["flat"][inner] - images["pixel"][inner]).max() < 0.2


def test_shadow_of_box_on_plane_is_projected_square():
    # unit box spanning y in [1.5, 2.5] above the y = 0 plane, point light at y = 6 straight above:
    # the silhouette is the top face, |x|, |z| <= 0.5 * 6 / (6 - 2.5)
    meshes = {"box": build_primitive("box", "box", {}), "ground": build_primitive("ground", "plane", {"size": [8, 8]})}
    light = Light("p", "point", position=np.array([0.0, 6.0, 0.0]))
    scene = make_scene(
        meshes,
        [Instance("box", "box", "m", translate(0, 2, 0)), Instance("ground", "ground", "m", np.identity(4))],
        [light],
        camera=Camera(position=(0.0, 7.0, 6.0), target=(0.0, 0.0, 0.0), fov_y=45.0),
    )
    w, h = 96, 72
    hit = R.raycast_instances(scene, w, h)
    ground = hit["instance"] == 1
    lit = R.shadow_mask(scene, light, hit["position"], hit["geometric_normal"], hit["instance"] >= 0)
    half = 0.5 * 6.0 / 3.5
    p = hit["position"]
    analytic = ground & (np.abs(p[..., 0]) <= half) & (np.abs(p[..., 2]) <= half)
    shadowed = ground & ~lit
    assert analytic.sum() > 200
    keep = ground & ~R.edge_band(analytic)  # within one pixel of the analytic outline
    assert np.array_equal(shadowed[keep], analytic[keep])
    # on the box only the top face sees the light (the sides face away: their rays go through the box)
    box = hit["instance"] == 0
    assert np.array_equal(lit[box], hit["geometric_normal"][box][:, 1] > 0.5)
    assert not lit[hit["instance"] < 0].any()
    # without a caster the plane is fully lit
    scene.instances[0].cast_shadows = False
    assert R.shadow_mask(scene, light, hit["position"], hit["geometric_normal"], ground)[ground].all()


def test_srgb_and_edge_band():
    lin = np.array([-1.0, 0.0, 0.0031308, 0.5, 1.0, 2.0])
    enc = R.srgb_encode(lin)
    assert np.allclose(enc, [0.0, 0.0, 0.04044994, 0.73535698, 1.0, 1.0], atol=1e-7)
    assert R.to_srgb8(lin).tolist() == [0, 0, 10, 188, 255, 255]
    m = np.zeros((9, 9), bool)
    m[3:6, 3:6] = True
    band = R.edge_band(m, 1)
    assert band[2:7, 2:7].sum() == 24 and not band[4, 4] and band.sum() == 24
    assert R.edge_band(m, 2)[4, 4] and not R.edge_band(np.zeros((4, 4), bool)).any()
