"""Stencil shadow volumes against the CPU reference (trimesh ray casts).

For each scene the renderer's per-light shadow mask (stencil == 0 after the
frame: the light's additive pass draws exactly there) is compared with
`reference.shadow_mask` cast from the world positions of the GPU depth buffer
towards the light. Compared: the pixels the light reaches (inside its radius,
geometric N.L > 1e-3). Allowed: at most 0.5% of the lit pixels differ, and only
within one pixel of a shadow edge of the reference (or of an object's
silhouette, where a depth-buffer position and the ray cast's normal may belong
to different surfaces).
"""

import json
import math

import numpy as np
import pytest
import trimesh
from conftest import scene_from_dict

from glrender import reference as ref
from glrender import shadow_volumes as sv
from glrender.geometry import MeshData, build_primitive
from glrender.light_scissor import sphere_rect
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Camera
from glrender.view import View
from scenes import add_light, add_material, add_mesh, add_object, base

MAX_MISMATCH = 0.005


def floor_scene(camera=None, size=12.0, width=96, height=72, **settings):
    data = base(
        width=width,
        height=height,
        camera=camera or {"position": [0, 4, 6], "target": [0, 0.5, 0], "fov_y": 50, "near": 0.1, "far": 100},
        **settings,
    )
    add_material(data, "m", diffuse=[0.8, 0.8, 0.8])
    add_mesh(data, "floor", primitive="plane", size=[size, size])
    add_object(data, "floor", "floor", "m")
    return data


def lamp(data, position, name="lamp", **light):
    light = {"intensity": 4.0, "radius": 30.0, "shadows": "volume", **light}
    return add_light(data, name, position, **light)


def render(scene, gl, path=None, method=None):
    options = RenderOptions(volume_method=method)
    if path:
        options = options.with_(volume_path=path)
    with Renderer(scene, context=gl, options=options) as renderer:
        frame = renderer.render()
        return frame, renderer.read_stencil()


_REFERENCE = {}


def reference_mask(scene, depth, light_index=-1, reference_scene=None):
    """(region compared, reference lit mask, allowed band, instance map), cached per scene
    and depth image. Positions from the depth image (None: from the ray cast)."""
    key = (id(scene), id(reference_scene), light_index, None if depth is None else hash(depth.tobytes()))
    if key not in _REFERENCE:
        w, h = scene.settings.width, scene.settings.height
        light = scene.lights[light_index]
        hit = ref.raycast_instances(scene, w, h, cull_backfaces=True)
        valid = (hit["instance"] >= 0) & (depth < 1.0 if depth is not None else True)
        position = hit["position"] if depth is None else ref.depth_to_world(depth, scene.camera, w, h)
        position = np.where(valid[..., None], position, 0.0)
        normal = np.where(valid[..., None], hit["geometric_normal"], 0.0)
        L, scale = ref.light_vectors(light, position)
        region = valid & (scale > 0) & (np.einsum("...i,...i", L, normal) > 1e-3)
        lit = ref.shadow_mask(reference_scene or scene, light, position, normal, valid)
        band = ref.edge_band(lit & valid) | ref.edge_band(hit["instance"])
        _REFERENCE.clear()  # (holding the scenes keeps their ids from being reused)
        _REFERENCE[key] = (region, lit, band, hit["instance"]), (scene, reference_scene)
    return _REFERENCE[key][0]


def compare(scene, frame, stencil, light_index=-1, reference_scene=None, depth_positions=True):
    """Mismatch statistics of the GPU's shadow mask against the reference (cast in
    `reference_scene` when given: the same scene with the occluders moved by 1e-6)."""
    depth = frame.depth if depth_positions else None
    region, lit, band, _ = reference_mask(scene, depth, light_index, reference_scene)
    wrong = region & (lit != (stencil == 0))
    return {
        "wrong": int(wrong.sum()),
        "outside_band": int((wrong & ~band).sum()),
        "lit": int((lit & region).sum()),
        "shadowed": int((~lit & region).sum()),
        "fraction": wrong.sum() / max((lit & region).sum(), 1),
    }


