"""Finite shadow volumes (RenderOptions.volume_extent="receivers") and per-caster
z-pass/z-fail (volume_method="per_caster") against the paper's infinite volumes and the
CPU reference (trimesh ray casts, as in test_shadow_volumes).

A volume cut by a plane behind every receiver (and the eye, for z-pass) counts the
same at every receiver; only depth rounding on the shorter sides may flip a pixel
where a volume side meets a receiver, i.e. on a shadow edge.
"""

import math

import numpy as np
import pytest
from test_shadow_volumes import (
    assert_matches,
    compare,
    floor_scene,
    in_shadow,
    lamp,
    near_corners,
    wall_shadow_scene,
)

from glrender import volume_bounds as vb
from glrender.culling import instance_boxes
from glrender.options import RenderOptions
from glrender.plan import StencilVolumesPass
from glrender.reference import edge_band
from glrender.renderer import Renderer
from glrender.view import View
from scenes import add_light, add_mesh, add_object

FLIPS = 0.001  # at most this fraction of the compared pixels, all on shadow edges


def render(scene, gl, **options):
    with Renderer(scene, context=gl, options=RenderOptions(**options)) as renderer:
        frame = renderer.render()
        return frame, renderer.read_stencil()


def volume_passes(frame):
    return [p for p in frame.plan.passes if isinstance(p, StencilVolumesPass)]


def box_ball(data, ball_at=(1.2, 0.9, 0.3)):
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=4)
    add_object(data, "box", "box", "m", translation=[-1.0, 0.5, 0.0], rotation=[0, 30, 0])
    add_object(data, "ball", "ball", "m", translation=list(ball_at))
    return data


def overhead():
    data = box_ball(floor_scene())
    lamp(data, (0.5, 3.5, 1.5))
    return data, "zpass"


def camera_in_shadow():
    data = wall_shadow_scene()
    return data, "zfail"


def light_near_camera():
    data = box_ball(floor_scene())
    lamp(data, (2.2, 3.0, 5.4), radius=20.0)  # the camera is at (0, 4, 6)
    return data, "zpass"


def grazing():
    # 3 degrees above the floor, a directional light.
    data = floor_scene(
        camera={"position": [0, 9, 7], "target": [-4, 0, 0], "fov_y": 60, "near": 0.1, "far": 100}, size=24
    )
    add_mesh(data, "box", primitive="box", extents=[1, 1, 1])
    add_object(data, "box", "box", "m", translation=[1.5, 0.5, 0])
    direction = [-math.cos(math.radians(3)), -math.sin(math.radians(3)), 0.0]
    add_light(data, "lamp", (0, 0, 0), type="directional", intensity=2.0, shadows="volume", direction=direction)
    return data, "zpass"


def spot():
    data = box_ball(floor_scene())
    lamp(data, (0.5, 3.5, 1.5), type="spot", direction=[-0.1, -1, -0.2], outer_angle=40, inner_angle=30, radius=6.0)
    return data, "zpass"


CASES = {
    "overhead": overhead,
    "camera in shadow": camera_in_shadow,
    "light near camera": light_near_camera,
    "grazing": grazing,
    "spot": spot,
}


def random_boxes(rng):
    """Six boxes of random sizes and places over a floor, a point light above them."""
    data = floor_scene(size=14)
    for k in range(6):
        add_mesh(data, f"b{k}", primitive="box", extents=list(rng.uniform(0.3, 1.5, 3)))
        add_object(data, f"b{k}", f"b{k}", "m", translation=list(rng.uniform([-4, 0, -4], [4, 3, 4])))
    lamp(data, (0.0, 6.0, 0.0), radius=12.0)
    return data


