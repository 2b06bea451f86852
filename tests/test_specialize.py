"""Forward lighting variants specialised to what a draw knows (glrender/specialize.py,
RenderOptions.specialize): the per-light masks lights.glsl folds, NORMALS_NONZERO where a
mesh's vertex normals cannot interpolate to zero, a one-pass draw's constant ambient term.
The images are the generic code's, bit for bit (HDR floats and sRGB bytes), on every
shading path that draws forward variants."""

import math

import numpy as np
import pytest

from glrender.geometry import build_primitive
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene import Light
from glrender.specialize import NORMALS_DEFINE, light_kind_defines, normal_margin, normals_nonzero
from scenes import add_light, add_material, add_mesh, add_object, base


def light(kind, radius=math.inf):
    return Light(kind, kind, radius=radius)


def test_light_kind_masks_name_each_light_by_its_bit():
    lights = [light("directional"), light("spot", 9.0), light("point"), light("point", 5.0)]
    assert light_kind_defines(lights) == {
        "LIGHT_DIRECTIONAL_MASK": 0b0001,
        "LIGHT_POSITIONAL_MASK": 0b1110,
        "LIGHT_UNBOUNDED_MASK": 0b0100,
        "LIGHT_CONELESS_MASK": 0b1101,
    }
    # Directional lights only: no positional code to fold; all spots: no cone to leave out.
    assert light_kind_defines([light("directional"), light("directional")]) == {}
    assert light_kind_defines([light("spot", 3.0), light("spot", 4.0)]) == {"LIGHT_POSITIONAL_MASK": 0b11}


def tilted_triangle(angle):
    """One triangle whose vertex normals are +z, +z and +z turned by `angle` about x."""
    n2 = [0.0, -math.sin(angle), math.cos(angle)]
    return np.array([[0, 0, 1], [0, 0, 1], n2], dtype=np.float32), np.array([[0, 1, 2]], dtype=np.uint32)


@pytest.mark.parametrize("angle", [0.0, 0.5, 1.2, 2.5])
def test_normal_margin_is_the_least_cosine_to_the_mean(angle):
    normals, indices = tilted_triangle(angle)
    # By hand: the mean lies in the y-z plane at angle a from +z with tan a = sin t / (2 + cos t);
    # past 90 degrees from the mean a normal no longer bounds the length (margin 0).
    a = math.atan2(math.sin(angle), 2.0 + math.cos(angle))
    expected = max(min(math.cos(a), math.cos(angle - a)), 0.0)
    assert normal_margin(normals, indices) == pytest.approx(expected, abs=1e-6)
    # Any convex combination of the three is at least that long.
    weights = np.random.default_rng(1).dirichlet([1, 1, 1], size=2000)
    lengths = np.linalg.norm(weights @ normals.astype(np.float64), axis=1)
    assert lengths.min() >= expected - 1e-6


def test_normals_that_can_cancel_have_no_margin():
    normals, indices = tilted_triangle(math.pi)  # +z, +z, -z: the mean is +z, one normal opposes it
    assert normal_margin(normals, indices) == 0.0
    zero = np.zeros((3, 3), dtype=np.float32)
    assert normal_margin(zero, indices) == 0.0
    sphere = build_primitive("ball", "sphere", {"radius": 1.0, "subdivisions": 3})
    assert normal_margin(sphere.normals, sphere.indices) > 0.95  # a smooth mesh: neighbouring normals agree


