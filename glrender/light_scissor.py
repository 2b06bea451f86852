"""Screen-space scissor rectangle of a light's volume (no GL).

The stencil clear, the shadow volumes and the light's additive pass only
touch the pixels the light can reach (the paper's "further work"; Lengyel,
"The Mechanics of Robust Stencil Shadows", 2002). The bound is exact for a
perspective camera: per screen axis, the two planes through the eye that
contain the other screen axis and touch the sphere give the extent
(`transforms.sphere_ndc_bounds`).
"""

from __future__ import annotations

import math

from .culling import light_volume
from .scene import Light
from .transforms import sphere_pixel_rects
from .view import View


def sphere_rect(center, radius: float, view: View) -> tuple | None:
    """Pixel rectangle (x, y, w, h), GL window coordinates (origin bottom left), of a
    world-space sphere; None when that is the whole screen (e.g. the eye inside the sphere)."""
    rect = tuple(
        int(v) for v in sphere_pixel_rects(view.eye_from_world, view.clip_from_eye, [center], [radius], view.size)[0]
    )
    return None if rect == (0, 0, *view.size) else rect


def light_rect(light: Light, view: View) -> tuple | None:
    """The scissor rectangle of a light's bounding sphere (a spot light's: the sphere
    around its cone sector), None for the whole screen (directional or unbounded)."""
    volume = light_volume(light)
    if volume.kind == "all" or math.isinf(volume.bound_radius):
        return None
    return sphere_rect(volume.bound_center, volume.bound_radius, view)
