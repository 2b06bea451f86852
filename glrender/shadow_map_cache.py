"""When a light's shadow map can be kept from the last frame (no GL).

A depth atlas holds what its pass drew: the views' matrices, the casters of
each view, each caster's placement, mesh and depth variant (and, for an
alpha-masked caster, its material), the slope bias, the atlas's size and
filter, and the origin of the space the pass drew in. `content_key` is all of
that as one value: the map is drawn again only when it differs from the key
the atlas was drawn with (`RenderOptions.shadow_map_cache`).

Which maps depend on the camera: spot and cube maps are drawn in a space
whose origin is the light (`map_origin`), so they do not, except through the
caster set after culling (casters that cannot reach the view are not drawn,
and a cube's near and far planes follow the casters drawn); both are in the
key as the views' casters and matrices. Cascades are fitted to the camera's
view frustum and drawn around the eye (render space, as the lookup uses them):
any camera move gives a new key, a frame from the same camera keeps them.
"""

from __future__ import annotations

import numpy as np

from .shadow_map_views import DEPTH_VARIANT, ShadowViews


def map_origin(light, views: ShadowViews, eye) -> np.ndarray:
    """The world point at the origin of the space a map is drawn in: the light's position
    for spot and cube maps (no camera in them), the eye for cascades (fitted to it)."""
    if views.kind == "cascades":
        return np.asarray(eye, dtype=np.float64)
    return np.asarray(light.position, dtype=np.float64)


def content_key(scene, render_pass, origin) -> tuple:
    """Everything a map's depth atlas depends on (see the module docstring)."""
    views = render_pass.views
    view_keys = tuple((v.view.tobytes(), v.proj.tobytes(), tuple(int(i) for i in v.casters)) for v in views.views)
    caster_keys = []
    for draw in render_pass.draws:
        inst = scene.instances[draw.instance]
        material = None if draw.variant is DEPTH_VARIANT else repr(scene.materials[inst.material])
        caster_keys.append((draw.instance, inst.world.tobytes(), inst.mesh, draw.variant, material))
    return (
        np.asarray(origin, dtype=np.float64).tobytes(),
        views.kind,
        views.size,
        render_pass.filter,
        float(render_pass.slope_bias),
        view_keys,
        tuple(caster_keys),
    )


def may_cache(scene, options) -> bool:
    """Whether maps may be kept across frames: the option is on and the vertex data is not
    streamed (settings.features.vertex_data "stream" re-sends it as if it changed every frame)."""
    return bool(options.shadow_map_cache) and scene.settings.features.vertex_data != "stream"