def scene_data(double_sided=False, gouraud=True):
    """Every light kind in one frame: a sun, a bounded spot (not last: the cone array's tail is
    unused), an unbounded and a bounded point light; Blinn-Phong, Cook-Torrance and Gouraud draws
    (Gouraud under several lights is drawn a pass per light: not in a one-pass frame)."""
    data = base(
        width=96, height=72, ambient=[0.05, 0.04, 0.03], camera={"position": [0, 2.2, 5], "target": [0, 0.3, 0]}
    )
    add_material(data, "shiny", model="blinn-phong", shininess=40, specular=[0.6, 0.6, 0.6], double_sided=double_sided)
    add_material(data, "metal", model="cook-torrance", roughness=0.35, metallic=0.6, emissive=[0.03, 0.011, 0.007])
    add_material(data, "gouraud", model="phong", shading="vertex")
    add_mesh(data, "floor", primitive="plane", size=[6, 6], subdivisions=4)
    add_mesh(data, "ball", primitive="sphere", radius=0.6, subdivisions=3)
    add_object(data, "floor", "floor", "shiny")
    add_object(data, "ball_a", "ball", "shiny", translation=[-0.9, 0.6, 0.2])
    add_object(data, "ball_b", "ball", "metal", translation=[0.9, 0.6, -0.3])
    add_object(data, "ball_c", "ball", "gouraud" if gouraud else "shiny", translation=[0.0, 0.5, 1.3], scale=[0.7] * 3)
    add_light(data, "sun", type="directional", direction=[-0.4, -1, -0.3], intensity=1.2)
    spot = {"type": "spot", "direction": [-0.3, -1, -0.2], "intensity": 6.0, "radius": 12.0}
    add_light(data, "spot", [1.0, 4.0, 1.0], inner_angle=15, outer_angle=30, **spot)
    add_light(data, "warm", [-2.0, 1.5, 1.5], intensity=2.0, color=[1.0, 0.7, 0.5], attenuation=[1, 0, 0.3])
    add_light(data, "near", [1.5, 1.0, 1.5], intensity=2.0, radius=3.0)
    return data


def frames(scene, gl, **options):
    out = []
    for specialize in (True, False):
        with Renderer(scene, context=gl, options=RenderOptions(specialize=specialize, **options)) as renderer:
            out.append(renderer.render(read=("hdr", "srgb")))
    return out


def labels(frame) -> str:
    return " ".join(v.label for v in frame.plan.variants())


PATHS = {  # (options, settings.light_batch)
    "one pass": ({"shading": "single", "direct_ldr": False}, 8),
    "one pass into sRGB8": ({"shading": "single"}, 8),
    "forward, batched": ({"shading": "forward", "batching": "always"}, 8),
    "forward, a pass per light": ({"shading": "forward"}, 1),
}


@pytest.mark.parametrize("path", PATHS)
def test_specialised_variants_draw_the_generic_image(gl_default, make_scene, path):
    options, light_batch = PATHS[path]
    data = scene_data(gouraud=not path.startswith("one pass"))
    data["settings"]["light_batch"] = light_batch
    scene = make_scene(data)
    special, generic = frames(scene, gl_default, **options)
    assert bool(special.plan.passes_of("prepass")) != path.startswith("one pass")
    assert NORMALS_DEFINE in labels(special) and NORMALS_DEFINE not in labels(generic)
    if path != "forward, a pass per light":
        assert "LIGHT_CONELESS_MASK" in labels(special)
    assert ("AMBIENT_TERM" in labels(special)) == path.startswith("one pass")
    assert "MASK" not in labels(generic)
    assert (special.srgb > 0).any(axis=-1).mean() > 0.3  # the floor and the balls, lit
    np.testing.assert_array_equal(special.srgb, generic.srgb)
    if special.hdr is not None:
        np.testing.assert_array_equal(special.hdr, generic.hdr)


def test_cancelling_or_shrunk_normals_keep_the_fallback(gl_default, make_scene):
    """Opposite vertex normals on the floor, a double-sided ball: the floor keeps the face-normal
    fallback, the balls drop it; an instance shrunk to nothing by its normal matrix keeps it."""
    scene = make_scene(scene_data(double_sided=True))
    floor = scene.meshes["floor"]
    floor.normals = (floor.normals * np.where(np.arange(len(floor.normals)) % 2 == 0, 1.0, -1.0)[:, None]).astype(
        np.float32
    )
    assert not normals_nonzero(scene, 0) and normals_nonzero(scene, 1)
    huge = scene.instances[1].world.copy()
    huge[:3, :3] *= 1e8  # normal matrix 1e-8: the interpolated normal could fall under the guard
    scene.instances[1].world = huge
    assert not normals_nonzero(scene, 1)
    scene.instances[1].world[:3, :3] /= 1e8
    special, generic = frames(scene, gl_default, shading="forward")
    by_instance = {d.instance: d.variant.label for p in special.plan.passes for d in p.draws}
    assert NORMALS_DEFINE not in by_instance[0] and NORMALS_DEFINE in by_instance[1]
    np.testing.assert_array_equal(special.srgb, generic.srgb)
    np.testing.assert_array_equal(special.hdr, generic.hdr)
