"""Materials: textures, tangent frames, normal/bump/parallax mapping, the texturing switch, goldens.

Tolerances (stated per test): HDR comparisons against numpy are relative,
``|gpu - ref| <= 1e-3 * max(ref, 0.01)`` (textures are float16, relative
precision 2^-11 = 4.9e-4); texel values rtol 1e-3; the parallax shift within
1.5e-3 in u (the shift itself averages > 1e-2); LDR within 2/255. Golden
images: the tolerance of tests/test_golden.py (at most 0.5% of pixels off by
more than 3/255, mean under 0.5/255); regenerate with ``pytest --update-goldens``.
"""

import math
import struct
import zlib
from pathlib import Path

import moderngl
import numpy as np
import pytest
from conftest import scene_from_dict
from PIL import Image
from test_golden import golden_check
from test_render_analytic import shade_lights

from glrender import procedural, textures, variants
from glrender import reference as ref
from glrender.errors import SceneError
from glrender.frame_plan import build_plan
from glrender.geometry import MeshData, build_primitive
from glrender.options import RenderOptions
from glrender.renderer import Renderer
from glrender.scene_loader import load_scene
from glrender.tangents import any_tangent, mesh_tangents, tangent_frames
from scenes import add_light, add_material, add_mesh, add_object, base, sphere_scene

ROOT = Path(__file__).resolve().parent.parent
MATERIALS_SCENE = ROOT / "scenes" / "materials.json"


def render(scene, gl, **kw):
    with Renderer(scene, context=gl) as renderer:
        return renderer.render(**kw)


def relative_error(actual, expected, floor=1e-2):
    return np.abs(actual - expected) / np.maximum(np.abs(expected), floor)


# ---------------------------------------------------------------- image files for the tests


def png16(values, filters=(0,)):
    """A non-interlaced 16-bit PNG (grey / grey+alpha / RGB / RGBA) of uint16 `values`,
    row r filtered with filters[r % len(filters)] (0 None .. 4 Paeth)."""
    values = np.asarray(values, dtype=np.uint16)
    if values.ndim == 2:
        values = values[..., None]
    h, w, c = values.shape
    bpp = 2 * c
    rows = np.frombuffer(values.astype(">u2").tobytes(), dtype=np.uint8).reshape(h, w * bpp).astype(np.int64)
    out = []
    for r in range(h):
        x = rows[r]
        b = rows[r - 1] if r else np.zeros_like(x)
        a = np.concatenate([np.zeros(bpp, np.int64), x[:-bpp]])
        cc = np.concatenate([np.zeros(bpp, np.int64), b[:-bpp]])
        kind = filters[r % len(filters)]
        if kind == 0:
            pred = 0
        elif kind == 1:
            pred = a
        elif kind == 2:
            pred = b
        elif kind == 3:
            pred = (a + b) // 2
        else:
            p = a + b - cc
            pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - cc)
            pred = np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, cc))
        out.append(bytes([kind]) + ((x - pred) & 0xFF).astype(np.uint8).tobytes())

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    colour = {1: 0, 2: 4, 3: 2, 4: 6}[c]
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, colour, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(b"".join(out)))
        + chunk(b"IEND", b"")
    )


def write_png(path, array):
    Image.fromarray(np.asarray(array)).save(path)
    return path


# ---------------------------------------------------------------- tangents (numpy)


