"""Physical soft-shadow reference (numpy + trimesh, no GL): the visible fraction
of an area light from receiver points, by numerical integration with the CPU
ray caster of reference.py. Written from docs/lighting.md, not from the GLSL.

`light_size` (shadow_map.light_size) means the same here as in the shader:

- point: a sphere of radius light_size around the light's position; the
  fraction is of the solid angle it subtends from the receiver;
- spot: a disc of radius light_size at the light's position, facing along the
  spot direction; the fraction is of its solid angle (area weighted by
  cos / distance^2);
- directional: a cone of directions of angular radius atan(light_size) around
  the light's direction (light_size is the tangent of the sun's angular radius).

Each receiver integrates over the same `samples` directions or points, a
golden-angle spiral (area-uniform in the disc), so profiles are smooth; the
error of a fraction is about 1 / samples. `penumbra_width` measures a 1D
profile's 10-90% width; `disc_edge_fraction` and `card_penumbra_width` are the
analytic answer for a straight edge parallel to the light's disc.
"""

from __future__ import annotations

import math

import numpy as np

from .reference import _dot, _normalize, _World

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def unit_disc(samples: int) -> np.ndarray:
    """(samples, 2) points of the unit disc, area-uniform (golden-angle spiral)."""
    k = np.arange(samples)
    r = np.sqrt((k + 0.5) / samples)
    a = k * GOLDEN_ANGLE
    return np.stack([r * np.cos(a), r * np.sin(a)], -1)


