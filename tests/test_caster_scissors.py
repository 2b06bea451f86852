"""Per-caster scissor rectangles for shadow volumes (RenderOptions.caster_scissors, the
default): the same triangles drawn inside a rectangle holding every receiver point
the caster's volume can hold, so the stencil at every receiver pixel and the image are
bit-identical to the light-rectangle scissor (the paper's)."""

import numpy as np
import pytest
from test_shadow_volumes import floor_scene, lamp
from test_volume_extent import CASES, random_boxes, render, volume_passes

from glrender import volume_bounds as vb
from glrender.culling import instance_boxes
from glrender.view import View
from scenes import add_mesh, add_object


@pytest.mark.parametrize(
    "case, path, method",
    [(case, "cpu", None) for case in CASES]
    + [("overhead", "gpu", None), ("camera in shadow", "gpu", None), ("camera in shadow", "cpu", "per_caster")],
)
def test_caster_scissors_keep_stencil_and_image_bit_identical(gl_default, make_scene, case, path, method):
    data, expected = CASES[case]()
    scene = make_scene(data)
    light_only, s_light = render(scene, gl_default, volume_path=path, volume_method=method, caster_scissors=False)
    scissored, s_caster = render(scene, gl_default, volume_path=path, volume_method=method)
    (passes,) = volume_passes(scissored)
    assert volume_passes(light_only)[0].caster_scissors == ()
    full = scissored.depth.shape[1] * scissored.depth.shape[0]
    light_area = full if passes.scissor is None else passes.scissor[2] * passes.scissor[3]
    assert min(r[2] * r[3] for r in passes.caster_scissors) < 0.5 * light_area  # the cut is in use
    region = light_only.depth < 1.0
    assert np.array_equal(s_light[region], s_caster[region])
    assert np.array_equal(light_only.hdr, scissored.hdr)
    assert (s_light[region] != 0).sum() > 60  # there are shadows to keep


def ray_hits_box(origins, targets, lo, hi):
    """Whether the segments origins -> targets (N, 3) cross the box [lo, hi] (slab test)."""
    d = targets - origins
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (lo - origins) / d, (hi - origins) / d
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return (near <= far) & (far >= 0) & (near <= 1)


def test_rects_hold_every_receiver_point_a_caster_shadows(make_scene):
    # Random boxes over a floor and random point lights: every floor or box point in the
    # shadow of a caster's box, on screen, projects inside that caster's
    # rectangle (an independent test: segments to the light against the box's slabs).
    rng = np.random.default_rng(11)
    scene = make_scene(random_boxes(rng))
    view = View.of(scene.camera, (96, 72))
    casters, receivers = tuple(range(1, 7)), tuple(range(7))
    centres, extents = instance_boxes(scene, receivers)
    samples = rng.uniform(centres.min(0) - extents.max(0), centres.max(0) + extents.max(0), (80000, 3))
    inside_receiver = np.zeros(len(samples), bool)
    for c, e in zip(centres, extents):
        inside_receiver |= np.all(np.abs(samples - c) <= e, axis=1)
    points_all = samples[inside_receiver]
    clip = points_all @ view.clip_from_world[:3, :3].T + view.clip_from_world[:3, 3]
    clip = np.c_[clip, points_all @ view.clip_from_world[3, :3] + view.clip_from_world[3, 3]]
    in_front = clip[:, 2] + clip[:, 3] > 0
    pixel = (clip[:, :2] / clip[:, 3:] + 1) / 2 * view.size
    in_front &= np.all((pixel >= 0) & (pixel <= view.size), axis=1)  # on screen
    checked = bounded = small = 0
    for _ in range(12):
        light = scene.lights[0]
        light.position = rng.uniform([-6, 0.5, -6], [6, 7, 6])
        points = vb.receiver_points(scene, light, receivers, None)
        planes = vb.extrusion_planes(scene, light, casters, points, view)
        rects = vb.caster_rects(scene, light, casters, planes, view)
        c_centres, c_extents = instance_boxes(scene, casters)
        for rect, c, e in zip(rects, c_centres, c_extents):
            if rect is None:
                continue
            bounded += 1
            lit_ball = np.linalg.norm(points_all - light.position, axis=1) <= light.radius
            shadowed = ray_hits_box(points_all, np.broadcast_to(light.position, points_all.shape), c - e, c + e)
            chosen = shadowed & in_front & lit_ball
            x, y, w, h = rect
            inside = (pixel[:, 0] >= x) & (pixel[:, 0] <= x + w) & (pixel[:, 1] >= y) & (pixel[:, 1] <= y + h)
            assert inside[chosen].all()
            checked += int(chosen.sum())
            small += w * h < 0.5 * view.size[0] * view.size[1]
    assert bounded > 40 and small > 20 and checked > 1000


def test_per_caster_method_is_the_default_and_renders_like_the_per_light_choice(gl_default, make_scene):
    # Random casters around a camera standing in a wall's shadow (z-fail for the wall):
    # the default (z-pass for the casters that cannot reach the near rectangle) gives the
    # image and the lit stencil of the per-light choice (z-fail for all) bit for bit.
    rng = np.random.default_rng(3)
    camera = {"position": [0, 1.5, 3.5], "target": [0, 0, -3], "fov_y": 60, "near": 0.1, "far": 100}
    mixed = 0
    for _ in range(4):
        data = floor_scene(camera=camera, size=16)
        add_mesh(data, "wall", primitive="box", extents=[1.2, 3, 0.3])
        add_object(data, "wall", "wall", "m", translation=[0, 1.5, 5.0])
        for k in range(4):
            shape = (
                {"primitive": "sphere", "radius": 0.4} if k % 2 else {"primitive": "box", "extents": [0.6, 0.9, 0.5]}
            )
            add_mesh(data, f"o{k}", **shape)
            add_object(data, f"o{k}", f"o{k}", "m", translation=list(rng.uniform([-3, 0.3, -5], [3, 1.5, 2])))
        lamp(data, tuple(rng.uniform([-2, 1.5, 6], [2, 3.5, 8])), radius=40.0)
        scene = make_scene(data)
        default, s_default = render(scene, gl_default)
        per_light, s_light = render(scene, gl_default, volume_method=None)
        (passes,) = volume_passes(default)
        assert volume_passes(per_light)[0].caster_methods == ()
        mixed += len(set(passes.caster_methods)) == 2
        region = per_light.depth < 1.0
        assert np.array_equal((s_default == 0)[region], (s_light == 0)[region])
        assert (s_light[region] != 0).sum() > 60
        assert np.array_equal(default.hdr, per_light.hdr)
    assert mixed == 4
