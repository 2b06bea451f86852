"""The shared maths of views and bounds (numpy, float64, no GL).

Conventions: 4x4 matrices act on column vectors and are named for the spaces
they map between, `b_from_a` (so `clip_from_world = clip_from_eye @
eye_from_world`). Planes are rows (a, b, c, d) with inward unit normals:
a point p is inside where n . p + d >= 0.
"""

from __future__ import annotations

import math

import numpy as np

# Relative slack of every culling comparison: a sphere that touches a plane (up
# to rounding) counts as inside.
CULL_EPS = 1e-6


def gl_matrix(matrix) -> bytes:
    """A float64 row-major numpy matrix as GL's column-major float32 bytes."""
    return np.ascontiguousarray(np.asarray(matrix).T, dtype=np.float32).tobytes()


def translation(offset) -> np.ndarray:
    m = np.identity(4)
    m[:3, 3] = offset
    return m


def look_rotation(forward, up_hint=(0.0, 1.0, 0.0)) -> np.ndarray:
    """Eye-from-world rotation (rows side, up, -forward) of a look along `forward`
    (gluLookAt). An `up_hint` nearly parallel to `forward` is replaced by +x."""
    forward = np.asarray(forward, dtype=np.float64)
    forward = forward / np.linalg.norm(forward)
    up = np.asarray(up_hint, dtype=np.float64)
    if abs(forward @ up) > 0.99 * np.linalg.norm(up):
        up = np.array([1.0, 0.0, 0.0])
    side = np.cross(forward, up)
    side /= np.linalg.norm(side)
    return np.array([side, np.cross(side, forward), -forward])


def look_at(eye, target, up) -> np.ndarray:
    """Eye-from-world matrix of a camera at `eye` looking at `target` (gluLookAt)."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    side = np.cross(forward, np.asarray(up, dtype=np.float64))
    side /= np.linalg.norm(side)
    return look_from(eye, np.array([side, np.cross(side, forward), -forward]))


def look_from(position, rotation) -> np.ndarray:
    """Eye-from-world matrix of an eye at `position` with eye-from-world `rotation`."""
    view = np.identity(4)
    view[:3, :3] = rotation
    view[:3, 3] = -rotation @ np.asarray(position, dtype=np.float64)
    return view


def perspective(tan_half_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """Clip-from-eye OpenGL perspective; an infinite `far` takes the limit far -> inf."""
    f = 1.0 / tan_half_y
    proj = np.zeros((4, 4))
    proj[0, 0] = f / aspect
    proj[1, 1] = f
    proj[3, 2] = -1.0
    if math.isinf(far):
        proj[2, 2] = -1.0
        proj[2, 3] = -2.0 * near
    else:
        proj[2, 2] = (far + near) / (near - far)
        proj[2, 3] = 2.0 * far * near / (near - far)
    return proj


def clip_planes(clip_from_world: np.ndarray, near: bool = True, far: bool = True) -> np.ndarray:
    """Inward, normalised planes of the volume a clip-from-world matrix maps to the
    NDC cube (Gribb-Hartmann): left, right, bottom, top, then near and far if asked."""
    m = clip_from_world
    rows = [m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1]]
    if near:
        rows.append(m[3] + m[2])
    if far:
        rows.append(m[3] - m[2])
    planes = np.array(rows)
    return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)


def slack(scale) -> np.ndarray:
    return CULL_EPS * (1.0 + np.abs(scale))


def spheres_inside(planes: np.ndarray, centers, radii) -> np.ndarray:
    """Which spheres, (N, 3) centres and (N,) radii, meet the convex volume of `planes`:
    (N,) bool, conservative (touching counts)."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    r = np.asarray(radii, dtype=np.float64).reshape(-1)[:, None]
    d = centers @ planes[:, :3].T + planes[:, 3]  # (N, P)
    return np.all(d >= -r - slack(np.abs(d) + r), axis=1)


def sphere_inside(planes: np.ndarray, center, radius: float) -> bool:
    return bool(spheres_inside(planes, np.asarray(center, dtype=np.float64)[None], [radius])[0])


