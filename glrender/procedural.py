"""Procedural textures, generated in numpy (no GL, no external noise library).

``generate(name, size, params)`` returns a float32 array with values in [0, 1]:

- colour textures: shape ``(size, size, 3)``. The values are *encoded* colour,
  to be treated exactly like the pixels of an sRGB image file (the GL side
  decodes sRGB when it samples them);
- height maps (``is_height(name)``): shape ``(size, size)``, linear data;
- normal maps (``is_normal_map(name)``): shape ``(size, size, 3)``, a
  tangent-space normal encoded as ``n * 0.5 + 0.5``, linear data (not sRGB).

Images are stored top row first, as in a PNG: ``array[row, column]`` with the
column along the texture's x (u) axis.

Every texture is deterministic: a fixed seed per texture family, which the
optional ``"seed"`` parameter replaces. A colour texture and its height map
(``"bark"`` and ``"bark-height"``, ...) share one seed and one layout, so the
bumps line up with the colours. All textures except ``ramp-height`` tile
seamlessly: the noise is periodic value noise whose lattice period divides the
texture, so the left column continues the right one and the top row the
bottom one. Patterns are defined in texture space, so a texture generated at
another size is the same pattern resampled.

Parameters (all optional):

==================  =========================================================
texture             parameters (defaults)
==================  =========================================================
bricks[-height]     ``rows`` (8), ``cols`` (4 bricks per row), ``mortar``
                    (0.12: the fraction of the texture's *area* covered by
                    mortar joints), ``seed``. Rows are offset by half a brick
                    alternately (running bond), which tiles when ``rows`` is
                    even.
tiles[-height]      ``count`` (8 tiles per side), ``grout`` (0.1: fraction of
                    the area covered by grout), ``seed``.
noise[-height]      ``octaves`` (6), ``scale`` (4: lattice cells across the
                    texture at the first octave), ``persistence`` (0.5),
                    ``seed``. ``noise`` is grey fbm.
bark[-height]       ``seed``; ridges run along the texture's y (v) axis.
leaves              ``seed``.
ground[-height]     ``seed``.
checker             ``squares`` (8 per side), ``color_a`` ([0.8, 0.8, 0.8],
                    the top-left square), ``color_b`` ([0.2, 0.2, 0.2]).
flat-normal         none: the constant normal (0.5, 0.5, 1.0).
ramp-height         none: ``h[row, i] = (i + 0.5) / size``, so the height at
                    every texel centre equals its u coordinate and
                    ``dh/du = 1`` exactly (not tileable).
==================  =========================================================
"""

from __future__ import annotations

import zlib
from typing import Any, Optional

import numpy as np

PROCEDURAL_TEXTURES = (
    "bricks",
    "bricks-height",
    "bark",
    "bark-height",
    "tiles",
    "tiles-height",
    "noise",
    "noise-height",
    "leaves",
    "ground",
    "ground-height",
    "checker",
    "flat-normal",
    "ramp-height",
)

_NORMAL_MAPS = ("flat-normal",)
_NOT_TILEABLE = ("ramp-height",)

_PARAMS: dict[str, dict[str, Any]] = {
    "bricks": {"rows": 8, "cols": 4, "mortar": 0.12, "seed": None},
    "tiles": {"count": 8, "grout": 0.1, "seed": None},
    "noise": {"octaves": 6, "scale": 4, "persistence": 0.5, "seed": None},
    "bark": {"seed": None},
    "leaves": {"seed": None},
    "ground": {"seed": None},
    "checker": {"squares": 8, "color_a": [0.8, 0.8, 0.8], "color_b": [0.2, 0.2, 0.2]},
    "flat-normal": {},
    "ramp": {},
}


def family_parameters(name: str) -> dict[str, Any]:
    """The parameters of texture `name` with their defaults (a "-height" texture shares its family's)."""
    return dict(_PARAMS[name[: -len("-height")] if name.endswith("-height") else name])


def is_height(name: str) -> bool:
    """True for the single-channel height maps (``*-height``)."""
    return name in PROCEDURAL_TEXTURES and name.endswith("-height")


