"""Casters near a point or spot light, off the axis of the cube face (or spot) that
holds them: their depth along that axis (what the near plane clips) is less than
their distance from the light. A near plane set from the distance clipped them
away and their shadows were missing (the TreeScene's light_back lost part of
foliage3's shadow at every map size). Pixels against the CPU ray cast."""

import numpy as np
import pytest
from test_shadow_maps import errors, reference_mask, visibility

from glrender import shadow_map_views
from glrender.transforms import look_from, look_rotation
from scenes import add_light, add_material, add_mesh, add_object, base

LIGHT = np.array([0.0, 3.0, 0.0])
TOWARDS_CORNER = np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)  # a cube corner: 55 degrees off each face's axis
SPOT = {"type": "spot", "direction": [0.0, -1.0, 0.0], "outer_angle": 65, "inner_angle": 62}


def near_caster_scene(light):
    """A ball 1.2 from the light towards a cube corner, its shadow on a floor that casts none."""
    data = base(
        width=96,
        height=72,
        camera={"position": [4.0, 5.0, 7.5], "target": [2.2, 0.0, 2.2], "fov_y": 40, "near": 0.1, "far": 100},
    )
    add_material(data, "m", diffuse=[0.8, 0.8, 0.8])
    add_mesh(data, "floor", primitive="plane", size=[14, 14])
    add_object(data, "floor", "floor", "m", cast_shadows=False)
    add_mesh(data, "ball", primitive="sphere", radius=0.25, subdivisions=3)
    add_object(data, "ball", "ball", "m", translation=list(LIGHT + 1.2 * TOWARDS_CORNER))
    light = dict(light, intensity=3.0, shadows="map", shadow_map={"size": 256, "filter": "pcf3"})
    add_light(data, "light", list(LIGHT), **light)
    return data


@pytest.mark.parametrize("light", [{"type": "point"}, SPOT], ids=["point", "spot"])
def test_a_caster_off_the_axis_near_the_light_keeps_its_shadow(gl_default, make_scene, light):
    scene = make_scene(near_caster_scene(light))
    vis, _frame = visibility(scene, gl_default)
    mask, valid, _ = reference_mask(scene)
    assert (~mask & valid).sum() > 100  # the ball's shadow is in view
    mean, gross = errors(vis, mask, valid)
    assert mean < 0.01 and gross < 0.002, (mean, gross)


def test_near_plane_is_below_every_casters_depth_in_each_view(make_scene):
    """The planned near plane against the casters' vertices inside each view's frustum."""
    for light in ({"type": "point"}, SPOT):
        scene = make_scene(near_caster_scene(light))
        views = shadow_map_views.light_views(scene, scene.camera, scene.lights[0], [1])
        ball = scene.instances[1]
        points = scene.meshes[ball.mesh].positions.astype(np.float64) + np.asarray(ball.world)[:3, 3]
        drawn = 0
        for view in views.views:
            eye = points @ view.view[:3, :3].T + view.view[:3, 3]
            depth = -eye[:, 2]
            inside = (depth > 0) & np.all(np.abs(eye[:, :2]) <= views.tan_half * depth[:, None], axis=1)
            drawn += int(inside.any())
            assert np.all(depth[inside] >= views.near), (light["type"], depth[inside].min(), views.near)
        assert drawn >= 1


def test_least_view_depth_bounds_the_balls_points_inside_the_pyramid():
    """Against points sampled in random balls (and each ball's lowest point): never above
    their least depth inside the view's pyramid, and equal to it where the lowest point is
    inside (the bound is exact there)."""
    rng = np.random.default_rng(7)
    view = look_from((0.3, -0.2, 0.5), look_rotation((0.2, -1.0, 0.4)))
    tan_half = 1.05
    centers = rng.uniform(-4.0, 4.0, (300, 3))
    radii = rng.uniform(0.05, 1.5, 300)
    bound = shadow_map_views.least_view_depth(view, tan_half, centers, radii)
    unit = rng.normal(size=(4000, 3))
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    ball = unit * rng.uniform(0.0, 1.0, (4000, 1)) ** (1.0 / 3.0)
    ball = np.vstack([ball, view[2, :3]])  # + the lowest point (eye +z, least depth)
    exact = 0
    for c, r, b in zip(centers, radii, bound):
        eye = (c + r * ball) @ view[:3, :3].T + view[:3, 3]
        depth = -eye[:, 2]
        inside = (depth > 0) & np.all(np.abs(eye[:, :2]) <= tan_half * depth[:, None], axis=1)
        if not inside.any():
            continue
        assert b <= depth[inside].min() + 1e-9, (c, r, b, depth[inside].min())
        if inside[-1]:
            exact += 1
            assert b >= depth[-1] - 1e-9, (b, depth[-1])
    assert exact >= 20