@pytest.mark.parametrize("kind", ["plane", "box", "sphere", "torus", "cylinder", "cone"])
def test_tangents_of_primitives_are_unit_orthogonal_and_follow_u(kind):
    mesh = build_primitive("m", kind, {})
    t = mesh_tangents(mesh)
    assert t.shape == (len(mesh.positions), 4) and t.dtype == np.float32
    assert np.isfinite(t).all()
    np.testing.assert_allclose(np.linalg.norm(t[:, :3], axis=1), 1.0, atol=1e-6)
    assert np.abs((t[:, :3] * mesh.normals).sum(1)).max() < 1e-5
    assert set(np.unique(t[:, 3])) <= {-1.0, 1.0}
    # Per triangle: T is the direction of dP/du and w N x T that of dP/dv (on average).
    f = mesh.indices.astype(int)
    p, uv = mesh.positions.astype(np.float64), mesh.uvs.astype(np.float64)
    e1, e2 = p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]
    d1, d2 = uv[f[:, 1]] - uv[f[:, 0]], uv[f[:, 2]] - uv[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-9
    dpdu = (e1 * d2[:, 1:] - e2 * d1[:, 1:])[ok] / det[ok, None]
    dpdv = (e2 * d1[:, :1] - e1 * d2[:, :1])[ok] / det[ok, None]
    tangent = t[f[ok, 0], :3]
    bitangent = t[f[ok, 0], 3:] * np.cross(mesh.normals[f[ok, 0]], tangent)
    cos_t = (tangent * dpdu).sum(1) / np.linalg.norm(dpdu, axis=1)
    cos_b = (bitangent * dpdv).sum(1) / np.linalg.norm(dpdv, axis=1)
    assert np.median(cos_t) > 0.95 and np.median(cos_b) > 0.95


def test_sphere_tangent_is_the_analytic_longitude_direction():
    mesh = build_primitive("m", "sphere", {"subdivisions": 5})
    t = mesh_tangents(mesh)
    n = mesh.normals.astype(np.float64)
    phi = np.arctan2(n[:, 0], n[:, 2])  # the sphere's u = phi / 2 pi
    expected = np.stack([np.cos(phi), np.zeros_like(phi), -np.sin(phi)], 1)
    away_from_poles = np.abs(n[:, 1]) < 0.95
    cos = (t[away_from_poles, :3] * expected[away_from_poles]).sum(1)
    assert cos.min() > 0.999
    assert (t[:, 3] == 1.0).all()


def _assert_valid_frames(t, normals):
    assert np.isfinite(t).all()
    np.testing.assert_allclose(np.linalg.norm(t[:, :3], axis=1), 1.0, atol=1e-6)
    n = np.asarray(normals, dtype=np.float64)
    unit = np.linalg.norm(n, axis=1) > 0.5
    assert np.abs((t[unit, :3] * n[unit]).sum(1)).max() < 1e-5
    assert set(np.unique(t[:, 3])) <= {-1.0, 1.0}


DEGENERATE_UVS = {
    "all-equal": lambda uv: np.full_like(uv, 0.25),
    "collinear": lambda uv: np.stack([uv[:, 0], 2 * uv[:, 0]], 1),
    "nan": lambda uv: np.full_like(uv, np.nan),
    "inf": lambda uv: np.where(np.arange(len(uv))[:, None] % 2 == 0, np.inf, uv),
    "zero-area-and-huge": lambda uv: uv * 1e30,
}


@pytest.mark.parametrize("case", DEGENERATE_UVS)
def test_degenerate_uvs_fall_back_to_an_orthonormal_frame(case):
    mesh = build_primitive("m", "sphere", {"subdivisions": 2})
    with np.errstate(all="ignore"):
        uvs = DEGENERATE_UVS[case](mesh.uvs.astype(np.float64))
    t = tangent_frames(mesh.positions, mesh.normals, uvs, mesh.indices)
    _assert_valid_frames(t, mesh.normals)


def test_missing_uvs_zero_area_triangles_and_bad_normals_fall_back():
    mesh = build_primitive("m", "box", {})
    _assert_valid_frames(tangent_frames(mesh.positions, mesh.normals, None, mesh.indices), mesh.normals)
    # Collapsed triangles (all corners on one point) and zero / NaN normals.
    positions = np.zeros((3, 3))
    normals = np.array([[0.0, 0.0, 0.0], [np.nan, 0, 0], [0.0, 0.0, -1.0]])
    t = tangent_frames(positions, normals, np.array([[0, 0], [1, 0], [0, 1.0]]), np.array([[0, 1, 2]]))
    _assert_valid_frames(t, np.nan_to_num(normals))
    # No triangles at all.
    _assert_valid_frames(tangent_frames(positions, normals, None, np.zeros((0, 3))), np.nan_to_num(normals))


def test_any_tangent_is_orthonormal_everywhere_including_the_poles():
    rng = np.random.default_rng(3)
    n = rng.normal(size=(5000, 3))
    n = np.concatenate(
        [n / np.linalg.norm(n, axis=1, keepdims=True), [[0, 0, 1.0], [0, 0, -1.0], [0, 0, -1 + 1e-12], [1.0, 0, 0]]]
    )
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t = any_tangent(n)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-9)
    assert np.abs((t * n).sum(1)).max() < 1e-9


def mirrored_strip(size=1.0, seam_shared=False):
    """Two quads on y = 0 (normal +Y): x in [0, size] with u = x / size, and its mirror image
    x in [-size, 0] with u = -x / size (mirrored UVs); v = (1 - z) / 2 on both (v along -z)."""
    xs = {"right": (0.0, size), "left": (0.0, -size)}
    positions, uvs, faces = [], [], []
    for x0, x1 in xs.values():
        base_index = len(positions)
        for x, z in ((x0, -1.0), (x1, -1.0), (x1, 1.0), (x0, 1.0)):
            positions.append((x, 0.0, z))
            uvs.append((abs(x) / size, (1.0 - z) / 2.0))
        quad = np.array([[0, 1, 2], [0, 2, 3]]) + base_index
        for tri in quad:
            a, b, c = (np.asarray(positions[i]) for i in tri)
            faces.append(tri if np.cross(b - a, c - a)[1] > 0 else tri[[0, 2, 1]])
    positions, uvs, faces = np.array(positions), np.array(uvs), np.array(faces)
    if seam_shared:  # the mirror seam's vertices shared by both halves (same uv)
        faces = np.where(faces == 4, 0, np.where(faces == 7, 3, faces))
    normals = np.tile([0.0, 1.0, 0.0], (len(positions), 1))
    return MeshData("strip", positions, normals, faces, uvs)