def is_normal_map(name: str) -> bool:
    """True for the tangent-space normal maps (linear RGB, not sRGB)."""
    return name in _NORMAL_MAPS


def is_tileable(name: str) -> bool:
    """True when the texture wraps seamlessly at its edges."""
    return name in PROCEDURAL_TEXTURES and name not in _NOT_TILEABLE


def generate(name: str, size: int, params: Optional[dict] = None) -> np.ndarray:
    """The procedural texture `name` at `size` x `size` texels (see the module doc)."""
    if name not in PROCEDURAL_TEXTURES:
        raise ValueError(f"unknown procedural texture {name!r} (known: {', '.join(PROCEDURAL_TEXTURES)})")
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ValueError(f"texture size must be a positive integer, not {size!r}")
    size = int(size)
    family = name[: -len("-height")] if name.endswith("-height") else name
    known = _PARAMS[family]
    params = dict(params or {})
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ValueError(
            f"procedural texture {name!r}: unknown parameter(s) {', '.join(unknown)}"
            f" (known: {', '.join(known) or 'none'})"
        )
    p = dict(known)
    p.update(params)
    if "seed" in p and p["seed"] is None:
        p["seed"] = zlib.crc32(family.encode())
    out = _FAMILIES[family](size, p, name.endswith("-height"))
    out = np.clip(out, 0.0, 1.0).astype(np.float32)
    return np.ascontiguousarray(out)


# --------------------------------------------------------------------------
# Periodic value noise


def _fade(t):
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)  # quintic, C2


def _axis(size: int, period: int):
    """Lattice indices and weights along one axis for texel centres."""
    x = (np.arange(size, dtype=np.float64) + 0.5) * (period / size)
    i0 = np.floor(x).astype(np.int64)
    w = _fade(x - i0)
    return i0 % period, (i0 + 1) % period, w


