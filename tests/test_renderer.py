"""Renderer behaviour beyond single images: contexts, options, variants."""

from pathlib import Path

import numpy as np
import pytest

from glrender import reference as ref
from glrender.context import ContextError, create_context
from glrender.renderer import Renderer
from glrender.shader_library import ShaderLibrary
from scenes import sphere_scene

LIGHT = {"type": "point", "translation": [2, 2, 3], "intensity": 6, "attenuation": [1, 0, 0.2]}


def render(scene, gl, **kw):
    with Renderer(scene, context=gl) as renderer:
        return renderer.render(**kw)


def test_both_backends_report_llvmpipe(gl):
    assert "llvmpipe" in gl.renderer.lower()
    assert gl.backend in ("egl", "osmesa")


def test_auto_prefers_egl_and_unknown_backend_is_refused():
    context = create_context("auto")
    try:
        assert context.backend == "egl"
    finally:
        context.release()
    with pytest.raises(ContextError, match="unknown GL backend"):
        create_context("vulkan")


def test_backends_render_identical_images(egl_context, osmesa_context, make_scene):
    scene = make_scene(sphere_scene({"model": "blinn-phong"}, [LIGHT], subdivisions=4))
    a = render(scene, egl_context)
    b = render(scene, osmesa_context)
    np.testing.assert_array_equal(a.srgb, b.srgb)


def test_stream_vertex_data_gives_the_static_image(gl_default, make_scene):
    static = render(make_scene(sphere_scene({"model": "phong"}, [LIGHT])), gl_default)
    data = sphere_scene({"model": "phong"}, [LIGHT])
    data["settings"]["features"] = {"vertex_data": "stream"}
    stream = render(make_scene(data), gl_default)
    np.testing.assert_array_equal(static.hdr, stream.hdr)


@pytest.mark.parametrize("tonemap", ["clamp", "reinhard", "aces"])
def test_resolve_matches_numpy_tone_mapping(gl_default, make_scene, tonemap):
    data = sphere_scene({"diffuse": [1, 1, 1]}, [dict(LIGHT, intensity=30)], exposure=1.5)
    data["settings"]["tonemap"] = tonemap
    frame = render(make_scene(data), gl_default)
    c = np.maximum(frame.hdr.astype(np.float64) * 1.5, 0)
    if tonemap == "reinhard":
        c = c / (1 + c)
    elif tonemap == "aces":
        c = np.clip((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14), 0, 1)
    assert (frame.hdr > 1.0).any()
    assert np.abs(frame.srgb.astype(int) - ref.to_srgb8(c).astype(int)).max() <= 1


def test_images_are_top_row_first(gl_default, make_scene):
    data = sphere_scene({}, [{"type": "directional", "direction": [0, -1, 0]}])
    data["nodes"][0]["translation"] = [0, 1.0, 0]  # ball moved up: upper half of the image
    frame = render(make_scene(data), gl_default)
    rows = np.nonzero(frame.depth.min(axis=1) < 1)[0]
    assert rows.mean() < frame.depth.shape[0] / 2
    lit = frame.hdr[..., 0] > 0.5 * frame.hdr[..., 0].max()
    assert np.nonzero(lit)[0].mean() < rows.mean()  # light from above: top of the ball


def test_shader_variants_are_compiled_once(gl_default):
    library = ShaderLibrary(gl_default.ctx)
    a = library.program("prepass.vert", "prepass.frag", {"HAS_UV": 1, "HAS_DIFFUSE_MAP": 1})
    b = library.program("prepass.vert", "prepass.frag", {"HAS_DIFFUSE_MAP": 1, "HAS_UV": 1})
    c = library.program("prepass.vert", "prepass.frag", {})
    assert a is b and a is not c and library.compiled_count == 2
    assert "in_uv" in a and "in_uv" not in c  # no attribute for an unused feature
    library.release()


def test_includes_are_resolved_once(gl_default):
    library = ShaderLibrary(gl_default.ctx)
    source = library.source("lighting.frag", {"LIGHT_COUNT": 1}, ("brdf/lambert.glsl",))
    assert "#include" not in source
    assert source.count("float safe_pow(") == 1
    assert source.startswith("#version")


def test_anisotropy_setting_reaches_the_textures(gl_default):
    from glrender.scene_loader import load_scene

    path = Path(__file__).resolve().parent.parent / "scenes" / "materials.json"
    images = {}
    for level in (1, 8):
        scene = load_scene(path, overrides=["settings.width=96", "settings.height=72", f"settings.anisotropy={level}"])
        with Renderer(scene, context=gl_default) as renderer:
            images[level] = renderer.render().hdr
            assert renderer.textures.anisotropy == level
    # The tiled floor seen at a grazing angle is filtered differently, the rest is the same.
    difference = np.abs(images[1] - images[8]).max(axis=-1)
    assert 0.001 < (difference > 1e-3).mean() < 0.7