def test_mirrored_uvs_flip_the_handedness():
    mesh = mirrored_strip()
    t = mesh_tangents(mesh)
    right, left = t[:4], t[4:]
    np.testing.assert_allclose(right, np.tile([1, 0, 0, 1], (4, 1)), atol=1e-6)
    np.testing.assert_allclose(left, np.tile([-1, 0, 0, -1], (4, 1)), atol=1e-6)
    # B = w N x T points along +v (-z) on both halves.
    for frame in (right[0], left[0]):
        np.testing.assert_allclose(frame[3] * np.cross([0, 1, 0], frame[:3]), [0, 0, -1], atol=1e-6)


def test_a_shared_mirror_seam_is_still_a_valid_frame():
    mesh = mirrored_strip(seam_shared=True)
    _assert_valid_frames(mesh_tangents(mesh), mesh.normals)


# ---------------------------------------------------------------- texture data (numpy)


def test_srgb_decode_inverts_the_reference_encoder():
    x = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(textures.srgb_decode(ref.srgb_encode(x)), x, atol=1e-12)
    assert textures.srgb_decode(0.5) == pytest.approx(0.21404114, abs=1e-8)


def test_equation_1_on_a_ramp_gives_the_analytic_normal_everywhere():
    size, s = 64, 8.0
    ramp = procedural.generate("ramp-height", size)[::-1]  # GL order, h = u
    n = textures.height_to_normal(ramp, s, wrap=False)
    expected = np.array([-s * 2.0 / size, 0.0, 1.0])
    expected /= np.linalg.norm(expected)
    np.testing.assert_allclose(n.reshape(-1, 3), np.tile(expected, (size * size, 1)), atol=1e-6)


def test_equation_1_central_differences_wrap_for_tileable_maps():
    size, s = 32, 3.0
    u = (np.arange(size) + 0.5) / size
    h = 0.5 + 0.25 * np.sin(2 * np.pi * u)[None, :] * np.ones((size, 1))
    n = textures.height_to_normal(h, s, wrap=True)
    dx = np.roll(h, -1, 1) - np.roll(h, 1, 1)
    expected = np.stack([-s * dx, np.zeros_like(h), np.ones_like(h)], -1)
    expected /= np.linalg.norm(expected, axis=-1, keepdims=True)
    np.testing.assert_allclose(n, expected, atol=1e-12)
    # tau x beta with y along +v: a height rising along +v tilts the normal towards -v.
    rising_v = np.repeat(np.linspace(0, 1, size)[:, None], size, axis=1)
    assert (textures.height_to_normal(rising_v, 1.0, wrap=False)[..., 1] < 0).all()


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
def test_16_bit_png_every_filter_type_decodes_exactly(tmp_path, channels):
    rng = np.random.default_rng(channels)
    values = rng.integers(0, 65536, size=(23, 17, channels)).astype(np.uint16)
    values[5:9] = 65535
    values[9:12] = np.arange(17)[None, :, None] * 3000
    path = tmp_path / "x.png"
    path.write_bytes(png16(values, filters=(0, 1, 2, 3, 4)))
    loaded = textures.load_image(path)
    expected = values.astype(np.float64) / 65535.0
    assert loaded.shape == (expected[..., 0].shape if channels == 1 else expected.shape)
    np.testing.assert_array_equal(loaded.reshape(expected.shape), expected)


def test_8_bit_files_through_pillow(tmp_path):
    rgb = np.random.default_rng(1).integers(0, 256, (8, 6, 3)).astype(np.uint8)
    np.testing.assert_array_equal(textures.load_image(write_png(tmp_path / "a.png", rgb)), rgb / 255.0)
    rgba = np.concatenate([rgb, np.full((8, 6, 1), 77, np.uint8)], -1)
    np.testing.assert_array_equal(textures.load_image(write_png(tmp_path / "b.png", rgba)), rgba / 255.0)
    Image.fromarray(rgb).convert("P").save(tmp_path / "c.png")
    assert textures.load_image(tmp_path / "c.png").shape == (8, 6, 3)
    smooth = np.broadcast_to(np.linspace(40, 220, 16)[None, :, None], (16, 16, 3)).astype(np.uint8)
    Image.fromarray(smooth).save(tmp_path / "d.jpg", quality=95)
    jpeg = textures.load_image(tmp_path / "d.jpg")
    assert jpeg.shape == (16, 16, 3) and np.abs(jpeg - smooth / 255.0).max() < 0.03