def boxes_inside(planes: np.ndarray, centers: np.ndarray, extents: np.ndarray) -> np.ndarray:
    """World-space boxes (centre, half extent) against the planes: (N,) bool."""
    d = centers @ planes[:, :3].T + planes[:, 3]  # (N, P)
    r = extents @ np.abs(planes[:, :3]).T  # projected half extent
    return np.all(d >= -r - slack(np.abs(d) + r), axis=1)


def sphere_ndc_bounds(c, cz, r, scale) -> tuple[np.ndarray, np.ndarray]:
    """NDC interval (lo, hi) covered by spheres along one screen axis, vectorised.

    (c, cz) is a sphere centre in the plane of that axis and the eye-space z axis
    (the camera looks down -z), `scale` the projection's diagonal entry
    (x_ndc = scale * x / -z). The tangent lines from the eye touch the circle at
    T = (l^2 C -+ l r C_perp) / |C|^2, l the tangent length (Lengyel 2002); a
    tangent point behind the eye (z >= 0) means that side runs off the screen, and
    an eye inside the sphere sees it in every direction.
    """
    c, cz, r = (np.asarray(v, dtype=np.float64) for v in (c, cz, r))
    d2 = c * c + cz * cz
    inside = d2 <= r * r
    safe = np.where(inside, 1.0, d2)
    length = np.sqrt(np.maximum(safe - r * r, 0.0))
    bounds = []
    for sign, off_screen in ((-1.0, -math.inf), (1.0, math.inf)):
        tx = (length * length * c - sign * length * r * cz) / safe
        tz = (length * length * cz + sign * length * r * c) / safe
        behind = tz >= 0.0
        value = scale * tx / np.where(behind, -1.0, -tz)
        bounds.append(np.where(inside, off_screen, np.where(behind, off_screen, value)))
    return bounds[0], bounds[1]


def ndc_to_pixels(lo, hi, n: int) -> tuple[np.ndarray, np.ndarray]:
    """NDC intervals -> the pixel columns (or rows) whose centres they may hold, [first, last + 1)."""
    lo_px = (np.clip(lo, -1.0, 1.0) + 1.0) / 2.0 * n
    hi_px = (np.clip(hi, -1.0, 1.0) + 1.0) / 2.0 * n
    return np.floor(lo_px).astype(np.int64), np.ceil(hi_px).astype(np.int64)


def sphere_pixel_rects(eye_from_world: np.ndarray, clip_from_eye: np.ndarray, centers, radii, size) -> np.ndarray:
    """Pixel rectangles (x, y, w, h), GL window coordinates (origin bottom left), of
    world-space spheres: (N, 4) int64; exact for a perspective camera."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    eye = centers @ eye_from_world[:3, :3].T + eye_from_world[:3, 3]
    radii = np.asarray(radii, dtype=np.float64).reshape(-1)
    x0, x1 = ndc_to_pixels(*sphere_ndc_bounds(eye[:, 0], eye[:, 2], radii, clip_from_eye[0, 0]), size[0])
    y0, y1 = ndc_to_pixels(*sphere_ndc_bounds(eye[:, 1], eye[:, 2], radii, clip_from_eye[1, 1]), size[1])
    return np.stack([x0, y0, np.maximum(x1 - x0, 0), np.maximum(y1 - y0, 0)], axis=1)


def union_rect(rects):
    """Smallest rectangle holding all `rects` (None = the whole view)."""
    if not rects or any(r is None for r in rects):
        return None
    x0 = min(r[0] for r in rects)
    y0 = min(r[1] for r in rects)
    x1 = max(r[0] + r[2] for r in rects)
    y1 = max(r[1] + r[3] for r in rects)
    return (x0, y0, x1 - x0, y1 - y0)


def rect_area(rect, size) -> int:
    return int(size[0] * size[1]) if rect is None else int(rect[2] * rect[3])


def spot_cone_edge(inner_angle: float, outer_angle: float) -> tuple:
    """The smoothstep edges (cos) of a spot light's cone: (lower, upper). smoothstep needs
    lower < upper, so a hard-edged cone (inner >= outer) gets a 1e-5 ramp."""
    cos_outer = math.cos(math.radians(outer_angle))
    cos_inner = math.cos(math.radians(inner_angle))
    return min(cos_outer, cos_inner - 1e-5), cos_inner
