"""Screen-space scissor rectangle of a light's sphere of influence (no GL).

The stencil clear, the shadow volumes and the light's additive pass only
touch the pixels the light can reach (the paper's "further work"; Lengyel,
"The Mechanics of Robust Stencil Shadows", 2002). The bound is exact for a
perspective camera: per screen axis, the two planes through the eye that
contain the other screen axis and touch the sphere give the extent.
"""
from __future__ import annotations

import math

import numpy as np

from .frame_plan import light_volume
from .scene import Camera, Light


def axis_bounds(c: float, cz: float, r: float, scale: float) -> tuple:
    """NDC interval covered by a sphere along one screen axis.

    (c, cz) is the sphere centre in the plane of that axis and the eye-space z
    axis (the camera looks down -z), `scale` the projection's diagonal entry
    (x_ndc = scale * x / -z). Tangent lines from the eye touch the circle at
    T = (l^2 C +- l r C_perp) / |C|^2 with l the tangent length; a tangent
    point behind the eye (z >= 0) means that side runs off the screen.
    """
    d2 = c * c + cz * cz
    if d2 <= r * r:                         # the eye is inside: every direction
        return -math.inf, math.inf
    l = math.sqrt(d2 - r * r)
    centre, perp = np.array([c, cz]), np.array([-cz, c])   # perp: C turned +90 deg (towards +axis)
    bounds = []
    for sign, off_screen in ((-1.0, -math.inf), (1.0, math.inf)):
        t = (l * l * centre + sign * l * r * perp) / d2
        bounds.append(scale * t[0] / -t[1] if t[1] < 0.0 else off_screen)
    return bounds[0], bounds[1]


def sphere_rect(center, radius: float, camera: Camera, aspect: float, size) -> tuple | None:
    """Pixel rectangle (x, y, w, h), GL window coordinates (origin bottom left), of a
    world-space sphere; None when that is the whole screen (e.g. the eye inside the sphere)."""
    eye = camera.view_matrix() @ np.append(np.asarray(center, dtype=np.float64), 1.0)
    proj = camera.projection_matrix(aspect)
    x = axis_bounds(eye[0], eye[2], radius, proj[0, 0])
    y = axis_bounds(eye[1], eye[2], radius, proj[1, 1])
    x0, x1 = _pixels(*x, size[0])
    y0, y1 = _pixels(*y, size[1])
    rect = (x0, y0, max(x1 - x0, 0), max(y1 - y0, 0))
    return None if rect == (0, 0, *size) else rect


def _pixels(lo: float, hi: float, n: int) -> tuple:
    """NDC interval -> the pixel columns (or rows) whose centres it may hold, [first, last + 1)."""
    clamp = lambda v: (min(max(v, -1.0), 1.0) + 1.0) / 2.0 * n
    return math.floor(clamp(lo)), math.ceil(clamp(hi))


def light_rect(light: Light, camera: Camera, aspect: float, size) -> tuple | None:
    """The scissor rectangle of a light's bounding sphere (a spot light's: the sphere
    around its cone sector), None for the whole screen (directional or unbounded)."""
    volume = light_volume(light)
    if volume.kind == "all" or math.isinf(volume.bound_radius):
        return None
    return sphere_rect(volume.bound_center, volume.bound_radius, camera, aspect, size)


def rect_area(rect, size) -> int:
    return int(size[0] * size[1]) if rect is None else int(rect[2] * rect[3])