# ---------------------------------------------------------------- scenes with textures


def plane_scene(
    material,
    textures_=None,
    lights=(),
    size=96,
    camera=None,
    ambient=(0.0, 0.0, 0.0),
    plane_size=(2.0, 2.0),
    texturing="bump",
):
    data = base(
        width=size,
        height=size,
        ambient=ambient,
        camera=camera or {"position": [0, 2.2, 1.2], "target": [0, 0, 0], "fov_y": 50},
    )
    data["settings"]["features"] = {"texturing": texturing, "culling": False}
    data["textures"] = textures_ or {}
    add_material(data, "m", **material)
    add_mesh(data, "plane", primitive="plane", size=list(plane_size))
    add_object(data, "plane", "plane", "m")
    for i, light in enumerate(lights):
        light = dict(light)
        add_light(data, f"l{i}", light.pop("translation", (0, 0, 0)), **light)
    return data


def plane_hits(scene, plane_size=(2.0, 2.0)):
    w, h = scene.settings.width, scene.settings.height
    origins, dirs = ref.camera_rays(scene.camera, w, h)
    t = ref.intersect_plane(origins, dirs, None, None, world=scene.instances[0].world, size=list(plane_size))
    hit = np.isfinite(t)
    position = origins + dirs * np.where(hit, t, 0.0)[..., None]
    return hit, position


EMISSIVE = {"model": "lambert", "diffuse": [0, 0, 0], "emissive": [1, 1, 1]}


@pytest.mark.parametrize("kind", ["png8", "png16-rgb", "png16-grey", "jpeg", "linear-png8"])
def test_colour_maps_are_srgb_decoded_to_linear(kind, gl, make_scene, tmp_path):
    colour8 = np.array([200, 97, 31], dtype=np.uint8)
    colour16 = np.array([51000, 12345, 777], dtype=np.uint16)
    srgb = True
    if kind in ("png8", "linear-png8"):
        write_png(tmp_path / "t.png", np.tile(colour8, (16, 16, 1)))
        raw = colour8 / 255.0
        srgb = kind == "png8"
    elif kind == "png16-rgb":
        (tmp_path / "t.png").write_bytes(png16(np.tile(colour16, (16, 16, 1)), filters=(4, 1, 3)))
        raw = colour16 / 65535.0
    elif kind == "png16-grey":
        Image.fromarray(np.full((16, 16), 40000, np.uint16)).save(tmp_path / "t.png")
        raw = np.full(3, 40000 / 65535.0)
    else:
        Image.fromarray(np.tile(colour8, (16, 16, 1))).save(tmp_path / "t.jpg", quality=90)
        raw = np.asarray(Image.open(tmp_path / "t.jpg"), dtype=np.float64)[8, 8] / 255.0
    spec = {"file": "t.jpg" if kind == "jpeg" else "t.png", "srgb": srgb}
    scene = scene_from_dict(plane_scene(dict(EMISSIVE, emission_map="t"), {"t": spec}, size=32), tmp_path)
    frame = render(scene, gl)
    hit, _ = plane_hits(scene)
    expected = textures.srgb_decode(raw) if srgb else raw
    interior = hit & ~ref.edge_band(hit, 1)
    np.testing.assert_allclose(
        frame.hdr[interior], np.broadcast_to(expected, frame.hdr[interior].shape), rtol=1e-3, atol=1e-5
    )


