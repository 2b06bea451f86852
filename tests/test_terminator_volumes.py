"""The shadow terminator under stencil shadow volumes (glrender/terminator_volumes.py).

A lone smooth-shaded 16-segment sphere: its band (geometric N.L < 0 < smooth N.L)
was dark up to a true-sphere N.L of 0.15-0.19; now the shadowed image is the
unshadowed one bit for bit, and no pixel darker than it lies past the analytic
terminator. A box's shadow over the band stays where the CPU ray cast puts it.
"""

import numpy as np
import pytest
from test_soft_shadows import lone_sphere, shadowed_and_plain

from glrender import reference as ref
from glrender.frame_plan import build_plan
from glrender.options import RenderOptions
from scenes import add_mesh, add_object


def volume_sphere(kind, segments_power=2, size=96):
    data = lone_sphere(kind, segments_power)
    data["settings"].update(width=size, height=size)
    light = data["nodes"][-1]["light"]
    light.pop("shadow_map")
    light["shadows"] = "volume"
    return data


def true_sphere_nl(scene):
    """Per pixel: whether the unit sphere is hit, the points and their analytic N.L."""
    origins, dirs = ref.camera_rays(scene.camera, scene.settings.width, scene.settings.height)
    t = ref.intersect_sphere(origins, dirs, [0, 0, 0], 1.0)
    points = origins + np.where(np.isfinite(t), t, 0.0)[..., None] * dirs
    L, _ = ref.light_vectors(scene.lights[0], points)
    return np.isfinite(t), np.einsum("...i,...i->...", points, L)


def band(scene, shadowed, plain, threshold=0.02):
    """The largest analytic N.L among sphere pixels darker than the unshadowed shading by more
    than `threshold` of its peak."""
    hit, nl = true_sphere_nl(scene)
    a, b = shadowed.hdr.mean(axis=-1), plain.hdr.mean(axis=-1)
    assert (hit & (np.abs(nl) < 0.05)).sum() > 30  # the terminator is in view
    dark = hit & (b - a > threshold * b[hit].max())
    return float(nl[dark].max()) if dark.any() else 0.0


@pytest.mark.parametrize(
    "kind, method, shading",
    [("directional", "zfail", "forward"), ("point", "zpass", "forward"), ("spot", "zfail", "deferred")],
)
def test_band_of_a_16_segment_sphere_is_lit(gl_default, make_scene, kind, method, shading):
    scene = make_scene(volume_sphere(kind))
    options = RenderOptions(volume_method=method, shading=shading, volume_terminator="band")
    shadowed, plain = shadowed_and_plain(scene, gl_default, options)
    assert "terminator_band" in [p.kind for p in shadowed.plan.passes]
    assert band(scene, shadowed, plain) < 0.01
    np.testing.assert_array_equal(shadowed.hdr, plain.hdr)  # a lone convex caster shadows nothing lit


def test_a_box_shadow_over_the_band_stays(gl_default, make_scene):
    data = volume_sphere("directional", size=128)
    towards = -np.array([-1.0, -0.2, 0.3]) / np.linalg.norm([-1.0, -0.2, 0.3])
    p = np.array([0.0, 0.0, 1.0]) - towards[2] * towards  # the terminator's point nearest the camera
    p /= np.linalg.norm(p)
    add_mesh(data, "box", primitive="box", extents=[0.5, 0.5, 0.5])
    add_object(data, "box", "box", "m", translation=list(p + 2.0 * towards))
    scene = make_scene(data)
    shadowed, plain = shadowed_and_plain(scene, gl_default, RenderOptions(volume_terminator="band"))
    hit, nl = true_sphere_nl(scene)
    w, h = scene.settings.width, scene.settings.height
    points = ref.depth_to_world(shadowed.depth, scene.camera, w, h)
    normals = points / np.linalg.norm(points, axis=-1, keepdims=True)
    scene.instances[0].cast_shadows = False  # the box's shadow alone
    box_lit = ref.shadow_mask(scene, scene.lights[0], points, normals, hit)
    lit = plain.hdr.mean(axis=-1)
    visible = np.where(lit > 1e-7, shadowed.hdr.mean(axis=-1) / np.maximum(lit, 1e-30), np.nan)
    strip = hit & (nl > 0.0) & (nl < 0.2) & (lit > 1e-7) & ~ref.edge_band(box_lit)
    assert (strip & ~box_lit).sum() > 20 and (strip & box_lit).sum() > 20
    assert (visible[strip & ~box_lit] == 0.0).all()  # the box's shadow on the band is dark
    assert (visible[strip & box_lit] == 1.0).all()  # the rest of the band is lit


@pytest.mark.parametrize("shading", ["flat", "smooth"])
def test_only_smooth_casters_get_a_band_pass(make_scene, shading):
    data = volume_sphere("point")
    add_mesh(data, "box", primitive="box", extents=[0.5, 0.5, 0.5])
    add_object(data, "box", "box", "m", translation=[1.5, 0.0, 0.0])
    if shading == "flat":
        data["materials"]["m"]["shading"] = "flat"
    plan = build_plan(make_scene(data), options=RenderOptions(volume_terminator="band"))
    bands = [p for p in plan.passes if p.kind == "terminator_band"]
    labels = " ".join(v.label for v in plan.variants())
    if shading == "flat":  # flat sphere and box: the plan of before, no band define
        assert not bands and "TERMINATOR_BAND" not in labels
    else:
        assert len(bands) == 1 and [d.instance for d in bands[0].draws] == [0]  # the ball, not the box
        assert "TERMINATOR_BAND" in labels


def test_the_band_is_opt_in(make_scene):
    """By default a smooth sphere under a volume light keeps the paper's plan: no band pass, no
    band define (the band costs about 2.5x the light's passes)."""
    plan = build_plan(make_scene(volume_sphere("point")))
    assert "terminator_band" not in [p.kind for p in plan.passes]
    assert "TERMINATOR_BAND" not in " ".join(v.label for v in plan.variants())
