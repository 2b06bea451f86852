"""The 8-bit fast path of in-memory textures (texture_decode.py): exact texels, made once per texture."""

from __future__ import annotations

import tracemalloc
from types import SimpleNamespace

import numpy as np

from glrender.scene import Settings, TextureSpec
from glrender.texture_decode import fast_role_data
from glrender.textures import TextureCache, _srgb_table, srgb_decode


def _codes(channels: int, height: int = 300) -> np.ndarray:
    """Every 8-bit code in every channel, then random texels; more rows than one band."""
    rng = np.random.default_rng(11)
    image = rng.integers(0, 256, (height, 257, channels), dtype=np.uint8)
    image[0, :256] = np.arange(256, dtype=np.uint8)[:, None]
    return image


def test_normal_map_texels_are_the_float32_normalised_codes():
    image = _codes(3)
    out = fast_role_data(TextureSpec("n", srgb=False, data=image), "normal", _srgb_table())
    n = (image[::-1] / 255.0).astype(np.float32) * np.float32(2.0) - np.float32(1.0)
    expected = (n / np.sqrt((n * n).sum(axis=-1, keepdims=True))).astype(np.float16)
    assert out.shape == image.shape[:2] + (4,)
    assert np.array_equal(out[..., :3].view(np.uint16), expected.view(np.uint16))
    assert np.all(out[..., 3] == 0)


def test_colour_texels_are_the_decoded_codes_and_alpha_is_linear():
    for channels in (3, 4):
        image = _codes(channels)
        for srgb in (True, False):
            out = fast_role_data(TextureSpec("c", srgb=srgb, data=image), "color", _srgb_table())
            values = image[::-1] / 255.0
            rgb = srgb_decode(values[..., :3]) if srgb else values[..., :3]
            alpha = values[..., 3] if channels == 4 else np.ones(image.shape[:2])
            expected = np.concatenate([rgb, alpha[..., None]], axis=-1).astype(np.float16)
            assert np.array_equal(out.view(np.uint16), expected.view(np.uint16)), (channels, srgb)


def test_a_cached_in_memory_texture_is_not_decoded_again(gl_default):
    image = _codes(3, height=256)
    spec = TextureSpec("t", srgb=True, data=image)
    scene = SimpleNamespace(settings=Settings(), textures={"t": spec}, base_dir=None)
    cache = TextureCache(gl_default.ctx, scene)
    try:
        first = cache.get("t", "color")
        tracemalloc.start()
        again = cache.get("t", "color")
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert again is first and cache.count == 1
        decoded_bytes = image.shape[0] * image.shape[1] * 4 * 2  # RGBA float16
        assert peak < decoded_bytes // 4
    finally:
        cache.release()