def assert_matches(result, min_lit=200, min_shadowed=100):
    assert result["lit"] >= min_lit and result["shadowed"] >= min_shadowed, result
    assert result["outside_band"] == 0, result
    assert result["fraction"] <= MAX_MISMATCH, result


def check(scene, gl, method=None, path=None, reference_scene=None, **kw):
    frame, stencil = render(scene, gl, path, method)
    result = compare(scene, frame, stencil, reference_scene=reference_scene)
    assert_matches(result, **kw)
    return frame, stencil, result


def light_stats(frame, name="lamp"):
    return frame.stats["lights"][name]


def in_shadow(scene, points, light_index=-1):
    """Reference: whether world points are in the light's shadow."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))[None]
    up = np.broadcast_to([0.0, 1.0, 0.0], points.shape)
    return ~ref.shadow_mask(scene, scene.lights[light_index], points, up, np.ones(points.shape[:2], bool))[0]


def near_corners(scene):
    view = View.of(scene.camera, (scene.settings.width, scene.settings.height))
    return sv.near_clip_volume(view.near_corners, scene.lights[-1])[1][:4]


# ---------------------------------------------------------------- basic agreement


def box_and_ball(make_scene, **light):
    data = floor_scene()
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=4)
    add_object(data, "box", "box", "m", translation=[-1.0, 0.5, 0.0], rotation=[0, 30, 0])
    add_object(data, "ball", "ball", "m", translation=[1.2, 0.9, 0.3])
    lamp(data, light.pop("position", (0.5, 3.5, 1.5)), **light)
    return make_scene(data)


@pytest.mark.parametrize("path", ["cpu", "gpu"])
def test_box_and_sphere_on_floor_match_reference(gl, make_scene, path):
    scene = box_and_ball(make_scene)
    frame, _, _ = check(scene, gl, path=path)
    stats = light_stats(frame)
    assert stats["method"] == "zpass" and stats["path"] == path
    assert stats["casters_drawn"] == 3 and stats["shadow_triangles"] > 0


def test_spot_light(gl, make_scene):
    scene = box_and_ball(
        make_scene, type="spot", direction=[-0.1, -1, -0.2], outer_angle=30, inner_angle=25, radius=5.0
    )
    frame, _, _ = check(scene, gl, min_shadowed=60)
    assert light_stats(frame)["scissor_area"] < 96 * 72


def test_multisampled_target(gl, make_scene):
    # Stencil per sample; the resolved depth holds one sample's depth, not the pixel
    # centre's, so the reference here casts from the ray-cast positions.
    data = floor_scene(samples=4)
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_object(data, "box", "box", "m", translation=[-1.0, 0.5, 0.0], rotation=[0, 30, 0])
    lamp(data, (1.5, 2.5, 1.5))
    scene = make_scene(data)
    for method in ("zpass", "zfail"):
        frame, stencil = render(scene, gl, method=method)
        assert_matches(compare(scene, frame, stencil, depth_positions=False))


def test_zpass_and_zfail_give_the_same_image(gl, make_scene):
    scene = box_and_ball(make_scene)
    for path in ("cpu", "gpu"):
        zpass, s_pass = render(scene, gl, path, "zpass")
        zfail, s_fail = render(scene, gl, path, "zfail")
        assert (light_stats(zpass)["method"], light_stats(zfail)["method"]) == ("zpass", "zfail")
        assert np.array_equal(s_pass == 0, s_fail == 0), path
        assert np.array_equal(zpass.hdr, zfail.hdr), path


def test_cpu_silhouettes_and_gpu_extrusion_agree(gl, make_scene):
    scene = box_and_ball(make_scene)
    for method in ("zpass", "zfail"):
        cpu, s_cpu = render(scene, gl, "cpu", method)
        gpu, s_gpu = render(scene, gl, "gpu", method)
        assert np.array_equal(s_cpu, s_gpu), method
        assert np.array_equal(cpu.hdr, gpu.hdr), method
        assert light_stats(cpu)["shadow_triangles"] < light_stats(gpu)["shadow_triangles"]


def test_shadows_off_gives_exactly_the_unshadowed_image(gl, make_scene):
    shadowed, stencil = render(box_and_ball(make_scene), gl)
    plain, _ = render(box_and_ball(make_scene, shadows="none"), gl)
    assert "stencil_volumes" not in [p.kind for p in plain.plan.passes]
    assert (stencil != 0).sum() > 100
    # Lit pixels are bit for bit the unshadowed ones; shadowed ones get nothing (ambient 0).
    assert np.array_equal(shadowed.hdr, np.where((stencil == 0)[..., None], plain.hdr, 0.0))


def test_an_unshadowed_light_is_untouched_by_a_shadowed_one(gl, make_scene):
    def scene(*lights):
        data = floor_scene()
        add_mesh(data, "box", primitive="box", extents=[1, 2, 1])
        add_object(data, "box", "box", "m", translation=[0, 1, 0])
        for name, position, shadows in lights:
            lamp(data, position, name=name, shadows=shadows)
        return make_scene(data)

    a, b = ("a", (2, 3, 1), "volume"), ("b", (-2, 3, 1), "none")
    both, _ = render(scene(a, b), gl)
    only_a, _ = render(scene(a), gl)
    only_b, _ = render(scene(b), gl)
    assert np.array_equal(both.hdr, only_a.hdr + only_b.hdr)


# ---------------------------------------------------------------- hard cases


def wall_shadow_scene() -> dict:
    """The camera in the shadow of a tall wall (z-fail), looking past it at the lit floor."""
    data = floor_scene(
        camera={"position": [0, 1.5, 3.5], "target": [0, 0, -3], "fov_y": 60, "near": 0.1, "far": 100}, size=16
    )
    add_mesh(data, "wall", primitive="box", extents=[1.2, 3, 0.3])
    add_mesh(data, "post", primitive="cylinder", radius=0.3, height=1.2)
    add_object(data, "wall", "wall", "m", translation=[0, 1.5, 5.0])
    add_object(data, "post", "post", "m", translation=[0.8, 0.6, -1.5])
    lamp(data, (0, 2.5, 7.0), radius=40.0)
    return data


def test_camera_inside_a_shadow_volume(gl, make_scene):
    scene = make_scene(wall_shadow_scene())
    assert in_shadow(scene, [scene.camera.position]).all() and in_shadow(scene, near_corners(scene)).all()
    frame, _, _ = check(scene, gl)
    assert light_stats(frame)["method"] == "zfail"
    # z-pass here counts every pixel wrong by the one volume the camera is in.
    wrong, stencil = render(scene, gl, method="zpass")
    assert compare(scene, wrong, stencil)["fraction"] > 0.2


def test_near_plane_cutting_a_volume(gl, make_scene):
    # A long slab overhead reaches past the camera: its volume holds the right half of
    # the near rectangle but not the eye.
    data = floor_scene(
        camera={"position": [0, 1.5, 6], "target": [0, 0.5, 0], "fov_y": 60, "near": 0.8, "far": 100}, size=30
    )
    add_mesh(data, "slab", primitive="box", extents=[2.9, 0.2, 7.6])
    add_object(data, "slab", "slab", "m", translation=[1.55, 3.1, 1.8])
    lamp(data, (0, 8, 5.2), radius=40.0)
    scene = make_scene(data)
    assert not in_shadow(scene, [scene.camera.position]).any()
    assert in_shadow(scene, near_corners(scene)).tolist() == [False, True, True, False]
    frame, _, _ = check(scene, gl)
    assert light_stats(frame)["method"] == "zfail"
    wrong, stencil = render(scene, gl, method="zpass")
    assert compare(scene, wrong, stencil)["fraction"] > 0.05


def test_caster_crossing_the_near_plane(gl, make_scene):
    # The near plane slices a box in front of the eye: through the cut (its inside faces
    # are culled) the floor in its shadow shows.
    data = floor_scene(camera={"position": [0, 1.2, 6.3], "target": [0, 0, 0], "fov_y": 60, "near": 0.5, "far": 100})
    add_mesh(data, "box", primitive="box", extents=[0.8, 0.7, 0.8])
    add_object(data, "box", "box", "m", translation=[0, 0.55, 5.8])
    add_mesh(data, "ball", primitive="sphere", radius=0.5, subdivisions=4)
    add_object(data, "ball", "ball", "m", translation=[-0.8, 0.5, 2.5])
    lamp(data, (0.6, 3.0, 8.5))
    scene = make_scene(data)
    corners = np.c_[scene.meshes["box"].positions, np.ones(len(scene.meshes["box"].positions))]
    depth = -(corners @ scene.instances[1].world.T @ scene.camera.view_matrix().T)[:, 2]
    assert depth.min() < scene.camera.near < depth.max() and depth.min() > 0  # cut, eye outside
    frame, _, _ = check(scene, gl, min_shadowed=300)
    assert light_stats(frame)["method"] == "zfail"
    wrong, stencil = render(scene, gl, method="zpass")
    assert compare(scene, wrong, stencil)["fraction"] > 0.05


def test_light_very_close_to_a_caster(gl, make_scene):
    data = floor_scene()
    add_mesh(data, "ball", primitive="sphere", radius=0.5, subdivisions=4)
    add_object(data, "ball", "ball", "m", translation=[0, 1.0, 0])
    lamp(data, (0.52, 1.0, 0.0), attenuation=[1, 0, 0.05])
    check(make_scene(data), gl)


def test_grazing_light(gl, make_scene):
    # 3 degrees above the floor; the box's front and back faces are parallel to the light.
    data = floor_scene(
        camera={"position": [0, 9, 7], "target": [-4, 0, 0], "fov_y": 60, "near": 0.1, "far": 100}, size=24
    )
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_object(data, "box", "box", "m", translation=[1.5, 0.5, 0])
    add_light(
        data,
        "lamp",
        (0, 0, 0),
        type="directional",
        intensity=2.0,
        shadows="volume",
        direction=[-math.cos(math.radians(3)), -math.sin(math.radians(3)), 0.0],
    )
    check(make_scene(data), gl)


def test_self_shadowing_torus(gl, make_scene):
    data = floor_scene()
    add_mesh(data, "torus", primitive="torus", major_radius=1.2, minor_radius=0.4, segments=48, sides=24)
    add_object(data, "torus", "torus", "m", translation=[0, 1.2, 0], rotation=[65, 0, 20])
    lamp(data, (-1.5, 4.0, -1.0))
    scene = make_scene(data)
    frame, stencil, _ = check(scene, gl)
    # The torus shadows itself: on its own surface turned towards the light.
    region, lit, _, instance = reference_mask(scene, frame.depth)
    assert (region & ~lit & (instance == 1)).sum() > 20


def test_thirty_overlapping_volumes_on_one_pixel(gl, make_scene):
    data = floor_scene(camera={"position": [0, 6, 4], "target": [0, 0, 0], "fov_y": 50, "near": 0.1, "far": 100})
    add_mesh(data, "plate", primitive="box", extents=[0.6, 0.02, 0.6])
    for k in range(30):
        add_object(data, f"plate{k}", "plate", "m", translation=[0, 0.5 + 0.06 * k, 0], rotation=[0, 3 * k, 0])
    lamp(data, (0.2, 4.5, 0.1), radius=40.0)
    scene = make_scene(data)
    for method in ("zpass", "zfail"):
        frame, stencil, _ = check(scene, gl, method=method)
        instance = reference_mask(scene, frame.depth)[3]
        assert stencil[instance == 0].max() == 30, method  # a floor pixel in all 30 volumes
        assert light_stats(frame)["casters_drawn"] == 31  # and the floor


def cup_mesh():
    """A cylinder without its top cap: open along one rim."""
    mesh = build_primitive("cup", "cylinder", {"radius": 0.6, "height": 1.4, "segments": 24})
    corners = mesh.positions[mesh.indices]
    top_cap = np.all(np.isclose(corners[:, :, 1], 0.7), axis=1)
    return MeshData("cup", mesh.positions, mesh.normals, mesh.indices[~top_cap], mesh.uvs)


def fin_mesh():
    """Two boxes sharing one edge (four faces on it), as one mesh."""
    box = build_primitive("fin", "box", {"extents": [1, 1, 1]})
    shifted = box.positions + np.array([1.0, 1.0, 0.0], dtype=np.float32)
    return MeshData(
        "fin",
        np.concatenate([box.positions, shifted]),
        np.concatenate([box.normals] * 2),
        np.concatenate([box.indices, box.indices + len(box.positions)]),
    )


@pytest.mark.parametrize("kind", ["cup", "card", "fin"])
def test_non_closed_mesh(gl, make_scene, kind):
    data = floor_scene()
    if kind == "card":
        add_mesh(data, "open", primitive="plane", size=[1.2, 1.2])
        add_object(data, "open", "open", "m", translation=[0.2, 1.4, 0], rotation=[50, 0, 20])
    else:
        add_mesh(data, "open", primitive="box", extents=[1, 1, 1])  # replaced below
        add_object(data, "open", "open", "m", translation=[0, 0.75, 0], rotation=[70, 10, 0])
    lamp(data, (0.8, 3.5, 1.2))
    scene = make_scene(data)
    if kind != "card":
        scene.meshes["open"] = cup_mesh() if kind == "cup" else fin_mesh()
    geometry = sv.build_geometry(scene.meshes["open"])
    assert not geometry.closed and geometry.faces == 2 * scene.meshes["open"].triangle_count
    assert sv.build_geometry(scene.meshes["floor"]).closed is False  # the floor plane casts too
    for path in ("cpu", "gpu"):
        for method in ("zpass", "zfail"):
            check(scene, gl, method=method, path=path, min_shadowed=60)


def test_light_exactly_at_a_mesh_vertex(gl, make_scene):
    data = floor_scene()
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_object(data, "box", "box", "m", translation=[0, 0.5, 0])
    lamp(data, (0.5, 1.0, 0.5))  # the box's corner (0.5, 0.5, 0.5) + (0, 0.5, 0)
    scene = make_scene(data)
    # The ray cast of a point towards the light ends on the box's corner, where it may or
    # may not count as a hit; the reference uses the limit: the box shrunk by 1e-6.
    shrunk = make_scene(data)
    shrunk.instances[1].world[:3, :3] *= 1.0 - 1e-6
    for path in ("cpu", "gpu"):
        frame, _, _ = check(scene, gl, path=path, reference_scene=shrunk)
        assert np.all(np.isfinite(frame.hdr))


@pytest.mark.parametrize("far", ["infinite", 14.0])
def test_far_plane_infinite_and_finite(gl, make_scene, far):
    # Finite far: the floor and every volume run past it (depth clamp keeps the far caps).
    data = floor_scene(
        camera={"position": [0, 1.5, 3.5], "target": [0, 0, -3], "fov_y": 60, "near": 0.1, "far": far}, size=40
    )
    add_mesh(data, "wall", primitive="box", extents=[1.2, 3, 0.3])
    add_mesh(data, "ball", primitive="sphere", radius=0.7, subdivisions=4)
    add_object(data, "wall", "wall", "m", translation=[0, 1.5, 5.0])
    add_object(data, "ball", "ball", "m", translation=[-1.2, 0.7, -3])
    lamp(data, (0, 2.5, 7.0), radius=60.0)
    scene = make_scene(data)
    assert math.isinf(scene.camera.far) == (far == "infinite")
    for path in ("cpu", "gpu"):
        frame, _, _ = check(scene, gl, path=path)
        assert light_stats(frame)["method"] == "zfail"


def test_huge_coordinate_offsets_shadow_like_the_origin(gl, make_scene):
    # Volumes are extruded in camera-relative space: a scene 1e6 away gives the same mask.
    def moved(data, offset):
        data = json.loads(json.dumps(data))
        for node in data["nodes"]:
            node["translation"] = np.add(node.get("translation", (0, 0, 0)), offset, dtype=float).tolist()
        for key in ("position", "target"):
            data["camera"][key] = np.add(data["camera"][key], offset, dtype=float).tolist()
        return make_scene(data)

    data = floor_scene()
    add_mesh(data, "torus", primitive="torus", major_radius=1.0, minor_radius=0.3)
    add_object(data, "torus", "torus", "m", translation=[0, 1.0, 0], rotation=[60, 0, 0])
    lamp(data, (0.5, 3.5, 1.5))
    near = moved(data, (0, 0, 0))
    for path in ("cpu", "gpu"):
        _, a = render(near, gl, path, "zfail")
        _, b = render(moved(data, (1e6, 0, -2e6)), gl, path, "zfail")
        assert (a != 0).sum() > 200 and np.mean((a == 0) != (b == 0)) < 0.002, path


# ---------------------------------------------------------------- statistics, scissor, receivers


def test_statistics_show_scissor_and_caster_culling(gl, make_scene):
    def scene(*lamps):
        data = floor_scene(size=20)
        add_mesh(data, "box", primitive="box", extents=[0.6, 0.6, 0.6])
        add_object(data, "near", "box", "m", translation=[1.5, 0.3, 0.5])  # under the small lamp
        add_object(data, "far", "box", "m", translation=[-4, 0.3, -2])  # outside its sphere
        add_object(data, "tall", "box", "m", translation=[-1.5, 0.3, 0.5], scale=[1, 3, 1])
        for name in lamps:
            if name == "big":
                lamp(data, (3.0, 2.5, 4.0), name="big", radius=40.0)
            else:
                lamp(data, (1.5, 1.0, 0.5), name="small", radius=1.5)
        return make_scene(data)

    both = scene("big", "small")
    frame, stencil = render(both, gl)
    small, big = light_stats(frame, "small"), light_stats(frame, "big")
    full = 96 * 72
    assert 0 < small["scissor_area"] < 0.3 * full and big["scissor_area"] == full
    assert (small["casters_drawn"], small["casters_culled"]) == (2, 2)  # the floor and "near"
    assert (big["casters_drawn"], big["casters_culled"]) == (4, 0)
    assert frame.stats["culled"]["shadow_caster"] == 2
    # The small lamp (drawn last) cleared the stencil inside its rectangle only: outside
    # it the big lamp's counts survive, inside them the small lamp's own.
    x, y, w, h = small["scissor"]
    inside = np.zeros_like(stencil, dtype=bool)
    inside[72 - (y + h) : 72 - y, x : x + w] = True
    _, only_big = render(scene("big"), gl)
    _, only_small = render(scene("small"), gl)
    assert np.array_equal(stencil[~inside], only_big[~inside])
    assert np.array_equal(stencil[inside], only_small[inside])
    assert ((only_big != 0) & ~inside & (frame.depth < 1)).sum() > 100
    assert_matches(compare(both, frame, stencil), min_lit=100, min_shadowed=30)  # the small lamp


def test_receivers_that_do_not_receive_shadows(gl, make_scene):
    data = floor_scene()
    add_mesh(data, "box", primitive="box", extents=[1, 0.2, 1])
    add_mesh(data, "ball", primitive="sphere", radius=0.4, subdivisions=3)
    add_object(data, "lid", "box", "m", translation=[0, 2.0, 0])
    add_object(data, "ball", "ball", "m", translation=[0, 0.8, 0], receive_shadows=False)
    lamp(data, (0.1, 4.0, 0.1))
    scene = make_scene(data)
    frame, stencil = render(scene, gl)
    hit = ref.raycast_instances(scene, 96, 72, cull_backfaces=True)
    ball = (hit["instance"] == 2) & ~ref.edge_band(hit["instance"])
    assert ball.sum() > 30 and (stencil[ball] == 0).all()
    assert (stencil[hit["instance"] == 0] != 0).sum() > 30  # the floor is shadowed


# ---------------------------------------------------------------- geometry and scissor (no GL)


@pytest.mark.parametrize(
    "kind, params",
    [("sphere", {"radius": 1.0, "subdivisions": 4}), ("box", {}), ("torus", {}), ("cylinder", {}), ("cone", {})],
)
def test_primitives_are_closed_after_welding(kind, params):
    mesh = build_primitive(kind, kind, params)
    geometry = sv.build_geometry(mesh)
    size = geometry.size()
    assert geometry.closed
    assert size["quad_triangles"] == 3 * mesh.triangle_count  # E = 3F / 2 on a closed mesh
    assert size["cap_triangles"] == mesh.triangle_count


def test_silhouette_of_a_sphere_is_one_loop():
    mesh = build_primitive("ball", "sphere", {"radius": 1.0, "subdivisions": 4})
    geometry = sv.build_geometry(mesh)
    lit = sv.facing(geometry, np.array([0.0, 0.0, 5.0, 1.0]), 1e-9)
    quads = sv.silhouette_triangles(geometry, lit, False).reshape(-1, 6)[:, [0, 1, 2, 5]]
    # Each silhouette quad keeps two corners; every kept vertex is on two silhouette edges.
    kept = quads[quads < geometry.corners]
    assert len(kept) == 2 * len(quads)
    keys = sv.weld(mesh.positions[geometry.corner_vertex[kept]], 1e-6)
    assert np.all(np.bincount(keys) == 2)
    assert 0 < len(quads) < 0.1 * len(geometry.quads)


def test_scissor_rect_bounds_the_projected_sphere():
    # Spheres around a camera at (0, 1, 2.5): in view, off screen, across the eye plane, behind.
    camera = Camera(position=(0.0, 1.0, 2.5), target=(0.0, 0.0, 0.0), fov_y=50.0, near=0.1)
    size = (160, 120)
    view = View.of(camera, size)
    rng = np.random.default_rng(4)
    for _ in range(150):
        center, radius = rng.uniform(-4, 4, 3), rng.uniform(0.2, 2.0)
        rect = sphere_rect(center, radius, view)
        d = rng.normal(size=(4000, 3))
        points = center + radius * d / np.linalg.norm(d, axis=1, keepdims=True)
        row, col, _ = ref.project_to_window(camera, *size, points)
        forward = np.subtract(camera.target, camera.position)
        front = (points - camera.position) @ (forward / np.linalg.norm(forward)) > camera.near
        inside = front & (col > -0.5) & (col < size[0] - 0.5) & (row > -0.5) & (row < size[1] - 0.5)
        if rect is None:
            continue
        x, y, w, h = rect
        gx, gy = col[inside] + 0.5, size[1] - (row[inside] + 0.5)  # GL window coordinates
        assert np.all((gx >= x) & (gx <= x + w) & (gy >= y) & (gy <= y + h))
        if inside.sum() == front.sum() and front.all():  # wholly on screen: tight
            assert gx.min() - x < 1.5 and x + w - gx.max() < 1.5
            assert gy.min() - y < 1.5 and y + h - gy.max() < 1.5


def test_scissor_rect_with_the_camera_inside_or_beside_the_sphere():
    camera = Camera(position=(0.0, 0.0, 0.0), target=(0.0, 0.0, -1.0), fov_y=60.0, near=0.1)
    view = View.of(camera, (96, 72))  # aspect 4 / 3
    assert sphere_rect((0.5, 0.0, -0.5), 1.0, view) is None  # eye inside
    # Beside the eye, half in front: the rectangle runs to the right edge of the screen.
    x, y, w, h = sphere_rect((1.2, 0.0, 0.0), 1.0, view)
    assert x + w == 96 and 48 < x < 96 and (y, h) == (0, 72)


# ---------------------------------------------------------------- degenerate input


def _box_obj_with_degenerate_triangles(path):
    """A closed unit box, plus zero-area triangles: a repeated vertex, three collinear
    points along an edge, and a sliver with one vertex duplicated at a corner."""
    box = build_primitive("b", "box", {"extents": [1, 1, 1]})
    p, f = box.positions.astype(float), box.indices.astype(int)
    corner = p[f[0, 0]]
    extra_p = np.array([corner, corner + [0.0, 0.0, 0.0], (p[f[0, 0]] + p[f[0, 1]]) / 2])
    base_index = len(p)
    extra_f = [
        [f[0, 0], f[0, 0], f[0, 1]],  # repeated vertex
        [f[0, 0], base_index + 2, f[0, 1]],  # collinear along an edge
        [base_index, base_index + 1, f[3, 2]],
    ]  # two coincident vertices
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.vstack([p, extra_p])]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.vstack([f, extra_f])]
    path.write_text("\n".join(lines) + "\n")


def test_degenerate_triangles_cast_the_same_shadow(gl, make_scene, tmp_path):
    _box_obj_with_degenerate_triangles(tmp_path / "box.obj")
    frames = {}
    for kind, mesh in (("clean", {"primitive": "box", "extents": [1, 1, 1]}), ("degenerate", {"file": "box.obj"})):
        data = floor_scene()
        add_mesh(data, "box", **mesh)
        add_object(data, "box", "box", "m", translation=[0.0, 0.8, 0.0], rotation=[0, 20, 0])
        lamp(data, (1.6, 2.4, 1.4))
        scene = make_scene(data)
        frames[kind] = check(scene, gl)
    clean, degenerate = frames["clean"][0], frames["degenerate"][0]
    assert np.isfinite(degenerate.hdr).all()
    # Same shadow; colours may differ on the box itself (the file's normals are
    # trimesh's smooth vertex normals), so compare the floor only.
    floor = (clean.depth < 1) & (np.abs(clean.depth - degenerate.depth) < 1e-7)
    np.testing.assert_array_equal(frames["clean"][1][floor] == 0, frames["degenerate"][1][floor] == 0)


# ---------------------------------------------------------------- caster shape (accuracy knob)


def test_convex_hull_casters_cast_the_hull_shadow(gl, make_scene):
    """RenderOptions.volume_casters='convex_hull': on the floor, the stencil equals the ray-cast
    shadow of the casters' hulls, not of the meshes: the torus's hole is shadowed. (The
    caster's own surface lies inside its hull and is not compared.)"""
    data = floor_scene()
    add_mesh(data, "ring", primitive="torus", major_radius=0.9, minor_radius=0.25, segments=32, sides=12)
    add_object(data, "ring", "ring", "m", translation=[0.0, 1.4, 0.0])
    lamp(data, (0.2, 4.5, 0.4))
    scene = make_scene(data)
    hulls = make_scene(data)
    ring = hulls.meshes["ring"]
    hull = trimesh.Trimesh(ring.positions.astype(np.float64), ring.indices, process=False).convex_hull
    hulls.meshes["ring"] = MeshData("ring", hull.vertices, hull.vertex_normals, hull.faces)
    with Renderer(scene, context=gl, options=RenderOptions(volume_casters="convex_hull")) as renderer:
        frame = renderer.render()
        stencil = renderer.read_stencil()
    assert frame.plan.passes_of("stencil_volumes")[0].caster_shape == "convex_hull"
    exact, exact_stencil = render(scene, gl)
    for shot, mask, reference in ((frame, stencil, hulls), (exact, exact_stencil, None)):
        region, lit, band, instance = reference_mask(scene, shot.depth, reference_scene=reference)
        floor = region & (instance == 0) & ~band
        assert floor.sum() > 3000 and (~lit & floor).sum() > 150
        assert not (floor & (lit != (mask == 0))).any()
    hole = (stencil != 0) & (exact_stencil == 0)
    assert hole.sum() > 50  # the light through the hole is gone: the knob changes the image


def test_part_hulls_keep_the_gap_between_parts(gl, tmp_path):
    """A caster mesh of two separate boxes: the hull of each part is the part itself, so
    'part_hulls' casts exactly the mesh's shadow (stencil equal), while the whole mesh's
    hull also shadows the gap between them."""
    box = trimesh.creation.box(extents=[0.6, 0.6, 0.6])
    pair = trimesh.util.concatenate(
        [box.copy().apply_translation([-0.8, 1.2, 0]), box.copy().apply_translation([0.8, 1.2, 0])]
    )
    pair.export(tmp_path / "pair.obj")
    data = floor_scene()
    add_mesh(data, "pair", file="pair.obj")
    add_object(data, "pair", "pair", "m")
    lamp(data, (0.0, 4.0, 0.3))
    scene = scene_from_dict(data, tmp_path)
    stencils = {}
    for shape in ("exact", "part_hulls", "convex_hull"):
        with Renderer(scene, context=gl, options=RenderOptions(volume_casters=shape)) as renderer:
            renderer.render()
            stencils[shape] = renderer.read_stencil()
    np.testing.assert_array_equal(stencils["part_hulls"] != 0, stencils["exact"] != 0)
    gap = (stencils["convex_hull"] != 0) & (stencils["exact"] == 0)
    assert gap.sum() > 100
