"""Limits as data: the bounds of what a scene may ask for, and the driver's own.

Two kinds of limit:

- the format's *static bounds* (below): every parameter that multiplies
  memory or time has a documented ceiling that the loader enforces with a
  located error (exit 2), so a 1 KB scene cannot ask for 72 M triangles;
- the *driver limits* (`DriverLimits`), queried once per GL context
  (`driver_limits(ctx)`): the renderer refuses a scene beyond them with a
  located error stating the limit. Without a context (``glrender validate``)
  the checks use `DEFAULT_DRIVER_LIMITS`, the values of Mesa llvmpipe, and the
  messages say so.

No GL import here: the query takes whatever object has moderngl's ``info``.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

# --------------------------------------------------------------------------- static bounds

MAX_MAGNITUDE = 1e12  # any number in a scene (coordinates, intensities, sizes)
MAX_IMAGE_SIDE = 16384  # settings.width / height (and the driver's limits below)
MAX_IMAGE_PIXELS = 8192 * 8192  # width * height
MAX_PRIMITIVE_TRIANGLES = 4_000_000  # one primitive mesh, computed from its parameters
MAX_MESH_TRIANGLES = 4_000_000  # one mesh file, once parsed
MAX_SCENE_TRIANGLES = 32_000_000  # sum over instances of their mesh's triangles
MAX_NODES = 100_000  # nodes in the tree (instances + lights + groups)
MAX_LIGHTS = 1024
MAX_PIXEL_LIGHTS = 1 << 30  # width * height * lights: the lighting passes' work (time), e.g. 4096^2 x 64
MAX_SEGMENTS = 4096  # torus/cylinder/cone segments and sides
MAX_PLANE_SUBDIVISIONS = 1024
MAX_IMAGE_FILE_TEXELS = 8192 * 8192  # one texture image file (from its header)
MAX_PROCEDURAL_TEXELS = 2 * 4096 * 4096  # sum of size^2 over the procedural textures a scene uses
MAX_NOISE_OCTAVES = 12
MAX_PATTERN_COUNT = 4096  # bricks rows/cols, tiles count, checker squares, noise scale

MAX_SCENE_FILE_BYTES = 16 << 20  # the scene JSON
MAX_ASSET_FILE_BYTES = 128 << 20  # a texture image file
# A mesh file (and what it refers to, and what a compressed one inflates to): trimesh parses a
# 63 MB OBJ of 2 M triangles in 7 s with a peak of 0.94 GB, so 64 MiB keeps a parse near 1 GB.
MAX_MESH_FILE_BYTES = 64 << 20
MAX_INFLATED_BYTES = 64 << 20

GiB = 1 << 30
DEFAULT_MAX_MEMORY = 4 * GiB  # --max-memory: a sixth of a 24 GiB machine, room for a few renders at once


# --------------------------------------------------------------------------- driver limits


@dataclass(frozen=True)
class DriverLimits:
    max_samples: int
    max_texture_size: int
    max_renderbuffer_size: int
    max_viewport: tuple[int, int]
    source: str  # "the driver (<renderer>)" or "the default limits ..."

    @property
    def max_target_side(self) -> tuple[int, int]:
        """The largest width and height a render target may have (texture, renderbuffer, viewport)."""
        side = min(self.max_texture_size, self.max_renderbuffer_size)
        return min(side, self.max_viewport[0]), min(side, self.max_viewport[1])


DEFAULT_DRIVER_LIMITS = DriverLimits(
    max_samples=4,
    max_texture_size=16384,
    max_renderbuffer_size=16384,
    max_viewport=(16384, 16384),
    source="the default limits (Mesa llvmpipe's; a GPU driver may allow more)",
)

_CACHE_ATTRIBUTE = "_glrender_limits"


def driver_limits(ctx) -> DriverLimits:
    """The limits of a moderngl context, queried once and kept on the context object."""
    cached = getattr(ctx, _CACHE_ATTRIBUTE, None)
    if cached is not None:
        return cached
    info = ctx.info
    viewport = info.get("GL_MAX_VIEWPORT_DIMS", DEFAULT_DRIVER_LIMITS.max_viewport)
    limits = DriverLimits(
        max_samples=int(info.get("GL_MAX_SAMPLES", 1)),
        max_texture_size=int(info.get("GL_MAX_TEXTURE_SIZE", 1024)),
        max_renderbuffer_size=int(info.get("GL_MAX_RENDERBUFFER_SIZE", 1024)),
        max_viewport=(int(viewport[0]), int(viewport[1])),
        source=f"the driver ({info.get('GL_RENDERER', 'unknown')})",
    )
    with contextlib.suppress(AttributeError):  # an object that takes no attributes: query again next time
        setattr(ctx, _CACHE_ATTRIBUTE, limits)
    return limits


def format_bytes(n: float) -> str:
    for unit, size in (("GiB", GiB), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} B"


def parse_bytes(text: str) -> int:
    """'8G', '512M', '2GiB', '1000000' -> bytes; raises ValueError."""
    value = text.strip().upper().removesuffix("B").removesuffix("I")
    factor = 1
    for suffix, size in (("K", 1 << 10), ("M", 1 << 20), ("G", GiB), ("T", 1 << 40)):
        if value.endswith(suffix):
            value, factor = value[:-1], size
            break
    number = float(value)
    if not 0 < number < 1e6 * factor or number != number:
        raise ValueError(text)
    return int(number * factor)