@pytest.mark.parametrize(
    "case, path", [(case, "cpu") for case in CASES] + [("overhead", "gpu"), ("camera in shadow", "gpu")]
)
def test_finite_volumes_shadow_like_infinite_ones(gl_default, make_scene, case, path):
    data, method = CASES[case]()
    scene = make_scene(data)
    infinite, s_inf = render(scene, gl_default, volume_path=path)
    finite, s_fin = render(scene, gl_default, volume_path=path, volume_extent="receivers")
    (passes,) = volume_passes(finite)
    assert passes.method == method and volume_passes(infinite)[0].method == method
    assert sum(p is not None for p in passes.extrusion_planes) >= 1  # the cut is in use
    assert finite.stats["lights"]["lamp"]["shadow_triangles"] > 0
    result = compare(scene, finite, s_fin)
    assert_matches(result, min_shadowed=60)  # against the ray-cast reference
    lit_inf, lit_fin = s_inf == 0, s_fin == 0
    flips = lit_inf != lit_fin
    region = infinite.depth < 1.0
    assert (flips & region).sum() <= FLIPS * region.sum()
    assert not (flips & region & ~edge_band(lit_inf)).any()  # only on shadow edges
    same = np.broadcast_to(~flips[..., None], infinite.hdr.shape)
    assert np.array_equal(infinite.hdr[same], finite.hdr[same])


def test_default_plan_keeps_infinite_volumes_and_one_method(gl_default, make_scene):
    data, _ = camera_in_shadow()
    frame, _ = render(make_scene(data), gl_default, volume_method=None)
    (passes,) = volume_passes(frame)
    assert passes.extrusion_planes == () and passes.caster_methods == ()
    assert all(dict(d.variant.defines).get("FINITE_EXTRUSION") is None for d in passes.draws)


def test_planes_hold_every_receiver_and_the_eye(make_scene):
    # Random casters and lights over a floor: each chosen plane has all receiver corners
    # and the eye on its side, the caster box too, and every light ray through the
    # caster box's corners crosses it forwards.
    rng = np.random.default_rng(7)
    scene = make_scene(random_boxes(rng))
    view = View.of(scene.camera, (96, 72))
    casters = tuple(range(1, 7))
    chosen = 0
    for _ in range(20):
        light = scene.lights[0]
        light.position = rng.uniform([-6, 0.5, -6], [6, 7, 6])
        points = vb.receiver_points(scene, light, tuple(range(7)), view.eye)
        planes = vb.extrusion_planes(scene, light, casters, points, view)
        centres, extents = instance_boxes(scene, casters)
        corners = vb.box_corners(centres, extents)
        for plane, box in zip(planes, corners):
            if plane is None:
                continue
            chosen += 1
            n, k = np.array(plane[:3]), plane[3]
            assert (points @ n <= k).all() and view.eye @ n <= k and (box @ n <= k).all()
            assert ((box - light.position) @ n > 0).all()
    assert chosen > 40


def test_per_caster_method_caps_only_the_volumes_at_the_near_plane(gl_default, make_scene):
    data, _ = camera_in_shadow()
    add_mesh(data, "cube", primitive="box", extents=[0.6, 0.6, 0.6])
    add_object(data, "cube", "cube", "m", translation=[-1.5, 0.3, -1.0])
    scene = make_scene(data)
    assert in_shadow(scene, near_corners(scene)).all()
    per_caster, s_pc = render(scene, gl_default, volume_method="per_caster")
    zfail, s_zf = render(scene, gl_default, volume_method="zfail")
    (passes,) = volume_passes(per_caster)
    methods = dict(zip((scene.instances[d.instance].name for d in passes.draws), passes.caster_methods))
    assert methods == {"floor": "zpass", "wall": "zfail", "post": "zpass", "cube": "zpass"}
    assert per_caster.stats["lights"]["lamp"]["shadow_triangles"] < zfail.stats["lights"]["lamp"]["shadow_triangles"]
    assert_matches(compare(scene, per_caster, s_pc), min_shadowed=60)
    assert np.array_equal(s_pc == 0, s_zf == 0)
    assert np.array_equal(per_caster.hdr, zfail.hdr)
