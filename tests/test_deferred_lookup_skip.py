"""The deferred light pass of one shadow-mapped light leaves the pixels the light adds
nothing to (outside a spot's cone or a light's radius, N.L <= 0 for the BRDF) before
the shadow lookup (deferred_light.frag): the image must stay the forward path's, to
float rounding, and the scene must hold such pixels for the test to mean anything."""

import numpy as np
import pytest

from glrender.options import RenderOptions
from glrender.renderer import Renderer
from scenes import add_light, add_material, add_mesh, add_object, base

LIGHTS = {
    "spot": {"type": "spot", "direction": [0.3, -1, -0.2], "inner_angle": 25, "outer_angle": 40, "intensity": 6.0},
    "point": {"type": "point", "radius": 3.5, "intensity": 4.0},
    "directional": {"type": "directional", "direction": [-0.5, -1.0, -0.4], "intensity": 2.0},
}


def scene_with(kind: str, intensity_scale: float = 1.0) -> dict:
    data = base(width=112, height=84, ambient=[0.05, 0.05, 0.05], camera={"position": [0, 3, 6], "target": [0, 0.3, 0]})
    add_material(data, "phong", model="blinn-phong", shininess=30)
    add_material(data, "rough", model="cook-torrance", roughness=0.5)
    add_mesh(data, "floor", primitive="plane", size=[8, 8])
    add_mesh(data, "ball", primitive="sphere", radius=0.7, subdivisions=3)
    add_mesh(data, "box", primitive="box", extents=[0.8, 1.2, 0.8])
    add_object(data, "floor", "floor", "phong")
    add_object(data, "ball", "ball", "rough", translation=[-0.8, 0.7, 0])
    add_object(data, "box", "box", "phong", translation=[1.1, 0.6, -0.4])
    light = dict(LIGHTS[kind], shadows="map")
    light["intensity"] *= intensity_scale
    add_light(data, "light", (0.5, 2.8, 1.0), **light)
    return data


def render(scene, gl, shading: str):
    with Renderer(scene, context=gl, options=RenderOptions(shading=shading)) as renderer:
        return renderer.render()


@pytest.mark.parametrize("kind", sorted(LIGHTS))
def test_skipped_pixels_keep_the_forward_image(gl_default, make_scene, kind):
    gl = gl_default
    scene = make_scene(scene_with(kind))
    forward, deferred = render(scene, gl, "forward"), render(scene, gl, "deferred")
    assert "deferred_lighting" in {p.kind for p in deferred.plan.passes}
    assert any("HAS_SHADOW_MAP" in str(v) for v in deferred.plan.variants())
    scale = np.maximum(np.abs(forward.hdr), 1e-2)
    assert float(np.max(np.abs(forward.hdr - deferred.hdr) / scale)) <= 1e-5
    assert int(np.abs(forward.srgb.astype(int) - deferred.srgb).max()) <= 1
    # The pixels the light adds nothing to: the light's frame equals the ambient-only frame there.
    unlit = render(make_scene(scene_with(kind, intensity_scale=0.0)), gl, "forward")
    surface = forward.depth < 1.0
    dark = surface & np.all(forward.hdr == unlit.hdr, axis=-1)
    assert dark.sum() >= 0.01 * surface.sum()  # the skip is exercised (directional: back faces only)
    assert (surface & ~dark).sum() >= 0.1 * surface.sum()  # and so is the lookup
