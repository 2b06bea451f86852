"""The GL bytes the shadow-map runner writes, kept from frame to frame (no GL).

A map drawn every frame (`RenderOptions.shadow_map_cache` off, streamed vertex
data, a moving camera with cascades) writes the same values frame after frame
while nothing moves: each caster's placement in the map's space, each view's
clip matrix, and the lookup uniforms its receivers read. `MapBytes` keeps them
per light, each in one slot with the value key it was computed from (the
inputs' bytes), so a slot is recomputed exactly when an input differs, and no
slot outlives the light, view or caster it belongs to. What is written is the
same bytes as computing it afresh, so frames are bit for bit the same.
"""

from __future__ import annotations

import numpy as np

from .shadow_map_views import ShadowViews, lookup_uniforms
from .transforms import gl_matrix, translation


def origin_model(world, origin) -> bytes:
    """u_render_from_object of a placement `world` in a space whose origin is the world point
    `origin` (float64 subtraction, as FrameState.model_uniforms does for the eye)."""
    model = np.array(world, copy=True)
    model[:3, 3] -= origin
    return gl_matrix(model)


def view_clip(view, origin) -> bytes:
    """u_light_clip_from_render of one map view drawn in the space around `origin`."""
    return gl_matrix(view.proj @ view.view @ translation(origin))


def _vector(value):
    """A position or direction (or None: a directional light's position) as a comparable value."""
    if value is None:
        return None
    return value.tobytes() if isinstance(value, np.ndarray) else tuple(value)


def lookup_key(light, views: ShadowViews, camera) -> tuple:
    """Every value lookup_uniforms reads (the light's settings and position, the views, the
    camera's position and orientation), as one comparable value."""
    s = light.shadow_map
    return (
        (s.bias, s.normal_bias, s.filter, s.light_size),
        _vector(light.position),
        (views.kind, views.size, views.grid, views.near, views.far, views.tan_half),
        (tuple(views.splits), tuple(views.bands)),
        tuple((v.view.tobytes(), v.proj.tobytes(), v.search_near, v.texel, v.depth_range) for v in views.views),
        (_vector(camera.position), _vector(camera.target), _vector(camera.up)),
    )


class MapBytes:
    """Per light: caster placements, view clip matrices and lookup uniforms as GL values."""

    def __init__(self) -> None:
        self._models: dict = {}  # (light, instance) -> ((world, origin) bytes, model bytes)
        self._clips: dict = {}  # (light, view number) -> ((view, proj, origin) bytes, clip bytes)
        self._lookups: dict = {}  # light -> (lookup_key, uniforms)

    def model(self, light: int, index: int, world, origin, origin_key: bytes) -> bytes:
        key = (world.tobytes(), origin_key)
        kept = self._models.get((light, index))
        if kept is None or kept[0] != key:
            kept = self._models[light, index] = (key, origin_model(world, origin))
        return kept[1]

    def clip(self, light: int, number: int, view, origin, origin_key: bytes) -> bytes:
        key = (view.view.tobytes(), view.proj.tobytes(), origin_key)
        kept = self._clips.get((light, number))
        if kept is None or kept[0] != key:
            kept = self._clips[light, number] = (key, view_clip(view, origin))
        return kept[1]

    def lookup(self, light_index: int, light, views: ShadowViews, camera) -> dict:
        """lookup_uniforms(light, views, camera), the same dict while its inputs hold (callers
        must not change it)."""
        key = lookup_key(light, views, camera)
        kept = self._lookups.get(light_index)
        if kept is None or kept[0] != key:
            kept = self._lookups[light_index] = (key, lookup_uniforms(light, views, camera))
        return kept[1]

    def clear(self) -> None:
        self._models.clear()
        self._clips.clear()
        self._lookups.clear()