def test_gl_textures_hold_linear_values_mipmaps_and_filters(gl_default, make_scene):
    data = sphere_scene({"diffuse_map": "c", "specular_map": "c"}, subdivisions=2, anisotropy=16)
    data["textures"] = {
        "c": {"procedural": "checker", "size": 64, "squares": 64, "color_a": [1, 1, 1], "color_b": [0, 0, 0]},
        "n": {"procedural": "noise", "size": 32},
    }
    scene = make_scene(data)
    with Renderer(scene, context=gl_default) as renderer:
        renderer.render()
        cache = renderer.textures
        assert cache.count == 1  # one GL texture for both roles of "c"
        texture = cache.get("c", "color")
        assert texture.filter == (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        if "GL_EXT_texture_filter_anisotropic" in renderer.ctx.extensions:
            assert texture.anisotropy == pytest.approx(min(16.0, renderer.ctx.max_anisotropy))
        # Mip levels average in linear light: a one-texel 0/1 checker is 0.5 (not sRGB 0.5 = 0.214).
        for level in (1, 3, 6):
            side = 64 >> level
            mip = np.frombuffer(texture.read(level=level), np.float16).reshape(side, side, 4).astype(float)
            np.testing.assert_allclose(mip[..., :3], 0.5, atol=1e-3)
        # Base level: the sRGB-decoded float16 of the encoded noise.
        noise = cache.get("n", "color")
        base_level = np.frombuffer(noise.read(), np.float16).reshape(32, 32, 4).astype(float)
        expected = textures.srgb_decode(procedural.generate("noise", 32)[::-1])
        np.testing.assert_allclose(base_level[..., :3], expected, rtol=2**-11, atol=1e-7)
    assert cache.count == 0  # released with the renderer


def test_minified_checker_renders_its_linear_average(gl_default, make_scene):
    # 2-texel squares seen at >= 2 texels per pixel: trilinear filtering gives the linear mean.
    material = dict(EMISSIVE, emission_map="c")
    tex = {"c": {"procedural": "checker", "size": 256, "squares": 128, "color_a": [1, 1, 1], "color_b": [0, 0, 0]}}
    scene = make_scene(
        plane_scene(material, tex, size=48, camera={"position": [0, 2.5, 0.001], "target": [0, 0, 0], "fov_y": 40})
    )
    frame = render(scene, gl_default)
    hit, _ = plane_hits(scene)
    interior = hit & ~ref.edge_band(hit, 2)
    assert interior.sum() > 1000
    np.testing.assert_allclose(frame.hdr[interior], 0.5, atol=0.01)


def test_texture_cache_keys_by_texture_role_and_bump_scale(gl_default, make_scene):
    data = base()
    data["textures"] = {"h": {"procedural": "noise-height", "size": 32}, "d": {"procedural": "noise", "size": 32}}
    add_material(data, "a", diffuse_map="d", height_map="h", bump_scale=1.0)
    add_material(data, "b", diffuse_map="d", height_map="h", bump_scale=4.0)
    add_mesh(data, "ball", primitive="sphere", subdivisions=2)
    add_object(data, "a", "ball", "a", translation=[-1, 0, 0])
    add_object(data, "b", "ball", "b", translation=[1, 0, 0])
    add_light(data, "sun", type="directional", direction=[0, 0, -1])
    scene = make_scene(data)
    with Renderer(scene, context=gl_default) as renderer:
        frame = renderer.render()
        keys = sorted(renderer.textures.keys())
    assert keys == [("d", "color"), ("h", "normal", 1.0), ("h", "normal", 4.0)]
    assert np.isfinite(frame.hdr).all()


@pytest.mark.parametrize("damage", ["corrupt", "missing"])
def test_unreadable_texture_file_is_a_scene_error_naming_texture_and_file(damage, gl_default, tmp_path):
    path = write_png(tmp_path / "wall.png", np.full((8, 8, 3), 128, np.uint8))
    scene = scene_from_dict(plane_scene(dict(EMISSIVE, emission_map="wall"), {"wall": {"file": "wall.png"}}), tmp_path)
    if damage == "corrupt":
        path.write_bytes(path.read_bytes()[:60] + b"\0" * 40)
    else:
        path.unlink()
    with pytest.raises(SceneError) as info:
        render(scene, gl_default)
    assert "'wall'" in str(info.value) and "wall.png" in str(info.value)


# ---------------------------------------------------------------- normal mapping

SPECULAR = {"model": "blinn-phong", "diffuse": [0.6, 0.5, 0.4], "specular": [0.5, 0.5, 0.5], "shininess": 30}
POINT = {"translation": [1.2, 1.5, 1.0], "intensity": 2.0}


@pytest.mark.parametrize("texturing", ["bump", "texture"])
def test_flat_normal_map_renders_like_no_normal_map(texturing, gl, make_scene):
    plain = sphere_scene(SPECULAR, [POINT], subdivisions=4, width=64, height=64)
    mapped = sphere_scene(dict(SPECULAR, normal_map="flat"), [POINT], subdivisions=4, width=64, height=64)
    mapped["textures"] = {"flat": {"procedural": "flat-normal", "size": 16}}
    mapped["settings"]["features"] = {"texturing": texturing}
    a = render(make_scene(plain), gl)
    scene = make_scene(mapped)
    with Renderer(scene, context=gl) as renderer:
        b = renderer.render()
        sampled = "in_tangent" in renderer.gpu_meshes["ball"].uploaded_attributes
    assert sampled == (texturing == "bump")
    assert a.hdr.max() > 0.5
    np.testing.assert_allclose(b.hdr, a.hdr, rtol=1e-5, atol=1e-6)


RAMP_SIZE, RAMP_SCALE = 64, 16.0


@pytest.mark.parametrize("model", ["lambert", "blinn-phong", "cook-torrance"])
def test_ramp_height_map_tilts_shading_by_equation_1(model, gl, make_scene):
    material = dict(SPECULAR, model=model, roughness=0.4, height_map="ramp", bump_scale=RAMP_SCALE)
    tex = {"ramp": {"procedural": "ramp-height", "size": RAMP_SIZE}}
    lights = [{"type": "directional", "direction": [0.6, -1.0, -0.3], "intensity": 1.2}, POINT]
    scene = make_scene(plane_scene(material, tex, lights))
    frame = render(scene, gl)
    hit, position = plane_hits(scene)
    # Equation 1: dh/du = 1 texel-difference 2 / size, N_t = normalize(-s 2 / size, 0, 1); on the plane
    # primitive T = +X (u), B = -Z (v), N = +Y.
    slope = RAMP_SCALE * 2.0 / RAMP_SIZE
    tilted = np.array([-slope, 1.0, 0.0]) / math.hypot(slope, 1.0)
    material_ = scene.materials["m"]
    expected = shade_lights(scene, material_, position, np.broadcast_to(tilted, position.shape), hit)
    untilted = shade_lights(scene, material_, position, np.broadcast_to([0.0, 1.0, 0.0], position.shape), hit)
    interior = hit & ~ref.edge_band(hit, 1)
    assert relative_error(frame.hdr, expected)[interior].max() <= 1e-3
    assert np.abs(frame.srgb.astype(int) - ref.to_srgb8(expected).astype(int))[interior].max() <= 2
    assert np.abs(untilted - expected)[interior].max() > 0.05  # the tilt is not negligible


def test_specular_highlight_follows_the_perturbed_normal(gl_default, make_scene):
    # Specular bump mapping: a pure specular surface; its highlight sits where the TILTED N mirrors L.
    material = {
        "model": "blinn-phong",
        "diffuse": [0, 0, 0],
        "specular": [1, 1, 1],
        "shininess": 200,
        "height_map": "ramp",
        "bump_scale": RAMP_SCALE,
    }
    tex = {"ramp": {"procedural": "ramp-height", "size": RAMP_SIZE}}
    scene = make_scene(
        plane_scene(
            material,
            tex,
            [{"translation": [0.0, 1.5, 0.2], "intensity": 1.0}],
            plane_size=(4, 4),
            camera={"position": [0, 2.5, 0.01], "target": [0, 0, 0], "fov_y": 80},
        )
    )
    frame = render(scene, gl_default)
    hit, position = plane_hits(scene, (4, 4))
    slope = RAMP_SCALE * 2.0 / RAMP_SIZE
    tilted = np.broadcast_to(np.array([-slope, 1.0, 0.0]) / math.hypot(slope, 1.0), position.shape)
    expected = shade_lights(scene, scene.materials["m"], position, tilted, hit)
    peak = np.unravel_index(np.argmax(frame.hdr[..., 0]), hit.shape)
    expected_peak = np.unravel_index(np.argmax(expected[..., 0]), hit.shape)
    assert abs(peak[1] - expected_peak[1]) <= 1 and abs(peak[0] - expected_peak[0]) <= 1
    flat_peak = np.unravel_index(
        np.argmax(
            shade_lights(scene, scene.materials["m"], position, np.broadcast_to([0, 1.0, 0], position.shape), hit)[
                ..., 0
            ]
        ),
        hit.shape,
    )
    assert abs(flat_peak[1] - expected_peak[1]) > 5  # the bump moved it


def test_mirrored_uv_halves_light_the_same(gl, make_scene, tmp_path):
    # Height h = (u + v) / 2 (16-bit grey PNG): Equation 1 tilts along both u and v, so the
    # bitangent's handedness matters. The left half's u is mirrored.
    size, s = 64, 32.0
    u = (np.arange(size) + 0.5) / size
    v = 1.0 - (np.arange(size) + 0.5) / size  # top row is v = 1
    height = (u[None, :] + v[:, None]) / 2.0
    Image.fromarray(np.round(height * 65535).astype(np.uint16)).save(tmp_path / "h.png")
    data = plane_scene(
        {"model": "lambert", "diffuse": [0.8, 0.8, 0.8], "height_map": "h", "bump_scale": s},
        {"h": {"file": "h.png"}},
        [{"translation": [0, 1.5, -0.8], "intensity": 2.0}],
        camera={"position": [0, 3.0, 2.0], "target": [0, 0, 0], "fov_y": 55},
    )
    scene = scene_from_dict(data, tmp_path)
    scene.meshes["plane"] = mirrored_strip()
    frame = render(scene, gl)
    lit = frame.depth < 1
    assert lit[:, :48].sum() > 1000 and lit[:, 48:].sum() > 1000
    both = lit & lit[:, ::-1]
    np.testing.assert_allclose(frame.hdr[both], frame.hdr[:, ::-1][both], rtol=1e-4, atol=1e-5)
    # And each half is right: N_t = normalize(-s dx, -s dy, 1), dx = dy = 1/size (texel
    # differences of (u + v) / 2 across two texels), into world with T = +-X, B = -Z.
    d = s / size
    hit, position = plane_hits(scene)
    normal = np.where(position[..., :1] >= 0, [-d, 1.0, d], [d, 1.0, d])
    normal = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    expected = shade_lights(scene, scene.materials["m"], position, normal, hit)
    keep = both & hit & ~ref.edge_band(hit, 1)
    keep[:, 46:50] = False  # the seam column
    assert relative_error(frame.hdr, expected)[keep].max() <= 1e-3


def test_parallax_offsets_every_lookup_by_the_formula(gl, make_scene, tmp_path):
    # Diffuse map = u (linear 16-bit ramp), height map = 0.75 everywhere: the prepass image
    # (ambient 1, no lights) is u' = u + (0.75 scale - bias) V_t.x with V_t.x = V . T, T = +X.
    size = 256
    ramp = np.tile(np.round((np.arange(size) + 0.5) / size * 65535).astype(np.uint16), (8, 1))
    Image.fromarray(ramp).save(tmp_path / "u.png")
    Image.fromarray(np.full((8, 8), round(0.75 * 65535), np.uint16)).save(tmp_path / "h.png")
    tex = {"u": {"file": "u.png", "srgb": False}, "h": {"file": "h.png", "srgb": False}}
    camera = {"position": [1.4, 1.2, 1.3], "target": [0, 0, 0], "fov_y": 60}
    results = {}
    for scale, bias in ((0.0, 0.0), (0.04, 0.0), (0.04, 0.03)):
        material = {
            "model": "lambert",
            "diffuse": [1, 1, 1],
            "diffuse_map": "u",
            "height_map": "h",
            "parallax_scale": scale,
            "parallax_bias": bias,
        }
        scene = scene_from_dict(plane_scene(material, tex, camera=camera, ambient=(1, 1, 1)), tmp_path)
        results[(scale, bias)] = render(scene, gl).hdr[..., 0].astype(np.float64)
    hit, position = plane_hits(scene)
    u = position[..., 0] / 2.0 + 0.5
    V = ref._normalize(np.asarray(camera["position"]) - position)
    offset = 0.75 * 0.04 * V[..., 0]
    keep = hit & ~ref.edge_band(hit, 1) & (u > 0.06) & (u < 0.94)
    assert np.abs(results[(0.0, 0.0)] - u)[keep].max() < 1.5e-3
    assert np.abs(results[(0.04, 0.0)] - (u + offset))[keep].max() < 1.5e-3
    assert np.abs(offset[keep]).mean() > 0.01  # a shift 7x the tolerance
    # bias = 0.75 scale: the offset vanishes (scale 0.04, h 0.75 -> 0.03).
    assert np.abs(results[(0.04, 0.03)] - u)[keep].max() < 1.5e-3


# ---------------------------------------------------------------- the texturing switch


def switch_scene(texturing):
    data = base()
    data["settings"]["features"] = {"texturing": texturing}
    data["textures"] = {
        "d": {"procedural": "bricks", "size": 32},
        "h": {"procedural": "bricks-height", "size": 32},
        "e": {"procedural": "noise", "size": 16},
    }
    add_material(
        data,
        "bumpy",
        diffuse_map="d",
        height_map="h",
        emission_map="e",
        specular_map="d",
        parallax_scale=0.04,
        parallax_bias=0.02,
        model="blinn-phong",
    )
    add_material(data, "plain", diffuse=[0.5, 0.5, 0.5])
    add_material(data, "vertex", shading="vertex", height_map="h")  # bump forces pixel shading
    add_mesh(data, "wall", primitive="box")
    add_mesh(data, "ball", primitive="sphere", subdivisions=2)
    add_mesh(data, "ring", primitive="torus")
    add_object(data, "wall", "wall", "bumpy", translation=[-1.2, 0, 0])
    add_object(data, "ball", "ball", "plain", translation=[1.2, 0, 0])
    add_object(data, "ring", "ring", "vertex", translation=[0, 1.2, -1])
    add_light(data, "lamp", (1, 2, 3), intensity=3.0)
    return data


EXPECTED_MAPS = {
    "none": {"wall": set(), "ring": set()},
    "texture": {"wall": {"HAS_DIFFUSE_MAP", "HAS_SPECULAR_MAP", "HAS_EMISSION_MAP"}, "ring": set()},
    "bump": {
        "wall": {"HAS_DIFFUSE_MAP", "HAS_SPECULAR_MAP", "HAS_EMISSION_MAP", "HAS_NORMAL_MAP", "HAS_PARALLAX"},
        "ring": {"HAS_NORMAL_MAP"},
    },
}
MAP_DEFINES = {"HAS_DIFFUSE_MAP", "HAS_SPECULAR_MAP", "HAS_EMISSION_MAP", "HAS_NORMAL_MAP", "HAS_PARALLAX"}


@pytest.mark.parametrize("texturing", ["none", "texture", "bump"])
def test_texturing_switch_prepass_and_lighting_agree_and_tangents_on_demand(texturing, gl_default, make_scene):
    scene = make_scene(switch_scene(texturing))
    plan = build_plan(scene, options=RenderOptions(shading="forward"))
    names = [inst.name for inst in scene.instances]
    used = {}
    for render_pass in plan.passes:
        for draw in render_pass.draws:
            defines = {k for k, _ in draw.variant.defines}
            used.setdefault(names[draw.instance], {})[render_pass.kind] = defines
    for name, expected in EXPECTED_MAPS[texturing].items():
        prepass, lighting = used[name]["prepass"], used[name]["lighting"]
        assert (lighting & MAP_DEFINES) == expected - {"HAS_EMISSION_MAP"}
        # The prepass reads the same diffuse/emission maps and the same parallax offset.
        assert (prepass & MAP_DEFINES) == expected & {"HAS_DIFFUSE_MAP", "HAS_EMISSION_MAP", "HAS_PARALLAX"}
        if "HAS_NORMAL_MAP" in expected:
            assert "SHADING_PIXEL" in lighting and "HAS_TANGENT" in lighting
    assert not (used["ball"]["lighting"] | used["ball"]["prepass"]) & (MAP_DEFINES | {"HAS_TANGENT", "HAS_UV"})
    with Renderer(scene, context=gl_default, options=RenderOptions(shading="forward")) as renderer:
        frame = renderer.render()
        buffers = {name: mesh.uploaded_attributes for name, mesh in renderer.gpu_meshes.items()}
        texture_count = renderer.textures.count if renderer.textures else 0
    assert np.isfinite(frame.hdr).all()
    bump = texturing == "bump"
    assert ("in_tangent" in buffers["wall"]) == bump and ("in_tangent" in buffers["ring"]) == bump
    assert "in_tangent" not in buffers["ball"] and "in_uv" not in buffers["ball"]
    assert ("in_uv" in buffers["wall"]) == (texturing != "none")
    assert texture_count == {"none": 0, "texture": 2, "bump": 4}[texturing]


# ---------------------------------------------------------------- golden images of scenes/materials.json

GOLDEN_SIZE = (160, 120)


@pytest.mark.parametrize("texturing", ["bump", "texture", "none"])
def test_materials_scene_matches_golden(texturing, gl_default, update_goldens):
    scene = load_scene(
        MATERIALS_SCENE,
        overrides=[
            f"settings.width={GOLDEN_SIZE[0]}",
            f"settings.height={GOLDEN_SIZE[1]}",
            f"settings.features.texturing={texturing}",
        ],
    )
    with Renderer(scene, context=gl_default) as renderer:
        frame = renderer.render()
    assert np.isfinite(frame.hdr).all()
    # "materials" (bump) is the same image tests/test_golden.py checks for scenes/materials.json.
    golden_check("materials" if texturing == "bump" else f"materials-{texturing}", frame.srgb, update_goldens)


def test_materials_scene_has_one_object_per_lighting_model_and_only_procedural_textures():
    scene = load_scene(MATERIALS_SCENE)
    models = {scene.materials[inst.material].model for inst in scene.instances}
    assert models == set(variants.BRDF_FILES)
    assert all(spec.procedural for spec in scene.textures.values())
    assert any(m.height_map and m.parallax_scale > 0 for m in scene.materials.values())


def test_stream_vertex_data_uploads_tangents_too(gl_default, make_scene):
    static = switch_scene("bump")
    stream = switch_scene("bump")
    stream["settings"]["features"]["vertex_data"] = "stream"
    a = render(make_scene(static), gl_default)
    b = render(make_scene(stream), gl_default)
    np.testing.assert_array_equal(a.hdr, b.hdr)