def _basis(axis):
    """Two unit vectors orthogonal to each unit row of `axis` (..., 3) and to each other."""
    helper = np.where(np.abs(axis[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    u = _normalize(np.cross(axis, helper))
    return u, np.cross(axis, u)


def _cone(axis, tan_radius, samples):
    """Directions (n, s, 3) filling cones around the unit rows `axis` (n, 3) of angular
    radius atan(tan_radius) (n,), uniform in solid angle, and their weights (n, s)."""
    disc = unit_disc(samples)
    cos_max = 1.0 / np.sqrt(1.0 + np.asarray(tan_radius, dtype=np.float64) ** 2)
    # Area-uniform disc -> solid-angle-uniform cap: cos(theta) = 1 - r^2 (1 - cos_max).
    r2 = _dot(disc, disc)
    cos_t = 1.0 - r2[None, :] * (1.0 - cos_max[:, None])
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    phi = np.arctan2(disc[:, 1], disc[:, 0])[None, :]
    u, v = _basis(axis)
    dirs = (
        (sin_t * np.cos(phi))[..., None] * u[:, None, :]
        + (sin_t * np.sin(phi))[..., None] * v[:, None, :]
        + cos_t[..., None] * axis[:, None, :]
    )
    return dirs, np.ones(cos_t.shape)


def light_samples(light, light_size: float, positions, samples: int = 256):
    """Shadow rays from each receiver to the light: (directions (n, s, 3), distances (n, s),
    weights (n, s)) for receiver positions (n, 3)."""
    p = np.asarray(positions, dtype=np.float64)
    if light.type == "directional":
        axis = np.broadcast_to(-_normalize(np.asarray(light.direction, dtype=np.float64)), p.shape)
        dirs, weights = _cone(axis, np.full(len(p), light_size), samples)
        return dirs, np.full(weights.shape, np.inf), weights
    to_light = np.asarray(light.position, dtype=np.float64) - p
    dist = np.linalg.norm(to_light, axis=-1)
    if light.type == "point":  # the sphere subtends a cone of sin(radius) = size / distance
        sin_r = np.minimum(light_size / dist, 1.0 - 1e-9)
        dirs, weights = _cone(to_light / dist[:, None], sin_r / np.sqrt(1.0 - sin_r * sin_r), samples)
        # Each ray runs to the sphere's near surface along it.
        b = _dot(dirs, to_light[:, None, :])
        t = b - np.sqrt(np.maximum(b * b - (dist * dist - light_size * light_size)[:, None], 0.0))
        return dirs, t, weights
    normal = _normalize(np.asarray(light.direction, dtype=np.float64))
    u, v = _basis(normal[None, :])
    disc = unit_disc(samples) * light_size
    points = np.asarray(light.position, dtype=np.float64) + disc[:, :1] * u + disc[:, 1:] * v  # (s, 3)
    rays = points[None, :, :] - p[:, None, :]
    length = np.linalg.norm(rays, axis=-1)
    dirs = rays / length[..., None]
    weights = np.abs(_dot(dirs, normal)) / (length * length)  # solid angle of each area element
    return dirs, length, weights


def visible_fraction(scene, light, positions, normals=None, light_size=None, samples: int = 256, only=None):
    """The fraction (n,) of the area light `light` (see the module docstring; light_size
    defaults to its shadow_map.light_size) seen from each receiver point (n, 3).

    Every instance is an occluder (two-sided faces), or those for which `only(instance)`
    holds. Rays start 1e-5 x the scene's extent off the surface, along `normals` (n, 3)
    when given (turned to the light's side), else along the ray.
    """
    size = light.shadow_map.light_size if light_size is None else light_size
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    world = _World(scene, only)
    dirs, dist, weights = light_samples(light, size, p, samples)
    eps = 1e-5 * world.extent
    origins = np.broadcast_to(p[:, None, :], dirs.shape)
    if normals is not None:
        n = np.asarray(normals, dtype=np.float64).reshape(-1, 3)[:, None, :]
        origins = origins + eps * np.where(_dot(n, dirs)[..., None] < 0.0, -n, n)
    flat = lambda a: np.ascontiguousarray(a.reshape(-1, 3))
    t, _ = world.nearest(flat(origins), flat(dirs), tmin=eps, tmax=dist.reshape(-1) * (1.0 - 1e-9))
    lit = np.isinf(t).reshape(weights.shape)
    return (lit * weights).sum(-1) / weights.sum(-1)


# ---------------------------------------------------------------- 1D profiles


def disc_edge_fraction(d):
    """Fraction of the unit disc on the far side of a chord at signed distance d from the
    centre (1 at d = -1, 0 at d = 1): the visible fraction behind a straight edge."""
    d = np.clip(np.asarray(d, dtype=np.float64), -1.0, 1.0)
    return (np.arccos(d) - d * np.sqrt(1.0 - d * d)) / math.pi


def _chord(fraction: float) -> float:
    lo, hi = -1.0, 1.0
    for _ in range(60):  # bisection: disc_edge_fraction falls with d
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if disc_edge_fraction(mid) > fraction else (lo, mid)
    return 0.5 * (lo + hi)


def card_penumbra_width(light_radius: float, light_height: float, card_height: float, lo=0.1, hi=0.9) -> float:
    """lo-hi width of the penumbra on a floor of a straight card edge card_height above it,
    under a disc light of radius light_radius parallel to the floor light_height above it
    (similar triangles: the full penumbra is 2 r h_card / (h_light - h_card))."""
    full = 2.0 * light_radius * card_height / (light_height - card_height)
    return 0.5 * full * (_chord(lo) - _chord(hi))


def crossing(x, v, level: float) -> float:
    """Where a profile v(x) (x increasing, v rising through `level` overall) crosses
    `level`: x[0] plus the length of x over which the piecewise-linear v is below
    `level` (exact for a monotone profile, robust to noise around the crossing)."""
    x, v = np.asarray(x, dtype=np.float64), np.asarray(v, dtype=np.float64)
    a, b = v[:-1] - level, v[1:] - level
    with np.errstate(divide="ignore", invalid="ignore"):
        part = np.where(a < 0.0, np.where(b < 0.0, 1.0, a / (a - b)), np.where(b < 0.0, b / (b - a), 0.0))
    return float(x[0] + (np.diff(x) * part).sum())


def penumbra_width(x, v, lo=0.1, hi=0.9) -> float:
    """The lo-hi (10-90%) width of a rising visibility profile v(x)."""
    return crossing(x, v, hi) - crossing(x, v, lo)