def value_noise(size: int, period: int | tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """One octave of periodic value noise in [0, 1], shape (size, size).

    `period` is the number of lattice cells across the texture, an int or a
    (along y, along x) pair; the noise repeats exactly once across the texture.
    """
    py, px = (period, period) if isinstance(period, (int, np.integer)) else period
    py, px = max(int(py), 1), max(int(px), 1)
    lattice = rng.random((py, px))
    x0, x1, wx = _axis(size, px)
    y0, y1, wy = _axis(size, py)
    rows = lattice[:, x0] * (1.0 - wx) + lattice[:, x1] * wx  # (py, size)
    return rows[y0] * (1.0 - wy)[:, None] + rows[y1] * wy[:, None]


def fbm(size: int, period: int | tuple[int, int], octaves: int, seed: int, persistence: float = 0.5) -> np.ndarray:
    """Fractal sum of periodic value noise, normalised to [0, 1] by its amplitude sum."""
    rng = np.random.default_rng(seed)
    py, px = (period, period) if isinstance(period, (int, np.integer)) else period
    total = np.zeros((size, size))
    amp, norm = 1.0, 0.0
    for o in range(max(int(octaves), 1)):
        total += amp * value_noise(size, (py * 2**o, px * 2**o), rng)
        norm += amp
        amp *= persistence
    return total / norm


def _contrast(x, lo, hi):
    return np.clip((x - lo) / (hi - lo), 0.0, 1.0)


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _palette(t, stops, colors):
    """Map t in [0, 1] through a piecewise-linear colour ramp."""
    colors = np.asarray(colors, dtype=np.float64)
    return np.stack([np.interp(t, stops, colors[:, c]) for c in range(3)], -1)


def _coords(size):
    """Texel-centre coordinates (v along rows, u along columns), each (size,)."""
    c = (np.arange(size, dtype=np.float64) + 0.5) / size
    return c, c


def _hash01(a, b, seed):
    """A deterministic pseudo-random value in [0, 1) per integer pair."""
    h = (np.asarray(a, np.int64) * 73856093) ^ (np.asarray(b, np.int64) * 19349663) ^ (int(seed) * 83492791)
    h = (h ^ (h >> 13)) * 1274126177
    h = h ^ (h >> 16)
    return (h & 0xFFFFFF).astype(np.float64) / float(0x1000000)


def _joint_width(cell_h, cell_w, area_fraction):
    """Joint thickness t with 1 - (h - t)(w - t) / (h w) = area_fraction."""
    m = float(np.clip(area_fraction, 0.0, 0.999))
    s = cell_h + cell_w
    return (s - np.sqrt(s * s - 4.0 * m * cell_h * cell_w)) / 2.0


# --------------------------------------------------------------------------
# Families


def _bricks(size, p, height):
    rows, cols = max(int(p["rows"]), 1), max(int(p["cols"]), 1)
    seed = int(p["seed"])
    v, u = _coords(size)
    h, w = 1.0 / rows, 1.0 / cols
    t = _joint_width(h, w, p["mortar"])
    row = np.floor(v / h).astype(np.int64)  # (size,)
    fy = v - row * h  # in [0, h)
    shift = (row % 2) * 0.5 * w
    x = u[None, :] + shift[:, None]  # (size, size)
    col = np.floor(x / w).astype(np.int64)
    fx = x - col * w
    col = col % cols
    # distance from the brick's own edge (the joint is centred on cell borders)
    dy = np.minimum(fy, h - fy)[:, None] - t / 2.0
    dx = np.minimum(fx, w - fx) - t / 2.0
    inside = np.minimum(dx, dy)  # > 0 on a brick
    brick = inside > 0.0
    grain = fbm(size, 16, 4, seed + 1)
    # A chamfered edge: a step up of 0.3 at the joint, then a smooth rise.
    bevel = 0.3 + 0.7 * _smoothstep(0.0, 0.35 * t + 1e-9, inside)
    if height:
        mortar_h = 0.1 + 0.1 * fbm(size, 32, 3, seed + 2)
        brick_h = 0.75 + 0.15 * grain + 0.1 * _hash01(row[:, None] % rows, col, seed)
        return np.where(brick, mortar_h + (brick_h - mortar_h) * bevel, mortar_h)
    tone = _hash01(row[:, None] % rows, col, seed)
    base = _palette(tone, [0.0, 0.5, 1.0], [[0.45, 0.16, 0.10], [0.58, 0.24, 0.14], [0.66, 0.33, 0.20]])
    base *= (0.8 + 0.4 * grain)[..., None]
    mortar = np.array([0.62, 0.60, 0.56]) * (0.85 + 0.3 * fbm(size, 32, 3, seed + 2))[..., None]
    return np.where(brick[..., None], base, mortar)


def _tiles(size, p, height):
    n = max(int(p["count"]), 1)
    seed = int(p["seed"])
    v, u = _coords(size)
    c = 1.0 / n
    t = _joint_width(c, c, p["grout"])
    iy, ix = np.floor(v / c).astype(np.int64), np.floor(u / c).astype(np.int64)
    fy, fx = v - iy * c, u - ix * c
    inside = np.minimum(np.minimum(fy, c - fy)[:, None], np.minimum(fx, c - fx)[None, :]) - t / 2.0
    tile = inside > 0.0
    bevel = 0.3 + 0.7 * _smoothstep(0.0, 0.5 * t + 1e-9, inside)
    speck = fbm(size, 32, 3, seed + 1)
    if height:
        grout_h = 0.05 + 0.1 * speck
        return np.where(tile, grout_h + (0.85 - grout_h) * bevel + 0.03 * speck, grout_h)
    tone = _hash01(iy[:, None], ix[None, :], seed)
    base = _palette(tone, [0.0, 1.0], [[0.70, 0.72, 0.76], [0.86, 0.87, 0.90]])
    base *= (0.95 + 0.1 * speck)[..., None]
    grout = np.array([0.35, 0.34, 0.32]) * (0.8 + 0.4 * speck)[..., None]
    return np.where(tile[..., None], base, grout)


def _noise(size, p, height):
    n = fbm(size, max(int(p["scale"]), 1), int(p["octaves"]), int(p["seed"]), float(p["persistence"]))
    if height:
        return n
    return np.repeat(n[..., None], 3, axis=-1)


def _bark_height(size, seed):
    # Ridges along v: many cells across u, few along v (stretched vertically).
    ridge = fbm(size, (3, 12), 4, seed)
    ridge = 1.0 - np.abs(2.0 * ridge - 1.0)  # ridged noise
    cracks = fbm(size, (2, 24), 3, seed + 1)
    fine = fbm(size, 32, 3, seed + 2)
    hgt = 0.65 * ridge**1.5 + 0.2 * cracks + 0.15 * fine
    return _contrast(hgt, 0.15, 0.85)


def _bark(size, p, height):
    seed = int(p["seed"])
    hgt = _bark_height(size, seed)
    if height:
        return hgt
    moss = _contrast(fbm(size, 4, 4, seed + 3), 0.55, 0.75)
    col = _palette(hgt, [0.0, 0.45, 1.0], [[0.10, 0.07, 0.05], [0.30, 0.22, 0.15], [0.50, 0.40, 0.30]])
    moss_col = np.array([0.28, 0.34, 0.16]) * (0.6 + 0.6 * hgt)[..., None]
    return col * (1.0 - 0.6 * moss[..., None]) + moss_col * (0.6 * moss[..., None])


def _leaves(size, p, height):
    seed = int(p["seed"])
    clumps = fbm(size, 8, 5, seed)
    fine = fbm(size, 64, 2, seed + 1)
    t = _contrast(0.7 * clumps + 0.3 * fine, 0.25, 0.75)
    col = _palette(
        t, [0.0, 0.4, 0.8, 1.0], [[0.04, 0.12, 0.03], [0.13, 0.30, 0.07], [0.30, 0.48, 0.12], [0.55, 0.60, 0.20]]
    )
    dry = _contrast(fbm(size, 4, 3, seed + 2), 0.62, 0.75)
    return col * (1.0 - 0.4 * dry[..., None]) + np.array([0.45, 0.38, 0.15]) * 0.4 * dry[..., None]


def _ground_height(size, seed):
    base = fbm(size, 4, 6, seed)
    pebbles = _contrast(fbm(size, 48, 2, seed + 1), 0.55, 0.8)
    return np.clip(0.75 * base + 0.25 * pebbles, 0.0, 1.0)


def _ground(size, p, height):
    seed = int(p["seed"])
    hgt = _ground_height(size, seed)
    if height:
        return _contrast(hgt, 0.1, 0.9)
    grass = _contrast(fbm(size, 6, 5, seed + 5), 0.4, 0.65)
    soil = _palette(hgt, [0.0, 0.5, 1.0], [[0.20, 0.14, 0.09], [0.36, 0.27, 0.18], [0.52, 0.45, 0.36]])
    green = _palette(fbm(size, 32, 3, seed + 6), [0.0, 1.0], [[0.16, 0.26, 0.08], [0.32, 0.42, 0.14]])
    return soil * (1.0 - grass[..., None]) + green * grass[..., None]


def _checker(size, p, height):
    n = max(int(p["squares"]), 1)
    idx = (np.arange(size) * n) // size
    odd = (idx[:, None] + idx[None, :]) % 2 == 1
    a = np.asarray(p["color_a"], dtype=np.float64)
    b = np.asarray(p["color_b"], dtype=np.float64)
    return np.where(odd[..., None], b, a)


def _flat_normal(size, p, height):
    return np.broadcast_to(np.array([0.5, 0.5, 1.0]), (size, size, 3)).copy()


def _ramp(size, p, height):
    u = (np.arange(size, dtype=np.float64) + 0.5) / size
    return np.broadcast_to(u[None, :], (size, size)).copy()


_FAMILIES = {
    "bricks": _bricks,
    "tiles": _tiles,
    "noise": _noise,
    "bark": _bark,
    "leaves": _leaves,
    "ground": _ground,
    "checker": _checker,
    "flat-normal": _flat_normal,
    "ramp": _ramp,
}
